//! `smarod identify` and `--robot` on the real binary.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use smarod_cosserat::{Friction, Robot};
use smarod_estimation::identify::samples_to_csv;
use smarod_estimation::synth::{ExperimentDesign, identification_samples};
use std::path::PathBuf;
use std::process::{Command, Output};

fn smarod(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_smarod"))
        .args(args)
        .output()
        .expect("run smarod")
}

fn json(out: &Output) -> serde_json::Value {
    serde_json::from_slice(&out.stdout).expect("one JSON object on stdout")
}

fn temp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("smarod-identify-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

fn model_samples(path: &PathBuf) {
    let mut truth = Robot::paper();
    truth.rod.youngs_modulus_pa = 70.0e9;
    truth.friction = Friction::Capstan { mu: 0.08 };
    truth.tip_mass_offset_kg = 0.003;
    let s = identification_samples(&truth, &ExperimentDesign::default(), 0.2e-3, 21).unwrap();
    std::fs::write(path, samples_to_csv(&s)).unwrap();
}

#[test]
fn identify_json_recovers_the_hidden_robot_and_writes_a_file_fk_reads() {
    let data = temp("samples.csv");
    let robot = temp("robot.toml");
    model_samples(&data);
    let out = smarod(&[
        "identify",
        "--data",
        data.to_str().unwrap(),
        "--write",
        robot.to_str().unwrap(),
        "--json",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v = json(&out);
    let e = v["youngs_modulus_pa"].as_f64().unwrap();
    assert!((e / 70.0e9 - 1.0).abs() < 0.01, "{e}");
    assert!((v["tip_mass_offset_g"].as_f64().unwrap() - 3.0).abs() < 0.2);
    assert!((v["friction_mu"].as_f64().unwrap() - 0.08).abs() < 0.01);
    assert!((v["rms_residual_mm"].as_f64().unwrap() - 0.2).abs() < 0.03);
    assert_eq!(v["samples"].as_u64().unwrap(), 168);
    let ci = v["confidence_intervals"]["friction_mu"].as_array().unwrap();
    assert!(ci[0].as_f64().unwrap() < ci[1].as_f64().unwrap());
    assert!(v["spring_stiffness_n_per_m"].is_null());

    // fk with the written robot: the softer, heavier, frictional rod bends differently, and an
    // explicit --mu overrides the file's friction.
    let fk = |extra: &[&str]| {
        let mut a = vec!["fk", "--tensions", "1.5,0,0", "--json"];
        a.extend_from_slice(extra);
        let out = smarod(&a);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        json(&out)["tip_mm"][0].as_f64().unwrap()
    };
    let paper = fk(&[]);
    let fitted = fk(&["--robot", robot.to_str().unwrap()]);
    let fitted_no_mu = fk(&["--robot", robot.to_str().unwrap(), "--mu", "0"]);
    assert!((fitted - paper).abs() > 0.5, "{paper} {fitted}");
    assert!(
        fitted_no_mu > fitted,
        "friction lowers the bend: {fitted_no_mu} {fitted}"
    );
    // ik accepts it too.
    let out = smarod(&[
        "ik",
        "--target-mm",
        "30,0",
        "--robot",
        robot.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn a_bad_sample_file_exits_2_naming_the_line() {
    let data = temp("bad.csv");
    std::fs::write(
        &data,
        "f1_n,f2_n,f3_n,load_g,tip_x_mm,tip_y_mm,tip_z_mm\n1,0,0,0,30,0,110\n1,0,0,0,30,nan,110\n",
    )
    .unwrap();
    let out = smarod(&["identify", "--data", data.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("line 3: tip_y_mm = nan"), "{err}");

    std::fs::write(&data, "f1_n,f2_n,f3_n,load_g,tip_x_mm,tip_y_mm\n").unwrap();
    let out = smarod(&["identify", "--data", data.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("line 1: header lacks column(s) tip_z_mm")
    );

    std::fs::write(
        &data,
        "f1_n,f2_n,f3_n,load_g,tip_x_mm,tip_y_mm,tip_z_mm\n1,0,0,0,30,0,110\n",
    )
    .unwrap();
    let out = smarod(&["identify", "--data", data.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("1 samples (last on line 2) are fewer than needed to fit 3"),
        "{err}"
    );
}

#[test]
fn a_bad_robot_file_exits_2() {
    let robot = temp("typo.toml");
    std::fs::write(&robot, "[friction]\nmuu = 0.1\n").unwrap();
    let out = smarod(&[
        "fk",
        "--tensions",
        "1,0,0",
        "--robot",
        robot.to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("muu"));
}

#[test]
fn identify_reads_a_run_log() {
    use smarod_controller::StatusFlags;
    use smarod_controller::log::{CycleRecord, LogOptions, RunLog, RunStatus};
    let mut truth = Robot::paper();
    truth.friction = Friction::Capstan { mu: 0.1 };
    let design = ExperimentDesign {
        loads: vec![([0.0, 0.0, 1.0], vec![0.0, 0.05])],
        ..ExperimentDesign::default()
    };
    let samples = identification_samples(&truth, &design, 0.2e-3, 8).unwrap();
    let path = temp("run.mcap");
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
    let out = smarod(&["identify", "--from-log", path.to_str().unwrap(), "--json"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v = json(&out);
    assert_eq!(v["samples"].as_u64().unwrap(), samples.len() as u64);
    assert!((v["friction_mu"].as_f64().unwrap() - 0.1).abs() < 0.01);
    let out = smarod(&["identify", "--from-log", "/nonexistent.mcap"]);
    assert_eq!(out.status.code(), Some(2));
}

fn table3() -> &'static str {
    concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../docs/data/table3-samples.csv"
    )
}

#[test]
fn the_papers_table3_gives_a_tip_mass_with_e_held() {
    // No tension: μ cannot show, so it is held with a warning instead of failing the fit.
    let out = smarod(&[
        "identify",
        "--data",
        table3(),
        "--gravity",
        "-1,0,0",
        "--fix",
        "youngs_modulus_pa=77.59e9",
        "--json",
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(
        err.contains("warning: friction_mu is not identifiable"),
        "{err}"
    );
    let v = json(&out);
    assert_eq!(v["youngs_modulus_pa"].as_f64().unwrap(), 77.59e9);
    assert_eq!(v["held"]["youngs_modulus_pa"], "fixed");
    assert_eq!(v["held"]["friction_mu"], "not identifiable");
    let m = v["tip_mass_offset_g"].as_f64().unwrap();
    let ci = v["confidence_intervals"]["tip_mass_offset_g"]
        .as_array()
        .unwrap();
    // The model sags too little at 0 g (README's Table 3): the fit adds mass at the tip.
    assert!(m > 0.5 && m < 10.0, "{v}");
    assert!(
        ci[0].as_f64().unwrap() < m && m < ci[1].as_f64().unwrap(),
        "{v}"
    );
    // Better than the paper's parameters with no tip mass (3.06 mm mean error there).
    assert!(v["rms_residual_mm"].as_f64().unwrap() < 2.0, "{v}");
}

#[test]
fn fixed_parameters_are_held_exactly_and_the_rest_fitted() {
    let data = temp("fix.csv");
    model_samples(&data);
    let out = smarod(&[
        "identify",
        "--data",
        data.to_str().unwrap(),
        "--fix",
        "friction_mu=0",
        "--fix",
        "youngs_modulus_pa=77.59e9",
        "--json",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v = json(&out);
    assert_eq!(v["friction_mu"].as_f64().unwrap(), 0.0);
    assert_eq!(v["youngs_modulus_pa"].as_f64().unwrap(), 77.59e9);
    assert_eq!(v["held"]["friction_mu"], "fixed");
    assert!(v["held"].get("tip_mass_offset_g").is_none(), "{v}");
    // Only the tip mass moved: its interval is a real one.
    let ci = v["confidence_intervals"]["tip_mass_offset_g"]
        .as_array()
        .unwrap();
    assert!(ci[1].as_f64().unwrap() > ci[0].as_f64().unwrap(), "{v}");
}

#[test]
fn a_cut_log_is_read_with_a_warning() {
    use smarod_controller::StatusFlags;
    use smarod_controller::log::{CycleRecord, LogOptions, RunLog, RunStatus};
    let samples =
        identification_samples(&Robot::paper(), &ExperimentDesign::default(), 0.2e-3, 3).unwrap();
    let path = temp("cut.mcap");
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
    // Cut the footer and summary off, as SIGKILL would.
    let bytes = std::fs::read(&path).unwrap();
    std::fs::write(&path, &bytes[..bytes.len() * 9 / 10]).unwrap();
    let out = smarod(&["identify", "--from-log", path.to_str().unwrap(), "--json"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("is cut short"), "{err}");
    if out.status.success() {
        assert!(json(&out)["samples"].as_u64().unwrap() > 0);
    }
}
