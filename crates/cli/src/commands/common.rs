//! Options shared by the commands that run the rod model, and their conversion to the
//! model's SI types.

use crate::args::parse_list;
use crate::error::{CliError, CliResult};
use smarod_cosserat::{Friction, Gravity, Robot, TendonModel};
use smarod_estimation::RobotFile;

/// `--tendon-model`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum TendonModelArg {
    /// Moment fixed in the section frame at every s (straight routing; default).
    Section,
    /// The paper's point moment at the tip.
    Tip,
}

/// The model options of `fk`, `ik` and the commands that solve the rod.
#[derive(Debug, Clone, clap::Args)]
pub struct ModelArgs {
    /// Carried mass at the tip, grams.
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    pub load_g: f64,
    /// Gravity direction in the base frame (unit vector). The paper's robot hangs: 0,0,1.
    #[arg(long, value_parser = parse_list::<3>, default_value = "0,0,1", allow_hyphen_values = true)]
    pub gravity: [f64; 3],
    /// Capstan friction coefficient between tendons and disks (0 = no friction). Default: the
    /// robot file's μ with --robot, else 0. Given explicitly, it overrides the file.
    #[arg(long, allow_hyphen_values = true)]
    pub mu: Option<f64>,
    /// Robot parameters (TOML, as written by `smarod identify --write`); default: the paper's.
    #[arg(long, value_name = "FILE")]
    pub robot: Option<std::path::PathBuf>,
    /// How the tendon tension loads the rod.
    #[arg(long, value_enum, default_value_t = TendonModelArg::Section)]
    pub tendon_model: TendonModelArg,
}

impl ModelArgs {
    /// The robot these options describe.
    pub fn robot(&self) -> CliResult<Robot> {
        let mut robot = match &self.robot {
            Some(path) => load_robot_file(path)?
                .robot()
                .map_err(|e| CliError::BadInput(format!("--robot {}: {e}", path.display())))?,
            None => Robot::paper(),
        };
        if let Some(mu) = self.mu {
            let max = smarod_cosserat::MAX_FRICTION_MU;
            if !mu.is_finite() || !(0.0..=max).contains(&mu) {
                return Err(CliError::BadInput(format!(
                    "--mu {} is out of range: the friction coefficient must be within 0..={max}",
                    num(mu)
                )));
            }
            robot.friction = if mu > 0.0 {
                Friction::Capstan { mu }
            } else {
                Friction::None
            };
        }
        robot.tendon_model = match self.tendon_model {
            TendonModelArg::Section => TendonModel::SectionMoment,
            TendonModelArg::Tip => TendonModel::TipMoment,
        };
        Ok(robot)
    }

    /// The gravity option as the model's type.
    pub fn gravity(&self) -> CliResult<Gravity> {
        Gravity::new(self.gravity)
            .map_err(|e| CliError::BadInput(format!("--gravity {}: {e}", nums(&self.gravity))))
    }

    /// The load in kilograms, checked against the model's range.
    pub fn load_kg(&self) -> CliResult<f64> {
        let max_g = smarod_cosserat::MAX_LOAD_KG * 1e3;
        if !self.load_g.is_finite() || self.load_g < 0.0 || self.load_g > max_g {
            return Err(CliError::BadInput(format!(
                "--load-g {} is out of range: must be within 0..={max_g} g",
                num(self.load_g)
            )));
        }
        Ok(self.load_g * 1e-3)
    }
}

/// Reads and checks a robot TOML file.
pub fn load_robot_file(path: &std::path::Path) -> CliResult<RobotFile> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| CliError::BadInput(format!("--robot {}: cannot read: {e}", path.display())))?;
    RobotFile::parse(&text)
        .map_err(|e| CliError::BadInput(format!("--robot {}: {e}", path.display())))
}

/// Maps a model error to a CLI error: input problems are exit 2, solver failures exit 1.
pub fn model_error(e: smarod_cosserat::Error) -> CliError {
    use smarod_cosserat::Error as E;
    match e {
        E::NotConverged { .. } | E::SingularJacobian => CliError::Runtime(e.to_string()),
        _ => CliError::BadInput(e.to_string()),
    }
}

/// Metres to millimetres for a point.
pub fn mm(p: [f64; 3]) -> [f64; 3] {
    p.map(|v| v * 1e3)
}

/// Prints one JSON object on stdout.
pub fn print_json(value: &serde_json::Value) -> CliResult {
    let s = serde_json::to_string_pretty(value)
        .map_err(|e| CliError::Runtime(format!("cannot encode JSON: {e}")))?;
    emit(&s)
}

/// Writes `line` and a newline to stdout. A closed stdout (the reader of a pipe has gone) is
/// [`CliError::StdoutClosed`], which ends the command quietly, as Unix tools do.
pub fn emit(line: &str) -> CliResult {
    emit_text(&format!("{line}\n"))
}

/// Writes `text` to stdout as it is (see [`emit`] for a closed stdout).
pub fn emit_text(text: &str) -> CliResult {
    use std::io::Write;
    let mut out = std::io::stdout().lock();
    out.write_all(text.as_bytes())
        .and_then(|()| out.flush())
        .map_err(|e| match e.kind() {
            std::io::ErrorKind::BrokenPipe => CliError::StdoutClosed,
            _ => CliError::Runtime(format!("cannot write to stdout: {e}")),
        })
}

/// `println!` that ends the command quietly on a closed stdout (see [`emit`]).
macro_rules! say {
    ($($arg:tt)*) => {
        $crate::commands::common::emit(&format!($($arg)*))?
    };
}
pub(crate) use say;

/// A number for a message (the jobs' formatting, one for every message).
pub use smarod_jobs::num;

/// Numbers for a message, comma-separated as they are typed (`1e308,0`).
pub fn nums(v: &[f64]) -> String {
    v.iter().map(|&x| num(x)).collect::<Vec<_>>().join(",")
}

/// Warns on stderr that a run log is damaged (a record that cannot be read: where, and how
/// much was read) or cut short (no MCAP footer): what it holds before that is used.
pub fn warn_if_cut(path: &std::path::Path, log: &smarod_controller::log::LogData) {
    if let Some(damage) = &log.damage {
        eprintln!(
            "warning: {} is damaged ({damage}): using the {} cycles before it",
            path.display(),
            log.measured.len()
        );
    } else if !log.complete {
        eprintln!(
            "warning: {} is cut short (the run did not finish its log): using the {} cycles it holds",
            path.display(),
            log.measured.len()
        );
    }
}

/// Parses a `--seed`: a whole number within 0..=u64::MAX; a negative or fractional seed gets
/// a range error (exit 2) instead of clap's "unexpected argument". Use with
/// `allow_hyphen_values = true`.
pub fn parse_seed(s: &str) -> Result<u64, String> {
    s.trim().parse::<u64>().map_err(|_| {
        format!(
            "{s} is out of range: a seed must be a whole number within 0..={}",
            u64::MAX
        )
    })
}

/// The fault exit of a command that ran on a supervisor: `None` when no fault ended the run;
/// else, with `--json`, the run's JSON object (`status: "fault"`, `faults`, `fault_counters`)
/// on stdout, and the error whose one line names the fault (exit 1). `injected` are the
/// simulated plant's injected faults, whose onsets fill in `at_s`.
pub fn fault_exit<H: smarod_controller::Hardware>(
    sup: &smarod_controller::fault::Supervised<H>,
    json: bool,
    injected: &[smarod_sim_plant::FaultSpec],
) -> Option<CliError> {
    sup.stopping_fault()?;
    let mut faults = sup.faults().to_vec();
    smarod_jobs::onsets(&mut faults, injected);
    let end = smarod_jobs::FaultEnd {
        faults,
        counters: sup.counters(),
    };
    if json {
        if let Err(e) = print_json(&end.json()) {
            return Some(e);
        }
    }
    Some(CliError::Fault(end.line()))
}

/// `--fan`: whether the run uses the robot's fan on the springs' falling side.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum FanArg {
    /// When the robot reports one (the simulator with `[fan] present = true`).
    #[default]
    Auto,
    /// Always: a robot without a fan is refused (exit 2).
    On,
    /// Never: heating and still air only.
    Off,
}

impl FanArg {
    /// The job's choice.
    pub fn choice(self) -> smarod_jobs::FanChoice {
        match self {
            FanArg::Auto => smarod_jobs::FanChoice::Auto,
            FanArg::On => smarod_jobs::FanChoice::On,
            FanArg::Off => smarod_jobs::FanChoice::Off,
        }
    }

    /// The fan loop to run with, for a robot that has a fan (`has_fan`) or not.
    pub fn resolve(
        self,
        has_fan: bool,
    ) -> crate::error::CliResult<Option<smarod_controller::tension::FanLoop>> {
        self.choice()
            .resolve(has_fan)
            .map_err(|e| crate::error::CliError::BadInput(format!("--{e}")))
    }
}
