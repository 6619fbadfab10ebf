//! The `smarod` command line. One file per subcommand in `commands/`.

mod args;
mod commands;
mod error;

use clap::Parser;

/// smarod: shape sensing and control of a tendon-driven continuum robot actuated by three
/// shape-memory-alloy springs.
#[derive(Debug, Parser)]
#[command(name = "smarod", version, about)]
struct Cli {
    #[command(subcommand)]
    command: commands::Command,
}

fn main() {
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => {
            // clap prints help/version with exit 0 and usage errors with exit 2.
            e.exit();
        }
    };
    match commands::run(cli.command) {
        Ok(()) => {}
        Err(e @ error::CliError::StdoutClosed) => std::process::exit(e.exit_code()),
        Err(e @ error::CliError::Stopped) => {
            eprintln!("stopped");
            std::process::exit(e.exit_code());
        }
        Err(e) => {
            eprintln!("error: {e}");
            std::process::exit(e.exit_code());
        }
    }
}
