//! `smarod track --load-profile`: the plant's load changes during the drawing (hidden from the
//! controller), and `--online-load` follows it from the tensions alone (docs/load-and-identify.md).
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::process::{Command, Output};

fn smarod(dir: &std::path::Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_smarod"))
        .current_dir(dir)
        .args(args)
        .output()
        .expect("run smarod")
}

fn track_json(args: &[&str]) -> serde_json::Value {
    let dir = tempfile::tempdir().unwrap();
    let mut all = vec!["track", "--calibrate", "off", "--no-log", "--json"];
    all.extend_from_slice(args);
    let out = smarod(dir.path(), &all);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

#[test]
fn bad_load_profiles_exit_2_with_one_line_naming_the_value_and_the_limit() {
    let dir = tempfile::tempdir().unwrap();
    for (profile, want) in [
        (
            "-5:0",
            "time -5 s is out of range: must be finite and >= 0 s",
        ),
        (
            "0:0,60:-3",
            "'60:-3': -3 g is out of range: must be within 0..=500 g",
        ),
        (
            "0:0,60:501",
            "'60:501': 501 g is out of range: must be within 0..=500 g",
        ),
        (
            "60:0,30:5",
            "'30:5': time 30 s comes after 60 s: times must not decrease",
        ),
        ("60-5", "'60-5' is not a T:G pair"),
        ("0:x", "'0:x': mass 'x' is not a number"),
    ] {
        let out = smarod(
            dir.path(),
            &[
                "track",
                "--trajectory",
                "circle",
                "--no-log",
                "--load-profile",
                profile,
            ],
        );
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{profile}: {err}");
        assert_eq!(err.trim().lines().count(), 1, "{profile}: {err}");
        assert!(
            err.contains("--load-profile") && err.contains(want),
            "{profile}: {err}"
        );
    }
    // With --load-g (the profile is the load), and --online-load without a spring stiffness.
    for args in [
        &["--load-profile", "0:0,10:5", "--load-g", "5"][..],
        &["--load-profile", "0:0,10:5", "--online-load"][..],
    ] {
        let mut all = vec!["track", "--trajectory", "circle", "--no-log"];
        all.extend_from_slice(args);
        let out = smarod(dir.path(), &all);
        assert_eq!(out.status.code(), Some(2), "{args:?}");
    }
}

#[test]
fn a_profile_on_the_plant_is_scored_and_the_controller_that_is_not_told_misses_it() {
    // The controller believes the first value (0 g) the whole run: the error is the step.
    let v = track_json(&[
        "--trajectory",
        "circle",
        "--max-speed-mm-s",
        "4",
        "--load-profile",
        "0:0,10:0,10:10",
    ]);
    assert_eq!(v["load_belief"], "fixed");
    assert_eq!(v["load_true_g"].as_f64().unwrap(), 10.0);
    assert_eq!(v["load_estimate_g"].as_f64().unwrap(), 0.0);
    assert_eq!(v["load_max_error_g"].as_f64().unwrap(), 10.0);
    assert!(v["load_lag_s"].is_null());
    // Told the truth every cycle: no error at all.
    let told = track_json(&[
        "--trajectory",
        "circle",
        "--max-speed-mm-s",
        "4",
        "--load-profile",
        "0:0,10:0,10:10",
        "--told-load-profile",
    ]);
    assert_eq!(told["load_max_error_g"].as_f64().unwrap(), 0.0);
    assert_eq!(told["load_lag_s"].as_f64().unwrap(), 0.0);
}

/// The step bar: 0 → 10 g at 60 s and back to 0 g at 120 s of the circle, each
/// detected (the estimate past 5 g) within 5 s from the tensions alone, and no other step. Seed
/// 0, and seed 2, whose step on did not fit a load before the misfit allowed for the model's
/// uncertainty; the springs' stiffness is what `cargo run --release -p smarod-jobs --example
/// spring_stiffness -- S` identified (30.9 and 30.2 N/m). Seeds 0-3: `scripts/load-matrix`.
#[test]
fn online_load_detects_a_10_g_step_on_and_off_within_5_s() {
    std::thread::scope(|scope| {
        let runs: Vec<_> = [("0", "30.9"), ("2", "30.2")]
            .into_iter()
            .map(|(seed, k)| {
                let v = scope.spawn(move || {
                    track_json(&[
                        "--trajectory",
                        "circle",
                        "--seed",
                        seed,
                        "--load-profile",
                        "0:0,60:0,60:10,120:10,120:0",
                        "--online-load",
                        "--spring-stiffness-n-per-m",
                        k,
                    ])
                });
                (seed, v)
            })
            .collect();
        for (seed, v) in runs {
            let v = v.join().unwrap();
            let changes = v["load_changes"].as_array().unwrap();
            assert_eq!(changes.len(), 2);
            for c in changes {
                let halfway = c["halfway_after_s"].as_f64();
                assert!(
                    halfway.is_some_and(|t| t <= 5.0),
                    "seed {seed}: {} -> {} g: {c}",
                    c["from_g"],
                    c["to_g"]
                );
            }
            assert_eq!(v["load_steps"], 2, "seed {seed}: {v}");
            assert!(v["load_sigma_g"].as_f64().unwrap() > 0.0);
        }
    });
}

/// #23, the load's consequences: 200 g on the square puts its corners beyond the springs'
/// 7 N (told the profile, so the loop uses the plant's load from the step on). The run
/// completes on the reachable point nearest each corner on its line from the rest pose and
/// names every stretch, in the JSON, the table and the log; 40 g puts nothing out of reach;
/// 300 g is beyond the springs anywhere on the square and stops the run with the reason, the
/// log finished.
#[test]
fn a_load_that_puts_points_out_of_reach_is_tracked_at_the_nearest_and_one_beyond_the_springs_stops()
{
    let dir = tempfile::tempdir().unwrap();
    let run = |g: &str, extra: &[&str]| {
        let profile = format!("0:0,5:0,5:{g}");
        let log = format!("sq{g}.mcap");
        let mut args = vec![
            "track",
            "--trajectory",
            "square",
            "--seed",
            "0",
            "--calibrate",
            "off",
            "--max-speed-mm-s",
            "4",
            "--told-load-profile",
            "--log",
            &log,
            "--load-profile",
            &profile,
        ];
        args.extend_from_slice(extra);
        smarod(dir.path(), &args)
    };

    let out = run("200", &["--json"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["status"], "completed");
    let lead_in_s = v["lead_in_s"].as_f64().unwrap();
    let segments = v["unreachable"].as_array().unwrap();
    assert!(!segments.is_empty(), "{v}");
    for s in segments {
        let f = |k: &str| s[k].as_f64().unwrap();
        let xy = |k: &str| [s[k][0].as_f64().unwrap(), s[k][1].as_f64().unwrap()];
        // Only after the load came, at the load the loop used.
        assert!(f("start_s") >= lead_in_s + 5.0 - 1e-9, "{s}");
        assert!(f("end_s") >= f("start_s"));
        assert_eq!(f("load_g"), 200.0);
        assert_eq!(s["tension_limited"], true);
        // The stand-in lies on the corner's line from the rest pose (the origin of the
        // hanging robot, up to the tendons' spacing), short of it by what the JSON says.
        let (r, t) = (xy("reference_mm"), xy("tracked_mm"));
        let cross = (r[0] * t[1] - r[1] * t[0]) / r[0].hypot(r[1]);
        assert!(cross.abs() < 0.05, "{s}: {cross} mm off the line");
        let short = (r[0] - t[0]).hypot(r[1] - t[1]);
        assert!((short - f("shortfall_mm")).abs() < 1e-9);
        assert!(short > 0.5 && short < 5.0, "{s}");
        assert!(t[0].hypot(t[1]) < r[0].hypot(r[1]));
    }
    // The log carries one message per stretch, and the plot draws them with the load.
    let log = smarod_controller::log::read_log(&dir.path().join("sq200.mcap")).unwrap();
    assert_eq!(log.unreachable.len(), segments.len());
    assert_eq!(log.unreachable[0].load_kg, 0.2);
    let plot = smarod(dir.path(), &["plot", "sq200.mcap", "--json"]);
    assert!(plot.status.success());
    let p: serde_json::Value = serde_json::from_slice(&plot.stdout).unwrap();
    assert_eq!(p["load_panel"], true);
    assert_eq!(
        p["unreachable_stretches"].as_u64().unwrap() as usize,
        segments.len()
    );

    // The table says it too, one line a stretch.
    let out = run("200", &[]);
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    let lines = text
        .lines()
        .filter(|l| l.starts_with("out of reach"))
        .count();
    assert_eq!(
        lines,
        segments.len().min(5) + usize::from(segments.len() > 5),
        "{text}"
    );

    let out = run("40", &["--json"]);
    assert!(out.status.success());
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["unreachable"], serde_json::json!([]));

    let out = run("300", &["--json"]);
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert!(
        err.contains("the load 300.0 g is beyond what the springs can hold")
            && err.contains("within their 7 N")
            && err.contains("(5.00 s into the drawing)"),
        "{err}"
    );
    let log = smarod_controller::log::read_log(&dir.path().join("sq300.mcap")).unwrap();
    assert!(log.complete);
    assert_eq!(log.metadata["outcome"]["status"], "error");
}

/// The constant-load bar on the run that missed it worst before the gates on the loop's
/// own transients (docs/load-and-identify.md): 20 g over the heart, seed 2, from the tensions
/// alone (two false steps and a 20 g miss before; k as `spring_stiffness -- 2` identified).
#[test]
fn online_load_holds_a_constant_20_g_over_the_heart_without_a_false_step() {
    let v = track_json(&[
        "--trajectory",
        "heart",
        "--seed",
        "2",
        "--load-profile",
        "0:20",
        "--online-load",
        "--spring-stiffness-n-per-m",
        "30.2",
    ]);
    assert_eq!(v["load_steps"], 0, "{v}");
    assert!(v["load_max_error_g"].as_f64().unwrap() <= 3.0, "{v}");
    assert!(v["load_coverage_2sigma"].as_f64().unwrap() >= 0.9, "{v}");
}

/// A plant config's `[robot] load_profile` is a drawing's load over time, which only `track`
/// and the task run from the drawing's first cycle. The jobs that place their own loads refuse
/// it up front (it would have run from the plant's start and overwritten a weighing's masses
/// unseen); the task, which weighs before the drawing, refuses one that does not start at 0 g.
#[test]
fn jobs_that_place_their_own_loads_refuse_a_plant_config_load_profile() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("profile.toml"),
        "[robot]\nload_profile = \"0:0,10:5\"\n",
    )
    .unwrap();
    std::fs::write(
        dir.path().join("starts-loaded.toml"),
        "[robot]\nload_profile = \"0:5,10:5\"\n",
    )
    .unwrap();
    for (args, text, job) in [
        (
            vec!["weigh", "--load-g", "10", "--plant-config", "profile.toml"],
            "0:0,10:5",
            "weigh places its own loads",
        ),
        (
            vec![
                "task",
                "pick-and-track",
                "--no-log",
                "--plant-config",
                "starts-loaded.toml",
            ],
            "0:5,10:5",
            "starts at 5 g: on the task a profile is carried besides the object",
        ),
    ] {
        let out = smarod(dir.path(), &args);
        assert_eq!(out.status.code(), Some(2), "{args:?}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(err.trim().lines().count(), 1, "{err}");
        assert!(
            err.contains(&format!("[robot] load_profile = \"{text}\"")) && err.contains(job),
            "{err}"
        );
    }
}

/// The task carries a profile besides the object it weighed (here 10 g more from 30 s into the
/// square): the plant carries the two, the score is against the two, and the controller that
/// holds its weighing tracks worse than the one told the truth every cycle (seed 0:
/// mean 2.39 % of L held, 0.62 % told; `smarod task pick-and-track --load-profile
/// 0:0,30:0,30:10 [--told-load-profile] --json`).
#[test]
fn the_task_carries_a_profile_besides_its_object_and_is_scored_on_the_two() {
    let run = |told: bool| {
        let dir = tempfile::tempdir().unwrap();
        let mut args = vec![
            "task",
            "pick-and-track",
            "--no-log",
            "--json",
            "--load-profile",
            "0:0,30:0,30:10",
        ];
        if told {
            args.push("--told-load-profile");
        }
        let out = smarod(dir.path(), &args);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        serde_json::from_slice::<serde_json::Value>(&out.stdout).unwrap()
    };
    let (held, told) = std::thread::scope(|s| {
        let held = s.spawn(|| run(false));
        let told = s.spawn(|| run(true));
        (held.join().unwrap(), told.join().unwrap())
    });
    let f = |v: &serde_json::Value, k: &str| v[k].as_f64().unwrap_or(f64::NAN);
    for v in [&held, &told] {
        assert_eq!(v["status"], "completed", "{v}");
        assert!((f(v, "weighed_g") - 20.0).abs() <= 5.0, "{v}");
        // The truth is the object and the profile together.
        assert!((f(v, "load_true_g") - 30.0).abs() < 1e-9, "{v}");
        let change = &v["load_changes"][0];
        assert!(
            (change["from_g"].as_f64().unwrap() - 20.0).abs() < 1e-9,
            "{v}"
        );
        assert!(
            (change["to_g"].as_f64().unwrap() - 30.0).abs() < 1e-9,
            "{v}"
        );
    }
    assert_eq!(held["load_belief"], "fixed");
    assert_eq!(f(&held, "load_estimate_g"), f(&held, "weighed_g"));
    assert!(
        (f(&held, "load_max_error_g") - (30.0 - f(&held, "weighed_g"))).abs() < 1e-9,
        "{held}"
    );
    assert_eq!(told["load_belief"], "told");
    assert_eq!(f(&told, "load_max_error_g"), 0.0);
    // The plant carried the 10 g: only the controller told of them tracks as well as the task
    // without a profile (docs/results.md: 0.67 % of L).
    assert!(
        f(&told, "mean_error_pct") <= 0.67 * 1.1,
        "told {}",
        f(&told, "mean_error_pct")
    );
    assert!(
        f(&held, "mean_error_pct") >= 2.0 * f(&told, "mean_error_pct"),
        "held {} told {}",
        f(&held, "mean_error_pct"),
        f(&told, "mean_error_pct")
    );
}
