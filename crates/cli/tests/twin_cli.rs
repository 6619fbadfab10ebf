//! `smarod twin` and `smarod hello --timeout-ms` from the command line. The twin builds the
//! firmware and the simavr harness with make (scripts/install-firmware-deps installs them).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::io::{BufRead, BufReader, Write};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

#[test]
fn hello_honours_a_short_timeout_on_a_silent_port() {
    // A pseudo-terminal nobody answers on (Python's pty module holds the other end).
    let mut holder = Command::new("python3")
        .args([
            "-c",
            "import os,sys,time; m,s=os.openpty(); print(os.ttyname(s), flush=True); sys.stdin.read()",
        ])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .spawn()
        .expect("python3 is needed for this test");
    let mut path = String::new();
    BufReader::new(holder.stdout.take().unwrap())
        .read_line(&mut path)
        .unwrap();
    let start = Instant::now();
    let out = Command::new(env!("CARGO_BIN_EXE_smarod"))
        .args(["hello", "--port", path.trim(), "--timeout-ms", "100"])
        .output()
        .unwrap();
    let took = start.elapsed();
    drop(holder.stdin.take());
    let _ = holder.wait();
    let err = String::from_utf8_lossy(&out.stderr);
    eprintln!("measured: hello --timeout-ms 100 on a silent pty returned after {took:?}: {err}");
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("100 ms"), "{err}");
    // It used to keep saying hello for the 3 s boot timeout whatever --timeout-ms said.
    assert!(took < Duration::from_millis(2000), "took {took:?}");
}

#[test]
fn hello_runs_unchanged_through_the_twin() {
    let mut twin = Command::new(env!("CARGO_BIN_EXE_smarod"))
        .args(["twin", "--seed", "2", "--json"])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let mut stdin = twin.stdin.take().unwrap();
    let mut stdout = BufReader::new(twin.stdout.take().unwrap());
    let mut first = String::new();
    stdout.read_line(&mut first).unwrap();
    let pty = first
        .trim()
        .strip_prefix("pty ")
        .unwrap_or_else(|| panic!("first line {first:?}"))
        .to_string();
    let out = Command::new(env!("CARGO_BIN_EXE_smarod"))
        .args(["hello", "--port", &pty, "--json"])
        .output()
        .unwrap();
    writeln!(stdin, "quit").unwrap();
    let mut rest = String::new();
    for line in stdout.lines() {
        rest.push_str(&line.unwrap());
        rest.push('\n');
    }
    let status = twin.wait().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["firmware_version"], "0.2.0");
    assert_eq!(v["fan"], false);
    assert_eq!(v["protocol_version"], 1);
    // The twin stored the plant's load-cell calibration in the firmware's EEPROM.
    assert_eq!(
        v["calibration_stored"],
        serde_json::json!([true, true, true])
    );
    assert!(status.success(), "twin exit {status:?}");
    let summary: serde_json::Value = serde_json::from_str(&rest).unwrap();
    assert!(
        summary["emulator_time_s"].as_f64().unwrap() > 0.0,
        "{summary}"
    );
    assert!(summary["ticks"].as_u64().unwrap() > 0, "{summary}");
}
