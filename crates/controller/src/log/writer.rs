//! The run-log writer: [`RunLog`] and the Foxglove messages it builds.

use super::schemas::schema;
use super::{
    BASE_FRAME, CycleRecord, DutiesMsg, LoadMsg, LogError, LogOptions, MeasuredMsg, RunStatus,
    TensionsMsg, TipMsg, TipSigmaMsg, WORLD_FRAME, topics,
};
use serde::Serialize;
use serde_json::{Value, json};
use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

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
    last_flags: smarod_hal::StatusFlags,
    scene: Option<super::LogScene>,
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
        let writer = mcap::WriteOptions::new()
            .profile("")
            .compression(Some(mcap::Compression::Zstd))
            .compression_threads(0)
            .create(BufWriter::new(file))
            .map_err(mcap_err)?;
        let mut log = RunLog {
            path: path.to_path_buf(),
            writer: Some(writer),
            channels: BTreeMap::new(),
            sequence: 0,
            options,
            cycles: 0,
            last_flush_s: 0.0,
            last_path_s: 0.0,
            last_path_sample_s: f64::NEG_INFINITY,
            last_time_s: 0.0,
            tip_history_m: Vec::new(),
            path_sample_s: options.path_sample_s,
            last_flags: smarod_hal::StatusFlags::default(),
            scene: None,
        };
        for topic in topics::ALL {
            log.ensure_channel(topic)?;
        }
        let mut run = BTreeMap::new();
        run.insert("version".to_string(), env!("CARGO_PKG_VERSION").to_string());
        run.insert("config".to_string(), config.to_string());
        if let Some(writer) = log.writer.as_mut() {
            writer
                .write_metadata(&mcap::records::Metadata {
                    name: "run".to_string(),
                    metadata: run,
                })
                .map_err(mcap_err)?;
        }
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

    /// Writes a task's world once (`/scene/world`, at the latest time written) and, from now
    /// on with every backbone, the estimated body's clearance to its obstacles
    /// (`/body/clearance`).
    pub fn set_scene(&mut self, scene: super::LogScene) -> Result<(), LogError> {
        self.ensure_channel(topics::SCENE)?;
        if !scene.obstacles.is_empty() {
            self.ensure_channel(topics::CLEARANCE)?;
        }
        let t = self.last_time_s;
        let msg = scene.scene_update(&stamp(t));
        self.write_json(topics::SCENE, t, &msg)?;
        self.scene = Some(scene);
        Ok(())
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
                fan: c.fan_duty,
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
        if let Some(s) = c.sigma {
            self.ensure_channel(topics::TIP_SIGMA)?;
            self.write_json(
                topics::TIP_SIGMA,
                t,
                &TipSigmaMsg {
                    time_s: t,
                    sigma_m: s.sigma_m,
                    bound_scale: s.bound_scale,
                },
            )?;
        }
        self.write_json(
            topics::LOAD,
            t,
            &LoadMsg {
                time_s: t,
                load_kg: c.load_kg,
                sigma_kg: c.load_sigma_kg,
            },
        )?;
        if let Some(true_kg) = c.true_load_kg {
            self.ensure_channel(topics::TRUE_LOAD)?;
            self.write_json(
                topics::TRUE_LOAD,
                t,
                &LoadMsg {
                    time_s: t,
                    load_kg: true_kg,
                    sigma_kg: None,
                },
            )?;
        }
        if self.cycles % u64::from(self.options.scene_every.max(1)) == 0 {
            let scene = backbone_scene(t, c.backbone_m);
            self.write_json(topics::BACKBONE, t, &scene)?;
            if let Some(msg) = self
                .scene
                .as_ref()
                .and_then(|s| s.clearance(t, c.backbone_m))
            {
                self.write_json(topics::CLEARANCE, t, &msg)?;
            }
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

    /// Writes a stretch of reference out of reach to `/reference/unreachable` (its channel is
    /// created with the first), at the segment's last cycle.
    pub fn write_unreachable(
        &mut self,
        segment: &crate::reach::UnreachableSegment,
    ) -> Result<(), LogError> {
        self.ensure_channel(topics::UNREACHABLE)?;
        let msg = super::UnreachableMsg::from(segment);
        self.write_json(topics::UNREACHABLE, segment.end_s.max(0.0), &msg)
    }

    /// Writes a fault to `/faults` (its channel is created with the first one).
    pub fn write_fault(&mut self, fault: &crate::fault::Fault) -> Result<(), LogError> {
        self.ensure_channel(topics::FAULTS)?;
        let mut msg = serde_json::to_value(fault).map_err(|source| LogError::Json {
            path: self.path.clone(),
            topic: topics::FAULTS.to_string(),
            source,
        })?;
        msg["time_s"] = json!(fault.detected_at_s);
        let t = fault.detected_at_s.max(0.0);
        self.write_json(topics::FAULTS, t, &msg)?;
        self.flush()
    }

    /// Notes the flags of a reading: a heat-limit or watchdog trip the run goes on with is
    /// written to `/faults` when it first appears (one that ends the run comes through
    /// [`RunLog::write_fault`]).
    pub fn note_flags(
        &mut self,
        time_s: f64,
        flags: smarod_hal::StatusFlags,
    ) -> Result<(), LogError> {
        use crate::fault::{Fault, FaultKind};
        use smarod_hal::StatusFlags as F;
        let before = self.last_flags;
        self.last_flags = flags;
        let spring = flags
            .faulty_channels()
            .iter()
            .position(|&c| c)
            .map(|i| i + 1);
        for (bit, kind, detail) in [
            (
                F::HEAT_LIMIT,
                FaultKind::HeatLimit,
                "the firmware cut a spring that heated longer than its limit",
            ),
            (
                F::WATCHDOG_TRIPPED,
                FaultKind::WatchdogTrip,
                "the firmware's host-silence watchdog cut every output",
            ),
        ] {
            if flags.contains(bit) && !before.contains(bit) {
                self.write_fault(&Fault {
                    kind,
                    spring: if bit == F::HEAT_LIMIT { spring } else { None },
                    at_s: None,
                    detected_at_s: time_s,
                    outputs_off_at_s: None,
                    action: "reported; the run goes on".to_string(),
                    detail: detail.to_string(),
                    asked_at_s: None,
                    duty_raises_s: Vec::new(),
                })?;
            }
        }
        Ok(())
    }

    fn ensure_channel(&mut self, topic: &'static str) -> Result<(), LogError> {
        if self.channels.contains_key(topic) {
            return Ok(());
        }
        let Some(writer) = self.writer.as_mut() else {
            return Ok(());
        };
        let path = self.path.clone();
        let (schema_name, schema) = schema(topic);
        let data = serde_json::to_vec(&schema).map_err(|source| LogError::Json {
            path: path.clone(),
            topic: topic.to_string(),
            source,
        })?;
        let mcap_err = |source| LogError::Mcap {
            path: path.clone(),
            source,
        };
        let schema_id = writer
            .add_schema(schema_name, "jsonschema", &data)
            .map_err(mcap_err)?;
        let id = writer
            .add_channel(schema_id, topic, "json", &BTreeMap::new())
            .map_err(mcap_err)?;
        self.channels.insert(topic, id);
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
