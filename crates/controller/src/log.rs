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
//! | `/load/estimate` | `smarod.Load` | every cycle |
//! | `/robot/backbone` | `foxglove.SceneUpdate` | every [`LogOptions::scene_every`] cycles |
//! | `/tip/path` | `foxglove.PosesInFrame` | every [`LogOptions::path_period_s`], and at the end (at most [`MAX_PATH_POSES`] poses) |
//! | `/reference/path` | `foxglove.PosesInFrame` | once, at the start |
//! | `/tf` | `foxglove.FrameTransform` | once: `world` → `base`, turned so the hanging robot hangs |
//!
//! Metadata records: `run` (`version`, `config` as JSON) at the start, `outcome` (`status`:
//! `completed`, `stopped`, `error` or `aborted`, and `result` as JSON) at the end.

use serde::{Deserialize, Serialize};
use serde_json::{Value, json};
use smarod_hal::StatusFlags;
use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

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
    /// The estimated backbone as a Foxglove scene.
    pub const BACKBONE: &str = "/robot/backbone";
    /// The estimated tip path so far.
    pub const TIP_PATH: &str = "/tip/path";
    /// The whole reference path.
    pub const REFERENCE_PATH: &str = "/reference/path";
    /// The base frame's pose in the world.
    pub const TF: &str = "/tf";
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
    /// Estimated backbone, base to tip, m.
    pub backbone_m: &'a [[f64; 3]],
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
}

impl RunStatus {
    fn as_str(self) -> &'static str {
        match self {
            RunStatus::Completed => "completed",
            RunStatus::Stopped => "stopped",
            RunStatus::Error => "error",
        }
    }
}

type McapWriter = mcap::Writer<BufWriter<File>>;

/// An open run log.
pub struct RunLog {
    path: PathBuf,
    writer: Option<McapWriter>,
    channels: BTreeMap<&'static str, u16>,
    sequence: u32,
    options: LogOptions,
    cycles: u64,
    last_flush_s: f64,
    last_path_s: f64,
    last_path_sample_s: f64,
    last_time_s: f64,
    tip_history_m: Vec<[f64; 3]>,
    path_sample_s: f64,
}

/// Most poses in one `/tip/path` message; past it the history is thinned to every other pose.
pub const MAX_PATH_POSES: usize = 1000;

impl std::fmt::Debug for RunLog {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RunLog")
            .field("path", &self.path)
            .field("cycles", &self.cycles)
            .field("finished", &self.writer.is_none())
            .finish()
    }
}

impl RunLog {
    /// Creates the log at `path` and writes the `run` metadata (`version`, `config`).
    pub fn create(path: &Path, config: &Value, options: LogOptions) -> Result<RunLog, LogError> {
        let file = File::create(path).map_err(|source| LogError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let mcap_err = |source| LogError::Mcap {
            path: path.to_path_buf(),
            source,
        };
        let mut writer = mcap::WriteOptions::new()
            .profile("")
            .compression(Some(mcap::Compression::Zstd))
            .compression_threads(0)
            .create(BufWriter::new(file))
            .map_err(mcap_err)?;
        let mut channels = BTreeMap::new();
        for topic in topics::ALL {
            let (schema_name, schema) = schema_for(topic);
            let data = serde_json::to_vec(&schema).map_err(|source| LogError::Json {
                path: path.to_path_buf(),
                topic: topic.to_string(),
                source,
            })?;
            let schema_id = writer
                .add_schema(schema_name, "jsonschema", &data)
                .map_err(mcap_err)?;
            let id = writer
                .add_channel(schema_id, topic, "json", &BTreeMap::new())
                .map_err(mcap_err)?;
            channels.insert(topic, id);
        }
        let mut run = BTreeMap::new();
        run.insert("version".to_string(), env!("CARGO_PKG_VERSION").to_string());
        run.insert("config".to_string(), config.to_string());
        writer
            .write_metadata(&mcap::records::Metadata {
                name: "run".to_string(),
                metadata: run,
            })
            .map_err(mcap_err)?;
        let mut log = RunLog {
            path: path.to_path_buf(),
            writer: Some(writer),
            channels,
            sequence: 0,
            options,
            cycles: 0,
            last_flush_s: 0.0,
            last_path_s: 0.0,
            last_path_sample_s: f64::NEG_INFINITY,
            last_time_s: 0.0,
            tip_history_m: Vec::new(),
            path_sample_s: options.path_sample_s,
        };
        // The hanging robot's +Z points down: turn the base frame by 180° about X in the
        // world so Foxglove (Z up) shows it hanging.
        log.write_json(
            topics::TF,
            0.0,
            &json!({
                "timestamp": stamp(0.0),
                "parent_frame_id": WORLD_FRAME,
                "child_frame_id": BASE_FRAME,
                "translation": {"x": 0.0, "y": 0.0, "z": 0.0},
                "rotation": {"x": 1.0, "y": 0.0, "z": 0.0, "w": 0.0},
            }),
        )?;
        log.flush()?;
        Ok(log)
    }

    /// The file's path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Writes the whole reference path once (`/reference/path`).
    pub fn write_reference_path(&mut self, tips_m: &[[f64; 3]]) -> Result<(), LogError> {
        let msg = poses_in_frame(0.0, tips_m);
        self.write_json(topics::REFERENCE_PATH, 0.0, &msg)
    }

    /// Writes one cycle: every per-cycle channel, the backbone every `scene_every` cycles, the
    /// tip path every `path_period_s`; closes the chunk and flushes every `flush_period_s`.
    pub fn write_cycle(&mut self, c: &CycleRecord<'_>) -> Result<(), LogError> {
        let t = c.time_s;
        self.last_time_s = t;
        self.write_json(
            topics::DESIRED_TENSIONS,
            t,
            &TensionsMsg {
                time_s: t,
                tension_n: c.desired_n,
            },
        )?;
        self.write_json(
            topics::MEASURED_TENSIONS,
            t,
            &MeasuredMsg {
                time_s: t,
                tension_n: c.measured_n,
                status: c.status.0,
            },
        )?;
        self.write_json(
            topics::DUTIES,
            t,
            &DutiesMsg {
                time_s: t,
                duty: c.duties,
            },
        )?;
        self.write_json(
            topics::REFERENCE_TIP,
            t,
            &TipMsg {
                time_s: t,
                position_m: c.reference_tip_m,
                error_m: None,
                label: c.reference_label.map(str::to_string),
                lead_in: c.lead_in,
            },
        )?;
        self.write_json(
            topics::ESTIMATED_TIP,
            t,
            &TipMsg {
                time_s: t,
                position_m: c.estimated_tip_m,
                error_m: Some(dist3(c.estimated_tip_m, c.reference_tip_m)),
                label: None,
                lead_in: false,
            },
        )?;
        if let Some(true_tip) = c.true_tip_m {
            self.write_json(
                topics::TRUE_TIP,
                t,
                &TipMsg {
                    time_s: t,
                    position_m: true_tip,
                    error_m: Some(dist3(true_tip, c.reference_tip_m)),
                    label: None,
                    lead_in: false,
                },
            )?;
        }
        self.write_json(
            topics::LOAD,
            t,
            &LoadMsg {
                time_s: t,
                load_kg: c.load_kg,
            },
        )?;
        if self.cycles % u64::from(self.options.scene_every.max(1)) == 0 {
            let scene = backbone_scene(t, c.backbone_m);
            self.write_json(topics::BACKBONE, t, &scene)?;
        }
        if t - self.last_path_sample_s >= self.path_sample_s {
            self.tip_history_m.push(c.estimated_tip_m);
            self.last_path_sample_s = t;
            if self.tip_history_m.len() >= MAX_PATH_POSES {
                // Keep the message size bounded on long runs: every other pose, half the rate.
                let kept: Vec<[f64; 3]> = self.tip_history_m.iter().copied().step_by(2).collect();
                self.tip_history_m = kept;
                self.path_sample_s *= 2.0;
            }
        }
        if t - self.last_path_s >= self.options.path_period_s {
            self.write_tip_path(t)?;
        }
        self.cycles += 1;
        if t - self.last_flush_s >= self.options.flush_period_s {
            self.flush()?;
            self.last_flush_s = t;
        }
        Ok(())
    }

    /// Cycles written so far.
    pub fn cycles(&self) -> u64 {
        self.cycles
    }

    /// Ends the log: a last tip path, the `outcome` metadata (`status`, `result` as JSON),
    /// then the MCAP summary.
    pub fn finish(mut self, status: RunStatus, result: &Value) -> Result<(), LogError> {
        self.finish_inner(status.as_str(), result)
    }

    fn finish_inner(&mut self, status: &str, result: &Value) -> Result<(), LogError> {
        if self.writer.is_none() {
            return Ok(());
        }
        let t = self.last_time_s;
        if self.cycles > 0 {
            self.write_tip_path(t)?;
        }
        let mut outcome = BTreeMap::new();
        outcome.insert("status".to_string(), status.to_string());
        outcome.insert("result".to_string(), result.to_string());
        let path = self.path.clone();
        let mcap_err = |source| LogError::Mcap {
            path: path.clone(),
            source,
        };
        let Some(mut writer) = self.writer.take() else {
            return Ok(());
        };
        writer
            .write_metadata(&mcap::records::Metadata {
                name: "outcome".to_string(),
                metadata: outcome,
            })
            .map_err(mcap_err)?;
        writer.finish().map_err(mcap_err)?;
        let mut inner = writer.into_inner();
        std::io::Write::flush(&mut inner).map_err(|source| LogError::Io {
            path: self.path.clone(),
            source,
        })?;
        Ok(())
    }

    fn write_tip_path(&mut self, t: f64) -> Result<(), LogError> {
        let msg = poses_in_frame(t, &self.tip_history_m);
        self.write_json(topics::TIP_PATH, t, &msg)?;
        self.last_path_s = t;
        Ok(())
    }

    fn flush(&mut self) -> Result<(), LogError> {
        if let Some(w) = self.writer.as_mut() {
            w.flush().map_err(|source| LogError::Mcap {
                path: self.path.clone(),
                source,
            })?;
        }
        Ok(())
    }

    fn write_json<T: Serialize>(
        &mut self,
        topic: &str,
        time_s: f64,
        msg: &T,
    ) -> Result<(), LogError> {
        let data = serde_json::to_vec(msg).map_err(|source| LogError::Json {
            path: self.path.clone(),
            topic: topic.to_string(),
            source,
        })?;
        let (Some(writer), Some(&channel_id)) = (self.writer.as_mut(), self.channels.get(topic))
        else {
            return Ok(());
        };
        let time_ns = time_to_ns(time_s);
        self.sequence = self.sequence.wrapping_add(1);
        writer
            .write_to_known_channel(
                &mcap::records::MessageHeader {
                    channel_id,
                    sequence: self.sequence,
                    log_time: time_ns,
                    publish_time: time_ns,
                },
                &data,
            )
            .map_err(|source| LogError::Mcap {
                path: self.path.clone(),
                source,
            })
    }
}

impl Drop for RunLog {
    /// A log dropped without [`RunLog::finish`] (an error or a panic mid-run) still gets its
    /// summary, with `outcome.status = aborted`.
    fn drop(&mut self) {
        let _ = self.finish_inner("aborted", &Value::Null);
    }
}

fn time_to_ns(time_s: f64) -> u64 {
    if time_s.is_finite() && time_s > 0.0 {
        (time_s * 1e9).round() as u64
    } else {
        0
    }
}

fn stamp(time_s: f64) -> Value {
    let ns = time_to_ns(time_s);
    json!({"sec": ns / 1_000_000_000, "nsec": ns % 1_000_000_000})
}

fn dist3(a: [f64; 3], b: [f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

fn point(p: [f64; 3]) -> Value {
    json!({"x": p[0], "y": p[1], "z": p[2]})
}

fn identity_pose() -> Value {
    json!({"position": {"x": 0.0, "y": 0.0, "z": 0.0},
           "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}})
}

fn poses_in_frame(time_s: f64, points_m: &[[f64; 3]]) -> Value {
    let poses: Vec<Value> = points_m
        .iter()
        .map(|&p| json!({"position": point(p), "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}}))
        .collect();
    json!({"timestamp": stamp(time_s), "frame_id": BASE_FRAME, "poses": poses})
}

fn backbone_scene(time_s: f64, backbone_m: &[[f64; 3]]) -> Value {
    let points: Vec<Value> = backbone_m.iter().map(|&p| point(p)).collect();
    let tip = backbone_m.last().copied().unwrap_or([0.0; 3]);
    json!({
        "deletions": [],
        "entities": [{
            "timestamp": stamp(time_s),
            "frame_id": BASE_FRAME,
            "id": "backbone",
            "lifetime": {"sec": 0, "nsec": 0},
            "frame_locked": false,
            "metadata": [],
            "arrows": [], "cubes": [], "cylinders": [], "triangles": [], "texts": [], "models": [],
            "spheres": [{
                "pose": {"position": point(tip), "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}},
                "size": {"x": 0.004, "y": 0.004, "z": 0.004},
                "color": {"r": 0.9, "g": 0.2, "b": 0.1, "a": 1.0}
            }],
            "lines": [{
                "type": 0,
                "pose": identity_pose(),
                "thickness": 0.0016,
                "scale_invariant": false,
                "points": points,
                "color": {"r": 0.2, "g": 0.5, "b": 0.9, "a": 1.0},
                "colors": [],
                "indices": []
            }]
        }]
    })
}

// JSON Schemas of the channels. The Foxglove ones describe the fields this log writes, under
// Foxglove's schema names, which is what Foxglove keys its panels on.

fn number() -> Value {
    json!({"type": "number"})
}

fn vec3(description: &str) -> Value {
    json!({"type": "array", "items": number(), "minItems": 3, "maxItems": 3, "description": description})
}

fn object(title: &str, properties: Value, required: &[&str]) -> Value {
    json!({"title": title, "type": "object", "properties": properties, "required": required})
}

fn time_schema() -> Value {
    object(
        "time",
        json!({"sec": {"type": "integer", "minimum": 0}, "nsec": {"type": "integer", "minimum": 0}}),
        &["sec", "nsec"],
    )
}

fn xyz_schema() -> Value {
    object(
        "foxglove.Vector3",
        json!({"x": number(), "y": number(), "z": number()}),
        &["x", "y", "z"],
    )
}

fn quaternion_schema() -> Value {
    object(
        "foxglove.Quaternion",
        json!({"x": number(), "y": number(), "z": number(), "w": number()}),
        &["x", "y", "z", "w"],
    )
}

fn color_schema() -> Value {
    object(
        "foxglove.Color",
        json!({"r": number(), "g": number(), "b": number(), "a": number()}),
        &["r", "g", "b", "a"],
    )
}

fn pose_schema() -> Value {
    object(
        "foxglove.Pose",
        json!({"position": xyz_schema(), "orientation": quaternion_schema()}),
        &["position", "orientation"],
    )
}

fn schema_for(topic: &str) -> (&'static str, Value) {
    let time_s =
        json!({"type": "number", "description": "plant time since the start of the run, s"});
    match topic {
        topics::DESIRED_TENSIONS => (
            "smarod.Tensions",
            object(
                "smarod.Tensions",
                json!({"time_s": time_s, "tension_n": vec3("tensions of springs 1, 2, 3, N")}),
                &["time_s", "tension_n"],
            ),
        ),
        topics::MEASURED_TENSIONS => (
            "smarod.MeasuredTensions",
            object(
                "smarod.MeasuredTensions",
                json!({"time_s": time_s, "tension_n": vec3("load-cell tensions of springs 1, 2, 3, N"),
                       "status": {"type": "integer", "minimum": 0, "description": "status flag bits"}}),
                &["time_s", "tension_n", "status"],
            ),
        ),
        topics::DUTIES => (
            "smarod.Duties",
            object(
                "smarod.Duties",
                json!({"time_s": time_s, "duty": vec3("PWM duties of springs 1, 2, 3, in [0, 1]")}),
                &["time_s", "duty"],
            ),
        ),
        topics::REFERENCE_TIP | topics::ESTIMATED_TIP | topics::TRUE_TIP => (
            "smarod.Tip",
            object(
                "smarod.Tip",
                json!({"time_s": time_s, "position_m": vec3("tip position in the base frame, m"),
                       "error_m": {"type": "number", "description": "distance to the reference tip, m"},
                       "label": {"type": "string", "description": "letter of the drawing"},
                       "lead_in": {"type": "boolean", "description": "reference held at the first point, not counted in the metrics"}}),
                &["time_s", "position_m"],
            ),
        ),
        topics::LOAD => (
            "smarod.Load",
            object(
                "smarod.Load",
                json!({"time_s": time_s, "load_kg": {"type": "number", "description": "carried mass, kg"}}),
                &["time_s", "load_kg"],
            ),
        ),
        topics::BACKBONE => {
            let line = object(
                "foxglove.LinePrimitive",
                json!({"type": {"type": "integer", "description": "0 LINE_STRIP, 1 LINE_LOOP, 2 LINE_LIST"},
                       "pose": pose_schema(), "thickness": number(), "scale_invariant": {"type": "boolean"},
                       "points": {"type": "array", "items": xyz_schema()}, "color": color_schema(),
                       "colors": {"type": "array", "items": color_schema()},
                       "indices": {"type": "array", "items": {"type": "integer"}}}),
                &[
                    "type",
                    "pose",
                    "thickness",
                    "scale_invariant",
                    "points",
                    "color",
                    "colors",
                    "indices",
                ],
            );
            let sphere = object(
                "foxglove.SpherePrimitive",
                json!({"pose": pose_schema(), "size": xyz_schema(), "color": color_schema()}),
                &["pose", "size", "color"],
            );
            let entity = object(
                "foxglove.SceneEntity",
                json!({"timestamp": time_schema(), "frame_id": {"type": "string"}, "id": {"type": "string"},
                       "lifetime": time_schema(), "frame_locked": {"type": "boolean"},
                       "metadata": {"type": "array"}, "arrows": {"type": "array"}, "cubes": {"type": "array"},
                       "spheres": {"type": "array", "items": sphere}, "cylinders": {"type": "array"},
                       "lines": {"type": "array", "items": line}, "triangles": {"type": "array"},
                       "texts": {"type": "array"}, "models": {"type": "array"}}),
                &["timestamp", "frame_id", "id", "lines"],
            );
            (
                "foxglove.SceneUpdate",
                object(
                    "foxglove.SceneUpdate",
                    json!({"deletions": {"type": "array"}, "entities": {"type": "array", "items": entity}}),
                    &["deletions", "entities"],
                ),
            )
        }
        topics::TF => (
            "foxglove.FrameTransform",
            object(
                "foxglove.FrameTransform",
                json!({"timestamp": time_schema(), "parent_frame_id": {"type": "string"},
                       "child_frame_id": {"type": "string"}, "translation": xyz_schema(),
                       "rotation": quaternion_schema()}),
                &[
                    "timestamp",
                    "parent_frame_id",
                    "child_frame_id",
                    "translation",
                    "rotation",
                ],
            ),
        ),
        _ => (
            "foxglove.PosesInFrame",
            object(
                "foxglove.PosesInFrame",
                json!({"timestamp": time_schema(), "frame_id": {"type": "string"},
                       "poses": {"type": "array", "items": pose_schema()}}),
                &["timestamp", "frame_id", "poses"],
            ),
        ),
    }
}

/// A run log read back by [`read_log`].
#[derive(Debug, Clone, Default, PartialEq)]
pub struct LogData {
    /// True when the file ends with its summary and footer (finished, by `finish` or `Drop`);
    /// false for a file cut short (SIGKILL), of which every chunk up to the cut was read.
    pub complete: bool,
    /// Metadata records by name (`run`, `outcome`).
    pub metadata: BTreeMap<String, BTreeMap<String, String>>,
    /// Messages per topic (every topic, including the Foxglove ones).
    pub counts: BTreeMap<String, usize>,
    /// `/tensions/desired`.
    pub desired: Vec<TensionsMsg>,
    /// `/tensions/measured`.
    pub measured: Vec<MeasuredMsg>,
    /// `/duties`.
    pub duties: Vec<DutiesMsg>,
    /// `/tip/reference`.
    pub reference: Vec<TipMsg>,
    /// `/tip/estimated`.
    pub estimated: Vec<TipMsg>,
    /// `/tip/true`.
    pub true_tip: Vec<TipMsg>,
    /// `/load/estimate`.
    pub load: Vec<LoadMsg>,
    /// Number of backbone points of the last `/robot/backbone` scene.
    pub last_backbone_points: usize,
}

impl LogData {
    /// Messages on `topic`.
    pub fn count(&self, topic: &str) -> usize {
        self.counts.get(topic).copied().unwrap_or(0)
    }
}

/// Reads a run log: every message of every complete chunk, and the metadata. A file cut short
/// (SIGKILL) is read up to its last complete chunk and reported with `complete = false`.
pub fn read_log(path: &Path) -> Result<LogData, LogError> {
    let bytes = std::fs::read(path).map_err(|source| LogError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    read_log_bytes(path, &bytes)
}

/// [`read_log`] on bytes already in memory (`path` only names them in errors).
pub fn read_log_bytes(path: &Path, bytes: &[u8]) -> Result<LogData, LogError> {
    if bytes.len() < mcap::MAGIC.len() || &bytes[..mcap::MAGIC.len()] != mcap::MAGIC {
        return Err(LogError::NotALog {
            path: path.to_path_buf(),
            reason: "no MCAP magic at the start".to_string(),
        });
    }
    let mut data = LogData {
        complete: mcap::read::footer(bytes).is_ok() && bytes.ends_with(mcap::MAGIC),
        ..LogData::default()
    };
    let options = enumset::EnumSet::only(mcap::read::Options::IgnoreEndMagic);
    // Metadata records sit between chunks; a cut file ends the scan with an error.
    if let Ok(reader) = mcap::read::LinearReader::new_with_options(bytes, options) {
        for record in reader {
            match record {
                Ok(mcap::records::Record::Metadata(m)) => {
                    data.metadata.insert(m.name, m.metadata);
                }
                Ok(_) => {}
                Err(_) => break,
            }
        }
    }
    let stream =
        mcap::MessageStream::new_with_options(bytes, options).map_err(|source| LogError::Mcap {
            path: path.to_path_buf(),
            source,
        })?;
    for message in stream {
        let Ok(message) = message else {
            break; // a chunk cut short: everything before it has been read
        };
        let topic = message.channel.topic.clone();
        *data.counts.entry(topic.clone()).or_insert(0) += 1;
        let json_err = |source| LogError::Json {
            path: path.to_path_buf(),
            topic: topic.clone(),
            source,
        };
        let raw: &[u8] = &message.data;
        match topic.as_str() {
            topics::DESIRED_TENSIONS => data
                .desired
                .push(serde_json::from_slice(raw).map_err(json_err)?),
            topics::MEASURED_TENSIONS => data
                .measured
                .push(serde_json::from_slice(raw).map_err(json_err)?),
            topics::DUTIES => data
                .duties
                .push(serde_json::from_slice(raw).map_err(json_err)?),
            topics::REFERENCE_TIP => data
                .reference
                .push(serde_json::from_slice(raw).map_err(json_err)?),
            topics::ESTIMATED_TIP => data
                .estimated
                .push(serde_json::from_slice(raw).map_err(json_err)?),
            topics::TRUE_TIP => data
                .true_tip
                .push(serde_json::from_slice(raw).map_err(json_err)?),
            topics::LOAD => data
                .load
                .push(serde_json::from_slice(raw).map_err(json_err)?),
            topics::BACKBONE => {
                let v: Value = serde_json::from_slice(raw).map_err(json_err)?;
                data.last_backbone_points = v["entities"][0]["lines"][0]["points"]
                    .as_array()
                    .map_or(0, Vec::len);
            }
            _ => {}
        }
    }
    Ok(data)
}
