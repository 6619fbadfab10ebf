//! Subcommands. Each file holds a clap `Args` struct and a `run` function; results go to
//! stdout (a table, or one JSON object with `--json`), errors to stderr with exit 2 (bad
//! input) or 1 (runtime failure).

use crate::error::CliResult;

pub mod plot;

/// Every `smarod` subcommand.
#[derive(Debug, clap::Subcommand)]
pub enum Command {
    /// Print the version.
    Version,
    /// Plot a run log: tip in XY, tip error and tensions over time (SVG).
    Plot(plot::Args),
}

/// Runs one subcommand.
pub fn run(command: Command) -> CliResult {
    match command {
        Command::Version => {
            println!("smarod {}", env!("CARGO_PKG_VERSION"));
            Ok(())
        }
        Command::Plot(args) => plot::run(args),
    }
}
