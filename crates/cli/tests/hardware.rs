//! `smarod ports` and `smarod hello`, the latter against the real firmware in simavr
//! (firmware/harness; built with `make -C firmware`, see crates/hal-arduino/tests/emulator.rs).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::io::{BufRead, BufReader, Write};
use std::path::Path;
use std::process::{Command, Output, Stdio};

fn smarod(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_smarod"))
        .args(args)
        .output()
        .expect("run smarod")
}

#[test]
fn ports_json_lists_the_ports_it_counts() {
    let out = smarod(&["ports", "--json"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(
        v["count"].as_u64().unwrap() as usize,
        v["ports"].as_array().unwrap().len()
    );
}

#[test]
fn hello_on_a_missing_port_is_a_runtime_error_naming_it() {
    let out = smarod(&["hello", "--port", "/dev/smarod-no-such-port"]);
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("/dev/smarod-no-such-port"));
}

#[test]
fn hello_timeout_out_of_range_is_bad_input() {
    let out = smarod(&["hello", "--port", "/dev/null", "--timeout-ms", "0"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("1..=10000"));
}

#[test]
fn hello_prints_the_emulated_firmware_identity() {
    let fw = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../firmware");
    let make = Command::new("make")
        .arg("-C")
        .arg(&fw)
        .args(["all", "harness"])
        .output();
    let make = make.expect("make is needed (scripts/install-firmware-deps)");
    assert!(
        make.status.success(),
        "make -C firmware all harness failed (AVR toolchain or simavr missing? run \
         scripts/install-firmware-deps):\n{}",
        String::from_utf8_lossy(&make.stderr)
    );
    let mut child = Command::new(fw.join("build/smarod-harness"))
        .arg(fw.join("build/smarod.elf"))
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let mut stdin = child.stdin.take().unwrap();
    let mut line = String::new();
    BufReader::new(child.stdout.take().unwrap())
        .read_line(&mut line)
        .unwrap();
    let pty = line.trim().strip_prefix("pty ").unwrap().to_string();
    std::thread::sleep(std::time::Duration::from_millis(200));
    let out = smarod(&["hello", "--port", &pty, "--json", "--timeout-ms", "2000"]);
    let _ = writeln!(stdin, "quit");
    let _ = child.wait();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["firmware_version"], "0.2.0");
    assert_eq!(v["fan"], false);
    assert_eq!(v["protocol_version"], 1);
    assert_eq!(v["channels"], 3);
    assert_eq!(v["watchdog_ms"], 250);
    assert_eq!(v["reset_cause"], serde_json::json!(["power-on"]));
}
