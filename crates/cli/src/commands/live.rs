//! `--live`, `--live-port`, `--speed`: the run served to Foxglove while it goes
//! (`smarod_live`), shared by `sense` and `track`.

use crate::error::{CliError, CliResult};
use smarod_controller::log::CycleRecord;

/// The live-view options.
#[derive(Debug, Clone, clap::Args)]
pub struct LiveArgs {
    /// Serve the run to Foxglove over WebSocket on localhost (open ws://localhost:PORT); on
    /// the simulator the run is paced to the wall clock.
    #[arg(long)]
    pub live: bool,
    /// Port of the live view.
    #[arg(long, default_value_t = 8765)]
    pub live_port: u16,
    /// With --live on the simulator: run at this many times real time.
    #[arg(long, default_value_t = 1.0, allow_hyphen_values = true)]
    pub speed: f64,
}

/// A running live view.
#[derive(Debug)]
pub struct Live {
    #[cfg(feature = "live")]
    server: smarod_live::LiveServer,
}

/// Starts the live view if `--live` was given.
pub fn start(args: &LiveArgs, announce: bool) -> CliResult<Option<Live>> {
    if !args.live {
        return Ok(None);
    }
    if !(args.speed.is_finite() && args.speed > 0.0) {
        return Err(CliError::BadInput(format!(
            "--speed {} is out of range: must be > 0",
            args.speed
        )));
    }
    serve(args.live_port, announce).map(Some)
}

#[cfg(feature = "live")]
fn serve(port: u16, announce: bool) -> CliResult<Live> {
    let server =
        smarod_live::LiveServer::start(port).map_err(|e| CliError::Runtime(e.to_string()))?;
    if announce {
        eprintln!(
            "live view: open Foxglove on ws://localhost:{}",
            server.port()
        );
    }
    Ok(Live { server })
}

#[cfg(not(feature = "live"))]
fn serve(_port: u16, _announce: bool) -> CliResult<Live> {
    Err(CliError::BadInput(
        "--live: this smarod was built without the live view (cargo feature `live`); \
         rebuild it with the default features"
            .into(),
    ))
}

impl Live {
    /// Publishes one cycle's record (with the estimate's 1σ when it has one).
    #[cfg(feature = "live")]
    pub fn publish(&mut self, r: &CycleRecord<'_>) {
        self.server.publish(&smarod_live::Frame {
            time_s: r.time_s,
            backbone_m: r.backbone_m,
            estimated_tip_m: r.estimated_tip_m,
            sigma_m: r.sigma.map(|s| s.sigma_m),
            bound_scale: r.sigma.map(|s| s.bound_scale),
            true_tip_m: r.true_tip_m,
            reference_tip_m: Some(r.reference_tip_m),
            measured_n: r.measured_n,
            status: r.status.0,
            desired_n: Some(r.desired_n),
            duties: r.duties,
        });
    }
}

impl Live {
    /// Without the live view there is no `Live` to publish to ([`start`] refuses `--live`).
    #[cfg(not(feature = "live"))]
    pub fn publish(&mut self, _r: &CycleRecord<'_>) {}
}

/// Sleeps until run time `t_s` is due on the wall clock at `speed` times real time.
pub fn pace(wall0: std::time::Instant, t_s: f64, speed: f64) {
    let due = std::time::Duration::from_secs_f64((t_s / speed).max(0.0));
    let elapsed = wall0.elapsed();
    if due > elapsed {
        std::thread::sleep(due - elapsed);
    }
}
