//! `task pick-and-place` (the paper's Figure 11A) on the simulated plant: the first robot of
//! a [`Scene`] identifies itself, moves its tip to the object, grips and weighs it, plans a
//! clear path with the weighed mass and carries it there, and lets go at the target.
//!
//! Phases (plant time of each in [`PlaceOutcome::phases`]):
//! 1. **check** (nothing moves): the scene against the controller's model
//!    ([`Scene::validate`]), the robot's source (only the simulator runs for now), and the two
//!    paths planned with the nominal model: rest → object unloaded, object → target with the
//!    object's stated mass. A scene with no clear path is refused here, naming the obstacle.
//! 2. **identify**: the pre-run calibration of `pick-and-track`, unloaded, on the poses of
//!    that path, in free space: the obstacles are put on the plant only after it (its moves
//!    between poses are not planned: among fig11a's walls they swung the tip up to 15 mm off
//!    the path, into the north wall five times).
//! 3. **rest**: every heater off for [`REST_AFTER_IDENTIFY_S`]; then the obstacles go on the
//!    plant.
//! 4. **approach**: the path rest → object, replanned with the identified robot, tracked.
//! 5. **rest** again: the springs cool back before the weighing heats spring 1 (from the
//!    approach's hot springs its first move swung the tip 13 mm sideways into a wall).
//! 6. **grip and weigh**: the weighing of `pick-and-track`, tensions only: the pump grips
//!    the object (the plant's `pump_object_kg`, hidden from the controller).
//! 7. **plan**: rest → object → target with the identified robot and the *weighed* mass
//!    ([`plan::plan`]).
//! 8. **carry**: that path, tracked by the tension loop at 50 Hz; the loop's end switches
//!    every output off, the pump with them: the object is let go where the tip is.
//!
//! The plant checks its own body against the obstacles from the rest on (every rod solve;
//! `smarod_sim_plant::obstacles`).

use std::time::Instant;

use serde_json::json;
use smarod_controller::Hardware;
use smarod_controller::log::RunStatus;
use smarod_controller::log::{LogScene, SceneMarker};
use smarod_controller::plan::{self, Obstacle, PlanOptions};
use smarod_controller::trajectory::{Trajectory, Waypoint};
use smarod_cosserat::{IkInput, Robot};
use smarod_sim_plant::{Collision, SimPlant};

use crate::plant::{PlantRod, plant_error};
use crate::scene::{Scene, SceneObject, SceneRobot, SceneTarget, SimulatorSource, SourceKind};
use crate::track::{
    TrackHooks, TrackOptions, controllers, pre_run_calibration, prepare_with, run_identified,
};
use crate::weigh::PickWeighing;
use crate::world::SceneWorld;
use crate::{
    FanChoice, Guarded, JobError, JobResult, LogChoice, PlantSpec, ScaleRecord, ShakedownChoice,
};

/// The largest distance from the target at which an object counts as placed, mm.
pub const PLACE_TOLERANCE_MM: f64 = 5.0;

/// Time the springs cool with every heater off after the identification, before the robot is
/// placed among the obstacles, s: five of the springs' 11 s cooling time constants and more
/// (the identification's last pose is far out on the path; cooling back from it unplanned
/// swung the tip 15 mm sideways into a wall when the obstacles were already there).
pub const REST_AFTER_IDENTIFY_S: f64 = 60.0;

/// What a pick-and-place run takes besides the scene.
#[derive(Debug, Clone, PartialEq)]
pub struct PlaceOptions {
    /// The plant's seed; `None`: the scene's (`simulator.seed`), else 0.
    pub seed: Option<u64>,
    /// Largest tip speed of the planned paths, mm/s.
    pub max_speed_mm_s: f64,
    /// The controller's model before the identification.
    pub robot: Robot,
    /// The run log (MCAP) of the carry: the robot moving, the planned path as the reference
    /// ([`LogChoice::Default`] is `track-pick-and-place.mcap`).
    pub log: LogChoice,
    /// The robot's fan on the springs' falling side (a scene's plant may have one).
    pub fan: FanChoice,
    /// How the object is weighed: a scale calibration to reuse, the warm-up.
    pub weighing: PickWeighing,
}

impl Default for PlaceOptions {
    fn default() -> Self {
        Self {
            seed: None,
            max_speed_mm_s: 0.8,
            robot: Robot::paper(),
            log: LogChoice::Off,
            fan: FanChoice::Auto,
            weighing: PickWeighing::default(),
        }
    }
}

/// One phase of the task.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Phase {
    /// `check`, `identify`, `rest`, `approach`, `grip_and_weigh`, `plan`, `carry` (the
    /// handover's own in `smarod_jobs::handover`).
    pub name: &'static str,
    /// The robot it ran on (a task of more than one robot; left out of the JSON without).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub robot: Option<String>,
    /// Plant time at its start, s.
    pub start_s: f64,
    /// Plant time at its end, s.
    pub end_s: f64,
    /// Wall time it took, s.
    pub wall_s: f64,
}

/// What [`pick_and_place_simulated`] did and found.
#[derive(Debug, Clone, PartialEq)]
pub struct PlaceOutcome {
    /// The scene's name.
    pub scene: String,
    /// The plant's seed.
    pub seed: u64,
    /// The object carried.
    pub object: String,
    /// Its true mass, g (on the plant only).
    pub object_g: f64,
    /// What the tensions-only weighing found, g.
    pub weighed_g: f64,
    /// 1σ of `weighed_g`, g.
    pub weighed_sigma_g: f64,
    /// The weighing reused a scale calibration ([`PickWeighing::scale`]).
    pub scale_reused: bool,
    /// The scale calibration the weighing measured (none when it reused one), to save.
    pub scale_record: Option<ScaleRecord>,
    /// An observer beside the robot measured the place and the body (the simulator): false on
    /// the robot, where `placed_at_mm` is the model's estimate from the tensions and the body
    /// was not measured (no clearance, no collision known).
    pub observed: bool,
    /// Where the object was let go: the plant's true tip when the pump went off, world mm.
    pub placed_at_mm: [f64; 3],
    /// The target, world mm (X, Y).
    pub target_mm: [f64; 2],
    /// Horizontal distance from `placed_at_mm` to the target, mm.
    pub placed_error_mm: f64,
    /// The plant's true body clearance over the run, its smallest, mm (`None`: no obstacles).
    pub min_clearance_mm: Option<f64>,
    /// Which obstacle gave it.
    pub min_clearance_obstacle: Option<String>,
    /// When, plant time, s.
    pub min_clearance_at_s: Option<f64>,
    /// The carry plan's smallest clearance (the model's body), mm.
    pub planned_min_clearance_mm: f64,
    /// Length of the carry plan, mm.
    pub carry_length_mm: f64,
    /// Corners of the carry plan from the object to the target (start and end included: 2
    /// for a straight line).
    pub carry_corners: usize,
    /// Penetrations of the plant's body into the obstacles.
    pub collisions: Vec<Collision>,
    /// The carry run's status.
    pub status: RunStatus,
    /// Plant time at the end, s.
    pub plant_time_s: f64,
    /// The phases.
    pub phases: Vec<Phase>,
    /// The carry's run log, when one was written.
    pub log: Option<std::path::PathBuf>,
    /// The plant's rod solves (the simulator).
    pub plant_rod: Option<PlantRod>,
}

impl PlaceOutcome {
    /// Placed within [`PLACE_TOLERANCE_MM`], no collision, the carry completed.
    pub fn success(&self) -> bool {
        self.status == RunStatus::Completed
            && self.collisions.is_empty()
            && self.placed_error_mm <= PLACE_TOLERANCE_MM
    }

    /// The JSON object of `smarod task pick-and-place --json`.
    pub fn json(&self) -> serde_json::Value {
        json!({
            "success": self.success(),
            "status": smarod_controller::track::status_str(self.status),
            "scene": self.scene,
            "seed": self.seed,
            "object": self.object,
            "object_g": self.object_g,
            "weighed_g": self.weighed_g,
            "weighed_sigma_g": self.weighed_sigma_g,
            "scale_reused": self.scale_reused,
            "observed": self.observed,
            "placed_at_mm": self.placed_at_mm,
            "target_mm": self.target_mm,
            "placed_error_mm": self.placed_error_mm,
            "place_tolerance_mm": PLACE_TOLERANCE_MM,
            "min_clearance_mm": self.min_clearance_mm,
            "min_clearance_obstacle": self.min_clearance_obstacle,
            "min_clearance_at_s": self.min_clearance_at_s,
            "planned_min_clearance_mm": self.planned_min_clearance_mm,
            "carry_length_mm": self.carry_length_mm,
            "carry_corners": self.carry_corners,
            "collisions": self.collisions.iter().map(|c| json!({
                "obstacle": c.name,
                "from_s": c.from_s,
                "until_s": c.until_s,
                "depth_mm": c.depth_m * 1e3,
                "point_mm": c.point_m.map(|x| x * 1e3),
                "arc_length_mm": c.arc_length_m * 1e3,
            })).collect::<Vec<_>>(),
            "plant_time_s": self.plant_time_s,
            "phases": self.phases,
            "log": self.log.as_ref().map(|p| p.display().to_string()),
            "plant_rod": self.plant_rod,
        })
    }
}

/// `a` then `b` (which starts where `a` ends), `b`'s times after `a`'s.
pub(crate) fn joined(a: &Trajectory, b: &Trajectory) -> Trajectory {
    let t0 = a.points.last().map_or(0.0, |w| w.time_s);
    let mut points = a.points.clone();
    for w in b.points.iter().skip(1) {
        points.push(Waypoint {
            index: points.len(),
            time_s: t0 + w.time_s,
            xy_m: w.xy_m,
            label: None,
        });
    }
    Trajectory {
        name: "pick-and-place".into(),
        labels: Vec::new(),
        points,
    }
}

/// The plan's error as the job's: `bad` before anything moved (exit 2), else runtime.
pub(crate) fn plan_error(scene: &Scene, what: &str, e: plan::PlanError, moved: bool) -> JobError {
    let name = if scene.name.is_empty() {
        "scene"
    } else {
        &scene.name
    };
    let m = format!("{name}: {what}: {e}");
    if moved {
        JobError::Runtime(m)
    } else {
        JobError::BadInput(m)
    }
}

/// The simulator of robot `r`: a serial port or a robot file is refused ("not yet") for
/// `task`.
pub(crate) fn simulator_of(r: &SceneRobot, task: &str) -> JobResult<SimulatorSource> {
    let kind = match (r.source(), &r.robot_file) {
        (SourceKind::Simulator, None) => return Ok(r.simulator.clone().unwrap_or_default()),
        (SourceKind::Port, _) => "port",
        (SourceKind::Simulator, Some(_)) => "robot_file",
    };
    Err(JobError::BadInput(format!(
        "robot '{}': {kind} is not yet supported by {task} (only simulator)",
        r.name
    )))
}

/// The scene's first target and its object.
pub(crate) fn first_task(scene: &Scene, task: &str) -> JobResult<(SceneTarget, SceneObject)> {
    let target = scene.targets.first().ok_or_else(|| {
        JobError::BadInput(format!("the scene has no [[targets]]: nothing to {task}"))
    })?;
    let object = scene
        .object(&target.object)
        .ok_or_else(|| JobError::BadInput(format!("no object '{}'", target.object)))?;
    Ok((target.clone(), object.clone()))
}

/// The planner's options of robot `robot` carrying `load_g` (the ball of `ball_mm` radius
/// under the cup is part of the body: 0 for none).
pub(crate) fn plan_options(
    scene: &Scene,
    robot: usize,
    max_speed_mm_s: f64,
    load_g: f64,
    pretension_n: f64,
    ball_mm: f64,
) -> PlanOptions {
    let mut o = PlanOptions {
        max_speed_m_per_s: max_speed_mm_s * 1e-3,
        pretension_n,
        ..scene.plan_options(robot, load_g)
    };
    o.body.payload_radius_m = ball_mm * 1e-3;
    o
}

/// The tracking options of a task's runs: no calibration of their own, no shakedown, no log.
pub(crate) fn task_run_options(max_speed_mm_s: f64, robot: Robot, fan: FanChoice) -> TrackOptions {
    TrackOptions {
        calibrate: false,
        shakedown: ShakedownChoice::Off,
        log: LogChoice::Off,
        max_speed_mm_s,
        robot,
        fan,
        ..TrackOptions::default()
    }
}

/// A fresh plant of robot `sim` with `seed`, `object_kg` and `object_radius_mm` behind its
/// pump (0 for none: the object is not in its cup).
pub(crate) fn scene_plant(
    scene: &Scene,
    sim: &SimulatorSource,
    seed: u64,
    object_kg: f64,
    object_radius_mm: f64,
) -> JobResult<SimPlant> {
    let plant_config = sim.plant_config.as_ref().map(|p| scene.folder.join(p));
    let plant = PlantSpec::load(plant_config.as_deref())?;
    plant.refuse_load_profile("a scene's task")?;
    let mut sim_plant = plant.plant(seed)?;
    sim_plant
        .set_pump_object_kg(object_kg)
        .map_err(plant_error)?;
    sim_plant
        .set_pump_object_radius_m(object_radius_mm * 1e-3)
        .map_err(plant_error)?;
    Ok(sim_plant)
}

/// The phases of a task, as they end.
#[derive(Debug, Default)]
pub(crate) struct Phases(pub(crate) Vec<Phase>);

impl Phases {
    /// A phase that began at plant time `start_s` and wall time `since`, ended at `end_s`.
    pub(crate) fn add(&mut self, name: &'static str, start_s: f64, end_s: f64, since: Instant) {
        self.0.push(Phase {
            name,
            robot: None,
            start_s,
            end_s,
            wall_s: since.elapsed().as_secs_f64(),
        });
    }
}

/// Every heater off for [`REST_AFTER_IDENTIFY_S`]: the springs cool back to the straight
/// rod. `after` names what it follows in an error.
pub(crate) fn rest<H: Hardware>(hw: &mut Guarded<'_, H>, after: &str) -> JobResult<()> {
    hw.set_duties([0.0; 3])
        .map_err(|e| hw.error(format!("resting after the {after}: {e}")))?;
    let rest_until_s = hw.now_s() + REST_AFTER_IDENTIFY_S;
    hw.wait_until(rest_until_s)
        .map_err(|e| hw.error(format!("resting after the {after}: {e}")))
}

/// The identification of a task, unloaded, on the poses of `path` (the nominal plans), in
/// free space; then a rest, then the robot is placed among `obstacles`. Adds the phases
/// `identify` and `rest`.
pub(crate) fn identify_in_free_space<H: SceneWorld>(
    run_options: &TrackOptions,
    path: Trajectory,
    hw: &mut Guarded<'_, H>,
    ctl: &mut [Box<dyn smarod_controller::tension::TensionController>; 3],
    obstacles: &[Obstacle],
    phases: &mut Phases,
) -> JobResult<crate::track::Identified> {
    let prepared = prepare_with(run_options, Some((path, "pick-and-place")))?;
    let t = (hw.now_s(), Instant::now());
    let id = pre_run_calibration(run_options, &prepared, hw, ctl)?.ok_or_else(|| {
        JobError::Runtime(
            "the robot has no tip tracker to identify with: give the scene's robot its \
             robot_file (smarod identify --write)"
                .into(),
        )
    })?;
    phases.add("identify", t.0, hw.now_s(), t.1);
    // Let the springs cool to rest, then place the robot among the obstacles.
    let t = (hw.now_s(), Instant::now());
    rest(hw, "identification")?;
    hw.inner().place_obstacles(obstacles)?;
    phases.add("rest", t.0, hw.now_s(), t.1);
    Ok(id)
}

/// A robot of a robot file, in free space: the shakedown measures what its springs can do
/// today (the pretension's floor), then a rest, then the robot is placed among `obstacles`.
/// Adds the phases `shakedown` and `rest`.
pub(crate) fn shake_in_free_space<H: SceneWorld>(
    robot: Robot,
    hw: &mut Guarded<'_, H>,
    obstacles: &[Obstacle],
    phases: &mut Phases,
) -> JobResult<Model> {
    let t = (hw.now_s(), Instant::now());
    let shakedown = crate::track::shake(hw)?;
    phases.add("shakedown", t.0, hw.now_s(), t.1);
    let t = (hw.now_s(), Instant::now());
    rest(hw, "shakedown")?;
    hw.inner().place_obstacles(obstacles)?;
    phases.add("rest", t.0, hw.now_s(), t.1);
    Ok(Model::File {
        robot,
        shakedown: Box::new(shakedown),
    })
}

/// The model a task's moves are tracked with: identified by the task, or a robot file's with
/// the shakedown's floors.
#[derive(Clone)]
pub(crate) enum Model {
    /// The task's identification.
    Identified(crate::track::Identified),
    /// A robot file's robot and the shakedown run before the task.
    File {
        /// The file's robot.
        robot: Robot,
        /// What the springs did in the shakedown.
        shakedown: Box<smarod_controller::tension::Shakedown>,
    },
}

impl Model {
    /// The robot.
    pub(crate) fn robot(&self) -> Robot {
        match self {
            Model::Identified(id) => id.robot,
            Model::File { robot, .. } => *robot,
        }
    }

    /// The pretension the moves hold, N (the identification's, or the shakedown's floor
    /// raised over the loop's default as the run raises it).
    pub(crate) fn pretension_n(&self) -> f64 {
        match self {
            Model::Identified(id) => id.pretension_n,
            Model::File { shakedown, .. } => {
                let nominal = TrackOptions::default().pretension_n;
                shakedown
                    .floor_for_n(&[1, 2, 3], nominal, smarod_cosserat::MAX_TENSION_N * 0.5)
                    .max(nominal)
            }
        }
    }
}

/// The ball's mass and the identified robot a planned move is tracked with.
pub(crate) struct Move<'a> {
    /// Its phase's name (`approach`, `carry`).
    pub(crate) name: &'static str,
    /// The model.
    pub(crate) id: &'a Model,
    /// The weighed mass and its weighing (none before it).
    pub(crate) weighed: Option<(f64, crate::weigh::Weighing)>,
}

/// Tracks `trajectory` as the phase `mv.name` (added to `phases`).
#[allow(clippy::too_many_arguments)]
pub(crate) fn tracked_move<H: Hardware>(
    options: &TrackOptions,
    trajectory: &Trajectory,
    mv: Move<'_>,
    hw: &mut Guarded<'_, H>,
    ctl: &mut [Box<dyn smarod_controller::tension::TensionController>; 3],
    hooks: &mut TrackHooks<'_>,
    phases: &mut Phases,
) -> JobResult<crate::TrackOutcome> {
    let t = (hw.now_s(), Instant::now());
    let out = track_plan(
        options, trajectory, mv.name, mv.id, hw, ctl, hooks, mv.weighed,
    )?;
    phases.add(mv.name, t.0, hw.now_s(), t.1);
    Ok(out)
}

/// An error unless the move `name` completed (stopped: [`JobError::Stopped`]).
pub(crate) fn completed<H: Hardware>(
    hw: &Guarded<'_, H>,
    out: &crate::TrackOutcome,
    name: &str,
) -> JobResult<()> {
    if out.report.status == RunStatus::Completed {
        Ok(())
    } else {
        Err(hw.error(format!(
            "the {name} ended {}",
            smarod_controller::track::status_str(out.report.status)
        )))
    }
}

/// Grips and weighs the object (the phase `grip_and_weigh`), tensions only, after a rest
/// from the approach's hot springs (a phase `rest`): the weighed mass, kg, the weighing, and
/// the scale calibration when one was measured.
pub(crate) fn grip_and_weigh<H: SceneWorld>(
    hw: &mut Guarded<'_, H>,
    how: &PickWeighing,
    phases: &mut Phases,
) -> JobResult<(f64, crate::weigh::Weighing, Option<ScaleRecord>)> {
    // The springs cool back to rest before the weighing heats spring 1: starting from the
    // approach's hot springs its first move swung the tip 13 mm sideways into a wall.
    let t = (hw.now_s(), Instant::now());
    rest(hw, "approach")?;
    phases.add("rest", t.0, hw.now_s(), t.1);
    let t = (hw.now_s(), Instant::now());
    let weighed = crate::weigh::weigh_pick(hw, how)?;
    phases.add("grip_and_weigh", t.0, hw.now_s(), t.1);
    Ok(weighed)
}

/// Picks the object of the scene's first target with its first robot and places it there, on
/// a fresh simulated plant (phases in the module docs). A scene that cannot be used, a robot
/// that is not the simulator, a path that does not exist are [`JobError::BadInput`] before
/// anything moves.
pub fn pick_and_place_simulated(
    scene: &Scene,
    options: &PlaceOptions,
    hooks: &mut TrackHooks<'_>,
) -> JobResult<PlaceOutcome> {
    let task = PlaceTask::check(scene, options)?;
    let mut plant = task.plant()?;
    task.run(&mut plant, hooks)
}

/// A pick-and-place checked before anything moves (phase 1), to run on the scene's simulated
/// plant ([`PlaceTask::plant`]) stepped directly or behind the firmware (the twin:
/// [`crate::PlantBehind`]).
#[derive(Debug)]
pub struct PlaceTask<'s> {
    scene: &'s Scene,
    options: PlaceOptions,
    source: Source,
    /// The robot file's robot (no identification).
    robot_file: Option<Robot>,
    seed: u64,
    target: SceneTarget,
    object: SceneObject,
    obstacles: Vec<Obstacle>,
    pick_m: [f64; 2],
    goal_m: [f64; 2],
    identify_path: Trajectory,
    carry_log: Option<std::path::PathBuf>,
    wall: Instant,
}

impl<'s> PlaceTask<'s> {
    /// Phase 1 (nothing moves): the scene against the controller's model, the robot's source,
    /// the options, the log's path, and the two paths planned with the nominal model. A scene
    /// with no clear path is refused here, naming the obstacle.
    pub fn check(scene: &'s Scene, options: &PlaceOptions) -> JobResult<Self> {
        let wall = Instant::now();
        scene
            .validate(&options.robot)
            .map_err(|e| JobError::BadInput(e.to_string()))?;
        crate::positive_up_to("max_speed_mm_s", options.max_speed_mm_s, 100.0, "mm/s")?;
        crate::positive_up_to(
            "weigh_warm_up_s",
            options.weighing.warm_up_s,
            4.0 * 3600.0,
            "s",
        )?;
        let carry_log = match &options.log {
            LogChoice::Off => None,
            LogChoice::Default => Some(std::path::PathBuf::from("track-pick-and-place.mcap")),
            LogChoice::File(p) => Some(p.clone()),
        };
        if let Some(path) = &carry_log {
            crate::check_output_path(path).map_err(|e| JobError::BadOption {
                option: "log",
                message: e,
            })?;
        }
        let r = &scene.robots[0];
        let source = match (&r.simulator, &r.port) {
            (_, Some(port)) => Source::Port(port.clone()),
            (sim, None) => Source::Simulator(sim.clone().unwrap_or_default()),
        };
        let robot_file = match &r.robot_file {
            Some(file) => Some(load_robot_file(&r.name, &scene.folder.join(file))?),
            None => None,
        };
        if let (Source::Port(port), None) = (&source, &robot_file) {
            return Err(JobError::BadInput(format!(
                "robot '{}' is the robot on {port}: the task cannot identify it there (no tip \
                 tracker); give it its robot_file (smarod identify --write)",
                r.name
            )));
        }
        let (target, object) = first_task(scene, "pick and place")?;
        let obstacles = scene
            .obstacles_in_base(0)
            .map_err(|e| JobError::BadInput(e.to_string()))?;
        let pick_m = scene.to_base_xy_m(0, object.at_mm);
        let goal_m = scene.to_base_xy_m(0, target.at_mm);
        let nominal = options.robot;
        let pre = crate::scene::CHECK_PRETENSION_N;
        let opts = |load_g: f64, ball_mm: f64| {
            plan_options(scene, 0, options.max_speed_mm_s, load_g, pre, ball_mm)
        };
        let approach0 = plan::plan(&nominal, &obstacles, REST_M, pick_m, &opts(0.0, 0.0))
            .map_err(|e| plan_error(scene, "rest to the object", e, false))?;
        let carry0 = plan::plan(
            &nominal,
            &obstacles,
            pick_m,
            goal_m,
            &opts(object.mass_g, object.radius_mm),
        )
        .map_err(|e| plan_error(scene, "object to the target", e, false))?;
        let seed = match &source {
            Source::Simulator(sim) => options.seed.or(sim.seed).unwrap_or(0),
            Source::Port(_) => 0,
        };
        Ok(Self {
            scene,
            options: options.clone(),
            source,
            robot_file,
            seed,
            target,
            object,
            obstacles,
            pick_m,
            goal_m,
            identify_path: joined(&approach0.trajectory, &carry0.trajectory),
            carry_log,
            wall,
        })
    }

    /// The plant's seed (0 for a robot on a port).
    pub fn seed(&self) -> u64 {
        self.seed
    }

    /// The scene's robot's serial port, when it is the real robot.
    pub fn port(&self) -> Option<&str> {
        match &self.source {
            Source::Port(p) => Some(p),
            Source::Simulator(_) => None,
        }
    }

    /// A fresh simulated plant of the scene's robot with its seed, the object where the cup
    /// will grip it (the plant's, hidden from the controller); a robot on a port has none.
    pub fn plant(&self) -> JobResult<SimPlant> {
        match &self.source {
            Source::Simulator(sim) => scene_plant(
                self.scene,
                sim,
                self.seed,
                self.object.mass_g * 1e-3,
                self.object.radius_mm,
            ),
            Source::Port(port) => Err(JobError::BadInput(format!(
                "robot '{}' is the robot on {port}: it has no simulated plant",
                self.scene.robots[0].name
            ))),
        }
    }

    /// What a scale calibration of this robot is measured on
    /// ([`crate::simulated_plant_name`], the twin's being the same plant's; `robot PORT` on
    /// the robot, as `smarod weigh --port` names it).
    pub fn measured_on(&self) -> JobResult<String> {
        match &self.source {
            Source::Simulator(sim) => {
                let plant_config = sim.plant_config.as_ref().map(|p| self.scene.folder.join(p));
                let plant = PlantSpec::load(plant_config.as_deref())?;
                Ok(crate::simulated_plant_name(&plant, self.seed))
            }
            Source::Port(port) => Ok(format!("robot {port}")),
        }
    }

    /// Weighs with `record`, a scale calibration measured before on `measured_on` (this
    /// robot: [`PlaceTask::measured_on`]) by the task's weighing routine, instead of measuring
    /// one: refused ([`ScaleRecord::check`]) when it was measured on another robot or by another
    /// routine.
    pub fn reuse_scale(&mut self, record: ScaleRecord, measured_on: &str) -> JobResult<()> {
        record.check(
            measured_on,
            &self.options.weighing.options().scale_routine(),
        )?;
        self.options.weighing.scale = Some(record);
        Ok(())
    }

    /// Phases 2–8 on `hw`: [`PlaceTask::plant`] (directly or behind the firmware), or the
    /// robot on [`PlaceTask::port`] in its room ([`crate::OnRobot`]).
    pub fn run<H: SceneWorld>(
        self,
        hw: &mut H,
        hooks: &mut TrackHooks<'_>,
    ) -> JobResult<PlaceOutcome> {
        let PlaceTask {
            scene,
            options,
            seed,
            target,
            object,
            obstacles,
            pick_m,
            goal_m,
            identify_path,
            carry_log,
            wall,
            robot_file,
            ..
        } = self;
        let opts = |load_g: f64, pretension_n: f64, ball_mm: f64| {
            plan_options(
                scene,
                0,
                options.max_speed_mm_s,
                load_g,
                pretension_n,
                ball_mm,
            )
        };
        let run_options = task_run_options(options.max_speed_mm_s, options.robot, options.fan);
        // `--fan on` for a robot without one is refused here, before anything moves.
        options.fan.resolve(hw.has_fan())?;
        let mut hw = Guarded::new(hw, hooks.stop.clone());
        let mut ctl = controllers(run_options.controller)?;
        let mut phases = Phases::default();
        phases.add("check", 0.0, 0.0, wall);
        // 2. Identify, unloaded, in free space (or the robot file's robot and a shakedown);
        // rest; then among the obstacles.
        let id = match robot_file {
            None => Model::Identified(identify_in_free_space(
                &run_options,
                identify_path,
                &mut hw,
                &mut ctl,
                &obstacles,
                &mut phases,
            )?),
            Some(robot) => shake_in_free_space(robot, &mut hw, &obstacles, &mut phases)?,
        };
        let fitted = id.robot();
        let pretension_n = id.pretension_n();
        // 3. Approach: replanned on the identified robot.
        let approach = plan::plan(
            &fitted,
            &obstacles,
            REST_M,
            pick_m,
            &opts(0.0, pretension_n, 0.0),
        )
        .map_err(|e| plan_error(scene, "rest to the object (identified robot)", e, true))?;
        let mv = Move {
            name: "approach",
            id: &id,
            weighed: None,
        };
        let approach_out = tracked_move(
            &run_options,
            &approach.trajectory,
            mv,
            &mut hw,
            &mut ctl,
            hooks,
            &mut phases,
        )?;
        completed(&hw, &approach_out, "approach")?;
        // 4. Grip and weigh, tensions only.
        let (estimate_kg, weighing, scale_record) =
            grip_and_weigh(&mut hw, &options.weighing, &mut phases)?;
        let (weighed_g, weighed_sigma_g) = (weighing.estimated_load_g, weighing.uncertainty_g);
        // 5. Plan with the weighed mass, carry.
        let t = (hw.now_s(), Instant::now());
        let weighed_opts = opts(estimate_kg * 1e3, pretension_n, object.radius_mm);
        let back = plan::plan(&fitted, &obstacles, REST_M, pick_m, &weighed_opts)
            .map_err(|e| plan_error(scene, "rest to the object, carrying it", e, true))?;
        let carry = plan::plan(&fitted, &obstacles, pick_m, goal_m, &weighed_opts)
            .map_err(|e| plan_error(scene, "object to the target, carrying it", e, true))?;
        phases.add("plan", t.0, hw.now_s(), t.1);
        let whole = joined(&back.trajectory, &carry.trajectory);
        let markers = [
            (&object.name, false, pick_m, object.radius_mm),
            (&target.object, true, goal_m, object.radius_mm),
        ];
        let carry_options = TrackOptions {
            log: carry_log.map_or(LogChoice::Off, LogChoice::File),
            log_scene: Some(log_scene(&fitted, &obstacles, weighed_opts.body, &markers)),
            ..run_options.clone()
        };
        let mv = Move {
            name: "carry",
            id: &id,
            weighed: Some((estimate_kg, weighing)),
        };
        let carry_out = tracked_move(
            &carry_options,
            &whole,
            mv,
            &mut hw,
            &mut ctl,
            hooks,
            &mut phases,
        )?;
        // The loop's end switched every output off: the object is let go here. Where the tip
        // is then: an observer's measurement beside the simulator, the model's estimate from
        // the tensions on the robot.
        let estimated_tip_m = estimated_tip_m(&mut hw, &fitted, estimate_kg)?;
        let observed = hw.inner().observed(&obstacles);
        hw.set_pump(false)
            .map_err(|e| JobError::Runtime(format!("releasing the object: {e}")))?;
        let tip_m = observed.as_ref().map_or(estimated_tip_m, |o| o.tip_m);
        let placed_at_mm = scene.to_world_mm(0, tip_m);
        let placed_error_mm =
            (placed_at_mm[0] - target.at_mm[0]).hypot(placed_at_mm[1] - target.at_mm[1]);
        let plant_time_s = hw.now_s();
        let observer = observed.is_some();
        let (plant_rod, (min, collisions)) = match observed {
            Some(o) => (Some(o.plant_rod), o.body),
            None => (None, (None, Vec::new())),
        };
        drop(hw);
        Ok(PlaceOutcome {
            scene: scene.name.clone(),
            seed,
            object: object.name.clone(),
            object_g: object.mass_g,
            weighed_g,
            weighed_sigma_g,
            observed: observer,
            scale_reused: options.weighing.scale.is_some(),
            scale_record,
            placed_at_mm,
            target_mm: target.at_mm,
            placed_error_mm,
            min_clearance_mm: min.as_ref().map(|c| c.0),
            min_clearance_obstacle: min.as_ref().map(|c| c.1.clone()),
            min_clearance_at_s: min.as_ref().map(|c| c.2),
            planned_min_clearance_mm: back
                .min_clearance
                .clearance_m
                .min(carry.min_clearance.clearance_m)
                * 1e3,
            carry_length_mm: (back.length_m + carry.length_m) * 1e3,
            carry_corners: carry.corners_m.len(),
            collisions,
            status: carry_out.report.status,
            log: carry_out.report.log.clone(),
            plant_time_s,
            phases: phases.0,
            plant_rod,
        })
    }
}

/// The world of a run log: `obstacles`, and each marker (name, a target rather than an object,
/// base XY, m, radius, mm) as a ball hanging under the tip `robot` reaches there unloaded.
pub(crate) fn log_scene(
    robot: &Robot,
    obstacles: &[Obstacle],
    body: smarod_controller::plan::BodyModel,
    markers: &[(&String, bool, [f64; 2], f64)],
) -> LogScene {
    let mut guess = smarod_cosserat::Guess::default();
    let markers = markers
        .iter()
        .map(|&(name, target, xy_m, radius_mm)| {
            let ik = IkInput::xy(xy_m[0], xy_m[1]);
            // Where the tip reaches there (the rest length down when IK fails: a marker only).
            let tip = robot
                .inverse(&ik, &mut guess)
                .map_or([xy_m[0], xy_m[1], robot.rod.length_m], |s| s.tip_position_m);
            let r_m = radius_mm * 1e-3;
            SceneMarker {
                name: name.clone(),
                target,
                centre_m: [tip[0], tip[1], tip[2] + r_m],
                radius_m: r_m,
            }
        })
        .collect();
    LogScene {
        obstacles: obstacles.to_vec(),
        body,
        length_m: robot.rod.length_m,
        markers,
    }
}

/// Where a task's robot comes from.
#[derive(Debug, Clone)]
enum Source {
    /// The simulated plant (stepped directly, or behind the firmware in the twin).
    Simulator(SimulatorSource),
    /// The robot on this serial port.
    Port(String),
}

/// The robot of scene robot `name`'s robot file at `path` (a file that cannot be read or used
/// is bad input naming both).
pub(crate) fn load_robot_file(name: &str, path: &std::path::Path) -> JobResult<Robot> {
    let bad = |e: String| {
        JobError::BadInput(format!(
            "robot '{name}': robot_file {}: {e}",
            path.display()
        ))
    };
    let text = std::fs::read_to_string(path).map_err(|e| bad(format!("cannot read: {e}")))?;
    smarod_estimation::robot_file::RobotFile::parse(&text)
        .map_err(|e| bad(e.to_string()))?
        .robot()
        .map_err(|e| bad(e.to_string()))
}

/// The tip the model puts at the hardware's tensions now, carrying `load_kg`, base frame, m.
fn estimated_tip_m<H: Hardware>(
    hw: &mut Guarded<'_, H>,
    robot: &Robot,
    load_kg: f64,
) -> JobResult<[f64; 3]> {
    let m = hw
        .read()
        .map_err(|e| hw.error(format!("reading the tensions at the release: {e}")))?;
    let input = smarod_cosserat::FkInput {
        tensions_n: m.tensions_n,
        load_kg,
        gravity: smarod_cosserat::Gravity::HANGING,
        motion: [smarod_cosserat::TendonMotion::PullIn; 3],
    };
    robot
        .forward(&input, &mut smarod_cosserat::Guess::default())
        .map(|fk| fk.tip_position_m)
        .map_err(|e| JobError::Runtime(format!("the tip at the release: {e}")))
}

/// Where every path starts and the robot rests: the straight rod's tip, base XY, m.
const REST_M: [f64; 2] = [0.0, 0.0];

/// Tracks a plan's trajectory with the identified robot, the load the weighing found (none
/// before it).
#[allow(clippy::too_many_arguments)]
fn track_plan<H: Hardware>(
    options: &TrackOptions,
    trajectory: &Trajectory,
    name: &str,
    id: &Model,
    hw: &mut Guarded<'_, H>,
    ctl: &mut [Box<dyn smarod_controller::tension::TensionController>; 3],
    hooks: &mut TrackHooks<'_>,
    weighed: Option<(f64, crate::weigh::Weighing)>,
) -> JobResult<crate::TrackOutcome> {
    let options = TrackOptions {
        robot: id.robot(),
        ..options.clone()
    };
    let mut prepared = prepare_with(&options, Some((trajectory.clone(), name)))?;
    let weighing = weighed.map(|(kg, w)| {
        prepared.believe(kg);
        w
    });
    let config = json!({
        "command": "task pick-and-place",
        "phase": name,
        "load_g": prepared.believed_kg * 1e3,
        "track": prepared.config,
    });
    let (identified, shakedown) = match id {
        Model::Identified(i) => (Some(i.clone()), None),
        Model::File { shakedown, .. } => (None, Some((**shakedown).clone())),
    };
    let out = run_identified(
        &options, prepared, identified, shakedown, hw, ctl, &config, weighing, hooks,
    )?;
    if out.report.status == RunStatus::Fault {
        return Err(hw.error(format!("{name}: a fault ended the run")));
    }
    Ok(out)
}
