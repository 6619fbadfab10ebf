//! Live view: a run served to Foxglove over its WebSocket protocol by the Foxglove SDK's
//! server, on localhost. The SDK (0.25) speaks the subprotocol `foxglove.sdk.v1`; a client that
//! asks for the protocol's first name, `foxglove.websocket.v1` (older Foxglove releases,
//! Lichtblick, the ws-protocol specification), is answered under that name by a small front door
//! ([`subprotocol`]) on the public port. Open Foxglove on `ws://localhost:8765` and the backbone
//! bends while the robot runs.
//!
//! Channels (JSON, `jsonschema`), with the run log's topic names and schemas
//! (`smarod_controller::log::schema`), so a panel laid out on a log shows a live run too:
//!
//! | topic | schema |
//! |---|---|
//! | `/robot/backbone` | `foxglove.SceneUpdate` (a line strip in frame `base`) |
//! | `/tip/estimated`, `/tip/true`, `/tip/reference` | `smarod.Tip` |
//! | `/tip/sigma` | `smarod.TipSigma` (1σ of the estimated tip, m) |
//! | `/tensions/desired` | `smarod.Tensions` |
//! | `/tensions/measured` | `smarod.MeasuredTensions` (with the firmware's status bits) |
//! | `/duties` | `smarod.Duties` |
//!
//! Publishing is cheap when nobody is connected (the SDK drops messages without a subscriber).

use foxglove::{ChannelBuilder, Context, PartialMetadata, RawChannel, Schema, WebSocketServer};
use serde_json::{Value, json};
use std::sync::Arc;

pub mod subprotocol;

/// Topic names: the run log's.
pub use smarod_controller::log::topics;

/// The topics the live view serves, in the order it advertises them.
pub const SERVED: [&str; 8] = [
    topics::BACKBONE,
    topics::ESTIMATED_TIP,
    topics::TRUE_TIP,
    topics::REFERENCE_TIP,
    topics::TIP_SIGMA,
    topics::MEASURED_TENSIONS,
    topics::DESIRED_TENSIONS,
    topics::DUTIES,
];

/// Why the server did not start or a channel could not be made.
#[derive(Debug, thiserror::Error)]
pub enum LiveError {
    /// The Foxglove SDK refused (e.g. the port is taken).
    #[error("live view on port {port}: {message}")]
    Server {
        /// The port asked for.
        port: u16,
        /// The SDK's message.
        message: String,
    },
}

/// What one cycle shows.
#[derive(Debug, Clone, Copy)]
pub struct Frame<'a> {
    /// Run time, s.
    pub time_s: f64,
    /// Backbone, base to tip, m.
    pub backbone_m: &'a [[f64; 3]],
    /// Estimated tip, m.
    pub estimated_tip_m: [f64; 3],
    /// 1σ of the estimated tip, m, when known.
    pub sigma_m: Option<f64>,
    /// The scale a tracker's check put on σ, when known (1: unchecked).
    pub bound_scale: Option<f64>,
    /// True tip, m, when tracked.
    pub true_tip_m: Option<[f64; 3]>,
    /// Reference tip, m, when there is one.
    pub reference_tip_m: Option<[f64; 3]>,
    /// Measured tensions, N.
    pub measured_n: [f64; 3],
    /// The firmware's status bits with the measurement.
    pub status: u16,
    /// Desired tensions, N, when there is control.
    pub desired_n: Option<[f64; 3]>,
    /// Duties, [0, 1].
    pub duties: [f64; 3],
}

/// The running server and its channels.
pub struct LiveServer {
    /// Declared first so that it stops before the SDK's server.
    door: Option<subprotocol::FrontDoor>,
    handle: Option<foxglove::WebSocketServerHandle>,
    port: u16,
    channels: Vec<(&'static str, Arc<RawChannel>)>,
    /// The server holds its context weakly: it lives as long as this.
    _context: Arc<Context>,
}

impl std::fmt::Debug for LiveServer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LiveServer")
            .field("port", &self.port)
            .finish()
    }
}

impl LiveServer {
    /// Starts a server on `127.0.0.1:port` (0: any free port) with every channel advertised.
    pub fn start(port: u16) -> Result<Self, LiveError> {
        let err = |e: foxglove::FoxgloveError| LiveError::Server {
            port,
            message: e.to_string(),
        };
        let ctx = Context::new();
        let mut channels = Vec::new();
        for topic in SERVED {
            let (schema_name, schema) = smarod_controller::log::schema(topic);
            let channel = ChannelBuilder::new(topic)
                .context(&ctx)
                .message_encoding("json")
                .schema(Schema::new(
                    schema_name,
                    "jsonschema",
                    schema.to_string().into_bytes(),
                ))
                .build_raw()
                .map_err(err)?;
            channels.push((topic, channel));
        }
        // The SDK's server on an internal port; the public one is the front door's.
        let handle = WebSocketServer::new()
            .name("smarod")
            .bind("127.0.0.1", 0)
            .context(&ctx)
            .start_blocking()
            .map_err(err)?;
        let door = match subprotocol::FrontDoor::start(port, handle.port()) {
            Ok(d) => d,
            Err(e) => {
                let _ = handle.stop();
                return Err(LiveError::Server {
                    port,
                    message: e.to_string(),
                });
            }
        };
        let port = door.port();
        Ok(Self {
            door: Some(door),
            handle: Some(handle),
            port,
            channels,
            _context: ctx,
        })
    }

    /// The port it listens on.
    pub fn port(&self) -> u16 {
        self.port
    }

    /// Number of connected clients.
    pub fn clients(&self) -> usize {
        self.handle.as_ref().map_or(0, |h| h.client_count())
    }

    fn send(&self, topic: &str, time_s: f64, msg: &Value) {
        if let Some((_, ch)) = self.channels.iter().find(|(t, _)| *t == topic)
            && ch.has_sinks()
        {
            let _ = time_s;
            ch.log_with_meta(msg.to_string().as_bytes(), PartialMetadata::default());
        }
    }

    /// Publishes one cycle.
    pub fn publish(&self, f: &Frame<'_>) {
        let t = f.time_s;
        let stamp = stamp(t);
        let points: Vec<Value> = f
            .backbone_m
            .iter()
            .map(|p| json!({"x": p[0], "y": p[1], "z": p[2]}))
            .collect();
        let scene = json!({
            "deletions": [],
            "entities": [{
                "timestamp": stamp,
                "frame_id": "base",
                "id": "backbone",
                "lifetime": {"sec": 0, "nsec": 0},
                "frame_locked": true,
                "metadata": [],
                "arrows": [], "cubes": [], "spheres": [], "cylinders": [],
                "lines": [{
                    "type": 0,
                    "pose": {"position": {"x": 0.0, "y": 0.0, "z": 0.0},
                             "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}},
                    "thickness": 4.0,
                    "scale_invariant": true,
                    "points": points,
                    "color": {"r": 0.2, "g": 0.45, "b": 0.9, "a": 1.0},
                    "colors": [],
                    "indices": []
                }],
                "triangles": [], "texts": [], "models": []
            }]
        });
        self.send(topics::BACKBONE, t, &scene);
        let tip = |p: [f64; 3]| json!({"time_s": t, "position_m": p});
        self.send(topics::ESTIMATED_TIP, t, &tip(f.estimated_tip_m));
        if let Some(p) = f.true_tip_m {
            self.send(topics::TRUE_TIP, t, &tip(p));
        }
        if let Some(p) = f.reference_tip_m {
            self.send(topics::REFERENCE_TIP, t, &tip(p));
        }
        if let Some(s) = f.sigma_m {
            self.send(
                topics::TIP_SIGMA,
                t,
                &json!({"time_s": t, "sigma_m": s, "bound_scale": f.bound_scale.unwrap_or(1.0)}),
            );
        }
        self.send(
            topics::MEASURED_TENSIONS,
            t,
            &json!({"time_s": t, "tension_n": f.measured_n, "status": f.status}),
        );
        if let Some(d) = f.desired_n {
            self.send(
                topics::DESIRED_TENSIONS,
                t,
                &json!({"time_s": t, "tension_n": d}),
            );
        }
        self.send(topics::DUTIES, t, &json!({"time_s": t, "duty": f.duties}));
    }
}

impl Drop for LiveServer {
    fn drop(&mut self) {
        drop(self.door.take());
        if let Some(h) = self.handle.take() {
            let _ = h.stop();
        }
    }
}

fn stamp(t: f64) -> Value {
    let t = t.max(0.0);
    let sec = t.floor();
    json!({"sec": sec as u64, "nsec": ((t - sec) * 1e9) as u32})
}
