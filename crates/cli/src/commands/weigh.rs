//! `smarod weigh`: weigh what the robot carries. In simulation it puts `--load-g` grams on the
//! plant's tip (hidden from the estimator); with `--port` it runs the same routine on the
//! robot and asks the operator to place the load.

use super::common::{load_robot_file, print_json};
use crate::args::parse_list;
use crate::error::{CliError, CliResult};
use serde_json::json;
use smarod_controller::Hardware;
use smarod_cosserat::{Gravity, Robot};
use smarod_estimation::routine::{GraspRecord, WeighRoutine, record_grasp};
use smarod_estimation::weigh::{
    MotionRule, ObservationChoice, WeighConfig, WeighError, calibrate_stiffness, estimate_load,
};
use smarod_hal_arduino::{ArduinoConfig, ArduinoRobot};
use smarod_sim_plant::{PlantConfig, SimPlant};
use std::path::PathBuf;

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
    /// estimator), 0–500.
    #[arg(long, default_value_t = 20.0, allow_hyphen_values = true)]
    pub load_g: f64,
    /// Simulated plant configuration (TOML); default: the built-in plant.
    #[arg(long, value_name = "FILE")]
    pub plant_config: Option<PathBuf>,
    /// Seed of the simulation's noise.
    #[arg(long, default_value_t = 1)]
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
    #[arg(long, default_value_t = 50.0, allow_hyphen_values = true)]
    pub calibration_g: f64,
    /// Constant duties that bend the robot for weighing.
    #[arg(long, value_parser = parse_list::<3>, default_value = "0.45,0.15,0.15", allow_hyphen_values = true)]
    pub duties: [f64; 3],
    /// Mass put on and taken off once before calibrating and weighing (SMA shakedown), grams;
    /// 0 skips it.
    #[arg(long, default_value_t = 100.0, allow_hyphen_values = true)]
    pub shakedown_g: f64,
    /// Settling time after each load change, s (the heating settles for 4×). The simulated
    /// springs drift for minutes after a load comes off: 60 s left 7 g of drift, 200 s 0.03 g.
    #[arg(long, default_value_t = 200.0, allow_hyphen_values = true)]
    pub settle_s: f64,
    /// Averaging window of each recording, s.
    #[arg(long, default_value_t = 10.0, allow_hyphen_values = true)]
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
    #[arg(long, value_parser = parse_list::<3>, default_value = "0,0,1", allow_hyphen_values = true)]
    pub gravity: [f64; 3],
    /// Print one JSON object instead of a table.
    #[arg(long)]
    pub json: bool,
}

/// What the routine produced, for printing.
struct Outcome {
    record: GraspRecord,
    stiffness_n_per_m: [f64; 3],
    stiffness_source: &'static str,
    stiffness_uncertainty_n_per_m: Option<[f64; 3]>,
    result: Result<smarod_estimation::weigh::WeighEstimate, WeighError>,
    config: WeighConfig,
}

fn hw_err<E: std::fmt::Display>(e: E) -> CliError {
    CliError::Runtime(e.to_string())
}

/// The routine over any backend: optional stiffness calibration with a known mass, then the
/// weighing proper. `place(hw, kg)` puts `kg` on the tip (0 removes it).
#[allow(clippy::too_many_arguments)]
fn weigh_on<H: Hardware>(
    hw: &mut H,
    robot: &Robot,
    base: WeighConfig,
    routine: WeighRoutine,
    stiffness: Option<(f64, &'static str)>,
    shakedown_kg: f64,
    calibration_kg: f64,
    choice: ObservationChoice,
    load_kg: f64,
    mut place: impl FnMut(&mut H, f64) -> Result<(), String>,
) -> CliResult<Outcome> {
    #[derive(Debug, thiserror::Error)]
    #[error("{0}")]
    struct Place(String);
    // Bend at constant heating and let the springs settle.
    hw.set_duties(routine.duties).map_err(hw_err)?;
    let t = hw.now_s() + routine.settle_heating_s;
    hw.wait_until(t).map_err(hw_err)?;
    // Shakedown: the first loading of an SMA spring at constant heating also transforms
    // (the stress shift makes it yield); after one heavier load the springs answer elastically
    // to anything lighter.
    if shakedown_kg > 0.0 {
        place(hw, shakedown_kg).map_err(CliError::Runtime)?;
        let t = hw.now_s() + routine.settle_load_s;
        hw.wait_until(t).map_err(hw_err)?;
        place(hw, 0.0).map_err(CliError::Runtime)?;
    }
    let settled = WeighRoutine {
        settle_heating_s: routine.settle_load_s,
        ..routine
    };
    let (k, source, k_sigma) = match stiffness {
        Some((k, source)) => ([k; 3], source, None),
        None => {
            let cal = record_grasp(hw, &settled, |hw: &mut H| {
                place(hw, calibration_kg).map_err(Place)
            })
            .map_err(hw_err)?;
            let config = noise_config(base, &cal);
            let c = calibrate_stiffness(
                robot,
                &config,
                &cal.before.snapshot,
                &cal.after.snapshot,
                calibration_kg,
            )
            .map_err(|e| {
                CliError::Runtime(format!(
                    "stiffness calibration with {} g: {e}",
                    calibration_kg * 1e3
                ))
            })?;
            place(hw, 0.0).map_err(CliError::Runtime)?;
            (
                c.stiffness_n_per_m,
                "calibrated",
                Some(c.uncertainty_n_per_m),
            )
        }
    };
    let record = record_grasp(hw, &settled, |hw: &mut H| place(hw, load_kg).map_err(Place))
        .map_err(hw_err)?;
    let config = WeighConfig {
        spring_stiffness_n_per_m: k,
        ..noise_config(base, &record)
    };
    let result = estimate_load(
        robot,
        &config,
        &record.before.snapshot,
        &record.after.snapshot,
        choice,
    );
    Ok(Outcome {
        record,
        stiffness_n_per_m: k,
        stiffness_source: source,
        stiffness_uncertainty_n_per_m: k_sigma,
        result,
        config,
    })
}

/// The estimator's noise from what the recordings measured (standard errors of the means).
fn noise_config(base: WeighConfig, r: &GraspRecord) -> WeighConfig {
    WeighConfig {
        tension_noise_n: r
            .before
            .tension_noise_of_mean_n()
            .max(r.after.tension_noise_of_mean_n())
            .max(1e-6),
        tracker_noise_m: r
            .before
            .tracker_noise_of_mean_m()
            .max(r.after.tracker_noise_of_mean_m())
            .max(1e-7),
        ..base
    }
}

fn choice(o: ObservationArg) -> ObservationChoice {
    match o {
        ObservationArg::Auto => ObservationChoice::Auto,
        ObservationArg::Tensions => ObservationChoice::Tensions,
        ObservationArg::Tracker => ObservationChoice::Tracker,
        ObservationArg::Both => ObservationChoice::Both,
    }
}

/// Runs `smarod weigh`.
pub fn run(args: Args) -> CliResult {
    let max_g = smarod_cosserat::MAX_LOAD_KG * 1e3;
    if !(args.load_g.is_finite() && (0.0..=max_g).contains(&args.load_g)) {
        return Err(CliError::BadInput(format!(
            "--load-g {} is out of range: must be within 0..={max_g} g",
            args.load_g
        )));
    }
    if !(args.calibration_g.is_finite() && args.calibration_g > 0.0 && args.calibration_g <= max_g)
    {
        return Err(CliError::BadInput(format!(
            "--calibration-g {} is out of range: must be within 0 (exclusive) ..={max_g} g",
            args.calibration_g
        )));
    }
    if let Some(k) = args.spring_stiffness_n_per_m {
        if !(k.is_finite() && k > 0.0) {
            return Err(CliError::BadInput(format!(
                "--spring-stiffness-n-per-m {k} is out of range: must be finite and > 0"
            )));
        }
    }
    for (i, d) in args.duties.iter().enumerate() {
        if !(d.is_finite() && (0.0..=1.0).contains(d)) {
            return Err(CliError::BadInput(format!(
                "--duties: duty {d} of spring {} is out of range: must be within 0..=1",
                i + 1
            )));
        }
    }
    let gravity = Gravity::new(args.gravity).map_err(|e| {
        CliError::BadInput(format!(
            "--gravity {},{},{}: {e}",
            args.gravity[0], args.gravity[1], args.gravity[2]
        ))
    })?;
    let (robot, file_k) = match &args.robot {
        Some(p) => {
            let f = load_robot_file(p)?;
            let r = f
                .robot()
                .map_err(|e| CliError::BadInput(format!("--robot {}: {e}", p.display())))?;
            (r, f.spring.stiffness_n_per_m)
        }
        None => (Robot::paper(), None),
    };
    let stiffness = match (args.spring_stiffness_n_per_m, file_k) {
        (Some(k), _) => Some((k, "--spring-stiffness-n-per-m")),
        (None, Some(k)) => Some((k, "robot file")),
        (None, None) => None,
    };
    let base = WeighConfig {
        gravity,
        motion: match args.friction_rule {
            FrictionRuleArg::Sliding => MotionRule::Auto,
            FrictionRuleArg::Tension => MotionRule::TensionRise,
        },
        ..WeighConfig::default()
    };
    for (name, v) in [("--settle-s", args.settle_s), ("--record-s", args.record_s)] {
        if !(v.is_finite() && v > 0.0 && v <= 3600.0) {
            return Err(CliError::BadInput(format!(
                "{name} {v} is out of range: must be within 0 (exclusive) ..=3600 s"
            )));
        }
    }
    if !(args.shakedown_g.is_finite() && (0.0..=max_g).contains(&args.shakedown_g)) {
        return Err(CliError::BadInput(format!(
            "--shakedown-g {} is out of range: must be within 0..={max_g} g",
            args.shakedown_g
        )));
    }
    let routine = WeighRoutine {
        duties: args.duties,
        settle_heating_s: args.settle_s.max(1.0) * 4.0,
        settle_load_s: args.settle_s,
        record_s: args.record_s,
        ..WeighRoutine::default()
    };
    let load_kg = args.load_g * 1e-3;
    let calibration_kg = args.calibration_g * 1e-3;
    let (outcome, backend) = match &args.port {
        None if args.backend == super::twin::Backend::Twin => {
            let config = PlantConfig::load(args.plant_config.as_deref())
                .map_err(|e| CliError::BadInput(format!("--plant-config: {e}")))?;
            let plant = SimPlant::new(config, args.seed).map_err(hw_err)?;
            let twin = super::twin::start(plant)?;
            let mut hw =
                ArduinoRobot::open(&twin.pty(), ArduinoConfig::default()).map_err(hw_err)?;
            let place =
                |_: &mut ArduinoRobot, kg: f64| twin.set_load_kg(kg).map_err(|e| e.to_string());
            let o = weigh_on(
                &mut hw,
                &robot,
                base,
                routine,
                stiffness,
                args.shakedown_g * 1e-3,
                calibration_kg,
                choice(args.observation),
                load_kg,
                place,
            )?;
            drop(hw);
            twin.stop().map_err(super::twin::twin_error)?;
            (o, "twin")
        }
        None => {
            let config = PlantConfig::load(args.plant_config.as_deref())
                .map_err(|e| CliError::BadInput(format!("--plant-config: {e}")))?;
            let mut plant = SimPlant::new(config, args.seed).map_err(hw_err)?;
            let place = |p: &mut SimPlant, kg: f64| p.set_load_kg(kg).map_err(|e| e.to_string());
            let o = weigh_on(
                &mut plant,
                &robot,
                base,
                routine,
                stiffness,
                args.shakedown_g * 1e-3,
                calibration_kg,
                choice(args.observation),
                load_kg,
                place,
            )?;
            (o, "simulation")
        }
        Some(port) => {
            let mut hw = ArduinoRobot::open(port, ArduinoConfig::default()).map_err(hw_err)?;
            let place = |_: &mut ArduinoRobot, kg: f64| {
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
            };
            let o = weigh_on(
                &mut hw,
                &robot,
                base,
                routine,
                stiffness,
                args.shakedown_g * 1e-3,
                calibration_kg,
                choice(args.observation),
                f64::NAN,
                place,
            )?;
            (o, "robot")
        }
    };
    report(&args, &outcome, backend)
}

fn report(args: &Args, o: &Outcome, backend: &str) -> CliResult {
    let sim = backend == "simulation";
    let (status, message) = match &o.result {
        Ok(_) => ("ok", None),
        Err(e @ WeighError::OverRange { .. }) => ("over_range", Some(e.to_string())),
        Err(e @ WeighError::Unexplained { .. }) => ("unexplained", Some(e.to_string())),
        Err(e @ WeighError::NotObservable { .. }) => ("not_observable", Some(e.to_string())),
        Err(e) => return Err(CliError::Runtime(e.to_string())),
    };
    let est = o.result.as_ref().ok();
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
    println!("backend         {backend}");
    if sim {
        println!(
            "true load       {:>9.3}  g (hidden from the estimator)",
            args.load_g
        );
    }
    match (estimated_g, uncertainty_g) {
        (Some(e), Some(u)) => {
            println!("estimated load  {e:>9.3}  g  ± {u:.3} g (1σ)");
            if let Some(err) = error_g {
                println!("error           {err:>+9.3}  g");
            }
            println!("observation     {}", observation.unwrap_or(""));
        }
        _ => println!("estimated load  none: {}", message.unwrap_or_default()),
    }
    println!(
        "tensions        before {:.4} {:.4} {:.4}  after {:.4} {:.4} {:.4}  N",
        before[0], before[1], before[2], after[0], after[1], after[2]
    );
    let k = o.stiffness_n_per_m;
    println!(
        "spring rates    {:.1} {:.1} {:.1}  N/m ({})",
        k[0], k[1], k[2], o.stiffness_source
    );
    Ok(())
}

/// The `smarod weigh` routine with its defaults on a simulated plant carrying nothing yet:
/// puts `load_kg` on and returns the estimate (kg) and a JSON summary, for `track --adapt`.
/// The load stays on the plant and the heating stays on.
pub fn weigh_plant_default(
    plant: &mut SimPlant,
    robot: &Robot,
    gravity: Gravity,
    load_kg: f64,
) -> CliResult<(f64, serde_json::Value)> {
    let routine = WeighRoutine {
        duties: [0.45, 0.15, 0.15],
        settle_heating_s: 800.0,
        settle_load_s: 200.0,
        record_s: 10.0,
        ..WeighRoutine::default()
    };
    let base = WeighConfig {
        gravity,
        ..WeighConfig::default()
    };
    let place = |p: &mut SimPlant, kg: f64| p.set_load_kg(kg).map_err(|e| e.to_string());
    let o = weigh_on(
        plant,
        robot,
        base,
        routine,
        None,
        0.1,
        0.05,
        ObservationChoice::Auto,
        load_kg,
        place,
    )?;
    let est = o
        .result
        .map_err(|e| CliError::Runtime(format!("--adapt: weighing gave no load: {e}")))?;
    let summary = json!({
        "estimated_load_g": est.estimated_load_kg * 1e3,
        "uncertainty_g": est.uncertainty_kg * 1e3,
        "observation": est.observation.name(),
    });
    Ok((est.estimated_load_kg.max(0.0), summary))
}
