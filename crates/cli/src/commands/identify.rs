//! `smarod identify`: fit Young's modulus, the tip-mass offset, the capstan friction μ (and the
//! spring stiffness when the samples have heating groups) to measured samples.

use super::common::{load_robot_file, num, print_json, say, warn_if_cut};
use crate::args::parse_list;
use crate::error::{CliError, CliResult};
use serde_json::json;
use smarod_controller::log::read_log;
use smarod_cosserat::{Gravity, Robot};
use smarod_estimation::RobotFile;
use smarod_estimation::from_log::samples_from_log;
use smarod_estimation::identify::{
    Estimate, Fixed, HeldReason, IdentifyError, IdentifyOptions, PARAMETER_NAMES, identify,
    parse_samples_csv,
};
use std::path::PathBuf;

/// Parameter identification from (tensions, load, tip position) samples.
#[derive(Debug, clap::Args)]
#[command(group(
    clap::ArgGroup::new("source")
        .required(true)
        .multiple(false)
        .args(["data", "from_log"])
))]
pub struct Args {
    /// Sample CSV with header f1_n,f2_n,f3_n,load_g,tip_x_mm,tip_y_mm,tip_z_mm (extra columns
    /// ignored; optional gravity_x,gravity_y,gravity_z per row and heat_id for the spring).
    #[arg(long, value_name = "FILE")]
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
    /// Hold a parameter at a value instead of fitting it (repeatable): youngs_modulus_pa,
    /// tip_mass_offset_g, friction_mu or spring_stiffness_n_per_m, e.g. --fix friction_mu=0.
    #[arg(long, value_name = "KEY=VALUE", value_parser = parse_fix, allow_hyphen_values = true)]
    pub fix: Vec<(String, f64)>,
    /// Write the fitted robot as TOML (for --robot of fk, ik, weigh).
    #[arg(long, value_name = "FILE")]
    pub write: Option<PathBuf>,
    /// Print one JSON object instead of a table.
    #[arg(long)]
    pub json: bool,
}

/// Parses `KEY=VALUE` of `--fix`.
fn parse_fix(s: &str) -> Result<(String, f64), String> {
    let Some((key, value)) = s.split_once('=') else {
        return Err(format!("'{s}' is not KEY=VALUE"));
    };
    let key = key.trim();
    if !PARAMETER_NAMES.contains(&key) {
        return Err(format!(
            "unknown parameter '{key}': expected one of {}",
            PARAMETER_NAMES.join(", ")
        ));
    }
    let v: f64 = value
        .trim()
        .parse()
        .map_err(|_| format!("{key} = '{value}' is not a number"))?;
    let ok = match key {
        "youngs_modulus_pa" | "spring_stiffness_n_per_m" => v.is_finite() && v > 0.0,
        "tip_mass_offset_g" => (0.0..=smarod_cosserat::MAX_LOAD_KG * 1e3).contains(&v),
        _ => v.is_finite() && v >= 0.0,
    };
    if !ok {
        let limit = match key {
            "youngs_modulus_pa" | "spring_stiffness_n_per_m" => "must be finite and > 0".into(),
            "tip_mass_offset_g" => format!(
                "must be within 0..={} g",
                smarod_cosserat::MAX_LOAD_KG * 1e3
            ),
            _ => "must be finite and >= 0".into(),
        };
        return Err(format!("{key} = {value} is out of range: {limit}"));
    }
    Ok((key.to_string(), v))
}

/// The `--fix` values as the fit's holds.
fn fixed(fix: &[(String, f64)]) -> Fixed {
    let mut f = Fixed::default();
    for (key, v) in fix {
        let v = *v;
        match key.as_str() {
            "youngs_modulus_pa" => f.youngs_modulus_pa = Some(v),
            "tip_mass_offset_g" => f.tip_mass_offset_kg = Some(v * 1e-3),
            "friction_mu" => f.friction_mu = Some(v),
            _ => f.spring_stiffness_n_per_m = Some(v),
        }
    }
    f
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
    if let Some(path) = &args.write {
        crate::args::check_output("--write", path)?;
    }
    for (name, v) in [
        ("--tip-noise-mm", args.tip_noise_mm),
        ("--tension-noise-n", args.tension_noise_n),
    ] {
        if !(v.is_finite() && v > 0.0) {
            return Err(CliError::BadInput(format!(
                "{name} {} is out of range: must be finite and > 0",
                num(v)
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
            warn_if_cut(path, &log);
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
        fixed: fixed(&args.fix),
        ..IdentifyOptions::default()
    };
    let fit = identify(&start, &samples, options).map_err(|e| identify_error(&source, e))?;
    for h in &fit.held {
        match h.reason {
            HeldReason::NotIdentifiable => eprintln!(
                "warning: {} is not identifiable from these samples (vary loads, bend directions and bend angles): held at its starting value {}",
                h.parameter,
                num(h.value)
            ),
            HeldReason::AtBound => eprintln!(
                "warning: {} came out negative (the loads given may be heavier than what hung): held at {} and the rest fitted again",
                h.parameter,
                num(h.value)
            ),
            HeldReason::Fixed => {}
        }
    }
    let held_reason = |name: &str| {
        fit.held
            .iter()
            .find(|h| h.parameter == name)
            .map(|h| match h.reason {
                HeldReason::Fixed => "fixed",
                HeldReason::NotIdentifiable => "not identifiable",
                HeldReason::AtBound => "at its bound",
            })
    };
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
            "held": fit.held.iter().map(|h| (h.parameter.to_string(), json!(held_reason(h.parameter)))).collect::<serde_json::Map<_, _>>(),
            "rms_residual_mm": fit.rms_residual_m * 1e3,
            "max_residual_mm": fit.max_residual_m * 1e3,
            "samples": fit.samples,
            "iterations": fit.iterations,
            "robot_file": args.write.as_ref().map(|p| p.display().to_string()),
        }));
    }
    say!("parameter               value          95 % interval");
    let row = |name: &str, key: &str, e: Estimate, unit: &str, prec: usize| match held_reason(key) {
        Some(why) => format!("{name:<22}  {:>12.prec$}  held ({why})  {unit}", e.value),
        None => format!(
            "{name:<22}  {:>12.prec$}  [{:.prec$}, {:.prec$}]  {unit}",
            e.value, e.lower, e.upper
        ),
    };
    let e_gpa = |e: Estimate| Estimate {
        value: e.value * 1e-9,
        std_error: e.std_error * 1e-9,
        lower: e.lower * 1e-9,
        upper: e.upper * 1e-9,
    };
    let e = e_gpa(fit.youngs_modulus_pa);
    say!(
        "{}",
        row("Young's modulus", "youngs_modulus_pa", e, "GPa", 3)
    );
    say!("{}", row("tip mass offset", "tip_mass_offset_g", m, "g", 3));
    say!(
        "{}",
        row("friction mu", "friction_mu", fit.friction_mu, "", 4)
    );
    match k {
        Some(k) => say!(
            "{}",
            row("spring stiffness", "spring_stiffness_n_per_m", k, "N/m", 2)
        ),
        None => say!("spring stiffness        not fitted (needs a heat_id column)"),
    }
    say!(
        "residual                rms {:.3} mm, max {:.3} mm over {} samples ({} iterations)",
        fit.rms_residual_m * 1e3,
        fit.max_residual_m * 1e3,
        fit.samples,
        fit.iterations
    );
    if let Some(p) = &args.write {
        say!("robot written to        {}", p.display());
    }
    Ok(())
}
