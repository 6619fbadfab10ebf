//! `smarod tension-track`: the paper's Figure 7 on the simulated plant — one spring tracks
//! 1.5 + sin(2πft) N with the RBF-SMC or the PID controller.

use super::common::say;
use crate::error::{CliError, CliResult};
use serde_json::json;
use smarod_controller::tension::{
    Pid, PidConfig, RbfSmc, RbfSmcConfig, TensionController, TensionTrackConfig, TensionTrackError,
    Warmup, run_tension_track,
};

use super::plant_step::PlantArgs;

/// `--controller`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ControllerArg {
    /// RBF network + sliding mode (the paper's).
    Rbf,
    /// PID with anti-windup (baseline).
    Pid,
}

/// `--warmup`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum WarmupArg {
    /// The sine already runs during the warm-up: steady tracking is scored.
    Sine,
    /// The reference is held at 1.5 N until the scored window starts.
    Hold,
}

/// Track 1.5 + sin(2πft) N on one spring and report the errors.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Frequency of the sine, Hz (the paper: 1/27.6, 1/55.2, 1/82.8).
    #[arg(long, allow_hyphen_values = true)]
    pub freq_hz: f64,
    /// Length of the scored window, s.
    #[arg(long, default_value_t = 200.0, allow_hyphen_values = true)]
    pub duration_s: f64,
    /// Controller.
    #[arg(long, value_enum, default_value_t = ControllerArg::Rbf)]
    pub controller: ControllerArg,
    /// Spring: 1, 2 or 3.
    #[arg(long, default_value_t = 1)]
    pub spring: usize,
    /// Warm-up before the scored window, s (not scored).
    #[arg(long, default_value_t = 30.0, allow_hyphen_values = true)]
    pub settle_s: f64,
    /// Reference during the warm-up: the running sine, or held at 1.5 N.
    #[arg(long, value_enum, default_value_t = WarmupArg::Sine)]
    pub warmup: WarmupArg,
    #[command(flatten)]
    pub plant: PlantArgs,
    /// Print one JSON object instead of a table.
    #[arg(long)]
    pub json: bool,
}

/// Runs `smarod tension-track`.
pub fn run(args: Args) -> CliResult {
    let config = TensionTrackConfig {
        spring: args.spring,
        freq_hz: args.freq_hz,
        duration_s: args.duration_s,
        settle_s: args.settle_s,
        warmup: match args.warmup {
            WarmupArg::Sine => Warmup::Sine,
            WarmupArg::Hold => Warmup::Hold,
        },
        ..TensionTrackConfig::default()
    };
    let mut plant = args.plant.plant()?;
    let mut controller: Box<dyn TensionController> = match args.controller {
        ControllerArg::Rbf => Box::new(
            RbfSmc::new(RbfSmcConfig::default()).map_err(|e| CliError::Runtime(e.to_string()))?,
        ),
        ControllerArg::Pid => {
            Box::new(Pid::new(PidConfig::default()).map_err(|e| CliError::Runtime(e.to_string()))?)
        }
    };
    let r = run_tension_track(&mut plant, controller.as_mut(), &config).map_err(|e| match e {
        TensionTrackError::BadConfig { name, value, limit } => {
            let flag = name.replace('_', "-");
            CliError::BadInput(format!("--{flag} {value} is out of range: must be {limit}"))
        }
        other => CliError::Runtime(other.to_string()),
    })?;
    if args.json {
        let out = json!({
            "controller": r.controller,
            "spring": config.spring,
            "freq_hz": config.freq_hz,
            "period_s": if config.freq_hz > 0.0 { 1.0 / config.freq_hz } else { f64::INFINITY },
            "duration_s": config.duration_s,
            "settle_s": config.settle_s,
            "warmup": config.warmup,
            "rate_hz": config.rate_hz,
            "seed": args.plant.seed,
            "max_error_n": r.max_error_n,
            "mean_error_n": r.mean_error_n,
            "rms_error_n": r.rms_error_n,
            "clamped_low_fraction": r.clamped_low_fraction,
            "clamped_high_fraction": r.clamped_high_fraction,
        });
        say!("{out}");
        return Ok(());
    }
    say!(
        "{} on spring {}: 1.5 + sin(2 pi {:.5} t) N for {} s (settle {} s, seed {})",
        r.controller,
        config.spring,
        config.freq_hz,
        config.duration_s,
        config.settle_s,
        args.plant.seed
    );
    say!("max error    {:>8.4}  N", r.max_error_n);
    say!("mean error   {:>8.4}  N", r.mean_error_n);
    say!("rms error    {:>8.4}  N", r.rms_error_n);
    say!(
        "duty at 0    {:>8.1}  % of cycles",
        100.0 * r.clamped_low_fraction
    );
    say!(
        "duty at max  {:>8.1}  % of cycles",
        100.0 * r.clamped_high_fraction
    );
    Ok(())
}
