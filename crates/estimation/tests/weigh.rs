//! The weighing estimator on data from the rod model with ideal linear springs.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use smarod_cosserat::{Gravity, Robot};
use smarod_estimation::synth::{Noise, SpringRod};
use smarod_estimation::weigh::{
    Observation, ObservationChoice, Snapshot, WeighConfig, WeighError, estimate_load,
};

const K: f64 = 100.0;
const SIGMA_F: f64 = 0.001;
/// Tracker noise of a snapshot: 0.2 mm single readings averaged over 16 (the routine averages
/// far more). With single 0.2 mm readings the tip-motion rows miss ±1 g at 80 g (−1.6 g).
const SIGMA_TIP: f64 = 0.05e-3;

fn plant() -> SpringRod {
    SpringRod {
        robot: Robot::paper(),
        stiffness_n_per_m: K,
        gravity: Gravity::HANGING,
    }
}

/// Before/after snapshots for `load_kg` added at the heating that holds `tensions_n` unloaded.
fn snapshots(tensions_n: [f64; 3], load_kg: f64, noise: &mut Noise) -> (Snapshot, Snapshot) {
    let p = plant();
    let heat = p.heating_for(tensions_n, 0.0).unwrap();
    let (f0, fk0) = p.equilibrium(heat, 0.0, tensions_n).unwrap();
    let (f1, fk1) = p.equilibrium(heat, load_kg, f0).unwrap();
    let mut snap = |f: [f64; 3], tip: [f64; 3]| Snapshot {
        tensions_n: f.map(|v| (v + SIGMA_F * noise.normal()).max(0.0)),
        tracked_tip_m: Some(tip.map(|v| v + SIGMA_TIP * noise.normal())),
    };
    (snap(f0, fk0.tip_position_m), snap(f1, fk1.tip_position_m))
}

fn config() -> WeighConfig {
    WeighConfig {
        spring_stiffness_n_per_m: [K; 3],
        tension_noise_n: SIGMA_F,
        tracker_noise_m: SIGMA_TIP,
        ..WeighConfig::default()
    }
}

fn estimate(
    b: &Snapshot,
    a: &Snapshot,
    choice: ObservationChoice,
) -> Result<smarod_estimation::weigh::WeighEstimate, WeighError> {
    estimate_load(&Robot::paper(), &config(), b, a, choice)
}

const LOADS_G: [f64; 8] = [0.0, 2.0, 5.0, 10.0, 20.0, 50.0, 80.0, 100.0];

#[test]
fn tensions_alone_weigh_0_to_100_g_within_2_g() {
    let mut noise = Noise::new(11);
    for pose in [[2.0, 0.2, 0.2], [0.2, 2.0, 0.2]] {
        for load_g in LOADS_G {
            let (b, a) = snapshots(pose, load_g * 1e-3, &mut noise);
            let e = estimate(&b, &a, ObservationChoice::Tensions).unwrap();
            let err_g = e.estimated_load_kg * 1e3 - load_g;
            println!(
                "{pose:?} {load_g:5.1} g: {:+.3} ± {:.3} g",
                err_g,
                e.uncertainty_kg * 1e3
            );
            assert_eq!(e.observation, Observation::Tensions);
            assert!(err_g.abs() < 2.0, "{load_g} g: error {err_g} g");
            assert!(e.misfit < 5.0);
        }
    }
}

#[test]
fn the_tracker_alone_or_with_tensions_weighs_within_1_g() {
    let mut noise = Noise::new(12);
    for load_g in LOADS_G {
        let (b, a) = snapshots([2.0, 0.2, 0.2], load_g * 1e-3, &mut noise);
        for (choice, used) in [
            (ObservationChoice::Tracker, Observation::Tracker),
            (ObservationChoice::Both, Observation::TensionsAndTracker),
            (ObservationChoice::Auto, Observation::TensionsAndTracker),
        ] {
            let e = estimate(&b, &a, choice).unwrap();
            let err_g = e.estimated_load_kg * 1e3 - load_g;
            assert_eq!(e.observation, used);
            assert!(err_g.abs() < 1.0, "{load_g} g {used:?}: error {err_g} g");
        }
    }
}

#[test]
fn the_reported_uncertainty_matches_the_scatter() {
    // Standardised errors (estimate − truth)/uncertainty over many noisy trials have an RMS
    // near 1: the uncertainty is neither hidden nor inflated.
    let mut noise = Noise::new(13);
    for choice in [
        ObservationChoice::Tensions,
        ObservationChoice::Tracker,
        ObservationChoice::Both,
    ] {
        let mut sum = 0.0;
        let n = 40;
        for i in 0..n {
            let load_g = [10.0, 30.0, 60.0, 90.0][i % 4];
            let (b, a) = snapshots([1.8, 0.1, 0.5], load_g * 1e-3, &mut noise);
            let e = estimate(&b, &a, choice).unwrap();
            let z = (e.estimated_load_kg * 1e3 - load_g) / (e.uncertainty_kg * 1e3);
            sum += z * z;
        }
        let rms = (sum / n as f64).sqrt();
        println!("{choice:?}: rms standardised error {rms:.2}");
        assert!((0.6..1.5).contains(&rms), "{choice:?}: {rms}");
    }
}

#[test]
fn a_straight_hanging_robot_cannot_weigh() {
    let mut noise = Noise::new(14);
    let (b, a) = snapshots([0.3, 0.3, 0.3], 0.05, &mut noise);
    let e = estimate(&b, &a, ObservationChoice::Tensions).unwrap_err();
    assert!(matches!(e, WeighError::NotObservable { .. }), "{e}");
    let e = estimate(&b, &a, ObservationChoice::Tracker).unwrap_err();
    assert!(matches!(e, WeighError::NotObservable { .. }), "{e}");
}

#[test]
fn a_load_over_100_g_is_reported_as_over_range_not_as_a_number() {
    let mut noise = Noise::new(15);
    let (b, a) = snapshots([2.0, 0.2, 0.2], 0.150, &mut noise);
    match estimate(&b, &a, ObservationChoice::Tensions).unwrap_err() {
        WeighError::OverRange {
            estimated_kg,
            max_kg,
        } => {
            assert_eq!(max_kg, 0.1);
            assert!((estimated_kg - 0.150).abs() < 0.01, "{estimated_kg}");
        }
        e => panic!("{e}"),
    }
}

#[test]
fn a_tension_pattern_no_load_produces_is_unexplained() {
    let mut noise = Noise::new(16);
    let (b, mut a) = snapshots([2.0, 0.2, 0.2], 0.0, &mut noise);
    // Every tension rises by 0.3 N at once: a load cannot stretch all three springs.
    a.tensions_n = b.tensions_n.map(|f| f + 0.3);
    a.tracked_tip_m = None;
    let e = estimate(&b, &a, ObservationChoice::Auto).unwrap_err();
    assert!(matches!(e, WeighError::Unexplained { .. }), "{e}");
    // And a pattern that looks like an upward pull (a negative load).
    let (b, a) = snapshots([2.0, 0.2, 0.2], 0.03, &mut noise);
    let e = estimate(&a, &b, ObservationChoice::Tensions).unwrap_err();
    assert!(
        matches!(e, WeighError::Unexplained { estimated_kg, .. } if estimated_kg < 0.0),
        "{e}"
    );
}

#[test]
fn asking_for_the_tracker_without_one_is_an_error() {
    let mut noise = Noise::new(17);
    let (b, mut a) = snapshots([2.0, 0.2, 0.2], 0.02, &mut noise);
    a.tracked_tip_m = None;
    let e = estimate(&b, &a, ObservationChoice::Tracker).unwrap_err();
    assert_eq!(e, WeighError::NoTrackedTip { which: "after" });
    let e = estimate(&b, &a, ObservationChoice::Auto).unwrap();
    assert_eq!(e.observation, Observation::Tensions);
}

#[test]
fn a_known_mass_calibrates_the_spring_stiffness() {
    let mut noise = Noise::new(18);
    let (b, a) = snapshots([2.0, 0.2, 0.2], 0.05, &mut noise);
    let cal =
        smarod_estimation::weigh::calibrate_stiffness(&Robot::paper(), &config(), &b, &a, 0.05)
            .unwrap();
    println!("{cal:?}");
    // Tendon 1 (the pulled one) is calibrated; the others went slack or moved too little.
    let (k, sd) = (cal.stiffness_n_per_m[0], cal.uncertainty_n_per_m[0]);
    assert!((k - K).abs() < 3.0 * sd + 0.5, "{cal:?}");
    assert!(sd < 2.0);
}
