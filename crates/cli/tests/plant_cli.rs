//! Runs the real `smarod` binary on the simulated plant.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::process::{Command, Output};

fn smarod(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_smarod"))
        .args(args)
        .output()
        .unwrap()
}

fn json(out: &Output) -> serde_json::Value {
    serde_json::from_slice(&out.stdout).unwrap()
}

#[test]
fn plant_config_prints_the_documented_default_that_parses_back() {
    let out = smarod(&["plant-config"]);
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(text.contains("[thermal]") && text.contains("# "));
    let dir = std::env::temp_dir().join(format!("smarod-plant-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("plant.toml");
    std::fs::write(&file, text.replace("ambient_c = 22.0", "ambient_c = 30.0")).unwrap();
    let warm = smarod(&[
        "plant-step",
        "--duty",
        "0.3",
        "--json",
        "--plant-config",
        file.to_str().unwrap(),
    ]);
    let cold = smarod(&["plant-step", "--duty", "0.3", "--json"]);
    assert!(
        warm.status.success(),
        "{}",
        String::from_utf8_lossy(&warm.stderr)
    );
    let (w, c) = (json(&warm), json(&cold));
    assert!(
        w["peak_temperature_c"].as_f64().unwrap() > c["peak_temperature_c"].as_f64().unwrap() + 5.0,
        "a warmer ambient must give a warmer spring: {w} vs {c}"
    );
}

#[test]
fn plant_step_json_reports_rise_cooling_and_peak_with_units() {
    let out = smarod(&["plant-step", "--json"]);
    assert!(out.status.success());
    let v = json(&out);
    let peak = v["peak_force_n"].as_f64().unwrap();
    let tau = v["cooling_tau_s"].as_f64().unwrap();
    let rise = v["rise_time_s"].as_f64().unwrap();
    assert!(peak > 4.0 && peak <= 7.1, "{v}");
    assert!((10.0..=20.0).contains(&tau), "{v}");
    assert!(rise > 1.0 && rise < 30.0, "{v}");
}

#[test]
fn same_seed_gives_the_same_bytes_on_the_command_line() {
    let args = [
        "tension-track",
        "--freq-hz",
        "0.05",
        "--duration-s",
        "20",
        "--settle-s",
        "5",
        "--seed",
        "3",
        "--json",
    ];
    let a = smarod(&args);
    let b = smarod(&args);
    assert!(a.status.success());
    assert_eq!(a.stdout, b.stdout);
    let mut other = args;
    other[8] = "4";
    assert_ne!(a.stdout, smarod(&other).stdout);
}

#[test]
fn tension_track_reports_errors_in_newtons_for_both_controllers() {
    for controller in ["rbf", "pid"] {
        let out = smarod(&[
            "tension-track",
            "--freq-hz",
            "0.0362",
            "--duration-s",
            "30",
            "--controller",
            controller,
            "--json",
        ]);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let v = json(&out);
        let (max, mean, rms) = (
            v["max_error_n"].as_f64().unwrap(),
            v["mean_error_n"].as_f64().unwrap(),
            v["rms_error_n"].as_f64().unwrap(),
        );
        assert!(mean <= rms && rms <= max && max < 1.5, "{v}");
    }
}

#[test]
fn bad_duty_spring_frequency_and_config_exit_2_naming_the_value() {
    for (args, needle) in [
        (vec!["plant-step", "--duty", "1.5"], "--duty 1.5"),
        (vec!["plant-step", "--duty", "NaN"], "--duty NaN"),
        (vec!["plant-step", "--spring", "4"], "--spring 4"),
        (vec!["tension-track", "--freq-hz", "-1"], "--freq-hz -1"),
        (
            vec![
                "tension-track",
                "--freq-hz",
                "0.03",
                "--plant-config",
                "/nonexistent.toml",
            ],
            "/nonexistent.toml",
        ),
    ] {
        let out = smarod(&args);
        assert_eq!(out.status.code(), Some(2), "{args:?}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(needle), "{args:?}: {err}");
    }
}

fn config_file(name: &str, text: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("smarod-plant-cfg-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join(name);
    std::fs::write(&file, text).unwrap();
    file
}

#[test]
fn bad_plant_config_values_are_refused_in_one_line_naming_key_value_and_limit() {
    for (name, text, needles) in [
        (
            "huge.toml",
            "[sma]\nmax_force_n = 1e308\n",
            vec!["sma.max_force_n", "1e308", "20"],
        ),
        (
            "big.toml",
            "[sma]\nmax_force_n = 1e6\n",
            vec!["sma.max_force_n", "1000000"],
        ),
        (
            "step.toml",
            "[solver]\nstep_s = 1e-9\n",
            vec!["solver.step_s", "0.0001"],
        ),
        (
            "typo.toml",
            "[thermal]\nambiant_c = 30.0\n",
            vec!["unknown key", "ambiant_c", "line 2"],
        ),
        (
            "disks.toml",
            "[robot]\ndisks = 0\n",
            vec!["robot.disks", "0"],
        ),
        (
            "mu.toml",
            "[robot]\ncapstan_mu = -0.1\n",
            vec!["robot.capstan_mu", "-0.1"],
        ),
        (
            "weak.toml",
            "[springs]\nstiffness_scale = [0.1, 1.0, 1.0]\n",
            vec!["springs.stiffness_scale", "0.1"],
        ),
    ] {
        let file = config_file(name, text);
        let out = smarod(&[
            "plant-step",
            "--json",
            "--plant-config",
            file.to_str().unwrap(),
        ]);
        assert_eq!(out.status.code(), Some(2), "{name}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(err.trim().lines().count(), 1, "{name}: {err}");
        for needle in needles {
            assert!(err.contains(needle), "{name}: {err}");
        }
    }
}

#[test]
fn plant_step_refuses_zero_duty() {
    let out = smarod(&["plant-step", "--duty", "0"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--duty 0"));
}

#[test]
fn plant_compare_json_shows_millimetres_between_the_paper_model_and_the_plant() {
    let out = smarod(&["plant-compare", "--json"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v = json(&out);
    let cases = v["cases"].as_array().unwrap();
    assert!(cases.len() >= 10, "{v}");
    let d = |name: &str| {
        cases.iter().find(|c| c["case"] == name).unwrap()["difference_mm"]
            .as_f64()
            .unwrap()
    };
    // The plant is another robot: millimetres apart at 4 N, and more than at 1 N.
    assert!(
        d("one tendon 4 N") > 1.0 && d("one tendon 4 N") > d("one tendon 1 N"),
        "{v}"
    );
    assert!(v["max_difference_mm"].as_f64().unwrap() >= d("one tendon 4 N"));
    // After the pre-run calibration (docs/plant-and-tension.md: 0.46 and 0.62 mm at 1 and
    // 2 N, inside the ring it is fitted on, from 1.91 and 4.43): the gap shrinks where the
    // calibration has samples, and it is still there (the models differ in structure).
    let a = |name: &str| {
        cases.iter().find(|c| c["case"] == name).unwrap()["after_calibration_mm"]
            .as_f64()
            .unwrap_or_else(|| panic!("no after_calibration_mm for {name}: {v}"))
    };
    for name in ["one tendon 1 N", "one tendon 2 N", "2 N with 10 g"] {
        assert!(
            a(name) < 0.5 * d(name),
            "{name}: {} -> {}",
            d(name),
            a(name)
        );
    }
    assert!(a("one tendon 4 N") > 1.0, "{v}");
    let cal = &v["calibration"];
    assert!(cal["rms_after_mm"].as_f64().unwrap() < cal["rms_before_mm"].as_f64().unwrap());
}
