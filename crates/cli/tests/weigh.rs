//! `smarod weigh` on the simulated plant, through the real binary.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::process::{Command, Output};

fn smarod(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_smarod"))
        .args(args)
        .output()
        .expect("run smarod")
}

/// A shorter routine than the default, to keep the suite fast (the plant steps at 20 ms): a
/// 4-mass scale calibration, 120 s settling, 4 s records.
const QUICK: [&str; 6] = [
    "--settle-s",
    "120",
    "--record-s",
    "4",
    "--scale-g",
    "10,30,60,100",
];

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
    assert_eq!(v["status"], "ok", "{v}");
    assert_eq!(v["evidence"], "tracker");
    assert!(v["uncertainty_g"].as_f64().unwrap() > 0.0);
    assert!(v["error_g"].as_f64().unwrap().abs() < 2.0, "{v}");
    // The tensions-only estimate is reported beside the tracker's.
    assert_eq!(v["tensions_only"]["observation"], "tensions", "{v}");
    assert!(
        v["tensions_only"]["error_g"].as_f64().unwrap().abs() < 5.0,
        "{v}"
    );
    // The scale calibration is logged: every mass twice, its mean response and spread.
    let knots = v["scale"]["knots"].as_array().unwrap();
    assert_eq!(knots.len(), 4);
    assert!(knots.iter().all(|k| k["repeats"] == 2));
    assert_eq!(v["weighings"].as_array().unwrap().len(), 1);
    // Tensions only: no tracker used anywhere, no tensions_only twin.
    let mut t = args.clone();
    t.push("--tensions-only");
    let out = smarod(&t);
    assert!(out.status.success());
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["evidence"], "tensions");
    assert_eq!(v["observation"], "tensions");
    assert!(v["tensions_only"].is_null());
}

#[test]
fn loads_in_any_order_on_one_plant_are_weighed_within_2_g_with_the_tracker() {
    // Heavy after light and light after heavy, on one plant after one calibration, with the
    // default routine (7 masses × 2 passes): the first of docs/results.md's three orders of
    // nine loads, on each of its seeds 0–3 (about 25 s of CPU each). Seed 2 is where the tip's
    // motion alone read 100 g right after 0 g as 102.04 g (the hot spring's draft-driven
    // transformation during the grasp, docs/load-and-identify.md); the tip read together with
    // the tensions gives +0.39 g there. The worst over the three orders with the bend pose,
    // 1.54 g (tracker, seed 3) and 2.24 g (tensions only, seed 2), are this order's; both are
    // held at + 10 %, inside the bars of ±2 g and ±5 g.
    const TRACKER_WORST_G: f64 = 1.54;
    const TENSIONS_WORST_G: f64 = 2.24;
    let runs: Vec<_> = ["0", "1", "2", "3"]
        .into_iter()
        .map(|seed| {
            std::thread::spawn(move || {
                smarod(&[
                    "weigh",
                    "--load-g",
                    "95,7,61,0,100,20,50,33,80",
                    "--seed",
                    seed,
                    "--json",
                ])
            })
        })
        .collect();
    let (mut tracker_worst, mut tensions_worst) = (0.0f64, 0.0f64);
    for run in runs {
        let out = run.join().unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        let ws = v["weighings"].as_array().unwrap();
        assert_eq!(ws.len(), 9);
        for w in ws {
            assert_eq!(w["status"], "ok", "{w}");
            let err = w["error_g"].as_f64().unwrap();
            assert!(err.abs() <= 2.0, "tracker, seed {}: {w}", v["seed"]);
            tracker_worst = tracker_worst.max(err.abs());
            let t = &w["tensions_only"];
            assert_eq!(t["status"], "ok", "{w}");
            let err = t["error_g"].as_f64().unwrap();
            assert!(err.abs() <= 5.0, "tensions, seed {}: {w}", v["seed"]);
            tensions_worst = tensions_worst.max(err.abs());
        }
    }
    assert!(
        tracker_worst <= TRACKER_WORST_G * 1.1,
        "tracker worst {tracker_worst} g, documented {TRACKER_WORST_G} g"
    );
    assert!(
        tensions_worst <= TENSIONS_WORST_G * 1.1,
        "tensions-only worst {tensions_worst} g, documented {TENSIONS_WORST_G} g"
    );
}

#[test]
fn the_bend_pose_weighs_within_2_g_with_the_tracker_in_a_cold_and_a_warm_room() {
    // docs/load-and-identify.md "In any room": seed 2, where the fixed duties missed the
    // tracker's ±2 g at 15 °C (3.00 g), in the coldest and the warmest room (two runs, one a
    // core: the rest of that table is one measurement each). Every tracker weighing within
    // ±2 g; the tensions-only worst of each run at + 10 % of the documented one (35 °C seed 2
    // is the documented miss of the ±5 g goal).
    let dir = tempfile::tempdir().unwrap();
    let runs: Vec<_> = [(15, "2", 1.86), (35, "2", 7.44)]
        .into_iter()
        .map(|(room, seed, tensions_worst_g)| {
            let config = dir.path().join(format!("p{room}_{seed}.toml"));
            std::fs::write(&config, format!("[thermal]\nambient_c = {room}.0\n")).unwrap();
            let handle = std::thread::spawn(move || {
                smarod(&[
                    "weigh",
                    "--load-g",
                    "95,7,61,0,100",
                    "--seed",
                    seed,
                    "--plant-config",
                    config.to_str().unwrap(),
                    "--json",
                ])
            });
            (room, seed, tensions_worst_g, handle)
        })
        .collect();
    let mut duty_at = std::collections::BTreeMap::new();
    for (room, seed, tensions_worst_g, run) in runs {
        let out = run.join().unwrap();
        assert!(
            out.status.success(),
            "{room} °C seed {seed}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        let pose = &v["pose_search"];
        assert!(
            (pose["bend_n"].as_f64().unwrap() - smarod_jobs::DEFAULT_BEND_N).abs() <= 0.05,
            "{pose}"
        );
        duty_at.insert((room, seed), v["duties"][0].as_f64().unwrap());
        let mut worst: f64 = 0.0;
        for w in v["weighings"].as_array().unwrap() {
            assert_eq!(w["status"], "ok", "{room} °C seed {seed}: {w}");
            let err = w["error_g"].as_f64().unwrap();
            assert!(err.abs() <= 2.0, "tracker, {room} °C seed {seed}: {w}");
            let t = &w["tensions_only"];
            assert_eq!(t["status"], "ok", "{room} °C seed {seed}: {w}");
            worst = worst.max(t["error_g"].as_f64().unwrap().abs());
        }
        assert!(
            worst <= tensions_worst_g * 1.1,
            "tensions only, {room} °C seed {seed}: worst {worst} g, documented {tensions_worst_g} g"
        );
    }
    // The colder room needs more heat for the same bend.
    assert!(
        duty_at[&(15, "2")] > duty_at[&(35, "2")] + 0.1,
        "{duty_at:?}"
    );
}

#[test]
fn a_saved_scale_calibration_is_reused_on_the_same_plant_and_refused_on_another() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("scale.json");
    let file_s = file.to_str().unwrap();
    let mut args = vec!["weigh", "--load-g", "30", "--seed", "3", "--json"];
    args.extend_from_slice(&QUICK);
    args.extend_from_slice(&["--scale-file", file_s]);
    let first = smarod(&args);
    assert!(
        first.status.success(),
        "{}",
        String::from_utf8_lossy(&first.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&first.stdout).unwrap();
    assert_eq!(v["scale"]["reused"], false, "{v}");
    let on = v["scale"]["measured_on"].as_str().unwrap().to_string();
    assert!(on.contains("seed 3") && on.contains("built-in"), "{on}");
    assert!(file.exists());
    // Reused: the same scale, no calibration grasps, the same knots.
    let again = smarod(&args);
    assert!(
        again.status.success(),
        "{}",
        String::from_utf8_lossy(&again.stderr)
    );
    let w: serde_json::Value = serde_json::from_slice(&again.stdout).unwrap();
    assert_eq!(w["scale"]["reused"], true, "{w}");
    assert_eq!(w["scale"]["measured_on"], v["scale"]["measured_on"]);
    assert_eq!(w["scale"]["knots"], v["scale"]["knots"]);
    assert_eq!(w["status"], "ok", "{w}");
    // Another seed (another robot), another routine, not a calibration: refused, exit 2.
    let mut other = args.clone();
    other[4] = "4";
    let mut slower = args.clone();
    slower[7] = "100";
    let junk = dir.path().join("junk.json");
    std::fs::write(&junk, "{}").unwrap();
    let mut garbage = args.clone();
    let last = garbage.len() - 1;
    garbage[last] = junk.to_str().unwrap();
    // A file of format 1 (fixed duties, before the bend pose): refused, saying why.
    let old = dir.path().join("format1.json");
    let text = std::fs::read_to_string(&file).unwrap();
    let mut record: serde_json::Value = serde_json::from_str(&text).unwrap();
    assert_eq!(record["format"], 2);
    record["format"] = 1.into();
    std::fs::write(&old, record.to_string()).unwrap();
    let mut older = args.clone();
    older[last] = old.to_str().unwrap();
    // Another pose: the same bend tension asked as fixed duties.
    let mut fixed = args.clone();
    fixed.extend_from_slice(&["--duties", "0.5,0.1,0.1"]);
    for (a, needle) in [
        (other, "was measured on simulation, seed 3"),
        (slower, "settle_s: 120.0"),
        (garbage, "not a scale calibration"),
        (older, "format 1 (this version reads 2"),
        (fixed, "Duties([0.5, 0.1, 0.1])"),
    ] {
        let out = smarod(&a);
        assert_eq!(out.status.code(), Some(2), "{a:?}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(
            err.contains("--scale-file") && err.contains(needle),
            "{a:?}: {err}"
        );
    }
}

#[test]
fn weigh_refuses_bad_input_with_exit_2() {
    for (args, needle) in [
        (
            vec!["weigh", "--load-g", "600"],
            "--load-g 600 is out of range",
        ),
        (vec!["weigh", "--duties", "1.5,0,0"], "duty 1.5 of spring 1"),
        (
            vec!["weigh", "--bend-n", "0.1"],
            "--bend-n 0.1 is out of range",
        ),
        (
            vec!["weigh", "--bend-n", "-3"],
            "--bend-n -3 is out of range",
        ),
        (
            vec!["weigh", "--bend-n", "3", "--duties", "0.5,0.1,0.1"],
            "cannot be used with",
        ),
        (vec!["weigh", "--scale-g", "0,50"], "--scale-g 0"),
        (vec!["weigh", "--scale-g", "50"], "--scale-g"),
        (vec!["weigh", "--scale-passes", "1"], "--scale-passes 1"),
        (vec!["weigh", "--settle-s", "-1"], "--settle-s -1"),
    ] {
        let out = smarod(&args);
        assert_eq!(out.status.code(), Some(2), "{args:?}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(needle), "{args:?}: {err}");
    }
}

fn track(trajectory: &str, load_g: &str, extra: &[&str]) -> serde_json::Value {
    let mut args = vec![
        "track",
        "--trajectory",
        trajectory,
        "--load-g",
        load_g,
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
fn track_adapt_weighs_from_the_tensions_and_tracks_as_well_as_knowing_the_load() {
    // `--adapt`: the scale calibration and the weighing (tensions only, as during a task)
    // on the same plant, heating off for 300 s with the load kept on, then the run with the
    // weighed load. Measured (seed 0, the bend pose): circle 10 g weighed 9.98 g, mean / max
    // 0.759 / 2.343 % of L against 0.766 / 2.319 % knowing the load and 4.60 / 5.90 % assuming
    // none; square 20 g weighed 19.89 g, 0.660 / 2.381 % against 0.653 / 2.480 % and 7.44 /
    // 10.03 %.
    // docs/commands.md claims within 3 % of the known-load run (mean and max), asserted here
    // (the circle's max is 1.0 % above, the square's mean 1.1 %); and clearly below no load.
    let mean = |v: &serde_json::Value| v["mean_error_pct"].as_f64().unwrap();
    let max = |v: &serde_json::Value| v["max_error_pct"].as_f64().unwrap();
    for (trajectory, load) in [("circle", 10.0), ("square", 20.0)] {
        let g = format!("{load}");
        let adapt = track(trajectory, &g, &["--adapt"]);
        let truth = track(trajectory, &g, &[]);
        let none = track(trajectory, &g, &["--assume-load-g", "0"]);
        let w = &adapt["weighing"];
        assert_eq!(w["observation"], "tensions", "{w}");
        let weighed = w["estimated_load_g"].as_f64().unwrap();
        assert!(
            (weighed - load).abs() < 2.0,
            "{trajectory}: weighed {weighed} g"
        );
        assert_eq!(adapt["believed_load_g"].as_f64().unwrap(), weighed);
        assert!(
            mean(&adapt) <= 1.03 * mean(&truth) && max(&adapt) <= 1.03 * max(&truth),
            "{trajectory}: adapt {} / {} vs known {} / {}",
            mean(&adapt),
            max(&adapt),
            mean(&truth),
            max(&truth)
        );
        assert!(
            mean(&adapt) < 0.5 * mean(&none),
            "{trajectory}: adapt {} vs none {}",
            mean(&adapt),
            mean(&none)
        );
    }
}
