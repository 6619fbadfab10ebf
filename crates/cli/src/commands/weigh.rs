//! `smarod weigh`: weigh what the robot carries, by differences against a scale calibration
//! with known masses. In simulation it puts `--load-g` grams on the plant's tip (hidden from
//! the estimator); with `--port` it runs the same routine on the robot and asks the operator to
//! place each mass.
//!
//! The routine is [`smarod_jobs::weigh_simulated`]; this file parses the flags and prints.

use super::common::{print_json, say};
use crate::args::{Numbers, parse_list, parse_numbers};
use crate::error::{CliError, CliResult};
use smarod_hal_arduino::message::FirmwareConfig;
use smarod_hal_arduino::{ArduinoConfig, ArduinoRobot};
use smarod_jobs::{
    Observation, PlantSpec, ScaleRecord, Verdict, WeighOptions, WeighOutcome, WeighPose,
};
use std::path::PathBuf;
use std::sync::OnceLock;

fn defaults() -> WeighOptions {
    WeighOptions::default()
}

/// A list default as clap's text (`0.5,0.1,0.1`), made once.
fn list(cell: &'static OnceLock<String>, v: fn(&WeighOptions) -> Vec<f64>) -> &'static str {
    cell.get_or_init(|| {
        v(&defaults())
            .iter()
            .map(f64::to_string)
            .collect::<Vec<_>>()
            .join(",")
    })
}

static SCALE: OnceLock<String> = OnceLock::new();

/// `--observation`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ObservationArg {
    /// The tracker when the measurements have a tracked tip, else the tensions (default).
    Auto,
    /// The tension changes only.
    Tensions,
    /// The tracked tip's motion.
    Tracker,
}

/// Weighing: the carried mass by differences (before and after the grasp, at one pose and
/// constant heating) against a scale calibration with known masses.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Simulation: grams put on the plant's tip (hidden from the estimator), 0–200; a list
    /// (`20,95,0`) weighs each in that order on one plant after one calibration.
    #[arg(long, value_parser = parse_numbers, default_value = "20", allow_hyphen_values = true)]
    pub load_g: Numbers,
    /// Simulated plant configuration (TOML); default: the built-in plant.
    #[arg(long, value_name = "FILE")]
    pub plant_config: Option<PathBuf>,
    /// Seed of the simulation's noise.
    #[arg(long, default_value_t = 0, value_parser = super::common::parse_seed, allow_hyphen_values = true)]
    pub seed: u64,
    /// Without --port: `sim` steps the simulated plant directly, `twin` runs the routine through
    /// the firmware in the emulator on it (the twin places the loads).
    #[arg(long, value_enum, default_value_t = super::twin::Backend::Sim, conflicts_with = "port")]
    pub backend: super::twin::Backend,
    /// With `--backend twin`: pull the twin's USB link when the emulator's clock reaches this,
    /// s (a fault test: the firmware's watchdog must switch every output off).
    #[arg(long, value_name = "S")]
    pub twin_hangup_at_s: Option<f64>,
    /// Serial port of the real robot (runs the routine there; the operator places the masses).
    #[arg(long, value_parser = crate::args::parse_port)]
    pub port: Option<String>,
    /// With `--backend twin`: the twin's operator needs S seconds of wall time per placement
    /// (0..=600); the host waits at the prompt meanwhile, as with the robot, and the load
    /// changes at its end. 0: the twin places the loads at once.
    #[arg(
        long,
        value_name = "S",
        default_value_t = 0.0,
        allow_hyphen_values = true
    )]
    pub operator_s: f64,
    /// Known masses of the scale calibration, grams.
    #[arg(long, value_parser = parse_numbers, default_value = list(&SCALE, |o| o.scale_g.clone()), allow_hyphen_values = true)]
    pub scale_g: Numbers,
    /// Passes of the scale calibration (alternately ascending and descending; the repeats
    /// measure the scatter the uncertainty reports).
    #[arg(long, default_value_t = defaults().scale_passes)]
    pub scale_passes: usize,
    /// The weighing pose's bend tension T1 − (T2 + T3)/2, N (0.5–10): spring 1's duty is found
    /// on the robot, in its room, so that it reads this (springs 2 and 3 at 0.1 duty).
    #[arg(long, value_name = "N", default_value_t = smarod_jobs::DEFAULT_BEND_N, allow_hyphen_values = true)]
    pub bend_n: f64,
    /// Constant duties of springs 1, 2, 3 for the weighing pose instead of the bend tension's
    /// search (the pose then depends on the room).
    #[arg(long, value_parser = parse_list::<3>, allow_hyphen_values = true, conflicts_with = "bend_n")]
    pub duties: Option<[f64; 3]>,
    /// Mass put on and taken off once before calibrating (SMA shakedown), grams; 0 skips it.
    #[arg(long, default_value_t = defaults().shakedown_g, allow_hyphen_values = true)]
    pub shakedown_g: f64,
    /// Wait at the weighing duties before the calibration, s (the hot spring's tension drifts
    /// for about an hour after the heating comes on).
    #[arg(long, default_value_t = defaults().warm_up_s, allow_hyphen_values = true)]
    pub warm_up_s: f64,
    /// Settling time after each load change, s.
    #[arg(long, default_value_t = defaults().settle_s, allow_hyphen_values = true)]
    pub settle_s: f64,
    /// Averaging window of each recording, s.
    #[arg(long, default_value_t = defaults().record_s, allow_hyphen_values = true)]
    pub record_s: f64,
    /// Evidence to use.
    #[arg(long, value_enum, default_value_t = ObservationArg::Auto)]
    pub observation: ObservationArg,
    /// Weigh from the tensions alone (what the Arduino robot reports); same as
    /// `--observation tensions`.
    #[arg(long, conflicts_with = "observation")]
    pub tensions_only: bool,
    /// Largest misfit of a response the scale explains (Mahalanobis distance per degree of
    /// freedom over the calibration's scatter).
    #[arg(long, default_value_t = defaults().max_misfit, allow_hyphen_values = true)]
    pub max_misfit: f64,
    /// Scale calibration file: when FILE exists, its calibration is reused (the calibration
    /// grasps are skipped; it must have been measured on the same plant and seed, or robot,
    /// with the same --scale-g, --scale-passes, --duties, --settle-s and --record-s); else
    /// the calibration is measured and saved there.
    #[arg(long, value_name = "FILE")]
    pub scale_file: Option<PathBuf>,
    /// Print one JSON object instead of a table.
    #[arg(long)]
    pub json: bool,
}

impl Args {
    /// The job's options these flags describe.
    fn options(&self) -> CliResult<WeighOptions> {
        let loads = &self.load_g.0;
        let Some((&first, more)) = loads.split_first() else {
            return Err(CliError::BadInput("--load-g: no value".into()));
        };
        Ok(WeighOptions {
            load_g: first,
            more_loads_g: more.to_vec(),
            scale_g: self.scale_g.0.clone(),
            scale_passes: self.scale_passes,
            pose: match self.duties {
                Some(d) => WeighPose::Duties(d),
                None => WeighPose::Bend(smarod_jobs::BendTarget {
                    bend_n: self.bend_n,
                    slack_duty: smarod_jobs::DEFAULT_SLACK_DUTY,
                }),
            },
            shakedown_g: self.shakedown_g,
            warm_up_s: self.warm_up_s,
            settle_s: self.settle_s,
            record_s: self.record_s,
            observation: if self.tensions_only {
                Observation::Tensions
            } else {
                match self.observation {
                    ObservationArg::Auto => Observation::Auto,
                    ObservationArg::Tensions => Observation::Tensions,
                    ObservationArg::Tracker => Observation::Tracker,
                }
            },
            max_misfit: self.max_misfit,
            scale: None,
        })
    }
}

/// Asks the operator at the robot to place or remove a mass.
pub(super) fn ask_operator(kg: f64) -> Result<(), String> {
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
}

/// The firmware's safety limits for a weighing: its defaults, except that the weighing's own
/// constant duties (`highest`: the fixed duties' highest, or the bend search's highest duty,
/// 0.8) do not count as heating towards the heat limit (20 s at 50 % or more by
/// default: a weighing holds its duties for hours, at the equilibrium they were chosen for;
/// anything hotter still counts). Measured through the twin: with the defaults, the weighing's
/// 50 % on spring 1 was cut after 20 s and the whole weighing ran on a cold spring.
pub(super) fn firmware_for(highest: f64) -> FirmwareConfig {
    let d = FirmwareConfig::default();
    // One percent above the highest weighing duty, in the firmware's parts per 10 000.
    let above = ((highest + 0.01) * 10_000.0).ceil().clamp(1.0, 10_000.0) as u16;
    FirmwareConfig {
        heat_threshold: d.heat_threshold.max(above),
        ..d
    }
}

/// The longest operator time of the twin, s.
const MAX_OPERATOR_S: f64 = 600.0;

/// Runs `smarod weigh`.
pub fn run(args: Args) -> CliResult {
    if let Some(path) = &args.scale_file {
        crate::args::check_output("--scale-file", path)?;
    }
    let mut options = args.options()?;
    let twin_backend = args.port.is_none() && args.backend == super::twin::Backend::Twin;
    if !(args.operator_s.is_finite() && (0.0..=MAX_OPERATOR_S).contains(&args.operator_s)) {
        return Err(CliError::BadInput(format!(
            "--operator-s {} is out of range: must be within 0..={MAX_OPERATOR_S} s",
            args.operator_s
        )));
    }
    if args.operator_s > 0.0 && !twin_backend {
        return Err(CliError::BadInput(format!(
            "--operator-s {} is for --backend twin (the twin's operator); on the robot the \
             operator presses Enter, the simulation places loads at once",
            args.operator_s
        )));
    }
    if !twin_backend {
        super::twin::no_hangup_without_twin(args.twin_hangup_at_s)?;
    }
    if twin_backend && args.load_g.0.len() > 1 {
        return Err(CliError::BadInput(format!(
            "--load-g {}: --backend twin weighs one load per run (got {}); run it once per load",
            args.load_g
                .0
                .iter()
                .map(f64::to_string)
                .collect::<Vec<_>>()
                .join(","),
            args.load_g.0.len()
        )));
    }
    let stop = super::stop_on_ctrl_c();
    let plant = || PlantSpec::load(args.plant_config.as_deref()).map_err(super::job_error);
    // What this weighing runs on, for a saved scale calibration.
    let measured_on = match (&args.port, args.backend) {
        (Some(port), _) => format!("robot {port}"),
        (None, super::twin::Backend::Twin) => {
            format!(
                "twin, {}",
                smarod_jobs::simulated_plant_name(&plant()?, args.seed)
            )
        }
        (None, super::twin::Backend::Sim) => {
            smarod_jobs::simulated_plant_name(&plant()?, args.seed)
        }
    };
    if let Some(path) = args.scale_file.as_deref().filter(|p| p.exists()) {
        let record = ScaleRecord::load(path).map_err(super::job_error)?;
        record
            .check(&measured_on, &options.scale_routine())
            .map_err(super::job_error)?;
        options.scale = Some(record);
    }
    let mut link = None;
    let (mut outcome, backend) = match &args.port {
        None if twin_backend => {
            let spec = plant()?;
            spec.refuse_load_profile("weigh")
                .map_err(super::job_error)?;
            let plant = spec.plant(args.seed).map_err(super::job_error)?;
            let twin = super::twin::start(plant, args.twin_hangup_at_s)?;
            let config = ArduinoConfig {
                firmware: Some(firmware_for(options.pose.highest_duty())),
                ..super::twin::host_config()
            };
            let mut hw = ArduinoRobot::open(&twin.pty(), config)
                .map_err(|e| CliError::Runtime(format!("twin: {e}")))?;
            let operator_s = args.operator_s;
            let o = smarod_jobs::weigh_on_hardware(
                &options,
                &mut hw,
                Some(stop),
                Some(options.load_g * 1e-3),
                |_, kg| {
                    twin.place_load_kg(kg, operator_s)
                        .map_err(|e| e.to_string())
                },
            );
            // What the link and the pins saw during the run (before the drop's outputs-off).
            let counters = hw.counters();
            let edges = twin.output_edges();
            drop(hw);
            let pins = super::twin::pins_json(&twin);
            twin.stop().map_err(super::twin::twin_error)?;
            let o = o.map_err(super::job_error_json_with(args.json, Some(pins)))?;
            let off_edges = edges.iter().filter(|e| !e.on).count();
            link = Some(serde_json::json!({
                "operator_s": operator_s,
                "watchdog_trips": counters.watchdog_trips,
                "keep_alive_heartbeats": counters.keep_alive_heartbeats,
                "outputs_off_during_run": off_edges,
                "output_edges": super::twin::edges_json(&edges),
            }));
            (o, "twin")
        }
        None => {
            let o = smarod_jobs::weigh_simulated(&options, &plant()?, args.seed, Some(stop))
                .map_err(super::job_error_json(args.json))?;
            (o, "simulation")
        }
        Some(port) => {
            let config = ArduinoConfig {
                firmware: Some(firmware_for(options.pose.highest_duty())),
                ..ArduinoConfig::default()
            };
            let mut hw = ArduinoRobot::open(port, config)
                .map_err(|e| CliError::Runtime(format!("--port {port}: {e}")))?;
            let o = smarod_jobs::weigh_on_hardware(&options, &mut hw, Some(stop), None, |_, kg| {
                ask_operator(kg)
            })
            .map_err(super::job_error_json(args.json))?;
            (o, "robot")
        }
    };
    outcome.scale_record.measured_on = measured_on;
    if let Some(path) = &args.scale_file {
        if !outcome.scale_reused {
            outcome.scale_record.save(path).map_err(super::job_error)?;
        }
    }
    report(&args, &outcome, backend, link.as_ref())
}

fn verdict_line(v: &Verdict, true_g: Option<f64>) -> String {
    match &v.estimate {
        Some(e) => {
            let g = e.estimated_load_kg * 1e3;
            let err = true_g.map_or(String::new(), |t| format!("  error {:+.2} g", g - t));
            format!(
                "{g:>8.2} g ± {:.2} g (1σ){err}  misfit {:.2}",
                e.uncertainty_kg * 1e3,
                e.misfit
            )
        }
        None => format!("none: {}", v.message.clone().unwrap_or_default()),
    }
}

fn report(
    args: &Args,
    o: &WeighOutcome,
    backend: &str,
    link: Option<&serde_json::Value>,
) -> CliResult {
    let file = args.scale_file.as_ref().map(|p| p.display().to_string());
    if args.json {
        let mut v = o.json(backend, Some(args.seed));
        if file.is_some() {
            v["scale"]["file"] = serde_json::json!(file);
        }
        if let Some(l) = link {
            v["twin"] = l.clone();
        }
        return print_json(&v);
    }
    let sim = backend == "simulation";
    let evidence = o.evidence.observation().name();
    say!("backend         {backend}");
    if let Some(l) = link {
        say!(
            "twin link       operator {} s per placement, {} watchdog trips, outputs went off {} times during the run, {} keep-alive heartbeats",
            l["operator_s"],
            l["watchdog_trips"],
            l["outputs_off_during_run"],
            l["keep_alive_heartbeats"]
        );
    }
    if let Some(p) = &o.pose_search {
        say!(
            "weighing pose   bend tension {:.3} N after {} steps",
            p.bend_n,
            p.steps.len()
        );
    }
    say!(
        "scale           {} g × {} passes at duties {:.3},{:.3},{:.3}",
        o.scale_g
            .iter()
            .map(|g| format!("{g}"))
            .collect::<Vec<_>>()
            .join(", "),
        o.scale_passes,
        o.duties[0],
        o.duties[1],
        o.duties[2]
    );
    match (&file, o.scale_reused) {
        (Some(f), true) => say!(
            "scale file      {f}: reused (measured on {})",
            o.scale_record.measured_on
        ),
        (Some(f), false) => say!(
            "scale file      {f}: saved (measured on {})",
            o.scale_record.measured_on
        ),
        (None, _) => {}
    }
    let rep = o.scale.repeatability();
    if o.scale.has_tip() {
        say!(
            "repeatability   tensions {:.4} {:.4} {:.4} N, tip {:.3} {:.3} {:.3} mm (1σ of a grasp)",
            rep[0],
            rep[1],
            rep[2],
            rep[3] * 1e3,
            rep[4] * 1e3,
            rep[5] * 1e3
        );
    } else {
        say!(
            "repeatability   tensions {:.4} {:.4} {:.4} N (1σ of a grasp)",
            rep[0],
            rep[1],
            rep[2]
        );
    }
    if let Some(t) = &o.tracker_selection {
        say!(
            "tracker fit     {} (leave-one-grasp-out rms: tip alone {:.2} g, with the tensions {:.2} g over {} grasps; held-out error / 1σ rms {:.2} and {:.2})",
            t.picked.name().replace('_', " "),
            t.tip_rms_kg * 1e3,
            t.joint_rms_kg * 1e3,
            t.grasps,
            t.tip_z_rms,
            t.joint_z_rms
        );
    }
    for w in &o.weighings {
        let true_g = Some(w.load_g).filter(|_| sim);
        if let Some(t) = true_g {
            say!("true load       {t:>8.2} g (hidden from the estimator)");
        }
        say!("{evidence:<15} {}", verdict_line(&w.verdict, true_g));
        if let Some(t) = &w.tensions_only {
            say!("tensions only   {}", verdict_line(t, true_g));
        }
    }
    Ok(())
}
