//! Issue #24 on the simulated plant: a fan that cools the springs on command (`[fan]` in the
//! plant config), used on the falling side by `tension-track` and `track` (`--fan auto|on|off`).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::process::{Command, Output};

fn smarod(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_smarod"))
        .args(args)
        .output()
        .unwrap()
}

fn json(out: &Output) -> serde_json::Value {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

/// The default plant with the documented `[fan]` example switched on.
fn fan_plant(dir: &std::path::Path) -> std::path::PathBuf {
    let text = String::from_utf8(smarod(&["plant-config"]).stdout).unwrap();
    let mut out = String::new();
    let mut in_fan = false;
    for line in text.lines() {
        if line == "# [fan]" {
            in_fan = true;
        }
        if in_fan && line.starts_with("# ") && (line.contains('=') || line == "# [fan]") {
            out.push_str(&line[2..]);
        } else {
            in_fan = in_fan && line.starts_with("# ");
            out.push_str(line);
        }
        out.push('\n');
    }
    assert!(out.contains("\n[fan]\npresent = true\n"), "{out}");
    let path = dir.join("fan.toml");
    std::fs::write(&path, out).unwrap();
    path
}

fn tension_track(period_s: f64, plant: &std::path::Path, fan: &str) -> serde_json::Value {
    let f = format!("{}", 1.0 / period_s);
    json(&smarod(&[
        "tension-track",
        "--freq-hz",
        &f,
        "--json",
        "--plant-config",
        plant.to_str().unwrap(),
        "--fan",
        fan,
    ]))
}

/// docs/plant-and-tension.md (seed 0): with the fan, the 13.8 s sine 0.691 / 0.235 N (the
/// paper's 27.6 s errors are 0.75 / 0.36 N); the 27.6 s sine 0.219 / 0.041 N against
/// 0.657 / 0.231 N without it. Bars of issue #24: 13.8 s within the paper's 27.6 s errors,
/// 27.6 s at least 1.5 × better (max and mean).
#[test]
fn the_fan_doubles_the_springs_bandwidth_in_tension_tracking() {
    let dir = tempfile::tempdir().unwrap();
    let plant = fan_plant(dir.path());
    let fast = tension_track(13.8, &plant, "on");
    let (max, mean) = (
        fast["max_error_n"].as_f64().unwrap(),
        fast["mean_error_n"].as_f64().unwrap(),
    );
    assert!(
        max <= 0.75 && mean <= 0.36,
        "13.8 s with the fan: {max} / {mean} N"
    );
    assert!(
        fast["fan"]["mean_duty"].as_f64().unwrap() > 0.0,
        "{}",
        fast["fan"]
    );
    assert_eq!(
        fast["faults"].as_array().unwrap().len(),
        0,
        "{}",
        fast["faults"]
    );
    let with = tension_track(27.6, &plant, "auto");
    let without = tension_track(27.6, &plant, "off");
    assert!(without["fan"].is_null());
    for key in ["max_error_n", "mean_error_n"] {
        let (a, b) = (with[key].as_f64().unwrap(), without[key].as_f64().unwrap());
        assert!(
            1.5 * a <= b,
            "27.6 s {key}: {a} N with the fan, {b} N without"
        );
    }
}

/// Issue #24's warm-room bar: at 35 °C the 55.2 s sine with the fan (fixed 1.5 + sin) within
/// 1.5 × the default plant's errors without one (docs/plant-and-tension.md, seed 0: 0.141 /
/// 0.036 N against 0.133 / 0.028 N; without the fan at 35 °C even `--offset-n auto` reaches only
/// 0.219 / 0.047 N).
#[test]
fn at_35_c_the_slow_sine_with_the_fan_is_within_1_5x_of_the_default_plant() {
    let dir = tempfile::tempdir().unwrap();
    let fan = fan_plant(dir.path());
    let text = std::fs::read_to_string(&fan).unwrap();
    assert!(text.contains("ambient_c = 22.0"));
    let warm = dir.path().join("warm_fan.toml");
    std::fs::write(&warm, text.replace("ambient_c = 22.0", "ambient_c = 35.0")).unwrap();
    let default = dir.path().join("default.toml");
    std::fs::write(&default, smarod(&["plant-config"]).stdout).unwrap();
    let base = tension_track(55.2, &default, "auto");
    assert!(base["fan"].is_null(), "the default plant has no fan");
    let hot = tension_track(55.2, &warm, "on");
    assert!(hot["fan"]["mean_duty"].as_f64().unwrap() > 0.0);
    for key in ["max_error_n", "mean_error_n"] {
        let (a, b) = (hot[key].as_f64().unwrap(), base[key].as_f64().unwrap());
        assert!(
            a <= 1.5 * b,
            "55.2 s {key}: {a} N at 35 °C with the fan, {b} N on the default plant"
        );
    }
}

#[test]
fn fan_on_without_a_fan_is_refused_and_auto_without_one_changes_nothing() {
    let out = smarod(&["tension-track", "--freq-hz", "0.036", "--fan", "on"]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("--fan on") && err.contains("no fan"), "{err}");
    // The default plant has no fan: `auto` and `off` run the same loop, byte for byte.
    let auto = smarod(&["track", "--trajectory", "T", "--no-log", "--json"]);
    let off = smarod(&[
        "track",
        "--trajectory",
        "T",
        "--no-log",
        "--json",
        "--fan",
        "off",
    ]);
    assert!(auto.status.success() && off.status.success());
    assert_eq!(auto.stdout, off.stdout);
    assert!(json(&auto).get("fan").is_none());
}

/// Issue #24: with a fan the shakedown cools every spring twice, fan off and (heated again)
/// fan on. On the simulated plant with the documented fan (seed 0) the fan-on fall is 5.35,
/// 5.36 and 5.65 times the still-air one (docs/plant-and-tension.md); held to 5.45 ± 0.5.
/// Without a fan the output has none of it (its bytes: `shakedown_cli.rs`).
#[test]
fn the_shakedown_measures_the_fall_speed_with_and_without_the_fan() {
    let dir = tempfile::tempdir().unwrap();
    let plant = fan_plant(dir.path());
    let plant = plant.to_str().unwrap();
    let s = json(&smarod(&["shakedown", "--json", "--plant-config", plant]));
    for p in s["springs"].as_array().unwrap() {
        let still = p["fall_n_per_s"].as_f64().unwrap();
        let fan = p["fan_fall_n_per_s"].as_f64().unwrap();
        let k = p["fan_speedup"].as_f64().unwrap();
        assert!(still > 0.0 && fan > still, "{p}");
        assert!((k - fan / still).abs() < 1e-12, "{p}");
        assert!((k - 5.45).abs() <= 0.5, "fan speed-up {k}: {p}");
        assert_eq!(p["fan_cooling_curve_s_n"].as_array().unwrap().len(), 90);
        // Heated to the same target both times.
        assert!((p["fan_reach_n"].as_f64().unwrap() - p["reach_n"].as_f64().unwrap()).abs() < 0.1);
    }
    let table = String::from_utf8(smarod(&["shakedown", "--plant-config", plant]).stdout).unwrap();
    assert!(table.contains("fan-on fall N/s  fan speed-up"), "{table}");
    let none = json(&smarod(&["shakedown", "--json"]));
    assert!(
        none["springs"][0].get("fan_fall_n_per_s").is_none(),
        "{none}"
    );
    let table = String::from_utf8(smarod(&["shakedown"]).stdout).unwrap();
    assert!(!table.contains("fan"), "{table}");
}

/// Issue #24's heart bar: at twice the default speed with the fan (seed 0) within the paper's
/// 3.1 / 0.72 % of L (true tip), and within README's 2.05 / 0.601 + 10 %. The run's shakedown measured the fan's speed-up of every
/// spring's fall, and each spring's controller learns that many times faster
/// (docs/plant-and-tension.md: 2.046 / 0.601 %, the estimated tip 2.393 / 0.424 %).
#[test]
fn the_fast_heart_with_the_fan_is_within_the_papers_errors() {
    let dir = tempfile::tempdir().unwrap();
    let plant = fan_plant(dir.path());
    let v = json(&smarod(&[
        "track",
        "--trajectory",
        "heart",
        "--max-speed-mm-s",
        "1.6",
        "--plant-config",
        plant.to_str().unwrap(),
        "--json",
        "--seed",
        "0",
        "--no-log",
    ]));
    assert_eq!(v["status"], "completed");
    let (max, mean) = (
        v["max_error_pct"].as_f64().unwrap(),
        v["mean_error_pct"].as_f64().unwrap(),
    );
    assert!(
        max <= 3.1 && mean <= 0.72,
        "fast fan heart: {max} / {mean} % of L"
    );
    // And within README's numbers + 10 % (the results table's rule, results.rs).
    assert!(
        max <= 2.046 * 1.1 && mean <= 0.601 * 1.1,
        "fast fan heart: {max} / {mean} % of L"
    );
    for s in v["shakedown"]["springs"].as_array().unwrap() {
        assert!(s["fan_speedup"].as_f64().unwrap() > 1.0, "{s}");
    }
}
