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
            if !mu.is_finite() || mu < 0.0 {
                return Err(CliError::BadInput(format!(
                    "--mu {mu} is out of range: the friction coefficient must be finite and >= 0"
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
        Gravity::new(self.gravity).map_err(|e| {
            CliError::BadInput(format!(
                "--gravity {},{},{}: {e}",
                self.gravity[0], self.gravity[1], self.gravity[2]
            ))
        })
    }

    /// The load in kilograms, checked against the model's range.
    pub fn load_kg(&self) -> CliResult<f64> {
        let max_g = smarod_cosserat::MAX_LOAD_KG * 1e3;
        if !self.load_g.is_finite() || self.load_g < 0.0 || self.load_g > max_g {
            return Err(CliError::BadInput(format!(
                "--load-g {} is out of range: must be within 0..={max_g} g",
                self.load_g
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
    println!("{s}");
    Ok(())
}
