//! `task handover` (the paper's Figure 11B) on two simulated plants: robot a (the scene's
//! first) picks and weighs the object as `task pick-and-place` does and carries it to the
//! handover point; robot b (the second) comes to the same point; b's pump goes on; the
//! handover is confirmed from both robots' tensions (a's weighed load falls, b's rises)
//! before a's pump goes off; b carries the object to the target and lets go.
//!
//! # Two plants, one clock
//! Each robot is its own [`SimPlant`] (its own configuration and seed), with its own
//! controllers and its own identification; both clocks start at 0. A phase of one robot runs
//! its tension loop (50 Hz) on its own plant over an interval of plant time, and the other
//! robot's phase over the same interval afterwards: the two plants do not touch each other
//! except through the object, so this is the same as stepping them together. Before every
//! event that couples them (the handover's pump switches, its recordings, the seal check) both
//! plants are brought to the same plant time ([`sync`]), and the handover itself steps both
//! together, 20 ms at a time.
//!
//! # The object
//! The job keeps the world model above the plants: which cup holds the object. A's cup grips
//! it at the approach's end when its tip is within [`HANDOVER_SEAL_MM`] of the ball's top
//! (horizontally);
//! the weighing's own grasps then run as in `pick-and-place` (the plant's `pump_object_kg`).
//! B's cup seals on the ball when b's pump goes on with b's tip within [`HANDOVER_SEAL_MM`] of
//! the ball's surface: **the whole load moves to b then** (a's cup, still on, holds nothing;
//! b's body gets the ball). A cup whose pump goes off lets the ball fall where the cup is.
//!
//! # Confirming the handover from the tensions
//! At the handover point both tension loops first hold their robots for
//! [`HANDOVER_LOOP_HOLD_S`], both stepped together at 50 Hz; then each robot is held at its
//! loop's mean duties (constant heating, as the weighing holds its pose). A known check mass
//! ([`HANDOVER_CHECK_G`], hung as the weighing's scale masses are) gives each robot its
//! tension change for a known change of load at this pose: b's a loading after an unloading
//! (as its transfer will be), a's the last step of unloading two check masses, measured after
//! the transfer with its cup empty (the range its transfer unloaded). B's pump goes on: a's
//! tension change over its check change (the median over the tendons, [`load_from`]) gives the
//! load a lost, b's over its own the load b gained. The handover is confirmed when both exceed [`HANDOVER_CONFIRM_FRACTION`]
//! of what a weighed at the pick; only then does a's pump go off. docs/tasks.md has the
//! numbers that led to this order.

use std::time::Instant;

use serde_json::json;
use smarod_controller::Hardware;
use smarod_controller::log::RunStatus;
use smarod_controller::plan;
use smarod_controller::tension::{TensionController, drive_cycle};
use smarod_cosserat::Robot;
use smarod_sim_plant::{Collision, SimPlant};

use crate::place::{
    self, Model, Move, Phase, Phases, completed, first_task, grip_and_weigh,
    identify_in_free_space, joined, plan_error, plan_options, scene_plant, simulator_of,
    task_run_options, tracked_move,
};
use crate::plant::plant_error;
use crate::scene::Scene;
use crate::track::{TrackHooks, controllers};
use crate::world::body_record;
use crate::{Guarded, JobError, JobResult, PLACE_TOLERANCE_MM, PickWeighing};

/// How close a cup must come to the ball for its pump to grip it, mm: a's tip to the ball's
/// top at the pick (horizontally), b's tip to the ball's surface at the handover.
pub const HANDOVER_SEAL_MM: f64 = 5.0;

/// The known mass of the handover's check, g (the weighing's scale masses are hung the same
/// way).
pub const HANDOVER_CHECK_G: f64 = 10.0;

/// Hold at constant heating before each recording of the handover, s (five of the springs'
/// 11 s cooling time constants and more).
pub const HANDOVER_SETTLE_S: f64 = 60.0;

/// Each recording of the handover, s (its mean tension per spring).
pub const HANDOVER_RECORD_S: f64 = 10.0;

/// The handover is confirmed when a's tensions say it lost, and b's that it gained, more
/// than this fraction of what a weighed at the pick.
pub const HANDOVER_CONFIRM_FRACTION: f64 = 0.5;

/// How long both tension loops hold the robots at their aims before each part of the
/// handover at constant heating, s (the springs settle at their duties: a robot whose heating
/// is frozen right after a tracking run drifts some millimetres while the springs' temperature
/// settles).
pub const HANDOVER_LOOP_HOLD_S: f64 = 120.0;

/// The handover's control period, s (the tension loop's 50 Hz).
const STEP_S: f64 = 0.02;

/// What a handover run takes besides the scene.
#[derive(Debug, Clone, PartialEq)]
pub struct HandoverOptions {
    /// The plants' seeds: robot i gets `seed + i`; `None`: each robot's `simulator.seed`, else
    /// its index.
    pub seed: Option<u64>,
    /// Largest tip speed of the planned paths, mm/s.
    pub max_speed_mm_s: f64,
    /// The controllers' model before the identification (both robots).
    pub robot: Robot,
    /// The robots' fans on the springs' falling side (a scene's plant may have one).
    pub fan: crate::FanChoice,
}

impl Default for HandoverOptions {
    fn default() -> Self {
        Self {
            seed: None,
            max_speed_mm_s: 0.8,
            robot: Robot::paper(),
            fan: crate::FanChoice::Auto,
        }
    }
}

/// One robot of the handover.
#[derive(Debug, Clone, PartialEq)]
pub struct HandoverRobot {
    /// Its name in the scene.
    pub name: String,
    /// Its plant's seed.
    pub seed: u64,
    /// Its pick weighing (tensions only, a only), g, and 1σ.
    pub pick_weighed_g: Option<(f64, f64)>,
    /// What its tensions said at the handover, g: the load a lost, the load b gained.
    pub handover_weighed_g: f64,
    /// Its tension change per spring for the known check mass at the handover point, N.
    pub check_response_n: [f64; 3],
    /// Its tension change per spring when b's pump went on, N.
    pub handover_response_n: [f64; 3],
    /// Its plant's smallest body clearance: mm, obstacle, plant time s.
    pub min_clearance: Option<(f64, String, f64)>,
    /// Its body's penetrations into the obstacles.
    pub collisions: Vec<Collision>,
}

/// What [`handover_simulated`] did and found.
#[derive(Debug, Clone, PartialEq)]
pub struct HandoverOutcome {
    /// The scene's name.
    pub scene: String,
    /// The object.
    pub object: String,
    /// Its true mass, g (on the plants only).
    pub object_g: f64,
    /// The two robots: a (the giver), b (the taker).
    pub robots: [HandoverRobot; 2],
    /// The handover point, world mm (X, Y): where a brings the ball.
    pub handover_point_mm: [f64; 2],
    /// Where b aims its tip: the ball's far side, one radius on toward b, world mm.
    pub b_aim_mm: [f64; 2],
    /// A's tip from the ball's top at the pick, horizontally, mm.
    pub pick_gap_mm: f64,
    /// A's and b's tips when both had come to the handover point, world mm.
    pub arrived_mm: [[f64; 3]; 2],
    /// A's tip, the ball's centre and b's tip when b's pump went on, world mm.
    pub at_seal_mm: [[f64; 3]; 3],
    /// B's tip from the ball's surface when b's pump went on, mm.
    pub seal_gap_mm: f64,
    /// Whether b's cup sealed on the ball (within [`HANDOVER_SEAL_MM`]).
    pub sealed: bool,
    /// Whether both robots' tensions confirmed the handover.
    pub confirmed: bool,
    /// Where the object was let go: b's true tip when its pump went off, world mm.
    pub placed_at_mm: [f64; 3],
    /// The target, world mm.
    pub target_mm: [f64; 2],
    /// Horizontal distance from `placed_at_mm` to the target, mm.
    pub placed_error_mm: f64,
    /// Smallest distance between the two bodies (disks included) where it was checked
    /// (every step of the handover, every sync), mm; its plant time, s.
    pub bodies_min_distance: Option<(f64, f64)>,
    /// B's carry's status (none when the task ended before it).
    pub status: Option<RunStatus>,
    /// Why the task failed, when it did (before the collisions and the place are judged).
    pub failure: Option<String>,
    /// Plant time at the end, s (both plants).
    pub plant_time_s: f64,
    /// The phases, each with its robot (`handover`: both).
    pub phases: Vec<Phase>,
}

impl HandoverOutcome {
    /// Confirmed from the tensions, b's carry completed, no collision of either body, placed
    /// within [`PLACE_TOLERANCE_MM`].
    pub fn success(&self) -> bool {
        self.failure.is_none()
            && self.confirmed
            && self.status == Some(RunStatus::Completed)
            && self.robots.iter().all(|r| r.collisions.is_empty())
            && self.placed_error_mm <= PLACE_TOLERANCE_MM
    }

    /// The one line saying why it failed (`None` on success).
    pub fn failure_line(&self) -> Option<String> {
        if self.success() {
            return None;
        }
        let collisions: usize = self.robots.iter().map(|r| r.collisions.len()).sum();
        Some(self.failure.clone().unwrap_or_else(|| {
            format!(
                "the object was not placed: {:.2} mm from the target (at most {PLACE_TOLERANCE_MM} mm), {collisions} collision(s), b's carry {}",
                self.placed_error_mm,
                self.status.map_or("-", smarod_controller::track::status_str)
            )
        }))
    }

    /// The JSON object of `smarod task handover --json`.
    pub fn json(&self) -> serde_json::Value {
        let [a, b] = &self.robots;
        let collision = |robot: &str, c: &Collision| {
            json!({
                "robot": robot,
                "obstacle": c.name,
                "from_s": c.from_s,
                "until_s": c.until_s,
                "depth_mm": c.depth_m * 1e3,
                "point_mm": c.point_m.map(|x| x * 1e3),
                "arc_length_mm": c.arc_length_m * 1e3,
            })
        };
        let min = self
            .robots
            .iter()
            .filter_map(|r| r.min_clearance.as_ref().map(|c| (r, c)))
            .min_by(|x, y| x.1.0.total_cmp(&y.1.0));
        let robot_json = |r: &HandoverRobot| {
            json!({
                "name": r.name,
                "seed": r.seed,
                "pick_weighed_g": r.pick_weighed_g.map(|w| w.0),
                "pick_weighed_sigma_g": r.pick_weighed_g.map(|w| w.1),
                "handover_weighed_g": r.handover_weighed_g,
                "check_response_n": r.check_response_n,
                "handover_response_n": r.handover_response_n,
                "min_clearance_mm": r.min_clearance.as_ref().map(|c| c.0),
                "min_clearance_obstacle": r.min_clearance.as_ref().map(|c| c.1.clone()),
                "min_clearance_at_s": r.min_clearance.as_ref().map(|c| c.2),
                "collisions": r.collisions.len(),
            })
        };
        json!({
            "success": self.success(),
            "failure": self.failure_line(),
            "status": self.status.map(smarod_controller::track::status_str),
            "scene": self.scene,
            "seeds": [a.seed, b.seed],
            "object": self.object,
            "object_g": self.object_g,
            "weighed_g": {
                a.name.clone(): {
                    "pick_g": a.pick_weighed_g.map(|w| w.0),
                    "handover_fall_g": a.handover_weighed_g,
                },
                b.name.clone(): {
                    "handover_rise_g": b.handover_weighed_g,
                },
            },
            "handover_point_mm": self.handover_point_mm,
            "b_aim_mm": self.b_aim_mm,
            "handover_check_g": HANDOVER_CHECK_G,
            "pick_gap_mm": self.pick_gap_mm,
            "a_tip_arrived_mm": self.arrived_mm[0],
            "b_tip_arrived_mm": self.arrived_mm[1],
            "a_tip_at_seal_mm": self.at_seal_mm[0],
            "ball_at_seal_mm": self.at_seal_mm[1],
            "b_tip_at_seal_mm": self.at_seal_mm[2],
            "seal_gap_mm": self.seal_gap_mm,
            "seal_limit_mm": HANDOVER_SEAL_MM,
            "sealed": self.sealed,
            "confirmed": self.confirmed,
            "placed_at_mm": self.placed_at_mm,
            "target_mm": self.target_mm,
            "placed_error_mm": self.placed_error_mm,
            "place_tolerance_mm": PLACE_TOLERANCE_MM,
            "min_clearance_mm": min.map(|m| m.1.0),
            "min_clearance_robot": min.map(|m| m.0.name.clone()),
            "min_clearance_obstacle": min.map(|m| m.1.1.clone()),
            "bodies_min_distance_mm": self.bodies_min_distance.map(|d| d.0),
            "bodies_min_distance_at_s": self.bodies_min_distance.map(|d| d.1),
            "collisions": self.robots.iter().flat_map(|r| {
                r.collisions.iter().map(move |c| collision(&r.name, c))
            }).collect::<Vec<_>>(),
            "robots": [robot_json(a), robot_json(b)],
            "plant_time_s": self.plant_time_s,
            "phases": self.phases,
        })
    }
}

/// Brings both plants to the later one's plant time (the earlier one holds its outputs).
fn sync<'g>(a: &mut Guarded<'g, SimPlant>, b: &mut Guarded<'g, SimPlant>) -> JobResult<f64> {
    let t = a.now_s().max(b.now_s());
    for hw in [a, b] {
        hw.wait_until(t)
            .map_err(|e| hw.error(format!("waiting for the other robot: {e}")))?;
    }
    Ok(t)
}

/// The smallest distance between the two robots' bodies (backbones through the disk centres,
/// sampled every 2 mm, less both plants' disk radii), mm.
fn bodies_distance_mm(scene: &Scene, a: &SimPlant, b: &SimPlant) -> f64 {
    let world = |i: usize, p: &SimPlant| -> Vec<[f64; 3]> {
        let pts = p.body_points_m();
        let mut out = Vec::new();
        for w in pts.windows(2) {
            let len = (0..3)
                .map(|k| (w[1][k] - w[0][k]).powi(2))
                .sum::<f64>()
                .sqrt();
            let n = ((len / 2e-3).ceil() as usize).max(1);
            for j in 0..n {
                let f = j as f64 / n as f64;
                out.push(scene.to_world_mm(
                    i,
                    core::array::from_fn(|k| w[0][k] + f * (w[1][k] - w[0][k])),
                ));
            }
        }
        if let Some(last) = pts.last() {
            out.push(scene.to_world_mm(i, *last));
        }
        out
    };
    let (pa, pb) = (world(0, a), world(1, b));
    let radii_mm = (a.config().robot.disk_radius_m + b.config().robot.disk_radius_m) * 1e3;
    let mut d2 = f64::INFINITY;
    for p in &pa {
        for q in &pb {
            d2 = d2.min((0..3).map(|k| (p[k] - q[k]).powi(2)).sum::<f64>());
        }
    }
    d2.sqrt() - radii_mm
}

/// The smallest distance between the bodies so far (mm, plant time s).
struct Bodies<'s> {
    scene: &'s Scene,
    min: Option<(f64, f64)>,
}

impl Bodies<'_> {
    fn check<'g>(&mut self, a: &mut Guarded<'g, SimPlant>, b: &mut Guarded<'g, SimPlant>) {
        let t = a.now_s();
        let d = bodies_distance_mm(self.scene, a.inner(), b.inner());
        if self.min.is_none_or(|m| d < m.0) {
            self.min = Some((d, t));
        }
    }
}

/// A robot's tension loop holding it: its controllers and the tensions they hold (those of
/// its tracking run's last cycle, at its aim).
struct Loop<'c> {
    ctl: &'c mut [Box<dyn TensionController>; 3],
    desired_n: [f64; 3],
}

/// Both robots' tension loops (50 Hz) hold them at their aims until plant time `until_s`: a
/// robot behind the other runs alone until they are level, then both step together. Each
/// robot is left at its loop's mean duties over the last [`HANDOVER_RECORD_S`] (constant
/// heating).
fn in_loop_until<'g>(
    a: &mut Guarded<'g, SimPlant>,
    b: &mut Guarded<'g, SimPlant>,
    loops: &mut [Loop<'_>; 2],
    until_s: f64,
    bodies: &mut Bodies<'_>,
) -> JobResult<()> {
    let mut mean = [([0.0; 3], 0u32); 2];
    loop {
        let t = a.now_s().min(b.now_s());
        if t >= until_s - 1e-9 {
            break;
        }
        let [la, lb] = loops;
        for (i, (hw, lp)) in [(&mut *a, la), (&mut *b, lb)].into_iter().enumerate() {
            if hw.now_s() > t + 1e-9 {
                continue;
            }
            let m = hw
                .read()
                .map_err(|e| hw.error(format!("holding at the handover point: {e}")))?;
            let duties = drive_cycle(
                hw,
                lp.ctl.each_mut().map(|c| Some(&mut **c)),
                lp.desired_n,
                m.tensions_n,
                STEP_S,
            )
            .map_err(|e| hw.error(format!("holding at the handover point: {e}")))?;
            if hw.now_s() >= until_s - HANDOVER_RECORD_S - 1e-9 {
                for (s, d) in mean[i].0.iter_mut().zip(duties) {
                    *s += d;
                }
                mean[i].1 += 1;
            }
            let next = hw.now_s() + STEP_S;
            hw.wait_until(next)
                .map_err(|e| hw.error(format!("holding at the handover point: {e}")))?;
        }
        if (a.now_s() - b.now_s()).abs() < 1e-9 {
            bodies.check(a, b);
        }
    }
    // The loops' duties chatter from one cycle to the next: the heating they hand over is
    // their mean over the last recording's length.
    for (hw, (sum, n)) in [a, b].into_iter().zip(mean) {
        if n > 0 {
            hw.set_duties(sum.map(|d| d / f64::from(n)))
                .map_err(|e| hw.error(format!("holding at the handover point: {e}")))?;
        }
    }
    Ok(())
}

/// Both robots hold their outputs, stepped together every 20 ms, for `settle_s` and then
/// [`HANDOVER_RECORD_S`]: each robot's mean tensions over the recording, N.
fn hold_together<'g>(
    a: &mut Guarded<'g, SimPlant>,
    b: &mut Guarded<'g, SimPlant>,
    settle_s: f64,
    bodies: &mut Bodies<'_>,
) -> JobResult<[[f64; 3]; 2]> {
    let t0 = sync(a, b)?;
    let settle = (settle_s / STEP_S).round() as u64;
    let steps = settle + (HANDOVER_RECORD_S / STEP_S).round() as u64;
    let mut sum = [[0.0; 3]; 2];
    for k in 1..=steps {
        let t = t0 + k as f64 * STEP_S;
        for (i, hw) in [&mut *a, &mut *b].into_iter().enumerate() {
            hw.wait_until(t)
                .map_err(|e| hw.error(format!("holding at the handover point: {e}")))?;
            let m = hw
                .read()
                .map_err(|e| hw.error(format!("reading at the handover point: {e}")))?;
            if k > settle {
                for (s, v) in sum[i].iter_mut().zip(m.tensions_n) {
                    *s += v;
                }
            }
        }
        bodies.check(a, b);
    }
    let n = (steps - settle).max(1) as f64;
    Ok(sum.map(|s| s.map(|v| v / n)))
}

fn diff(after: [f64; 3], before: [f64; 3]) -> [f64; 3] {
    core::array::from_fn(|i| after[i] - before[i])
}

/// The load a tension change `response` says, in units of the check mass whose change was
/// `check`: the median over the tendons of each tendon's change over its check change, among
/// the tendons whose check change is at least [`CHECK_SHARE`] of the largest. One tendon whose
/// spring or holes held it through the check (a sliding tendon's friction flips, a spring
/// inside its hysteresis) then does not decide the load: on fig11b seed 4, a's tendon 1
/// answered the check with −0.034 N where the other seeds' answered −0.078 to −0.080 N and its
/// transfer with −0.088 N, tendons 2 and 3 as every seed's; the projection of the three on the
/// three read the 10 g ball as 17.2 g, the median 9.7 g.
fn load_from(response: [f64; 3], check: [f64; 3]) -> f64 {
    let largest = check.iter().fold(0.0f64, |m, c| m.max(c.abs()));
    if largest.is_nan() || largest <= 0.0 {
        return 0.0;
    }
    let mut ratios: Vec<f64> = (0..3)
        .filter(|&i| check[i].abs() >= CHECK_SHARE * largest)
        .map(|i| response[i] / check[i])
        .collect();
    ratios.sort_by(f64::total_cmp);
    let n = ratios.len();
    if n % 2 == 1 {
        ratios[n / 2]
    } else {
        0.5 * (ratios[n / 2 - 1] + ratios[n / 2])
    }
}

/// The smallest check change, as a share of the largest, that a tendon's ratio counts with in
/// [`load_from`] (on fig11b the slack tendons answer a 10 g check with about a third of the
/// pulling tendon's change; below a quarter a ratio is mostly the noise of its recording).
const CHECK_SHARE: f64 = 0.25;

/// The ball under robot `i`'s cup: its centre along the last segment, world mm.
fn ball_centre_mm(scene: &Scene, i: usize, p: &SimPlant, radius_mm: f64) -> [f64; 3] {
    let pts = p.body_points_m();
    let c = plan::payload_centre_m(&pts, radius_mm * 1e-3).unwrap_or(p.state().tip_m);
    scene.to_world_mm(i, c)
}

fn dist_mm(p: [f64; 3], q: [f64; 3]) -> f64 {
    (0..3).map(|k| (p[k] - q[k]).powi(2)).sum::<f64>().sqrt()
}

/// What the handover at the handover point found.
struct Transfer {
    /// A's tip, the ball's centre, b's tip when b's pump went on, world mm.
    at_seal_mm: [[f64; 3]; 3],
    seal_gap_mm: f64,
    sealed: bool,
    check_n: [[f64; 3]; 2],
    response_n: [[f64; 3]; 2],
    weighed_g: [f64; 2],
}

/// The handover with both robots at the handover point holding their outputs (phases in the
/// module docs). B's pump is on at its end; a's is still on.
fn transfer<'g>(
    scene: &Scene,
    a: &mut Guarded<'g, SimPlant>,
    b: &mut Guarded<'g, SimPlant>,
    object_kg: f64,
    radius_mm: f64,
    bodies: &mut Bodies<'_>,
    loops: &mut [Loop<'_>; 2],
) -> JobResult<Transfer> {
    let check_kg = HANDOVER_CHECK_G * 1e-3;
    let hang = |hw: &mut Guarded<'_, SimPlant>, kg: f64| {
        hw.inner()
            .set_load_kg(kg)
            .map_err(|e| JobError::Runtime(format!("hanging the check mass: {e}")))
    };
    // Each robot's check is a step of the load its transfer will be, over the same range
    // and after a step of the same kind (the springs and the friction in the holes answer a
    // change of load by how much the robot carries and by which way the load went last): b
    // is loaded by one check mass after it was unloaded; a is unloaded step by step, so that
    // its transfer is an unloading after an unloading, and its check, once the transfer is
    // done, the last step of unloading two check masses.
    let until_s = a.now_s().max(b.now_s()) + HANDOVER_LOOP_HOLD_S;
    in_loop_until(a, b, loops, until_s, bodies)?;
    hang(a, 2.0 * check_kg)?;
    hang(b, check_kg)?;
    hold_together(a, b, HANDOVER_SETTLE_S, bodies)?;
    hang(a, check_kg)?;
    hang(b, 0.0)?;
    let b_off = hold_together(a, b, HANDOVER_SETTLE_S, bodies)?;
    hang(a, 0.0)?;
    hang(b, check_kg)?;
    let b_on = hold_together(a, b, HANDOVER_SETTLE_S, bodies)?;
    hang(b, 0.0)?;
    let before = hold_together(a, b, HANDOVER_SETTLE_S, bodies)?;
    // B's pump on: its cup seals on the ball when its tip is within the limit of the ball's
    // surface, and the whole load moves to b.
    b.set_pump(true)
        .map_err(|e| b.error(format!("b's pump: {e}")))?;
    let centre = ball_centre_mm(scene, 0, a.inner(), radius_mm);
    let a_tip = scene.to_world_mm(0, a.inner().state().tip_m);
    let b_tip = scene.to_world_mm(1, b.inner().state().tip_m);
    let seal_gap_mm = dist_mm(centre, b_tip) - radius_mm;
    let sealed = seal_gap_mm <= HANDOVER_SEAL_MM;
    if sealed {
        a.inner().set_pump_object_kg(0.0).map_err(plant_error)?;
        a.inner()
            .set_pump_object_radius_m(0.0)
            .map_err(plant_error)?;
        b.inner()
            .set_pump_object_kg(object_kg)
            .map_err(plant_error)?;
        b.inner()
            .set_pump_object_radius_m(radius_mm * 1e-3)
            .map_err(plant_error)?;
    }
    let after = hold_together(a, b, HANDOVER_SETTLE_S, bodies)?;
    // A's check, its cup (still on) empty: two check masses on, off one at a time.
    hang(a, 2.0 * check_kg)?;
    hold_together(a, b, HANDOVER_SETTLE_S, bodies)?;
    hang(a, check_kg)?;
    let a_one = hold_together(a, b, HANDOVER_SETTLE_S, bodies)?;
    hang(a, 0.0)?;
    let a_none = hold_together(a, b, HANDOVER_SETTLE_S, bodies)?;
    let check_n = [diff(a_none[0], a_one[0]), diff(b_on[1], b_off[1])];
    let response_n = [diff(after[0], before[0]), diff(after[1], before[1])];
    Ok(Transfer {
        at_seal_mm: [a_tip, centre, b_tip],
        seal_gap_mm,
        sealed,
        check_n,
        response_n,
        weighed_g: [
            HANDOVER_CHECK_G * load_from(response_n[0], check_n[0]),
            HANDOVER_CHECK_G * load_from(response_n[1], check_n[1]),
        ],
    })
}

/// Tracks a move whose end hands the robot over to the handover's hold: its outputs stay as
/// the last cycle left them (the pump too), and the tensions that cycle asked for (the hold's)
/// are returned. A move that did not complete is an error.
fn tracked_to_hold(
    options: &crate::TrackOptions,
    trajectory: &smarod_controller::trajectory::Trajectory,
    mv: Move<'_>,
    hw: &mut Guarded<'_, SimPlant>,
    ctl: &mut [Box<dyn TensionController>; 3],
    stop: &Option<std::sync::Arc<std::sync::atomic::AtomicBool>>,
    phases: &mut Phases,
) -> JobResult<[f64; 3]> {
    let name = mv.name;
    let mut held_n = [0.0; 3];
    hw.hold_outputs = true;
    let out = {
        let mut last = |r: &smarod_controller::log::CycleRecord<'_>| held_n = r.desired_n;
        let mut hooks = TrackHooks {
            stop: stop.clone(),
            observer: Some(Box::new(&mut last)),
            ..TrackHooks::default()
        };
        tracked_move(options, trajectory, mv, hw, ctl, &mut hooks, phases)
    };
    hw.hold_outputs = false;
    completed(hw, &out?, name)?;
    Ok(held_n)
}

/// Passes the object of the scene's first target from its first robot (a) to its second (b),
/// which places it at the target, on two fresh simulated plants (module docs). A scene that
/// cannot be used (fewer than two robots, a robot that is not the simulator, no handover
/// point both reach, no clear path) is [`JobError::BadInput`] before anything moves. A
/// handover the tensions do not confirm ends the task with [`HandoverOutcome::failure`].
pub fn handover_simulated(
    scene: &Scene,
    options: &HandoverOptions,
    hooks: &mut TrackHooks<'_>,
) -> JobResult<HandoverOutcome> {
    let wall = Instant::now();
    // 1. Check, before anything moves.
    if scene.robots.len() < 2 {
        return Err(JobError::BadInput(format!(
            "a handover needs two [[robots]], the scene has {}",
            scene.robots.len()
        )));
    }
    scene
        .validate(&options.robot)
        .map_err(|e| JobError::BadInput(e.to_string()))?;
    crate::positive_up_to("max_speed_mm_s", options.max_speed_mm_s, 100.0, "mm/s")?;
    let sims = [
        simulator_of(&scene.robots[0], "handover")?,
        simulator_of(&scene.robots[1], "handover")?,
    ];
    let (target, object) = first_task(scene, "hand over")?;
    let obstacles = [
        scene
            .obstacles_in_base(0)
            .map_err(|e| JobError::BadInput(e.to_string()))?,
        scene
            .obstacles_in_base(1)
            .map_err(|e| JobError::BadInput(e.to_string()))?,
    ];
    // The handover point: midway between the two bases.
    let (ba, bb) = (scene.robots[0].base_mm, scene.robots[1].base_mm);
    let h_mm = [0.5 * (ba[0] + bb[0]), 0.5 * (ba[1] + bb[1])];
    for i in 0..2 {
        let (reach_mm, radius_mm) = scene.reach_mm(&options.robot, i, h_mm, object.mass_g);
        if radius_mm > reach_mm {
            return Err(JobError::BadInput(format!(
                "the handover point ({:.1}, {:.1}) mm (midway between the bases) is off robot '{}''s workspace: {radius_mm:.1} mm from its axis, its reach there with {} g is {reach_mm:.1} mm",
                h_mm[0], h_mm[1], scene.robots[i].name, object.mass_g
            )));
        }
    }
    // A's cup brings the ball there; b aims at the ball's far side, one radius on toward b
    // (the ball hangs beside a's tip, along its bent last segment).
    let (dx, dy) = (bb[0] - ba[0], bb[1] - ba[1]);
    let len = dx.hypot(dy).max(1e-9);
    let b_aim_mm = [
        h_mm[0] + object.radius_mm * dx / len,
        h_mm[1] + object.radius_mm * dy / len,
    ];
    let rest_m = [0.0, 0.0];
    let pick_m = scene.to_base_xy_m(0, object.at_mm);
    let hand_m = [scene.to_base_xy_m(0, h_mm), scene.to_base_xy_m(1, b_aim_mm)];
    let goal_m = scene.to_base_xy_m(1, target.at_mm);
    let speed = options.max_speed_mm_s;
    let opts = |i: usize, load_g: f64, pretension_n: f64, ball_mm: f64| {
        plan_options(scene, i, speed, load_g, pretension_n, ball_mm)
    };
    let nominal = options.robot;
    let pre = crate::scene::CHECK_PRETENSION_N;
    let (m_g, r_mm) = (object.mass_g, object.radius_mm);
    let planned = |i: usize,
                   from: [f64; 2],
                   to: [f64; 2],
                   load_g: f64,
                   ball_mm: f64,
                   what: &str,
                   moved: bool,
                   robot: &Robot| {
        plan::plan(
            robot,
            &obstacles[i],
            from,
            to,
            &opts(i, load_g, pre, ball_mm),
        )
        .map_err(|e| plan_error(scene, what, e, moved))
    };
    let a_path = joined(
        &planned(
            0,
            rest_m,
            pick_m,
            0.0,
            0.0,
            "a: rest to the object",
            false,
            &nominal,
        )?
        .trajectory,
        &planned(
            0,
            pick_m,
            hand_m[0],
            m_g,
            r_mm,
            "a: object to the handover point",
            false,
            &nominal,
        )?
        .trajectory,
    );
    let b_path = joined(
        &planned(
            1,
            rest_m,
            hand_m[1],
            0.0,
            0.0,
            "b: rest to the handover point",
            false,
            &nominal,
        )?
        .trajectory,
        &planned(
            1,
            hand_m[1],
            goal_m,
            m_g,
            r_mm,
            "b: handover point to the target",
            false,
            &nominal,
        )?
        .trajectory,
    );
    let seeds: [u64; 2] = core::array::from_fn(|i| {
        options
            .seed
            .map(|s| s.wrapping_add(i as u64))
            .or(sims[i].seed)
            .unwrap_or(i as u64)
    });
    let run_options = task_run_options(options.max_speed_mm_s, nominal, options.fan);
    // A holds the object behind its pump; b's cup gets it at the handover.
    let mut plant_a = scene_plant(scene, &sims[0], seeds[0], m_g * 1e-3, r_mm)?;
    let mut plant_b = scene_plant(scene, &sims[1], seeds[1], 0.0, 0.0)?;
    // `--fan on` for a plant without one is refused here, before anything moves.
    for p in [&plant_a, &plant_b] {
        options.fan.resolve(p.has_fan())?;
    }
    let mut a = Guarded::new(&mut plant_a, hooks.stop.clone());
    let mut b = Guarded::new(&mut plant_b, hooks.stop.clone());
    let mut ctl_a = controllers(run_options.controller)?;
    let mut ctl_b = controllers(run_options.controller)?;
    let mut both = Phases::default();
    both.add("check", 0.0, 0.0, wall);
    let (mut pa, mut pb) = (Phases::default(), Phases::default());
    // 2. Each robot identifies itself in free space, then rests among the obstacles.
    let id_a = Model::Identified(identify_in_free_space(
        &run_options,
        a_path,
        &mut a,
        &mut ctl_a,
        &obstacles[0],
        &mut pa,
    )?);
    let id_b = Model::Identified(identify_in_free_space(
        &run_options,
        b_path,
        &mut b,
        &mut ctl_b,
        &obstacles[1],
        &mut pb,
    )?);
    // 3. A approaches the object, its cup grips the ball there, it weighs it.
    let approach = planned(
        0,
        rest_m,
        pick_m,
        0.0,
        0.0,
        "a: rest to the object (identified robot)",
        true,
        &id_a.robot(),
    )?;
    let mv = Move {
        name: "approach",
        id: &id_a,
        weighed: None,
    };
    let out = tracked_move(
        &run_options,
        &approach.trajectory,
        mv,
        &mut a,
        &mut ctl_a,
        hooks,
        &mut pa,
    )?;
    completed(&a, &out, "a's approach")?;
    let tip = scene.to_world_mm(0, a.inner().state().tip_m);
    let pick_gap_mm = (tip[0] - object.at_mm[0]).hypot(tip[1] - object.at_mm[1]);
    if pick_gap_mm > HANDOVER_SEAL_MM {
        return Err(a.error(format!(
            "a's cup missed the object: its tip is {pick_gap_mm:.2} mm from the ball's top (at most {HANDOVER_SEAL_MM} mm)"
        )));
    }
    let (a_kg, a_weighing, _) = grip_and_weigh(&mut a, &PickWeighing::default(), &mut pa)?;
    let pick_weighed = (a_weighing.estimated_load_g, a_weighing.uncertainty_g);
    // 4. Plans with the weighed mass; a carries it to the handover point while b comes there;
    // both hold their last duties at the end (a's pump on).
    let t = (a.now_s(), Instant::now());
    let pre_a = id_a.pretension_n();
    let plan_a = |from: [f64; 2], to: [f64; 2], what: &str| {
        plan::plan(
            &id_a.robot(),
            &obstacles[0],
            from,
            to,
            &opts(0, a_kg * 1e3, pre_a, r_mm),
        )
        .map_err(|e| plan_error(scene, what, e, true))
    };
    let back = plan_a(rest_m, pick_m, "a: rest to the object, carrying it")?;
    let carry = plan_a(
        pick_m,
        hand_m[0],
        "a: object to the handover point, carrying it",
    )?;
    pa.add("plan", t.0, a.now_s(), t.1);
    let b_approach = plan::plan(
        &id_b.robot(),
        &obstacles[1],
        rest_m,
        hand_m[1],
        &opts(1, 0.0, id_b.pretension_n(), 0.0),
    )
    .map_err(|e| {
        plan_error(
            scene,
            "b: rest to the handover point (identified robot)",
            e,
            true,
        )
    })?;
    sync(&mut a, &mut b)?;
    let whole = joined(&back.trajectory, &carry.trajectory);
    let mv = Move {
        name: "carry",
        id: &id_a,
        weighed: Some((a_kg, a_weighing)),
    };
    let stop = hooks.stop.clone();
    let held_a = tracked_to_hold(&run_options, &whole, mv, &mut a, &mut ctl_a, &stop, &mut pa)?;
    let mv = Move {
        name: "approach",
        id: &id_b,
        weighed: None,
    };
    let b_path = &b_approach.trajectory;
    let held_b = tracked_to_hold(&run_options, b_path, mv, &mut b, &mut ctl_b, &stop, &mut pb)?;
    // 5. The handover, both robots stepped together.
    let t = (sync(&mut a, &mut b)?, Instant::now());
    let arrived_mm = [
        scene.to_world_mm(0, a.inner().state().tip_m),
        scene.to_world_mm(1, b.inner().state().tip_m),
    ];
    let mut bodies = Bodies { scene, min: None };
    bodies.check(&mut a, &mut b);
    let mut loops = [
        Loop {
            ctl: &mut ctl_a,
            desired_n: held_a,
        },
        Loop {
            ctl: &mut ctl_b,
            desired_n: held_b,
        },
    ];
    let tr = transfer(
        scene,
        &mut a,
        &mut b,
        m_g * 1e-3,
        r_mm,
        &mut bodies,
        &mut loops,
    )?;
    let fraction = HANDOVER_CONFIRM_FRACTION * pick_weighed.0;
    let confirmed = tr.weighed_g[0] > fraction && tr.weighed_g[1] > fraction;
    let mut failure = None;
    if confirmed {
        a.set_pump(false)
            .map_err(|e| a.error(format!("a's pump: {e}")))?;
    } else {
        // B lets go of whatever it holds; a keeps the object.
        b.set_pump(false)
            .map_err(|e| b.error(format!("b's pump: {e}")))?;
        failure = Some(format!(
            "the handover was not confirmed from the tensions: a's load fell by {:.2} g, b's rose by {:.2} g (each must pass {:.2} g, half of a's {:.2} g weighing); b's tip was {:.2} mm from the ball (sealed within {HANDOVER_SEAL_MM} mm: {})",
            tr.weighed_g[0], tr.weighed_g[1], fraction, pick_weighed.0, tr.seal_gap_mm, tr.sealed
        ));
    }
    both.add("handover", t.0, a.now_s(), t.1);
    // 6. B carries it to the target with the mass its tensions said; a rests.
    let mut status = None;
    if confirmed {
        let t = (a.now_s(), Instant::now());
        place::rest(&mut a, "handover")?;
        pa.add("rest", t.0, a.now_s(), t.1);
        let plan_b = plan::plan(
            &id_b.robot(),
            &obstacles[1],
            hand_m[1],
            goal_m,
            &opts(1, tr.weighed_g[1].max(0.0), id_b.pretension_n(), r_mm),
        )
        .map_err(|e| {
            plan_error(
                scene,
                "b: handover point to the target, carrying it",
                e,
                true,
            )
        })?;
        let w = crate::weigh::Weighing {
            estimated_load_g: tr.weighed_g[1],
            uncertainty_g: f64::NAN,
            observation: "tensions",
        };
        let mv = Move {
            name: "carry",
            id: &id_b,
            weighed: Some((tr.weighed_g[1].max(0.0) * 1e-3, w)),
        };
        let out = tracked_move(
            &run_options,
            &plan_b.trajectory,
            mv,
            &mut b,
            &mut ctl_b,
            hooks,
            &mut pb,
        )?;
        status = Some(out.report.status);
        if out.report.status == RunStatus::Stopped {
            return Err(JobError::Stopped);
        }
    }
    // The carry's end switched b's outputs off: the ball falls where b's cup is.
    let tip_m = b.inner().state().tip_m;
    b.set_pump(false)
        .map_err(|e| b.error(format!("releasing the object: {e}")))?;
    let plant_time_s = sync(&mut a, &mut b)?;
    bodies.check(&mut a, &mut b);
    let placed_at_mm = scene.to_world_mm(1, tip_m);
    let placed_error_mm =
        (placed_at_mm[0] - target.at_mm[0]).hypot(placed_at_mm[1] - target.at_mm[1]);
    let rec_a = body_record(a.inner(), &obstacles[0]);
    let rec_b = body_record(b.inner(), &obstacles[1]);
    drop(a);
    drop(b);
    let mut phases = both.0;
    for (p, name) in [(pa, &scene.robots[0].name), (pb, &scene.robots[1].name)] {
        phases.extend(p.0.into_iter().map(|mut ph| {
            ph.robot = Some(name.clone());
            ph
        }));
    }
    phases.sort_by(|x, y| x.start_s.total_cmp(&y.start_s));
    let robot = |i: usize, rec: crate::world::BodyRecord, pick| HandoverRobot {
        name: scene.robots[i].name.clone(),
        seed: seeds[i],
        pick_weighed_g: pick,
        handover_weighed_g: tr.weighed_g[i],
        check_response_n: tr.check_n[i],
        handover_response_n: tr.response_n[i],
        min_clearance: rec.0,
        collisions: rec.1,
    };
    Ok(HandoverOutcome {
        scene: scene.name.clone(),
        object: object.name.clone(),
        object_g: m_g,
        robots: [robot(0, rec_a, Some(pick_weighed)), robot(1, rec_b, None)],
        handover_point_mm: h_mm,
        b_aim_mm,
        pick_gap_mm,
        arrived_mm,
        at_seal_mm: tr.at_seal_mm,
        seal_gap_mm: tr.seal_gap_mm,
        sealed: tr.sealed,
        confirmed,
        placed_at_mm,
        target_mm: target.at_mm,
        placed_error_mm,
        bodies_min_distance: bodies.min,
        status,
        failure,
        plant_time_s,
        phases,
    })
}

#[cfg(test)]
mod tests {
    use super::load_from;

    #[test]
    fn one_tendon_held_through_the_check_does_not_decide_the_load() {
        // fig11b seed 4, robot a: tendon 1 answered the check with less than half of what
        // its transfer and every other seed's check gave; tendons 2 and 3 agree on 0.97.
        let check = [-0.0339, 0.0253, 0.0263];
        let transfer = [-0.0875, 0.0245, 0.0255];
        let w = load_from(transfer, check);
        assert!((w - 0.968).abs() < 0.01, "{w}");
        // What the projection of the three on the three reads.
        let dot = |x: [f64; 3], y: [f64; 3]| (0..3).map(|i| x[i] * y[i]).sum::<f64>();
        assert!(dot(transfer, check) / dot(check, check) > 1.7);
    }

    #[test]
    fn a_clean_response_reads_its_ratio_and_a_tiny_check_row_is_left_out() {
        assert!((load_from([-0.16, 0.05, 0.05], [-0.08, 0.025, 0.025]) - 2.0).abs() < 1e-12);
        // Tendon 3's check change is below a quarter of the largest: only 1 and 2 count.
        let w = load_from([-0.08, 0.025, 0.9], [-0.08, 0.025, 0.001]);
        assert!((w - 1.0).abs() < 1e-12, "{w}");
        assert_eq!(load_from([0.1; 3], [0.0; 3]), 0.0);
    }
}
