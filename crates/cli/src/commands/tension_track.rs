//! `smarod tension-track`: the paper's Figure 7 on the simulated plant — one spring tracks
//! 1.5 + sin(2πft) N with the RBF-SMC or the PID controller.

use super::common::fault_exit;
use super::common::say;
use crate::error::{CliError, CliResult};
use serde_json::json;
use smarod_controller::fault::{MonitorConfig, Supervised};
use smarod_controller::tension::{
    Pid, PidConfig, RbfSmc, RbfSmcConfig, ShakedownConfig, TensionController, TensionTrackConfig,
    TensionTrackError, Warmup, run_shakedown, run_tension_track,
};

use super::plant_step::PlantArgs;
use smarod_sim_plant::PlantError;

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

/// `--offset-n`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Offset {
    /// This mean tension, N.
    Fixed(f64),
    /// From a shakedown.
    Auto,
}

fn parse_offset(s: &str) -> Result<Offset, String> {
    if s == "auto" {
        return Ok(Offset::Auto);
    }
    s.parse::<f64>()
        .map(Offset::Fixed)
        .map_err(|_| format!("'{s}' is neither a tension in N nor 'auto'"))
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
    /// Mean tension of the reference, N, or `auto`: a shakedown first measures the spring's
    /// warm floor (`smarod shakedown`), and a spring that cools back only above the paper's
    /// 0.5 N trough (by more than ten times its cell's noise) gets its trough above that
    /// floor by the trough's own margin over the measured cold rest instead.
    #[arg(long, default_value = "1.5", value_parser = parse_offset, allow_hyphen_values = true)]
    pub offset_n: Offset,
    /// Warm-up before the scored window, s (not scored).
    #[arg(long, default_value_t = 30.0, allow_hyphen_values = true)]
    pub settle_s: f64,
    /// Reference during the warm-up: the running sine, or held at 1.5 N.
    #[arg(long, value_enum, default_value_t = WarmupArg::Sine)]
    pub warmup: WarmupArg,
    /// The robot's fan on the spring's falling side: `auto` when it has one.
    #[arg(long, value_enum, default_value_t = super::common::FanArg::Auto)]
    pub fan: super::common::FanArg,
    #[command(flatten)]
    pub plant: PlantArgs,
    /// Print one JSON object instead of a table.
    #[arg(long)]
    pub json: bool,
}

/// A bad parameter names its flag (exit 2); anything else is a runtime failure.
fn track_error<E: std::error::Error>(e: TensionTrackError<E>) -> CliError {
    match e {
        TensionTrackError::BadConfig { name, value, limit } => {
            let flag = name.replace('_', "-");
            CliError::BadInput(format!("--{flag} {value} is out of range: must be {limit}"))
        }
        other => CliError::Runtime(other.to_string()),
    }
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
    let mut config = config;
    config.fan = args
        .fan
        .resolve(smarod_controller::Hardware::has_fan(&plant))?;
    let injected = plant.config().faults.clone();
    let mut sup = Supervised::new(&mut plant, MonitorConfig::default());
    let plant = &mut sup;
    let shakedown = match args.offset_n {
        Offset::Fixed(offset_n) => {
            config.offset_n = offset_n;
            None
        }
        Offset::Auto => {
            // Refuse a bad spring or frequency before the shakedown heats anything.
            config.validate::<PlantError>().map_err(track_error)?;
            let s = run_shakedown(plant, &ShakedownConfig::default());
            if let Some(e) = fault_exit(plant, args.json, &injected) {
                return Err(e);
            }
            let s = s.map_err(|e| CliError::Runtime(format!("shakedown: {e}")))?;
            let nominal_trough_n = config.offset_n - config.amplitude_n;
            let cap_n = 7.0 - 2.0 * config.amplitude_n;
            let trough_n = s.floor_for_n(&[config.spring], nominal_trough_n, cap_n);
            config.offset_n = trough_n + config.amplitude_n;
            Some(s)
        }
    };
    let mut controller: Box<dyn TensionController> = match args.controller {
        ControllerArg::Rbf => Box::new(
            RbfSmc::new(RbfSmcConfig::default()).map_err(|e| CliError::Runtime(e.to_string()))?,
        ),
        ControllerArg::Pid => {
            Box::new(Pid::new(PidConfig::default()).map_err(|e| CliError::Runtime(e.to_string()))?)
        }
    };
    let r = run_tension_track(plant, controller.as_mut(), &config);
    if let Some(e) = fault_exit(plant, args.json, &injected) {
        return Err(e);
    }
    let r = r.map_err(track_error)?;
    if args.json {
        let out = json!({
            "controller": r.controller,
            "spring": config.spring,
            "freq_hz": config.freq_hz,
            "period_s": if config.freq_hz > 0.0 { 1.0 / config.freq_hz } else { f64::INFINITY },
            "duration_s": config.duration_s,
            "offset_n": config.offset_n,
            "amplitude_n": config.amplitude_n,
            "shakedown": shakedown.as_ref().map(|s| s.json()),
            "settle_s": config.settle_s,
            "warmup": config.warmup,
            "rate_hz": config.rate_hz,
            "seed": args.plant.seed,
            "max_error_n": r.max_error_n,
            "mean_error_n": r.mean_error_n,
            "rms_error_n": r.rms_error_n,
            "clamped_low_fraction": r.clamped_low_fraction,
            "clamped_high_fraction": r.clamped_high_fraction,
            "fan": config.fan.map(|_| json!({"mean_duty": r.mean_fan_duty})),
            "faults": plant.faults(),
            "fault_counters": plant.counters(),
        });
        say!("{out}");
        return Ok(());
    }
    if let Some(s) = &shakedown {
        let p = s.springs.get(config.spring - 1);
        // With the fan in use, the spring can fall as fast as the shakedown's fan-on cooling.
        let fan_fall = p
            .and_then(|p| p.fan.as_ref())
            .filter(|_| config.fan.is_some())
            .map(|f| f.fall_n_per_s);
        say!(
            "shakedown: spring {} cools back to {:.3} N (cold rest {:.3} N), falls at {:.3} N/s{}",
            config.spring,
            s.warm_floor_n(&[config.spring]),
            p.map_or(f64::NAN, |p| p.cold_rest_n),
            p.map_or(f64::NAN, |p| p.fall_n_per_s),
            fan_fall.map_or_else(String::new, |f| format!(", {f:.3} N/s with the fan"))
        );
        let needed = core::f64::consts::TAU * config.freq_hz * config.amplitude_n;
        if p.is_some_and(|p| needed > fan_fall.unwrap_or(p.fall_n_per_s)) {
            say!(
                "note: the reference falls at up to {needed:.3} N/s, faster than the spring cools: it lags on the way down"
            );
        }
    }
    say!(
        "{} on spring {}: {:.3} + {:.3} sin(2 pi {:.5} t) N for {} s (settle {} s, seed {})",
        r.controller,
        config.spring,
        config.offset_n,
        config.amplitude_n,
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
