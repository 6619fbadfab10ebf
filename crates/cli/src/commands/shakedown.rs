//! `smarod shakedown`: what each spring can do on the day, from the load cells alone: its
//! cold rest, its reach and rise speed under full heat, and its cooling curve (the tension it
//! cools back to). On the simulated plant by default, `--port` for the robot.

use super::common::{fault_exit, print_json, say};
use super::plant_step::PlantArgs;
use crate::error::{CliError, CliResult};
use smarod_controller::fault::{MonitorConfig, Supervised};
use smarod_controller::tension::{Shakedown, ShakedownConfig, ShakedownError, run_shakedown};
use smarod_hal_arduino::{ArduinoConfig, ArduinoRobot};
use std::path::PathBuf;

/// Measure each spring's cold rest, reach, rise and fall speed, and warm floor (with a fan:
/// the fall speed with it on too).
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Tension at which each spring's heating stops, N.
    #[arg(long, default_value_t = ShakedownConfig::default().target_n, allow_hyphen_values = true)]
    pub target_n: f64,
    /// Cooling recorded after each heating, s.
    #[arg(long, default_value_t = ShakedownConfig::default().cool_s, allow_hyphen_values = true)]
    pub cool_s: f64,
    /// Serial port of the real robot (default: the simulated plant).
    #[arg(long, value_parser = crate::args::parse_port, conflicts_with = "plant_config")]
    pub port: Option<String>,
    #[command(flatten)]
    pub plant: PlantArgs,
    /// Write the whole measurement (every spring's cooling curve, rest, speeds) as JSON, for
    /// `smarod sense --shakedown FILE`: the fault monitor then judges each spring's cooling
    /// against its own curve.
    #[arg(long, value_name = "FILE")]
    pub write: Option<PathBuf>,
    /// Print one JSON object instead of a table.
    #[arg(long)]
    pub json: bool,
}

fn config_error<E: std::error::Error>(e: ShakedownError<E>) -> CliError {
    match e {
        ShakedownError::BadConfig { name, value, limit } => {
            let flag = name.replace('_', "-");
            CliError::BadInput(format!("--{flag} {value} is out of range: must be {limit}"))
        }
        other => CliError::Runtime(other.to_string()),
    }
}

/// Runs `smarod shakedown`.
pub fn run(args: Args) -> CliResult {
    if let Some(path) = &args.write {
        crate::args::check_output("--write", path)?;
    }
    let config = ShakedownConfig {
        target_n: args.target_n,
        cool_s: args.cool_s,
        ..ShakedownConfig::default()
    };
    let (s, backend, faults) = match &args.port {
        None => {
            let mut plant = args.plant.plant()?;
            let injected = plant.config().faults.clone();
            let mut sup = Supervised::new(&mut plant, MonitorConfig::default());
            let s = run_shakedown(&mut sup, &config);
            if let Some(e) = fault_exit(&sup, args.json, &injected) {
                return Err(e);
            }
            let mut faults = sup.faults().to_vec();
            smarod_jobs::onsets(&mut faults, &injected);
            (s.map_err(config_error)?, "simulation", faults)
        }
        Some(port) => {
            let mut hw = ArduinoRobot::open(port, ArduinoConfig::default())
                .map_err(|e| CliError::Runtime(format!("--port {port}: {e}")))?;
            let mut sup = Supervised::new(&mut hw, MonitorConfig::default());
            let s = run_shakedown(&mut sup, &config);
            if let Some(e) = fault_exit(&sup, args.json, &[]) {
                return Err(e);
            }
            let faults = sup.faults().to_vec();
            (s.map_err(config_error)?, "robot", faults)
        }
    };
    if let Some(path) = &args.write {
        write(path, &s)?;
    }
    report(&args, &s, backend, &faults)
}

/// Writes the shakedown `s` to `path` as JSON (what [`read`] reads back).
fn write(path: &std::path::Path, s: &Shakedown) -> CliResult {
    let text = serde_json::to_string_pretty(s).map_err(|e| CliError::Runtime(e.to_string()))?;
    std::fs::write(path, text + "\n")
        .map_err(|e| CliError::Runtime(format!("--write {}: {e}", path.display())))
}

/// Reads a shakedown written by `smarod shakedown --write`; `flag` names the option in the
/// error.
pub fn read(flag: &str, path: &std::path::Path) -> CliResult<Shakedown> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| CliError::BadInput(format!("{flag} {}: {e}", path.display())))?;
    serde_json::from_str(&text).map_err(|e| {
        CliError::BadInput(format!(
            "{flag} {}: not a shakedown written by `smarod shakedown --write` ({e})",
            path.display()
        ))
    })
}

fn report(
    args: &Args,
    s: &Shakedown,
    backend: &str,
    faults: &[smarod_controller::fault::Fault],
) -> CliResult {
    if args.json {
        let mut out = s.json();
        out["backend"] = backend.into();
        out["seed"] = args.plant.seed.into();
        out["faults"] = serde_json::json!(faults);
        return print_json(&out);
    }
    let fan = s.springs.iter().any(|p| p.fan.is_some());
    say!(
        "shakedown on the {backend}: each spring heated to {} N, then cooled {} s{} ({:.0} s in all)",
        s.config.target_n,
        s.config.cool_s,
        if fan {
            ", twice: fan off, then (heated again) fan on"
        } else {
            ""
        },
        s.duration_s
    );
    say!(
        "spring  cold rest N  reach N  heat s  rise N/s  fall N/s  warm floor N{}",
        if fan {
            "  fan-on fall N/s  fan speed-up"
        } else {
            ""
        }
    );
    for (i, p) in s.springs.iter().enumerate() {
        let fan_columns = match &p.fan {
            Some(f) => format!(
                "  {:>15.3}  {:>12}",
                f.fall_n_per_s,
                p.fan_speedup()
                    .map_or_else(|| "-".to_string(), |k| format!("{k:.2}"))
            ),
            None => String::new(),
        };
        say!(
            "{:>6}  {:>11.3}  {:>7.3}{} {:>6.1}  {:>8.3}  {:>8.3}  {:>12.3}{fan_columns}",
            i + 1,
            p.cold_rest_n,
            p.reach_n,
            if p.reached_target { ' ' } else { '!' },
            p.heat_s,
            p.rise_n_per_s,
            p.fall_n_per_s,
            p.warm_floor_n()
        );
    }
    if s.springs.iter().any(|p| !p.reached_target) {
        say!(
            "! did not reach {} N within {} s",
            s.config.target_n,
            s.config.heat_max_s
        );
    }
    Ok(())
}
