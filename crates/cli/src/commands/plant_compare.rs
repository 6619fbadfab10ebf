//! `smarod plant-compare`: the controller's paper-parameter forward kinematics against the
//! simulated plant's own rod (discrete disks, chord tendons, friction at every hole), tip
//! difference in millimetres, case by case. The gap the controller must live with.

use super::common::say;
use crate::error::{CliError, CliResult};
use serde_json::json;
use smarod_cosserat::{FkInput, Gravity, Guess, Robot};
use smarod_sim_plant::PlantConfig;
use smarod_sim_plant::compare::{plant_tip_m, standard_cases};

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
    let mut rows = Vec::new();
    for case in standard_cases() {
        let mut input = FkInput::new(case.tensions_n);
        input.load_kg = case.load_kg;
        input.gravity = gravity;
        let fk = robot
            .forward(&input, &mut Guess::default())
            .map_err(|e| CliError::Runtime(format!("{}: paper model: {e}", case.name)))?
            .tip_position_m;
        let plant = plant_tip_m(&config.robot, &case)
            .map_err(|e| CliError::Runtime(format!("{}: plant rod: {e}", case.name)))?;
        rows.push((case, fk, plant, norm_mm(fk, plant)));
    }
    let max = rows.iter().map(|r| r.3).fold(0.0, f64::max);
    if args.json {
        let cases: Vec<_> = rows
            .iter()
            .map(|(c, fk, plant, d)| {
                json!({
                    "case": c.name,
                    "tensions_n": c.tensions_n,
                    "load_g": c.load_kg * 1e3,
                    "paper_model_tip_mm": fk.map(|x| x * 1e3),
                    "plant_tip_mm": plant.map(|x| x * 1e3),
                    "difference_mm": d,
                    // Hook: the gap after the pre-run calibration (controller's calibrate.rs)
                    // is not computed here yet.
                    "after_calibration_mm": serde_json::Value::Null,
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
    say!(
        "{:<22} {:>26} {:>26} {:>9}",
        "case",
        "paper tip mm",
        "plant tip mm",
        "diff mm"
    );
    for (c, fk, plant, d) in &rows {
        let f = |v: &[f64; 3]| format!("{:7.2} {:7.2} {:7.2}", v[0] * 1e3, v[1] * 1e3, v[2] * 1e3);
        say!("{:<22} {:>26} {:>26} {:>9.2}", c.name, f(fk), f(plant), d);
    }
    say!("max difference {max:.2} mm (after calibration: not computed)");
    Ok(())
}
