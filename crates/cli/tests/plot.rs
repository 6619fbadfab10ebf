//! `smarod plot` on a run log written by the controller's RunLog.
#![allow(clippy::unwrap_used, clippy::panic)] // tests may unwrap (STANDARDS.md), helpers included

use smarod_controller::StatusFlags;
use smarod_controller::log::{CycleRecord, LogOptions, RunLog, RunStatus};
use std::process::Command;

fn write_log(path: &std::path::Path, cycles: usize) {
    let mut log = RunLog::create(path, &serde_json::json!({}), LogOptions::default()).unwrap();
    for k in 0..cycles {
        let t = k as f64 * 0.02;
        let a = t * 0.5;
        let reference = [0.02 * a.cos(), 0.02 * a.sin(), 0.115];
        let est = [reference[0] + 0.0005, reference[1], 0.115];
        let bb = [[0.0, 0.0, 0.0], [0.005, 0.0, 0.06], est];
        log.write_cycle(&CycleRecord {
            time_s: t,
            desired_n: [1.0 + a.sin(), 0.5, 0.2],
            measured_n: [1.0 + (a - 0.1).sin(), 0.5, 0.25],
            status: StatusFlags(0),
            duties: [0.3, 0.1, 0.0],
            fan_duty: None,
            reference_tip_m: reference,
            reference_label: None,
            lead_in: t < 0.5,
            estimated_tip_m: est,
            true_tip_m: Some([reference[0], reference[1] + 0.001, 0.115]),
            load_kg: 0.0,
            load_sigma_kg: None,
            true_load_kg: None,
            backbone_m: &bb,
            sigma: None,
        })
        .unwrap();
    }
    log.finish(RunStatus::Completed, &serde_json::Value::Null)
        .unwrap();
}

#[test]
fn plot_writes_an_svg_with_the_three_panels() {
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("run.mcap");
    let svg = dir.path().join("run.svg");
    write_log(&log, 300);
    let out = Command::new(env!("CARGO_BIN_EXE_smarod"))
        .args([
            "plot",
            log.to_str().unwrap(),
            "-o",
            svg.to_str().unwrap(),
            "--json",
        ])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["cycles"], 300);
    assert_eq!(v["complete"], true);
    assert_eq!(v["tracking_from_s"], 0.5);
    let text = std::fs::read_to_string(&svg).unwrap();
    assert!(text.starts_with("<svg"));
    for caption in [
        "Tip in XY",
        "Tip error",
        "Tensions",
        "true tip",
        "estimated tip",
        "reference",
    ] {
        assert!(text.contains(caption), "no '{caption}' in the SVG");
    }
    // Reference, true and estimated in XY, two error curves, 3 measured + 3 dashed tensions.
    assert!(text.matches("<polyline").count() >= 3 + 2 + 3);
}

#[test]
fn plot_refuses_a_file_that_is_not_a_run_log() {
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("bad.mcap");
    std::fs::write(&bad, "not mcap").unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_smarod"))
        .args(["plot", bad.to_str().unwrap()])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("not an MCAP run log"));
}
