//! `smarod plant-compare`: the controller's paper-parameter forward kinematics against the
//! simulated plant's own rod (discrete disks, chord tendons, friction at every hole), tip
//! difference in millimetres, case by case. The gap the controller must live with, before
//! and after the pre-run calibration (the `smarod track` routine: the ring of poses on the
//! simulated plant with its tracker, E, tip mass and μ fitted to the tracked tips).

use super::common::say;
use crate::error::{CliError, CliResult};
use serde_json::json;
use smarod_controller::tension::{RbfSmc, RbfSmcConfig};
use smarod_cosserat::{FkInput, Gravity, Guess, Robot};
use smarod_estimation::calibrate::{Calibration, CalibrationConfig, calibrate};
use smarod_sim_plant::compare::{plant_tip_m, standard_cases};
use smarod_sim_plant::{PlantConfig, SimPlant};

/// Compare the paper's model with the simulated plant's rod.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Plant configuration (TOML; see `smarod plant-config`). Default: the built-in plant.
    #[arg(long, value_name = "FILE")]
    pub plant_config: Option<std::path::PathBuf>,
    /// Seed (the comparison is deterministic; accepted like every simulated run).
    #[arg(long, default_value_t = 0, value_parser = super::common::parse_seed, allow_hyphen_values = true)]
    pub seed: u64,
    /// Print one JSON object instead of a table.
    #[arg(long)]
    pub json: bool,
}

fn norm_mm(a: [f64; 3], b: [f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt() * 1e3
}

/// The pre-run calibration on a fresh plant of `config` with `seed`: the calibrated robot and
/// the fit, or why there is none (no tracker, slack tendons, a failed run).
fn calibrated(
    config: &PlantConfig,
    seed: u64,
    robot: &Robot,
    gravity: Gravity,
) -> Result<(Robot, Calibration), String> {
    if config.robot.tendons_slack {
        return Err("the plant's tendons are slack (robot.tendons_slack)".into());
    }
    if !config.tracker.enabled {
        return Err("the plant has no tracker (tracker.enabled = false)".into());
    }
    let mut plant = SimPlant::new(config.clone(), seed).map_err(|e| e.to_string())?;
    let one = || RbfSmc::new(RbfSmcConfig::default()).map_err(|e| e.to_string());
    let mut controllers = [one()?, one()?, one()?];
    calibrate(
        &mut plant,
        &mut controllers,
        robot,
        config.robot.load_kg,
        gravity,
        &CalibrationConfig::default(),
    )
    .map_err(|e| e.to_string())
}

fn fk_tip_m(robot: &Robot, input: &FkInput) -> Result<[f64; 3], smarod_cosserat::Error> {
    Ok(robot.forward(input, &mut Guess::default())?.tip_position_m)
}

/// Runs `smarod plant-compare`.
pub fn run(args: Args) -> CliResult {
    let config = PlantConfig::load(args.plant_config.as_deref()).map_err(|e| {
        CliError::BadInput(match &args.plant_config {
            Some(p) => format!("--plant-config {}: {e}", p.display()),
            None => e.to_string(),
        })
    })?;
    let robot = Robot::paper();
    let gravity = Gravity::new(config.robot.gravity)
        .map_err(|e| CliError::BadInput(format!("robot.gravity: {e}")))?;
    let cal = calibrated(&config, args.seed, &robot, gravity);
    let mut rows = Vec::new();
    for case in standard_cases() {
        let mut input = FkInput::new(case.tensions_n);
        input.load_kg = case.load_kg;
        input.gravity = gravity;
        let fk = fk_tip_m(&robot, &input)
            .map_err(|e| CliError::Runtime(format!("{}: paper model: {e}", case.name)))?;
        let plant = plant_tip_m(&config.robot, &case)
            .map_err(|e| CliError::Runtime(format!("{}: plant rod: {e}", case.name)))?;
        // The cases are reached by pulling in; so is the calibrated model's default motion.
        let after =
            match &cal {
                Ok((fitted, _)) => Some(fk_tip_m(fitted, &input).map_err(|e| {
                    CliError::Runtime(format!("{}: calibrated model: {e}", case.name))
                })?),
                Err(_) => None,
            };
        rows.push((
            case,
            fk,
            plant,
            norm_mm(fk, plant),
            after.map(|a| norm_mm(a, plant)),
        ));
    }
    let max = rows.iter().map(|r| r.3).fold(0.0, f64::max);
    let max_after = rows
        .iter()
        .filter_map(|r| r.4)
        .fold(None, |m: Option<f64>, d| Some(m.map_or(d, |m| m.max(d))));
    if args.json {
        let cases: Vec<_> = rows
            .iter()
            .map(|(c, fk, plant, d, after)| {
                json!({
                    "case": c.name,
                    "tensions_n": c.tensions_n,
                    "load_g": c.load_kg * 1e3,
                    "paper_model_tip_mm": fk.map(|x| x * 1e3),
                    "plant_tip_mm": plant.map(|x| x * 1e3),
                    "difference_mm": d,
                    "after_calibration_mm": after,
                })
            })
            .collect();
        say!(
            "{}",
            json!({
                "paper_model": "smarod_cosserat::Robot::paper() (Table 2, no friction)",
                "plant_rod": {
                    "disks": config.robot.disks,
                    "youngs_modulus_pa": config.robot.youngs_modulus_pa,
                    "capstan_mu": config.robot.capstan_mu,
                    "gravity": config.robot.gravity,
                },
                "seed": args.seed,
                "cases": cases,
                "max_difference_mm": max,
                "max_after_calibration_mm": max_after,
                "calibration": match &cal {
                    Ok((_, c)) => smarod_jobs::calibration_json(c),
                    Err(why) => json!({"skipped": why}),
                },
            })
        );
        return Ok(());
    }
    say!(
        "paper model (Robot::paper) vs plant rod ({} disks, mu {}, gravity {:?})",
        config.robot.disks,
        config.robot.capstan_mu,
        config.robot.gravity
    );
    match &cal {
        Ok((_, c)) => say!(
            "calibrated on {} poses: E {:.2} GPa, tip mass {:.2} g, mu {:.3}; tip residual {:.2} -> {:.2} mm rms",
            c.samples.len(),
            c.youngs_modulus_pa * 1e-9,
            c.tip_mass_offset_kg * 1e3,
            c.friction_mu,
            c.rms_before_m * 1e3,
            c.rms_after_m * 1e3
        ),
        Err(why) => say!("no calibration: {why}"),
    }
    say!(
        "{:<22} {:>26} {:>26} {:>9} {:>11}",
        "case",
        "paper tip mm",
        "plant tip mm",
        "diff mm",
        "after cal."
    );
    for (c, fk, plant, d, after) in &rows {
        let f = |v: &[f64; 3]| format!("{:7.2} {:7.2} {:7.2}", v[0] * 1e3, v[1] * 1e3, v[2] * 1e3);
        let a = after.map_or_else(|| "-".to_string(), |a| format!("{a:.2}"));
        say!(
            "{:<22} {:>26} {:>26} {:>9.2} {:>11}",
            c.name,
            f(fk),
            f(plant),
            d,
            a
        );
    }
    match max_after {
        Some(a) => say!("max difference {max:.2} mm, after calibration {a:.2} mm"),
        None => say!("max difference {max:.2} mm (after calibration: none)"),
    }
    Ok(())
}
