//! A slice of the fault matrix (docs/faults.md, `scripts/fault-matrix`): each injected fault
//! in the simulated plant is caught in every job that drives the springs, with every output
//! off within its bar, exit 1, one line on stderr, the run's JSON with `status: "fault"` and
//! the log finished with the fault in it.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::path::Path;
use std::process::{Command, Output};

fn smarod(dir: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_smarod"))
        .current_dir(dir)
        .args(args)
        .output()
        .expect("run smarod")
}

fn config(dir: &Path, kind: &str, spring: usize, at_s: f64) -> String {
    let path = dir.join(format!("{kind}-{spring}.toml"));
    std::fs::write(
        &path,
        format!("[[faults]]\nkind = \"{kind}\"\nspring = {spring}\nat_s = {at_s}\n"),
    )
    .unwrap();
    path.display().to_string()
}

struct Caught {
    kind: String,
    spring: Option<u64>,
    off_after_onset_s: f64,
    json: serde_json::Value,
}

/// Runs `args` (which end with `--json`) on a plant with the fault; checks the exit, the one
/// line and the JSON; returns what the host named.
fn caught(dir: &Path, args: &[&str], kind: &str, spring: usize, at_s: f64, seed: u64) -> Caught {
    let cfg = config(dir, kind, spring, at_s);
    let seed = seed.to_string();
    let mut all: Vec<&str> = args.to_vec();
    all.extend(["--plant-config", &cfg, "--seed", &seed]);
    let out = smarod(dir, &all);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{args:?} {kind}: {err}");
    let lines: Vec<&str> = err.lines().filter(|l| !l.trim().is_empty()).collect();
    let last = lines.last().copied().unwrap_or("");
    assert!(last.starts_with("fault: "), "{args:?} {kind}: {err}");
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap_or_else(|e| {
        panic!(
            "{args:?} {kind}: JSON {e}: {}",
            String::from_utf8_lossy(&out.stdout)
        )
    });
    assert_eq!(v["status"], "fault", "{v}");
    let faults = v["faults"].as_array().expect("faults");
    let stop = faults
        .iter()
        .rev()
        .find(|f| !f["outputs_off_at_s"].is_null())
        .unwrap_or_else(|| panic!("no stopping fault in {v}"));
    // The injected onset is reported where the plant knows it.
    if stop["spring"].as_u64() == Some(spring as u64) {
        assert_eq!(stop["at_s"].as_f64(), Some(at_s), "{stop}");
    }
    assert!(last.contains(stop["kind"].as_str().unwrap()), "{last}");
    Caught {
        kind: stop["kind"].as_str().unwrap().to_string(),
        spring: stop["spring"].as_u64(),
        off_after_onset_s: stop["outputs_off_at_s"].as_f64().unwrap() - at_s,
        json: v.clone(),
    }
}

#[test]
fn every_injected_fault_stops_tracking_within_its_bar_and_the_log_has_it() {
    let dir = tempfile::tempdir().unwrap();
    let cases = [
        ("cell-stall", 1, &["cell-frozen"][..], 0.1),
        (
            "cell-unplugged",
            2,
            &["cell-frozen", "sensor-fault"][..],
            0.1,
        ),
        (
            "spring-break",
            3,
            &["slack-tendon", "no-heat-response"][..],
            5.0,
        ),
        ("heater-open", 1, &["no-heat-response"][..], 5.0),
        (
            "tendon-snap",
            2,
            &["slack-tendon", "no-heat-response"][..],
            5.0,
        ),
    ];
    for (seed, (kind, spring, named, bar_s)) in cases.into_iter().enumerate() {
        let log = dir.path().join(format!("{kind}.mcap"));
        let log_s = log.display().to_string();
        let c = caught(
            dir.path(),
            &[
                "track",
                "--trajectory",
                "heart",
                "--calibrate",
                "off",
                "--shakedown",
                "off",
                "--log",
                &log_s,
                "--json",
            ],
            kind,
            spring,
            40.0,
            seed as u64,
        );
        assert!(named.contains(&c.kind.as_str()), "{kind}: named {}", c.kind);
        assert_eq!(c.spring, Some(spring as u64), "{kind}: {}", c.json);
        assert!(
            (0.0..=bar_s).contains(&c.off_after_onset_s),
            "{kind}: outputs off {:.3} s after the onset (bar {bar_s} s)",
            c.off_after_onset_s
        );
        let data = smarod_controller::log::read_log(&log).unwrap();
        assert!(data.complete, "{kind}: the log is not finished");
        assert_eq!(data.metadata["outcome"]["status"], "fault", "{kind}");
        assert_eq!(
            data.counts.get("/faults"),
            Some(&1),
            "{kind}: {:?}",
            data.counts
        );
    }
}

#[test]
fn the_other_jobs_stop_on_a_fault_too() {
    let dir = tempfile::tempdir().unwrap();
    // The shakedown heats spring 2 from about 67 s (after 10 s of rest and spring 1).
    let c = caught(
        dir.path(),
        &["shakedown", "--json"],
        "heater-open",
        2,
        60.0,
        0,
    );
    assert_eq!((c.kind.as_str(), c.spring), ("no-heat-response", Some(2)));
    let c = caught(
        dir.path(),
        &["tension-track", "--freq-hz", "0.0362", "--json"],
        "spring-break",
        1,
        30.0,
        1,
    );
    assert_eq!((c.kind.as_str(), c.spring), ("slack-tendon", Some(1)));
    assert!(c.off_after_onset_s <= 5.0, "{}", c.off_after_onset_s);
    let c = caught(
        dir.path(),
        &["sense", "--duration-s", "40", "--json"],
        "cell-stall",
        3,
        20.0,
        2,
    );
    assert_eq!((c.kind.as_str(), c.spring), ("cell-frozen", Some(3)));
    assert!(c.off_after_onset_s <= 0.1, "{}", c.off_after_onset_s);
    let c = caught(
        dir.path(),
        &["weigh", "--load-g", "20", "--json"],
        "cell-unplugged",
        1,
        100.0,
        3,
    );
    assert_eq!(c.spring, Some(1), "{}", c.json);
    assert!(c.off_after_onset_s <= 0.1, "{}", c.off_after_onset_s);
}

#[test]
fn a_fault_free_run_reports_no_fault_and_its_plant_rod() {
    let dir = tempfile::tempdir().unwrap();
    let out = smarod(
        dir.path(),
        &[
            "track",
            "--trajectory",
            "circle",
            "--max-speed-mm-s",
            "8",
            "--calibrate",
            "off",
            "--no-log",
            "--json",
        ],
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["status"], "completed");
    assert_eq!(v["faults"], serde_json::json!([]), "{v}");
    assert!(v["plant_rod"]["solves"].as_u64().unwrap() > 0, "{v}");
    assert_eq!(v["plant_rod"]["failures"], 0, "{v}");
}

#[test]
fn a_bad_fault_entry_is_refused_by_key() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("bad.toml");
    std::fs::write(
        &path,
        "[[faults]]\nkind = \"cell-stall\"\nspring = 5\nat_s = 1\n",
    )
    .unwrap();
    let out = smarod(
        dir.path(),
        &[
            "track",
            "--trajectory",
            "heart",
            "--plant-config",
            path.to_str().unwrap(),
        ],
    );
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("faults.spring") && err.contains('5'), "{err}");
    assert_eq!(err.trim().lines().count(), 1, "{err}");
}

/// A fault before the tracking run (in the pre-run calibration, in the task's identification)
/// still ends with the log finished and the fault in it; an open heater is caught within 5 s
/// of the moment the loop asked the spring for more (`asked_at_s`, at or after the onset).
#[test]
fn a_fault_before_the_tracking_run_still_finishes_its_log() {
    let dir = tempfile::tempdir().unwrap();
    for (job, at_s, seed) in [
        (&["track", "--trajectory", "heart"][..], 60.0, 1),
        (
            &[
                "task",
                "pick-and-track",
                "--trajectory",
                "circle",
                "--object-g",
                "10",
            ][..],
            150.0,
            2,
        ),
    ] {
        let log = dir.path().join(format!("{}.mcap", job[0]));
        let log_s = log.display().to_string();
        let mut args = job.to_vec();
        args.extend(["--log", &log_s, "--json"]);
        let c = caught(
            dir.path(),
            &args,
            "heater-open",
            seed % 3 + 1,
            at_s,
            seed as u64,
        );
        assert_eq!(c.kind, "no-heat-response", "{job:?}: {}", c.json);
        let stop = c.json["faults"]
            .as_array()
            .unwrap()
            .iter()
            .rev()
            .find(|f| !f["outputs_off_at_s"].is_null())
            .unwrap();
        let asked = stop["asked_at_s"].as_f64().expect("asked_at_s");
        assert!(asked >= at_s, "{stop}");
        let off = stop["outputs_off_at_s"].as_f64().unwrap();
        assert!(
            off - asked <= 5.0,
            "{job:?}: {:.2} s after the ask",
            off - asked
        );
        let data = smarod_controller::log::read_log(&log).unwrap();
        assert!(data.complete, "{job:?}: the log is not finished");
        assert_eq!(data.metadata["outcome"]["status"], "fault", "{job:?}");
        assert!(
            data.counts.get("/faults").copied().unwrap_or(0) >= 1,
            "{job:?}: {:?}",
            data.counts
        );
    }
}

/// `smarod shakedown --write` on the healthy plant of `seed` (as a user runs it on the robot
/// before the job); returns the file.
fn shakedown_file(dir: &Path, seed: u64, plant_config: Option<&str>) -> String {
    let path = dir.join(format!("shakedown-{seed}.json"));
    let path_s = path.display().to_string();
    let seed_s = seed.to_string();
    let mut args = vec!["shakedown", "--write", &path_s, "--seed", &seed_s, "--json"];
    if let Some(c) = plant_config {
        args.extend(["--plant-config", c]);
    }
    let out = smarod(dir, &args);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    path_s
}

/// Issue #20's sense cell: spring 1's heater opens at 30 s while the script lowers its duty
/// (0.40 → 0.25 by 35 s). Given the shakedown, the monitor sees it cool as its shakedown
/// showed it cooling with the heater off, within 5 s of the onset (without it: 12.5 s).
#[test]
fn sense_with_the_shakedown_catches_an_open_heater_within_5_s_of_the_onset() {
    let dir = tempfile::tempdir().unwrap();
    let sd = shakedown_file(dir.path(), 0, None);
    let log = dir.path().join("sense.mcap");
    let log_s = log.display().to_string();
    let c = caught(
        dir.path(),
        &[
            "sense",
            "--duration-s",
            "60",
            "--shakedown",
            &sd,
            "--out",
            &log_s,
            "--json",
        ],
        "heater-open",
        1,
        30.0,
        0,
    );
    assert_eq!(
        (c.kind.as_str(), c.spring),
        ("no-heat-response", Some(1)),
        "{}",
        c.json
    );
    assert!(
        (0.0..=5.0).contains(&c.off_after_onset_s),
        "outputs off {:.3} s after the onset (bar 5 s): {}",
        c.off_after_onset_s,
        c.json
    );
    let data = smarod_controller::log::read_log(&log).unwrap();
    assert!(data.complete, "the log is not finished");
    assert_eq!(data.metadata["outcome"]["status"], "fault");
    assert_eq!(data.counts.get("/faults"), Some(&1), "{:?}", data.counts);
}

/// The same sense runs on healthy plants, given their shakedowns, raise no fault: the default
/// plant on seeds 0 and 1, and a 15 °C room (its springs cool fastest) on seed 2.
#[test]
fn sense_with_the_shakedown_raises_no_fault_on_a_healthy_plant() {
    let dir = tempfile::tempdir().unwrap();
    let base = smarod(dir.path(), &["plant-config"]);
    let cold = String::from_utf8_lossy(&base.stdout)
        .lines()
        .map(|l| {
            if l.trim_start().starts_with("ambient_c = ") {
                "ambient_c = 15.0".to_string()
            } else {
                l.to_string()
            }
        })
        .collect::<Vec<_>>()
        .join("\n");
    assert!(cold.contains("ambient_c = 15.0"), "{cold}");
    let cold_path = dir.path().join("cold.toml");
    std::fs::write(&cold_path, cold + "\n").unwrap();
    let cold_s = cold_path.display().to_string();
    for (seed, plant) in [(0, None), (1, None), (2, Some(cold_s.as_str()))] {
        let sd = shakedown_file(dir.path(), seed, plant);
        let seed_s = seed.to_string();
        let mut args = vec![
            "sense",
            "--duration-s",
            "60",
            "--shakedown",
            &sd,
            "--no-log",
            "--json",
            "--seed",
            &seed_s,
        ];
        if let Some(p) = plant {
            args.extend(["--plant-config", p]);
        }
        let out = smarod(dir.path(), &args);
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(out.status.success(), "seed {seed} {plant:?}: {err}");
        assert!(!err.contains("fault"), "seed {seed} {plant:?}: {err}");
        let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        assert!(v["cycles"].as_u64().unwrap() > 2900, "{v}");
        // Every run's JSON says what the monitor reported and counted (docs/faults.md).
        assert_eq!(v["faults"], serde_json::json!([]), "{v}");
        assert_eq!(v["fault_counters"]["watchdog_trips"], 0, "{v}");
    }
}

#[test]
fn a_file_that_is_not_a_shakedown_is_refused_by_sense() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("bad.json");
    std::fs::write(&path, "{\"springs\": []}\n").unwrap();
    let out = smarod(
        dir.path(),
        &["sense", "--shakedown", path.to_str().unwrap(), "--no-log"],
    );
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("--shakedown") && err.contains("bad.json"),
        "{err}"
    );
    assert_eq!(err.trim().lines().count(), 1, "{err}");
}
