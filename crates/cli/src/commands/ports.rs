//! `smarod ports`: the serial ports of this machine (where the Arduino may be).

use super::common::print_json;
use super::common::say;
use crate::error::{CliError, CliResult};
use serde_json::json;

/// Lists serial ports.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Print one JSON object instead of a table.
    #[arg(long)]
    pub json: bool,
}

/// Runs `smarod ports`.
pub fn run(args: Args) -> CliResult {
    let ports = smarod_hal_arduino::list_ports().map_err(|e| CliError::Runtime(e.to_string()))?;
    if args.json {
        return print_json(&json!({ "ports": ports, "count": ports.len() }));
    }
    if ports.is_empty() {
        say!("no serial ports found");
    }
    for p in &ports {
        say!("{p}");
    }
    Ok(())
}
