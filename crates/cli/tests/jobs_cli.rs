//! `smarod track` and `smarod weigh` as a new user tries them: every bad input gets exit 2 and
//! one line before anything moves, Ctrl-C stops with 130, the defaults are the documented ones.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::Path;
use std::process::{Command, Output, Stdio};
use std::time::Duration;

fn smarod(dir: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_smarod"))
        .current_dir(dir)
        .args(args)
        .output()
        .expect("run smarod")
}

/// Exit 2 with one line on stderr that contains every `wanted` and none of `unwanted`.
fn refused(out: &Output, wanted: &[&str], unwanted: &[&str]) {
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "stderr: {err}");
    assert_eq!(err.trim_end().lines().count(), 1, "one line: {err}");
    for w in wanted {
        assert!(err.contains(w), "'{w}' missing from: {err}");
    }
    for u in unwanted {
        assert!(!err.contains(u), "'{u}' in: {err}");
    }
}

fn no_files(dir: &Path) {
    let left: Vec<_> = std::fs::read_dir(dir).unwrap().collect();
    assert!(left.is_empty(), "nothing written: {left:?}");
}

#[test]
fn a_run_too_long_for_the_limits_is_refused_before_it_starts() {
    let dir = tempfile::tempdir().unwrap();
    let out = smarod(
        dir.path(),
        &["track", "--trajectory", "heart", "--max-speed-mm-s", "1e-9"],
    );
    refused(&out, &["--max-speed-mm-s", "plant time", "limit"], &[]);
    no_files(dir.path());
}

#[test]
fn a_speed_too_high_names_its_flag_in_mm_per_s() {
    let dir = tempfile::tempdir().unwrap();
    let out = smarod(
        dir.path(),
        &["track", "--trajectory", "heart", "--max-speed-mm-s", "1e9"],
    );
    refused(
        &out,
        &["--max-speed-mm-s", "mm/s"],
        &["--trajectory", "m/s)"],
    );
    no_files(dir.path());
}

#[test]
fn a_missing_csv_is_not_found_and_a_one_point_csv_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let out = smarod(dir.path(), &["track", "--trajectory", "nowhere/path.csv"]);
    refused(
        &out,
        &["--trajectory", "not found"],
        &["unknown trajectory"],
    );
    std::fs::write(dir.path().join("one.csv"), "x_mm,y_mm\n10,0\n").unwrap();
    let out = smarod(dir.path(), &["track", "--trajectory", "one.csv"]);
    refused(&out, &["--trajectory", "at least 2"], &[]);
}

#[test]
fn a_log_in_a_missing_folder_fails_before_anything_moves() {
    let dir = tempfile::tempdir().unwrap();
    let out = smarod(
        dir.path(),
        &[
            "track",
            "--trajectory",
            "heart",
            "--log",
            "no/such/run.mcap",
        ],
    );
    // Before, this failed with exit 1 after the whole calibration.
    refused(&out, &["--log", "does not exist"], &[]);
}

/// Starts `args`, sends SIGINT after `after`, returns the output.
fn interrupted(dir: &Path, args: &[&str], after: Duration) -> Output {
    let child = Command::new(env!("CARGO_BIN_EXE_smarod"))
        .current_dir(dir)
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("run smarod");
    std::thread::sleep(after);
    let kill = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .expect("kill -INT");
    assert!(kill.success());
    child.wait_with_output().unwrap()
}

#[test]
fn ctrl_c_stops_the_calibration_and_the_run_with_exit_130() {
    let dir = tempfile::tempdir().unwrap();
    // The calibration comes first (about 540 s of plant time): interrupted there.
    let out = interrupted(
        dir.path(),
        &["track", "--trajectory", "heart", "--no-log", "--json"],
        Duration::from_millis(700),
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(130), "stderr: {err}");
    assert_eq!(err.trim(), "stopped");
    // The shakedown (about 170 s of plant time, first when there is no calibration).
    let out = interrupted(
        dir.path(),
        &[
            "track",
            "--trajectory",
            "heart",
            "--calibrate",
            "off",
            "--no-log",
            "--json",
        ],
        Duration::from_millis(200),
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(130), "stderr: {err}");
    assert!(err.contains("stopped"), "stderr: {err}");
    // Without calibration and shakedown, interrupted in the tracking loop: the report says
    // stopped.
    let out = interrupted(
        dir.path(),
        &[
            "track",
            "--trajectory",
            "heart",
            "--calibrate",
            "off",
            "--shakedown",
            "off",
            "--no-log",
            "--json",
        ],
        Duration::from_millis(700),
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(130), "stderr: {err}");
    assert_eq!(err.trim(), "stopped");
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["status"], "stopped");
}

/// `sense` as every command: Ctrl-C prints its summary of what ran, then `stopped`, exit 130
/// (it used to exit 0 without a word), and the log is finished as stopped.
#[test]
fn ctrl_c_stops_sense_with_its_summary_and_exit_130() {
    let dir = tempfile::tempdir().unwrap();
    let out = interrupted(
        dir.path(),
        &["sense", "--duration-s", "3600", "--out", "s.mcap", "--json"],
        Duration::from_millis(1500),
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(130), "stderr: {err}");
    assert_eq!(err.lines().last().map(str::trim), Some("stopped"), "{err}");
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let cycles = v["cycles"].as_u64().unwrap();
    assert!(cycles > 0 && cycles < 3600 * 50, "{v}");
    let replay = smarod(
        dir.path(),
        &["sense", "--replay", "s.mcap", "--no-log", "--json"],
    );
    assert!(
        replay.status.success(),
        "{}",
        String::from_utf8_lossy(&replay.stderr)
    );
    let r: serde_json::Value = serde_json::from_slice(&replay.stdout).unwrap();
    assert_eq!(
        r["cycles"], v["cycles"],
        "the finished log holds every cycle"
    );
}

#[test]
fn weigh_refuses_a_load_past_its_range_up_front() {
    let dir = tempfile::tempdir().unwrap();
    let out = smarod(dir.path(), &["weigh", "--load-g", "500"]);
    refused(&out, &["--load-g 500", "200"], &[]);
    let out = smarod(dir.path(), &["weigh", "--settle-s", "3000"]);
    refused(&out, &["--settle-s", "limit"], &[]);
}

#[test]
fn weigh_seed_defaults_to_0() {
    let dir = tempfile::tempdir().unwrap();
    let quick = ["weigh", "--settle-s", "20", "--record-s", "2", "--json"];
    let default = smarod(dir.path(), &quick);
    assert!(default.status.success());
    let v: serde_json::Value = serde_json::from_slice(&default.stdout).unwrap();
    assert_eq!(v["seed"], 0);
    let seeded = smarod(dir.path(), &[&quick[..], &["--seed", "0"]].concat());
    assert_eq!(default.stdout, seeded.stdout);
}
