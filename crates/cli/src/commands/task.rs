//! `smarod task pick-and-track`: the paper's workflow as one task (Figures 10 and 11A).

use std::path::PathBuf;

use smarod_jobs::{LogChoice, PlantSpec, TrackHooks, TrackOptions};

use super::common::{load_robot_file, print_json, say};
use super::plant_step::PlantArgs;
use crate::error::{CliError, CliResult};

/// Tasks that chain identification, weighing and tracking.
#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(subcommand)]
    pub task: Task,
}

/// The tasks.
#[derive(Debug, clap::Subcommand)]
pub enum Task {
    /// Identify the robot once unloaded (or read --robot), grip an object the controller does
    /// not know with the suction pump, weigh it from the tensions alone, track a drawing
    /// carrying it, release it (simulated plant).
    PickAndTrack(PickArgs),
    /// The paper's Figure 11A on a scene file: identify, move to the object, grip and weigh it
    /// from the tensions, plan a clear path for the whole body with the weighed mass, carry it
    /// there and let go at the target (the scene's first robot, simulated plant).
    PickAndPlace(PlaceArgs),
    /// The paper's Figure 11B on a scene file: robot a (the first) picks and weighs the
    /// object and carries it to the point midway between the bases; robot b (the second)
    /// comes there and switches its pump on; the handover is confirmed from both robots'
    /// tensions before a's pump goes off; b places it at the target (two simulated plants on
    /// one clock).
    Handover(HandoverArgs),
}

/// `smarod task handover`.
#[derive(Debug, clap::Args)]
pub struct HandoverArgs {
    /// The scene (TOML; docs/tasks.md, docs/scenes/fig11b.toml).
    #[arg(long, value_name = "FILE")]
    pub scene: PathBuf,
    /// The plants' noise seeds: robot i gets SEED + i (default: each robot's
    /// `simulator.seed`, else its index).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Largest tip speed of the planned paths, mm/s.
    #[arg(long, default_value_t = 0.8, allow_hyphen_values = true)]
    pub max_speed_mm_s: f64,
    /// Both robots' fans on the springs' falling side: `auto` when the scene's plant has one.
    #[arg(long, value_enum, default_value_t = super::common::FanArg::Auto)]
    pub fan: super::common::FanArg,
    /// Print one JSON object instead of a table.
    #[arg(long)]
    pub json: bool,
}

/// `smarod task pick-and-place`.
#[derive(Debug, clap::Args)]
pub struct PlaceArgs {
    /// The scene (TOML; docs/tasks.md, docs/scenes/fig11a.toml).
    #[arg(long, value_name = "FILE")]
    pub scene: PathBuf,
    /// The plant's noise seed (default: the scene's `simulator.seed`, else 0).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Largest tip speed of the planned paths, mm/s.
    #[arg(long, default_value_t = 0.8, allow_hyphen_values = true)]
    pub max_speed_mm_s: f64,
    /// The robot's fan on the springs' falling side: `auto` when the scene's plant has one.
    #[arg(long, value_enum, default_value_t = super::common::FanArg::Auto)]
    pub fan: super::common::FanArg,
    /// Run log (MCAP) of the carry (the robot moving, the planned path as its reference).
    /// Default: none.
    #[arg(long, value_name = "FILE")]
    pub log: Option<PathBuf>,
    /// `sim`: the scene's simulated plant stepped directly; `twin`: the firmware in the
    /// emulator on that plant, through its pty as on the robot (real time; its tip tracker is
    /// the plant's, beside the firmware).
    #[arg(long, value_enum, default_value_t = super::twin::Backend::Sim)]
    pub backend: super::twin::Backend,
    /// The weighing's scale calibration (as `smarod weigh --scale-file`): reused when the
    /// file exists (measured on this robot by the same routine), else measured and saved
    /// there.
    #[arg(long, value_name = "FILE")]
    pub scale_file: Option<PathBuf>,
    /// Warm-up of the weighing at its constant duties before its first grasp, s (0–14400).
    #[arg(long, default_value_t = smarod_jobs::PickWeighing::default().warm_up_s, allow_hyphen_values = true)]
    pub weigh_warm_up_s: f64,
    /// Print one JSON object instead of a table.
    #[arg(long)]
    pub json: bool,
}

/// `smarod task pick-and-track`.
#[derive(Debug, clap::Args)]
pub struct PickArgs {
    /// Drawing to track with the object (as `smarod track --trajectory`).
    #[arg(long, default_value = "square")]
    pub trajectory: String,
    /// Mass the suction cup grips, g (on the simulated plant only; hidden from the controller),
    /// 0–200.
    #[arg(long, default_value_t = 20.0, allow_hyphen_values = true)]
    pub object_g: f64,
    /// The identified robot (TOML from `smarod identify --write`). Without it the task first
    /// identifies the robot unloaded on the simulator, with its tip tracker, and says so.
    #[arg(long, value_name = "FILE")]
    pub robot: Option<PathBuf>,
    /// Shakedown before the pick (`smarod shakedown`; the pretension is raised above a spring
    /// that cools back only above it): `auto` when the task does not identify the robot
    /// itself (that identification measures the springs' floors), `on` always, `off` never.
    #[arg(long, value_enum, default_value_t = super::track::ShakedownArg::Auto)]
    pub shakedown: super::track::ShakedownArg,
    /// The robot's fan on the springs' falling side: `auto` when it has one.
    #[arg(long, value_enum, default_value_t = super::common::FanArg::Auto)]
    pub fan: super::common::FanArg,
    /// Run log (MCAP) of the tracking. Default: track-NAME.mcap in the current folder.
    #[arg(long, value_name = "FILE")]
    pub log: Option<PathBuf>,
    /// Do not write a run log.
    #[arg(long, conflicts_with = "log")]
    pub no_log: bool,
    /// A load carried besides the object during the drawing and what the controller believes
    /// of it (as `smarod track`'s; the controller starts from its weighing).
    #[command(flatten)]
    pub load: super::track::LoadArgs,
    #[command(flatten)]
    pub plant: PlantArgs,
    /// Print one JSON object instead of a table.
    #[arg(long)]
    pub json: bool,
}

/// Runs `smarod task ...`.
pub fn run(args: Args) -> CliResult {
    match args.task {
        Task::PickAndTrack(a) => pick_and_track(a),
        Task::PickAndPlace(a) => pick_and_place(a),
        Task::Handover(a) => handover(a),
    }
}

/// The scene of `--scene` (a bad one is bad input naming the file) and the task's hooks (Ctrl-C
/// stops it).
fn scene_and_hooks(
    path: &std::path::Path,
) -> CliResult<(smarod_jobs::scene::Scene, TrackHooks<'static>)> {
    let scene = smarod_jobs::scene::Scene::load(path)
        .map_err(|e| CliError::BadInput(format!("--scene {}: {e}", path.display())))?;
    let hooks = TrackHooks {
        stop: Some(super::stop_on_ctrl_c()),
        ..TrackHooks::default()
    };
    Ok((scene, hooks))
}

fn handover(args: HandoverArgs) -> CliResult {
    let (scene, mut hooks) = scene_and_hooks(&args.scene)?;
    let options = smarod_jobs::HandoverOptions {
        seed: args.seed,
        max_speed_mm_s: args.max_speed_mm_s,
        fan: args.fan.choice(),
        ..smarod_jobs::HandoverOptions::default()
    };
    let outcome = smarod_jobs::handover_simulated(&scene, &options, &mut hooks)
        .map_err(scene_error(&args.scene, args.json))?;
    let v = outcome.json();
    if args.json {
        print_json(&v)?;
    } else {
        print_handover_table(&v)?;
    }
    if outcome.status == Some(smarod_controller::log::RunStatus::Stopped) {
        return Err(CliError::Stopped);
    }
    match outcome.failure_line() {
        Some(line) => Err(CliError::Runtime(line)),
        None => Ok(()),
    }
}

/// A task's error: a bad scene names the file (exit 2), the others as the jobs' errors.
fn scene_error(
    scene: &std::path::Path,
    json: bool,
) -> impl Fn(smarod_jobs::JobError) -> CliError + '_ {
    move |e| match e {
        smarod_jobs::JobError::BadInput(m) => {
            CliError::BadInput(format!("--scene {}: {m}", scene.display()))
        }
        other => super::job_error_json(json)(other),
    }
}

fn print_handover_table(v: &serde_json::Value) -> CliResult {
    let n = |k: &str| v[k].as_f64().unwrap_or(f64::NAN);
    say!(
        "scene           {} (seeds {})",
        v["scene"].as_str().unwrap_or("-"),
        v["seeds"]
    );
    say!(
        "object          {} of {:.1} g; handover at {} mm",
        v["object"].as_str().unwrap_or("-"),
        n("object_g"),
        v["handover_point_mm"]
    );
    if let Some(robots) = v["robots"].as_array() {
        for r in robots {
            let f = |k: &str| r[k].as_f64().unwrap_or(f64::NAN);
            let pick = r["pick_weighed_g"]
                .as_f64()
                .map_or_else(|| "-".to_string(), |g| format!("{g:.2} g"));
            say!(
                "robot {:<9} pick weighing {pick}, handover weighing {:.2} g; body min clearance {:.2} mm ({}), {} collision(s)",
                r["name"].as_str().unwrap_or("-"),
                f("handover_weighed_g"),
                f("min_clearance_mm"),
                r["min_clearance_obstacle"].as_str().unwrap_or("-"),
                r["collisions"]
            );
        }
    }
    say!(
        "handover        b's tip {:.2} mm from the ball (sealed: {}), confirmed from the tensions: {}; bodies {:.2} mm apart at least",
        n("seal_gap_mm"),
        v["sealed"],
        v["confirmed"],
        n("bodies_min_distance_mm")
    );
    say!(
        "placed          {:.2} mm from the target (tolerance {} mm)",
        n("placed_error_mm"),
        n("place_tolerance_mm")
    );
    print_phases(v)?;
    say!(
        "{:.1} s of plant time, {}",
        n("plant_time_s"),
        if v["success"] == true {
            "success"
        } else {
            "FAILED"
        }
    );
    Ok(())
}

fn print_phases(v: &serde_json::Value) -> CliResult {
    if let Some(phases) = v["phases"].as_array() {
        for p in phases {
            let f = |k: &str| p[k].as_f64().unwrap_or(f64::NAN);
            say!(
                "  {:<3} {:<15} plant {:>8.1} .. {:>8.1} s, wall {:.1} s",
                p["robot"].as_str().unwrap_or(""),
                p["name"].as_str().unwrap_or("-"),
                f("start_s"),
                f("end_s"),
                f("wall_s")
            );
        }
    }
    Ok(())
}

fn pick_and_place(args: PlaceArgs) -> CliResult {
    if let Some(path) = &args.scale_file {
        crate::args::check_output("--scale-file", path)?;
    }
    let (scene, mut hooks) = scene_and_hooks(&args.scene)?;
    let options = smarod_jobs::PlaceOptions {
        seed: args.seed,
        max_speed_mm_s: args.max_speed_mm_s,
        log: args.log.clone().map_or(LogChoice::Off, LogChoice::File),
        fan: args.fan.choice(),
        weighing: smarod_jobs::PickWeighing {
            warm_up_s: args.weigh_warm_up_s,
            ..smarod_jobs::PickWeighing::default()
        },
        ..smarod_jobs::PlaceOptions::default()
    };
    let bad_scene = scene_error(&args.scene, args.json);
    let mut task = smarod_jobs::PlaceTask::check(&scene, &options).map_err(&bad_scene)?;
    // What this task weighs on, for a saved scale calibration (as `weigh` names it).
    let measured_on = match (task.port(), args.backend) {
        (None, super::twin::Backend::Twin) => {
            format!("twin, {}", task.measured_on().map_err(&bad_scene)?)
        }
        _ => task.measured_on().map_err(&bad_scene)?,
    };
    if let Some(path) = args.scale_file.as_deref().filter(|p| p.exists()) {
        let record = smarod_jobs::ScaleRecord::load(path).map_err(super::job_error)?;
        task.reuse_scale(record, &measured_on)
            .map_err(super::job_error)?;
    }
    let port = task.port().map(str::to_string);
    if let (Some(port), super::twin::Backend::Twin) = (&port, args.backend) {
        return Err(CliError::BadInput(format!(
            "--backend twin: the scene's robot is the robot on {port}, not a simulated one"
        )));
    }
    let (outcome, twin_json) = match (port, args.backend) {
        (Some(port), _) => {
            let config = smarod_hal_arduino::ArduinoConfig {
                firmware: Some(super::weigh::firmware_for(
                    smarod_jobs::WeighOptions::default().pose.highest_duty(),
                )),
                ..smarod_hal_arduino::ArduinoConfig::default()
            };
            let robot = smarod_hal_arduino::ArduinoRobot::open(&port, config)
                .map_err(|e| CliError::Runtime(format!("robot on {port}: {e}")))?;
            let mut hw = smarod_jobs::OnRobot {
                hardware: robot,
                operator: super::weigh::ask_operator,
            };
            (task.run(&mut hw, &mut hooks), None)
        }
        (None, super::twin::Backend::Sim) => {
            let mut plant = task.plant().map_err(&bad_scene)?;
            (task.run(&mut plant, &mut hooks), None)
        }
        (None, super::twin::Backend::Twin) => {
            let plant = task.plant().map_err(&bad_scene)?;
            let twin = super::twin::start(plant, None)?;
            let config = smarod_hal_arduino::ArduinoConfig {
                firmware: Some(super::weigh::firmware_for(
                    smarod_jobs::WeighOptions::default().pose.highest_duty(),
                )),
                ..super::twin::host_config()
            };
            let robot = smarod_hal_arduino::ArduinoRobot::open(&twin.pty(), config)
                .map_err(|e| CliError::Runtime(format!("twin: {e}")))?;
            let mut hw = smarod_jobs::PlantBehind {
                hardware: robot,
                plant: twin.plant(),
            };
            let out = task.run(&mut hw, &mut hooks);
            drop(hw);
            let pins = super::twin::pins_json(&twin);
            twin.stop().map_err(super::twin::twin_error)?;
            (out, Some(pins))
        }
    };
    let mut outcome = outcome.map_err(|e| match e {
        smarod_jobs::JobError::BadInput(m) => {
            CliError::BadInput(format!("--scene {}: {m}", args.scene.display()))
        }
        other => super::job_error_json_with(args.json, twin_json.clone())(other),
    })?;
    if let (Some(path), Some(record)) = (&args.scale_file, outcome.scale_record.as_mut()) {
        record.measured_on = measured_on;
        record.save(path).map_err(super::job_error)?;
    }
    let mut v = outcome.json();
    if let Some(t) = twin_json {
        v["twin"] = t;
    }
    if args.json {
        print_json(&v)?;
    } else {
        print_place_table(&v)?;
    }
    if outcome.status == smarod_controller::log::RunStatus::Stopped {
        return Err(CliError::Stopped);
    }
    if !outcome.success() {
        return Err(CliError::Runtime(format!(
            "the object was not placed: {:.2} mm from the target (at most {} mm), {} collision(s), carry {}",
            outcome.placed_error_mm,
            smarod_jobs::PLACE_TOLERANCE_MM,
            outcome.collisions.len(),
            v["status"].as_str().unwrap_or("-")
        )));
    }
    Ok(())
}

fn print_place_table(v: &serde_json::Value) -> CliResult {
    let n = |k: &str| v[k].as_f64().unwrap_or(f64::NAN);
    say!(
        "scene           {} (seed {})",
        v["scene"].as_str().unwrap_or("-"),
        v["seed"]
    );
    say!(
        "object          {} of {:.1} g, weighed {:.2} g ± {:.2} g (1σ, tensions only)",
        v["object"].as_str().unwrap_or("-"),
        n("object_g"),
        n("weighed_g"),
        n("weighed_sigma_g")
    );
    say!(
        "placed          {:.2} mm from the target (tolerance {} mm)",
        n("placed_error_mm"),
        n("place_tolerance_mm")
    );
    if v["observed"] == false {
        say!(
            "clearance       not measured on the robot (the place is the model's estimate); plan min {:.2} mm",
            n("planned_min_clearance_mm")
        );
    } else {
        say!(
            "clearance       plant body min {:.2} mm ({}), plan min {:.2} mm; {} collision(s)",
            n("min_clearance_mm"),
            v["min_clearance_obstacle"].as_str().unwrap_or("-"),
            n("planned_min_clearance_mm"),
            v["collisions"].as_array().map_or(0, Vec::len)
        );
    }
    print_phases(v)?;
    say!(
        "{:.1} s of plant time, {}",
        n("plant_time_s"),
        if v["success"] == true {
            "success"
        } else {
            "FAILED"
        }
    );
    Ok(())
}

fn pick_and_track(args: PickArgs) -> CliResult {
    let identified = match &args.robot {
        Some(path) => Some(
            load_robot_file(path)?
                .robot()
                .map_err(|e| CliError::BadInput(format!("--robot {}: {e}", path.display())))?,
        ),
        None => None,
    };
    let log = match (&args.log, args.no_log) {
        (_, true) => LogChoice::Off,
        (Some(p), false) => LogChoice::File(p.clone()),
        (None, false) => LogChoice::Default,
    };
    let options = TrackOptions {
        trajectory: args.trajectory.clone(),
        log,
        shakedown: args.shakedown.choice(),
        fan: args.fan.choice(),
        load_profile: args.load.load_profile.clone(),
        load_belief: args.load.belief()?,
        spring_stiffness_n_per_m: args.load.spring_stiffness(args.robot.as_deref())?,
        ..TrackOptions::default()
    };
    let plant = PlantSpec::load(args.plant.plant_config.as_deref()).map_err(super::job_error)?;
    let mut hooks = TrackHooks {
        stop: Some(super::stop_on_ctrl_c()),
        ..TrackHooks::default()
    };
    let outcome = smarod_jobs::pick_and_track_simulated(
        &options,
        identified,
        args.object_g,
        &plant,
        args.plant.seed,
        &mut hooks,
    )
    .map_err(super::job_error_json(args.json))?;
    let v = outcome.json(args.plant.seed);
    if args.json {
        print_json(&v)?;
    } else {
        print_table(&v, &outcome.track)?;
    }
    if outcome.track.report.status == smarod_controller::log::RunStatus::Stopped {
        return Err(CliError::Stopped);
    }
    if let Some(line) = outcome.track.fault_line() {
        return Err(CliError::Fault(line));
    }
    Ok(())
}

fn print_table(v: &serde_json::Value, track: &smarod_jobs::TrackOutcome) -> CliResult {
    let n = |k: &str| v[k].as_f64().unwrap_or(f64::NAN);
    if let Some(id) = v["identification"].as_object() {
        let g = |k: &str| {
            id.get(k)
                .and_then(serde_json::Value::as_f64)
                .unwrap_or(f64::NAN)
        };
        say!(
            "identified unloaded on the simulator: E {:.2} GPa, tip mass {:.2} g, mu {:.3}; tip residual {:.2} -> {:.2} mm rms",
            g("youngs_modulus_pa") * 1e-9,
            g("tip_mass_offset_g"),
            g("friction_mu"),
            g("rms_before_mm"),
            g("rms_after_mm")
        );
    } else {
        say!("robot           from --robot (not identified here)");
    }
    if let Some(s) = v["shakedown"]["springs"].as_array() {
        let floor: Vec<String> = s
            .iter()
            .map(|p| format!("{:.3}", p["warm_floor_n"].as_f64().unwrap_or(f64::NAN)))
            .collect();
        say!(
            "shakedown       springs cool back to {} N; pretension {:.3} N",
            floor.join(" "),
            n("pretension_n")
        );
    }
    say!(
        "object          {:.1} g gripped (hidden from the controller)",
        n("object_g")
    );
    say!(
        "weighed         {:.2} g ± {:.2} g (1σ, tensions only), error {:+.2} g",
        n("weighed_g"),
        n("weighed_sigma_g"),
        n("weighing_error_g")
    );
    say!(
        "{} carrying it: true tip max {:.2} / mean {:.2} % of L, estimated max {:.2} / mean {:.2} %",
        v["trajectory"].as_str().unwrap_or("-"),
        n("max_error_pct"),
        n("mean_error_pct"),
        n("max_error_est_pct"),
        n("mean_error_est_pct")
    );
    super::track::load_lines(track)?;
    say!(
        "{:.1} s of plant time, {}, object released",
        n("plant_time_s"),
        v["status"].as_str().unwrap_or("-")
    );
    if let Some(p) = v["log"].as_str() {
        say!("log: {p}");
    }
    Ok(())
}
