//! Subcommands. Each file holds a clap `Args` struct and a `run` function; results go to
//! stdout (a table, or one JSON object with `--json`), errors to stderr with exit 2 (bad
//! input) or 1 (runtime failure).

use crate::error::CliResult;

/// Every `smarod` subcommand.
#[derive(Debug, clap::Subcommand)]
pub enum Command {
    /// Print the version.
    Version,
}

/// Runs one subcommand.
pub fn run(command: Command) -> CliResult {
    match command {
        Command::Version => {
            println!("smarod {}", env!("CARGO_PKG_VERSION"));
            Ok(())
        }
    }
}
