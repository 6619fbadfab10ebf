//! Identification from an MCAP run log written by the controller's `RunLog`.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use smarod_controller::StatusFlags;
use smarod_controller::log::{CycleRecord, LogOptions, RunLog, RunStatus, read_log};
use smarod_cosserat::{Friction, Gravity, Robot};
use smarod_estimation::from_log::samples_from_log;
use smarod_estimation::identify::{IdentifyOptions, identify};
use smarod_estimation::synth::{ExperimentDesign, identification_samples};

#[test]
fn a_logged_run_with_true_tips_identifies_the_robot() {
    let mut truth = Robot::paper();
    truth.rod.youngs_modulus_pa = 70.0e9;
    truth.friction = Friction::Capstan { mu: 0.08 };
    truth.tip_mass_offset_kg = 0.003;
    // The hanging part of the default design (a run log has one gravity).
    let design = ExperimentDesign {
        loads: vec![([0.0, 0.0, 1.0], vec![0.0, 0.020, 0.050, 0.100])],
        moments_nm: vec![0.004, 0.008, 0.012, 0.016],
        ..ExperimentDesign::default()
    };
    let samples = identification_samples(&truth, &design, 0.2e-3, 3).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.mcap");
    let mut log = RunLog::create(&path, &serde_json::json!({}), LogOptions::default()).unwrap();
    for (i, s) in samples.iter().enumerate() {
        log.write_cycle(&CycleRecord {
            time_s: i as f64 * 0.05,
            desired_n: s.tensions_n,
            measured_n: s.tensions_n,
            status: StatusFlags::default(),
            duties: [0.0; 3],
            fan_duty: None,
            reference_tip_m: s.tip_m,
            reference_label: None,
            lead_in: false,
            estimated_tip_m: s.tip_m,
            true_tip_m: Some(s.tip_m),
            load_kg: s.load_kg,
            load_sigma_kg: None,
            true_load_kg: None,
            backbone_m: &[[0.0; 3]; 2],
            sigma: None,
        })
        .unwrap();
    }
    log.finish(RunStatus::Completed, &serde_json::json!({}))
        .unwrap();
    let data = read_log(&path).unwrap();
    let back = samples_from_log(&data, Gravity::HANGING, 1000).unwrap();
    assert_eq!(back.len(), samples.len());
    assert_eq!(back[5].tensions_n, samples[5].tensions_n);
    assert_eq!(back[5].load_kg, samples[5].load_kg);
    let fit = identify(&Robot::paper(), &back, IdentifyOptions::default()).unwrap();
    println!("{fit:?}");
    // Hanging-only data: E and the tip mass trade off (see the identify tests), so they are
    // checked against their own intervals; μ is well determined.
    let e = fit.youngs_modulus_pa;
    assert!((e.value - 70.0e9).abs() < 3.0 * e.std_error, "{e:?}");
    assert!(e.std_error / e.value < 0.02);
    assert!((fit.friction_mu.value - 0.08).abs() < 0.01);
    assert!((fit.tip_mass_offset_kg.value - 0.003).abs() < 3.0 * fit.tip_mass_offset_kg.std_error);
    // Subsampling keeps the requested count, spread over the run.
    let few = samples_from_log(&data, Gravity::HANGING, 40).unwrap();
    assert_eq!(few.len(), 40);
    assert!(few.last().unwrap().line > samples.len() * 9 / 10);
}

#[test]
fn a_log_without_tracked_tips_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.mcap");
    let mut log = RunLog::create(&path, &serde_json::json!({}), LogOptions::default()).unwrap();
    log.write_cycle(&CycleRecord {
        time_s: 0.0,
        desired_n: [1.0, 0.0, 0.0],
        measured_n: [1.0, 0.0, 0.0],
        status: StatusFlags::default(),
        duties: [0.0; 3],
        fan_duty: None,
        reference_tip_m: [0.0, 0.0, 0.12],
        reference_label: None,
        lead_in: false,
        estimated_tip_m: [0.0, 0.0, 0.12],
        true_tip_m: None,
        load_kg: 0.0,
        load_sigma_kg: None,
        true_load_kg: None,
        backbone_m: &[[0.0; 3]; 2],
        sigma: None,
    })
    .unwrap();
    log.finish(RunStatus::Completed, &serde_json::json!({}))
        .unwrap();
    let e = samples_from_log(&read_log(&path).unwrap(), Gravity::HANGING, 100).unwrap_err();
    assert!(e.to_string().contains("no /tip/true"), "{e}");
}

/// A run whose load changed under the controller (a load profile with an online estimate or a
/// held belief): the samples carry the plant's load from `/load/true`, not the load the
/// controller used.
#[test]
fn a_log_with_the_plants_own_load_gives_that_load_to_the_samples() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.mcap");
    let mut log = RunLog::create(&path, &serde_json::json!({}), LogOptions::default()).unwrap();
    let true_kg = |i: usize| if i < 10 { 0.0 } else { 0.02 };
    for i in 0..20 {
        log.write_cycle(&CycleRecord {
            time_s: i as f64 * 0.02,
            desired_n: [1.0, 0.5, 0.5],
            measured_n: [1.0, 0.5, 0.5],
            status: StatusFlags::default(),
            duties: [0.0; 3],
            fan_duty: None,
            reference_tip_m: [0.0, 0.0, 0.12],
            reference_label: None,
            lead_in: false,
            estimated_tip_m: [0.0, 0.0, 0.12],
            true_tip_m: Some([0.001, 0.0, 0.119]),
            // The controller held 0 g the whole run.
            load_kg: 0.0,
            load_sigma_kg: None,
            true_load_kg: Some(true_kg(i)),
            backbone_m: &[[0.0; 3]; 2],
            sigma: None,
        })
        .unwrap();
    }
    log.finish(RunStatus::Completed, &serde_json::json!({}))
        .unwrap();
    let back = samples_from_log(&read_log(&path).unwrap(), Gravity::HANGING, 100).unwrap();
    assert_eq!(back.len(), 20);
    for (i, s) in back.iter().enumerate() {
        assert_eq!(s.load_kg, true_kg(i), "cycle {i}");
    }
}
