//! `smarod identify`: fit Young's modulus, the tip-mass offset, the capstan friction μ (and the
//! spring stiffness when the samples have heating groups) to measured samples.

use super::common::{load_robot_file, print_json};
use crate::args::parse_list;
use crate::error::{CliError, CliResult};
use serde_json::json;
use smarod_controller::log::read_log;
use smarod_cosserat::{Gravity, Robot};
use smarod_estimation::RobotFile;
use smarod_estimation::from_log::samples_from_log;
use smarod_estimation::identify::{
    Estimate, IdentifyError, IdentifyOptions, identify, parse_samples_csv,
};
use std::path::PathBuf;

/// Parameter identification from (tensions, load, tip position) samples.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Sample CSV with header f1_n,f2_n,f3_n,load_g,tip_x_mm,tip_y_mm,tip_z_mm (extra columns
    /// ignored; optional gravity_x,gravity_y,gravity_z per row and heat_id for the spring).
    #[arg(
        long,
        value_name = "FILE",
        required_unless_present = "from_log",
        conflicts_with = "from_log"
    )]
    pub data: Option<PathBuf>,
    /// MCAP run log of a simulated (or tracked) run: cycles with a tracked tip become samples
    /// (tensions, the run's load estimate, the tracked tip).
    #[arg(long, value_name = "FILE")]
    pub from_log: Option<PathBuf>,
    /// Most samples taken from a log (evenly spread over the run).
    #[arg(long, default_value_t = 400)]
    pub max_samples: usize,
    /// Gravity direction of every row without gravity columns (unit vector, base frame).
    #[arg(long, value_parser = parse_list::<3>, default_value = "0,0,1", allow_hyphen_values = true)]
    pub gravity: [f64; 3],
    /// Starting robot (its geometry and density stay fixed; E, tip mass and μ are fitted).
    #[arg(long, value_name = "FILE")]
    pub robot: Option<PathBuf>,
    /// Standard deviation of one measured tip coordinate, mm (weights the tip rows).
    #[arg(long, default_value_t = 0.2)]
    pub tip_noise_mm: f64,
    /// Standard deviation of one tension reading, N (weights the spring rows).
    #[arg(long, default_value_t = 0.005)]
    pub tension_noise_n: f64,
    /// Write the fitted robot as TOML (for --robot of fk, ik, weigh).
    #[arg(long, value_name = "FILE")]
    pub write: Option<PathBuf>,
    /// Print one JSON object instead of a table.
    #[arg(long)]
    pub json: bool,
}

fn identify_error(path: &std::path::Path, e: IdentifyError) -> CliError {
    let msg = format!("{}: {e}", path.display());
    match e {
        IdentifyError::Model {
            source:
                smarod_cosserat::Error::NotConverged { .. } | smarod_cosserat::Error::SingularJacobian,
            ..
        } => CliError::Runtime(msg),
        _ => CliError::BadInput(msg),
    }
}

/// Runs `smarod identify`.
pub fn run(args: Args) -> CliResult {
    for (name, v) in [
        ("--tip-noise-mm", args.tip_noise_mm),
        ("--tension-noise-n", args.tension_noise_n),
    ] {
        if !(v.is_finite() && v > 0.0) {
            return Err(CliError::BadInput(format!(
                "{name} {v} is out of range: must be finite and > 0"
            )));
        }
    }
    let gravity = Gravity::new(args.gravity).map_err(|e| {
        CliError::BadInput(format!(
            "--gravity {},{},{}: {e}",
            args.gravity[0], args.gravity[1], args.gravity[2]
        ))
    })?;
    let start = match &args.robot {
        Some(p) => load_robot_file(p)?
            .robot()
            .map_err(|e| CliError::BadInput(format!("--robot {}: {e}", p.display())))?,
        None => Robot::paper(),
    };
    let (source, samples) = match (&args.data, &args.from_log) {
        (Some(path), _) => {
            let text = std::fs::read_to_string(path).map_err(|e| {
                CliError::BadInput(format!("--data {}: cannot read: {e}", path.display()))
            })?;
            let samples = parse_samples_csv(&text, gravity).map_err(|e| identify_error(path, e))?;
            (path.clone(), samples)
        }
        (None, Some(path)) => {
            if args.max_samples < 3 {
                return Err(CliError::BadInput(format!(
                    "--max-samples {} is out of range: must be >= 3",
                    args.max_samples
                )));
            }
            let log = read_log(path).map_err(|e| CliError::BadInput(e.to_string()))?;
            let samples = samples_from_log(&log, gravity, args.max_samples)
                .map_err(|e| CliError::BadInput(format!("--from-log {}: {e}", path.display())))?;
            (path.clone(), samples)
        }
        (None, None) => {
            return Err(CliError::BadInput(
                "give --data FILE (CSV) or --from-log FILE (MCAP)".into(),
            ));
        }
    };
    let options = IdentifyOptions {
        tip_noise_m: args.tip_noise_mm * 1e-3,
        tension_noise_n: args.tension_noise_n,
        ..IdentifyOptions::default()
    };
    let fit = identify(&start, &samples, options).map_err(|e| identify_error(&source, e))?;
    let k = fit.spring_stiffness_n_per_m;
    if let Some(path) = &args.write {
        let file = RobotFile::from_robot(&fit.robot, k.map(|e| e.value));
        let header = format!(
            "# smarod robot, identified from {} ({} samples, rms tip residual {:.3} mm)\n",
            source.display(),
            fit.samples,
            fit.rms_residual_m * 1e3
        );
        std::fs::write(path, header + &file.to_toml()).map_err(|e| {
            CliError::Runtime(format!("--write {}: cannot write: {e}", path.display()))
        })?;
    }
    let g = |e: Estimate| Estimate {
        value: e.value * 1e3,
        std_error: e.std_error * 1e3,
        lower: e.lower * 1e3,
        upper: e.upper * 1e3,
    };
    let m = g(fit.tip_mass_offset_kg);
    let ci = |e: Estimate| json!([e.lower, e.upper]);
    if args.json {
        return print_json(&json!({
            "youngs_modulus_pa": fit.youngs_modulus_pa.value,
            "tip_mass_offset_g": m.value,
            "friction_mu": fit.friction_mu.value,
            "spring_stiffness_n_per_m": k.map(|e| e.value),
            "confidence_level": 0.95,
            "confidence_intervals": {
                "youngs_modulus_pa": ci(fit.youngs_modulus_pa),
                "tip_mass_offset_g": ci(m),
                "friction_mu": ci(fit.friction_mu),
                "spring_stiffness_n_per_m": k.map(ci),
            },
            "std_errors": {
                "youngs_modulus_pa": fit.youngs_modulus_pa.std_error,
                "tip_mass_offset_g": m.std_error,
                "friction_mu": fit.friction_mu.std_error,
                "spring_stiffness_n_per_m": k.map(|e| e.std_error),
            },
            "rms_residual_mm": fit.rms_residual_m * 1e3,
            "max_residual_mm": fit.max_residual_m * 1e3,
            "samples": fit.samples,
            "iterations": fit.iterations,
            "robot_file": args.write.as_ref().map(|p| p.display().to_string()),
        }));
    }
    println!("parameter               value          95 % interval");
    let row = |name: &str, e: Estimate, unit: &str, prec: usize| {
        println!(
            "{name:<22}  {:>12.prec$}  [{:.prec$}, {:.prec$}]  {unit}",
            e.value, e.lower, e.upper
        );
    };
    let e_gpa = |e: Estimate| Estimate {
        value: e.value * 1e-9,
        std_error: e.std_error * 1e-9,
        lower: e.lower * 1e-9,
        upper: e.upper * 1e-9,
    };
    row("Young's modulus", e_gpa(fit.youngs_modulus_pa), "GPa", 3);
    row("tip mass offset", m, "g", 3);
    row("friction mu", fit.friction_mu, "", 4);
    match k {
        Some(k) => row("spring stiffness", k, "N/m", 2),
        None => println!("spring stiffness        not fitted (needs a heat_id column)"),
    }
    println!(
        "residual                rms {:.3} mm, max {:.3} mm over {} samples ({} iterations)",
        fit.rms_residual_m * 1e3,
        fit.max_residual_m * 1e3,
        fit.samples,
        fit.iterations
    );
    if let Some(p) = &args.write {
        println!("robot written to        {}", p.display());
    }
    Ok(())
}
