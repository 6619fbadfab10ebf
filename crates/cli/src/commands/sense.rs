//! `smarod sense`: shape sensing alone, no control. The tensions come from the robot
//! (`--port`), the simulated plant driven by scripted duties (default), or a run log
//! (`--replay run.mcap`, re-estimated with `--robot` into a new log); the estimator is
//! `smarod_controller::sense`. Prints a live line (tip, bend, 1σ) and logs MCAP.

use super::common::fault_exit;
use super::common::say;
use smarod_controller::fault::{MonitorConfig, PassiveCooling, Supervised};
use std::io::Write;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};

use super::common::{ModelArgs, mm, print_json};
use super::plant_step::{PlantArgs, plant_error};
use crate::args::parse_list;
use crate::error::{CliError, CliResult};
use serde_json::json;
use smarod_controller::Hardware;
use smarod_controller::StatusFlags;
use smarod_controller::log::{CycleRecord, LogOptions, RunLog, RunStatus, TipSigma, read_log};
use smarod_controller::sense::{SenseConfig, Sensor, ShapeEstimate};

/// Highest reading rate, Hz: the load cells convert at 80 Hz, so a faster rate repeats
/// readings; the limit keeps a mistyped rate from running for hours.
pub const MAX_RATE_HZ: f64 = 1000.0;

/// Longest scripted run, s: the runs' one-hour bound (`smarod_jobs::limits`).
pub const MAX_DURATION_S: f64 = smarod_jobs::limits::MAX_PLANT_TIME_S;

/// Estimate the robot's shape from the three tensions, without control.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The identified robot (`--robot`), load and gravity the estimator uses.
    #[command(flatten)]
    pub model: ModelArgs,
    /// Re-estimate the shape from the measured tensions of this run log (MCAP).
    #[arg(long, value_name = "FILE", conflicts_with = "port")]
    pub replay: Option<PathBuf>,
    /// Read the robot at this serial port instead of the simulator.
    #[arg(long, value_parser = crate::args::parse_port, value_name = "PATH")]
    pub port: Option<String>,
    /// Constant duties of springs 1, 2, 3 in [0, 1] (simulator or robot). Default: a script
    /// that heats each spring in turn, one turn every --period-s.
    #[arg(long, value_parser = parse_list::<3>, allow_hyphen_values = true)]
    pub duties: Option<[f64; 3]>,
    /// Duration of the scripted run, s.
    #[arg(long, default_value_t = 30.0, allow_hyphen_values = true)]
    pub duration_s: f64,
    /// One turn of the duty script, s.
    #[arg(long, default_value_t = 20.0, allow_hyphen_values = true)]
    pub period_s: f64,
    /// Reading rate, Hz.
    #[arg(long, default_value_t = 50.0, allow_hyphen_values = true)]
    pub rate_hz: f64,
    /// Load-cell noise, N rms, if known (e.g. from the robot file); default: estimated from
    /// the first readings.
    #[arg(long, allow_hyphen_values = true)]
    pub noise_n: Option<f64>,
    /// Tendon slide over which a tendon's friction turns around, µm.
    #[arg(long, allow_hyphen_values = true)]
    pub slip_length_um: Option<f64>,
    /// The model's tip residual per axis (1σ), mm, e.g. from the calibration.
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    pub model_sigma_mm: f64,
    /// Run log to write (MCAP). Default: sense.mcap in the current folder.
    #[arg(long, value_name = "FILE")]
    pub out: Option<PathBuf>,
    /// Do not write a log.
    #[arg(long, conflicts_with = "out")]
    pub no_log: bool,
    /// A shakedown of this robot (`smarod shakedown --write FILE`): the fault monitor then
    /// also judges each spring's cooling against its own measured cooling with the heater off,
    /// which catches an open heater while the script lowers that spring's duty.
    #[arg(long, value_name = "FILE", conflicts_with = "replay")]
    pub shakedown: Option<PathBuf>,
    #[command(flatten)]
    pub plant: PlantArgs,
    #[command(flatten)]
    pub live: super::live::LiveArgs,
    /// Print one JSON object instead of a table.
    #[arg(long)]
    pub json: bool,
}

/// One reading to estimate from.
struct Reading {
    time_s: f64,
    tensions_n: [f64; 3],
    duties: [f64; 3],
    status: StatusFlags,
    true_tip_m: Option<[f64; 3]>,
    logged_estimate_m: Option<[f64; 3]>,
}

/// Runs `smarod sense`.
pub fn run(args: Args) -> CliResult {
    if let (Some(out), false) = (&args.out, args.no_log) {
        crate::args::check_output("--out", out)?;
    }
    let cooling = match &args.shakedown {
        Some(path) => Some(passive_cooling(path)?),
        None => None,
    };
    let robot = args.model.robot()?;
    let gravity = args.model.gravity()?;
    let load_kg = args.model.load_kg()?;
    let positive = |name: &str, v: f64| {
        if v.is_finite() && v > 0.0 {
            Ok(())
        } else {
            Err(CliError::BadInput(format!(
                "{name} {v} is out of range: must be > 0"
            )))
        }
    };
    positive("--rate-hz", args.rate_hz)?;
    positive("--duration-s", args.duration_s)?;
    positive("--period-s", args.period_s)?;
    for (name, value, max, unit) in [
        ("--rate-hz", args.rate_hz, MAX_RATE_HZ, "Hz"),
        ("--duration-s", args.duration_s, MAX_DURATION_S, "s"),
    ] {
        if value > max {
            return Err(CliError::BadInput(format!(
                "{name} {value} is out of range: must be at most {max} {unit}"
            )));
        }
    }
    if let Some(d) = args.duties
        && let Some(bad) = d.iter().find(|v| !(0.0..=1.0).contains(*v))
    {
        return Err(CliError::BadInput(format!(
            "--duties {bad} is out of range: must be within 0..=1"
        )));
    }
    let mut config = SenseConfig {
        rate_hz: args.rate_hz,
        noise_n: args.noise_n,
        model_sigma_m: args.model_sigma_mm * 1e-3,
        load_kg,
        gravity: gravity.unit(),
        ..SenseConfig::default()
    };
    if let Some(um) = args.slip_length_um {
        config.slip_length_m = um * 1e-6;
    }
    let sensor = Sensor::new(&robot, config).map_err(|e| CliError::BadInput(e.to_string()))?;

    let stop = super::stop_on_ctrl_c();
    let out = if args.no_log {
        None
    } else {
        Some(
            args.out
                .clone()
                .unwrap_or_else(|| PathBuf::from("sense.mcap")),
        )
    };
    let mut run_config = json!({
        "command": "sense",
        "replay": args.replay.as_ref().map(|p| p.display().to_string()),
        "port": args.port,
        "robot": args.model.robot.as_ref().map(|p| p.display().to_string()),
        "duties": args.duties,
        "duration_s": args.duration_s,
        "period_s": args.period_s,
        "seed": args.plant.seed,
        "plant_config": args.plant.plant_config.as_ref().map(|p| p.display().to_string()),
        "sense": config,
    });
    if let Some(path) = &args.shakedown {
        run_config["shakedown"] = path.display().to_string().into();
    }
    let mut log = match &out {
        Some(path) => Some(
            RunLog::create(path, &run_config, LogOptions::default())
                .map_err(|e| CliError::Runtime(format!("--out {}: {e}", path.display())))?,
        ),
        None => None,
    };
    let live = super::live::start(&args.live, !args.json)?;
    let mut session = Session::new(sensor, &args, live);

    // A fault that ended the run: its exit, and the faults for the log.
    let mut fault: Option<(CliError, Vec<smarod_controller::fault::Fault>)> = None;
    // What the monitor reported and counted (a robot or the simulator; not a replay).
    let mut watched = None;
    let outcome = if let Some(path) = &args.replay {
        replay(path, &mut session, log.as_mut(), &stop)
    } else if let Some(port) = &args.port {
        let mut hw = smarod_hal_arduino::ArduinoRobot::open(
            port,
            smarod_hal_arduino::ArduinoConfig::default(),
        )
        .map_err(|e| CliError::Runtime(format!("--port {port}: {e}")))?;
        let mut sup = supervise_with(Supervised::new(&mut hw, MonitorConfig::default()), &cooling);
        let r = drive(&mut sup, &args, &mut session, log.as_mut(), &stop, false);
        fault = fault_exit(&sup, args.json, &[]).map(|e| (e, sup.faults().to_vec()));
        watched = Some((sup.faults().to_vec(), sup.counters()));
        r
    } else {
        let mut plant = args.plant.plant()?;
        plant.set_load_kg(load_kg).map_err(plant_error)?;
        let injected = plant.config().faults.clone();
        let mut sup = supervise_with(
            Supervised::new(&mut plant, MonitorConfig::default()),
            &cooling,
        );
        let r = drive(&mut sup, &args, &mut session, log.as_mut(), &stop, true);
        watched = Some((sup.faults().to_vec(), sup.counters()));
        fault = fault_exit(&sup, args.json, &injected).map(|e| {
            let mut f = sup.faults().to_vec();
            smarod_jobs::onsets(&mut f, &injected);
            (e, f)
        });
        r
    };
    if session.printed_line {
        eprintln!();
    }
    let mut summary = session.summary(&args);
    // As every run's JSON (docs/faults.md): the faults reported (none when the run completed:
    // a fault stops it) and the flags counted; a replay watches nothing.
    if let Some((faults, counters)) = watched {
        summary["faults"] = json!(faults);
        summary["fault_counters"] = json!(counters);
    }
    if let Some(mut log) = log {
        let status = match &outcome {
            _ if fault.is_some() => RunStatus::Fault,
            Ok(()) if stop.load(Ordering::SeqCst) => RunStatus::Stopped,
            Ok(()) => RunStatus::Completed,
            Err(_) => RunStatus::Error,
        };
        for f in fault.iter().flat_map(|(_, f)| f) {
            log.write_fault(f)
                .map_err(|e| CliError::Runtime(e.to_string()))?;
        }
        log.finish(status, &summary)
            .map_err(|e| CliError::Runtime(e.to_string()))?;
    }
    if let Some((e, _)) = fault {
        return Err(e);
    }
    outcome?;
    if args.json {
        print_json(&summary)?;
    } else {
        print_table(&summary)?;
    }
    // Ctrl-C: the summary of what ran, then "stopped" and exit 130, as every command.
    if stop.load(Ordering::SeqCst) {
        return Err(CliError::Stopped);
    }
    Ok(())
}

/// Each spring's passive cooling from the shakedown file at `path` (`--shakedown`).
fn passive_cooling(path: &std::path::Path) -> CliResult<[PassiveCooling; 3]> {
    let s = super::shakedown::read("--shakedown", path)?;
    let one = |i: usize| {
        s.springs[i]
            .passive_cooling(i + 1, s.config.heat_duty)
            .map_err(|e| CliError::BadInput(format!("--shakedown {}: {e}", path.display())))
    };
    Ok([one(0)?, one(1)?, one(2)?])
}

/// `sup` with the passive-cooling test on when a shakedown was given.
fn supervise_with<H: Hardware>(
    sup: Supervised<H>,
    cooling: &Option<[PassiveCooling; 3]>,
) -> Supervised<H> {
    match cooling {
        Some(c) => sup.with_passive_cooling(c.clone()),
        None => sup,
    }
}

/// The estimator with its scores while a run goes.
struct Session {
    sensor: Sensor,
    live: Option<super::live::Live>,
    quiet: bool,
    printed_line: bool,
    cycles: u64,
    fk_failures: u64,
    last_print_s: f64,
    max_log_diff_m: Option<f64>,
    last: Option<ShapeEstimate>,
}

impl Session {
    fn new(sensor: Sensor, args: &Args, live: Option<super::live::Live>) -> Self {
        Self {
            sensor,
            live,
            quiet: args.json,
            printed_line: false,
            cycles: 0,
            fk_failures: 0,
            last_print_s: f64::NEG_INFINITY,
            max_log_diff_m: None,
            last: None,
        }
    }

    fn step(&mut self, r: &Reading, log: Option<&mut RunLog>) -> CliResult {
        match self.sensor.update(r.time_s, r.tensions_n) {
            Ok(e) => self.last = Some(e),
            Err(smarod_controller::sense::SenseError::Fk { .. }) => self.fk_failures += 1,
            Err(e) => return Err(CliError::Runtime(e.to_string())),
        }
        self.cycles += 1;
        let Some(e) = &self.last else { return Ok(()) };
        if let Some(p) = r.true_tip_m {
            self.sensor.score(p);
            // After the score: the check acts on the next estimates only.
            self.sensor.check_bound(p);
        }
        if let Some(logged) = r.logged_estimate_m {
            let d = dist3(logged, e.tip_m);
            self.max_log_diff_m = Some(self.max_log_diff_m.map_or(d, |m| m.max(d)));
        }
        let record = CycleRecord {
            time_s: r.time_s,
            desired_n: r.tensions_n,
            measured_n: r.tensions_n,
            status: r.status,
            duties: r.duties,
            fan_duty: None,
            // No reference without control: the estimate stands in for it.
            reference_tip_m: e.tip_m,
            reference_label: None,
            lead_in: false,
            estimated_tip_m: e.tip_m,
            true_tip_m: r.true_tip_m,
            load_kg: self.sensor.config().load_kg,
            load_sigma_kg: None,
            true_load_kg: None,
            backbone_m: &e.backbone_m,
            sigma: Some(TipSigma {
                sigma_m: e.tip_sigma_m,
                bound_scale: e.bound_scale,
            }),
        };
        if let Some(log) = log {
            log.write_cycle(&record)
                .map_err(|err| CliError::Runtime(err.to_string()))?;
        }
        if let Some(live) = self.live.as_mut() {
            live.publish(&record);
        }
        if !self.quiet && r.time_s - self.last_print_s >= 0.5 {
            self.last_print_s = r.time_s;
            let tip = mm(e.tip_m);
            eprint!(
                "\rt {:7.2} s  tip ({:7.2}, {:7.2}, {:7.2}) mm  bend {:5.1} deg  1σ {:5.2} mm ",
                r.time_s,
                tip[0],
                tip[1],
                tip[2],
                e.bend_angle_rad.to_degrees(),
                e.tip_sigma_m * 1e3
            );
            let _ = std::io::stderr().flush();
            self.printed_line = true;
        }
        Ok(())
    }

    fn summary(&self, args: &Args) -> serde_json::Value {
        let stats = self.sensor.stats();
        let last = self.last.as_ref();
        json!({
            "source": if args.replay.is_some() { "replay" } else if args.port.is_some() { "robot" } else { "simulator" },
            "cycles": self.cycles,
            "fk_failures": self.fk_failures,
            "tip_mm": last.map(|e| mm(e.tip_m)),
            "bend_deg": last.map(|e| e.bend_angle_rad.to_degrees()),
            "sigma_mm": last.map(|e| e.tip_sigma_m * 1e3),
            "noise_n": last.map(|e| e.noise_n),
            "friction_state": last.map(|e| e.friction_state),
            "bound_scale": last.map(|e| e.bound_scale),
            "coverage_2sigma": stats.map(|s| s.coverage_2sigma),
            "coverage_2sigma_unchecked": stats.map(|s| s.coverage_2sigma_unchecked),
            "max_error_mm": stats.map(|s| s.max_error_m * 1e3),
            "mean_error_mm": stats.map(|s| s.mean_error_m * 1e3),
            "mean_sigma_mm": stats.map(|s| s.mean_sigma_m * 1e3),
            "max_diff_from_log_mm": self.max_log_diff_m.map(|d| d * 1e3),
            "log": if args.no_log { None } else { Some(args.out.clone().unwrap_or_else(|| PathBuf::from("sense.mcap")).display().to_string()) },
        })
    }
}

fn print_table(s: &serde_json::Value) -> CliResult {
    let num = |k: &str| s[k].as_f64().map_or("-".to_string(), |v| format!("{v:.3}"));
    say!(
        "source              {}",
        s["source"].as_str().unwrap_or("-")
    );
    say!("cycles              {}", s["cycles"]);
    if let Some(tip) = s["tip_mm"].as_array() {
        let v: Vec<String> = tip
            .iter()
            .map(|x| format!("{:.2}", x.as_f64().unwrap_or(f64::NAN)))
            .collect();
        say!("tip (mm)            ({})", v.join(", "));
    }
    say!("bend (deg)          {}", num("bend_deg"));
    say!("1 sigma (mm)        {}", num("sigma_mm"));
    say!("bound scale         {}", num("bound_scale"));
    say!("2 sigma coverage    {}", num("coverage_2sigma"));
    say!("  unchecked bound   {}", num("coverage_2sigma_unchecked"));
    say!("max error (mm)      {}", num("max_error_mm"));
    say!("mean error (mm)     {}", num("mean_error_mm"));
    say!("diff from log (mm)  {}", num("max_diff_from_log_mm"));
    if let Some(p) = s["log"].as_str() {
        say!("log: {p}");
    }
    Ok(())
}

/// Drives the hardware with the duty script and estimates every cycle.
fn drive<H: Hardware>(
    hw: &mut H,
    args: &Args,
    session: &mut Session,
    mut log: Option<&mut RunLog>,
    stop: &AtomicBool,
    pace: bool,
) -> CliResult {
    let dt = 1.0 / args.rate_hz;
    let cycles = (args.duration_s * args.rate_hz).floor() as u64 + 1;
    let t0 = hw.now_s();
    let wall0 = std::time::Instant::now();
    let speed = args.live.speed;
    let result = (|| {
        for k in 0..cycles {
            if stop.load(Ordering::SeqCst) {
                break;
            }
            let t = k as f64 * dt;
            if pace && session.live.is_some() {
                super::live::pace(wall0, t, speed);
            }
            hw.wait_until(t0 + t)
                .map_err(|e| CliError::Runtime(format!("hardware at {t:.2} s: {e}")))?;
            let m = hw
                .read()
                .map_err(|e| CliError::Runtime(format!("hardware at {t:.2} s: {e}")))?;
            let duties = args.duties.unwrap_or_else(|| script(t, args.period_s));
            hw.set_duties(duties)
                .map_err(|e| CliError::Runtime(format!("hardware at {t:.2} s: {e}")))?;
            session.step(
                &Reading {
                    time_s: t,
                    tensions_n: m.tensions_n,
                    duties,
                    status: m.status,
                    true_tip_m: m.tracked_tip_m,
                    logged_estimate_m: None,
                },
                log.as_deref_mut(),
            )?;
        }
        Ok(())
    })();
    let off = hw.outputs_off();
    result?;
    off.map_err(|e| CliError::Runtime(format!("turning the outputs off: {e}")))
}

/// Each spring heated in turn: duty 0.25 … 0.55 on a raised sine, a third of a turn apart.
fn script(t: f64, period_s: f64) -> [f64; 3] {
    let w = 2.0 * std::f64::consts::PI * t / period_s;
    [0.0, 1.0, 2.0].map(|i: f64| {
        let phase = w - i * 2.0 * std::f64::consts::PI / 3.0;
        0.25 + 0.3 * (0.5 + 0.5 * phase.sin())
    })
}

/// Re-estimates from a log's measured tensions.
fn replay(
    path: &std::path::Path,
    session: &mut Session,
    mut log: Option<&mut RunLog>,
    stop: &AtomicBool,
) -> CliResult {
    let data = read_log(path)
        .map_err(|e| CliError::BadInput(format!("--replay {}: {e}", path.display())))?;
    super::common::warn_if_cut(path, &data);
    if data.measured.is_empty() {
        return Err(CliError::BadInput(format!(
            "--replay {}: the log has no measured tensions",
            path.display()
        )));
    }
    let by_time = |msgs: &[smarod_controller::log::TipMsg]| {
        msgs.iter()
            .map(|m| (m.time_s.to_bits(), m.position_m))
            .collect::<std::collections::HashMap<_, _>>()
    };
    let truth = by_time(&data.true_tip);
    let estimated = by_time(&data.estimated);
    let duties: std::collections::HashMap<u64, [f64; 3]> = data
        .duties
        .iter()
        .map(|d| (d.time_s.to_bits(), d.duty))
        .collect();
    for m in &data.measured {
        if stop.load(Ordering::SeqCst) {
            break;
        }
        let key = m.time_s.to_bits();
        session.step(
            &Reading {
                time_s: m.time_s,
                tensions_n: m.tension_n,
                duties: duties.get(&key).copied().unwrap_or([0.0; 3]),
                status: StatusFlags(m.status),
                true_tip_m: truth.get(&key).copied(),
                logged_estimate_m: estimated.get(&key).copied(),
            },
            log.as_deref_mut(),
        )?;
    }
    Ok(())
}

fn dist3(a: [f64; 3], b: [f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}
