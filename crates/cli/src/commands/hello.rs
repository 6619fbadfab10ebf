//! `smarod hello --port PATH`: the firmware's identity.

use super::common::print_json;
use super::common::say;
use crate::error::{CliError, CliResult};
use serde_json::json;
use smarod_hal_arduino::{ArduinoConfig, ArduinoRobot};

/// Says hello to the Arduino firmware and prints its identity.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Serial port of the Arduino (e.g. /dev/ttyACM0; `smarod ports` lists them).
    #[arg(long, value_parser = crate::args::parse_port)]
    pub port: String,
    /// How long to wait for the firmware in all, milliseconds (1–10000). Opening the port
    /// resets an Uno, whose bootloader takes about 1.5 s before the firmware answers.
    #[arg(long, default_value_t = 3000)]
    pub timeout_ms: u64,
    /// Print one JSON object instead of a table.
    #[arg(long)]
    pub json: bool,
}

fn reset_causes(mcusr: u8) -> Vec<&'static str> {
    let names = [
        (1, "power-on"),
        (2, "external"),
        (4, "brown-out"),
        (8, "watchdog"),
    ];
    names
        .iter()
        .filter(|(bit, _)| mcusr & bit != 0)
        .map(|(_, n)| *n)
        .collect()
}

/// Runs `smarod hello`.
pub fn run(args: Args) -> CliResult {
    if !(1..=10_000).contains(&args.timeout_ms) {
        return Err(CliError::BadInput(format!(
            "--timeout-ms {} is out of range: must be within 1..=10000",
            args.timeout_ms
        )));
    }
    // One hello at most every 300 ms until the timeout: the whole wait is --timeout-ms.
    let total = std::time::Duration::from_millis(args.timeout_ms);
    let per_try = total.min(std::time::Duration::from_millis(300));
    let config = ArduinoConfig {
        response_timeout: per_try,
        boot_timeout: total.saturating_sub(per_try),
        ..ArduinoConfig::default()
    };
    let mut robot =
        ArduinoRobot::open(&args.port, config).map_err(|e| CliError::Runtime(e.to_string()))?;
    let h = robot.identity();
    let stats = robot
        .firmware_stats()
        .map_err(|e| CliError::Runtime(e.to_string()))?;
    let [major, minor, patch] = h.firmware_version;
    let version = format!("{major}.{minor}.{patch}");
    let stored = [0u8, 1, 2].map(|i| h.calibration_stored & (1 << i) != 0);
    if args.json {
        return print_json(&json!({
            "port": args.port,
            "firmware_version": version,
            "protocol_version": h.protocol_version,
            "channels": h.channels,
            "telemetry_hz": h.telemetry_hz,
            "watchdog_ms": h.watchdog_ms,
            "duty_cap_percent": f64::from(h.duty_cap) / 100.0,
            "reset_cause": reset_causes(h.reset_cause),
            "calibration_stored": stored,
            "fan": smarod_controller::Hardware::has_fan(&robot),
            "firmware_rx_frames": stats.rx_frames,
            "firmware_rx_errors": stats.rx_errors(),
        }));
    }
    say!("port                {}", args.port);
    say!("firmware            {version}");
    say!("protocol version    {}", h.protocol_version);
    say!("channels            {}", h.channels);
    say!("telemetry           {} Hz", h.telemetry_hz);
    say!("command watchdog    {} ms", h.watchdog_ms);
    say!("duty cap            {:.2} %", f64::from(h.duty_cap) / 100.0);
    say!(
        "reset cause         {}",
        reset_causes(h.reset_cause).join(", ")
    );
    say!(
        "calibration stored  {}",
        stored.map(|s| if s { "yes" } else { "no" }).join(" ")
    );
    say!(
        "fan                 {}",
        if smarod_controller::Hardware::has_fan(&robot) {
            "fitted (A1)"
        } else {
            "none"
        }
    );
    say!(
        "rx frames / errors  {} / {}",
        stats.rx_frames,
        stats.rx_errors()
    );
    Ok(())
}
