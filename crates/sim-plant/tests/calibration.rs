//! The plant's calibration against the paper and SMA physics (issue 3).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use smarod_hal::{ErrorKind, Hardware, HardwareError};
use smarod_sim_plant::experiments::{
    bench_run, hanging_extensions_m, loop_area_n_k, step_response,
};
use smarod_sim_plant::{PlantConfig, SimPlant};

#[test]
fn cooling_falls_63_percent_to_ambient_in_10_to_20_s() {
    let mut plant = SimPlant::new(PlantConfig::default(), 1).unwrap();
    let r = step_response(&mut plant, 1, 1.0, 30.0, 60.0).unwrap();
    assert!(
        (10.0..=20.0).contains(&r.cooling_tau_s),
        "63 % cooling took {} s",
        r.cooling_tau_s
    );
    // And the heating really was full power: well above the austenite finish.
    assert!(r.peak_temperature_c > 100.0, "{}", r.peak_temperature_c);
}

#[test]
fn full_duty_brings_a_blocked_spring_from_rest_to_its_7n_limit_never_above() {
    let config = PlantConfig::default();
    let samples = bench_run(&config, config.mounting.prestretch_m, 60.0, |_| 1.0).unwrap();
    let first = samples[0].force_n;
    let max = samples.iter().map(|s| s.force_n).fold(f64::MIN, f64::max);
    assert!(
        first < 0.5,
        "at rest the spring carries only its pretension, not {first} N"
    );
    assert!(max >= 7.0 - 1e-9, "full duty reached only {max} N");
    assert!(max <= 7.0, "the spring exceeded its limit: {max} N");
}

#[test]
fn full_duty_on_the_robot_never_exceeds_7n() {
    let mut plant = SimPlant::new(PlantConfig::default(), 2).unwrap();
    plant.set_duties([1.0, 1.0, 0.0]).unwrap();
    let mut peak: f64 = 0.0;
    for k in 1..=1500 {
        plant.wait_until(f64::from(k) * 0.04).unwrap();
        for f in plant.state().forces_n {
            peak = peak.max(f);
        }
    }
    assert!(peak <= 7.0, "{peak} N");
    assert!(
        peak > 4.0,
        "two springs at full duty should pull hard, got {peak} N"
    );
}

#[test]
fn hanging_weight_0_to_50_g_stretches_the_heated_spring_4_7_mm() {
    let ext = hanging_extensions_m(&PlantConfig::default(), 1.0, &[0.0, 0.05], 60.0).unwrap();
    let d_mm = (ext[1] - ext[0]) * 1e3;
    assert!(
        (d_mm - 4.7).abs() <= 1.0,
        "50 g stretched the spring by {d_mm} mm"
    );
}

#[test]
fn hysteresis_loop_area_is_positive_in_a_slow_heat_cool_cycle() {
    let config = PlantConfig::default();
    let ramp_s = 300.0;
    let samples = bench_run(&config, 0.07, 2.0 * ramp_s, |t| {
        0.6 * if t < ramp_s {
            t / ramp_s
        } else {
            (2.0 * ramp_s - t) / ramp_s
        }
    })
    .unwrap();
    let area = loop_area_n_k(&samples);
    let f_span = samples.iter().map(|s| s.force_n).fold(f64::MIN, f64::max);
    let t_min = samples
        .iter()
        .map(|s| s.temperature_c)
        .fold(f64::MAX, f64::min);
    let t_max = samples
        .iter()
        .map(|s| s.temperature_c)
        .fold(f64::MIN, f64::max);
    assert!(
        f_span > 1.0,
        "the cycle should transform the spring, peak {f_span} N"
    );
    assert!(
        area > 0.2 * f_span * (t_max - t_min),
        "loop area {area} N K against a box of {} N K",
        f_span * (t_max - t_min)
    );
    // Same temperature, different force on the two branches.
    let mid = 0.5 * (t_min + t_max);
    let heating = samples[..samples.len() / 2]
        .iter()
        .min_by(|a, b| {
            (a.temperature_c - mid)
                .abs()
                .total_cmp(&(b.temperature_c - mid).abs())
        })
        .unwrap();
    let cooling = samples[samples.len() / 2..]
        .iter()
        .min_by(|a, b| {
            (a.temperature_c - mid)
                .abs()
                .total_cmp(&(b.temperature_c - mid).abs())
        })
        .unwrap();
    assert!(
        cooling.force_n > heating.force_n + 0.3,
        "at {mid:.1} C heating {} N, cooling {} N",
        heating.force_n,
        cooling.force_n
    );
}

#[test]
fn duty_outside_0_1_or_nan_is_refused_with_a_clear_error() {
    let mut plant = SimPlant::new(PlantConfig::default(), 0).unwrap();
    for bad in [1.2, -0.1, f64::NAN, f64::INFINITY] {
        let e = plant.set_duties([0.2, bad, 0.0]).unwrap_err();
        assert_eq!(e.kind(), ErrorKind::OutOfRange);
        let msg = e.to_string();
        assert!(msg.contains("spring 2") && msg.contains("[0, 1]"), "{msg}");
        assert!(msg.contains(&bad.to_string()), "{msg}");
    }
    // Nothing of a refused command is applied.
    assert_eq!(plant.state().duties, [0.0; 3]);
    assert!(plant.wait_until(f64::NAN).is_err());
}

#[test]
fn tare_zeroes_the_present_tension_like_the_hx711() {
    let mut plant = SimPlant::new(PlantConfig::default(), 4).unwrap();
    let before = plant.read().unwrap().tensions_n;
    assert!(
        before.iter().all(|&t| t > 0.1),
        "pretension reads {before:?}"
    );
    plant.tare().unwrap();
    plant.wait_until(1.0).unwrap();
    let after = plant.read().unwrap().tensions_n;
    assert!(after.iter().all(|t| t.abs() < 0.03), "after tare {after:?}");
}

#[test]
fn a_carried_load_changes_tip_and_tensions_at_constant_heating() {
    let mut plant = SimPlant::new(PlantConfig::default(), 5).unwrap();
    plant.set_duties([0.4, 0.0, 0.0]).unwrap();
    plant.wait_until(60.0).unwrap();
    let before = plant.state();
    plant.set_load_kg(0.05).unwrap();
    plant.wait_until(90.0).unwrap();
    let after = plant.state();
    assert!(
        before.tip_m[0] > 0.03,
        "spring 1 bends toward +X: {:?}",
        before.tip_m
    );
    assert!(
        (after.tip_m[0] - before.tip_m[0]).abs() > 0.002,
        "50 g moved the tip from {:?} to {:?}",
        before.tip_m,
        after.tip_m
    );
    assert!((after.forces_n[0] - before.forces_n[0]).abs() > 0.02);
    assert!(plant.set_load_kg(-0.1).is_err() && plant.set_load_kg(f64::NAN).is_err());
}

#[test]
fn the_pump_grips_its_object_and_releases_it() {
    let mut plant = SimPlant::new(PlantConfig::default(), 5).unwrap();
    plant.set_pump_object_kg(0.02).unwrap();
    plant.set_pump(true).unwrap();
    assert_eq!(plant.carried_kg(), 0.02);
    plant.outputs_off().unwrap();
    assert_eq!(plant.carried_kg(), 0.0);
}

#[test]
fn tracked_tip_follows_the_true_rod() {
    let mut plant = SimPlant::new(PlantConfig::default(), 6).unwrap();
    plant.set_duties([0.0, 0.45, 0.0]).unwrap();
    plant.wait_until(40.0).unwrap();
    let m = plant.read().unwrap();
    let tip = m.tracked_tip_m.unwrap();
    let truth = plant.state().tip_m;
    let d =
        ((tip[0] - truth[0]).powi(2) + (tip[1] - truth[1]).powi(2) + (tip[2] - truth[2]).powi(2))
            .sqrt();
    assert!(d < 0.002, "tracker {tip:?} vs true {truth:?}");
    // Tendon 2 sits at 120 degrees: the tip moves toward (cos 120, sin 120).
    assert!(truth[0] < -0.005 && truth[1] > 0.01, "{truth:?}");
}

#[test]
fn same_seed_same_bytes_other_seed_other_bytes() {
    let run = |seed: u64| {
        let mut plant = SimPlant::new(PlantConfig::default(), seed).unwrap();
        let mut out = String::new();
        for k in 1..=500 {
            let d = 0.3 + 0.2 * (f64::from(k) * 0.02).sin();
            plant.set_duties([d, 0.1, 0.0]).unwrap();
            plant.wait_until(f64::from(k) * 0.02).unwrap();
            let m = plant.read().unwrap();
            out += &format!(
                "{:?} {:?} {:?}\n",
                m.tensions_n,
                m.tracked_tip_m,
                plant.raw_counts()
            );
        }
        out
    };
    assert_eq!(run(11), run(11));
    assert_ne!(run(11), run(12));
}

#[test]
fn stress_shift_makes_a_partly_heated_spring_yield_more_under_load() {
    let with = PlantConfig::default();
    let mut without = PlantConfig::default();
    without.sma.stress_shift_k_per_n = 0.0;
    // Two springs heated from cold at the same duty, one with 50 g hanging from the start.
    let stretch = |c: &PlantConfig| {
        let unloaded = hanging_extensions_m(c, 0.35, &[0.0], 120.0).unwrap()[0];
        let loaded = hanging_extensions_m(c, 0.35, &[0.05], 120.0).unwrap()[0];
        loaded - unloaded
    };
    let (a, b) = (stretch(&with), stretch(&without));
    assert!(
        a > b + 0.5e-3,
        "50 g at duty 0.35: {:.2} mm with the stress shift, {:.2} mm without",
        a * 1e3,
        b * 1e3
    );
}

#[test]
fn the_same_duty_holds_different_tensions_after_heating_and_after_cooling() {
    // Hysteresis on the robot: approach duty 0.35 from cold and from a hot spring.
    let settle = |start_duty: f64| {
        let mut plant = SimPlant::new(PlantConfig::default(), 8).unwrap();
        plant.set_duties([start_duty, 0.0, 0.0]).unwrap();
        plant.wait_until(60.0).unwrap();
        plant.set_duties([0.35, 0.0, 0.0]).unwrap();
        plant.wait_until(180.0).unwrap();
        plant.state().forces_n[0]
    };
    let from_cold = settle(0.0);
    let from_hot = settle(0.6);
    assert!(
        from_hot > from_cold + 0.3,
        "duty 0.35 holds {from_cold:.3} N after heating and {from_hot:.3} N after cooling"
    );
}
