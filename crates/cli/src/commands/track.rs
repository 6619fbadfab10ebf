//! `smarod track`: the whole loop — trajectory → IK → tension controllers → duties, FK
//! shape sensing every cycle — on the simulated plant (default) or the robot (`--port`).

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use super::common::{ModelArgs, print_json};
use super::plant_step::{PlantArgs, plant_error};
use super::tension_track::ControllerArg;
use crate::error::{CliError, CliResult};
use serde_json::json;
use smarod_controller::Hardware;
use smarod_controller::log::{LogOptions, RunLog};
use smarod_controller::sense::{SenseConfig, Sensor};
use smarod_controller::tension::{Pid, PidConfig, RbfSmc, RbfSmcConfig, TensionController};
use smarod_controller::track::{
    Correction, CorrectionSource, Progress, TrackConfig, TrackError, TrackReport, Tracker,
};
use smarod_controller::trajectory::{Drawing, ProjectionOptions, Timing, project};
use smarod_estimation::calibrate::{Calibration, CalibrationConfig, calibrate};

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

/// `--calibrate`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum CalibrateArg {
    /// Calibrate when the hardware reports a tracked tip.
    Auto,
    /// Use the model as given.
    Off,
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
    #[arg(long)]
    pub adapt: bool,
    /// Tension controller per spring.
    #[arg(long, value_enum, default_value_t = ControllerArg::Rbf)]
    pub controller: ControllerArg,
    /// Largest tip speed along the drawing, mm/s (the heart then takes about 2.8 minutes).
    #[arg(long, default_value_t = Timing::default().max_speed_m_per_s * 1e3, allow_hyphen_values = true)]
    pub max_speed_mm_s: f64,
    /// Path length at the start over which the speed ramps up from a fifth of the maximum, mm.
    #[arg(long, default_value_t = Timing::default().ease_in_m * 1e3, allow_hyphen_values = true)]
    pub ease_in_mm: f64,
    /// Time the reference waits at each sharp corner, s, so the slow springs catch up.
    #[arg(long, default_value_t = Timing::default().corner_dwell_s, allow_hyphen_values = true)]
    pub corner_dwell_s: f64,
    /// Tension added to all three tendons, N: holds every spring above its cold rest tension
    /// so that the slack side can still let go by cooling.
    #[arg(long, default_value_t = TrackConfig::default().pretension_n, allow_hyphen_values = true)]
    pub pretension_n: f64,
    /// Outer position correction.
    #[arg(long, value_enum, default_value_t = CorrectionArg::Off)]
    pub correction: CorrectionArg,
    /// Calibrate the model (E, tip mass, friction) on a ring of poses before the run, when the
    /// hardware has a tip tracker (the simulator does): `auto` does it then, `off` never.
    #[arg(long, value_enum, default_value_t = CalibrateArg::Auto)]
    pub calibrate: CalibrateArg,
    /// Integral gain of the outer correction, 1/s.
    #[arg(long, default_value_t = 0.5, allow_hyphen_values = true)]
    pub correction_gain_per_s: f64,
    /// Run log (MCAP). Default: track-NAME.mcap in the current folder.
    #[arg(long, value_name = "FILE")]
    pub log: Option<PathBuf>,
    /// Do not write a run log.
    #[arg(long, conflicts_with = "log")]
    pub no_log: bool,
    /// Run on the robot at this serial port instead of the simulator.
    #[arg(long, value_name = "PATH")]
    pub port: Option<String>,
    /// Without --port: `sim` steps the simulated plant directly, `twin` runs the firmware in
    /// the emulator on it and the whole run goes through the --port path on the twin's pty.
    #[arg(long, value_enum, default_value_t = super::twin::Backend::Sim, conflicts_with = "port")]
    pub backend: super::twin::Backend,
    #[command(flatten)]
    pub plant: PlantArgs,
    #[command(flatten)]
    pub live: super::live::LiveArgs,
    /// Print one JSON object instead of a table.
    #[arg(long)]
    pub json: bool,
}

/// Runs `smarod track`.
pub fn run(args: Args) -> CliResult {
    let model = &args.model;
    let load_kg = model.load_kg()?;
    let max_g = smarod_cosserat::MAX_LOAD_KG * 1e3;
    let mut believed_kg = match args.assume_load_g {
        Some(g) if g.is_finite() && (0.0..=max_g).contains(&g) => g * 1e-3,
        Some(g) => {
            return Err(CliError::BadInput(format!(
                "--assume-load-g {g} is out of range: must be within 0..={max_g} g"
            )));
        }
        None => load_kg,
    };
    let robot = model.robot()?;
    let gravity = model.gravity()?;
    if !(args.max_speed_mm_s.is_finite() && args.max_speed_mm_s > 0.0) {
        return Err(CliError::BadInput(format!(
            "--max-speed-mm-s {} is out of range: must be > 0 mm/s",
            args.max_speed_mm_s
        )));
    }
    let mut weighed_plant = None;
    let mut weighing = serde_json::Value::Null;
    if args.adapt {
        if args.port.is_some() {
            return Err(CliError::BadInput(
                "--adapt runs in simulation only for now (use smarod weigh --port, then --load-g)"
                    .into(),
            ));
        }
        let mut plant = args.plant.plant()?;
        let (estimate, summary) =
            super::weigh::weigh_plant_default(&mut plant, &robot, gravity, load_kg)?;
        believed_kg = estimate;
        weighing = summary;
        weighed_plant = Some(plant);
    }
    let drawing = Drawing::from_name_or_file(&args.trajectory)
        .map_err(|e| CliError::BadInput(format!("--trajectory {}: {e}", args.trajectory)))?;
    if !(args.ease_in_mm.is_finite() && args.ease_in_mm >= 0.0) {
        return Err(CliError::BadInput(format!(
            "--ease-in-mm {} is out of range: must be >= 0 mm",
            args.ease_in_mm
        )));
    }
    if !(args.corner_dwell_s.is_finite() && args.corner_dwell_s >= 0.0) {
        return Err(CliError::BadInput(format!(
            "--corner-dwell-s {} is out of range: must be >= 0 s",
            args.corner_dwell_s
        )));
    }
    let timing = Timing {
        max_speed_m_per_s: args.max_speed_mm_s * 1e-3,
        corner_dwell_s: args.corner_dwell_s,
        ease_in_m: args.ease_in_mm * 1e-3,
        ..Timing::default()
    };
    let trajectory = drawing
        .timed(&timing)
        .map_err(|e| CliError::BadInput(format!("--trajectory {}: {e}", args.trajectory)))?;
    let projection = ProjectionOptions {
        load_kg: believed_kg,
        gravity,
        pretension_n: args.pretension_n,
    };
    // Refuse unreachable points before anything moves.
    project(&trajectory, &robot, &projection)
        .map_err(|e| CliError::BadInput(format!("--trajectory {}: {e}", args.trajectory)))?;

    let config = TrackConfig {
        load_kg: believed_kg,
        gravity: gravity.unit(),
        pretension_n: args.pretension_n,
        correction: match args.correction {
            CorrectionArg::Off => None,
            CorrectionArg::Estimated => Some(Correction {
                source: CorrectionSource::Estimated,
                gain_per_s: args.correction_gain_per_s,
                ..default_correction()
            }),
            CorrectionArg::Tracked => Some(Correction {
                source: CorrectionSource::Tracked,
                gain_per_s: args.correction_gain_per_s,
                ..default_correction()
            }),
        },
        ..TrackConfig::default()
    };

    let stop = Arc::new(AtomicBool::new(false));
    {
        let stop = stop.clone();
        // A second handler cannot be installed (tests run commands in one process only
        // through the binary), so a failure here only loses Ctrl-C, not the run.
        if let Err(e) = ctrlc::set_handler(move || stop.store(true, Ordering::SeqCst)) {
            eprintln!("warning: Ctrl-C will not stop the run cleanly: {e}");
        }
    }

    let log_path = if args.no_log {
        None
    } else {
        Some(
            args.log
                .clone()
                .unwrap_or_else(|| PathBuf::from(format!("track-{}.mcap", trajectory.name))),
        )
    };
    let run_config = json!({
        "command": "track",
        "trajectory": args.trajectory,
        "points": trajectory.drawing_points(),
        "load_g": args.model.load_g,
        "believed_load_g": believed_kg * 1e3,
        "adapt": args.adapt,
        "weighing": weighing,
        "mu": args.model.mu,
        "controller": format!("{:?}", args.controller).to_lowercase(),
        "max_speed_mm_s": args.max_speed_mm_s,
        "ease_in_mm": args.ease_in_mm,
        "corner_dwell_s": args.corner_dwell_s,
        "correction": format!("{:?}", args.correction).to_lowercase(),
        "seed": args.plant.seed,
        "plant_config": args.plant.plant_config.as_ref().map(|p| p.display().to_string()),
        "port": args.port,
        "track": config,
    });

    let twin = match (args.backend, &args.port) {
        (super::twin::Backend::Twin, None) => {
            let mut plant = args.plant.plant()?;
            plant.set_load_kg(load_kg).map_err(plant_error)?;
            Some(super::twin::start(plant)?)
        }
        _ => None,
    };
    let port = twin.as_ref().map(|t| t.pty()).or_else(|| args.port.clone());
    let (report, calibration) = match &port {
        Some(port) => {
            let mut robot_hw = smarod_hal_arduino::ArduinoRobot::open(
                port,
                smarod_hal_arduino::ArduinoConfig::default(),
            )
            .map_err(|e| CliError::Runtime(format!("--port {port}: {e}")))?;
            run_loop(
                &args,
                &robot,
                &trajectory,
                &projection,
                config,
                &mut robot_hw,
                log_path,
                &run_config,
                stop,
            )?
        }
        None => {
            let mut plant = match weighed_plant {
                Some(p) => p,
                None => args.plant.plant()?,
            };
            plant.set_load_kg(load_kg).map_err(plant_error)?;
            run_loop(
                &args,
                &robot,
                &trajectory,
                &projection,
                config,
                &mut plant,
                log_path,
                &run_config,
                stop,
            )?
        }
    };

    if let Some(t) = twin {
        t.stop().map_err(super::twin::twin_error)?;
    }
    if args.json {
        let mut summary = report.summary_json();
        if let Some(obj) = summary.as_object_mut() {
            obj.insert("calibration".into(), calibration_json(calibration.as_ref()));
            obj.insert("true_load_g".into(), json!(args.model.load_g));
            obj.insert("believed_load_g".into(), json!(believed_kg * 1e3));
            obj.insert("weighing".into(), run_config["weighing"].clone());
        }
        return print_json(&summary);
    }
    if args.adapt || args.assume_load_g.is_some() {
        println!(
            "load            true {:.1} g, controller believes {:.2} g",
            args.model.load_g,
            believed_kg * 1e3
        );
    }
    if let Some(c) = &calibration {
        println!(
            "calibrated on {} poses in {:.0} s: E {:.2} GPa, tip mass {:.2} g, mu {:.3}; tip residual {:.2} -> {:.2} mm rms",
            c.samples.len(),
            c.duration_s,
            c.youngs_modulus_pa * 1e-9,
            c.tip_mass_offset_kg * 1e3,
            c.friction_mu,
            c.rms_before_m * 1e3,
            c.rms_after_m * 1e3
        );
    }
    print!("{}", report.table());
    if let Some(p) = &report.log {
        println!("log: {}", p.display());
    }
    Ok(())
}

fn calibration_json(c: Option<&Calibration>) -> serde_json::Value {
    match c {
        None => serde_json::Value::Null,
        Some(c) => json!({
            "youngs_modulus_pa": c.youngs_modulus_pa,
            "tip_mass_offset_g": c.tip_mass_offset_kg * 1e3,
            "friction_mu": c.friction_mu,
            "rms_before_mm": c.rms_before_m * 1e3,
            "rms_after_mm": c.rms_after_m * 1e3,
            "samples": c.samples.len(),
            "duration_s": c.duration_s,
        }),
    }
}

fn default_correction() -> Correction {
    Correction {
        source: CorrectionSource::Estimated,
        gain_per_s: 0.5,
        max_m: 10e-3,
    }
}

fn controllers(arg: ControllerArg) -> CliResult<[Box<dyn TensionController>; 3]> {
    let one = || -> CliResult<Box<dyn TensionController>> {
        Ok(match arg {
            ControllerArg::Rbf => Box::new(
                RbfSmc::new(RbfSmcConfig::default())
                    .map_err(|e| CliError::Runtime(e.to_string()))?,
            ),
            ControllerArg::Pid => Box::new(
                Pid::new(PidConfig::default()).map_err(|e| CliError::Runtime(e.to_string()))?,
            ),
        })
    };
    Ok([one()?, one()?, one()?])
}

#[allow(clippy::too_many_arguments)]
fn run_loop<H: Hardware>(
    args: &Args,
    robot: &smarod_cosserat::Robot,
    trajectory: &smarod_controller::trajectory::Trajectory,
    projection: &ProjectionOptions,
    mut config: TrackConfig,
    hardware: &mut H,
    log_path: Option<PathBuf>,
    run_config: &serde_json::Value,
    stop: Arc<AtomicBool>,
) -> CliResult<(TrackReport, Option<Calibration>)> {
    let mut ctl = controllers(args.controller)?;
    let runtime = |e: TrackError| CliError::Runtime(e.to_string());
    let mut robot = *robot;
    let mut calibration = None;
    if args.calibrate == CalibrateArg::Auto {
        let first = hardware
            .read()
            .map_err(|e| CliError::Runtime(format!("reading the hardware: {e}")))?;
        if first.tracked_tip_m.is_some() {
            let (fitted, c) = calibrate(
                hardware,
                &mut ctl,
                &robot,
                projection.load_kg,
                projection.gravity,
                &CalibrationConfig {
                    pretension_n: args.pretension_n,
                    ..CalibrationConfig::default()
                },
            )
            .map_err(runtime)?;
            robot = fitted;
            calibration = Some(c);
            // The last pose leaves springs hot: give them time to cool to the first point.
            config.lead_in_s = config.lead_in_s.max(30.0);
        }
    }
    let projected = project(trajectory, &robot, projection)
        .map_err(|e| CliError::BadInput(format!("--trajectory {}: {e}", args.trajectory)))?;
    // The estimator of the identified robot, its tip residual as the model's uncertainty.
    let mut sense = SenseConfig::for_track(&config);
    if let Some(c) = &calibration {
        sense.model_sigma_m = c.rms_after_m / 3f64.sqrt();
    }
    let sensor = Sensor::new(&robot, sense).map_err(|e| CliError::BadInput(e.to_string()))?;
    let mut tracker = Tracker::new(&robot, &projected, config)
        .map_err(|e| CliError::BadInput(e.to_string()))?
        .with_stop(stop)
        .with_sensor(sensor);
    if let Some(mut live) = super::live::start(&args.live, !args.json)? {
        let (wall0, speed, pace) = (
            std::time::Instant::now(),
            args.live.speed,
            args.port.is_none(),
        );
        tracker = tracker.with_observer(move |r| {
            if pace {
                super::live::pace(wall0, r.time_s, speed);
            }
            live.publish(r, None);
        });
    }
    if let Some(path) = &log_path {
        let log = RunLog::create(path, run_config, LogOptions::default())
            .map_err(|e| CliError::Runtime(format!("--log {}: {e}", path.display())))?;
        tracker = tracker.with_log(log);
    }
    let bar = (!args.json).then(|| {
        let bar = indicatif::ProgressBar::new(tracker.cycles());
        bar.set_style(
            indicatif::ProgressStyle::with_template(
                "{bar:40} {percent:>3}%  plant {msg}  (wall {elapsed})",
            )
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        bar
    });
    if let Some(bar) = bar.clone() {
        tracker = tracker.with_progress(move |p: &Progress| {
            if p.cycle % 25 == 0 || p.cycle == p.cycles {
                bar.set_position(p.cycle);
                bar.set_message(format!(
                    "{:.0}/{:.0} s  error {:.2} % (max {:.2} %)",
                    p.plant_time_s, p.duration_s, p.error_pct, p.max_error_pct
                ));
            }
        });
    }
    let out = tracker.run(hardware, &mut ctl);
    if let Some(bar) = bar {
        bar.finish_and_clear();
    }
    let report = out.map_err(|e| match e {
        TrackError::BadConfig { .. } => CliError::BadInput(e.to_string()),
        other => CliError::Runtime(other.to_string()),
    })?;
    Ok((report, calibration))
}
