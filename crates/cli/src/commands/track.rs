//! `smarod track`: the whole loop — trajectory → IK → tension controllers → duties, FK shape
//! sensing every cycle — on the simulated plant (default) or the robot (`--port`). The job is
//! [`smarod_jobs::track_simulated`]; this file parses the flags and prints the outcome.

use super::common::say;
use std::path::PathBuf;

use super::common::{ModelArgs, print_json};
use super::plant_step::{PlantArgs, plant_error};
use super::tension_track::ControllerArg;
use crate::error::{CliError, CliResult};
use smarod_controller::reach::UnreachableSegment;
use smarod_controller::track::{ErrorStats, TrackReport};
use smarod_jobs::{
    ControllerKind, CorrectionKind, LoadBelief, LogChoice, PlantSpec, ShakedownChoice, TrackHooks,
    TrackOptions, TrackOutcome, TrackProgress,
};

/// `--correction`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum CorrectionArg {
    /// No outer position loop: tensions from the IK alone.
    Off,
    /// Outer loop on the tip estimated from the measured tensions (shape sensing).
    Estimated,
    /// Outer loop on an external tracker's tip (the simulator has one).
    Tracked,
}

/// `--shakedown`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ShakedownArg {
    /// When no calibration runs (no tip tracker, or `--calibrate off`).
    Auto,
    /// Always, before the calibration.
    On,
    /// Never.
    Off,
}

impl ShakedownArg {
    /// The job's choice.
    pub fn choice(self) -> ShakedownChoice {
        match self {
            ShakedownArg::Auto => ShakedownChoice::Auto,
            ShakedownArg::On => ShakedownChoice::On,
            ShakedownArg::Off => ShakedownChoice::Off,
        }
    }
}

/// `--calibrate`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum CalibrateArg {
    /// Calibrate when the hardware reports a tracked tip.
    Auto,
    /// Use the model as given.
    Off,
}

fn defaults() -> TrackOptions {
    TrackOptions::default()
}

/// Track a drawing with the tip and report the error in % of the robot length.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// A built-in drawing (heart, w, h, u, t, whut, circle, square) or a CSV file of
    /// x_mm,y_mm[,t_s].
    #[arg(long)]
    pub trajectory: String,
    /// The controller's model of the robot (`--load-g` is also put on the simulated plant).
    #[command(flatten)]
    pub model: ModelArgs,
    /// Simulation: the load the controller believes instead of --load-g (which stays on the
    /// plant), grams.
    #[arg(long, allow_hyphen_values = true, conflicts_with = "adapt")]
    pub assume_load_g: Option<f64>,
    /// Weigh first (the `smarod weigh` routine, defaults), then track with the estimate.
    #[arg(long, conflicts_with = "load_profile")]
    pub adapt: bool,
    /// The plant's load over the drawing and what the controller believes of it.
    #[command(flatten)]
    pub load: LoadArgs,
    /// Tension controller per spring.
    #[arg(long, value_enum, default_value_t = ControllerArg::Rbf)]
    pub controller: ControllerArg,
    /// Largest tip speed along the drawing, mm/s (at the default the heart draws for 167.6 s).
    #[arg(long, default_value_t = defaults().max_speed_mm_s, allow_hyphen_values = true)]
    pub max_speed_mm_s: f64,
    /// Path length at the start over which the speed ramps up from a fifth of the maximum, mm.
    #[arg(long, default_value_t = defaults().ease_in_mm, allow_hyphen_values = true)]
    pub ease_in_mm: f64,
    /// Time the reference waits at each sharp corner, s, so the slow springs catch up.
    #[arg(long, default_value_t = defaults().corner_dwell_s, allow_hyphen_values = true)]
    pub corner_dwell_s: f64,
    /// Tension added to all three tendons, N: holds every spring above its cold rest tension
    /// so that the slack side can still let go by cooling.
    #[arg(long, default_value_t = defaults().pretension_n, allow_hyphen_values = true)]
    pub pretension_n: f64,
    /// Outer position correction.
    #[arg(long, value_enum, default_value_t = CorrectionArg::Off)]
    pub correction: CorrectionArg,
    /// Calibrate the model (E, tip mass, friction) on poses of the drawing before the run, when the
    /// hardware has a tip tracker (the simulator does): `auto` does it then, `off` never.
    #[arg(long, value_enum, default_value_t = CalibrateArg::Auto)]
    pub calibrate: CalibrateArg,
    /// Shakedown before the run (`smarod shakedown`: each spring's cold rest, reach, speed and
    /// warm floor from the load cells alone; the pretension is raised above a spring that
    /// cools back only above it): `auto` when no calibration runs, `on` always, `off` never.
    #[arg(long, value_enum, default_value_t = ShakedownArg::Auto)]
    pub shakedown: ShakedownArg,
    /// The robot's fan on the springs' falling side: `auto` when it has one.
    #[arg(long, value_enum, default_value_t = super::common::FanArg::Auto)]
    pub fan: super::common::FanArg,
    /// Integral gain of the outer correction, 1/s.
    #[arg(long, default_value_t = defaults().correction_gain_per_s, allow_hyphen_values = true)]
    pub correction_gain_per_s: f64,
    /// Run log (MCAP). Default: track-NAME.mcap in the current folder.
    #[arg(long, value_name = "FILE")]
    pub log: Option<PathBuf>,
    /// Do not write a run log.
    #[arg(long, conflicts_with = "log")]
    pub no_log: bool,
    /// Run on the robot at this serial port instead of the simulator.
    #[arg(long, value_parser = crate::args::parse_port, value_name = "PATH")]
    pub port: Option<String>,
    /// Without --port: `sim` steps the simulated plant directly, `twin` runs the firmware in
    /// the emulator on it and the whole run goes through the --port path on the twin's pty.
    #[arg(long, value_enum, default_value_t = super::twin::Backend::Sim, conflicts_with = "port")]
    pub backend: super::twin::Backend,
    /// With `--backend twin`: pull the twin's USB link when the emulator's clock reaches this,
    /// s (a fault test: the firmware's watchdog must switch every output off).
    #[arg(long, value_name = "S")]
    pub twin_hangup_at_s: Option<f64>,
    #[command(flatten)]
    pub plant: PlantArgs,
    /// Live view in Foxglove (`--live`, `--live-port`, `--speed`).
    #[command(flatten)]
    pub live: super::live::LiveArgs,
    /// Print one JSON object instead of a table.
    #[arg(long)]
    pub json: bool,
}

/// A load that changes during the drawing (simulation) and what the controller believes of it:
/// `track`'s and `task pick-and-track`'s.
#[derive(Debug, clap::Args)]
pub struct LoadArgs {
    /// Simulation: the plant's load changes during the drawing, `T:G,T:G,...` (plant time in s
    /// from the start of the drawing : grams), linear between points, held after the last; a
    /// step is two points at the same time. Hidden from the controller, which believes the
    /// first value (`track`: or --assume-load-g; the task: its weighing). Replaces --load-g and
    /// the plant config's `[robot] load_profile`; on the task it is carried besides the object
    /// and starts at 0 g.
    #[arg(long, value_name = "T:G,...", allow_hyphen_values = true)]
    pub load_profile: Option<String>,
    /// Estimate the carried mass every cycle from the measured tensions (steps of the load at
    /// the springs' stiffness, docs/load-and-identify.md), starting from the load told.
    #[arg(long, conflicts_with = "told_load_profile")]
    pub online_load: bool,
    /// Simulation, for comparison: the controller is told the plant's true load at every cycle.
    #[arg(long)]
    pub told_load_profile: bool,
    /// The springs' stiffness at constant heating for --online-load, N/m (identified); default:
    /// the --robot file's `[spring] stiffness_n_per_m`.
    #[arg(long, allow_hyphen_values = true)]
    pub spring_stiffness_n_per_m: Option<f64>,
}

impl LoadArgs {
    /// Where the controller's load comes from.
    pub fn belief(&self) -> CliResult<LoadBelief> {
        LoadBelief::from_flags(self.online_load, self.told_load_profile).map_err(super::job_error)
    }

    /// The springs' stiffness given, else the robot file's (`robot`).
    pub fn spring_stiffness(&self, robot: Option<&std::path::Path>) -> CliResult<Option<f64>> {
        Ok(match (self.spring_stiffness_n_per_m, robot) {
            (Some(k), _) => Some(k),
            (None, Some(path)) => {
                super::common::load_robot_file(path)?
                    .spring
                    .stiffness_n_per_m
            }
            (None, None) => None,
        })
    }
}

impl Args {
    /// The job's options these flags describe.
    fn options(&self) -> CliResult<TrackOptions> {
        Ok(TrackOptions {
            trajectory: self.trajectory.clone(),
            robot: self.model.robot()?,
            mu: self.model.mu,
            gravity: self.model.gravity()?,
            load_g: self.model.load_g,
            assume_load_g: self.assume_load_g,
            adapt: self.adapt,
            load_profile: self.load.load_profile.clone(),
            load_belief: self.load.belief()?,
            spring_stiffness_n_per_m: self.load.spring_stiffness(self.model.robot.as_deref())?,
            controller: match self.controller {
                ControllerArg::Rbf => ControllerKind::Rbf,
                ControllerArg::Pid => ControllerKind::Pid,
            },
            max_speed_mm_s: self.max_speed_mm_s,
            ease_in_mm: self.ease_in_mm,
            corner_dwell_s: self.corner_dwell_s,
            pretension_n: self.pretension_n,
            correction: match self.correction {
                CorrectionArg::Off => CorrectionKind::Off,
                CorrectionArg::Estimated => CorrectionKind::Estimated,
                CorrectionArg::Tracked => CorrectionKind::Tracked,
            },
            correction_gain_per_s: self.correction_gain_per_s,
            calibrate: self.calibrate == CalibrateArg::Auto,
            shakedown: self.shakedown.choice(),
            fan: self.fan.choice(),
            log: match (&self.log, self.no_log) {
                (_, true) => LogChoice::Off,
                (Some(p), false) => LogChoice::File(p.clone()),
                (None, false) => LogChoice::Default,
            },
            ..TrackOptions::default()
        })
    }
}

/// Runs `smarod track`.
pub fn run(args: Args) -> CliResult {
    let options = args.options()?;
    let stop = super::stop_on_ctrl_c();
    let bar = (!args.json).then(|| {
        let bar = indicatif::ProgressBar::hidden();
        bar.set_style(
            indicatif::ProgressStyle::with_template(
                "{bar:40} {percent:>3}%  plant {msg}  (wall {elapsed})",
            )
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        bar
    });
    let mut hooks = TrackHooks {
        stop: Some(stop),
        ..TrackHooks::default()
    };
    if let Some(mut live) = super::live::start(&args.live, !args.json)? {
        let (wall0, speed, pace) = (
            std::time::Instant::now(),
            args.live.speed,
            args.port.is_none() && args.backend == super::twin::Backend::Sim,
        );
        hooks.observer = Some(Box::new(move |r| {
            if pace {
                super::live::pace(wall0, r.time_s, speed);
            }
            live.publish(r);
        }));
    }
    if let Some(bar) = bar.clone() {
        let started = bar.clone();
        hooks.started = Some(Box::new(move |cycles| {
            started.set_length(cycles);
            started.set_draw_target(indicatif::ProgressDrawTarget::stderr());
        }));
        hooks.progress = Some(Box::new(move |p: &TrackProgress| {
            if p.cycle % 25 == 0 || p.cycle == p.cycles {
                bar.set_position(p.cycle);
                bar.set_message(format!(
                    "{:.0}/{:.0} s  error {:.2} % (max {:.2} %)",
                    p.plant_time_s, p.duration_s, p.error_pct, p.max_error_pct
                ));
            }
        }));
    }
    let twin = match (args.backend, &args.port) {
        (super::twin::Backend::Twin, None) => {
            let spec =
                PlantSpec::load(args.plant.plant_config.as_deref()).map_err(super::job_error)?;
            spec.refuse_load_profile("track --backend twin")
                .map_err(super::job_error)?;
            let mut plant = spec.plant(args.plant.seed).map_err(super::job_error)?;
            plant
                .set_load_kg(options.load_g * 1e-3)
                .map_err(plant_error)?;
            Some(super::twin::start(plant, args.twin_hangup_at_s)?)
        }
        _ => {
            super::twin::no_hangup_without_twin(args.twin_hangup_at_s)?;
            None
        }
    };
    let port = twin.as_ref().map(|t| t.pty()).or_else(|| args.port.clone());
    let out = match &port {
        Some(port) => {
            let mut robot_hw = smarod_hal_arduino::ArduinoRobot::open(
                port,
                smarod_hal_arduino::ArduinoConfig::default(),
            )
            .map_err(|e| CliError::Runtime(format!("--port {port}: {e}")))?;
            smarod_jobs::track_on_hardware(&options, &mut robot_hw, port, &mut hooks)
        }
        None => {
            let plant =
                PlantSpec::load(args.plant.plant_config.as_deref()).map_err(super::job_error)?;
            smarod_jobs::track_simulated(&options, &plant, args.plant.seed, &mut hooks)
        }
    };
    if let Some(bar) = bar {
        bar.finish_and_clear();
    }
    // Through the twin, what the firmware's pins did.
    let twin_json = match twin {
        Some(t) => {
            let pins = super::twin::pins_json(&t);
            t.stop().map_err(super::twin::twin_error)?;
            Some(pins)
        }
        None => None,
    };
    let outcome = out.map_err(super::job_error_json_with(args.json, twin_json.clone()))?;
    if args.json {
        let mut j = outcome_json(&outcome);
        if let Some(t) = twin_json {
            j["twin"] = t;
        }
        print_json(&j)?;
    } else {
        print_table(&args, &outcome)?;
    }
    if outcome.report.status == smarod_controller::log::RunStatus::Stopped {
        return Err(CliError::Stopped);
    }
    if let Some(line) = outcome.fault_line() {
        return Err(CliError::Fault(line));
    }
    Ok(())
}

fn print_table(args: &Args, outcome: &TrackOutcome) -> CliResult {
    if args.adapt || args.assume_load_g.is_some() {
        say!(
            "load            true {:.1} g, controller believes {:.2} g",
            outcome.true_load_g,
            outcome.believed_load_g
        );
    }
    if let Some(c) = &outcome.calibration {
        say!(
            "calibrated on {} poses in {:.0} s: E {:.2} GPa, tip mass {:.2} g, mu {:.3} ± {:.3}, holes {:+.2} {:+.2} {:+.2} deg; tip residual {:.2} -> {:.2} mm rms",
            c.samples.len(),
            c.duration_s,
            c.youngs_modulus_pa * 1e-9,
            c.tip_mass_offset_kg * 1e3,
            c.friction_mu,
            c.friction_mu_std_error,
            c.hole_angle_errors_rad[0].to_degrees(),
            c.hole_angle_errors_rad[1].to_degrees(),
            c.hole_angle_errors_rad[2].to_degrees(),
            c.rms_before_m * 1e3,
            c.rms_after_m * 1e3
        );
    }
    if let Some(s) = &outcome.shakedown {
        let floors: Vec<String> = s
            .springs
            .iter()
            .map(|p| format!("{:.3}", p.floor_n()))
            .collect();
        let reach: Vec<String> = s
            .springs
            .iter()
            .map(|p| format!("{:.2}", p.reach_n))
            .collect();
        say!(
            "shakedown in {:.0} s: springs cool back to {} N, reach {} N",
            s.duration_s,
            floors.join(" "),
            reach.join(" ")
        );
    }
    if (outcome.pretension_n - args.pretension_n).abs() > 1e-12 {
        let why = if outcome.calibration.is_some() {
            "a spring rested above it on the slack side during the calibration"
        } else {
            "a spring cooled back only above it in the shakedown"
        };
        say!(
            "pretension      {:.3} N (raised from {:.3} N: {why})",
            outcome.pretension_n,
            args.pretension_n
        );
    }
    super::common::emit_text(&table(&outcome.report))?;
    load_lines(outcome)?;
    if let Some(s) = outcome.report.sensing {
        say!(
            "estimate's 2σ  held the tracked tip on {:.1} % of the cycles; the tracker's check \
             scaled its bound ×{:.2} at the end (×{:.2}..×{:.2}; unchecked it held {:.1} %)",
            s.coverage_2sigma * 100.0,
            s.bound_scale[0],
            s.bound_scale[1],
            s.bound_scale[2],
            s.coverage_2sigma_unchecked * 100.0
        );
    }
    if let Some(p) = &outcome.report.log {
        say!("log: {}", p.display());
    }
    Ok(())
}

/// The `--json` object ([`TrackOutcome::json`]).
pub fn outcome_json(outcome: &TrackOutcome) -> serde_json::Value {
    outcome.json()
}

/// The table's lines about a load that changes: each stretch out of reach and the load used
/// against the plant's profile (`track`'s and `task pick-and-track`'s).
pub fn load_lines(outcome: &TrackOutcome) -> CliResult {
    for line in unreachable_lines(&outcome.report.unreachable) {
        say!("{line}");
    }
    if let Some(s) = &outcome.load_score {
        say!("{}", s.line());
    }
    Ok(())
}

/// One line per stretch out of reach (the first [`SHOWN_SEGMENTS`], then how many more).
fn unreachable_lines(segments: &[UnreachableSegment]) -> Vec<String> {
    let mut lines: Vec<String> = segments
        .iter()
        .take(SHOWN_SEGMENTS)
        .map(|s| {
            format!(
                "out of reach    {:.2}-{:.2} s at {:.1} g: ({:.2}, {:.2}) mm tracked at ({:.2}, {:.2}) mm, {:.2} mm short{}",
                s.start_s,
                s.end_s,
                s.load_kg * 1e3,
                s.reference_m[0] * 1e3,
                s.reference_m[1] * 1e3,
                s.tracked_m[0] * 1e3,
                s.tracked_m[1] * 1e3,
                s.shortfall_m * 1e3,
                if s.tension_limited { " (tension limit)" } else { "" }
            )
        })
        .collect();
    if segments.len() > SHOWN_SEGMENTS {
        lines.push(format!(
            "out of reach    and {} more stretches",
            segments.len() - SHOWN_SEGMENTS
        ));
    }
    lines
}

/// Stretches out of reach the table lists one by one.
const SHOWN_SEGMENTS: usize = 5;

/// The readable table: one row for the trajectory, one per letter.
fn table(r: &TrackReport) -> String {
    let pct = |v: Option<f64>| v.map_or_else(|| "-".to_string(), |v| format!("{v:.2}"));
    let mut out = format!(
        "{:<10} {:>9} {:>10} {:>13} {:>14}\n",
        "part", "max true", "mean true", "max estimated", "mean estimated"
    );
    out.push_str(&format!(
        "{:<10} {:>9} {:>10} {:>13} {:>14}\n",
        "", "(% L)", "(% L)", "(% L)", "(% L)"
    ));
    let mut row = |name: &str, tracked: Option<ErrorStats>, est: ErrorStats| {
        out.push_str(&format!(
            "{:<10} {:>9} {:>10} {:>13} {:>14}\n",
            name,
            pct(tracked.map(|s| s.max_pct)),
            pct(tracked.map(|s| s.mean_pct)),
            pct(Some(est.max_pct)),
            pct(Some(est.mean_pct)),
        ));
    };
    row(&r.trajectory, r.tracked, r.estimated);
    for l in &r.labels {
        row(&format!("  {}", l.label), l.tracked, l.estimated);
    }
    out.push_str(&format!(
        "{} points, {} cycles, {:.1} s of plant time, {}\n",
        r.points,
        r.cycles,
        r.plant_time_s,
        smarod_controller::track::status_str(r.status)
    ));
    out
}
