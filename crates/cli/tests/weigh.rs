//! `smarod weigh` on the simulated plant, through the real binary.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::process::{Command, Output};

fn smarod(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_smarod"))
        .args(args)
        .output()
        .expect("run smarod")
}

/// A shorter routine than the default, to keep the suite fast (the plant steps at 10 ms).
const QUICK: [&str; 4] = ["--settle-s", "120", "--record-s", "4"];

#[test]
fn weigh_json_reports_the_estimate_and_is_reproducible_for_a_seed() {
    let mut args = vec!["weigh", "--load-g", "10", "--seed", "3", "--json"];
    args.extend_from_slice(&QUICK);
    let a = smarod(&args);
    assert!(a.status.success(), "{}", String::from_utf8_lossy(&a.stderr));
    let b = smarod(&args);
    assert_eq!(a.stdout, b.stdout, "same seed, same bytes");
    let v: serde_json::Value = serde_json::from_slice(&a.stdout).unwrap();
    assert_eq!(v["backend"], "simulation");
    assert_eq!(v["true_load_g"].as_f64().unwrap(), 10.0);
    let status = v["status"].as_str().unwrap();
    assert!(
        ["ok", "unexplained", "over_range", "not_observable"].contains(&status),
        "{status}"
    );
    if status == "ok" {
        assert!(v["estimated_load_g"].as_f64().unwrap().is_finite());
        assert!(v["uncertainty_g"].as_f64().unwrap() > 0.0);
        assert!(v["observation"].is_string());
    } else {
        assert!(v["estimated_load_g"].is_null());
        assert!(v["message"].is_string());
    }
    assert_eq!(v["spring_stiffness_n_per_m"].as_array().unwrap().len(), 3);
    assert_eq!(v["spring_stiffness_source"], "calibrated");
}

#[test]
fn weigh_refuses_bad_input_with_exit_2() {
    for (args, needle) in [
        (
            vec!["weigh", "--load-g", "600"],
            "--load-g 600 is out of range",
        ),
        (vec!["weigh", "--duties", "1.5,0,0"], "duty 1.5 of spring 1"),
        (vec!["weigh", "--calibration-g", "0"], "--calibration-g 0"),
        (vec!["weigh", "--settle-s", "-1"], "--settle-s -1"),
    ] {
        let out = smarod(&args);
        assert_eq!(out.status.code(), Some(2), "{args:?}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(needle), "{args:?}: {err}");
    }
}

fn track(extra: &[&str]) -> serde_json::Value {
    let mut args = vec![
        "track",
        "--trajectory",
        "circle",
        "--load-g",
        "10",
        "--no-log",
        "--json",
        // The pre-run calibration fits the carried load into the tip mass, which would hide
        // what the controller believes about the load: compare the believed loads alone.
        "--calibrate",
        "off",
    ];
    args.extend_from_slice(extra);
    let out = smarod(&args);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

#[test]
fn track_adapt_on_the_disk_plant_stops_before_tracking_when_no_load_explains_the_readings() {
    // KNOWN REGRESSION, open (issue 12): on the discrete-disk plant the model-based weighing
    // behind --adapt finds no load that explains the readings (measured: misfit 32.7, limit
    // 5.0, best fit 5.8 g for a true 10 g). Until weighing works there, --adapt must refuse
    // to track on a guess: exit 1 with the reason, nothing tracked.
    let out = smarod(&[
        "track",
        "--trajectory",
        "circle",
        "--load-g",
        "10",
        "--no-log",
        "--json",
        "--calibrate",
        "off",
        "--adapt",
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("no load explains these readings"), "{err}");
    assert!(out.stdout.is_empty());
    // Knowing the load still beats assuming none.
    let none = track(&["--assume-load-g", "0"]);
    let truth = track(&[]);
    let mean = |v: &serde_json::Value| v["mean_error_pct"].as_f64().unwrap();
    assert!(
        mean(&truth) < 0.5 * mean(&none),
        "{} vs {}",
        mean(&truth),
        mean(&none)
    );
}
