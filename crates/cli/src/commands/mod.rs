//! Subcommands. Each file holds a clap `Args` struct and a `run` function; results go to
//! stdout (a table, or one JSON object with `--json`), errors to stderr with exit 2 (bad
//! input) or 1 (runtime failure).

use crate::error::CliResult;

pub mod common;
pub mod fk;
pub mod hello;
pub mod identify;
pub mod ik;
pub mod plot;
pub mod ports;

/// Every `smarod` subcommand.
#[derive(Debug, clap::Subcommand)]
pub enum Command {
    /// Shape sensing: the robot's shape and tip for three tendon tensions.
    Fk(fk::Args),
    /// Inverse kinematics: the tendon tensions for a target tip position.
    Ik(ik::Args),
    /// Parameter identification: fit E, tip mass offset, friction (and spring stiffness) to samples.
    Identify(identify::Args),
    /// Lists the serial ports of this machine.
    Ports(ports::Args),
    /// Prints the identity of the Arduino firmware on a serial port.
    Hello(hello::Args),
    /// Plot a run log: tip in XY, tip error and tensions over time (SVG).
    Plot(plot::Args),
}

/// Runs one subcommand.
pub fn run(command: Command) -> CliResult {
    match command {
        Command::Fk(a) => fk::run(a),
        Command::Ik(a) => ik::run(a),
        Command::Identify(a) => identify::run(a),
        Command::Ports(a) => ports::run(a),
        Command::Hello(a) => hello::run(a),
        Command::Plot(a) => plot::run(a),
    }
}
