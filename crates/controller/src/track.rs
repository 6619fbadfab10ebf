//! The tracking loop: the same code drives the simulated plant and the real robot.
//!
//! # Interfaces
//!
//! - **Hardware**: any [`Hardware`] (the simulator, the serial HAL, a test double). The loop
//!   paces itself with [`Hardware::wait_until`] at `t0 + k / rate_hz`, where `t0` is
//!   [`Hardware::now_s`] at the start, then [`Hardware::read`]s and
//!   [`Hardware::set_duties`]. Whatever ends the run (the end of the trajectory, the stop
//!   flag, an error) it calls [`Hardware::outputs_off`] before returning.
//! - **Tension controllers**: one [`TensionLoop`] per spring:
//!   `update(desired_n, measured_n, dt_s) -> Result<duty, _>`. The loop clamps the duty into
//!   [0, 1] (a NaN becomes 0) before it reaches the hardware; an error ends the run
//!   ([`TrackError::Controller`]). A closure fits through [`FnController`].
//! - **Trajectory**: a [`ProjectedTrajectory`] (every point already solved by the inverse
//!   kinematics, so unreachable points were refused before the run).
//! - **Hooks**: [`Tracker::with_log`] (an open [`RunLog`]: the loop writes every cycle and
//!   finishes it with the outcome), [`Tracker::with_stop`] (an `Arc<AtomicBool>`: set it, e.g.
//!   from a Ctrl-C handler, and the loop ends at the next cycle with outputs off and the log
//!   finished), [`Tracker::with_progress`] (called every cycle with a [`Progress`]).
//!
//! # One cycle (at `rate_hz`, default 50 Hz)
//!
//! First the measurement is read (tensions, and the tracked tip when there is a tracker); then
//! the stages, numbered as their structs are:
//!
//! 1. [`Reference`]: the trajectory's XY at the plant time (held at the first point for
//!    `lead_in_s`, which the metrics leave out) and its tip on the workspace surface.
//! 2. [`IkStage`]: inverse kinematics of the reference XY (plus the outer correction, if on),
//!    warm-started from the previous cycle, with the load estimate → effective tensions.
//! 3. [`FrictionFeedForward`]: the load-cell tensions to ask for, friction undone by the
//!    direction each tendon moves.
//! 4. A tension controller per spring → duties → hardware (`drive_all`).
//! 5. [`ShapeSensing`]: the estimator on the measured tensions → estimated backbone and tip.
//! 6. [`OuterCorrection`] (optional): the IK target moves by `gain · error · dt` toward
//!    removing the tip error (estimated or tracked tip), bounded by `max_m`.
//! 7. [`Metrics`]: tip error in % of the rod length, overall and per letter, for the estimated
//!    tip and, when there is a tracker, the true tip; then log, progress, stop flag.
//!
//! ```no_run
//! # use smarod_controller::track::{FnController, TrackConfig, Tracker};
//! # use smarod_controller::trajectory::{project, Drawing, ProjectionOptions, Timing};
//! # fn demo<H: smarod_controller::Hardware>(hardware: &mut H) -> Result<(), Box<dyn std::error::Error>> {
//! let robot = smarod_cosserat::Robot::paper();
//! let trajectory = Drawing::builtin("heart")?.timed(&Timing::default())?;
//! let projected = project(&trajectory, &robot, &ProjectionOptions::default())?;
//! let pi = || {
//!     let mut integral = 0.0;
//!     FnController(move |desired: f64, measured: f64, dt: f64| {
//!         integral += (desired - measured) * dt;
//!         0.1 * desired + 0.2 * (desired - measured) + 0.3 * integral
//!     })
//! };
//! let mut controllers = [pi(), pi(), pi()];
//! let report = Tracker::new(&robot, &projected, TrackConfig::default())?
//!     .run(hardware, &mut controllers)?;
//! println!("max {:.2} %", report.estimated.max_pct);
//! # Ok(()) }
//! ```

use crate::log::{CycleRecord, RunLog, RunStatus, TipSigma};
use crate::reach::{Reach, UnreachableSegment};
use crate::sense::{LoadObserver, SenseConfig, SenseError, SenseStats, Sensor};
use crate::tension::{DriveError, FanLoop, NO_HEAT_DUTY, drive_cycle_fanned};
use crate::trajectory::{ProjectedTrajectory, Trajectory};
use serde::Serialize;
use smarod_cosserat::{
    BACKBONE_POINTS, Gravity, Guess, IkInput, IkSolution, MAX_TENSION_N, Robot, Target,
};
use smarod_hal::{ErrorKind, Hardware, HardwareError, Measurement};
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

pub use crate::tension::{FnController, TensionLoop, TensionLoopError};

/// Which tip the outer correction closes the loop on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum CorrectionSource {
    /// The tip estimated by forward kinematics from the measured tensions (shape sensing).
    Estimated,
    /// The tip from an external tracker ([`Measurement::tracked_tip_m`]).
    Tracked,
}

/// The optional outer position loop: an integrator on the IK target.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Correction {
    /// Which tip it uses.
    pub source: CorrectionSource,
    /// Integral gain, 1/s: the target moves by `gain_per_s · error · dt` each cycle.
    pub gain_per_s: f64,
    /// Largest total shift of the target, m.
    pub max_m: f64,
}

/// How the loop runs.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct TrackConfig {
    /// Control rate, Hz.
    pub rate_hz: f64,
    /// Time the reference holds the first point before the trajectory starts, s, so the slow
    /// springs bring the tip there; left out of the metrics.
    pub lead_in_s: f64,
    /// Time the reference holds the last point after the end, s (counted in the metrics).
    pub tail_s: f64,
    /// Carried-mass estimate used by IK and FK, kg.
    pub load_kg: f64,
    /// Gravity direction in the base frame (unit vector).
    pub gravity: [f64; 3],
    /// Pretension added by the IK to all three tendons, N.
    pub pretension_n: f64,
    /// Outer position correction, off by default.
    pub correction: Option<Correction>,
    /// When set, the lead-in lasts past [`TrackConfig::lead_in_s`] until the springs have
    /// settled at the first point: every spring's tension error, averaged over the last
    /// second, within this many newtons (a spring still cooling from a calibration or a
    /// shakedown reads above its tension; how long it takes is the spring's, not a constant).
    pub settle_n: Option<f64>,
    /// Longest lead-in when [`TrackConfig::settle_n`] is set, s; the drawing starts then,
    /// settled or not (the report's `lead_in_s` and `settled` say which).
    pub max_lead_in_s: f64,
    /// When set, the drawing slows down while a spring cannot follow ([`ReferenceClock`]).
    pub slow_down: Option<SlowDown>,
    /// The robot's fan on the springs' falling side, when it has one and the run uses it.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub fan: Option<FanLoop>,
}

/// The defaults are what `smarod track` runs: 50 Hz, 10 s lead-in, 0.5 N pretension (every
/// spring above its cold rest tension, so the slack side can still let go by cooling), no
/// outer correction.
impl Default for TrackConfig {
    fn default() -> Self {
        Self {
            rate_hz: 50.0,
            lead_in_s: 10.0,
            tail_s: 0.0,
            load_kg: 0.0,
            gravity: Gravity::HANGING.unit(),
            pretension_n: 0.5,
            correction: None,
            settle_n: None,
            max_lead_in_s: 120.0,
            slow_down: None,
            fan: None,
        }
    }
}

// Here rather than in `sense`: the estimator does not know the tracking loop, the loop knows
// the estimator (so the two modules do not import each other).
impl SenseConfig {
    /// The estimator the tracking loop uses by default: its rate, load and gravity.
    pub fn for_track(track: &TrackConfig) -> Self {
        Self {
            rate_hz: track.rate_hz,
            load_kg: track.load_kg,
            gravity: track.gravity,
            ..Self::default()
        }
    }
}

/// Why the loop refused to start or stopped with an error.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum TrackError {
    /// A configuration value is out of range.
    #[error("{name} = {value} is out of range: {limit}")]
    BadConfig {
        /// The setting.
        name: &'static str,
        /// Its value.
        value: f64,
        /// The allowed range.
        limit: &'static str,
    },
    /// The projected trajectory is empty or its tips do not match its points.
    #[error("the projected trajectory has {points} points and {tips} tips")]
    BadTrajectory {
        /// Waypoints.
        points: usize,
        /// Projected tips.
        tips: usize,
    },
    /// The gravity vector is not a unit vector.
    #[error("gravity: {0}")]
    Gravity(smarod_cosserat::Error),
    /// The hardware failed.
    #[error("hardware ({kind}) at {time_s:.2} s: {source}")]
    Hardware {
        /// What kind of failure.
        kind: ErrorKind,
        /// Plant time since the start of the run, s.
        time_s: f64,
        /// The backend's error.
        source: Box<dyn std::error::Error + Send + Sync>,
    },
    /// A measured tension is not a finite number.
    #[error("measured tension of spring {spring} is {tension_n} at {time_s:.2} s")]
    BadMeasurement {
        /// Spring 1, 2 or 3.
        spring: usize,
        /// The reading.
        tension_n: f64,
        /// Plant time, s.
        time_s: f64,
    },
    /// A tension controller failed.
    #[error("tension controller of spring {spring} at {time_s:.2} s: {source}")]
    Controller {
        /// Spring 1, 2 or 3.
        spring: usize,
        /// Plant time, s.
        time_s: f64,
        /// The controller's error.
        source: TensionLoopError,
    },
    /// The outer correction uses the tracked tip but the hardware has no tracker.
    #[error("the correction uses the tracked tip, but the hardware reports none")]
    NoTracker,
    /// The inverse kinematics failed during the run.
    #[error("inverse kinematics failed at {time_s:.2} s for ({:.2}, {:.2}) mm: {source}", xy_mm[0], xy_mm[1])]
    Ik {
        /// Plant time, s.
        time_s: f64,
        /// The target, mm.
        xy_mm: [f64; 2],
        /// The solver's error.
        source: smarod_cosserat::Error,
    },
    /// The calibration could not plan its poses.
    #[error("calibration: {0}")]
    Calibration(smarod_cosserat::Error),
    /// The run log failed.
    #[error(transparent)]
    Log(#[from] crate::log::LogError),
    /// The shape estimator refused its configuration.
    #[error("shape sensing: {0}")]
    Sense(SenseError),
    /// The load the loop uses is more than the springs can hold anywhere on the drawing
    /// ([`crate::reach`]): the run stops with every output off.
    #[error(
        "stopped at {time_s:.2} s{}: the load {:.1} g is beyond what the springs can hold: \
         none of {} points spread over the drawing is within their {} N (the easiest needs \
         {:.2} N)",
        drawing_s.map_or_else(String::new, |d| format!(" ({d:.2} s into the drawing)")),
        beyond.load_kg * 1e3, beyond.checked, beyond.max_tension_n, beyond.least_tension_n
    )]
    BeyondSprings {
        /// Plant time since the start of the run, s.
        time_s: f64,
        /// Time since the drawing started, s (`None` before it did).
        drawing_s: Option<f64>,
        /// The load and the check.
        beyond: crate::reach::BeyondSprings,
    },
}

/// Tip error statistics, in % of the rod length.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct ErrorStats {
    /// Largest error, %.
    pub max_pct: f64,
    /// Mean error over the cycles, %.
    pub mean_pct: f64,
    /// Plant time of the largest error, s since the start of the run.
    pub max_at_s: f64,
    /// Cycles counted.
    pub samples: u64,
}

#[derive(Debug, Clone, Copy, Default)]
struct Accumulator {
    max_m: f64,
    max_at_s: f64,
    sum_m: f64,
    samples: u64,
}

impl Accumulator {
    fn add(&mut self, error_m: f64, time_s: f64) {
        if error_m > self.max_m || self.samples == 0 {
            self.max_m = error_m;
            self.max_at_s = time_s;
        }
        self.sum_m += error_m;
        self.samples += 1;
    }

    fn stats(&self, length_m: f64) -> ErrorStats {
        let pct = 100.0 / length_m;
        ErrorStats {
            max_pct: self.max_m * pct,
            mean_pct: if self.samples > 0 {
                self.sum_m / self.samples as f64 * pct
            } else {
                0.0
            },
            max_at_s: self.max_at_s,
            samples: self.samples,
        }
    }
}

/// Metrics of one letter (or labelled part) of the drawing.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LabelReport {
    /// The label (`W`, `H`, `U`, `T`).
    pub label: String,
    /// Error of the estimated tip.
    pub estimated: ErrorStats,
    /// Error of the tracked (true) tip, when the hardware has a tracker.
    pub tracked: Option<ErrorStats>,
}

/// The result of a run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TrackReport {
    /// How the run ended ([`RunStatus::Completed`] or [`RunStatus::Stopped`]; errors are
    /// returned as [`TrackError`]); serialised as `"completed"` / `"stopped"`.
    #[serde(serialize_with = "serialize_status")]
    pub status: RunStatus,
    /// Trajectory name.
    pub trajectory: String,
    /// Number of drawing points (the heart: 1742).
    pub points: usize,
    /// Control cycles run.
    pub cycles: u64,
    /// Plant time of the run, s (lead-in included).
    pub plant_time_s: f64,
    /// The lead-in the run held, s (longer than configured when it waited for the springs).
    pub lead_in_s: f64,
    /// False when the lead-in ended at [`TrackConfig::max_lead_in_s`] with a spring still
    /// off its first tension by more than [`TrackConfig::settle_n`].
    pub settled: bool,
    /// Time the drawing lost waiting for springs that could not follow
    /// ([`TrackConfig::slow_down`]), s.
    pub slowed_down_s: f64,
    /// The slowest rate the drawing ran at against the plant's time (1: never slowed).
    pub slowest_rate: f64,
    /// The fan's mean duty over the run, when the run used one ([`TrackConfig::fan`]).
    pub mean_fan_duty: Option<f64>,
    /// Error of the estimated tip (shape sensing + tracking), whole trajectory.
    pub estimated: ErrorStats,
    /// Error of the tracked (true) tip, whole trajectory, when there is a tracker.
    pub tracked: Option<ErrorStats>,
    /// Per letter.
    pub labels: Vec<LabelReport>,
    /// Largest tension tracking error |desired − measured| after the lead-in, N.
    pub max_tension_error_n: f64,
    /// Cycles whose forward kinematics failed (the previous estimate was kept).
    pub fk_failures: u64,
    /// The estimate against the tracked tip (2σ coverage, error), when there is a tracker.
    pub sensing: Option<SenseStats>,
    /// The run log, if one was written.
    pub log: Option<PathBuf>,
    /// The online load estimate at the end, when the run estimated it
    /// ([`Tracker::with_load_observer`]).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub load_estimate: Option<LoadEstimate>,
    /// Every cycle of the drawing with the load the loop used against the true load, when the
    /// run had one ([`Tracker::with_true_load`]); not serialised.
    #[serde(skip)]
    pub load_samples: Vec<LoadSample>,
    /// The stretches of the run whose reference was out of reach at the load used, and what
    /// was tracked instead ([`crate::reach`]); not serialised.
    #[serde(skip)]
    pub unreachable: Vec<UnreachableSegment>,
}

/// The online load estimate at the end of a run.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct LoadEstimate {
    /// The carried mass, kg.
    pub mass_kg: f64,
    /// Its 1σ, kg.
    pub sigma_kg: f64,
    /// Load steps the estimator took.
    pub steps: u64,
}

/// One cycle's load: what the loop used, and the truth.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct LoadSample {
    /// Plant time since the start of the drawing, s.
    pub time_s: f64,
    /// The carried mass the IK and the shape sensing used, kg.
    pub estimate_kg: f64,
    /// Its 1σ, kg, when it was estimated online.
    pub sigma_kg: Option<f64>,
    /// The plant's true carried mass, kg.
    pub true_kg: f64,
}

/// What the progress callback sees every cycle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Progress {
    /// Cycles done.
    pub cycle: u64,
    /// Cycles in the whole run.
    pub cycles: u64,
    /// Plant time since the start, s.
    pub plant_time_s: f64,
    /// Plant time of the whole run, s.
    pub duration_s: f64,
    /// Current tip error, % of the rod length (tracked tip if there is one, else estimated).
    pub error_pct: f64,
    /// Largest error so far, %.
    pub max_error_pct: f64,
    /// Mean error so far, %.
    pub mean_error_pct: f64,
}

/// The progress callback.
type ProgressFn<'a> = Box<dyn FnMut(&Progress) + 'a>;
/// The per-cycle observer (e.g. a live view).
type ObserverFn<'a> = Box<dyn FnMut(&CycleRecord<'_>) + 'a>;

/// A configured run, ready to [`Tracker::run`].
pub struct Tracker<'a> {
    robot: &'a Robot,
    trajectory: &'a ProjectedTrajectory,
    config: TrackConfig,
    gravity: Gravity,
    log: Option<RunLog>,
    stop: Option<Arc<AtomicBool>>,
    progress: Option<ProgressFn<'a>>,
    sensor: Option<Sensor>,
    observer: Option<ObserverFn<'a>>,
    load: LoadHooks<'a>,
}

/// The plant's true load over the hardware's clock (a simulation's evaluation hook).
type TrueLoadFn<'a> = Box<dyn FnMut(f64) -> f64 + 'a>;
/// Called once with the hardware's time when the drawing starts.
type DrawingStartFn<'a> = Box<dyn FnMut(f64) + 'a>;

/// Where the loop's carried mass comes from, and what it is scored against.
#[derive(Default)]
struct LoadHooks<'a> {
    /// The true load (simulation): logged on `/load/true` and scored; never read by the loop
    /// unless `told`.
    truth: Option<TrueLoadFn<'a>>,
    /// The loop is handed the true load every cycle (a comparison run, simulation only).
    told: bool,
    /// The online estimate from the measured tensions.
    observer: Option<LoadObserver>,
    drawing_start: Option<DrawingStartFn<'a>>,
}

impl std::fmt::Debug for Tracker<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Tracker")
            .field("trajectory", &self.trajectory.trajectory.name)
            .field("config", &self.config)
            .field("log", &self.log)
            .finish()
    }
}

impl<'a> Tracker<'a> {
    /// Checks the configuration.
    pub fn new(
        robot: &'a Robot,
        trajectory: &'a ProjectedTrajectory,
        config: TrackConfig,
    ) -> Result<Self, TrackError> {
        let check = |name, value: f64, ok: bool, limit| {
            if ok && value.is_finite() {
                Ok(())
            } else {
                Err(TrackError::BadConfig { name, value, limit })
            }
        };
        check(
            "rate (Hz)",
            config.rate_hz,
            (1.0..=1000.0).contains(&config.rate_hz),
            "must be in [1, 1000] Hz",
        )?;
        check(
            "lead-in (s)",
            config.lead_in_s,
            config.lead_in_s >= 0.0,
            "must be >= 0 s",
        )?;
        if let Some(n) = config.settle_n {
            check("settle (N)", n, n > 0.0, "must be > 0 N")?;
            check(
                "longest lead-in (s)",
                config.max_lead_in_s,
                config.max_lead_in_s >= config.lead_in_s,
                "must be >= the lead-in",
            )?;
        }
        if let Some(sd) = config.slow_down {
            check(
                "slow-down lag (N)",
                sd.lag_n,
                sd.lag_n >= 0.0,
                "must be >= 0 N",
            )?;
            check(
                "slow-down band (N)",
                sd.band_n,
                sd.band_n > 0.0,
                "must be > 0 N",
            )?;
            check(
                "slow-down slowest rate",
                sd.min_rate,
                sd.min_rate > 0.0 && sd.min_rate <= 1.0,
                "must be in (0, 1]",
            )?;
            check(
                "slow-down most time lost (fraction)",
                sd.max_lost_fraction,
                sd.max_lost_fraction >= 0.0,
                "must be >= 0",
            )?;
        }
        check(
            "tail (s)",
            config.tail_s,
            config.tail_s >= 0.0,
            "must be >= 0 s",
        )?;
        check(
            "load (kg)",
            config.load_kg,
            (0.0..=smarod_cosserat::MAX_LOAD_KG).contains(&config.load_kg),
            "must be in [0, 0.5] kg",
        )?;
        check(
            "pretension (N)",
            config.pretension_n,
            (0.0..MAX_TENSION_N).contains(&config.pretension_n),
            "must be in [0, 7) N",
        )?;
        if let Some(c) = config.correction {
            check(
                "correction gain (1/s)",
                c.gain_per_s,
                (0.0..=100.0).contains(&c.gain_per_s),
                "must be in [0, 100] 1/s",
            )?;
            check(
                "correction limit (m)",
                c.max_m,
                (0.0..=0.05).contains(&c.max_m),
                "must be in [0, 0.05] m",
            )?;
        }
        let points = trajectory.trajectory.points.len();
        if points == 0 || trajectory.tips_m.len() != points {
            return Err(TrackError::BadTrajectory {
                points,
                tips: trajectory.tips_m.len(),
            });
        }
        let gravity = Gravity::new(config.gravity).map_err(TrackError::Gravity)?;
        Ok(Self {
            robot,
            trajectory,
            config,
            gravity,
            log: None,
            stop: None,
            progress: None,
            sensor: None,
            observer: None,
            load: LoadHooks::default(),
        })
    }

    /// Writes every cycle to `log` and finishes it at the end of the run.
    pub fn with_log(mut self, log: RunLog) -> Self {
        self.log = Some(log);
        self
    }

    /// Ends the run cleanly at the next cycle once `stop` is set.
    pub fn with_stop(mut self, stop: Arc<AtomicBool>) -> Self {
        self.stop = Some(stop);
        self
    }

    /// Calls `progress` every cycle.
    pub fn with_progress(mut self, progress: impl FnMut(&Progress) + 'a) -> Self {
        self.progress = Some(Box::new(progress));
        self
    }

    /// Estimates the shape with `sensor` instead of one with [`SenseConfig::for_track`].
    pub fn with_sensor(mut self, sensor: Sensor) -> Self {
        self.sensor = Some(sensor);
        self
    }

    /// Simulation: the plant's true carried mass, kg, at the hardware's time (s); logged on
    /// `/load/true` and scored in [`TrackReport::load_samples`]. The loop does not use it
    /// unless [`Tracker::told_true_load`].
    pub fn with_true_load(mut self, truth: impl FnMut(f64) -> f64 + 'a) -> Self {
        self.load.truth = Some(Box::new(truth));
        self
    }

    /// Simulation, for comparison: the IK and the shape sensing use the true load
    /// ([`Tracker::with_true_load`]) at every cycle.
    pub fn told_true_load(mut self) -> Self {
        self.load.told = true;
        self
    }

    /// Estimates the carried mass every cycle from the measured tensions with `observer`
    /// ([`LoadObserver`]); the IK and the shape sensing use its estimate.
    pub fn with_load_observer(mut self, observer: LoadObserver) -> Self {
        self.load.observer = Some(observer);
        self
    }

    /// Calls `started` once with the hardware's time (s) of the drawing's first cycle (the end
    /// of the lead-in).
    pub fn on_drawing_start(mut self, started: impl FnMut(f64) + 'a) -> Self {
        self.load.drawing_start = Some(Box::new(started));
        self
    }

    /// Calls `observer` with every cycle's record (what the log gets).
    pub fn with_observer(mut self, observer: impl FnMut(&CycleRecord<'_>) + 'a) -> Self {
        self.observer = Some(Box::new(observer));
        self
    }

    /// Plant time of the whole run, s (with the configured lead-in; a lead-in that waits for
    /// the springs, [`TrackConfig::settle_n`], adds to it).
    pub fn duration_s(&self) -> f64 {
        self.duration_with_delay_s(self.config.lead_in_s)
    }

    /// With the drawing `delay_s` behind the plant (the lead-in and any slow-down).
    fn duration_with_delay_s(&self, delay_s: f64) -> f64 {
        delay_s + self.trajectory.trajectory.duration_s() + self.config.tail_s
    }

    /// Number of control cycles of the whole run (with the configured lead-in).
    pub fn cycles(&self) -> u64 {
        self.cycles_with_delay(self.config.lead_in_s)
    }

    fn cycles_with_delay(&self, delay_s: f64) -> u64 {
        (self.duration_with_delay_s(delay_s) * self.config.rate_hz + 1e-9).floor() as u64 + 1
    }

    /// Runs the loop to the end of the trajectory or the stop flag. Outputs are off and the
    /// log finished when it returns, whatever the outcome.
    pub fn run<H: Hardware, C: TensionLoop>(
        mut self,
        hardware: &mut H,
        controllers: &mut [C; 3],
    ) -> Result<TrackReport, TrackError> {
        let mut log = self.log.take();
        let outcome = self.run_cycles(hardware, controllers, log.as_mut());
        let off = hardware.outputs_off();
        let (status, result) = match &outcome {
            Ok(report) => (
                report.status,
                serde_json::to_value(report).unwrap_or(serde_json::Value::Null),
            ),
            Err(e) => (
                RunStatus::Error,
                serde_json::json!({"error": e.to_string()}),
            ),
        };
        let path = log.as_ref().map(|l| l.path().to_path_buf());
        let finished = match log {
            Some(log) => log.finish(status, &result),
            None => Ok(()),
        };
        let mut report = outcome?;
        off.map_err(|e| hardware_error(e, report.plant_time_s))?;
        finished?;
        report.log = path;
        Ok(report)
    }

    fn run_cycles<H: Hardware, C: TensionLoop>(
        &mut self,
        hw: &mut H,
        controllers: &mut [C; 3],
        mut log: Option<&mut RunLog>,
    ) -> Result<TrackReport, TrackError> {
        let cfg = self.config;
        let robot = self.robot;
        let traj = &self.trajectory.trajectory;
        let dt = 1.0 / cfg.rate_hz;
        let mut cycles = self.cycles();
        let mut duration_s = self.duration_s();
        if let Some(log) = log.as_deref_mut() {
            log.write_reference_path(&self.trajectory.tips_m)?;
        }

        let mut clock = ReferenceClock::new(&cfg, traj.duration_s());
        let mut reference = Reference::new(self.trajectory, clock.delay_s());
        let mut ik = IkStage::new(&cfg, self.gravity);
        let sensor = match self.sensor.take() {
            Some(s) => s,
            None => Sensor::new(robot, SenseConfig::for_track(&cfg)).map_err(TrackError::Sense)?,
        };
        // The feed-forward's friction state follows the reference by the estimator's law.
        let mut friction = FrictionFeedForward::new(sensor.config().slip_length_m);
        let mut sensing = ShapeSensing::new(sensor, robot.rod.length_m);
        let mut correction = OuterCorrection::new(cfg.correction);
        let mut metrics = Metrics::new(traj.labels.len(), robot.rod.length_m);
        let mut status = RunStatus::Completed;
        let mut plant_time_s = 0.0;
        let (mut fan_sum, mut fan_cycles) = (0.0, 0u64);
        let mut drawing_start_s: Option<f64> = None;
        let mut load_samples = Vec::new();
        let mut reach = Reach::new();
        let mut logged_segments = 0;
        let drawing_xy_m: Vec<[f64; 2]> = traj.points.iter().map(|p| p.xy_m).collect();

        let t0 = hw.now_s();
        let mut k = 0;
        while k < cycles {
            if self.stop.as_ref().is_some_and(|s| s.load(Ordering::SeqCst)) {
                status = RunStatus::Stopped;
                break;
            }
            let t = k as f64 * dt;
            let m = match ended_by_fault(read_measurement(hw, t0, t), log.as_deref_mut())? {
                Some(m) => m,
                None => {
                    status = RunStatus::Fault;
                    break;
                }
            };
            if let Some(log) = log.as_deref_mut() {
                log.note_flags(m.time_s, m.status)?;
            }
            if k == 0 && correction.needs_tracker() && m.tracked_tip_m.is_none() {
                return Err(TrackError::NoTracker);
            }
            let r = reference.at(t);
            if r.scored && drawing_start_s.is_none() {
                drawing_start_s = Some(t);
                if let Some(started) = self.load.drawing_start.as_mut() {
                    started(t0 + t);
                }
            }
            let true_load_kg = self.load.truth.as_mut().map(|f| f(t0 + t));
            let (load_kg, load_sigma_kg) = match (&self.load.observer, true_load_kg) {
                (_, Some(kg)) if self.load.told => (kg, None),
                (Some(o), _) => (o.mass_kg(), Some(o.sigma_kg())),
                _ => (cfg.load_kg, None),
            };
            ik.load_kg = load_kg;
            sensing.set_load_kg(load_kg);
            if let Err(e) = reach.check_drawing(
                robot,
                &drawing_xy_m,
                load_kg,
                self.gravity,
                cfg.pretension_n,
            ) {
                return Err(match e {
                    Ok(beyond) => TrackError::BeyondSprings {
                        time_s: t,
                        drawing_s: drawing_start_s.map(|s| t - s),
                        beyond,
                    },
                    Err((xy_m, source)) => TrackError::Ik {
                        time_s: t,
                        xy_mm: [xy_m[0] * 1e3, xy_m[1] * 1e3],
                        source,
                    },
                });
            }
            let target_m = correction.target(r.xy_m);
            let (solution, stand_in_m) = ik.solve_within(robot, &mut reach, target_m, t)?;
            // A target out of reach is tracked at its stand-in: the reference moves with it,
            // so the metrics and the correction score what was asked ([`crate::reach`]).
            let r = match stand_in_m {
                Some(xy) => {
                    let shift = [xy[0] - target_m[0], xy[1] - target_m[1]];
                    ReferencePoint {
                        xy_m: [r.xy_m[0] + shift[0], r.xy_m[1] + shift[1]],
                        tip_m: [
                            r.tip_m[0] + shift[0],
                            r.tip_m[1] + shift[1],
                            solution.tip_position_m[2],
                        ],
                        ..r
                    }
                }
                None => r,
            };
            if let Some(log) = log.as_deref_mut() {
                for seg in reach.closed_since(logged_segments) {
                    log.write_unreachable(seg)?;
                }
            }
            logged_segments = reach.closed();
            let desired_n = friction.desired_n(&solution);
            let driven = drive_cycle_fanned(
                hw,
                controllers.each_mut().map(Some),
                desired_n,
                m.tensions_n,
                dt,
                cfg.fan.as_ref(),
            )
            .map_err(|e| drive_error(e, t));
            let Some((duties, fan_duty)) = ended_by_fault(driven, log.as_deref_mut())? else {
                status = RunStatus::Fault;
                break;
            };
            if let Some(f) = fan_duty {
                fan_sum += f;
                fan_cycles += 1;
            }
            // Stage 4 is the drive cycle above; stages 5-7 in their order.
            let estimated_tip_m = sensing.update(t, m.tensions_n);
            // From the start of the drawing: the lead-in is the springs settling (after a
            // shakedown, cooling from hot), not a time the load changes.
            if let (Some(o), true) = (self.load.observer.as_mut(), r.scored) {
                o.update(t, m.tensions_n, desired_n, duties, sensing.sensor());
            }
            if let (Some(true_kg), Some(start_s)) = (true_load_kg, drawing_start_s) {
                load_samples.push(LoadSample {
                    time_s: t - start_s,
                    estimate_kg: load_kg,
                    sigma_kg: load_sigma_kg,
                    true_kg,
                });
            }
            correction.update(r.tip_m, estimated_tip_m, m.tracked_tip_m, dt);
            metrics.add(
                t,
                &r,
                estimated_tip_m,
                m.tracked_tip_m,
                desired_n,
                m.tensions_n,
            );
            if let Some(p) = m.tracked_tip_m {
                if r.scored {
                    sensing.score(p);
                }
                // After the score: the bound's check acts on the next estimates only.
                sensing.check_bound(p);
            }
            let record = CycleRecord {
                time_s: t,
                desired_n,
                measured_n: m.tensions_n,
                status: m.status,
                duties,
                fan_duty,
                reference_tip_m: r.tip_m,
                reference_label: r.label.and_then(|l| traj.labels.get(l)).map(String::as_str),
                lead_in: !r.scored,
                estimated_tip_m,
                true_tip_m: m.tracked_tip_m,
                load_kg,
                load_sigma_kg,
                true_load_kg,
                backbone_m: sensing.backbone_m(),
                sigma: sensing.sigma_m().map(|(sigma_m, bound_scale)| TipSigma {
                    sigma_m,
                    bound_scale,
                }),
            };
            if let Some(log) = log.as_deref_mut() {
                log.write_cycle(&record)?;
            }
            if let Some(observer) = self.observer.as_mut() {
                observer(&record);
            }
            plant_time_s = t;
            if clock.advance(t, t - clock.delay_s(), desired_n, m.tensions_n, duties) {
                reference = Reference::new(self.trajectory, clock.delay_s());
                cycles = self.cycles_with_delay(clock.delay_s());
                duration_s = self.duration_with_delay_s(clock.delay_s());
            }
            if let Some(progress) = self.progress.as_mut() {
                progress(&metrics.progress(cycles, t, duration_s));
            }
            k += 1;
        }
        let mut report = metrics.report(
            status,
            traj,
            plant_time_s,
            &clock,
            sensing.failures(),
            sensing.stats(),
        );
        report.mean_fan_duty = (fan_cycles > 0).then(|| fan_sum / fan_cycles as f64);
        report.load_samples = load_samples;
        if let Some(log) = log {
            for seg in reach.segments().iter().skip(logged_segments) {
                log.write_unreachable(seg)?;
            }
        }
        report.unreachable = reach.segments();
        report.load_estimate = self.load.observer.as_ref().map(|o| LoadEstimate {
            mass_kg: o.mass_kg(),
            sigma_kg: o.sigma_kg(),
            steps: o.steps(),
        });
        Ok(report)
    }
}

/// `Ok(None)` when `result` is a fault that a supervisor ended the run with (written to the
/// log's `/faults`); the value, or any other error, as it is.
fn ended_by_fault<T>(
    result: Result<T, TrackError>,
    log: Option<&mut RunLog>,
) -> Result<Option<T>, TrackError> {
    match result {
        Ok(v) => Ok(Some(v)),
        Err(TrackError::Hardware {
            kind: ErrorKind::Fault,
            source,
            ..
        }) => {
            if let (Some(log), Some(fault)) = (log, crate::fault::fault_in(source.as_ref())) {
                log.write_fault(fault)?;
            }
            Ok(None)
        }
        Err(e) => Err(e),
    }
}

/// Waits for cycle time `t` (s since `t0`), reads, and refuses a non-finite tension.
fn read_measurement<H: Hardware>(hw: &mut H, t0: f64, t: f64) -> Result<Measurement, TrackError> {
    hw.wait_until(t0 + t).map_err(|e| hardware_error(e, t))?;
    let m: Measurement = hw.read().map_err(|e| hardware_error(e, t))?;
    for (i, &tension_n) in m.tensions_n.iter().enumerate() {
        if !tension_n.is_finite() {
            return Err(TrackError::BadMeasurement {
                spring: i + 1,
                tension_n,
                time_s: t,
            });
        }
    }
    Ok(m)
}

// ---------------------------------------------------------------------------------------
// The stages, in the order a cycle runs them.
// ---------------------------------------------------------------------------------------

/// The reference at one cycle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReferencePoint {
    /// The drawing's XY, m.
    pub xy_m: [f64; 2],
    /// Its tip on the workspace surface, m.
    pub tip_m: [f64; 3],
    /// Label index of the drawing point, if any.
    pub label: Option<usize>,
    /// False during the lead-in (left out of the metrics).
    pub scored: bool,
}

/// The reference's clock: how far the drawing lags the plant's time. It holds the first point
/// for [`TrackConfig::lead_in_s`], or longer while a spring has not settled there
/// ([`TrackConfig::settle_n`], one cycle at a time up to [`TrackConfig::max_lead_in_s`]); then,
/// with [`TrackConfig::slow_down`], it runs slower while a spring cannot follow its tension
/// (path-velocity control, Dahl & Nielsen, "Torque-limited path following by on-line
/// trajectory time scaling", IEEE Trans. Robotics and Automation 6(5), 1990): a spring whose
/// duty is 0 and still reads above its tension cannot cool faster, one at full duty and below
/// it cannot heat faster; the drawing's time then advances at
/// `1 − (lag − lag_n)/band_n` of the plant's (never below `min_rate`), so the reference waits
/// for the spring instead of running away from it.
#[derive(Debug, Clone)]
pub struct ReferenceClock {
    lead_in_s: f64,
    configured_s: f64,
    dt_s: f64,
    settle_n: Option<f64>,
    max_lead_in_s: f64,
    slow_down: Option<SlowDown>,
    /// Largest time the drawing may lose to the slow-down, s.
    max_lost_s: f64,
    /// The last second's tension errors (desired − measured), N, oldest first.
    window: std::collections::VecDeque<[f64; 3]>,
    window_len: usize,
    extended: u64,
    settled: bool,
    decided: bool,
    lost_s: f64,
    slowest_rate: f64,
}

/// The slow-down of the reference while a spring cannot follow ([`ReferenceClock`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SlowDown {
    /// Lag of a saturated spring behind its tension at which the drawing starts to slow, N.
    pub lag_n: f64,
    /// Further lag over which the drawing's rate falls from 1 to `min_rate`, N.
    pub band_n: f64,
    /// Slowest rate of the drawing's time against the plant's.
    pub min_rate: f64,
    /// Most time the drawing may lose, as a fraction of its own duration (then it runs at
    /// full rate whatever the springs do, and the report says so).
    pub max_lost_fraction: f64,
}

impl ReferenceClock {
    /// The clock of a run with `cfg` on a drawing of `drawing_s` seconds.
    pub fn new(cfg: &TrackConfig, drawing_s: f64) -> Self {
        let window_len = (cfg.rate_hz.round() as usize).max(1);
        Self {
            lead_in_s: cfg.lead_in_s,
            configured_s: cfg.lead_in_s,
            dt_s: 1.0 / cfg.rate_hz,
            settle_n: cfg.settle_n,
            max_lead_in_s: cfg.max_lead_in_s,
            slow_down: cfg.slow_down,
            max_lost_s: cfg
                .slow_down
                .map_or(0.0, |s| s.max_lost_fraction * drawing_s),
            window: std::collections::VecDeque::with_capacity(window_len + 1),
            window_len,
            extended: 0,
            settled: true,
            decided: cfg.settle_n.is_none(),
            lost_s: 0.0,
            slowest_rate: 1.0,
        }
    }

    /// How far the drawing's time lags the plant's, s (the lead-in and what it lost since).
    pub fn delay_s(&self) -> f64 {
        self.lead_in_s + self.lost_s
    }

    /// The lead-in held, s.
    pub fn lead_in_s(&self) -> f64 {
        self.lead_in_s
    }

    /// False when the lead-in ended at its longest with a spring unsettled.
    pub fn settled(&self) -> bool {
        self.settled
    }

    /// Time the drawing lost to the slow-down, s, and the slowest rate it ran at.
    pub fn slowed(&self) -> (f64, f64) {
        (self.lost_s, self.slowest_rate)
    }

    /// Takes this cycle (plant time `t_s`, the drawing's time `drawing_t_s`) and moves the
    /// clock for the next one; true when the delay changed.
    pub fn advance(
        &mut self,
        t_s: f64,
        drawing_t_s: f64,
        desired_n: [f64; 3],
        measured_n: [f64; 3],
        duties: [f64; 3],
    ) -> bool {
        if drawing_t_s < 0.0 || !self.decided {
            return self.hold(t_s + self.dt_s, desired_n, measured_n);
        }
        let Some(slow) = self.slow_down else {
            return false;
        };
        if self.lost_s >= self.max_lost_s {
            return false;
        }
        let lag_n = (0..3)
            .map(|i| {
                if duties[i] <= NO_HEAT_DUTY {
                    measured_n[i] - desired_n[i]
                } else if duties[i] >= 1.0 - NO_HEAT_DUTY {
                    desired_n[i] - measured_n[i]
                } else {
                    0.0
                }
            })
            .fold(0.0, f64::max);
        if lag_n <= slow.lag_n {
            return false;
        }
        let rate = (1.0 - (lag_n - slow.lag_n) / slow.band_n).clamp(slow.min_rate, 1.0);
        self.slowest_rate = self.slowest_rate.min(rate);
        self.lost_s = (self.lost_s + (1.0 - rate) * self.dt_s).min(self.max_lost_s);
        true
    }

    /// The lead-in: one cycle longer when the next cycle, at `next_t_s`, would start the
    /// drawing with a spring unsettled.
    fn hold(&mut self, next_t_s: f64, desired_n: [f64; 3], measured_n: [f64; 3]) -> bool {
        if self.decided {
            return false;
        }
        let Some(tol_n) = self.settle_n else {
            return false;
        };
        self.window
            .push_back([0, 1, 2].map(|i| desired_n[i] - measured_n[i]));
        if self.window.len() > self.window_len {
            self.window.pop_front();
        }
        if next_t_s < self.lead_in_s - 1e-9 {
            return false;
        }
        let n = self.window.len() as f64;
        let settled = self.window.len() == self.window_len
            && (0..3).all(|i| (self.window.iter().map(|e| e[i]).sum::<f64>() / n).abs() <= tol_n);
        let next_s = self.configured_s + (self.extended + 1) as f64 * self.dt_s;
        if settled || next_s > self.max_lead_in_s + 1e-9 {
            self.decided = true;
            self.settled = settled;
            return false;
        }
        self.extended += 1;
        self.lead_in_s = next_s;
        true
    }
}

/// Stage 1, the reference: the trajectory's XY at the plant time (held at the first point
/// for the lead-in) and its tip on the workspace surface.
#[derive(Debug, Clone, Copy)]
pub struct Reference<'a> {
    trajectory: &'a ProjectedTrajectory,
    lead_in_s: f64,
}

impl<'a> Reference<'a> {
    /// The reference of `trajectory` after a hold of `lead_in_s`.
    pub fn new(trajectory: &'a ProjectedTrajectory, lead_in_s: f64) -> Self {
        Self {
            trajectory,
            lead_in_s,
        }
    }

    /// The reference at `t_s` since the start of the run.
    pub fn at(&self, t_s: f64) -> ReferencePoint {
        let tips = &self.trajectory.tips_m;
        let traj_t = t_s - self.lead_in_s;
        let sample = self.trajectory.trajectory.sample(traj_t);
        let tip_m = lerp3(
            tips[sample.index],
            tips.get(sample.index + 1)
                .copied()
                .unwrap_or(tips[sample.index]),
            sample.fraction,
        );
        ReferencePoint {
            xy_m: sample.xy_m,
            tip_m,
            label: sample.label,
            scored: traj_t >= 0.0,
        }
    }
}

/// Stage 2, inverse kinematics: the target XY → effective tensions, warm-started from the
/// previous cycle, with the load estimate and the pretension.
#[derive(Debug, Clone, Copy)]
pub struct IkStage {
    guess: Guess,
    load_kg: f64,
    gravity: Gravity,
    pretension_n: f64,
}

impl IkStage {
    /// The stage for a run with `config`.
    pub fn new(config: &TrackConfig, gravity: Gravity) -> Self {
        Self {
            guess: Guess::default(),
            load_kg: config.load_kg,
            gravity,
            pretension_n: config.pretension_n,
        }
    }

    /// Solves for `target_m` (XY), or for its stand-in when it is out of reach at the load
    /// ([`Reach::solve`]; the stand-in's XY is returned with the solution); `time_s` labels
    /// an error and the segment.
    pub fn solve_within(
        &mut self,
        robot: &Robot,
        reach: &mut Reach,
        target_m: [f64; 2],
        time_s: f64,
    ) -> Result<(IkSolution, Option<[f64; 2]>), TrackError> {
        let first = self.solve(robot, target_m, time_s)?;
        let got = reach
            .solve(
                robot,
                first,
                &mut self.guess,
                target_m,
                self.load_kg,
                self.gravity,
                self.pretension_n,
                time_s,
            )
            .map_err(|source| TrackError::Ik {
                time_s,
                xy_mm: [target_m[0] * 1e3, target_m[1] * 1e3],
                source,
            })?;
        Ok((got.solution, got.stand_in_m))
    }

    /// Solves for `target_m` (XY); `time_s` only labels an error.
    pub fn solve(
        &mut self,
        robot: &Robot,
        target_m: [f64; 2],
        time_s: f64,
    ) -> Result<IkSolution, TrackError> {
        robot
            .inverse(
                &IkInput {
                    target: Target::Xy(target_m),
                    load_kg: self.load_kg,
                    gravity: self.gravity,
                    pretension_n: self.pretension_n,
                },
                &mut self.guess,
            )
            .map_err(|source| TrackError::Ik {
                time_s,
                xy_mm: [target_m[0] * 1e3, target_m[1] * 1e3],
                source,
            })
    }
}

/// Stage 3, friction feed-forward: the load-cell tensions to ask for, from the IK's effective
/// tensions and the direction each tendon moves. Pulling in, the load cell must read
/// T·e^(μφ); paying out, T·e^(−μφ) (T the effective tension, μ and φ the IK's friction
/// coefficient and friction angle, i.e. the identified robot's).
///
/// The direction is the friction state the shape estimator keeps ([`crate::sense`]), applied
/// to the reference instead of the measurement: a Dahl-type state `s ∈ [−1, 1]` driven by the
/// change of each tendon's path length in the IK's solution, `s ← ±1 + (s ∓ 1)·e^(−|Δℓ|/x₀)`
/// (+1 when the path shortens: the tendon is pulled in through the holes; −1 when it
/// lengthens), with the estimator's slip length `x₀` ([`SenseConfig::slip_length_m`]). So
/// friction turns with the direction the tendon slides, as at the robot's holes, not with the
/// sign of a tension change (a tendon that pays out under a new load does not count as
/// pulling in), the desired tension never jumps when a tendon turns, and the load cell is
/// asked for the tension the estimator maps back to the IK's effective tension. No setting of
/// its own: μ is the calibration's, the lengths are the model's.
#[derive(Debug, Clone, Copy)]
pub struct FrictionFeedForward {
    direction: [f64; 3],
    last_lengths_m: Option<[f64; 3]>,
    slip_length_m: f64,
}

impl FrictionFeedForward {
    /// Every tendon starts pulling in; `slip_length_m` (> 0) is the tendon slide over which
    /// the state moves 63 % of the way to a new direction.
    pub fn new(slip_length_m: f64) -> Self {
        Self {
            direction: [1.0; 3],
            last_lengths_m: None,
            slip_length_m,
        }
    }

    /// The friction direction per tendon, +1 pulling in … −1 paying out.
    pub fn direction(&self) -> [f64; 3] {
        self.direction
    }

    /// The desired load-cell tensions for `ik`.
    pub fn desired_n(&mut self, ik: &IkSolution) -> [f64; 3] {
        if let Some(prev) = self.last_lengths_m {
            for i in 0..3 {
                let pull_in_m = prev[i] - ik.tendon_lengths_m[i];
                let target = if pull_in_m >= 0.0 { 1.0 } else { -1.0 };
                let s = self.direction[i];
                let next = target + (s - target) * (-pull_in_m.abs() / self.slip_length_m).exp();
                if next.is_finite() {
                    self.direction[i] = next.clamp(-1.0, 1.0);
                }
            }
        }
        self.last_lengths_m = Some(ik.tendon_lengths_m);
        let mu_phi = ik.friction_mu * ik.friction_angle_rad;
        if mu_phi.is_nan() || mu_phi <= 0.0 {
            return ik.tensions_n;
        }
        core::array::from_fn(|i| {
            let effective = ik.tensions_n[i] * (-mu_phi).exp();
            effective * (mu_phi * self.direction[i]).exp()
        })
    }
}

/// Stage 5, shape sensing: the [`Sensor`] (tension filters, a friction state per tendon
/// driven by its path length, forward kinematics of the identified robot). A failed solve keeps the last estimate
/// and counts a failure.
#[derive(Debug, Clone)]
pub struct ShapeSensing {
    sensor: Sensor,
    tip_m: [f64; 3],
    backbone_m: Vec<[f64; 3]>,
    failures: u64,
}

impl ShapeSensing {
    /// The straight rod of `length_m` until the first reading.
    pub fn new(sensor: Sensor, length_m: f64) -> Self {
        Self {
            sensor,
            tip_m: [0.0, 0.0, length_m],
            backbone_m: straight_backbone(length_m),
            failures: 0,
        }
    }

    /// Takes the measured tensions at plant time `time_s` and returns the estimated tip.
    pub fn update(&mut self, time_s: f64, measured_n: [f64; 3]) -> [f64; 3] {
        match self.sensor.update(time_s, measured_n) {
            Ok(e) => {
                self.tip_m = e.tip_m;
                self.backbone_m = e.backbone_m.to_vec();
            }
            Err(_) => self.failures += 1,
        }
        self.tip_m
    }

    /// Scores the last estimate against the tracked (true) tip.
    pub fn score(&mut self, true_tip_m: [f64; 3]) {
        self.sensor.score(true_tip_m);
    }

    /// Sets the carried mass the estimator uses from the next reading on, kg.
    pub fn set_load_kg(&mut self, load_kg: f64) {
        self.sensor.set_load_kg(load_kg);
    }

    /// The estimator.
    pub fn sensor(&self) -> &Sensor {
        &self.sensor
    }

    /// Checks the last estimate's 2σ bound against the tracked tip ([`Sensor::check_bound`]).
    pub fn check_bound(&mut self, tracked_tip_m: [f64; 3]) {
        self.sensor.check_bound(tracked_tip_m);
    }

    /// The last estimate's 1σ, m, and the scale the tracker's check put on it.
    pub fn sigma_m(&self) -> Option<(f64, f64)> {
        self.sensor.last().map(|e| (e.tip_sigma_m, e.bound_scale))
    }

    /// The estimate against the tracked tip so far (None before any scored cycle).
    pub fn stats(&self) -> Option<SenseStats> {
        self.sensor.stats()
    }

    /// The estimated backbone, base to tip.
    pub fn backbone_m(&self) -> &[[f64; 3]] {
        &self.backbone_m
    }

    /// Cycles whose estimate failed.
    pub fn failures(&self) -> u64 {
        self.failures
    }
}

/// Stage 6 (optional), the outer correction: an integrator on the IK target toward removing
/// the tip error (estimated or tracked tip), bounded by `max_m`.
#[derive(Debug, Clone, Copy)]
pub struct OuterCorrection {
    config: Option<Correction>,
    shift_m: [f64; 2],
}

impl OuterCorrection {
    /// Off when `config` is `None`.
    pub fn new(config: Option<Correction>) -> Self {
        Self {
            config,
            shift_m: [0.0; 2],
        }
    }

    /// True when it closes the loop on a tracker's tip.
    pub fn needs_tracker(&self) -> bool {
        self.config
            .is_some_and(|c| c.source == CorrectionSource::Tracked)
    }

    /// The IK target for the reference XY.
    pub fn target(&self, xy_m: [f64; 2]) -> [f64; 2] {
        [xy_m[0] + self.shift_m[0], xy_m[1] + self.shift_m[1]]
    }

    /// One integration step of `dt_s` on the error of the chosen tip.
    pub fn update(
        &mut self,
        reference_tip_m: [f64; 3],
        estimated_tip_m: [f64; 3],
        tracked_tip_m: Option<[f64; 3]>,
        dt_s: f64,
    ) {
        let Some(c) = self.config else { return };
        let tip = match c.source {
            CorrectionSource::Estimated => Some(estimated_tip_m),
            CorrectionSource::Tracked => tracked_tip_m,
        };
        if let Some(tip) = tip {
            for j in 0..2 {
                self.shift_m[j] += c.gain_per_s * dt_s * (reference_tip_m[j] - tip[j]);
            }
            let norm = self.shift_m[0].hypot(self.shift_m[1]);
            if norm > c.max_m && norm > 0.0 {
                let s = c.max_m / norm;
                self.shift_m = [self.shift_m[0] * s, self.shift_m[1] * s];
            }
        }
    }
}

/// Stage 7, metrics: tip errors in % of the rod length, overall and per label, for the
/// estimated and (when there is a tracker) the true tip; the largest tension error.
#[derive(Debug, Clone)]
pub struct Metrics {
    length_m: f64,
    overall_est: Accumulator,
    overall_trk: Accumulator,
    label_est: Vec<Accumulator>,
    label_trk: Vec<Accumulator>,
    max_tension_error_n: f64,
    has_tracker: bool,
    last_error_m: f64,
    cycles: u64,
}

impl Metrics {
    /// For a drawing with `labels` labels on a rod of `length_m`.
    pub fn new(labels: usize, length_m: f64) -> Self {
        Self {
            length_m,
            overall_est: Accumulator::default(),
            overall_trk: Accumulator::default(),
            label_est: vec![Accumulator::default(); labels],
            label_trk: vec![Accumulator::default(); labels],
            max_tension_error_n: 0.0,
            has_tracker: false,
            last_error_m: 0.0,
            cycles: 0,
        }
    }

    /// Counts the cycle at `time_s` (scored only after the lead-in).
    pub fn add(
        &mut self,
        time_s: f64,
        r: &ReferencePoint,
        estimated_tip_m: [f64; 3],
        tracked_tip_m: Option<[f64; 3]>,
        desired_n: [f64; 3],
        measured_n: [f64; 3],
    ) {
        self.cycles += 1;
        self.has_tracker |= tracked_tip_m.is_some();
        let error_est_m = dist3(estimated_tip_m, r.tip_m);
        let error_trk_m = tracked_tip_m.map(|p| dist3(p, r.tip_m));
        self.last_error_m = if self.has_tracker {
            error_trk_m.unwrap_or(error_est_m)
        } else {
            error_est_m
        };
        if !r.scored {
            return;
        }
        self.overall_est.add(error_est_m, time_s);
        if let Some(e) = error_trk_m {
            self.overall_trk.add(e, time_s);
        }
        if let Some(l) = r.label {
            self.label_est[l].add(error_est_m, time_s);
            if let Some(e) = error_trk_m {
                self.label_trk[l].add(e, time_s);
            }
        }
        for i in 0..3 {
            self.max_tension_error_n = self
                .max_tension_error_n
                .max((desired_n[i] - measured_n[i]).abs());
        }
    }

    /// Cycles counted so far.
    pub fn cycles(&self) -> u64 {
        self.cycles
    }

    /// What the progress callback sees after `cycle` of `cycles`.
    pub fn progress(&self, cycles: u64, plant_time_s: f64, duration_s: f64) -> Progress {
        let acc = if self.has_tracker {
            &self.overall_trk
        } else {
            &self.overall_est
        };
        let stats = acc.stats(self.length_m);
        Progress {
            cycle: self.cycles,
            cycles,
            plant_time_s,
            duration_s,
            error_pct: self.last_error_m * 100.0 / self.length_m,
            max_error_pct: stats.max_pct,
            mean_error_pct: stats.mean_pct,
        }
    }

    /// The report of the run so far.
    pub fn report(
        &self,
        status: RunStatus,
        trajectory: &Trajectory,
        plant_time_s: f64,
        clock: &ReferenceClock,
        fk_failures: u64,
        sensing: Option<SenseStats>,
    ) -> TrackReport {
        let length_m = self.length_m;
        let has_tracker = self.has_tracker;
        let labels = trajectory
            .labels
            .iter()
            .enumerate()
            .map(|(i, name)| LabelReport {
                label: name.clone(),
                estimated: self.label_est[i].stats(length_m),
                tracked: has_tracker.then(|| self.label_trk[i].stats(length_m)),
            })
            .collect();
        TrackReport {
            status,
            trajectory: trajectory.name.clone(),
            points: trajectory.drawing_points(),
            cycles: self.cycles,
            plant_time_s,
            lead_in_s: clock.lead_in_s(),
            settled: clock.settled(),
            slowed_down_s: clock.slowed().0,
            slowest_rate: clock.slowed().1,
            mean_fan_duty: None,
            estimated: self.overall_est.stats(length_m),
            tracked: has_tracker.then(|| self.overall_trk.stats(length_m)),
            labels,
            max_tension_error_n: self.max_tension_error_n,
            fk_failures,
            sensing: if has_tracker { sensing } else { None },
            log: None,
            load_estimate: None,
            load_samples: Vec::new(),
            unreachable: Vec::new(),
        }
    }
}

/// The one place a drive failure becomes a [`TrackError`] at plant time `time_s`.
pub fn drive_error<E: HardwareError>(e: DriveError<E>, time_s: f64) -> TrackError {
    match e {
        DriveError::Controller { spring, source } => TrackError::Controller {
            spring,
            time_s,
            source,
        },
        DriveError::Hardware(e) => hardware_error(e, time_s),
    }
}

pub(crate) fn hardware_error<E: HardwareError>(e: E, time_s: f64) -> TrackError {
    TrackError::Hardware {
        kind: e.kind(),
        time_s,
        source: Box::new(e),
    }
}

fn straight_backbone(length_m: f64) -> Vec<[f64; 3]> {
    (0..BACKBONE_POINTS)
        .map(|i| {
            let s = length_m * i as f64 / (BACKBONE_POINTS.max(2) - 1) as f64;
            [0.0, 0.0, s]
        })
        .collect()
}

fn lerp3(a: [f64; 3], b: [f64; 3], f: f64) -> [f64; 3] {
    [
        a[0] + f * (b[0] - a[0]),
        a[1] + f * (b[1] - a[1]),
        a[2] + f * (b[2] - a[2]),
    ]
}

fn dist3(a: [f64; 3], b: [f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

/// The word a status is written as in the report and the CLI's JSON.
pub fn status_str(status: RunStatus) -> &'static str {
    match status {
        RunStatus::Completed => "completed",
        RunStatus::Stopped => "stopped",
        RunStatus::Error => "error",
        RunStatus::Fault => "fault",
    }
}

fn serialize_status<S: serde::Serializer>(status: &RunStatus, s: S) -> Result<S::Ok, S::Error> {
    s.serialize_str(status_str(*status))
}
