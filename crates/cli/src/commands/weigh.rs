//! `smarod weigh`: weigh what the robot carries. In simulation it puts `--load-g` grams on the
//! plant's tip (hidden from the estimator); with `--port` it runs the same routine on the
//! robot and asks the operator to place the load.

//!
//! The routine is [`smarod_jobs::weigh_simulated`]; this file parses the flags and prints.

use super::common::say;
use super::common::{load_robot_file, print_json};
use crate::args::parse_list;
use crate::error::{CliError, CliResult};
use serde_json::json;
use smarod_cosserat::{Gravity, Robot};
use smarod_hal_arduino::{ArduinoConfig, ArduinoRobot};
use smarod_jobs::{FrictionRule, Observation, PlantSpec, WeighOptions, WeighOutcome};
use std::path::PathBuf;
use std::sync::OnceLock;

fn defaults() -> WeighOptions {
    WeighOptions::default()
}

/// A list default as clap's text (`0.45,0.15,0.15`), made once.
fn list3(cell: &'static OnceLock<String>, v: fn(&WeighOptions) -> [f64; 3]) -> &'static str {
    cell.get_or_init(|| {
        let v = v(&defaults());
        format!("{},{},{}", v[0], v[1], v[2])
    })
}

static DUTIES: OnceLock<String> = OnceLock::new();
static GRAVITY: OnceLock<String> = OnceLock::new();

/// `--observation`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ObservationArg {
    /// Tensions and the tracker when the measurements have a tracked tip (default).
    Auto,
    /// Tension changes through the spring stiffness only.
    Tensions,
    /// The tracked tip only.
    Tracker,
    /// Both.
    Both,
}

/// `--friction-rule`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum FrictionRuleArg {
    /// By the tendon's sliding direction (physical).
    Sliding,
    /// By the sign of the tension change.
    Tension,
}

/// Weighing: the carried mass from the tensions before and after a grasp at constant heating.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Simulation: grams put on the plant's tip after the first recording (hidden from the
    /// estimator), 0–200.
    #[arg(long, default_value_t = defaults().load_g, allow_hyphen_values = true)]
    pub load_g: f64,
    /// Simulated plant configuration (TOML); default: the built-in plant.
    #[arg(long, value_name = "FILE")]
    pub plant_config: Option<PathBuf>,
    /// Seed of the simulation's noise.
    #[arg(long, default_value_t = 0, value_parser = super::common::parse_seed, allow_hyphen_values = true)]
    pub seed: u64,
    /// Without --port: `sim` steps the simulated plant directly, `twin` runs the routine through
    /// the firmware in the emulator on it (the twin places the loads).
    #[arg(long, value_enum, default_value_t = super::twin::Backend::Sim, conflicts_with = "port")]
    pub backend: super::twin::Backend,
    /// Serial port of the real robot (runs the routine there; the operator places the load).
    #[arg(long)]
    pub port: Option<String>,
    /// Robot model parameters (TOML from `smarod identify --write`); default: the paper's.
    #[arg(long, value_name = "FILE")]
    pub robot: Option<PathBuf>,
    /// Spring stiffness at constant heating, N/m. Default: the robot file's, else a
    /// calibration with --calibration-g at the weighing pose.
    #[arg(long, allow_hyphen_values = true)]
    pub spring_stiffness_n_per_m: Option<f64>,
    /// Known mass for the stiffness calibration, grams.
    #[arg(long, default_value_t = defaults().calibration_g, allow_hyphen_values = true)]
    pub calibration_g: f64,
    /// Constant duties that bend the robot for weighing.
    #[arg(long, value_parser = parse_list::<3>, default_value = list3(&DUTIES, |o| o.duties), allow_hyphen_values = true)]
    pub duties: [f64; 3],
    /// Mass put on and taken off once before calibrating and weighing (SMA shakedown), grams;
    /// 0 skips it.
    #[arg(long, default_value_t = defaults().shakedown_g, allow_hyphen_values = true)]
    pub shakedown_g: f64,
    /// Settling time after each load change, s (the heating settles for 4×). The simulated
    /// springs drift for minutes after a load comes off: 60 s left 7 g of drift, 200 s 0.03 g.
    #[arg(long, default_value_t = defaults().settle_s, allow_hyphen_values = true)]
    pub settle_s: f64,
    /// Averaging window of each recording, s.
    #[arg(long, default_value_t = defaults().record_s, allow_hyphen_values = true)]
    pub record_s: f64,
    /// Friction direction rule of the model: `sliding` (a tendon the load pulls longer pays
    /// out) or `tension` (a tendon whose tension rises pulls in: the simulated plant's and the
    /// tracking loop's convention). Matters only with a frictional robot file.
    #[arg(long, value_enum, default_value_t = FrictionRuleArg::Sliding)]
    pub friction_rule: FrictionRuleArg,
    /// Evidence to use.
    #[arg(long, value_enum, default_value_t = ObservationArg::Auto)]
    pub observation: ObservationArg,
    /// Gravity direction (unit vector, base frame).
    #[arg(long, value_parser = parse_list::<3>, default_value = list3(&GRAVITY, |o| o.gravity.unit()), allow_hyphen_values = true)]
    pub gravity: [f64; 3],
    /// Print one JSON object instead of a table.
    #[arg(long)]
    pub json: bool,
}

impl Args {
    /// The job's options these flags describe.
    fn options(&self) -> CliResult<WeighOptions> {
        let gravity = Gravity::new(self.gravity).map_err(|e| {
            CliError::BadInput(format!(
                "--gravity {},{},{}: {e}",
                self.gravity[0], self.gravity[1], self.gravity[2]
            ))
        })?;
        let (robot, file_k) = match &self.robot {
            Some(p) => {
                let f = load_robot_file(p)?;
                let r = f
                    .robot()
                    .map_err(|e| CliError::BadInput(format!("--robot {}: {e}", p.display())))?;
                (r, f.spring.stiffness_n_per_m)
            }
            None => (Robot::paper(), None),
        };
        let spring_stiffness = match (self.spring_stiffness_n_per_m, file_k) {
            (Some(k), _) => Some((k, "--spring-stiffness-n-per-m".to_string())),
            (None, Some(k)) => Some((k, "robot file".to_string())),
            (None, None) => None,
        };
        Ok(WeighOptions {
            load_g: self.load_g,
            robot,
            spring_stiffness,
            calibration_g: self.calibration_g,
            duties: self.duties,
            shakedown_g: self.shakedown_g,
            settle_s: self.settle_s,
            record_s: self.record_s,
            friction_rule: match self.friction_rule {
                FrictionRuleArg::Sliding => FrictionRule::Sliding,
                FrictionRuleArg::Tension => FrictionRule::Tension,
            },
            observation: match self.observation {
                ObservationArg::Auto => Observation::Auto,
                ObservationArg::Tensions => Observation::Tensions,
                ObservationArg::Tracker => Observation::Tracker,
                ObservationArg::Both => Observation::Both,
            },
            gravity,
        })
    }
}

/// Asks the operator at the robot to place or remove a mass.
fn ask_operator(kg: f64) -> Result<(), String> {
    if kg.is_nan() {
        eprintln!("place the object to weigh on the tip and press Enter");
    } else if kg > 0.0 {
        eprintln!("place {:.1} g on the tip and press Enter", kg * 1e3);
    } else {
        eprintln!("remove the mass from the tip and press Enter");
    }
    let mut line = String::new();
    std::io::stdin()
        .read_line(&mut line)
        .map(|_| ())
        .map_err(|e| e.to_string())
}

/// Runs `smarod weigh`.
pub fn run(args: Args) -> CliResult {
    let options = args.options()?;
    let stop = super::stop_on_ctrl_c();
    let (outcome, backend) = match &args.port {
        None if args.backend == super::twin::Backend::Twin => {
            let plant = PlantSpec::load(args.plant_config.as_deref())
                .map_err(super::job_error)?
                .plant(args.seed)
                .map_err(super::job_error)?;
            let twin = super::twin::start(plant)?;
            let mut hw = ArduinoRobot::open(&twin.pty(), ArduinoConfig::default())
                .map_err(|e| CliError::Runtime(format!("twin: {e}")))?;
            let o = smarod_jobs::weigh_on_hardware(
                &options,
                &mut hw,
                Some(stop),
                Some(options.load_g * 1e-3),
                |_, kg| twin.set_load_kg(kg).map_err(|e| e.to_string()),
            )
            .map_err(super::job_error)?;
            drop(hw);
            twin.stop().map_err(super::twin::twin_error)?;
            (o, "twin")
        }
        None => {
            let plant = PlantSpec::load(args.plant_config.as_deref()).map_err(super::job_error)?;
            let o = smarod_jobs::weigh_simulated(&options, &plant, args.seed, Some(stop))
                .map_err(super::job_error)?;
            (o, "simulation")
        }
        Some(port) => {
            let mut hw = ArduinoRobot::open(port, ArduinoConfig::default())
                .map_err(|e| CliError::Runtime(format!("--port {port}: {e}")))?;
            let o = smarod_jobs::weigh_on_hardware(&options, &mut hw, Some(stop), None, |_, kg| {
                ask_operator(kg)
            })
            .map_err(super::job_error)?;
            (o, "robot")
        }
    };
    report(&args, &outcome, backend)
}

fn report(args: &Args, o: &WeighOutcome, backend: &str) -> CliResult {
    let sim = backend == "simulation";
    let status = o.status.name();
    let message = o.message.clone();
    let est = o.estimate.as_ref();
    let observation = est.map(|e| e.observation.name());
    let estimated_g = est.map(|e| e.estimated_load_kg * 1e3);
    let uncertainty_g = est.map(|e| e.uncertainty_kg * 1e3);
    let error_g = estimated_g.filter(|_| sim).map(|e| e - args.load_g);
    let before = o.record.before.snapshot.tensions_n;
    let after = o.record.after.snapshot.tensions_n;
    if args.json {
        return print_json(&json!({
            "backend": backend,
            "seed": if sim { Some(args.seed) } else { None },
            "true_load_g": if sim { Some(args.load_g) } else { None },
            "status": status,
            "message": message,
            "estimated_load_g": estimated_g,
            "uncertainty_g": uncertainty_g,
            "error_g": error_g,
            "observation": observation,
            "misfit": est.map(|e| e.misfit),
            "spring_stiffness_n_per_m": o.stiffness_n_per_m,
            "spring_stiffness_source": o.stiffness_source,
            "spring_stiffness_uncertainty_n_per_m": o.stiffness_uncertainty_n_per_m,
            "tensions_before_n": before,
            "tensions_after_n": after,
            "tension_noise_of_mean_n": o.config.tension_noise_n,
            "duties": args.duties,
        }));
    }
    say!("backend         {backend}");
    if sim {
        say!(
            "true load       {:>9.3}  g (hidden from the estimator)",
            args.load_g
        );
    }
    match (estimated_g, uncertainty_g) {
        (Some(e), Some(u)) => {
            say!("estimated load  {e:>9.3}  g  ± {u:.3} g (1σ)");
            if let Some(err) = error_g {
                say!("error           {err:>+9.3}  g");
            }
            say!("observation     {}", observation.unwrap_or(""));
        }
        _ => say!("estimated load  none: {}", message.unwrap_or_default()),
    }
    say!(
        "tensions        before {:.4} {:.4} {:.4}  after {:.4} {:.4} {:.4}  N",
        before[0],
        before[1],
        before[2],
        after[0],
        after[1],
        after[2]
    );
    let k = o.stiffness_n_per_m;
    say!(
        "spring rates    {:.1} {:.1} {:.1}  N/m ({})",
        k[0],
        k[1],
        k[2],
        o.stiffness_source
    );
    Ok(())
}
