//! `smarod twin`: the real firmware in the emulator, closed on the simulated plant. Prints
//! `pty PATH` first; `smarod hello|weigh|track --port PATH` then run through it as on the
//! robot. Runs until Ctrl-C or `quit` on stdin. The plant config's `[[faults]]` reach the
//! firmware (a `cell-unplugged` cell's HX711 stops answering at its `at_s`), `--hangup-at-s`
//! pulls the USB link at a given time, and the JSON summary lists when the firmware's outputs
//! went off and came back.

use super::common::say;
use std::io::{BufRead, Write};
use std::path::PathBuf;
use std::sync::atomic::Ordering;
use std::sync::mpsc;
use std::time::Duration;

use super::common::print_json;
use super::plant_step::PlantArgs;
use crate::error::{CliError, CliResult};
use serde_json::json;
use smarod_sim_plant::SimPlant;
use smarod_twin::{OutputEdge, Twin, TwinConfig, TwinError, TwinStatus};

/// `--backend` of `track` and `weigh`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum Backend {
    /// The simulated plant, stepped directly (no firmware).
    #[default]
    Sim,
    /// The twin: the firmware in the emulator on the simulated plant, through its pty.
    Twin,
}

/// Runs the firmware in the emulator on the simulated plant and prints its pseudo-terminal.
#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(flatten)]
    pub plant: PlantArgs,
    /// Mass carried at the plant's tip, grams (0..=500).
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    pub load_g: f64,
    /// Wall time between two exchanges of duties and load-cell counts with the emulator, ms
    /// (1..=50).
    #[arg(long, default_value_t = 10)]
    pub tick_ms: u64,
    /// Firmware folder (its build/smarod.elf and build/smarod-harness; built with make).
    #[arg(long, value_name = "DIR")]
    pub firmware_dir: Option<PathBuf>,
    /// Pull the USB link (the pty closes; a new one opens under a new name, printed as `pty
    /// PATH`) once the emulator's clock reaches S seconds.
    #[arg(long, value_name = "S", allow_hyphen_values = true)]
    pub hangup_at_s: Option<f64>,
    /// At the end, print one JSON object instead of a table (the first line stays `pty PATH`).
    #[arg(long)]
    pub json: bool,
}

/// Maps a twin error: a configuration the twin cannot use is bad input, the rest runtime.
pub fn twin_error(e: TwinError) -> CliError {
    match e {
        TwinError::BadCalibration { .. } | TwinError::BadTime { .. } => {
            CliError::BadInput(e.to_string())
        }
        other => CliError::Runtime(format!("twin: {other}")),
    }
}

/// The host's link configuration for `--backend twin`: the defaults with timeouts for an
/// emulator that may run at a fraction of real time on a loaded machine (telemetry every
/// 20 ms of its clock can be 100 ms or more of wall time apart).
pub fn host_config() -> smarod_hal_arduino::ArduinoConfig {
    smarod_hal_arduino::ArduinoConfig {
        response_timeout: Duration::from_millis(1500),
        telemetry_timeout: Duration::from_millis(1500),
        boot_timeout: Duration::from_secs(5),
        ..smarod_hal_arduino::ArduinoConfig::default()
    }
}

/// Starts a twin on `plant` with the default configuration (for `track`/`weigh --backend
/// twin`), pulling its USB link when the emulator's clock reaches `hangup_at_s`.
pub fn start(plant: SimPlant, hangup_at_s: Option<f64>) -> CliResult<Twin> {
    let config = TwinConfig {
        hangup_at_s,
        ..TwinConfig::default()
    };
    Twin::start(plant, &config).map_err(twin_error)
}

/// What the twin's pins did so far, as JSON: the faults the plant applied and every output
/// edge (emulator time), so a fault's onset-to-outputs-off is measured at the pins.
pub fn pins_json(twin: &Twin) -> serde_json::Value {
    // After a pulled link or a host fault the firmware's watchdog may still be counting: give
    // it (and the twin's record of its pins) a few seconds of wall time.
    let until = std::time::Instant::now() + Duration::from_secs(5);
    while twin.status().outputs_on && std::time::Instant::now() < until {
        std::thread::sleep(Duration::from_millis(20));
    }
    json!({
        "applied_faults": applied_json(&twin.applied_faults()),
        "hangup_at_s": twin.status().hangup_at_s,
        "output_edges": edges_json(&twin.output_edges()),
    })
}

/// The faults the plant applied, as JSON: `[{"kind", "spring", "at_s", "applied_at_s"}, ...]`.
fn applied_json(faults: &[smarod_twin::AppliedFault]) -> serde_json::Value {
    serde_json::Value::Array(
        faults
            .iter()
            .map(|f| {
                json!({
                    "kind": f.fault.kind.as_str(),
                    "spring": f.fault.spring,
                    "at_s": f.fault.at_s,
                    "applied_at_s": f.applied_at_s,
                })
            })
            .collect(),
    )
}

/// `--twin-hangup-at-s` without the twin is bad input.
pub fn no_hangup_without_twin(hangup_at_s: Option<f64>) -> CliResult {
    match hangup_at_s {
        Some(t) => Err(CliError::BadInput(format!(
            "--twin-hangup-at-s {t} needs --backend twin"
        ))),
        None => Ok(()),
    }
}

/// The output edges as JSON: `[{"at_s", "wall_s", "on"}, ...]`.
pub fn edges_json(edges: &[OutputEdge]) -> serde_json::Value {
    serde_json::Value::Array(
        edges
            .iter()
            .map(|e| json!({"at_s": e.at_s, "wall_s": e.wall_s, "on": e.on}))
            .collect(),
    )
}

fn status_line(s: &TwinStatus) -> String {
    let tip = s.plant.tip_m.map(|v| v * 1e3);
    let off = s
        .outputs_off_at_s
        .map_or_else(|| "-".to_string(), |t| format!("{t:.4}"));
    format!(
        "status emulator_s {:.3} wall_s {:.3} duties {:.4} {:.4} {:.4} pump {} counts {} {} {} forces_n {:.4} {:.4} {:.4} tip_mm {:.3} {:.3} {:.3} outputs_on {} outputs_off_at_s {off}",
        s.emulator_time_s,
        s.wall_time_s,
        s.duties[0],
        s.duties[1],
        s.duties[2],
        u8::from(s.pump_on),
        s.counts[0],
        s.counts[1],
        s.counts[2],
        s.plant.forces_n[0],
        s.plant.forces_n[1],
        s.plant.forces_n[2],
        tip[0],
        tip[1],
        tip[2],
        u8::from(s.outputs_on)
    )
}

/// Runs `smarod twin`.
pub fn run(args: Args) -> CliResult {
    if !(1..=50).contains(&args.tick_ms) {
        return Err(CliError::BadInput(format!(
            "--tick-ms {} is out of range: must be within 1..=50",
            args.tick_ms
        )));
    }
    let mut plant = args.plant.plant()?;
    plant
        .set_load_kg(args.load_g * 1e-3)
        .map_err(|e| CliError::BadInput(format!("--load-g {}: {e}", args.load_g)))?;
    let config = TwinConfig {
        firmware_dir: args
            .firmware_dir
            .clone()
            .unwrap_or_else(smarod_twin::default_firmware_dir),
        tick: Duration::from_millis(args.tick_ms),
        hangup_at_s: args.hangup_at_s,
        ..TwinConfig::default()
    };
    let twin = Twin::start(plant, &config).map_err(twin_error)?;
    say!("pty {}", twin.pty());
    let mut pty = twin.pty();
    let _ = std::io::stdout().flush();

    let stop = super::stop_on_ctrl_c();
    // Commands on stdin: `hangup` (pull the link), `status`, `quit`. End of input is not a
    // stop (the twin may run in the background with stdin closed).
    let (tx, rx) = mpsc::channel::<String>();
    std::thread::spawn(move || {
        for line in std::io::stdin().lock().lines() {
            match line {
                Ok(l) => {
                    if tx.send(l.trim().to_string()).is_err() {
                        return;
                    }
                }
                Err(_) => return,
            }
        }
    });
    while !stop.load(Ordering::SeqCst) {
        if !twin.is_running() {
            break;
        }
        // A hangup at --hangup-at-s: say the new path, as the `hangup` command does.
        let now = twin.pty();
        if now != pty {
            say!("pty {now}");
            pty = now;
        }
        match rx.recv_timeout(Duration::from_millis(50)) {
            Ok(cmd) => match cmd.as_str() {
                "hangup" => match twin.hangup() {
                    Ok(p) => {
                        say!("pty {p}");
                        pty = p;
                    }
                    Err(e) => say!("error {e}"),
                },
                "status" => say!("{}", status_line(&twin.status())),
                "quit" => break,
                "" => {}
                other => say!("error unknown command {other:?} (hangup, status, quit)"),
            },
            Err(mpsc::RecvTimeoutError::Timeout) => {}
            Err(mpsc::RecvTimeoutError::Disconnected) => {
                std::thread::sleep(Duration::from_millis(50));
            }
        }
        let _ = std::io::stdout().flush();
    }
    let edges = twin.output_edges();
    let faults = twin.applied_faults();
    let s = twin.stop().map_err(twin_error)?;
    let factor = if s.wall_time_s > 0.0 {
        s.emulator_time_s / s.wall_time_s
    } else {
        0.0
    };
    if args.json {
        return print_json(&json!({
            "emulator_time_s": s.emulator_time_s,
            "wall_time_s": s.wall_time_s,
            "real_time_factor": factor,
            "ticks": s.ticks,
            "plant_time_s": s.plant.time_s,
            "seed": args.plant.seed,
            "output_edges": edges_json(&edges),
            "outputs_off_at_s": s.outputs_off_at_s,
            "hangup_at_s": s.hangup_at_s,
            "applied_faults": applied_json(&faults),
        }));
    }
    say!(
        "twin stopped: {:.1} s emulator time in {:.1} s wall (x{:.2}), {} ticks",
        s.emulator_time_s,
        s.wall_time_s,
        factor,
        s.ticks
    );
    Ok(())
}
