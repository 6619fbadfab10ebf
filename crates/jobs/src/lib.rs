//! The runs the CLI and Python start, as library calls.
//!
//! `smarod track` and `smarod weigh` are jobs: check every input before anything moves, build
//! the simulated plant (or take a [`Hardware`]), calibrate or weigh first when asked, run, and
//! hand back a typed outcome. The command line parses its arguments into [`TrackOptions`] /
//! [`WeighOptions`] and prints the outcome (table or JSON); the Python module calls the same
//! functions, so both give the same numbers for the same options and seed.
//!
//! The options' [`Default`] is what the CLI runs without flags.
//!
//! Every run is bounded before it starts ([`limits`]): a run whose plant time, cycle count or
//! log size would pass the limit is refused with [`JobError::BadOption`]. Whatever ends a run
//! (success, an error, the stop flag) the heaters and the pump are switched off.
//!
//! ```no_run
//! use smarod_jobs::{LogChoice, PlantSpec, TrackOptions, track_simulated};
//! let options = TrackOptions { trajectory: "circle".into(), log: LogChoice::Off, ..TrackOptions::default() };
//! let outcome = track_simulated(&options, &PlantSpec::default(), 0, &mut Default::default()).unwrap();
//! println!("{:?}", outcome.report.tracked.map(|s| s.max_pct));
//! ```

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use smarod_controller::fault::{MonitorConfig, Supervised, SupervisedError};
use smarod_controller::{ErrorKind, Hardware, HardwareError, Measurement};

mod handover;
mod place;
mod plant;
pub mod scene;
mod task;
mod track;
mod weigh;
mod world;

pub use handover::{
    HANDOVER_CHECK_G, HANDOVER_SEAL_MM, HandoverOptions, HandoverOutcome, HandoverRobot,
    handover_simulated,
};
pub use place::{
    PLACE_TOLERANCE_MM, Phase, PlaceOptions, PlaceOutcome, PlaceTask, pick_and_place_simulated,
};
pub use plant::{PlantRod, PlantSpec};
pub use smarod_controller::fault::{Fault, FaultCounters, FaultKind};
pub use smarod_estimation::routine::BendTarget;
pub use task::{TaskOutcome, pick_and_track_simulated};
pub use track::{
    AtRest, ControllerKind, CorrectionKind, FLOOR_TOLERANCE_SIGMAS, FanChoice, LOAD_BAND_G,
    LOAD_SETTLE_S, LoadBelief, LoadChangeScore, LoadScore, LogChoice, ShakedownChoice, TrackHooks,
    TrackOptions, TrackOutcome, TrackProgress, calibration_json, track_on_hardware,
    track_simulated,
};
pub use weigh::{
    DEFAULT_BEND_N, DEFAULT_SLACK_DUTY, LoadWeighing, MAX_WEIGH_PLANT_TIME_S, Observation,
    PickWeighing, SCALE_RECORD_FORMAT, ScaleGrasp, ScaleRecord, ScaleRoutine, Verdict,
    WeighOptions, WeighOutcome, WeighPose, WeighStatus, Weighing, simulated_plant_name,
    weigh_on_hardware, weigh_simulated,
};
pub use world::{
    Observed, OnRobot, PlantBehind, PlantRef, ScenePlant, SceneWorld, plant_obstacles,
};

/// The bounds every run is checked against before it starts.
pub mod limits {
    /// Longest run, s of plant time (lead-in, calibration and weighing included): one hour.
    pub const MAX_PLANT_TIME_S: f64 = 3600.0;
    /// Most control cycles of one tracking run (one hour at 50 Hz).
    pub const MAX_CYCLES: u64 = 180_000;
    /// Largest run log, bytes (estimated from the cycles before the run starts): 1 GiB.
    pub const MAX_LOG_BYTES: u64 = 1 << 30;
    /// Log bytes one control cycle writes, an upper estimate (the heart's log: 7.4 MB for
    /// 9,880 cycles, 750 B each).
    pub const LOG_BYTES_PER_CYCLE: u64 = 2048;
}

/// Why a job refused to start or failed.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum JobError {
    /// An option is out of range or unusable. `option` is the option's name in the library
    /// (`max_speed_mm_s`); the CLI shows it as `--max-speed-mm-s`. `message` starts with the
    /// value and says the limit.
    #[error("{option} {message}")]
    BadOption {
        /// The option's name.
        option: &'static str,
        /// The value and what is wrong with it.
        message: String,
    },
    /// An input is unusable (a message of its own, naming it).
    #[error("{0}")]
    BadInput(String),
    /// The run failed while running (hardware, solver, log).
    #[error("{0}")]
    Runtime(String),
    /// The stop flag was set (Ctrl-C); the outputs are off.
    #[error("stopped")]
    Stopped,
    /// A fault ended the run; every output is off. The message is the fault's one line.
    #[error("{}", .0.line())]
    Fault(Box<FaultEnd>),
}

/// The faults of a run a fault ended, and the flags it counted.
#[derive(Debug, Clone, PartialEq)]
pub struct FaultEnd {
    /// Every fault seen, in order; the last one ended the run.
    pub faults: Vec<Fault>,
    /// The flags counted.
    pub counters: FaultCounters,
}

impl FaultEnd {
    /// The JSON object a fault exit prints with `--json`: `status: "fault"`, `faults`,
    /// `fault_counters`.
    pub fn json(&self) -> serde_json::Value {
        serde_json::json!({
            "status": "fault",
            "faults": self.faults,
            "fault_counters": self.counters,
        })
    }

    /// The one line naming the fault that ended the run.
    pub fn line(&self) -> String {
        self.faults
            .iter()
            .rev()
            .find(|f| f.outputs_off_at_s.is_some() || f.action.starts_with("stopped"))
            .or(self.faults.last())
            .map_or_else(|| "fault".to_string(), Fault::line)
    }
}

impl JobError {
    fn bad(option: &'static str, message: impl Into<String>) -> Self {
        JobError::BadOption {
            option,
            message: message.into(),
        }
    }
}

/// Result alias of the jobs.
pub type JobResult<T> = Result<T, JobError>;

/// The error of a [`Guarded`] hardware: the backend's, or the stop flag.
#[derive(Debug, thiserror::Error)]
pub enum GuardError<E: HardwareError> {
    /// The backend failed.
    #[error(transparent)]
    Hardware(E),
    /// The stop flag is set.
    #[error("stopped")]
    Stopped,
}

impl<E: HardwareError> HardwareError for GuardError<E> {
    fn kind(&self) -> ErrorKind {
        match self {
            GuardError::Hardware(e) => e.kind(),
            GuardError::Stopped => ErrorKind::Other,
        }
    }
}

/// A hardware that refuses to go on once the stop flag is set (while `armed`), so routines
/// without a stop flag of their own (calibration, weighing) end at the next read or wait; that
/// acts on every fault through its [`Supervised`] (every firmware flag, broken parts seen in
/// the physics: `smarod_controller::fault`); and that switches the outputs off when dropped,
/// whatever way the job ends.
pub(crate) struct Guarded<'a, H: Hardware> {
    sup: Supervised<&'a mut H>,
    stop: Option<Arc<AtomicBool>>,
    /// Whether the stop flag turns reads and waits into errors (off while the tracker runs:
    /// it has its own flag and ends cleanly with a report).
    pub(crate) armed: bool,
    /// Whether [`Hardware::outputs_off`] keeps the duties and the pump as they are (a
    /// handover: a tracking run's end hands the robot to a hold at constant heating with the
    /// object still in its cup). A stop or a fault still switches them off, and so does the
    /// drop.
    pub(crate) hold_outputs: bool,
}

impl<'a, H: Hardware> Guarded<'a, H> {
    pub(crate) fn new(hw: &'a mut H, stop: Option<Arc<AtomicBool>>) -> Self {
        Self::with_monitor(hw, stop, MonitorConfig::default())
    }

    pub(crate) fn with_monitor(
        hw: &'a mut H,
        stop: Option<Arc<AtomicBool>>,
        monitor: MonitorConfig,
    ) -> Self {
        Self {
            sup: Supervised::new(hw, monitor),
            stop,
            armed: true,
            hold_outputs: false,
        }
    }

    pub(crate) fn stopped(&self) -> bool {
        self.stop.as_ref().is_some_and(|s| s.load(Ordering::SeqCst))
    }

    fn check(&self) -> Result<(), GuardError<SupervisedError<H::Error>>> {
        if self.armed && self.stopped() {
            Err(GuardError::Stopped)
        } else {
            Ok(())
        }
    }

    /// The wrapped hardware.
    pub(crate) fn inner(&mut self) -> &mut H {
        self.sup.inner()
    }

    /// The supervisor, shared.
    pub(crate) fn supervisor_ref(&self) -> &Supervised<&'a mut H> {
        &self.sup
    }

    /// The job's error for a failed call: stopped (Ctrl-C), a fault that ended the run, or
    /// the failure's own message.
    pub(crate) fn error(&self, message: impl std::fmt::Display) -> JobError {
        if self.sup.stopping_fault().is_some() {
            JobError::Fault(Box::new(FaultEnd {
                faults: self.sup.faults().to_vec(),
                counters: self.sup.counters(),
            }))
        } else if self.stopped() {
            JobError::Stopped
        } else {
            JobError::Runtime(message.to_string())
        }
    }
}

impl<H: Hardware> Drop for Guarded<'_, H> {
    fn drop(&mut self) {
        // Best effort: the job's own error (if any) is the one to report.
        let _ = self.sup.outputs_off();
    }
}

impl<H: Hardware> Hardware for Guarded<'_, H> {
    type Error = GuardError<SupervisedError<H::Error>>;

    fn read(&mut self) -> Result<Measurement, Self::Error> {
        self.check()?;
        self.sup.read().map_err(GuardError::Hardware)
    }

    fn set_duties(&mut self, duties: [f64; 3]) -> Result<(), Self::Error> {
        self.sup.set_duties(duties).map_err(GuardError::Hardware)
    }

    fn set_pump(&mut self, on: bool) -> Result<(), Self::Error> {
        self.sup.set_pump(on).map_err(GuardError::Hardware)
    }

    fn tare(&mut self) -> Result<(), Self::Error> {
        self.sup.tare().map_err(GuardError::Hardware)
    }

    fn has_fan(&self) -> bool {
        self.sup.has_fan()
    }

    fn set_fan(&mut self, duty: f64) -> Result<(), Self::Error> {
        self.sup.set_fan(duty).map_err(GuardError::Hardware)
    }

    fn now_s(&self) -> f64 {
        self.sup.now_s()
    }

    fn wait_until(&mut self, time_s: f64) -> Result<(), Self::Error> {
        self.check()?;
        self.sup.wait_until(time_s).map_err(GuardError::Hardware)
    }

    fn outputs_off(&mut self) -> Result<(), Self::Error> {
        if self.hold_outputs && !self.stopped() && self.sup.stopping_fault().is_none() {
            return Ok(());
        }
        self.sup.outputs_off().map_err(GuardError::Hardware)
    }
}

/// A number for a message: plain when it reads well, in exponent form when it is very large
/// or very small (`1e308`, not 309 digits), `NaN` and `inf` as such. The CLI's messages use it
/// too.
pub fn num(v: f64) -> String {
    if v.is_finite() && v != 0.0 && !(1e-4..1e9).contains(&v.abs()) {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

/// Checks a finite value against a closed range; `unit` and the range go in the message.
pub(crate) fn in_range(
    option: &'static str,
    value: f64,
    lo: f64,
    hi: f64,
    unit: &str,
) -> JobResult<f64> {
    if value.is_finite() && (lo..=hi).contains(&value) {
        Ok(value)
    } else {
        Err(JobError::bad(
            option,
            format!(
                "{} is out of range: must be within {lo}..={hi} {unit}",
                num(value)
            ),
        ))
    }
}

/// Checks a finite value in the half-open range (0, hi].
pub(crate) fn positive_up_to(
    option: &'static str,
    value: f64,
    hi: f64,
    unit: &str,
) -> JobResult<f64> {
    if value.is_finite() && value > 0.0 && value <= hi {
        Ok(value)
    } else {
        Err(JobError::bad(
            option,
            format!(
                "{} is out of range: must be within 0 (exclusive) ..={hi} {unit}",
                num(value)
            ),
        ))
    }
}

/// Fills in the onset of each fault from the faults injected in the simulated plant: the
/// latest injected one on the same spring that began before it was seen.
pub fn onsets(faults: &mut [Fault], injected: &[smarod_sim_plant::FaultSpec]) {
    for f in faults {
        let Some(spring) = f.spring else { continue };
        let at_s = injected
            .iter()
            .filter(|i| i.spring == spring && i.at_s <= f.detected_at_s + 1e-9)
            .map(|i| i.at_s)
            .fold(None, |a: Option<f64>, b| Some(a.map_or(b, |a| a.max(b))));
        f.set_onset(at_s);
    }
}

/// A simulated job's result with the onsets of its faults filled in.
pub(crate) fn with_onsets<T>(
    r: JobResult<T>,
    injected: &[smarod_sim_plant::FaultSpec],
    faults: impl FnOnce(&mut T) -> &mut Vec<Fault>,
) -> JobResult<T> {
    match r {
        Ok(mut v) => {
            onsets(faults(&mut v), injected);
            Ok(v)
        }
        Err(JobError::Fault(mut end)) => {
            onsets(&mut end.faults, injected);
            Err(JobError::Fault(end))
        }
        Err(e) => Err(e),
    }
}

/// Whether a file can be written at `path` once a run is done, checked before anything moves:
/// its folder exists and `path` is not itself a folder. `Err` names the path and what is wrong.
pub fn check_output_path(path: &std::path::Path) -> Result<(), String> {
    let parent = path.parent().filter(|p| !p.as_os_str().is_empty());
    if let Some(dir) = parent {
        if !dir.is_dir() {
            return Err(format!(
                "{}: the folder {} does not exist",
                path.display(),
                dir.display()
            ));
        }
    }
    if path.is_dir() {
        return Err(format!("{}: is a folder, not a file", path.display()));
    }
    if path.as_os_str().is_empty() {
        return Err("the path is empty".to_string());
    }
    Ok(())
}
