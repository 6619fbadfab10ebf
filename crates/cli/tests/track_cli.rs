//! `smarod track` end to end on the simulated plant.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::process::{Command, Output};

fn smarod(dir: &std::path::Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_smarod"))
        .current_dir(dir)
        .args(args)
        .output()
        .expect("run smarod")
}

#[test]
fn track_json_has_the_documented_keys_and_leaves_a_log_that_plots() {
    let dir = tempfile::tempdir().unwrap();
    let out = smarod(
        dir.path(),
        &[
            "track",
            "--trajectory",
            "circle",
            "--max-speed-mm-s",
            "4",
            "--json",
            "--log",
            "run.mcap",
        ],
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    for key in [
        "max_error_pct",
        "mean_error_pct",
        "max_error_est_pct",
        "mean_error_est_pct",
        "points",
        "plant_time_s",
        "log",
        "lead_in_s",
        "settled",
        "slowed_down_s",
        "slowest_rate",
        "coverage_2sigma_unchecked",
        "sense_bound_scale",
    ] {
        assert!(v.get(key).is_some(), "missing {key}");
    }
    assert_eq!(v["status"], "completed");
    // The simulator has a tracker: the true-tip error is reported, and it is a real error
    // (the plant is not the controller's model). At 4 mm/s, five times the default speed, the
    // springs cannot follow: the drawing slows down for them as much as it may (half its own
    // 32.6 s), and docs/results.md gives 10.91 / 3.40 % of L (seed 0), held here at + 10 %.
    let (max_true, mean_true) = (
        v["max_error_pct"].as_f64().unwrap(),
        v["mean_error_pct"].as_f64().unwrap(),
    );
    assert!(max_true > 0.1 && max_true <= 10.91 * 1.1, "{max_true}");
    assert!(mean_true <= 3.40 * 1.1, "{mean_true}");
    let slowed = v["slowed_down_s"].as_f64().unwrap();
    assert!(slowed > 10.0 && slowed <= 16.4, "slowed down {slowed} s");
    assert!(v["slowest_rate"].as_f64().unwrap() < 1.0);
    // The simulator has a tracker, so the run calibrated the model first, on the drawing's
    // own poses: the fit explains the tracked tips better than the nominal model (measured
    // 0.53 -> 0.39 mm), and finds friction. Its μ is the continuous model's compromise for a
    // disk robot with friction at every hole (measured 0.028 here, on the plant's 0.12), not
    // the plant's coefficient; on the old fixed ring of poses it was 0.057 and the residual
    // halved (0.99 -> 0.44 mm on the heart), which this test asserted before.
    let cal = &v["calibration"];
    let (before, after) = (
        cal["rms_before_mm"].as_f64().unwrap(),
        cal["rms_after_mm"].as_f64().unwrap(),
    );
    assert!(after < 0.85 * before, "{before} -> {after}");
    let mu = cal["friction_mu"].as_f64().unwrap();
    assert!((0.01..0.2).contains(&mu), "{mu}");
    assert!(dir.path().join("run.mcap").exists());
    let plot = smarod(dir.path(), &["plot", "run.mcap", "-o", "run.svg"]);
    assert!(
        plot.status.success(),
        "{}",
        String::from_utf8_lossy(&plot.stderr)
    );
    assert!(
        std::fs::read_to_string(dir.path().join("run.svg"))
            .unwrap()
            .contains("<svg")
    );
}

#[test]
fn same_seed_gives_the_same_track_output() {
    let dir = tempfile::tempdir().unwrap();
    let args = [
        "track",
        "--trajectory",
        "t",
        "--max-speed-mm-s",
        "6",
        "--json",
        "--no-log",
        "--seed",
        "3",
    ];
    let a = smarod(dir.path(), &args);
    let b = smarod(dir.path(), &args);
    assert!(a.status.success());
    assert_eq!(a.stdout, b.stdout);
}

#[test]
fn a_trajectory_with_an_unreachable_point_is_refused_before_the_run() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("far.csv"),
        "x_mm,y_mm\n0,0\n10,0\n150,0\n20,0\n",
    )
    .unwrap();
    let out = smarod(
        dir.path(),
        &["track", "--trajectory", "far.csv", "--no-log"],
    );
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("#2") && err.contains("150.00"), "{err}");
    assert!(out.stdout.is_empty(), "nothing ran");
}

#[test]
fn bad_track_options_exit_2() {
    let dir = tempfile::tempdir().unwrap();
    for args in [
        &["track", "--trajectory", "nosuch"][..],
        &["track", "--trajectory", "heart", "--max-speed-mm-s", "-1"][..],
        &["track", "--trajectory", "heart", "--load-g", "900"][..],
    ] {
        let out = smarod(dir.path(), args);
        assert_eq!(out.status.code(), Some(2), "{args:?}");
        assert_eq!(
            String::from_utf8_lossy(&out.stderr).trim().lines().count(),
            1
        );
    }
}
