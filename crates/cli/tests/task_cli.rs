//! `smarod task pick-and-track` on the default simulated plant: identified unloaded, the object
//! gripped by the pump and weighed from the tensions alone, the drawing tracked carrying it.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::process::Command;

fn smarod(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_smarod"))
        .args(args)
        .output()
        .expect("run smarod")
}

/// docs/results.md: square with a 20 g object weighed 20.38 ± 0.58 g, tracked 2.55 / 0.67 % of L
/// (estimated 2.15 / 0.39 %), each held here at its stated tolerance. The
/// bar is the issue's: within 1.25 × `smarod track --load-g 20` (told the load and calibrated
/// with it on; README 2.36 / 0.57 %), and the weighing within the tensions-only goal of ±5 g.
#[test]
fn pick_and_track_weighs_the_object_and_tracks_the_square_carrying_it() {
    let out = smarod(&[
        "task",
        "pick-and-track",
        "--trajectory",
        "square",
        "--object-g",
        "20",
        "--no-log",
        "--json",
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let f = |k: &str| v[k].as_f64().unwrap_or(f64::NAN);
    assert_eq!(v["status"], "completed");
    assert_eq!(v["identified_here"], true);
    assert!(v["identification"]["youngs_modulus_pa"].as_f64().unwrap() > 1e10);
    assert_eq!(f("object_g"), 20.0);
    // The bars: the tensions-only goal and 1.25 × the told-the-load run.
    assert!((f("weighed_g") - 20.0).abs() <= 5.0, "{v}");
    assert!(f("max_error_pct") <= 1.25 * 2.36, "{v}");
    assert!(f("mean_error_pct") <= 1.25 * 0.57, "{v}");
    assert!(f("mean_error_est_pct") <= 1.25 * f("mean_error_pct"), "{v}");
    // The documented numbers (seed 0, deterministic): the weighing within 0.1 g of its
    // value, its σ and the tracking errors at + 10 %.
    assert!((f("weighed_g") - 20.38).abs() <= 0.1, "{v}");
    assert!((f("weighed_sigma_g") - 0.58).abs() <= 0.058, "{v}");
    for (key, doc) in [
        ("max_error_pct", 2.55),
        ("mean_error_pct", 0.67),
        ("max_error_est_pct", 2.15),
        ("mean_error_est_pct", 0.39),
    ] {
        assert!(
            f(key) <= doc * 1.1,
            "{key} {} above {doc} + 10 %: {v}",
            f(key)
        );
    }
}

#[test]
fn pick_and_track_refuses_bad_input_with_exit_2() {
    for (args, needle) in [
        (vec!["--object-g", "-3"], "--object-g -3"),
        (vec!["--object-g", "500"], "--object-g 500"),
        (vec!["--robot", "/nonexistent/robot.toml"], "--robot"),
        (vec!["--trajectory", "nope.csv"], "nope.csv"),
        (
            vec!["--load-profile", "0:5,30:10"],
            "--load-profile starts at 5 g: on the task a profile is carried besides the object",
        ),
        (
            vec!["--object-g", "200", "--load-profile", "0:0,30:310.5"],
            "--load-profile reaches 510.5 g with the 200 g object: the plant carries at most 500 g",
        ),
        (
            vec!["--load-profile", "0:0,30:10", "--online-load"],
            "--spring-stiffness-n-per-m is missing: the online load estimate needs",
        ),
    ] {
        let mut all = vec!["task", "pick-and-track", "--no-log"];
        all.extend(args);
        let out = smarod(&all);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{all:?}: {err}");
        assert!(err.contains(needle), "{all:?}: {err}");
        assert_eq!(err.trim_end().lines().count(), 1, "{all:?}: {err}");
    }
}
