//! The MCAP run log: one file per run, JSON messages with `jsonschema` schemas, so it opens in
//! Foxglove (the backbone is a `foxglove.SceneUpdate` line strip, the tip path a
//! `foxglove.PosesInFrame`) and Python reads it with the `mcap` package.
//!
//! Timestamps (`log_time`, `publish_time`) are plant time since the start of the run, in
//! nanoseconds, so the same seeded simulation writes the same bytes.
//!
//! The file stays readable however the run ends: [`RunLog::finish`] writes the summary; if the
//! log is dropped unfinished (an error mid-run, a panic unwinding) `Drop` writes an `outcome`
//! metadata record saying so and the summary; and the writer closes its chunk and flushes the
//! file every [`LogOptions::flush_period_s`] of plant time, so a run killed with SIGKILL leaves
//! every chunk up to the last flush readable by [`read_log`].
//!
//! Channels (topic → schema):
//!
//! | topic | schema | rate |
//! |---|---|---|
//! | `/tensions/desired` | `smarod.Tensions` | every cycle |
//! | `/tensions/measured` | `smarod.MeasuredTensions` | every cycle |
//! | `/duties` | `smarod.Duties` | every cycle |
//! | `/tip/reference` | `smarod.Tip` | every cycle |
//! | `/tip/estimated` | `smarod.Tip` | every cycle |
//! | `/tip/true` | `smarod.Tip` | every cycle with a tracked tip (simulator) |
//! | `/load/estimate` | `smarod.Load` | every cycle (`sigma_kg` when the load is estimated online) |
//! | `/load/true` | `smarod.Load` | every cycle of a simulated run with a load profile |
//! | `/reference/unreachable` | `smarod.Unreachable` | once per stretch of reference out of reach at the load used ([`crate::reach`]), when it ends |
//! | `/robot/backbone` | `foxglove.SceneUpdate` | every [`LogOptions::scene_every`] cycles |
//! | `/tip/path` | `foxglove.PosesInFrame` | every [`LogOptions::path_period_s`], and at the end (at most [`MAX_PATH_POSES`] poses) |
//! | `/reference/path` | `foxglove.PosesInFrame` | once, at the start |
//! | `/tf` | `foxglove.FrameTransform` | once: `world` → `base`, turned so the hanging robot hangs |
//! | `/scene/world` | `foxglove.SceneUpdate` | once, a task's obstacles, objects and targets ([`RunLog::set_scene`]) |
//! | `/body/clearance` | `smarod.Clearance` | with every backbone, a run with a scene |
//!
//! Metadata records: `run` (`version`, `config` as JSON) at the start, `outcome` (`status`:
//! `completed`, `stopped`, `error` or `aborted`, and `result` as JSON) at the end.

//!
//! The module is the message types (here), the writer ([`RunLog`], `writer.rs`), the
//! channels' JSON Schemas (`schemas.rs`) and the reader ([`read_log`], `reader.rs`).

mod reader;
mod scene;
mod schemas;
mod writer;

pub use reader::{LogData, read_log, read_log_bytes};
pub use scene::{ClearanceMsg, LogScene, SceneMarker};
pub use schemas::schema;
pub use writer::{MAX_PATH_POSES, RunLog};

use serde::{Deserialize, Serialize};
use smarod_hal::StatusFlags;
use std::path::PathBuf;

/// Topic names of the run log.
pub mod topics {
    /// Desired load-cell tensions from the inverse kinematics.
    pub const DESIRED_TENSIONS: &str = "/tensions/desired";
    /// Measured load-cell tensions.
    pub const MEASURED_TENSIONS: &str = "/tensions/measured";
    /// PWM duties sent to the springs.
    pub const DUTIES: &str = "/duties";
    /// Reference tip on the workspace surface.
    pub const REFERENCE_TIP: &str = "/tip/reference";
    /// Tip estimated by forward kinematics from the measured tensions.
    pub const ESTIMATED_TIP: &str = "/tip/estimated";
    /// Tip from an external tracker (the simulator's true robot).
    pub const TRUE_TIP: &str = "/tip/true";
    /// Carried-mass estimate.
    pub const LOAD: &str = "/load/estimate";
    /// The simulated plant's true carried mass (a run with a load profile).
    pub const TRUE_LOAD: &str = "/load/true";
    /// A stretch of reference out of reach at the load used, and its stand-in
    /// ([`crate::reach`]): one message when it ends. Its channel is created with the first.
    pub const UNREACHABLE: &str = "/reference/unreachable";
    /// The estimated backbone as a Foxglove scene.
    pub const BACKBONE: &str = "/robot/backbone";
    /// The estimated tip path so far.
    pub const TIP_PATH: &str = "/tip/path";
    /// The whole reference path.
    pub const REFERENCE_PATH: &str = "/reference/path";
    /// The base frame's pose in the world.
    pub const TF: &str = "/tf";
    /// 1σ of the estimated tip and the scale a tracker's check put on it. Its channel is
    /// created with the first cycle that has one.
    pub const TIP_SIGMA: &str = "/tip/sigma";
    /// Faults (a firmware flag acted on, a broken part seen): one message each. Its channel is
    /// created with the first fault, so a fault-free log is what it was before faults existed.
    pub const FAULTS: &str = "/faults";
    /// A task's world (obstacles, objects, targets) as a Foxglove scene, once
    /// ([`super::RunLog::set_scene`]); no channel without one.
    pub const SCENE: &str = "/scene/world";
    /// The estimated body's smallest clearance to the scene's obstacles, with every backbone
    /// (a run with a scene only).
    pub const CLEARANCE: &str = "/body/clearance";
    /// Every topic, in the order the channels are created.
    pub const ALL: [&str; 11] = [
        DESIRED_TENSIONS,
        MEASURED_TENSIONS,
        DUTIES,
        REFERENCE_TIP,
        ESTIMATED_TIP,
        TRUE_TIP,
        LOAD,
        BACKBONE,
        TIP_PATH,
        REFERENCE_PATH,
        TF,
    ];
}

/// Frame id of the robot's base frame in the log.
pub const BASE_FRAME: &str = "base";
/// Frame id of the world frame (Z up) the base hangs from.
pub const WORLD_FRAME: &str = "world";

/// Errors of the run log.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum LogError {
    /// The file could not be created, written or read.
    #[error("run log '{path}': {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// The MCAP writer or reader failed.
    #[error("run log '{path}': {source}")]
    Mcap {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: mcap::McapError,
    },
    /// A message could not be encoded or decoded.
    #[error("run log '{path}', topic {topic}: {source}")]
    Json {
        /// The file.
        path: PathBuf,
        /// The topic.
        topic: String,
        /// The cause.
        source: serde_json::Error,
    },
    /// The file is not an MCAP file at all.
    #[error("'{path}' is not an MCAP run log: {reason}")]
    NotALog {
        /// The file.
        path: PathBuf,
        /// Why.
        reason: String,
    },
}

/// How often the log writes what.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LogOptions {
    /// Close the current chunk and flush the file at least this often, seconds of plant time.
    pub flush_period_s: f64,
    /// Write the backbone scene every this many cycles (1 = every cycle).
    pub scene_every: u32,
    /// Write the tip path every this many seconds of plant time.
    pub path_period_s: f64,
    /// Keep a tip-path pose every this many seconds of plant time (doubled whenever the path
    /// reaches [`MAX_PATH_POSES`]).
    pub path_sample_s: f64,
}

impl Default for LogOptions {
    fn default() -> Self {
        Self {
            flush_period_s: 1.0,
            scene_every: 5,
            path_period_s: 1.0,
            path_sample_s: 0.2,
        }
    }
}

/// `/tensions/desired`: three tensions.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TensionsMsg {
    /// Plant time since the start of the run, s.
    pub time_s: f64,
    /// Tensions of springs 1, 2, 3, N.
    pub tension_n: [f64; 3],
}

/// `/tensions/measured`: load-cell tensions and the hardware's status flags.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MeasuredMsg {
    /// Plant time since the start of the run, s.
    pub time_s: f64,
    /// Tensions of springs 1, 2, 3, N.
    pub tension_n: [f64; 3],
    /// Status flag bits (see [`StatusFlags`]).
    pub status: u16,
}

/// `/duties`: PWM duties.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DutiesMsg {
    /// Plant time since the start of the run, s.
    pub time_s: f64,
    /// Duties of springs 1, 2, 3, in [0, 1].
    pub duty: [f64; 3],
    /// The fan's duty, in [0, 1], on a robot that has one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fan: Option<f64>,
}

/// `/tip/reference`, `/tip/estimated`, `/tip/true`: a tip position.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TipMsg {
    /// Plant time since the start of the run, s.
    pub time_s: f64,
    /// Position in the base frame, m.
    pub position_m: [f64; 3],
    /// Distance to the reference tip, m (estimated and true tips).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error_m: Option<f64>,
    /// Letter or part of the drawing (reference tip; absent on pen-up moves).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub label: Option<String>,
    /// True during the lead-in, while the reference holds the first point and the metrics
    /// do not count yet (reference tip; absent when false).
    #[serde(default, skip_serializing_if = "is_false")]
    pub lead_in: bool,
}

fn is_false(b: &bool) -> bool {
    !*b
}

/// `/load/estimate`: carried mass.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LoadMsg {
    /// Plant time since the start of the run, s.
    pub time_s: f64,
    /// Carried mass, kg.
    pub load_kg: f64,
    /// 1σ of the estimate, kg, when the load is estimated online.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sigma_kg: Option<f64>,
}

/// One `/reference/unreachable` message ([`crate::reach::UnreachableSegment`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct UnreachableMsg {
    /// First cycle out of reach, plant time since the start of the run, s.
    pub start_s: f64,
    /// Last cycle out of reach, s.
    pub end_s: f64,
    /// The largest load the loop used in it, kg.
    pub load_kg: f64,
    /// The reference point farthest from its stand-in, base-frame XY, m.
    pub reference_m: [f64; 2],
    /// Its stand-in, the reachable point tracked, m.
    pub tracked_m: [f64; 2],
    /// Their distance, m.
    pub shortfall_m: f64,
    /// A tension limit (not the rod's length) bounded a point of it.
    pub tension_limited: bool,
}

impl From<&crate::reach::UnreachableSegment> for UnreachableMsg {
    fn from(s: &crate::reach::UnreachableSegment) -> Self {
        Self {
            start_s: s.start_s,
            end_s: s.end_s,
            load_kg: s.load_kg,
            reference_m: s.reference_m,
            tracked_m: s.tracked_m,
            shortfall_m: s.shortfall_m,
            tension_limited: s.tension_limited,
        }
    }
}

/// One `/tip/sigma` message.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TipSigmaMsg {
    /// Plant time since the start of the run, s.
    pub time_s: f64,
    /// 1σ of the estimated tip, m (with the scale).
    pub sigma_m: f64,
    /// The scale `k` a tracker's check put on σ (1: unchecked or unchanged).
    pub bound_scale: f64,
}

/// The estimate's uncertainty in one cycle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TipSigma {
    /// 1σ of the estimated tip, m (with the scale).
    pub sigma_m: f64,
    /// The scale a tracker's check put on it.
    pub bound_scale: f64,
}

/// Everything the loop logs in one cycle.
#[derive(Debug, Clone, Copy)]
pub struct CycleRecord<'a> {
    /// Plant time since the start of the run, s (non-decreasing from cycle to cycle).
    pub time_s: f64,
    /// Desired tensions, N.
    pub desired_n: [f64; 3],
    /// Measured tensions, N.
    pub measured_n: [f64; 3],
    /// Hardware status flags.
    pub status: StatusFlags,
    /// Duties applied, [0, 1].
    pub duties: [f64; 3],
    /// The fan's duty, [0, 1], when the run drives one.
    pub fan_duty: Option<f64>,
    /// Reference tip, m.
    pub reference_tip_m: [f64; 3],
    /// Letter of the reference, if any.
    pub reference_label: Option<&'a str>,
    /// True during the lead-in (the metrics do not count it).
    pub lead_in: bool,
    /// Tip estimated from the measured tensions, m.
    pub estimated_tip_m: [f64; 3],
    /// Tip from an external tracker, m.
    pub true_tip_m: Option<[f64; 3]>,
    /// Carried-mass estimate, kg.
    pub load_kg: f64,
    /// Its 1σ, kg, when the load is estimated online.
    pub load_sigma_kg: Option<f64>,
    /// The simulated plant's true carried mass, kg (a run with a load profile).
    pub true_load_kg: Option<f64>,
    /// Estimated backbone, base to tip, m.
    pub backbone_m: &'a [[f64; 3]],
    /// The estimate's 1σ, when the estimator has one.
    pub sigma: Option<TipSigma>,
}

/// How a run ended, for the `outcome` metadata record.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RunStatus {
    /// The trajectory was tracked to its end.
    Completed,
    /// The stop flag (Ctrl-C) ended the run.
    Stopped,
    /// An error ended the run.
    Error,
    /// A detected fault ended the run (outputs off; the faults are in the log's `/faults`).
    Fault,
}

impl RunStatus {
    fn as_str(self) -> &'static str {
        match self {
            RunStatus::Completed => "completed",
            RunStatus::Stopped => "stopped",
            RunStatus::Error => "error",
            RunStatus::Fault => "fault",
        }
    }
}
