//! The weighing job (`smarod weigh`, `smarod.weigh`): weighing by differences against a scale
//! calibration with known masses (`smarod_estimation::scale`), on the simulated plant or any
//! hardware.
//!
//! The routine: bend the robot to its weighing pose (by default the duties at which spring 1's
//! bend tension reads [`DEFAULT_BEND_N`], found on the robot in the room it is in), hold those
//! duties and let it warm up; put a heavier mass on and
//! off once (shakedown); the scale calibration (each known mass in `scale_g` weighed once per
//! pass, passes alternately ascending and descending); then each load to weigh, every grasp
//! from an empty tip after the same settling and after the same mass was put on and off once
//! (the conditioning: the springs' hysteresis remembers the previous load, by up to 10 g at
//! 100 g in the tensions; after one closed loop with the mass itself the grasp that counts
//! depends far less on what came before). Every grasp is recorded as its response (tension
//! changes and, with a tracker, the tip's motion); the calibration's responses and their
//! scatter are the scale, logged in the outcome.

use smarod_controller::Hardware;
use smarod_controller::fault::{Fault, FaultCounters, MonitorConfig, WatchdogRule};
use smarod_estimation::routine::{
    BendError, BendPose, BendSearch, BendTarget, GraspRecord, WeighRoutine, find_bend, record_grasp,
};
use smarod_estimation::scale::{
    Evidence, Response, ScaleCalibration, ScalePoint, ScaleWeighConfig, TrackerFit,
    TrackerSelection,
};
use smarod_estimation::weigh::{WeighError, WeighEstimate};
use smarod_sim_plant::SimPlant;

use crate::plant::PlantRod;
use crate::with_onsets;
use crate::world::SceneWorld;
use crate::{Guarded, JobError, JobResult, PlantSpec, in_range, positive_up_to};

/// Longest weighing, s of plant time: six hours (warm-up and a scale calibration of 7 masses ×
/// 2 passes take about 3 h at the defaults; each further load 9 min).
pub const MAX_WEIGH_PLANT_TIME_S: f64 = 6.0 * 3600.0;

/// Evidence the estimator uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Observation {
    /// The tracker when the measurements have a tracked tip, else the tensions.
    #[default]
    Auto,
    /// The tension changes only (the tracker is not used even when there is one).
    Tensions,
    /// The tracked tip's motion.
    Tracker,
}

/// The weighing pose's bend tension by default, N: the bend at which 100 g still moves the tip
/// 0.3 mm per gram (the pose of duties 0.5, 0.1, 0.1 on the built-in plant at 22 °C, where the
/// routine was first designed: 3.34 N after its warm-up; at 0.45 the robot hangs nearly
/// straight at 100 g and the sensitivity falls to a third). A choice of pose, not a plant
/// value: the search reaches it on whatever robot it runs on.
pub const DEFAULT_BEND_N: f64 = 3.3;

/// Duty of the slack springs 2 and 3 in the bend pose by default.
pub const DEFAULT_SLACK_DUTY: f64 = 0.1;

/// How the weighing pose is set.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum WeighPose {
    /// These constant duties (the pose then depends on the room: the same duties bend the
    /// robot further in a warmer one).
    Duties([f64; 3]),
    /// Spring 1's duty found on the robot so that its bend tension reads the target
    /// ([`find_bend`]), springs 2 and 3 at the slack duty.
    Bend(BendTarget),
}

impl Default for WeighPose {
    fn default() -> Self {
        WeighPose::Bend(BendTarget {
            bend_n: DEFAULT_BEND_N,
            slack_duty: DEFAULT_SLACK_DUTY,
        })
    }
}

impl WeighPose {
    /// The highest duty the pose may hold (the firmware's heat limit is raised just above it).
    pub fn highest_duty(&self) -> f64 {
        match self {
            WeighPose::Duties(d) => d.iter().copied().fold(0.0, f64::max),
            WeighPose::Bend(t) => BendSearch::new(*t).max_duty.max(t.slack_duty),
        }
    }
}

/// Everything a weighing takes besides the plant and the seed, in the CLI's units.
#[derive(Debug, Clone, PartialEq)]
pub struct WeighOptions {
    /// Simulation: grams put on the tip for the (first) weighing (hidden from the estimator).
    pub load_g: f64,
    /// Simulation: further loads weighed on the same plant after the first, in this order.
    pub more_loads_g: Vec<f64>,
    /// Known masses of the scale calibration, g.
    pub scale_g: Vec<f64>,
    /// Passes of the scale calibration (alternately ascending and descending), ≥ 2.
    pub scale_passes: usize,
    /// How the weighing pose is set.
    pub pose: WeighPose,
    /// Mass put on and taken off once first (SMA shakedown), g; 0 skips it.
    pub shakedown_g: f64,
    /// Wait at the weighing duties before the calibration, s, from the start of the pose
    /// search (which is part of it; a search that takes longer ends it).
    pub warm_up_s: f64,
    /// Settling time after each load change, s.
    pub settle_s: f64,
    /// Averaging window of each recording, s.
    pub record_s: f64,
    /// Evidence to use.
    pub observation: Observation,
    /// Largest misfit of an explained response.
    pub max_misfit: f64,
    /// A scale calibration measured before (by the same routine on the same robot): the
    /// calibration grasps are skipped (about 2 h of plant time at the defaults; the warm-up
    /// and the shakedown still run, the robot has to be back in its weighing state).
    pub scale: Option<ScaleRecord>,
}

/// The routine settings a scale calibration depends on: a saved one is only reused by a
/// weighing with the same.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ScaleRoutine {
    /// Known masses, g.
    pub scale_g: Vec<f64>,
    /// Passes.
    pub scale_passes: usize,
    /// The weighing pose.
    pub pose: WeighPose,
    /// Settling after each load change, s.
    pub settle_s: f64,
    /// Averaging window, s.
    pub record_s: f64,
}

/// One calibration grasp as saved: its mass and response (tip rows `None` without a tracker).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ScaleGrasp {
    /// Known mass, g.
    pub mass_g: f64,
    /// Tension changes, N.
    pub tension_change_n: [f64; 3],
    /// Tip motion, m, when tracked.
    pub tip_motion_m: Option<[f64; 3]>,
    /// Tensions just before the grasp, N (the robot's calibrated state).
    pub tensions_before_n: [f64; 3],
}

/// A scale calibration as `smarod weigh --scale-file` saves and reuses it: the grasps it is
/// fitted from, the routine that measured them and what it was measured on.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ScaleRecord {
    /// File format version (1).
    pub format: u32,
    /// What the calibration was measured on (`simulation, seed 2, plant built-in (…)` or
    /// `robot /dev/ttyACM0`).
    pub measured_on: String,
    /// The routine's settings.
    pub routine: ScaleRoutine,
    /// Standard error of a mean tension in its recordings, N.
    pub tension_noise_of_mean_n: f64,
    /// The grasps, in the order measured.
    pub grasps: Vec<ScaleGrasp>,
}

/// Format version of [`ScaleRecord`].
pub const SCALE_RECORD_FORMAT: u32 = 2;

impl ScaleRecord {
    /// Reads a record written by [`ScaleRecord::save`].
    pub fn load(path: &std::path::Path) -> JobResult<Self> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| JobError::bad("scale_file", format!("{}: {e}", path.display())))?;
        let not_scale = |e: serde_json::Error| {
            JobError::bad(
                "scale_file",
                format!("{}: not a scale calibration: {e}", path.display()),
            )
        };
        // The format first: an older file's routine has other fields.
        let value: serde_json::Value = serde_json::from_str(&text).map_err(not_scale)?;
        let Some(format) = value.get("format").and_then(serde_json::Value::as_u64) else {
            return Err(JobError::bad(
                "scale_file",
                format!(
                    "{}: not a scale calibration: no `format` number",
                    path.display()
                ),
            ));
        };
        if format != u64::from(SCALE_RECORD_FORMAT) {
            return Err(JobError::bad(
                "scale_file",
                format!(
                    "{}: format {format} (this version reads {SCALE_RECORD_FORMAT}; format 1 was \
                     measured at fixed duties, before the weighing pose was found by its bend \
                     tension: measure the calibration again)",
                    path.display(),
                ),
            ));
        }
        let r: ScaleRecord = serde_json::from_value(value).map_err(not_scale)?;
        r.check_plausible()
            .map_err(|e| JobError::bad("scale_file", format!("{}: {e}", path.display())))?;
        Ok(r)
    }

    /// Refuses values no robot measures (a damaged or hand-edited file): masses outside
    /// 0..=200 g, tensions outside what the springs give, a tip that moved more than the
    /// robot is long, a noise past 1 N. Names the grasp (1-based) and the key.
    fn check_plausible(&self) -> Result<(), String> {
        let max_n = smarod_cosserat::MAX_TENSION_N;
        let within = |key: String, v: f64, lo: f64, hi: f64, unit: &str| {
            if v.is_finite() && (lo..=hi).contains(&v) {
                Ok(())
            } else {
                Err(format!(
                    "{key} = {} is outside {lo}..={hi} {unit}",
                    crate::num(v)
                ))
            }
        };
        within(
            "tension_noise_of_mean_n".into(),
            self.tension_noise_of_mean_n,
            0.0,
            1.0,
            "N",
        )?;
        for (i, g) in self.grasps.iter().enumerate() {
            let at = |key: &str| format!("grasp {}: {key}", i + 1);
            within(at("mass_g"), g.mass_g, 0.0, 200.0, "g")?;
            for v in g.tension_change_n {
                within(at("tension_change_n"), v, -max_n, max_n, "N")?;
            }
            for v in g.tensions_before_n {
                within(at("tensions_before_n"), v, -max_n, max_n, "N")?;
            }
            for v in g.tip_motion_m.into_iter().flatten() {
                within(at("tip_motion_m"), v, -0.2, 0.2, "m")?;
            }
        }
        Ok(())
    }

    /// Writes the record as JSON.
    pub fn save(&self, path: &std::path::Path) -> JobResult<()> {
        let text = serde_json::to_string_pretty(self)
            .map_err(|e| JobError::Runtime(format!("scale file: {e}")))?;
        std::fs::write(path, text + "\n")
            .map_err(|e| JobError::Runtime(format!("scale file {}: {e}", path.display())))
    }

    /// Refuses a record measured on something else or by another routine than `measured_on`
    /// and `routine`.
    /// The twin is the simulated plant behind the firmware: a calibration measured on one is
    /// one of the other (`twin, ` before the plant's name is not a different robot).
    pub fn check(&self, measured_on: &str, routine: &ScaleRoutine) -> JobResult<()> {
        let robot = |s: &'_ str| s.strip_prefix("twin, ").unwrap_or(s).to_string();
        if robot(&self.measured_on) != robot(measured_on) {
            return Err(JobError::bad(
                "scale_file",
                format!(
                    "was measured on {}, this weighing runs on {measured_on}: calibrate again \
                     (another file name) on this robot",
                    self.measured_on
                ),
            ));
        }
        if &self.routine != routine {
            return Err(JobError::bad(
                "scale_file",
                format!(
                    "was measured with {:?}, this weighing uses {routine:?}: the response of a \
                     grasp depends on them",
                    self.routine
                ),
            ));
        }
        Ok(())
    }

    fn points(&self) -> Vec<ScalePoint> {
        self.grasps
            .iter()
            .map(|g| {
                let mut rows = [f64::NAN; 6];
                rows[..3].copy_from_slice(&g.tension_change_n);
                if let Some(t) = g.tip_motion_m {
                    rows[3..].copy_from_slice(&t);
                }
                ScalePoint {
                    mass_kg: g.mass_g * 1e-3,
                    response: Response { rows },
                }
            })
            .collect()
    }
}

impl WeighOptions {
    /// The settings a scale calibration depends on.
    pub fn scale_routine(&self) -> ScaleRoutine {
        ScaleRoutine {
            scale_g: self.scale_g.clone(),
            scale_passes: self.scale_passes,
            pose: self.pose,
            settle_s: self.settle_s,
            record_s: self.record_s,
        }
    }
}

impl Default for WeighOptions {
    fn default() -> Self {
        Self {
            load_g: 20.0,
            more_loads_g: Vec::new(),
            // Closer at the light end, where static friction makes the response S-shaped
            // (a 0–10 g knot gap read 7 g about 0.7 g low).
            scale_g: vec![5.0, 10.0, 20.0, 35.0, 50.0, 70.0, 100.0],
            scale_passes: 2,
            pose: WeighPose::default(),
            shakedown_g: 100.0,
            // After the heating comes on, the tension of the hot spring keeps rising for about
            // an hour (seed 2: +0.1 N over the first 1.2 h at 0.5 duty), and a calibration made
            // during that drift reads later loads up to 5 g heavy.
            warm_up_s: 3600.0,
            // The simulated springs drift for minutes after a load comes off.
            settle_s: 200.0,
            record_s: 10.0,
            observation: Observation::Auto,
            max_misfit: ScaleWeighConfig::default().max_misfit,
            scale: None,
        }
    }
}

/// How a weighing ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WeighStatus {
    /// An estimate.
    Ok,
    /// The load is above the calibrated range.
    OverRange,
    /// The response is not one a load on the tip gives.
    Unexplained,
    /// The pose does not show the load.
    NotObservable,
}

impl WeighStatus {
    /// The name the CLI and Python report.
    pub fn name(self) -> &'static str {
        match self {
            WeighStatus::Ok => "ok",
            WeighStatus::OverRange => "over_range",
            WeighStatus::Unexplained => "unexplained",
            WeighStatus::NotObservable => "not_observable",
        }
    }
}

/// One estimate or why there is none.
#[derive(Debug, Clone, PartialEq)]
pub struct Verdict {
    /// How it ended.
    pub status: WeighStatus,
    /// Why there is no estimate, when there is none.
    pub message: Option<String>,
    /// The estimate, when there is one.
    pub estimate: Option<WeighEstimate>,
}

impl Verdict {
    fn of(result: Result<WeighEstimate, WeighError>) -> JobResult<Verdict> {
        let (status, e) = match result {
            Ok(e) => {
                return Ok(Verdict {
                    status: WeighStatus::Ok,
                    message: None,
                    estimate: Some(e),
                });
            }
            Err(e @ WeighError::OverRange { .. }) => (WeighStatus::OverRange, e),
            Err(e @ WeighError::Unexplained { .. }) => (WeighStatus::Unexplained, e),
            Err(e @ WeighError::NotObservable { .. }) => (WeighStatus::NotObservable, e),
            Err(e) => return Err(JobError::Runtime(e.to_string())),
        };
        Ok(Verdict {
            status,
            message: Some(e.to_string()),
            estimate: None,
        })
    }

    fn json(&self, true_g: Option<f64>) -> serde_json::Value {
        let est = self.estimate.as_ref();
        let g = est.map(|e| e.estimated_load_kg * 1e3);
        serde_json::json!({
            "status": self.status.name(),
            "message": self.message,
            "estimated_load_g": g,
            "uncertainty_g": est.map(|e| e.uncertainty_kg * 1e3),
            "error_g": g.zip(true_g).map(|(e, t)| e - t),
            "observation": est.map(|e| e.observation.name()),
            "misfit": est.map(|e| e.misfit),
        })
    }
}

/// One load weighed.
#[derive(Debug, Clone, PartialEq)]
pub struct LoadWeighing {
    /// The load placed, g (simulation; NaN: an unknown object).
    pub load_g: f64,
    /// The recordings before and after the grasp.
    pub record: GraspRecord,
    /// The estimate with the chosen evidence.
    pub verdict: Verdict,
    /// The tensions-only estimate beside it, when the chosen evidence is the tracker.
    pub tensions_only: Option<Verdict>,
    /// With the tracker: the tip-alone and the joint estimates as they are (before the
    /// selection and its widening), for comparison.
    pub tracker_fits: Option<[Verdict; 2]>,
    /// Tensions just before the grasp minus their mean over the calibration's grasps, N: how
    /// far the robot is from the state it was calibrated in.
    pub state_shift_n: [f64; 3],
}

impl LoadWeighing {
    fn json(&self, sim: bool) -> serde_json::Value {
        let true_g = Some(self.load_g).filter(|_| sim);
        let mut v = self.verdict.json(true_g);
        v["true_load_g"] = serde_json::json!(true_g);
        v["tensions_only"] = self
            .tensions_only
            .as_ref()
            .map_or(serde_json::Value::Null, |t| t.json(true_g));
        v["tracker_fits"] = self.tracker_fits.as_ref().map_or(
            serde_json::Value::Null,
            |[t, j]| serde_json::json!({ "tip_alone": t.json(true_g), "joint": j.json(true_g) }),
        );
        v["state_shift_n"] = serde_json::json!(self.state_shift_n);
        v["tensions_before_n"] = serde_json::json!(self.record.before.snapshot.tensions_n);
        v["tensions_after_n"] = serde_json::json!(self.record.after.snapshot.tensions_n);
        v
    }
}

/// The result of a weighing job.
#[derive(Debug, Clone, PartialEq)]
pub struct WeighOutcome {
    /// Every load weighed, in order (at least one).
    pub weighings: Vec<LoadWeighing>,
    /// The scale calibration.
    pub scale: ScaleCalibration,
    /// The calibration masses, g, and passes.
    pub scale_g: Vec<f64>,
    /// Passes of the calibration.
    pub scale_passes: usize,
    /// The evidence of the primary estimates.
    pub evidence: Evidence,
    /// Standard error of a mean tension in the recordings, N.
    pub tension_noise_of_mean_n: f64,
    /// The duties of the weighing pose.
    pub duties: [f64; 3],
    /// The pose search, when the pose is a bend tension.
    pub pose_search: Option<BendPose>,
    /// The scale calibration's grasps, to save and reuse (`measured_on` empty: the caller
    /// names it).
    pub scale_record: ScaleRecord,
    /// True when the calibration was a saved one (`WeighOptions::scale`), not measured now.
    pub scale_reused: bool,
    /// The tracker's estimator chosen on the calibration's grasps (leave one grasp out).
    pub tracker_selection: Option<TrackerSelection>,
    /// Every fault the weighing saw (a watchdog trip re-armed, its recording redone).
    pub faults: Vec<Fault>,
    /// Flags counted.
    pub fault_counters: FaultCounters,
    /// The simulated plant's rod solves and failures, in a simulated weighing.
    pub plant_rod: Option<PlantRod>,
}

impl WeighOutcome {
    /// The first weighing.
    pub fn first(&self) -> &LoadWeighing {
        // `weigh_core` always weighs at least one load.
        &self.weighings[0]
    }

    /// The outcome as the JSON object of `smarod weigh --json`: the first weighing's keys at
    /// the top, every weighing in `weighings`, the scale in `scale`.
    pub fn json(&self, backend: &str, seed: Option<u64>) -> serde_json::Value {
        let sim = backend == "simulation";
        let mut v = self.first().json(sim);
        v["backend"] = serde_json::json!(backend);
        v["seed"] = serde_json::json!(seed.filter(|_| sim));
        v["evidence"] = serde_json::json!(self.evidence.observation().name());
        v["weighings"] = self.weighings.iter().map(|w| w.json(sim)).collect();
        v["tension_noise_of_mean_n"] = serde_json::json!(self.tension_noise_of_mean_n);
        v["duties"] = serde_json::json!(self.duties);
        v["pose_search"] = self
            .pose_search
            .as_ref()
            .map_or(serde_json::Value::Null, |p| {
                serde_json::json!({
                    "bend_n": p.bend_n,
                    "steps": p.steps.iter().map(|s| serde_json::json!({
                        "duty": s.duty, "bend_n": s.bend_n, "time_s": s.time_s,
                    })).collect::<Vec<_>>(),
                })
            });
        v["faults"] = serde_json::json!(self.faults);
        v["fault_counters"] = serde_json::json!(self.fault_counters);
        v["plant_rod"] = serde_json::json!(self.plant_rod);
        let rep = self.scale.repeatability();
        let tip = self.scale.has_tip();
        v["scale"] = serde_json::json!({
            "measured_on": self.scale_record.measured_on,
            "reused": self.scale_reused,
            "masses_g": self.scale_g,
            "passes": self.scale_passes,
            "repeatability_tension_n": [rep[0], rep[1], rep[2]],
            "repeatability_tip_mm": if tip {
                Some([rep[3] * 1e3, rep[4] * 1e3, rep[5] * 1e3])
            } else {
                None
            },
            "knots": self.scale.knots().iter().map(|k| serde_json::json!({
                "mass_g": k.mass_kg * 1e3,
                "repeats": k.count,
                "tension_change_n": [k.mean[0], k.mean[1], k.mean[2]],
                "tip_motion_mm": if tip {
                    Some([k.mean[3] * 1e3, k.mean[4] * 1e3, k.mean[5] * 1e3])
                } else {
                    None
                },
                "spread_tensions_g": k.spread_g[0],
                "spread_tracker_g": if tip { Some(k.spread_g[1]) } else { None },
            })).collect::<Vec<_>>(),
            "tracker_selection": self.tracker_selection.map(|t| serde_json::json!({
                "picked": t.picked.name(),
                "tip_alone_rms_g": t.tip_rms_kg * 1e3,
                "joint_rms_g": t.joint_rms_kg * 1e3,
                "tip_alone_z_rms": t.tip_z_rms,
                "joint_z_rms": t.joint_z_rms,
                "paired_t": t.paired_t,
                "grasps": t.grasps,
            })),
        });
        v
    }
}

fn hw_err<H: Hardware>(hw: &Guarded<'_, H>, e: impl std::fmt::Display) -> JobError {
    hw.error(e)
}

/// Checked routine settings.
struct Plan {
    routine: WeighRoutine,
    pose: WeighPose,
    warm_up_s: f64,
    shakedown_kg: f64,
    scale_kg: Vec<f64>,
    passes: usize,
    observation: Observation,
    config: ScaleWeighConfig,
    scale: Option<ScaleRecord>,
    scale_routine: ScaleRoutine,
}

fn plan(options: &WeighOptions, loads: usize, load_checked: bool) -> JobResult<Plan> {
    let max_g = 200.0;
    if load_checked {
        in_range("load_g", options.load_g, 0.0, max_g, "g")?;
        for &w in &options.more_loads_g {
            in_range("load_g", w, 0.0, max_g, "g")?;
        }
    }
    if options.scale_g.len() < 2 {
        return Err(JobError::bad(
            "scale_g",
            format!(
                "{} mass(es): the scale calibration needs at least two",
                options.scale_g.len()
            ),
        ));
    }
    for &m in &options.scale_g {
        positive_up_to("scale_g", m, max_g, "g")?;
    }
    if !(2..=10).contains(&options.scale_passes) {
        return Err(JobError::bad(
            "scale_passes",
            format!(
                "{} is out of range: must be within 2..=10 (the repeats measure the scatter)",
                options.scale_passes
            ),
        ));
    }
    match options.pose {
        WeighPose::Duties(duties) => {
            for (i, d) in duties.iter().enumerate() {
                if !(d.is_finite() && (0.0..=1.0).contains(d)) {
                    return Err(JobError::bad(
                        "duties",
                        format!(
                            "duty {d} of spring {} is out of range: must be within 0..=1",
                            i + 1
                        ),
                    ));
                }
            }
        }
        WeighPose::Bend(t) => {
            in_range("bend_n", t.bend_n, 0.5, 10.0, "N")?;
            in_range("slack_duty", t.slack_duty, 0.0, 1.0, "")?;
        }
    }
    positive_up_to("warm_up_s", options.warm_up_s, 4.0 * 3600.0, "s")?;
    positive_up_to("settle_s", options.settle_s, 3600.0, "s")?;
    positive_up_to("record_s", options.record_s, 3600.0, "s")?;
    in_range("shakedown_g", options.shakedown_g, 0.0, max_g, "g")?;
    positive_up_to("max_misfit", options.max_misfit, 1e6, "")?;
    let routine = WeighRoutine {
        duties: match options.pose {
            WeighPose::Duties(d) => d,
            // Found by the search before the warm-up.
            WeighPose::Bend(t) => [f64::NAN, t.slack_duty, t.slack_duty],
        },
        settle_heating_s: options.settle_s,
        settle_load_s: options.settle_s,
        record_s: options.record_s,
        ..WeighRoutine::default()
    };
    if let Some(r) = &options.scale {
        if r.routine != options.scale_routine() {
            return Err(JobError::bad(
                "scale_file",
                format!(
                    "was measured with {:?}, this weighing uses {:?}: the response of a grasp \
                     depends on them",
                    r.routine,
                    options.scale_routine()
                ),
            ));
        }
    }
    let calibration = if options.scale.is_some() {
        0
    } else {
        options.scale_g.len() * options.scale_passes
    };
    let grasps = calibration + loads;
    let grasp_s = CONDITION_S + 2.0 * (options.settle_s + options.record_s);
    // A bend search longer than the warm-up ends it (each step at most a hold, a reading and a
    // cooling hold).
    let search_s = match options.pose {
        WeighPose::Duties(_) => 0.0,
        WeighPose::Bend(t) => {
            let b = BendSearch::new(t);
            b.max_steps as f64 * (2.0 * b.settle_s + b.record_s)
        }
    };
    let plant_time_s = options.warm_up_s.max(search_s) + options.settle_s + grasps as f64 * grasp_s;
    if plant_time_s > MAX_WEIGH_PLANT_TIME_S {
        return Err(JobError::bad(
            "settle_s",
            format!(
                "{}: the weighing would take {plant_time_s:.0} s of plant time (limit {} s)",
                options.settle_s, MAX_WEIGH_PLANT_TIME_S
            ),
        ));
    }
    Ok(Plan {
        routine,
        pose: options.pose,
        warm_up_s: options.warm_up_s,
        shakedown_kg: options.shakedown_g * 1e-3,
        scale_kg: options.scale_g.iter().map(|g| g * 1e-3).collect(),
        passes: options.scale_passes,
        observation: options.observation,
        config: ScaleWeighConfig {
            max_misfit: options.max_misfit,
            ..ScaleWeighConfig::default()
        },
        scale: options.scale.clone(),
        scale_routine: options.scale_routine(),
    })
}

#[derive(Debug, thiserror::Error)]
#[error("{0}")]
struct Place(String);

/// The routine over any backend. `place(hw, kg)` puts `kg` on the tip (0 removes it, NaN: the
/// unknown object). Weighs each of `loads_kg` (NaN: unknown); the last load stays on when
/// `keep_last`.
fn weigh_core<H: Hardware>(
    hw: &mut Guarded<'_, H>,
    plan: &Plan,
    loads_kg: &[f64],
    keep_last: bool,
    place: &mut PlaceFn<'_, H>,
) -> JobResult<WeighOutcome> {
    let mut routine = plan.routine;
    // Bend at constant heating (the duties found for the bend tension, or the ones given) and
    // let the springs settle.
    let warm_up_end = hw.now_s() + plan.warm_up_s;
    let pose_search = match plan.pose {
        WeighPose::Duties(d) => {
            hw.set_duties(d).map_err(|e| hw_err(hw, e))?;
            None
        }
        WeighPose::Bend(target) => {
            let pose = find_bend(&mut *hw, &BendSearch::new(target)).map_err(|e| match e {
                BendError::Hardware(e) => hw_err(hw, e),
                e => JobError::Runtime(e.to_string()),
            })?;
            routine.duties = pose.duties;
            Some(pose)
        }
    };
    if warm_up_end > hw.now_s() {
        hw.wait_until(warm_up_end).map_err(|e| hw_err(hw, e))?;
    }
    // Shakedown: the first loading of an SMA spring at constant heating also transforms.
    if plan.shakedown_kg > 0.0 {
        put(hw, place, plan.shakedown_kg)?;
        let t = hw.now_s() + routine.settle_load_s;
        hw.wait_until(t).map_err(|e| hw_err(hw, e))?;
        put(hw, place, 0.0)?;
    }
    let (record, reused) = match &plan.scale {
        Some(r) => (r.clone(), true),
        None => (calibrate(hw, plan, &routine, place)?, false),
    };
    let points = record.points();
    let mut noise: f64 = record.tension_noise_of_mean_n;
    let befores: Vec<[f64; 3]> = record.grasps.iter().map(|g| g.tensions_before_n).collect();
    let scale = ScaleCalibration::fit(&points)
        .map_err(|e| JobError::Runtime(format!("scale calibration: {e}")))?;
    let evidence = match plan.observation {
        Observation::Tensions => Evidence::Tensions,
        Observation::Tracker if !scale.has_tip() => {
            return Err(JobError::Runtime(
                "the tracker was asked for but the measurements have no tracked tip".into(),
            ));
        }
        Observation::Tracker => Evidence::Tracker,
        Observation::Auto if scale.has_tip() => Evidence::Tracker,
        Observation::Auto => Evidence::Tensions,
    };
    // The state the calibration saw: mean and scatter of the tensions before its grasps.
    let count = befores.len().max(2) as f64;
    let state_mean: [f64; 3] =
        core::array::from_fn(|i| befores.iter().map(|b| b[i]).sum::<f64>() / count);
    let state_sd: [f64; 3] = core::array::from_fn(|i| {
        (befores
            .iter()
            .map(|b| (b[i] - state_mean[i]).powi(2))
            .sum::<f64>()
            / (count - 1.0))
            .sqrt()
    });
    let mut weighings = Vec::with_capacity(loads_kg.len());
    for (i, &kg) in loads_kg.iter().enumerate() {
        let record = grasp(hw, &routine, place, kg)?;
        noise = noise
            .max(record.before.tension_noise_of_mean_n())
            .max(record.after.tension_noise_of_mean_n());
        let response = Response::between(&record.before.snapshot, &record.after.snapshot);
        let state_shift_n: [f64; 3] =
            core::array::from_fn(|i| record.before.snapshot.tensions_n[i] - state_mean[i]);
        // Why a response may be off the curve: the robot did not come back to the state it
        // was calibrated in (4σ of the calibration's own scatter, at least 0.02 N).
        let moved = (0..3)
            .filter(|&i| state_shift_n[i].abs() > (4.0 * state_sd[i]).max(0.02))
            .map(|i| {
                format!(
                    "tension {} before the grasp {:.3} N against {:.3} ± {:.3} N in the calibration",
                    i + 1,
                    record.before.snapshot.tensions_n[i],
                    state_mean[i],
                    state_sd[i]
                )
            })
            .collect::<Vec<_>>();
        let explain = |mut v: Verdict| {
            if v.status != WeighStatus::Ok && !moved.is_empty() {
                v.message = Some(format!(
                    "{}; the robot did not return to its calibrated state ({})",
                    v.message.unwrap_or_default(),
                    moved.join(", ")
                ));
            }
            v
        };
        let verdict = explain(Verdict::of(scale.weigh(&response, evidence, &plan.config))?);
        let tensions_only = if evidence == Evidence::Tracker {
            Some(explain(Verdict::of(scale.weigh(
                &response,
                Evidence::Tensions,
                &plan.config,
            ))?))
        } else {
            None
        };
        let tracker_fits = if evidence == Evidence::Tracker {
            let of =
                |f| Verdict::of(scale.weigh_tracker_with(&response, f, &plan.config)).map(explain);
            Some([of(TrackerFit::TipAlone)?, of(TrackerFit::Joint)?])
        } else {
            None
        };
        weighings.push(LoadWeighing {
            load_g: kg * 1e3,
            record,
            verdict,
            tensions_only,
            tracker_fits,
            state_shift_n,
        });
        if !(keep_last && i + 1 == loads_kg.len()) {
            put(hw, place, 0.0)?;
        }
    }
    let tracker_selection = if evidence == Evidence::Tracker {
        scale.tracker_selection(&plan.config)
    } else {
        None
    };
    Ok(WeighOutcome {
        weighings,
        tracker_selection,
        scale,
        scale_g: plan.scale_kg.iter().map(|m| m * 1e3).collect(),
        scale_passes: plan.passes,
        evidence,
        tension_noise_of_mean_n: noise,
        duties: routine.duties,
        pose_search,
        scale_record: record,
        scale_reused: reused,
        faults: hw.supervisor_ref().faults().to_vec(),
        fault_counters: hw.supervisor_ref().counters(),
        plant_rod: None,
    })
}

/// The scale calibration's grasps: each known mass once per pass, passes alternately
/// ascending and descending.
fn calibrate<H: Hardware>(
    hw: &mut Guarded<'_, H>,
    plan: &Plan,
    routine: &WeighRoutine,
    place: &mut PlaceFn<'_, H>,
) -> JobResult<ScaleRecord> {
    let mut grasps = Vec::with_capacity(plan.scale_kg.len() * plan.passes);
    let mut noise: f64 = 0.0;
    for pass in 0..plan.passes {
        let mut masses = plan.scale_kg.clone();
        masses.sort_by(f64::total_cmp);
        if pass % 2 == 1 {
            masses.reverse();
        }
        for m in masses {
            let r = grasp(hw, routine, place, m)?;
            noise = noise
                .max(r.before.tension_noise_of_mean_n())
                .max(r.after.tension_noise_of_mean_n());
            let response = Response::between(&r.before.snapshot, &r.after.snapshot);
            let mut tension_change_n = [0.0; 3];
            tension_change_n.copy_from_slice(&response.rows[..3]);
            grasps.push(ScaleGrasp {
                mass_g: m * 1e3,
                tension_change_n,
                tip_motion_m: response
                    .has_tip()
                    .then(|| core::array::from_fn(|i| response.rows[3 + i])),
                tensions_before_n: r.before.snapshot.tensions_n,
            });
            put(hw, place, 0.0)?;
        }
    }
    Ok(ScaleRecord {
        format: SCALE_RECORD_FORMAT,
        measured_on: String::new(),
        routine: plan.scale_routine.clone(),
        tension_noise_of_mean_n: noise,
        grasps,
    })
}

type PlaceFn<'a, H> = dyn FnMut(&mut H, f64) -> Result<(), String> + 'a;

/// Puts `kg` on the tip (0: off).
fn put<H: Hardware>(hw: &mut Guarded<'_, H>, place: &mut PlaceFn<'_, H>, kg: f64) -> JobResult<()> {
    if hw.stopped() {
        return Err(JobError::Stopped);
    }
    place(hw.inner(), kg).map_err(|e| hw_err(hw, e))
}

/// Conditioning hold of each grasp, s: the mass is put on for this long and taken off before
/// the grasp that counts.
pub const CONDITION_S: f64 = 100.0;

/// One grasp: put `kg` on for [`CONDITION_S`] and off again (so the grasp that counts retraces
/// a loop the springs have just closed, whatever the robot carried before), settle empty,
/// record, put `kg` on, settle, record.
fn grasp<H: Hardware>(
    hw: &mut Guarded<'_, H>,
    routine: &WeighRoutine,
    place: &mut PlaceFn<'_, H>,
    kg: f64,
) -> JobResult<GraspRecord> {
    for attempt in 1..=MAX_GRASP_ATTEMPTS {
        let trips = hw.supervisor_ref().watchdog_trips();
        put(hw, place, kg)?;
        let t = hw.now_s() + CONDITION_S;
        hw.wait_until(t).map_err(|e| hw_err(hw, e))?;
        put(hw, place, 0.0)?;
        let record = record_grasp(hw, routine, |hw: &mut Guarded<'_, H>| {
            if hw.stopped() {
                return Err(Place("stopped".into()));
            }
            place(hw.inner(), kg).map_err(Place)
        })
        .map_err(|e| hw_err(hw, e))?;
        if hw.supervisor_ref().watchdog_trips() == trips {
            return Ok(record);
        }
        // The firmware cut the heating during this grasp: its recordings are of springs that
        // were cooling. Take the load off and do the grasp again (the supervisor re-armed).
        if attempt < MAX_GRASP_ATTEMPTS {
            put(hw, place, 0.0)?;
        }
    }
    Err(JobError::Runtime(format!(
        "the firmware's watchdog tripped in each of {MAX_GRASP_ATTEMPTS} attempts at one grasp; \
         the host is not keeping the link alive"
    )))
}

/// Attempts at one grasp whose recording a watchdog trip spoiled.
pub const MAX_GRASP_ATTEMPTS: usize = 3;

/// The weighing's supervisor: a watchdog trip is re-armed and the grasp it spoiled redone
/// (the weighing is hours of recordings; one host stall should not end it).
fn weigh_monitor() -> MonitorConfig {
    MonitorConfig {
        watchdog: WatchdogRule::Rearm,
        ..MonitorConfig::default()
    }
}

/// Weighs `options.load_g` (then `options.more_loads_g`) on a fresh simulated plant with
/// `seed`.
pub fn weigh_simulated(
    options: &WeighOptions,
    plant: &PlantSpec,
    seed: u64,
    stop: Option<std::sync::Arc<std::sync::atomic::AtomicBool>>,
) -> JobResult<WeighOutcome> {
    let loads: Vec<f64> = std::iter::once(options.load_g)
        .chain(options.more_loads_g.iter().copied())
        .map(|g| g * 1e-3)
        .collect();
    plant.refuse_load_profile("weigh")?;
    let plan = plan(options, loads.len(), true)?;
    let measured_on = simulated_plant_name(plant, seed);
    if let Some(r) = &options.scale {
        r.check(&measured_on, &options.scale_routine())?;
    }
    let mut sim = plant.plant(seed)?;
    let mut hw = Guarded::with_monitor(&mut sim, stop, weigh_monitor());
    let mut place = |p: &mut SimPlant, kg: f64| p.set_load_kg(kg).map_err(|e| e.to_string());
    let out = weigh_core(&mut hw, &plan, &loads, false, &mut place).map(|mut o| {
        o.plant_rod = Some(PlantRod::of(hw.inner()));
        o
    });
    drop(hw);
    let mut o = with_onsets(out, &plant.config.faults, |o| &mut o.faults)?;
    o.scale_record.measured_on = measured_on;
    Ok(o)
}

/// What a scale calibration on the simulated `plant` with `seed` was measured on: the seed,
/// the configuration's source and a hash of the configuration itself (64-bit FNV-1a of its
/// JSON), so that a file from another plant is told apart even under the same file name.
pub fn simulated_plant_name(plant: &PlantSpec, seed: u64) -> String {
    let text = serde_json::to_string(&plant.config).unwrap_or_default();
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in text.bytes() {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    format!(
        "simulation, seed {seed}, plant {} (config {h:016x})",
        plant.source.as_deref().unwrap_or("built-in")
    )
}

/// Weighs on a hardware (the robot, the twin); `place(hw, kg)` puts `kg` on the tip (0:
/// remove it). The object weighed is `object_kg`, or with `None` an unknown one (`place` gets
/// NaN: ask the operator). `options.load_g` is not used.
pub fn weigh_on_hardware<H: Hardware>(
    options: &WeighOptions,
    hardware: &mut H,
    stop: Option<std::sync::Arc<std::sync::atomic::AtomicBool>>,
    object_kg: Option<f64>,
    mut place: impl FnMut(&mut H, f64) -> Result<(), String>,
) -> JobResult<WeighOutcome> {
    let plan = plan(options, 1, false)?;
    let mut hw = Guarded::with_monitor(hardware, stop, weigh_monitor());
    weigh_core(
        &mut hw,
        &plan,
        &[object_kg.unwrap_or(f64::NAN)],
        false,
        &mut place,
    )
}

/// Cooling after the weighing of `track --adapt`, s.
pub const ADAPT_COOL_S: f64 = 300.0;

/// The weighing of `track --adapt`: the default routine, tensions only (what the robot has
/// during a task), on a simulated plant carrying nothing yet. Puts `load_kg` on and returns the
/// estimate (kg, ≥ 0). The load stays on; the heating goes off for [`ADAPT_COOL_S`].
pub(crate) fn weigh_for_adapt(
    hw: &mut Guarded<'_, SimPlant>,
    load_kg: f64,
) -> JobResult<(f64, Weighing)> {
    let mut place = |p: &mut SimPlant, kg: f64| p.set_load_kg(kg).map_err(|e| e.to_string());
    let options = PickWeighing::default().options();
    let (kg, w, _) = weigh_tensions_only_and_cool(hw, &options, load_kg, &mut place)?;
    Ok((kg, w))
}

/// How a pick weighs: the scale calibration to reuse (none: measured now, on the tip, with
/// the calibration masses) and the warm-up at the weighing's duties.
#[derive(Debug, Clone, PartialEq)]
pub struct PickWeighing {
    /// A scale calibration measured before on this robot by the same routine
    /// ([`ScaleRecord::check`]); `None`: the calibration masses are weighed first.
    pub scale: Option<ScaleRecord>,
    /// The warm-up at the weighing's constant duties before the first grasp, s.
    pub warm_up_s: f64,
}

impl Default for PickWeighing {
    fn default() -> Self {
        Self {
            scale: None,
            warm_up_s: WeighOptions::default().warm_up_s,
        }
    }
}

impl PickWeighing {
    /// The weighing's options (tensions only: what the robot has during a task).
    pub(crate) fn options(&self) -> WeighOptions {
        WeighOptions {
            observation: Observation::Tensions,
            warm_up_s: self.warm_up_s,
            scale: self.scale.clone(),
            ..WeighOptions::default()
        }
    }
}

/// The weighing of a pick: the calibration masses go on and off the tip as in
/// [`weigh_for_adapt`] (unless `how` reuses a scale calibration), the unknown object is gripped
/// by the suction pump (the plant's `pump_object_kg`, which the estimator never sees) and stays
/// gripped. The calibration masses are the world's: an operator's hand on the plant. Returns
/// the estimate, kg, its weighing, and the scale calibration when one was measured.
pub(crate) fn weigh_pick<H: SceneWorld>(
    hw: &mut Guarded<'_, H>,
    how: &PickWeighing,
) -> JobResult<(f64, Weighing, Option<ScaleRecord>)> {
    // The operator is asked to take a mass off only when one is on (releasing the object is
    // the pump's).
    let mut mass_on = false;
    let mut place = |p: &mut H, kg: f64| {
        if kg.is_nan() {
            return p.set_pump(true).map_err(|e| e.to_string());
        }
        if kg == 0.0 {
            p.set_pump(false).map_err(|e| e.to_string())?;
            if !mass_on {
                return Ok(());
            }
        }
        mass_on = kg > 0.0;
        p.put_mass_kg(kg)
    };
    let (kg, w, o) = weigh_tensions_only_and_cool(hw, &how.options(), f64::NAN, &mut place)?;
    Ok((kg, w, (!o.scale_reused).then_some(o.scale_record)))
}

/// The routine of `options`, tensions only, weighing `load_kg` (NaN: the unknown object `place`
/// grips); the load stays on and the heating goes off for [`ADAPT_COOL_S`].
fn weigh_tensions_only_and_cool<H: Hardware>(
    hw: &mut Guarded<'_, H>,
    options: &WeighOptions,
    load_kg: f64,
    place: &mut PlaceFn<'_, H>,
) -> JobResult<(f64, Weighing, WeighOutcome)> {
    let plan = plan(options, 1, false)?;
    let o = weigh_core(hw, &plan, &[load_kg], true, place)?;
    // Heating off with the load kept on: the run starts from cool springs, as one without a
    // weighing does (starting from the weighing pose's hot spring put the first seconds of
    // the circle 13 % of L off).
    hw.set_duties([0.0; 3]).map_err(|e| hw_err(hw, e))?;
    let t = hw.now_s() + ADAPT_COOL_S;
    hw.wait_until(t).map_err(|e| hw_err(hw, e))?;
    let v = &o.first().verdict;
    let est = v.estimate.ok_or_else(|| {
        JobError::Runtime(format!(
            "adapt: weighing gave no load: {}",
            v.message.clone().unwrap_or_default()
        ))
    })?;
    let weighing = Weighing {
        estimated_load_g: est.estimated_load_kg * 1e3,
        uncertainty_g: est.uncertainty_kg * 1e3,
        observation: est.observation.name(),
    };
    Ok((est.estimated_load_kg.max(0.0), weighing, o))
}

/// What the weighing of `adapt` found.
#[derive(Debug, Clone, PartialEq)]
pub struct Weighing {
    /// Estimated load, g.
    pub estimated_load_g: f64,
    /// Its 1σ uncertainty, g.
    pub uncertainty_g: f64,
    /// The evidence used (`tensions`, `tracker`, `both`).
    pub observation: &'static str,
}

impl Weighing {
    pub(crate) fn json(w: Option<&Weighing>) -> serde_json::Value {
        match w {
            None => serde_json::Value::Null,
            Some(w) => serde_json::json!({
                "estimated_load_g": w.estimated_load_g,
                "uncertainty_g": w.uncertainty_g,
                "observation": w.observation,
            }),
        }
    }
}
