//! `smarod plant-config`: prints the simulated plant's default configuration (documented
//! TOML), the starting point for a `--plant-config FILE`.

use crate::error::CliResult;

/// Print the default plant configuration as commented TOML.
#[derive(Debug, clap::Args)]
pub struct Args {}

/// Runs `smarod plant-config`.
pub fn run(_args: Args) -> CliResult {
    super::common::emit_text(smarod_sim_plant::DEFAULT_TOML)?;
    Ok(())
}
