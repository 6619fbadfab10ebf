//! Subcommands. Each file holds a clap `Args` struct and a `run` function; results go to
//! stdout (a table, or one JSON object with `--json`), errors to stderr with exit 2 (bad
//! input) or 1 (runtime failure).

use crate::error::CliResult;

pub mod common;
pub mod fk;
pub mod hello;
pub mod identify;
pub mod ik;
pub mod live;
pub mod plant_compare;
pub mod plant_config;
pub mod plant_step;
pub mod plot;
pub mod ports;
pub mod sense;
pub mod shakedown;
pub mod task;
pub mod tension_track;
pub mod track;
pub mod twin;
pub mod weigh;

/// Every `smarod` subcommand.
#[derive(Debug, clap::Subcommand)]
pub enum Command {
    /// Shape sensing: the robot's shape and tip for three tendon tensions.
    Fk(fk::Args),
    /// Inverse kinematics: the tendon tensions for a target tip position.
    Ik(ik::Args),
    /// Parameter identification: fit E, tip mass offset, friction (and spring stiffness) to samples.
    Identify(identify::Args),
    /// The paper's model against the simulated plant's own rod: tip difference per case.
    PlantCompare(plant_compare::Args),
    /// Print the simulated plant's default configuration (TOML).
    PlantConfig(plant_config::Args),
    /// Step response of one simulated spring: heat, cool, rise time and cooling constant.
    PlantStep(plant_step::Args),
    /// Track 1.5 + sin(2 pi f t) N on one spring of the simulated plant (paper, Figure 7).
    TensionTrack(tension_track::Args),
    /// Shape sensing alone (no control): from the robot, the simulator with scripted duties,
    /// or a run log (--replay), with the estimate's uncertainty; --live serves it to Foxglove.
    Sense(sense::Args),
    /// What each spring can do today: cold rest, reach, rise and fall speed, warm floor.
    Shakedown(shakedown::Args),
    /// Tasks that chain identification, weighing and tracking (`task pick-and-track`).
    Task(task::Args),
    /// Track a drawing with the tip (the paper's heart, letters, circle, square, or a CSV).
    Track(track::Args),
    /// Lists the serial ports of this machine.
    Ports(ports::Args),
    /// Prints the identity of the Arduino firmware on a serial port.
    Hello(hello::Args),
    /// Plot a run log: tip in XY, tip error and tensions over time (SVG).
    Plot(plot::Args),
    /// The twin: the firmware in the emulator on the simulated plant; prints `pty PATH`.
    Twin(twin::Args),
    /// Weighing: the carried mass from the tensions before and after a grasp (simulated
    /// plant by default, --port for the robot).
    Weigh(weigh::Args),
}

/// Runs one subcommand.
pub fn run(command: Command) -> CliResult {
    match command {
        Command::Fk(a) => fk::run(a),
        Command::Ik(a) => ik::run(a),
        Command::Identify(a) => identify::run(a),
        Command::PlantCompare(a) => plant_compare::run(a),
        Command::PlantConfig(a) => plant_config::run(a),
        Command::PlantStep(a) => plant_step::run(a),
        Command::TensionTrack(a) => tension_track::run(a),
        Command::Sense(a) => sense::run(a),
        Command::Shakedown(a) => shakedown::run(a),
        Command::Task(a) => task::run(a),
        Command::Track(a) => track::run(a),
        Command::Ports(a) => ports::run(a),
        Command::Hello(a) => hello::run(a),
        Command::Plot(a) => plot::run(a),
        Command::Twin(a) => twin::run(a),
        Command::Weigh(a) => weigh::run(a),
    }
}

/// A job's error as the CLI reports it: an option named by its flag (`--max-speed-mm-s`),
/// exit 2 for bad input, 1 for a runtime failure, 130 when stopped.
pub fn job_error(e: smarod_jobs::JobError) -> crate::error::CliError {
    use crate::error::CliError;
    use smarod_jobs::JobError;
    match e {
        JobError::BadOption { option, message } => {
            CliError::BadInput(format!("--{} {message}", option.replace('_', "-")))
        }
        JobError::BadInput(m) => CliError::BadInput(m),
        JobError::Stopped => CliError::Stopped,
        JobError::Fault(f) => CliError::Fault(f.line()),
        other => CliError::Runtime(other.to_string()),
    }
}

/// [`job_error`], and with `--json` the run's JSON object of a fault exit printed first
/// (`status: "fault"`, `faults`), so a script reads what happened either way.
pub fn job_error_json(json: bool) -> impl Fn(smarod_jobs::JobError) -> crate::error::CliError {
    job_error_json_with(json, None)
}

/// [`job_error_json`] with what the twin's pins did (`twin`: [`twin::pins_json`]) in the
/// fault's JSON.
pub fn job_error_json_with(
    json: bool,
    twin: Option<serde_json::Value>,
) -> impl Fn(smarod_jobs::JobError) -> crate::error::CliError {
    move |e| {
        if let (true, smarod_jobs::JobError::Fault(f)) = (json, &e) {
            let mut j = f.json();
            if let Some(t) = &twin {
                j["twin"] = t.clone();
            }
            if let Err(out) = common::print_json(&j) {
                return out;
            }
        }
        job_error(e)
    }
}

/// A flag Ctrl-C sets: the job stops at its next step, switches the outputs off and the
/// command exits 130. Installed once per process.
pub fn stop_on_ctrl_c() -> std::sync::Arc<std::sync::atomic::AtomicBool> {
    use std::sync::atomic::{AtomicBool, Ordering};
    let stop = std::sync::Arc::new(AtomicBool::new(false));
    let flag = stop.clone();
    // Only one handler per process: a failure here loses Ctrl-C, not the run.
    if let Err(e) = ctrlc::set_handler(move || flag.store(true, Ordering::SeqCst)) {
        eprintln!("warning: Ctrl-C will not stop the run cleanly: {e}");
    }
    stop
}
