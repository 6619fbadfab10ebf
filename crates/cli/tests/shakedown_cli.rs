//! `smarod shakedown` and what uses it: `tension-track --offset-n auto` and the tracking run's
//! pretension when no calibration runs. The warm room is the default plant at 35 °C ambient:
//! nothing of it is told to the controller, the shakedown has to find it.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::process::{Command, Output};

fn smarod(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_smarod"))
        .args(args)
        .output()
        .expect("run smarod")
}

fn json(args: &[&str]) -> serde_json::Value {
    let out = smarod(args);
    assert!(
        out.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

fn f(v: &serde_json::Value, key: &str) -> f64 {
    v[key]
        .as_f64()
        .unwrap_or_else(|| panic!("{key} missing in {v}"))
}

/// The default plant with one line of its configuration replaced.
fn variant(dir: &std::path::Path, name: &str, from: &str, to: &str) -> String {
    let toml = String::from_utf8(smarod(&["plant-config"]).stdout).unwrap();
    assert!(toml.contains(from), "{from}");
    let path = dir.join(name);
    std::fs::write(&path, toml.replace(from, to)).unwrap();
    path.to_str().unwrap().to_string()
}

/// The default plant with its ambient at 35 °C.
fn warm_room(dir: &std::path::Path) -> String {
    variant(dir, "warm.toml", "ambient_c = 22.0", "ambient_c = 35.0")
}

#[test]
fn shakedown_finds_the_warm_rooms_high_floor_and_the_same_cold_rest() {
    let dir = tempfile::tempdir().unwrap();
    let warm = warm_room(dir.path());
    let room = json(&["shakedown", "--json"]);
    let hot = json(&["shakedown", "--json", "--plant-config", &warm]);
    assert_eq!(room["backend"], "simulation");
    for i in 0..3 {
        let (a, b) = (&room["springs"][i], &hot["springs"][i]);
        assert_eq!(a["reached_target"], true, "{a}");
        assert_eq!(b["reached_target"], true, "{b}");
        // Cold, both springs rest where their mounting stretches them (about 0.2 N).
        let (ca, cb) = (f(a, "cold_rest_n"), f(b, "cold_rest_n"));
        assert!(ca < 0.3 && (ca - cb).abs() < 0.05, "{ca} {cb}");
        // Once heated, the warm room's spring cools back only to about 0.9 N in 45 s
        // (0.27 N at 22 °C), and it rises faster.
        let (wa, wb) = (f(a, "warm_floor_n"), f(b, "warm_floor_n"));
        assert!(wa < 0.5 && wb > wa + 0.4, "{wa} {wb}");
        assert!(f(b, "heat_s") < f(a, "heat_s"), "{a} {b}");
        assert!(f(b, "fall_n_per_s") < f(a, "fall_n_per_s"), "{a} {b}");
        let curve = a["cooling_curve_s_n"].as_array().unwrap();
        assert_eq!(curve.len(), 90, "45 s in 0.5 s steps");
    }
    let table = String::from_utf8(smarod(&["shakedown"]).stdout).unwrap();
    assert!(table.contains("warm floor N"), "{table}");
}

/// The default plant's README errors at the paper's three periods (27.6, 55.2, 82.8 s), N.
const DEFAULT_ERRORS_N: [(&str, f64, f64); 3] = [
    ("0.036232", 0.657, 0.231),
    ("0.018116", 0.133, 0.028),
    ("0.012077", 0.089, 0.010),
];

/// docs/plant-and-tension.md's variant table: a cold room and a weaker spring keep the paper's
/// reference under `auto` and track it within 1.5 × the default plant's errors.
#[test]
fn tension_track_in_a_cold_room_and_with_a_weaker_spring_within_1_5x_the_default() {
    let dir = tempfile::tempdir().unwrap();
    let plants = [
        variant(
            dir.path(),
            "cold.toml",
            "ambient_c = 22.0",
            "ambient_c = 15.0",
        ),
        variant(
            dir.path(),
            "weak.toml",
            "stiffness_scale = [1.0, 1.0, 1.0]",
            "stiffness_scale = [0.85, 1.0, 1.0]",
        ),
    ];
    for plant in &plants {
        for (freq, max_n, mean_n) in DEFAULT_ERRORS_N {
            let v = json(&[
                "tension-track",
                "--freq-hz",
                freq,
                "--offset-n",
                "auto",
                "--plant-config",
                plant,
                "--json",
            ]);
            assert_eq!(f(&v, "offset_n"), 1.5, "{plant}");
            let (max, mean) = (f(&v, "max_error_n"), f(&v, "mean_error_n"));
            assert!(
                max <= 1.5 * max_n && mean <= 1.5 * mean_n,
                "{plant} at {freq} Hz: {max} / {mean}"
            );
        }
    }
}

/// docs/plant-and-tension.md's variant table, 35 °C: the fast and slow references within
/// 1.5 × the default plant's README errors; the middle one at its documented value + 10 %
/// (0.219 / 0.047 N; the 1.5 × bar, 0.20 / 0.042 N, is not reached).
#[test]
fn tension_track_auto_raises_the_trough_in_a_warm_room_only() {
    let dir = tempfile::tempdir().unwrap();
    let warm = warm_room(dir.path());
    let room = json(&[
        "tension-track",
        "--freq-hz",
        "0.0362",
        "--duration-s",
        "30",
        "--offset-n",
        "auto",
        "--json",
    ]);
    assert_eq!(f(&room, "offset_n"), 1.5, "the paper's reference at 22 °C");
    assert!(room["shakedown"].is_object());
    let [fast, mid, slow] = DEFAULT_ERRORS_N;
    for (freq, max_bar, mean_bar) in [
        (fast.0, 1.5 * fast.1, 1.5 * fast.2),
        (mid.0, 1.1 * 0.219, 1.1 * 0.047),
        (slow.0, 1.5 * slow.1, 1.5 * slow.2),
    ] {
        let v = json(&[
            "tension-track",
            "--freq-hz",
            freq,
            "--offset-n",
            "auto",
            "--plant-config",
            &warm,
            "--json",
        ]);
        let trough = f(&v, "offset_n") - f(&v, "amplitude_n");
        assert!(trough > 1.0, "{freq}: trough {trough} N");
        let (max, mean) = (f(&v, "max_error_n"), f(&v, "mean_error_n"));
        assert!(max <= max_bar && mean <= mean_bar, "{freq}: {max} / {mean}");
    }
}

/// Without a calibration (no tracker, or `--calibrate off`) the warm room's heart: 6.85 /
/// 2.87 % of L at the 0.5 N pretension, 2.71 / 1.02 % after the shakedown raised it to 1.24 N.
#[test]
fn track_without_calibration_takes_its_pretension_from_the_shakedown() {
    let dir = tempfile::tempdir().unwrap();
    let warm = warm_room(dir.path());
    let log = dir.path().join("run.mcap");
    let log = log.to_str().unwrap();
    let run = |shakedown: &str, log: &[&str]| {
        let mut args = vec![
            "track",
            "--trajectory",
            "heart",
            "--calibrate",
            "off",
            "--shakedown",
            shakedown,
            "--plant-config",
            &warm,
            "--json",
        ];
        args.extend_from_slice(log);
        json(&args)
    };
    let (with, without) = (run("auto", &["--log", log]), run("off", &["--no-log"]));
    // The run log's configuration carries what the shakedown measured.
    let bytes = std::fs::read(log).unwrap();
    let needle = b"\"shakedown\":{\"cool_s\"";
    assert!(
        bytes.windows(needle.len()).any(|w| w == needle),
        "no shakedown in the log's configuration"
    );
    assert!(without["shakedown"].is_null());
    assert_eq!(f(&without, "pretension_n"), 0.5);
    assert!(f(&with, "pretension_n") > 1.0, "{}", with["shakedown"]);
    let (a, b) = (f(&with, "mean_error_pct"), f(&without, "mean_error_pct"));
    assert!(a < 0.5 * b, "mean {a} with the shakedown, {b} without");
}

/// A heater at a quarter of its power (half the supply voltage) never pulls more than about
/// 0.9 N: the shakedown calls it dead at its first heating (4.5 s of full duty without a
/// margin's rise), exit 1, with its JSON and the fault.
#[test]
fn the_shakedown_calls_a_quarter_power_heater_dead_at_its_first_heating() {
    let dir = tempfile::tempdir().unwrap();
    let weak = variant(dir.path(), "weak.toml", "supply_v = 5.0", "supply_v = 2.5");
    let out = smarod(&["shakedown", "--json", "--plant-config", &weak]);
    assert_eq!(out.status.code(), Some(1));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let fault = &v["faults"][0];
    assert_eq!(fault["kind"], "no-heat-response", "{v}");
    assert_eq!(fault["spring"], 1, "{v}");
    // Spring 1 heats from 10 s: called within 5 s of its first full heat.
    let at = fault["detected_at_s"].as_f64().unwrap();
    assert!((10.0..=15.0).contains(&at), "{v}");
}

/// A spring half as stiff on a heater at 58 % of its power reaches 3.19 N in the shakedown's
/// 40 s: a drawing that asks more is refused before it runs, with the numbers, as a runtime
/// failure of the robot (exit 1), not of the input.
#[test]
fn track_refuses_a_drawing_beyond_what_the_springs_reached() {
    let dir = tempfile::tempdir().unwrap();
    let toml = String::from_utf8(smarod(&["plant-config"]).stdout).unwrap();
    let (a, b) = ("supply_v = 5.0", "stiffness_scale = [1.0, 1.0, 1.0]");
    assert!(toml.contains(a) && toml.contains(b));
    let weak = dir.path().join("weak.toml");
    std::fs::write(
        &weak,
        toml.replace(a, "supply_v = 3.8")
            .replace(b, "stiffness_scale = [0.5, 1.0, 1.0]"),
    )
    .unwrap();
    let weak = weak.to_str().unwrap();
    let s = json(&["shakedown", "--json", "--plant-config", weak]);
    assert_eq!(s["springs"][0]["reached_target"], false, "{s}");
    let out = smarod(&[
        "track",
        "--trajectory",
        "heart",
        "--calibrate",
        "off",
        "--pretension-n",
        "3.0",
        "--plant-config",
        weak,
        "--no-log",
    ]);
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("reached only") && err.contains("the drawing asks"),
        "{err}"
    );
}

#[test]
fn bad_shakedown_input_exits_2_naming_the_value() {
    for (args, needle) in [
        (vec!["shakedown", "--cool-s", "0"], "--cool-s 0"),
        (vec!["shakedown", "--target-n", "9"], "--target-n 9"),
        (
            vec!["tension-track", "--freq-hz", "0.03", "--offset-n", "abc"],
            "'abc'",
        ),
        (
            vec![
                "tension-track",
                "--freq-hz",
                "0.03",
                "--offset-n",
                "auto",
                "--spring",
                "4",
            ],
            "--spring 4",
        ),
    ] {
        let out = smarod(&args);
        assert_eq!(out.status.code(), Some(2), "{args:?}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(needle), "{args:?}: {err}");
        assert_eq!(err.trim().lines().count(), 1, "{args:?}: {err}");
    }
}
