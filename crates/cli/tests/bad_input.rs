//! Inputs a new user might try on `fk`, `ik` and `identify`: each gets one clear line and the
//! documented exit code (2 bad input, 1 runtime failure), never a panic.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::process::{Command, Output, Stdio};

fn smarod(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_smarod"))
        .args(args)
        .output()
        .expect("run smarod")
}

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// Exit 2 with one line on stderr that contains every one of `needles`.
fn refused(args: &[&str], needles: &[&str]) -> String {
    let out = smarod(args);
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
    assert_eq!(err.trim_end().lines().count(), 1, "{args:?}: {err}");
    for n in needles {
        assert!(err.contains(n), "{args:?}: {err} lacks {n}");
    }
    err
}

/// Runs smarod with its stdout a pipe whose reader has already gone. (`std::io::pipe` is
/// Rust 1.87; the library's MSRV is 1.85, these tests run on the pinned newer toolchain, as
/// they did inside the `#[test]` functions, which the lint does not check.)
#[allow(clippy::incompatible_msrv)]
fn into_a_closed_pipe(args: &[&str]) -> Output {
    let (reader, writer) = std::io::pipe().unwrap();
    drop(reader);
    Command::new(env!("CARGO_BIN_EXE_smarod"))
        .args(args)
        .stdout(Stdio::from(writer))
        .stderr(Stdio::piped())
        .output()
        .unwrap()
}

#[test]
fn fk_into_a_closed_pipe_ends_quietly() {
    let out = into_a_closed_pipe(&["fk", "--tensions", "0,2,0", "--json"]);
    let err = stderr(&out);
    assert!(!err.contains("panicked"), "{err}");
    assert_eq!(err, "", "a closed pipe ends the command quietly");
    assert_eq!(out.status.code(), Some(141), "{err}");
    // The same for the table.
    let out = into_a_closed_pipe(&["ik", "--target-mm", "-37.5,4"]);
    assert_eq!(stderr(&out), "");
    assert_eq!(out.status.code(), Some(141));
}

#[test]
fn every_printing_command_ends_quietly_on_a_closed_pipe() {
    let table3 = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../docs/data/table3-samples.csv"
    );
    let commands: [&[&str]; 5] = [
        &["plant-config"],
        &["ports"],
        &[
            "plant-step",
            "--duty",
            "0.3",
            "--heat-s",
            "2",
            "--cool-s",
            "2",
        ],
        &[
            "identify",
            "--data",
            table3,
            "--gravity",
            "-1,0,0",
            "--fix",
            "youngs_modulus_pa=77.59e9",
        ],
        &["fk", "--tensions", "1,0,0"],
    ];
    for args in commands {
        let out = into_a_closed_pipe(args);
        let err = stderr(&out);
        assert!(!err.contains("panicked"), "{args:?}: {err}");
        assert_eq!(out.status.code(), Some(141), "{args:?}: {err}");
    }
}

#[test]
fn far_targets_are_bad_input_with_readable_numbers() {
    let err = refused(
        &["ik", "--target-mm", "1e308,0"],
        &["1e308", "unreachable", "120 mm"],
    );
    assert!(!err.contains("000000000"), "{err}");
    refused(&["ik", "--target-mm", "1e308,0,5"], &["unreachable"]);
}

#[test]
fn a_target_a_hair_off_the_axis_is_refused_not_rounded() {
    refused(
        &["ik", "--target-mm", "1e-300,0"],
        &["--target-mm 1e-300,0", "1e-300 mm", "resolution", "write 0"],
    );
    refused(&["ik", "--target-mm", "0,-1e-12,100"], &["-1e-12 mm"]);
    // The axis itself, typed as 0, is the straight rod.
    let out = smarod(&["ik", "--target-mm", "0,0", "--json"]);
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["reachable"], true);
    for t in v["tensions_n"].as_array().unwrap() {
        assert!(t.as_f64().unwrap().abs() < 1e-9, "{v}");
    }
}

#[test]
fn nan_and_huge_numbers_read_as_typed() {
    let err = refused(&["ik", "--target-mm", "nan,0"], &["--target-mm NaN,0"]);
    assert!(!err.contains('['), "{err}");
    let err = refused(
        &["fk", "--tensions", "0,2,0", "--load-g", "1e308"],
        &["--load-g 1e308"],
    );
    assert!(!err.contains("000000000"), "{err}");
    refused(&["fk", "--tensions", "1e300,0,0"], &["tension 1e300 N"]);
    refused(
        &["fk", "--tensions", "0,1,0", "--mu", "-1e-300"],
        &["--mu -1e-300"],
    );
}

#[test]
fn identify_without_a_source_names_both() {
    refused(&["identify"], &["--data", "--from-log"]);
}

#[test]
fn identify_refuses_unknown_or_out_of_range_holds() {
    let data = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../docs/data/table3-samples.csv"
    );
    refused(
        &["identify", "--data", data, "--fix", "stiffness=3"],
        &["unknown parameter 'stiffness'", "friction_mu"],
    );
    refused(
        &["identify", "--data", data, "--fix", "friction_mu=-1"],
        &["friction_mu = -1 is out of range"],
    );
    refused(
        &["identify", "--data", data, "--fix", "youngs_modulus_pa"],
        &["is not KEY=VALUE"],
    );
}

/// A robot file whose values pass each range check but that the model cannot solve: refused
/// when `sense` loads it, naming the file and the key (it used to panic mid-run on NaN).
#[test]
fn sense_refuses_a_robot_file_the_model_cannot_solve_naming_the_key() {
    let dir = tempfile::tempdir().unwrap();
    for (body, key) in [
        ("[rod]\ndensity_kg_per_m3 = 1e30\n", "rod.density_kg_per_m3"),
        ("[rod]\nyoungs_modulus_pa = 1e3\n", "rod.youngs_modulus_pa"),
        ("[tip]\nmass_offset_kg = 1e6\n", "tip.mass_offset_kg"),
    ] {
        let path = dir.path().join("robot.toml");
        std::fs::write(&path, body).unwrap();
        let p = path.to_str().unwrap();
        refused(
            &["sense", "--robot", p, "--duration-s", "1", "--no-log"],
            &[p, key],
        );
    }
}

/// Without an upper limit a mistyped duration or rate ran for hours.
#[test]
fn sense_refuses_a_duration_or_rate_beyond_its_limit_naming_it() {
    refused(
        &["sense", "--duration-s", "1e9", "--no-log"],
        &["--duration-s 1000000000", "at most 3600 s"],
    );
    refused(
        &["sense", "--rate-hz", "1e7", "--no-log"],
        &["--rate-hz 10000000", "at most 1000 Hz"],
    );
}

/// Built without the live view (`--no-default-features`), `--live` is refused up front.
/// Runs with `cargo test -p smarod-cli --no-default-features --test bad_input`.
#[cfg(not(feature = "live"))]
#[test]
fn live_without_the_live_feature_is_refused_naming_the_feature() {
    refused(
        &["sense", "--live", "--duration-s", "1", "--no-log"],
        &["--live", "without the live view", "feature `live`"],
    );
}

/// A robot file that is not TOML: one line naming the file and the line, not the parser's
/// six-line picture.
#[test]
fn a_robot_file_that_is_not_toml_is_one_line_naming_the_file_and_the_line() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("bad.toml");
    std::fs::write(&path, "[rod]\nyoungs_modulus_pa = 7e10\n[tip\n").unwrap();
    let p = path.to_str().unwrap();
    refused(&["fk", "--tensions", "0,1,0", "--robot", p], &[p, "line 3"]);
}

/// An output that cannot be written is refused before any work, with exit 2 and the flag,
/// as `track --log` always was: nothing is computed, nothing is left behind.
#[test]
fn every_output_path_is_checked_before_any_work_starts() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("no-such-folder");
    let file = |name: &str| missing.join(name).to_str().unwrap().to_string();
    let folder = dir.path().to_str().unwrap().to_string();
    let log = dir.path().join("none.mcap");
    let log = log.to_str().unwrap();
    let samples = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../docs/data/table3-samples.csv"
    );
    for (args, flag) in [
        (vec!["plot", log, "-o", &file("x.svg")], "-o"),
        (
            vec!["sense", "--duration-s", "1", "--out", &file("x.mcap")],
            "--out",
        ),
        (
            vec!["identify", "--data", samples, "--write", &file("r.toml")],
            "--write",
        ),
        (
            vec!["weigh", "--scale-file", &file("s.json")],
            "--scale-file",
        ),
        (
            vec!["track", "--trajectory", "circle", "--log", &file("t.mcap")],
            "log",
        ),
        (
            vec!["identify", "--data", samples, "--write", &folder],
            "--write",
        ),
    ] {
        refused(&args, &[flag, "folder"]);
    }
    assert!(!missing.exists());
}

/// An empty port is a typo, not a device that failed to open.
#[test]
fn an_empty_serial_port_is_bad_input() {
    for cmd in [
        vec!["hello", "--port", ""],
        vec!["track", "--port", " "],
        vec!["weigh", "--port", ""],
        vec!["sense", "--port", ""],
        vec!["shakedown", "--port", ""],
    ] {
        refused(&cmd, &["serial port path is empty"]);
    }
}

/// A friction coefficient past what a tendon on a disk can have is refused, not solved into a
/// straight rod.
#[test]
fn a_friction_coefficient_past_its_limit_is_refused() {
    for mu in ["1e300", "1.5"] {
        refused(
            &["fk", "--tensions", "0,1,0", "--mu", mu],
            &["--mu", "0..=1"],
        );
    }
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("robot.toml");
    std::fs::write(&path, "[friction]\nmu = 3.0\n").unwrap();
    let p = path.to_str().unwrap();
    refused(&["fk", "--tensions", "0,1,0", "--robot", p], &[p, "mu"]);
}

/// A log with a flipped bit is reported as damaged, with how much of it was read, by every
/// command that reads logs (it used to be replayed without a word).
#[test]
fn a_damaged_log_is_reported_as_damaged_with_what_was_read() {
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("run.mcap");
    let l = log.to_str().unwrap();
    let out = smarod(&["sense", "--duration-s", "20", "--out", l, "--json"]);
    assert!(out.status.success(), "{}", stderr(&out));
    let mut bytes = std::fs::read(&log).unwrap();
    let mid = bytes.len() / 2;
    bytes[mid] ^= 0x10;
    std::fs::write(&log, &bytes).unwrap();
    let svg = dir.path().join("run.svg");
    for args in [
        vec!["sense", "--replay", l, "--no-log", "--json"],
        vec!["plot", l, "-o", svg.to_str().unwrap()],
    ] {
        let out = smarod(&args);
        let err = stderr(&out);
        assert!(
            err.contains("is damaged (unreadable after") && err.contains("cycles before it"),
            "{args:?}: {err}"
        );
    }
}

/// A plant whose load cells could not exist is refused when loaded, naming the key and the
/// range (noise of 1e12 counts gave negative forces; a 1 GHz cell never finished).
#[test]
fn a_plant_config_past_a_load_cells_limits_is_refused_naming_the_key() {
    let dir = tempfile::tempdir().unwrap();
    let default = smarod(&["plant-config"]);
    let toml = String::from_utf8(default.stdout).unwrap();
    for (from, to, key) in [
        (
            "noise_counts_rms = 2000.0",
            "noise_counts_rms = 1e12",
            "load_cell.noise_counts_rms",
        ),
        (
            "sample_rate_hz = 80.0",
            "sample_rate_hz = 1e9",
            "load_cell.sample_rate_hz",
        ),
    ] {
        assert!(toml.contains(from));
        let path = dir.path().join("plant.toml");
        std::fs::write(&path, toml.replace(from, to)).unwrap();
        let p = path.to_str().unwrap();
        refused(
            &[
                "sense",
                "--plant-config",
                p,
                "--duration-s",
                "1",
                "--no-log",
            ],
            &[p, key, "must lie in"],
        );
    }
}

/// A scale file with a value no robot measures is bad input naming the grasp and the key (a
/// mass of 1e308 g was blamed on the calibration's repeats; a noise of 1e308 N was used).
#[test]
fn a_scale_file_with_impossible_values_is_refused_naming_the_grasp_and_key() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("scale.json");
    let f = file.to_str().unwrap();
    let out = smarod(&["weigh", "--load-g", "20", "--scale-file", f, "--json"]);
    assert!(out.status.success(), "{}", stderr(&out));
    let good: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&file).unwrap()).unwrap();
    let mut mass = good.clone();
    mass["grasps"][3]["mass_g"] = serde_json::json!(1e308);
    let mut noise = good.clone();
    noise["tension_noise_of_mean_n"] = serde_json::json!(1e308);
    for (bad, needles) in [
        (mass, ["grasp 4: mass_g = 1e308", "0..=200 g"]),
        (noise, ["tension_noise_of_mean_n = 1e308", "0..=1 N"]),
    ] {
        std::fs::write(&file, bad.to_string()).unwrap();
        let mut all = vec![f];
        all.extend(needles);
        refused(
            &["weigh", "--load-g", "20", "--scale-file", f, "--json"],
            &all,
        );
    }
}
