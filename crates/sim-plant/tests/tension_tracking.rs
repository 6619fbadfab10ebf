//! The tension loop on the simulated plant against the paper's Figure 7 (issue 3,
//! acceptance): 200 s of 1.5 + sin(2πft) N at the paper's three frequencies.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use smarod_controller::tension::{
    Pid, PidConfig, RbfSmc, RbfSmcConfig, TensionController, TensionTrackConfig,
    TensionTrackResult, run_tension_track,
};
use smarod_sim_plant::{PlantConfig, SimPlant};

fn track(
    config: PlantConfig,
    seed: u64,
    controller: &mut dyn TensionController,
    period_s: f64,
) -> TensionTrackResult {
    let mut plant = SimPlant::new(config, seed).unwrap();
    let cfg = TensionTrackConfig {
        freq_hz: 1.0 / period_s,
        ..TensionTrackConfig::default()
    };
    let r = run_tension_track(&mut plant, controller, &cfg).unwrap();
    assert!(plant.state().forces_n.iter().all(|&f| f <= 7.0));
    r
}

fn rbf() -> RbfSmc {
    RbfSmc::new(RbfSmcConfig::default()).unwrap()
}

/// (period, paper max, paper mean)
const PAPER: [(f64, f64, f64); 3] = [(27.6, 0.75, 0.36), (55.2, 0.30, 0.09), (82.8, 0.13, 0.04)];

#[test]
fn rbf_smc_does_at_least_as_well_as_the_paper_at_every_frequency_and_error_grows_with_frequency() {
    let mut previous: Option<TensionTrackResult> = None;
    for (period, max_n, mean_n) in PAPER {
        let r = track(PlantConfig::default(), 0, &mut rbf(), period);
        assert!(
            r.max_error_n <= max_n && r.mean_error_n <= mean_n,
            "T = {period} s: max/mean {:.3}/{:.3} N against the paper's {max_n}/{mean_n} N",
            r.max_error_n,
            r.mean_error_n
        );
        if let Some(faster) = previous {
            assert!(
                r.max_error_n < faster.max_error_n && r.mean_error_n < faster.mean_error_n,
                "slower sine (T = {period} s) tracked worse: {:.3}/{:.3} vs {:.3}/{:.3} N",
                r.max_error_n,
                r.mean_error_n,
                faster.max_error_n,
                faster.mean_error_n
            );
        }
        previous = Some(r);
    }
}

#[test]
fn rbf_smc_holds_the_paper_numbers_on_other_seeds_at_the_fastest_sine() {
    for seed in [1, 2, 3] {
        let r = track(PlantConfig::default(), seed, &mut rbf(), 27.6);
        assert!(
            r.max_error_n <= 0.75 && r.mean_error_n <= 0.36,
            "seed {seed}: {:.3}/{:.3} N",
            r.max_error_n,
            r.mean_error_n
        );
    }
}

#[test]
fn pid_baseline_tracks_but_worse_than_rbf_smc_on_the_fastest_sine() {
    let p = track(
        PlantConfig::default(),
        0,
        &mut Pid::new(PidConfig::default()).unwrap(),
        27.6,
    );
    let r = track(PlantConfig::default(), 0, &mut rbf(), 27.6);
    assert!(
        p.max_error_n < 1.5 && p.mean_error_n < 0.6,
        "PID {:.3}/{:.3}",
        p.max_error_n,
        p.mean_error_n
    );
    assert!(
        r.rms_error_n < p.rms_error_n,
        "rbf-smc rms {:.3} vs pid {:.3}",
        r.rms_error_n,
        p.rms_error_n
    );
}

/// Plant variants the controller was not tuned on; the same default controller must stay
/// stable: bounded error, no growth from the first to the second half, forces within 7 N.
fn assert_stable(name: &str, config: PlantConfig) {
    let mut plant = SimPlant::new(config, 9).unwrap();
    let cfg = TensionTrackConfig {
        freq_hz: 1.0 / 55.2,
        ..TensionTrackConfig::default()
    };
    let r = run_tension_track(&mut plant, &mut rbf(), &cfg).unwrap();
    let scored: Vec<_> = r.samples.iter().filter(|s| s.time_s >= 0.0).collect();
    let half = scored.len() / 2;
    let rms = |xs: &[&smarod_controller::tension::TensionTrackSample]| {
        (xs.iter()
            .map(|s| (s.measured_n - s.desired_n).powi(2))
            .sum::<f64>()
            / xs.len() as f64)
            .sqrt()
    };
    let first = rms(&scored[..half]);
    let second = rms(&scored[half..]);
    assert!(
        r.max_error_n < 1.0,
        "{name}: max error {:.3} N",
        r.max_error_n
    );
    assert!(
        second <= 1.5 * first + 0.02,
        "{name}: rms grew from {first:.3} to {second:.3} N"
    );
    assert!(
        scored.iter().all(|s| s.measured_n < 7.2),
        "{name}: tension beyond the limit"
    );
    assert!(plant.state().forces_n.iter().all(|&f| f <= 7.0));
}

#[test]
fn rbf_smc_stays_stable_at_10_and_32_c_ambient() {
    for ambient in [10.0, 32.0] {
        let mut c = PlantConfig::default();
        c.thermal.ambient_c = ambient;
        assert_stable(&format!("ambient {ambient} C"), c);
    }
}

#[test]
fn rbf_smc_stays_stable_with_60_percent_slower_cooling() {
    let mut c = PlantConfig::default();
    c.thermal.convection_tau_s *= 1.6;
    assert_stable("slow cooling", c);
}

#[test]
fn rbf_smc_stays_stable_with_five_times_the_load_cell_noise_and_strong_drafts() {
    let mut c = PlantConfig::default();
    c.load_cell.noise_counts_rms *= 5.0;
    c.thermal.draft_rms = 0.15;
    assert_stable("noisy", c);
}

#[test]
fn rbf_smc_stays_stable_on_a_stiffer_robot_with_more_friction_and_a_load() {
    let mut c = PlantConfig::default();
    c.robot.youngs_modulus_pa *= 1.25;
    c.robot.capstan_mu = 0.3;
    c.robot.load_kg = 0.02;
    assert_stable("robot variant", c);
}
