//! `smarod plant-step`: heats one simulated spring at a constant duty, lets it cool, and
//! reports rise time, cooling time constant and peak force.

use super::common::say;
use std::path::PathBuf;

use crate::error::{CliError, CliResult};
use serde_json::json;
use smarod_sim_plant::{PlantConfig, PlantError, SimPlant, experiments};

/// Options of every command that runs the simulated plant.
#[derive(Debug, Clone, clap::Args)]
pub struct PlantArgs {
    /// Plant configuration (TOML; see `smarod plant-config`). Default: the built-in plant.
    #[arg(long, value_name = "FILE")]
    pub plant_config: Option<PathBuf>,
    /// Seed of the plant's noise; the same seed gives the same output, byte for byte.
    #[arg(long, default_value_t = 0, value_parser = super::common::parse_seed, allow_hyphen_values = true)]
    pub seed: u64,
}

impl PlantArgs {
    /// The plant these options describe.
    pub fn plant(&self) -> CliResult<SimPlant> {
        let config = PlantConfig::load(self.plant_config.as_deref()).map_err(|e| {
            CliError::BadInput(match &self.plant_config {
                Some(p) => format!("--plant-config {}: {e}", p.display()),
                None => e.to_string(),
            })
        })?;
        SimPlant::new(config, self.seed).map_err(plant_error)
    }
}

/// Maps a plant error: bad inputs exit 2, failures of the simulation exit 1.
pub fn plant_error(e: PlantError) -> CliError {
    match e {
        PlantError::Rod { .. } => CliError::Runtime(e.to_string()),
        _ => CliError::BadInput(e.to_string()),
    }
}

/// Step response of one spring: heat at `--duty` for `--heat-s`, then cool for `--cool-s`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// PWM duty while heating, 0–1 (1 = the full 5 V).
    #[arg(long, default_value_t = 1.0, allow_hyphen_values = true)]
    pub duty: f64,
    /// Spring to heat: 1, 2 or 3.
    #[arg(long, default_value_t = 1)]
    pub spring: usize,
    /// Heating time, s.
    #[arg(long, default_value_t = 30.0, allow_hyphen_values = true)]
    pub heat_s: f64,
    /// Cooling time, s.
    #[arg(long, default_value_t = 60.0, allow_hyphen_values = true)]
    pub cool_s: f64,
    #[command(flatten)]
    pub plant: PlantArgs,
    /// Print one JSON object instead of a table.
    #[arg(long)]
    pub json: bool,
}

/// Runs `smarod plant-step`.
pub fn run(args: Args) -> CliResult {
    if !(args.duty.is_finite() && args.duty > 0.0 && args.duty <= 1.0) {
        return Err(CliError::BadInput(format!(
            "--duty {} is out of range: must be within (0, 1] (a step response needs heating)",
            args.duty
        )));
    }
    if !(1..=3).contains(&args.spring) {
        return Err(CliError::BadInput(format!(
            "--spring {} is out of range: must be 1, 2 or 3",
            args.spring
        )));
    }
    for (flag, v) in [("--heat-s", args.heat_s), ("--cool-s", args.cool_s)] {
        if !(v.is_finite() && v > 0.0 && v <= 3600.0) {
            return Err(CliError::BadInput(format!(
                "{flag} {v} is out of range: must be within (0, 3600] s"
            )));
        }
    }
    let mut plant = args.plant.plant()?;
    let r =
        experiments::step_response(&mut plant, args.spring, args.duty, args.heat_s, args.cool_s)
            .map_err(plant_error)?;
    if args.json {
        let out = json!({
            "spring": r.spring,
            "duty": r.duty,
            "heat_s": args.heat_s,
            "cool_s": args.cool_s,
            "seed": args.plant.seed,
            "initial_force_n": r.initial_force_n,
            "peak_force_n": r.peak_force_n,
            "rise_time_s": r.rise_time_s,
            "cooling_tau_s": r.cooling_tau_s,
            "force_fall_time_s": r.force_fall_time_s,
            "peak_temperature_c": r.peak_temperature_c,
        });
        say!("{out}");
        return Ok(());
    }
    say!(
        "spring {} at duty {:.3}: heat {} s, cool {} s (seed {})",
        r.spring,
        r.duty,
        args.heat_s,
        args.cool_s,
        args.plant.seed
    );
    say!("initial force      {:>8.3}  N", r.initial_force_n);
    say!("peak force         {:>8.3}  N", r.peak_force_n);
    say!("rise time 10-90 %  {:>8.2}  s", r.rise_time_s);
    say!("cooling tau (63 %) {:>8.2}  s", r.cooling_tau_s);
    say!("force fall 90-10 % {:>8.2}  s", r.force_fall_time_s);
    say!("peak temperature   {:>8.1}  C", r.peak_temperature_c);
    Ok(())
}
