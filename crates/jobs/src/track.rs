//! The tracking job (`smarod track`, `smarod.track`): trajectory → IK → tension controllers →
//! duties, FK shape sensing every cycle, optionally after a calibration and a weighing.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use serde::Serialize;
use serde_json::json;
use smarod_controller::Hardware;
use smarod_controller::log::CycleRecord;
use smarod_controller::log::{LogOptions, RunLog, RunStatus};
use smarod_controller::reach::UnreachableSegment;
use smarod_controller::sense::{LoadObserver, LoadObserverConfig, SenseConfig, Sensor};
use smarod_controller::tension::{Pid, PidConfig, RbfSmc, RbfSmcConfig, TensionController};
use smarod_controller::track::{
    Correction, CorrectionSource, LoadSample, Progress, SlowDown, TrackConfig, TrackError,
    TrackReport, Tracker,
};
use smarod_controller::trajectory::{
    BUILTIN_NAMES, Drawing, ProjectionOptions, Timing, Trajectory, project,
};
use smarod_cosserat::{Friction, Gravity, Robot};
use smarod_estimation::calibrate::{
    Calibration, CalibrationConfig, calibrate_at, slack_floor_n, trajectory_moments_nm,
};
use smarod_sim_plant::load_profile::{LoadProfile, ProfileOrigin};

use smarod_controller::fault::{Fault, FaultCounters};
pub use smarod_controller::tension::{AtRest, FLOOR_TOLERANCE_SIGMAS};
use smarod_controller::tension::{
    Shakedown, ShakedownConfig, ShakedownError, raised_floor_n, run_shakedown,
};

use crate::plant::{PlantRod, plant_error};
use crate::weigh::Weighing;
use crate::{FaultEnd, Guarded, JobError, JobResult, PlantSpec, in_range, limits, with_onsets};

/// The tension controller of each spring.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ControllerKind {
    /// RBF network + sliding mode (the paper's).
    #[default]
    Rbf,
    /// PID with anti-windup (baseline).
    Pid,
}

impl ControllerKind {
    /// The name the CLI and the run log use.
    pub fn name(self) -> &'static str {
        match self {
            ControllerKind::Rbf => "rbf",
            ControllerKind::Pid => "pid",
        }
    }
}

/// The outer position correction.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum CorrectionKind {
    /// No outer loop: tensions from the IK alone.
    #[default]
    Off,
    /// On the tip estimated from the measured tensions (shape sensing).
    Estimated,
    /// On an external tracker's tip (the simulator has one).
    Tracked,
}

impl CorrectionKind {
    /// The name the CLI and the run log use.
    pub fn name(self) -> &'static str {
        match self {
            CorrectionKind::Off => "off",
            CorrectionKind::Estimated => "estimated",
            CorrectionKind::Tracked => "tracked",
        }
    }
}

/// Everything a tracking run takes besides the plant and the seed. In the units the CLI
/// speaks (mm, g, mm/s); the job converts to SI.
#[derive(Debug, Clone, PartialEq)]
pub struct TrackOptions {
    /// A built-in drawing (heart, w, h, u, t, whut, circle, square) or a CSV file of
    /// x_mm,y_mm[,t_s].
    pub trajectory: String,
    /// The controller's model of the robot.
    pub robot: Robot,
    /// Capstan friction of the model, overriding the robot's (0: none).
    pub mu: Option<f64>,
    /// Gravity direction, base frame.
    pub gravity: Gravity,
    /// Mass on the tip, g: on the simulated plant, and what the controller believes unless
    /// `assume_load_g` or `adapt` says otherwise.
    pub load_g: f64,
    /// The load the controller believes instead of `load_g`, g.
    pub assume_load_g: Option<f64>,
    /// Weigh first (the weighing job with its defaults), then track with the estimate.
    pub adapt: bool,
    /// Simulation: a load that changes during the drawing, `T:G,T:G,...` (plant time in s from
    /// the start of the drawing : grams; [`LoadProfile`]), on the plant only (its secret);
    /// replaces `load_g` and the plant config's `[robot] load_profile`. The controller believes
    /// the profile's first value (the load at the start, as `load_g` tells it), or
    /// `assume_load_g`, unless `load_belief` says otherwise.
    pub load_profile: Option<String>,
    /// What the controller takes the carried load to be during the run.
    pub load_belief: LoadBelief,
    /// The springs' stiffness at constant heating, N/m, for [`LoadBelief::Online`]: what an
    /// identification measured (the robot file's `[spring] stiffness_n_per_m`).
    pub spring_stiffness_n_per_m: Option<f64>,
    /// Tension controller per spring.
    pub controller: ControllerKind,
    /// Largest tip speed along the drawing, mm/s.
    pub max_speed_mm_s: f64,
    /// Path length at the start over which the speed ramps up from a fifth of the maximum, mm.
    pub ease_in_mm: f64,
    /// Time the reference waits at each sharp corner, s.
    pub corner_dwell_s: f64,
    /// Tension added to all three tendons, N.
    pub pretension_n: f64,
    /// Outer position correction.
    pub correction: CorrectionKind,
    /// Integral gain of the outer correction, 1/s.
    pub correction_gain_per_s: f64,
    /// Largest shift of the target by the correction, mm.
    pub correction_max_mm: f64,
    /// Calibrate the model first when the hardware has a tip tracker, on poses of the drawing
    /// itself (the ring when it needs no bend), and raise the pretension above a spring found
    /// resting higher than it.
    pub calibrate: bool,
    /// When to run a shakedown before the run (`smarod shakedown`: each spring's cold rest,
    /// reach, speed and warm floor, from the load cells alone) and raise the pretension above a
    /// spring that cools back only above it.
    pub shakedown: ShakedownChoice,
    /// The run log (MCAP).
    pub log: LogChoice,
    /// Whether the loop uses the robot's fan on the springs' falling side.
    pub fan: FanChoice,
    /// A task's world in the run log (`/scene/world`, `/body/clearance`); none for a drawing.
    pub log_scene: Option<smarod_controller::log::LogScene>,
}

/// What the controller takes the carried load to be during a run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum LoadBelief {
    /// The load it was told or weighed before the run, the whole run.
    #[default]
    Fixed,
    /// Estimated every cycle from the measured tensions ([`smarod_controller::sense::LoadObserver`]),
    /// starting from the load it was told.
    Online,
    /// Simulation only, for comparison: the plant's true load at every cycle (an oracle).
    Told,
}

impl LoadBelief {
    /// The belief of the flags `online_load` (the estimate) and `told_load_profile` (the
    /// oracle); neither is [`LoadBelief::Fixed`], both are refused.
    pub fn from_flags(online_load: bool, told_load_profile: bool) -> JobResult<Self> {
        match (online_load, told_load_profile) {
            (true, true) => Err(JobError::bad(
                "online_load",
                "and told_load_profile: choose one (the estimate, or the oracle)",
            )),
            (true, false) => Ok(LoadBelief::Online),
            (false, true) => Ok(LoadBelief::Told),
            (false, false) => Ok(LoadBelief::Fixed),
        }
    }

    /// The name the log and the JSON use.
    pub fn name(self) -> &'static str {
        match self {
            LoadBelief::Fixed => "fixed",
            LoadBelief::Online => "online",
            LoadBelief::Told => "told",
        }
    }
}

/// Whether a run uses the robot's fan ([`smarod_controller::tension::FanLoop`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum FanChoice {
    /// When the robot reports one ([`Hardware::has_fan`]).
    #[default]
    Auto,
    /// Always: a robot without a fan is refused.
    On,
    /// Never.
    Off,
}

impl FanChoice {
    /// The fan loop for a robot that has a fan (`has_fan`) or not; `On` without one is bad
    /// input.
    pub fn resolve(self, has_fan: bool) -> JobResult<Option<smarod_controller::tension::FanLoop>> {
        match (self, has_fan) {
            (FanChoice::Off, _) | (FanChoice::Auto, false) => Ok(None),
            (FanChoice::On, false) => Err(JobError::bad(
                "fan",
                "on: the robot has no fan (on the simulator: [fan] present = true in the plant \
                 config)",
            )),
            (_, true) => Ok(Some(smarod_controller::tension::FanLoop::default())),
        }
    }
}

impl Default for TrackOptions {
    fn default() -> Self {
        Self {
            trajectory: "heart".into(),
            robot: Robot::paper(),
            mu: None,
            gravity: Gravity::HANGING,
            load_g: 0.0,
            assume_load_g: None,
            adapt: false,
            load_profile: None,
            load_belief: LoadBelief::Fixed,
            spring_stiffness_n_per_m: None,
            controller: ControllerKind::Rbf,
            max_speed_mm_s: 0.8,
            ease_in_mm: 3.0,
            corner_dwell_s: 1.0,
            pretension_n: 0.5,
            correction: CorrectionKind::Off,
            correction_gain_per_s: 0.5,
            correction_max_mm: 10.0,
            calibrate: true,
            shakedown: ShakedownChoice::Auto,
            log: LogChoice::Default,
            fan: FanChoice::Auto,
            log_scene: None,
        }
    }
}

/// When the shakedown runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ShakedownChoice {
    /// When no calibration with a tip tracker runs (that one measures the springs' floors on
    /// the drawing's own poses).
    #[default]
    Auto,
    /// Always, before the calibration.
    On,
    /// Never.
    Off,
}

impl ShakedownChoice {
    /// Whether the shakedown runs for a run that was (`calibrated`) or was not calibrated
    /// with a tip tracker first.
    pub fn runs(self, calibrated: bool) -> bool {
        match self {
            ShakedownChoice::Auto => !calibrated,
            ShakedownChoice::On => true,
            ShakedownChoice::Off => false,
        }
    }

    /// The name the CLI and the log use.
    pub fn name(self) -> &'static str {
        match self {
            ShakedownChoice::Auto => "auto",
            ShakedownChoice::On => "on",
            ShakedownChoice::Off => "off",
        }
    }
}

/// Where the run log goes.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub enum LogChoice {
    /// No log.
    Off,
    /// `track-NAME.mcap` in the current folder (NAME: the drawing's name).
    #[default]
    Default,
    /// This file.
    File(PathBuf),
}

impl LogChoice {
    fn path(&self, trajectory_name: &str) -> Option<PathBuf> {
        match self {
            LogChoice::Off => None,
            LogChoice::Default => Some(PathBuf::from(format!("track-{trajectory_name}.mcap"))),
            LogChoice::File(p) => Some(p.clone()),
        }
    }
}

/// The result of a tracking job.
#[derive(Debug, Clone, PartialEq)]
pub struct TrackOutcome {
    /// The tracker's report (status, errors per trajectory and letter, log path).
    pub report: TrackReport,
    /// The calibration run before, if any.
    pub calibration: Option<Calibration>,
    /// The pretension the run used, N: the option's, or higher when the calibration found a
    /// spring resting above it ([`slack_floor_n`]: floor + [`AtRest::margin_n`]).
    pub pretension_n: f64,
    /// The load on the plant, g (`TrackOptions::load_g`).
    pub true_load_g: f64,
    /// The load the controller used, g.
    pub believed_load_g: f64,
    /// The weighing of `adapt`, if any.
    pub weighing: Option<Weighing>,
    /// The shakedown before the run, if one ran.
    pub shakedown: Option<Shakedown>,
    /// Every fault the run saw (the last one ended it when `report.status` is `fault`).
    pub faults: Vec<Fault>,
    /// Flags counted (overruns, capped duties, heat-limit and watchdog trips).
    pub fault_counters: FaultCounters,
    /// The simulated plant's rod solves and how many failed (the shape was kept), in a
    /// simulated run.
    pub plant_rod: Option<PlantRod>,
    /// The load the controller used against the plant's profile, in a run with one.
    pub load_score: Option<LoadScore>,
}

/// How close the load the controller used came to the plant's load profile (grams, seconds
/// from the start of the drawing).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LoadScore {
    /// Where the controller's load came from (`fixed`, `online`, `told`).
    pub belief: &'static str,
    /// The load at the end, g (the online estimate's, or the one held).
    pub final_estimate_g: f64,
    /// The plant's load at the end, g.
    pub final_true_g: f64,
    /// Largest |used − true| over the drawing, leaving out the first
    /// [`LOAD_SETTLE_S`] after the start of each change, g.
    pub max_error_g: f64,
    /// Largest time from the start of a change until the load used stays within
    /// [`LOAD_BAND_G`] of the truth up to the next change, s (`None`: one never did; 0 without
    /// a change).
    pub lag_s: Option<f64>,
    /// Fraction of the drawing's cycles whose true load lies within ±2σ of the online
    /// estimate (`None` without one).
    pub coverage_2sigma: Option<f64>,
    /// Each change of the profile.
    pub changes: Vec<LoadChangeScore>,
}

/// One change of the load profile (a ramp or a step) and how the load used followed it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LoadChangeScore {
    /// Its start and end, s from the start of the drawing.
    pub start_s: f64,
    /// Its end, s.
    pub end_s: f64,
    /// The load before and after, g.
    pub from_g: f64,
    /// The load after, g.
    pub to_g: f64,
    /// Time from its start until the load used passed half-way from `from_g` to `to_g`, s.
    pub halfway_after_s: Option<f64>,
    /// Time from its start until the load used stayed within [`LOAD_BAND_G`] up to the next
    /// change, s.
    pub within_band_after_s: Option<f64>,
}

/// Time after the start of each change that [`LoadScore::max_error_g`] leaves out, s.
pub const LOAD_SETTLE_S: f64 = 10.0;

/// The band of [`LoadScore::lag_s`], g.
pub const LOAD_BAND_G: f64 = 3.0;

impl LoadScore {
    /// The score of `samples` against `profile`.
    pub fn of(belief: LoadBelief, samples: &[LoadSample], profile: &LoadProfile) -> Option<Self> {
        let last = samples.last()?;
        let err_g = |s: &LoadSample| (s.estimate_kg - s.true_kg).abs() * 1e3;
        let starts = profile.change_starts_s();
        let ends = profile.change_ends_s();
        let settling = |t: f64| starts.iter().any(|&s| t >= s && t < s + LOAD_SETTLE_S);
        let max_error_g = samples
            .iter()
            .filter(|s| !settling(s.time_s))
            .map(err_g)
            .fold(0.0, f64::max);
        let changes: Vec<LoadChangeScore> = starts
            .iter()
            .zip(&ends)
            .enumerate()
            .map(|(j, (&start_s, &end_s))| {
                let next_s = starts.get(j + 1).copied().unwrap_or(f64::INFINITY);
                let window: Vec<&LoadSample> = samples
                    .iter()
                    .filter(|s| s.time_s >= start_s && s.time_s < next_s)
                    .collect();
                let (from_kg, to_kg) = (
                    profile.mass_kg_at(start_s - 1e-9),
                    profile.mass_kg_at(end_s),
                );
                let half_kg = 0.5 * (from_kg + to_kg);
                let rising = to_kg > from_kg;
                let halfway_after_s = window
                    .iter()
                    .find(|s| (s.estimate_kg >= half_kg) == rising)
                    .map(|s| s.time_s - start_s);
                // The first sample after the last one outside the band.
                let within_band_after_s = match window.iter().rposition(|s| err_g(s) > LOAD_BAND_G)
                {
                    None => window.first().map(|_| 0.0),
                    Some(i) => window.get(i + 1).map(|s| s.time_s - start_s),
                };
                LoadChangeScore {
                    start_s,
                    end_s,
                    from_g: from_kg * 1e3,
                    to_g: to_kg * 1e3,
                    halfway_after_s,
                    within_band_after_s,
                }
            })
            .collect();
        let lag_s = changes
            .iter()
            .try_fold(0.0, |lag: f64, c| c.within_band_after_s.map(|t| lag.max(t)));
        let with_sigma: Vec<(f64, f64)> = samples
            .iter()
            .filter_map(|s| {
                s.sigma_kg
                    .map(|sigma| ((s.estimate_kg - s.true_kg).abs(), sigma))
            })
            .collect();
        let coverage_2sigma = (!with_sigma.is_empty()).then(|| {
            with_sigma
                .iter()
                .filter(|(e, sigma)| *e <= 2.0 * sigma)
                .count() as f64
                / with_sigma.len() as f64
        });
        Some(Self {
            belief: belief.name(),
            final_estimate_g: last.estimate_kg * 1e3,
            final_true_g: last.true_kg * 1e3,
            max_error_g,
            lag_s,
            coverage_2sigma,
            changes,
        })
    }
}

impl TrackOutcome {
    /// The one line of the fault that ended the run, when one did.
    pub fn fault_line(&self) -> Option<String> {
        if self.report.status != RunStatus::Fault {
            return None;
        }
        Some(
            FaultEnd {
                faults: self.faults.clone(),
                counters: self.fault_counters,
            }
            .line(),
        )
    }

    /// The keys every run's JSON carries about faults: `faults`, `fault_counters`, and in a
    /// simulated run `plant_rod` (the plant's rod solves and failures).
    pub fn fault_json(&self) -> serde_json::Value {
        json!({
            "faults": self.faults,
            "fault_counters": self.fault_counters,
            "plant_rod": self.plant_rod,
        })
    }
}

impl TrackOutcome {
    /// The `smarod track --json` object (`smarod.track(...).to_dict()` adds `seed`): the
    /// report's metrics, the calibration and the loads.
    pub fn json(&self) -> serde_json::Value {
        let outcome = self;
        let r = &outcome.report;
        let letters: Vec<serde_json::Value> = r
            .labels
            .iter()
            .map(|l| {
                json!({
                    "label": l.label,
                    "max_error_pct": l.tracked.map(|s| s.max_pct),
                    "mean_error_pct": l.tracked.map(|s| s.mean_pct),
                    "max_error_est_pct": l.estimated.max_pct,
                    "mean_error_est_pct": l.estimated.mean_pct,
                })
            })
            .collect();
        let weighing = match &outcome.weighing {
            None => serde_json::Value::Null,
            Some(w) => json!({
                "estimated_load_g": w.estimated_load_g,
                "uncertainty_g": w.uncertainty_g,
                "observation": w.observation,
            }),
        };
        let mut out = json!({
            "status": smarod_controller::track::status_str(r.status),
            "trajectory": r.trajectory,
            "max_error_pct": r.tracked.map(|s| s.max_pct),
            "mean_error_pct": r.tracked.map(|s| s.mean_pct),
            "max_error_est_pct": r.estimated.max_pct,
            "mean_error_est_pct": r.estimated.mean_pct,
            "points": r.points,
            "cycles": r.cycles,
            "plant_time_s": r.plant_time_s,
            "max_tension_error_n": r.max_tension_error_n,
            "fk_failures": r.fk_failures,
            "coverage_2sigma": r.sensing.map(|s| s.coverage_2sigma),
            "sense_max_error_mm": r.sensing.map(|s| s.max_error_m * 1e3),
            "sense_mean_error_mm": r.sensing.map(|s| s.mean_error_m * 1e3),
            "mean_sigma_mm": r.sensing.map(|s| s.mean_sigma_m * 1e3),
            "lead_in_s": r.lead_in_s,
            "settled": r.settled,
            "slowed_down_s": r.slowed_down_s,
            "slowest_rate": r.slowest_rate,
            "coverage_2sigma_unchecked": r.sensing.map(|s| s.coverage_2sigma_unchecked),
            "sense_bound_scale": r.sensing.map(|s| serde_json::json!({
                "final": s.bound_scale[0], "min": s.bound_scale[1], "max": s.bound_scale[2],
                "checks": s.bound_checks,
            })),
            "letters": letters,
            "log": r.log.as_ref().map(|p| p.display().to_string()),
            "calibration": outcome.calibration.as_ref().map_or(serde_json::Value::Null, calibration_json),
            "pretension_n": outcome.pretension_n,
            "true_load_g": outcome.true_load_g,
            "believed_load_g": outcome.believed_load_g,
            "weighing": weighing,
            "shakedown": outcome.shakedown.as_ref().map(|s| s.json()),
            "faults": outcome.faults,
            "fault_counters": outcome.fault_counters,
            "plant_rod": outcome.plant_rod,
        });
        // Only a run with a fan says so: a run without one prints what it did before fans.
        if let Some(f) = r.mean_fan_duty {
            out["fan"] = json!({"mean_duty": f});
        }
        if let Some(obj) = out.as_object_mut() {
            obj.extend(outcome.load_json());
        }
        out
    }

    /// The keys about a load that changes, for `track` and `task pick-and-track`: the online
    /// estimate (`load_estimate_g`, `load_sigma_g`, `load_steps`), the score against the
    /// plant's profile (`load_belief`, `load_true_g`, `load_max_error_g`, `load_lag_s`,
    /// `load_coverage_2sigma`, `load_changes`) and the stretches out of reach (`unreachable`).
    /// Only a run with an online estimate, a load profile or a point out of reach has them: the
    /// others print what they did before these existed.
    pub fn load_json(&self) -> serde_json::Map<String, serde_json::Value> {
        let r = &self.report;
        let mut out = serde_json::Map::new();
        if let Some(e) = &r.load_estimate {
            out.insert("load_estimate_g".into(), json!(e.mass_kg * 1e3));
            out.insert("load_sigma_g".into(), json!(e.sigma_kg * 1e3));
            out.insert("load_steps".into(), json!(e.steps));
        }
        if !r.unreachable.is_empty() || r.load_estimate.is_some() || self.load_score.is_some() {
            out.insert("unreachable".into(), unreachable_json(&r.unreachable));
        }
        if let Some(s) = &self.load_score {
            out.insert("load_belief".into(), json!(s.belief));
            out.insert("load_estimate_g".into(), json!(s.final_estimate_g));
            out.insert("load_true_g".into(), json!(s.final_true_g));
            out.insert("load_max_error_g".into(), json!(s.max_error_g));
            out.insert("load_lag_s".into(), json!(s.lag_s));
            out.insert("load_coverage_2sigma".into(), json!(s.coverage_2sigma));
            out.insert("load_changes".into(), json!(s.changes));
        }
        out
    }
}

impl LoadScore {
    /// The table's line: where the load came from, where it ended against the truth, the
    /// largest error outside the settling after each change, the lag and the 2σ coverage.
    pub fn line(&self) -> String {
        let lag = match (self.lag_s, self.changes.is_empty()) {
            (_, true) => "no change".to_string(),
            (Some(s), false) => format!("within {LOAD_BAND_G} g {s:.1} s after a change at most"),
            (None, false) => format!("not within {LOAD_BAND_G} g after a change"),
        };
        let coverage = self.coverage_2sigma.map_or_else(String::new, |c| {
            format!("; ±2σ held the truth on {:.1} % of the cycles", c * 100.0)
        });
        format!(
            "load            {} {:.2} g at the end (true {:.2} g); largest error {:.2} g ({LOAD_SETTLE_S} s after each change on); {lag}{coverage}",
            self.belief, self.final_estimate_g, self.final_true_g, self.max_error_g
        )
    }
}

/// The stretches out of reach ([`TrackReport::unreachable`]), in mm, g and s.
pub fn unreachable_json(segments: &[UnreachableSegment]) -> serde_json::Value {
    let mm = |p: [f64; 2]| [p[0] * 1e3, p[1] * 1e3];
    segments
        .iter()
        .map(|s| {
            json!({
                "start_s": s.start_s,
                "end_s": s.end_s,
                "cycles": s.cycles,
                "load_g": s.load_kg * 1e3,
                "reference_mm": mm(s.reference_m),
                "tracked_mm": mm(s.tracked_m),
                "shortfall_mm": s.shortfall_m * 1e3,
                "tension_limited": s.tension_limited,
            })
        })
        .collect()
}

/// What the progress callback sees.
pub type TrackProgress = Progress;

/// The progress callback of a job.
pub type ProgressFn<'a> = Box<dyn FnMut(&Progress) + 'a>;

/// The per-cycle observer of [`TrackHooks`].
pub type ObserverFn<'a> = Box<dyn FnMut(&CycleRecord<'_>) + 'a>;

/// The hooks a caller gives a job: a stop flag (Ctrl-C), a progress callback and an observer.
#[derive(Default)]
pub struct TrackHooks<'a> {
    /// Set it to end the run (calibration and weighing included) at the next cycle.
    pub stop: Option<Arc<AtomicBool>>,
    /// Called every control cycle of the tracking run.
    pub progress: Option<ProgressFn<'a>>,
    /// Called once the tracker is built, with its number of cycles (to size a progress bar).
    pub started: Option<Box<dyn FnMut(u64) + 'a>>,
    /// Called with every cycle's record, what the log gets (e.g. a live view).
    pub observer: Option<ObserverFn<'a>>,
}

impl std::fmt::Debug for TrackHooks<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("TrackHooks")
            .field("stop", &self.stop)
            .field("progress", &self.progress.is_some())
            .finish()
    }
}

/// Checked inputs of a run, before anything moves.
pub(crate) struct Prepared {
    robot: Robot,
    load_kg: f64,
    /// The load carried over time (simulation: the plant's profile, with an object the pump
    /// grips besides it), and where it starts.
    pub(crate) load_profile: Option<(LoadProfile, ProfileOrigin)>,
    /// The online load estimate's settings, when the run estimates it.
    observer: Option<LoadObserverConfig>,
    pub(crate) believed_kg: f64,
    trajectory: Trajectory,
    pub(crate) projection: ProjectionOptions,
    pub(crate) config: TrackConfig,
    pub(crate) log: Option<PathBuf>,
}

fn trajectory_error(name: &str, e: impl std::fmt::Display) -> JobError {
    JobError::bad("trajectory", format!("{name}: {e}"))
}

/// The drawing of a built-in name or a CSV file; a path that does not exist says so.
fn drawing(name: &str) -> JobResult<Drawing> {
    let builtin = BUILTIN_NAMES.contains(&name.to_ascii_lowercase().as_str());
    let looks_like_file = name.contains('/')
        || name.contains(std::path::MAIN_SEPARATOR)
        || name.to_ascii_lowercase().ends_with(".csv");
    if !builtin && looks_like_file && !Path::new(name).exists() {
        return Err(trajectory_error(
            name,
            "file not found (and not a built-in drawing)",
        ));
    }
    let d = Drawing::from_name_or_file(name).map_err(|e| trajectory_error(name, e))?;
    if d.points.len() < 2 {
        return Err(trajectory_error(
            name,
            format!(
                "has {} point(s): a trajectory needs at least 2",
                d.points.len()
            ),
        ));
    }
    Ok(d)
}

/// The log's folder must exist before anything moves.
fn check_log_path(path: &Path) -> JobResult<()> {
    crate::check_output_path(path).map_err(|e| JobError::bad("log", e))
}

pub(crate) fn prepare(options: &TrackOptions) -> JobResult<Prepared> {
    prepare_with(options, None)
}

/// [`prepare`] with a timed trajectory given (`Some((trajectory, name))`: a plan; the log's
/// default name is `track-NAME.mcap`) instead of `options.trajectory`'s drawing.
pub(crate) fn prepare_with(
    options: &TrackOptions,
    given: Option<(Trajectory, &str)>,
) -> JobResult<Prepared> {
    let max_g = smarod_cosserat::MAX_LOAD_KG * 1e3;
    let load_kg = in_range("load_g", options.load_g, 0.0, max_g, "g")? * 1e-3;
    let believed_kg = match options.assume_load_g {
        Some(g) => in_range("assume_load_g", g, 0.0, max_g, "g")? * 1e-3,
        None => load_kg,
    };
    if options.adapt && options.assume_load_g.is_some() {
        return Err(JobError::bad(
            "assume_load_g",
            "cannot be given with adapt (the weighing finds the load)",
        ));
    }
    let load_profile = options
        .load_profile
        .as_deref()
        .map(|text| {
            LoadProfile::parse(text, smarod_sim_plant::plant::MAX_LOAD_KG)
                .map_err(|e| JobError::bad("load_profile", e.to_string()))
        })
        .transpose()?;
    if load_profile.is_some() && (options.load_g != 0.0 || options.adapt) {
        return Err(JobError::bad(
            "load_profile",
            "cannot be given with load_g or adapt (the profile is the load on the plant)",
        ));
    }
    let observer = observer_config(options)?;
    let mut robot = options.robot;
    if let Some(mu) = options.mu {
        if !mu.is_finite() || mu < 0.0 {
            return Err(JobError::bad(
                "mu",
                format!("{mu} is out of range: the friction coefficient must be finite and >= 0"),
            ));
        }
        robot.friction = if mu > 0.0 {
            Friction::Capstan { mu }
        } else {
            Friction::None
        };
    }
    // The timing's own limit is in m/s; say it in the option's unit, naming the option.
    let max_speed_mm_s = options.max_speed_mm_s;
    if !(max_speed_mm_s.is_finite() && max_speed_mm_s > 0.0 && max_speed_mm_s <= 100.0) {
        return Err(JobError::bad(
            "max_speed_mm_s",
            format!("{max_speed_mm_s} is out of range: must be within 0 (exclusive) ..=100 mm/s"),
        ));
    }
    if !(options.ease_in_mm.is_finite() && options.ease_in_mm >= 0.0) {
        return Err(JobError::bad(
            "ease_in_mm",
            format!("{} is out of range: must be >= 0 mm", options.ease_in_mm),
        ));
    }
    if !(options.corner_dwell_s.is_finite() && (0.0..=60.0).contains(&options.corner_dwell_s)) {
        return Err(JobError::bad(
            "corner_dwell_s",
            format!(
                "{} is out of range: must be within 0..=60 s",
                options.corner_dwell_s
            ),
        ));
    }
    let (trajectory, log) = match given {
        Some((trajectory, name)) => (trajectory, options.log.path(name)),
        None => {
            let drawing = drawing(&options.trajectory)?;
            let log = options.log.path(&drawing.name);
            let timing = Timing {
                max_speed_m_per_s: max_speed_mm_s * 1e-3,
                corner_dwell_s: options.corner_dwell_s,
                ease_in_m: options.ease_in_mm * 1e-3,
                ..Timing::default()
            };
            let trajectory = drawing
                .timed(&timing)
                .map_err(|e| trajectory_error(&options.trajectory, e))?;
            (trajectory, log)
        }
    };
    if let Some(path) = &log {
        check_log_path(path)?;
    }
    let correction = |source| {
        Some(Correction {
            source,
            gain_per_s: options.correction_gain_per_s,
            max_m: options.correction_max_mm * 1e-3,
        })
    };
    let config = TrackConfig {
        load_kg: believed_kg,
        gravity: options.gravity.unit(),
        pretension_n: options.pretension_n,
        correction: match options.correction {
            CorrectionKind::Off => None,
            CorrectionKind::Estimated => correction(CorrectionSource::Estimated),
            CorrectionKind::Tracked => correction(CorrectionSource::Tracked),
        },
        slow_down: Some(SLOW_DOWN),
        ..TrackConfig::default()
    };
    check_bounds(&trajectory, &config, options, log.is_some())?;
    let projection = ProjectionOptions {
        load_kg: believed_kg,
        gravity: options.gravity,
        pretension_n: options.pretension_n,
    };
    // Refuse unreachable points before anything moves.
    project(&trajectory, &robot, &projection)
        .map_err(|e| trajectory_error(&options.trajectory, e))?;
    let mut prepared = Prepared {
        robot,
        load_kg,
        load_profile: None,
        observer,
        believed_kg,
        trajectory,
        projection,
        config,
        log,
    };
    if let Some(profile) = load_profile {
        prepared.set_load_profile(profile, options);
    }
    Ok(prepared)
}

impl Prepared {
    /// The controller believes `kg` (IK projection, tracking loop and shape sensing).
    pub(crate) fn believe(&mut self, kg: f64) {
        self.believed_kg = kg;
        self.config.load_kg = kg;
        self.projection.load_kg = kg;
    }

    /// The plant's load follows `profile` (from the start of the drawing); the controller
    /// believes its first value (the load at the start, as `load_g` tells it) unless
    /// `assume_load_g` says otherwise.
    fn set_load_profile(&mut self, profile: LoadProfile, options: &TrackOptions) {
        self.load_kg = profile.mass_kg_at(0.0);
        if options.assume_load_g.is_none() {
            self.believe(self.load_kg);
        }
        self.load_profile = Some((profile, ProfileOrigin::default()));
    }
}

/// The online load observer's settings for `options`, or `None` when the run does not
/// estimate the load online; its spring stiffness must be given (identified).
fn observer_config(options: &TrackOptions) -> JobResult<Option<LoadObserverConfig>> {
    if options.load_belief != LoadBelief::Online {
        return Ok(None);
    }
    let Some(k) = options.spring_stiffness_n_per_m else {
        return Err(JobError::bad(
            "spring_stiffness_n_per_m",
            "is missing: the online load estimate needs the springs' stiffness at constant \
             heating (identified: `smarod identify --write` puts it in the robot file's \
             [spring] stiffness_n_per_m)",
        ));
    };
    if !(k.is_finite() && k > 0.0 && k <= 1e4) {
        return Err(JobError::bad(
            "spring_stiffness_n_per_m",
            format!("{k} is out of range: must be within 0 (exclusive) ..=1e4 N/m"),
        ));
    }
    Ok(Some(LoadObserverConfig {
        spring_stiffness_n_per_m: k,
        ..LoadObserverConfig::default()
    }))
}

/// The drawing waits for a spring that cannot follow its tension (its duty at 0 and still
/// above it, or at full duty and below): from a lag of 0.08 N (above the 0.02-0.06 N the tension
/// loop swings by when it holds a point, measured on the default plant) down to a fifth of the
/// plant's rate at 0.13 N; at most half the drawing's own duration is lost to it.
pub const SLOW_DOWN: SlowDown = SlowDown {
    lag_n: 0.08,
    band_n: 0.05,
    min_rate: 0.2,
    max_lost_fraction: 0.5,
};

/// The lead-in after a calibration or a shakedown, s: their last pose or spring leaves a
/// spring hot, and close to three of the springs' cooling time constants (11 s in the
/// shakedown's cooling curves) bring it back to the first point's tension.
const COOL_DOWN_LEAD_IN_S: f64 = 30.0;

/// After a calibration or a shakedown the lead-in also waits until every spring is within
/// this of its first tension (averaged over a second), N: holding a point, the tension loop's
/// error swings by 0.02-0.06 N within a second on the default plant, so 0.05 N on the mean is
/// a spring that has arrived; a spring that cools slower than three of the default's time
/// constants in 30 s still reads above it then (0.16 N with springs 30 % slower to cool).
const SETTLE_N: f64 = 0.05;

/// The longest lead-in that waits for the springs, s (three times [`COOL_DOWN_LEAD_IN_S`]).
const MAX_COOL_DOWN_LEAD_IN_S: f64 = 3.0 * COOL_DOWN_LEAD_IN_S;

/// The lead-in after a calibration or a shakedown: [`COOL_DOWN_LEAD_IN_S`], and longer while
/// a spring has not settled at the first point (up to [`MAX_COOL_DOWN_LEAD_IN_S`]).
fn cool_down_lead_in(config: &mut TrackConfig) {
    config.lead_in_s = config.lead_in_s.max(COOL_DOWN_LEAD_IN_S);
    config.settle_n = Some(SETTLE_N);
    config.max_lead_in_s = config.lead_in_s.max(MAX_COOL_DOWN_LEAD_IN_S);
}

/// Refuses a run whose plant time, cycles or log would pass the [`limits`].
fn check_bounds(
    trajectory: &Trajectory,
    config: &TrackConfig,
    options: &TrackOptions,
    logged: bool,
) -> JobResult<()> {
    // A calibration or a shakedown (when either may run) lengthens the lead-in.
    let lead_in_s = if options.calibrate || options.shakedown != ShakedownChoice::Off {
        config.lead_in_s.max(MAX_COOL_DOWN_LEAD_IN_S)
    } else {
        config.lead_in_s
    };
    let drawing_s =
        trajectory.duration_s() * (1.0 + config.slow_down.map_or(0.0, |s| s.max_lost_fraction));
    let plant_time_s = drawing_s + lead_in_s + config.tail_s;
    let why = if plant_time_s > limits::MAX_PLANT_TIME_S {
        Some(format!(
            "{plant_time_s:.3e} s of plant time (limit {} s)",
            limits::MAX_PLANT_TIME_S
        ))
    } else {
        let cycles = (plant_time_s * config.rate_hz).ceil();
        let log_bytes = cycles * limits::LOG_BYTES_PER_CYCLE as f64;
        if cycles > limits::MAX_CYCLES as f64 {
            Some(format!(
                "{cycles:.0} control cycles (limit {})",
                limits::MAX_CYCLES
            ))
        } else if logged && log_bytes > limits::MAX_LOG_BYTES as f64 {
            Some(format!(
                "a log of about {:.0} MB (limit {} MB)",
                log_bytes / 1e6,
                limits::MAX_LOG_BYTES / 1_000_000
            ))
        } else {
            None
        }
    };
    match why {
        None => Ok(()),
        Some(why) => Err(JobError::bad(
            "max_speed_mm_s",
            format!(
                "{}: the run of '{}' would take {why}; raise the speed or shorten the drawing",
                options.max_speed_mm_s, options.trajectory
            ),
        )),
    }
}

pub(crate) fn controllers(kind: ControllerKind) -> JobResult<[Box<dyn TensionController>; 3]> {
    let one = || -> JobResult<Box<dyn TensionController>> {
        Ok(match kind {
            ControllerKind::Rbf => Box::new(
                RbfSmc::new(RbfSmcConfig::default())
                    .map_err(|e| JobError::Runtime(e.to_string()))?,
            ),
            ControllerKind::Pid => Box::new(
                Pid::new(PidConfig::default()).map_err(|e| JobError::Runtime(e.to_string()))?,
            ),
        })
    };
    Ok([one()?, one()?, one()?])
}

/// The run's configuration as the log records it.
pub(crate) fn run_config(
    options: &TrackOptions,
    p: &Prepared,
    weighing: Option<&Weighing>,
    seed: Option<u64>,
    plant_source: Option<&str>,
    port: Option<&str>,
) -> serde_json::Value {
    json!({
        "command": "track",
        "trajectory": options.trajectory,
        "points": p.trajectory.drawing_points(),
        "load_g": options.load_g,
        "believed_load_g": p.believed_kg * 1e3,
        "adapt": options.adapt,
        "weighing": Weighing::json(weighing),
        "mu": options.mu,
        "controller": options.controller.name(),
        "max_speed_mm_s": options.max_speed_mm_s,
        "ease_in_mm": options.ease_in_mm,
        "corner_dwell_s": options.corner_dwell_s,
        "correction": options.correction.name(),
        "seed": seed,
        "plant_config": plant_source,
        "port": port,
        "track": p.config,
    })
}

/// Tracks on a fresh simulated plant with `seed`, carrying `options.load_g`.
pub fn track_simulated(
    options: &TrackOptions,
    plant: &PlantSpec,
    seed: u64,
    hooks: &mut TrackHooks<'_>,
) -> JobResult<TrackOutcome> {
    let mut prepared = prepare(options)?;
    let mut sim = plant.plant(seed)?;
    let mut hw = Guarded::new(&mut sim, hooks.stop.clone());
    let mut weighing = None;
    if options.adapt {
        let (estimate_kg, w) = crate::weigh::weigh_for_adapt(&mut hw, prepared.load_kg)?;
        prepared.believe(estimate_kg);
        weighing = Some(w);
    }
    if prepared.load_profile.is_none() {
        if let Some(profile) = plant.config.robot.load_profile().map_err(plant_error)? {
            if options.load_g != 0.0 || options.adapt {
                return Err(JobError::bad(
                    "load_g",
                    "cannot be given with a plant config's [robot] load_profile (the profile \
                     is the load on the plant)",
                ));
            }
            prepared.set_load_profile(profile, options);
        }
    }
    match &mut prepared.load_profile {
        Some((profile, origin)) => {
            // The plant's load holds the profile's first value until the drawing starts.
            *origin = hw
                .inner()
                .set_load_profile_from_later_start(profile.clone());
        }
        None => hw
            .inner()
            .set_load_kg(prepared.load_kg)
            .map_err(plant_error)?,
    }
    let config = run_config(
        options,
        &prepared,
        weighing.as_ref(),
        Some(seed),
        plant.source.as_deref(),
        None,
    );
    let out = run(options, prepared, &mut hw, &config, weighing, hooks).map(|mut o| {
        o.plant_rod = Some(PlantRod::of(hw.inner()));
        o
    });
    drop(hw);
    with_onsets(out, &plant.config.faults, |o| &mut o.faults)
}

/// Tracks on a hardware (the robot: `port` names it in the log). `adapt` runs in simulation
/// only.
pub fn track_on_hardware<H: Hardware>(
    options: &TrackOptions,
    hardware: &mut H,
    port: &str,
    hooks: &mut TrackHooks<'_>,
) -> JobResult<TrackOutcome> {
    if options.adapt {
        return Err(JobError::bad(
            "adapt",
            "runs in simulation only for now (weigh on the robot, then give load_g)",
        ));
    }
    if options.load_profile.is_some() || options.load_belief == LoadBelief::Told {
        return Err(JobError::bad(
            if options.load_profile.is_some() {
                "load_profile"
            } else {
                "load_belief"
            },
            "runs in simulation only (the robot's load is what it carries)",
        ));
    }
    let prepared = prepare(options)?;
    let config = run_config(options, &prepared, None, None, None, Some(port));
    let mut hw = Guarded::new(hardware, hooks.stop.clone());
    run(options, prepared, &mut hw, &config, None, hooks)
}

fn run<H: Hardware>(
    options: &TrackOptions,
    p: Prepared,
    hw: &mut Guarded<'_, H>,
    run_config: &serde_json::Value,
    weighing: Option<Weighing>,
    hooks: &mut TrackHooks<'_>,
) -> JobResult<TrackOutcome> {
    let mut ctl = controllers(options.controller)?;
    let logged = |e| logged_fault(p.log.as_deref(), run_config, e);
    // A run that uses a fan needs what the fan does to each spring (the shakedown's fan-on
    // fall, `run_identified`): `auto` runs the shakedown then too, first, as `on` does.
    let fan_used = options.fan.resolve(hw.has_fan())?.is_some();
    let early = if options.shakedown == ShakedownChoice::On
        || (options.shakedown == ShakedownChoice::Auto && fan_used)
    {
        Some(shake(hw).map_err(logged)?)
    } else {
        None
    };
    let identified = if options.calibrate {
        pre_run_calibration(options, &p, hw, &mut ctl).map_err(logged)?
    } else {
        None
    };
    let shakedown = match early {
        Some(s) => Some(s),
        None if options.shakedown.runs(identified.is_some()) => Some(shake(hw).map_err(logged)?),
        None => None,
    };
    run_identified(
        options, p, identified, shakedown, hw, &mut ctl, run_config, weighing, hooks,
    )
}

/// A fault that ended the job before its tracking run (in the shakedown, the calibration, the
/// weighing) still leaves the run log: created then, with the faults on `/faults`, finished
/// with status `fault`. The job's error is returned as it was (a log that cannot be written
/// is said in it).
pub(crate) fn logged_fault(
    log: Option<&Path>,
    run_config: &serde_json::Value,
    e: JobError,
) -> JobError {
    let (JobError::Fault(end), Some(path)) = (&e, log) else {
        return e;
    };
    let written = (|| {
        let mut log = RunLog::create(path, run_config, LogOptions::default())?;
        for f in &end.faults {
            log.write_fault(f)?;
        }
        log.finish(RunStatus::Fault, &end.json())
    })();
    match written {
        Ok(()) => e,
        Err(w) => JobError::Runtime(format!(
            "{}; the run log {}: {w}",
            end.line(),
            path.display()
        )),
    }
}

/// The shakedown with its defaults, its errors as the job's.
pub(crate) fn shake<H: Hardware>(hw: &mut Guarded<'_, H>) -> JobResult<Shakedown> {
    run_shakedown(hw, &ShakedownConfig::default()).map_err(|e| match e {
        ShakedownError::BadConfig { .. } => JobError::BadInput(e.to_string()),
        other => stopped_or(hw, format!("shakedown: {other}")),
    })
}

/// What the pre-run calibration found: the fitted robot, the calibration, the pretension to
/// run with.
#[derive(Clone)]
pub(crate) struct Identified {
    pub(crate) robot: Robot,
    calibration: Calibration,
    pub(crate) pretension_n: f64,
    /// The springs' cold rest and the cells' noise the pretension's rule used.
    at_rest: AtRest,
}

fn stopped_or<H: Hardware>(hw: &Guarded<'_, H>, e: String) -> JobError {
    hw.error(e)
}

/// The calibration before a run, on the drawing's own poses (on the uncalibrated model),
/// approached from below and above; the ring when the drawing needs no bend. `None` when the
/// hardware has no tip tracker.
pub(crate) fn pre_run_calibration<H: Hardware>(
    options: &TrackOptions,
    p: &Prepared,
    hw: &mut Guarded<'_, H>,
    ctl: &mut [Box<dyn TensionController>; 3],
) -> JobResult<Option<Identified>> {
    let first = hw
        .read()
        .map_err(|e| stopped_or(hw, format!("reading the hardware: {e}")))?;
    if first.tracked_tip_m.is_none() {
        return Ok(None);
    }
    let robot = p.robot;
    let cal = CalibrationConfig {
        pretension_n: options.pretension_n,
        ..CalibrationConfig::default()
    };
    let before = project(&p.trajectory, &robot, &p.projection)
        .map_err(|e| trajectory_error(&options.trajectory, e))?;
    let moments = trajectory_moments_nm(
        &robot.tendons,
        &before.tensions_n,
        cal.directions * cal.moments_nm.len(),
    )
    .unwrap_or_else(|| cal.ring_moments_nm());
    let fitted = calibrate_at(
        hw,
        ctl,
        &robot,
        p.projection.load_kg,
        p.projection.gravity,
        &cal,
        &moments,
    );
    let (fitted, c) = fitted.map_err(|e| stopped_or(hw, e.to_string()))?;
    // A spring that could not cool to the pretension on the slack side rests higher: hold
    // every tendon that far above its floor instead, as the pretension holds a cold spring
    // above its rest. The rule's margin and tolerance are this run's: the springs' cold rest
    // is the first reading (every heater off, nothing heated yet), the cells' noise the
    // supervisor's estimate over the calibration's last readings.
    let at_rest = AtRest {
        cold_rest_n: first.tensions_n.iter().sum::<f64>() / 3.0,
        noise_n: hw
            .supervisor_ref()
            .noise_n()
            .into_iter()
            .fold(0.0, f64::max),
    };
    let floor = slack_floor_n(&c.samples, options.pretension_n)
        .into_iter()
        .flatten()
        .fold(f64::NEG_INFINITY, f64::max);
    let pretension_n = raised_floor_n(
        floor,
        options.pretension_n,
        smarod_cosserat::MAX_TENSION_N * 0.5,
        &at_rest,
    );
    Ok(Some(Identified {
        robot: fitted,
        calibration: c,
        pretension_n,
        at_rest,
    }))
}

/// The tracking run itself, with the robot of `identified` when there is one.
#[allow(clippy::too_many_arguments)]
pub(crate) fn run_identified<H: Hardware>(
    options: &TrackOptions,
    p: Prepared,
    identified: Option<Identified>,
    shakedown: Option<Shakedown>,
    hw: &mut Guarded<'_, H>,
    ctl: &mut [Box<dyn TensionController>; 3],
    run_config: &serde_json::Value,
    weighing: Option<Weighing>,
    hooks: &mut TrackHooks<'_>,
) -> JobResult<TrackOutcome> {
    let mut robot = p.robot;
    let mut config = p.config;
    config.fan = options.fan.resolve(hw.has_fan())?;
    let mut calibration = None;
    let mut projection = p.projection;
    let mut pretension_n = options.pretension_n;
    let identified_rest = identified.as_ref().map(|id| id.at_rest);
    if let Some(id) = identified {
        robot = id.robot;
        pretension_n = id.pretension_n;
        projection.pretension_n = pretension_n;
        config.pretension_n = pretension_n;
        calibration = Some(id.calibration);
        // The last pose leaves springs hot: give them time to cool to the first point.
        cool_down_lead_in(&mut config);
    }
    let mut run_config = run_config.clone();
    if let Some(id) = &identified_rest {
        run_config["pretension_rule"] = serde_json::json!({
            "cold_rest_n": id.cold_rest_n,
            "noise_n": id.noise_n,
            "tolerance_n": id.tolerance_n(),
            "margin_n": id.margin_n(options.pretension_n),
            "pretension_n": pretension_n,
        });
    }
    if let Some(s) = &shakedown {
        // A spring that cools back only above the pretension (a warm room) gets its floor
        // raised, as the calibration's slack-side floor does.
        let raised = s.floor_for_n(
            &[1, 2, 3],
            pretension_n,
            smarod_cosserat::MAX_TENSION_N * 0.5,
        );
        if raised > pretension_n {
            pretension_n = raised;
            projection.pretension_n = pretension_n;
            config.pretension_n = pretension_n;
        }
        // Its last spring is still warm: the same time to cool as after a calibration.
        cool_down_lead_in(&mut config);
        run_config["shakedown"] = s.json();
        // With the fan in use, each spring's controller adapts as many times faster as the
        // fan made that spring fall in the shakedown ([`TensionController::speed_up`]).
        if config.fan.is_some() {
            let speedups = s.springs.each_ref().map(|p| p.fan_speedup());
            for (c, k) in ctl.iter_mut().zip(speedups) {
                if let Some(k) = k {
                    c.speed_up(k);
                }
            }
            run_config["fan_learning_speedup"] = serde_json::json!(speedups);
        }
    }
    let run_config = &run_config;
    let projected = project(&p.trajectory, &robot, &projection)
        .map_err(|e| trajectory_error(&options.trajectory, e))?;
    if let Some(s) = &shakedown {
        check_reach(s, &projected.tensions_n)?;
    }
    // The estimator of the identified robot: its tip residual as the model's uncertainty, the
    // fit's standard error of μ as the friction coefficient's.
    let mut sense = SenseConfig::for_track(&config);
    if let Some(c) = &calibration {
        sense.model_sigma_m = c.rms_after_m / 3f64.sqrt();
        let mu_rel = c.friction_mu_std_error / c.friction_mu;
        if mu_rel.is_finite() && mu_rel > 0.0 {
            sense.mu_rel_uncertainty = mu_rel;
        }
    }
    let sensor = Sensor::new(&robot, sense).map_err(|e| JobError::BadInput(e.to_string()))?;
    let mut tracker = Tracker::new(&robot, &projected, config)
        .map_err(|e| JobError::BadInput(e.to_string()))?
        .with_sensor(sensor);
    if let Some(observer) = hooks.observer.as_mut() {
        tracker = tracker.with_observer(|r: &CycleRecord<'_>| observer(r));
    }
    if let Some((profile, origin)) = &p.load_profile {
        let (start, truth) = (origin.clone(), origin.clone());
        tracker = tracker
            .on_drawing_start(move |plant_time_s| start.set_s(plant_time_s))
            .with_true_load(move |plant_time_s| profile.mass_kg_at(plant_time_s - truth.get_s()));
        if options.load_belief == LoadBelief::Told {
            tracker = tracker.told_true_load();
        }
    }
    if let Some(c) = p.observer {
        let observer =
            LoadObserver::new(c, p.believed_kg).map_err(|e| JobError::BadInput(e.to_string()))?;
        tracker = tracker.with_load_observer(observer);
    }
    if let Some(stop) = &hooks.stop {
        tracker = tracker.with_stop(stop.clone());
    }
    if let Some(path) = &p.log {
        let mut log = RunLog::create(path, run_config, LogOptions::default())
            .map_err(|e| JobError::bad("log", format!("{}: {e}", path.display())))?;
        if let Some(scene) = &options.log_scene {
            log.set_scene(scene.clone())
                .map_err(|e| JobError::Runtime(format!("{}: {e}", path.display())))?;
        }
        tracker = tracker.with_log(log);
    }
    if let Some(started) = hooks.started.as_mut() {
        started(tracker.cycles());
    }
    if let Some(progress) = hooks.progress.as_mut() {
        tracker = tracker.with_progress(|p: &Progress| progress(p));
    }
    // The tracker has its own stop flag and ends with a report.
    hw.armed = false;
    let report = tracker.run(hw, ctl).map_err(|e| match e {
        TrackError::BadConfig { .. } => JobError::BadInput(e.to_string()),
        other => JobError::Runtime(other.to_string()),
    })?;
    let load_score = p
        .load_profile
        .as_ref()
        .and_then(|(profile, _)| LoadScore::of(options.load_belief, &report.load_samples, profile));
    let sup = hw.supervisor_ref();
    Ok(TrackOutcome {
        report,
        calibration,
        pretension_n,
        true_load_g: options.load_g,
        believed_load_g: p.believed_kg * 1e3,
        weighing,
        shakedown,
        faults: sup.faults().to_vec(),
        fault_counters: sup.counters(),
        plant_rod: None,
        load_score,
    })
}

/// Refuses a drawing that asks a spring for more than the shakedown saw it reach (only a
/// spring that did not reach the shakedown's target can fall short).
fn check_reach(s: &Shakedown, tensions_n: &[[f64; 3]]) -> JobResult<()> {
    for (i, spring) in s.springs.iter().enumerate() {
        let asked_n = tensions_n.iter().map(|t| t[i]).fold(0.0, f64::max);
        if !spring.reached_target && asked_n > spring.reach_n {
            return Err(JobError::Runtime(format!(
                "spring {} reached only {:.2} N in the shakedown's {:.0} s of full heat; the \
                 drawing asks {asked_n:.2} N",
                i + 1,
                spring.reach_n,
                spring.heat_s
            )));
        }
    }
    Ok(())
}

/// A calibration as the JSON objects of `smarod track`, `task` and `plant-compare` give it
/// (keys with units).
pub fn calibration_json(c: &Calibration) -> serde_json::Value {
    json!({
        "youngs_modulus_pa": c.youngs_modulus_pa,
        "tip_mass_offset_g": c.tip_mass_offset_kg * 1e3,
        "friction_mu": c.friction_mu,
        "friction_mu_std_error": c.friction_mu_std_error,
        "hole_angle_errors_rad": c.hole_angle_errors_rad,
        "rms_before_mm": c.rms_before_m * 1e3,
        "rms_after_mm": c.rms_after_m * 1e3,
        "samples": c.samples.len(),
        "duration_s": c.duration_s,
    })
}
