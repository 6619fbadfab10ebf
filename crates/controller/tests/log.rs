//! The MCAP run log, written directly and read back.
#![allow(clippy::unwrap_used, clippy::panic)] // tests may unwrap (STANDARDS.md), helpers included

use smarod_controller::StatusFlags;
use smarod_controller::log::{CycleRecord, LogOptions, RunLog, RunStatus, read_log, topics};

const RATE_HZ: f64 = 50.0;

fn backbone(t: f64) -> Vec<[f64; 3]> {
    (0..11)
        .map(|k| {
            let s = k as f64 / 10.0 * 0.12;
            [0.01 * t.sin() * s / 0.12, 0.0, s]
        })
        .collect()
}

fn write_cycles(log: &mut RunLog, cycles: usize, with_true_tip: bool) {
    for k in 0..cycles {
        let t = k as f64 / RATE_HZ;
        let bb = backbone(t);
        let tip = *bb.last().unwrap();
        log.write_cycle(&CycleRecord {
            time_s: t,
            desired_n: [1.0, 0.5, 0.2],
            measured_n: [0.9, 0.5, 0.25],
            status: StatusFlags(0),
            duties: [0.3, 0.1, 0.0],
            fan_duty: None,
            reference_tip_m: [0.01, 0.0, 0.119],
            reference_label: Some("W"),
            lead_in: t < 0.5,
            estimated_tip_m: tip,
            true_tip_m: with_true_tip.then_some([tip[0] + 1e-4, tip[1], tip[2]]),
            load_kg: 0.01,
            load_sigma_kg: None,
            true_load_kg: None,
            backbone_m: &bb,
            sigma: None,
        })
        .unwrap();
    }
}

#[test]
fn log_of_a_short_run_holds_every_channel_with_the_right_count() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.mcap");
    let config = serde_json::json!({"trajectory": "test", "rate_hz": RATE_HZ});
    let mut log = RunLog::create(&path, &config, LogOptions::default()).unwrap();
    log.write_reference_path(&[[0.0, 0.0, 0.12], [0.01, 0.0, 0.119]])
        .unwrap();
    let cycles = 173; // 3.44 s of plant time
    write_cycles(&mut log, cycles, true);
    log.finish(
        RunStatus::Completed,
        &serde_json::json!({"max_error_pct": 1.0}),
    )
    .unwrap();

    let data = read_log(&path).unwrap();
    assert!(data.complete);
    for topic in [
        topics::DESIRED_TENSIONS,
        topics::MEASURED_TENSIONS,
        topics::DUTIES,
        topics::REFERENCE_TIP,
        topics::ESTIMATED_TIP,
        topics::TRUE_TIP,
        topics::LOAD,
    ] {
        assert_eq!(data.count(topic), cycles, "{topic}");
    }
    // Backbone every 5th cycle (cycles 0, 5, ..., 170).
    assert_eq!(data.count(topics::BACKBONE), 35);
    assert_eq!(data.last_backbone_points, 11);
    // Tip path at t = 1, 2, 3 s and once at the end.
    assert_eq!(data.count(topics::TIP_PATH), 4);
    assert_eq!(data.count(topics::REFERENCE_PATH), 1);
    assert_eq!(data.count(topics::TF), 1);
    assert_eq!(data.desired[7].tension_n, [1.0, 0.5, 0.2]);
    assert!((data.measured[50].time_s - 1.0).abs() < 1e-12);
    assert_eq!(data.reference[0].label.as_deref(), Some("W"));
    assert!((data.true_tip[3].error_m.unwrap() - data.estimated[3].error_m.unwrap()).abs() < 2e-4);
    assert_eq!(data.metadata["run"]["version"], env!("CARGO_PKG_VERSION"));
    assert!(data.metadata["run"]["config"].contains("\"trajectory\":\"test\""));
    assert_eq!(data.metadata["outcome"]["status"], "completed");
}

#[test]
fn true_tip_channel_stays_empty_without_a_tracker() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.mcap");
    let mut log = RunLog::create(&path, &serde_json::json!({}), LogOptions::default()).unwrap();
    write_cycles(&mut log, 20, false);
    log.finish(RunStatus::Stopped, &serde_json::Value::Null)
        .unwrap();
    let data = read_log(&path).unwrap();
    assert_eq!(data.count(topics::TRUE_TIP), 0);
    assert_eq!(data.count(topics::ESTIMATED_TIP), 20);
    assert_eq!(data.metadata["outcome"]["status"], "stopped");
}

#[test]
fn a_log_dropped_mid_run_is_finished_and_says_aborted() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.mcap");
    {
        let mut log = RunLog::create(&path, &serde_json::json!({}), LogOptions::default()).unwrap();
        write_cycles(&mut log, 30, true);
        // dropped here without finish, as on an error that unwinds out of the loop
    }
    let data = read_log(&path).unwrap();
    assert!(data.complete);
    assert_eq!(data.count(topics::DUTIES), 30);
    assert_eq!(data.metadata["outcome"]["status"], "aborted");
}

#[test]
fn a_killed_run_leaves_every_chunk_up_to_the_last_flush_readable() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.mcap");
    let mut log = RunLog::create(&path, &serde_json::json!({}), LogOptions::default()).unwrap();
    // 3.5 s of cycles: flushes happen at t = 1, 2 and 3 s (cycles 50, 100, 150).
    write_cycles(&mut log, 175, true);
    // SIGKILL: nothing more reaches the file, no Drop, no summary.
    std::mem::forget(log);
    let data = read_log(&path).unwrap();
    assert!(!data.complete);
    assert_eq!(data.count(topics::MEASURED_TENSIONS), 151);
    assert_eq!(data.count(topics::DUTIES), 151);
    assert!(data.metadata.contains_key("run"));
    assert!(!data.metadata.contains_key("outcome"));
}

#[test]
fn same_run_writes_the_same_bytes() {
    let dir = tempfile::tempdir().unwrap();
    let mut files = Vec::new();
    for name in ["a.mcap", "b.mcap"] {
        let path = dir.path().join(name);
        let mut log = RunLog::create(
            &path,
            &serde_json::json!({"seed": 1}),
            LogOptions::default(),
        )
        .unwrap();
        write_cycles(&mut log, 120, true);
        log.finish(RunStatus::Completed, &serde_json::Value::Null)
            .unwrap();
        files.push(std::fs::read(&path).unwrap());
    }
    assert_eq!(files[0], files[1]);
}

#[test]
fn a_file_that_is_not_mcap_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("x.mcap");
    std::fs::write(&path, b"x_mm,y_mm\n").unwrap();
    let err = read_log(&path).unwrap_err();
    assert!(err.to_string().contains("not an MCAP run log"), "{err}");
}

#[test]
fn tip_path_stays_bounded_on_a_long_run() {
    use smarod_controller::log::MAX_PATH_POSES;
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.mcap");
    let options = LogOptions {
        path_sample_s: 0.02,
        path_period_s: 10.0,
        ..LogOptions::default()
    };
    let mut log = RunLog::create(&path, &serde_json::json!({}), options).unwrap();
    write_cycles(&mut log, 3000, false); // 60 s: 3000 samples at 0.02 s if unbounded
    log.finish(RunStatus::Completed, &serde_json::Value::Null)
        .unwrap();
    let bytes = std::fs::read(&path).unwrap();
    let mut largest = 0;
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        if m.channel.topic == topics::TIP_PATH {
            let v: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
            largest = largest.max(v["poses"].as_array().unwrap().len());
        }
    }
    assert!(
        (MAX_PATH_POSES / 2..MAX_PATH_POSES).contains(&largest),
        "{largest}"
    );
}
