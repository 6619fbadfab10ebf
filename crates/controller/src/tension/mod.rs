//! Per-spring tension controllers: the paper's RBF network with a sliding-mode term
//! ([`RbfSmc`]) and a PID baseline with anti-windup ([`Pid`]), behind one trait, plus a
//! reusable runner for the paper's sinusoidal tension-tracking experiment ([`track`]).
//!
//! Both controllers turn (desired tension, measured tension) into a PWM duty in
//! `[0, duty_max]`; a request outside that range is clamped and the clamp is reported in the
//! [`DutyCommand`], never hidden.
//!
//! ```
//! use smarod_controller::tension::{RbfSmc, RbfSmcConfig, TensionController};
//!
//! let mut c = RbfSmc::new(RbfSmcConfig::default())?;
//! let cmd = c.update(1.5, 0.4, 0.02)?; // too little tension: heat
//! assert!(cmd.duty > 0.0 && cmd.duty <= 1.0);
//! # Ok::<(), smarod_controller::tension::TensionError>(())
//! ```

pub mod drive;
pub mod pid;
pub mod rbf_smc;
pub mod shakedown;
pub mod track;

pub use drive::{
    DriveError, FanLoop, FnController, NO_HEAT_DUTY, TensionLoop, TensionLoopError, clamp_duty,
    drive_all, drive_cycle, drive_cycle_fanned,
};
pub use pid::{Pid, PidConfig};
pub use rbf_smc::{FeedForward, RbfSmc, RbfSmcConfig};
pub use shakedown::{
    AtRest, FLOOR_TOLERANCE_SIGMAS, FanCooling, Shakedown, ShakedownConfig, ShakedownError,
    SpringShakedown, raised_floor_n, run_shakedown,
};
pub use track::{
    TensionTrackConfig, TensionTrackError, TensionTrackResult, TensionTrackSample, Warmup,
    run_tension_track,
};

/// Which limit a duty request hit.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Clamp {
    /// The request was inside `[0, duty_max]`.
    None,
    /// The request was below 0 (the controller wanted to cool faster than the air can).
    Low,
    /// The request was above `duty_max`.
    High,
}

/// A controller's output for one cycle.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct DutyCommand {
    /// The duty to apply, in `[0, duty_max]`.
    pub duty: f64,
    /// What the control law asked for before the clamp.
    pub requested: f64,
    /// Which limit, if any, was hit.
    pub clamp: Clamp,
}

impl DutyCommand {
    /// Clamps `requested` to `[0, duty_max]` and records which side was hit.
    pub fn clamped(requested: f64, duty_max: f64) -> Self {
        if requested < 0.0 {
            Self {
                duty: 0.0,
                requested,
                clamp: Clamp::Low,
            }
        } else if requested > duty_max {
            Self {
                duty: duty_max,
                requested,
                clamp: Clamp::High,
            }
        } else {
            Self {
                duty: requested,
                requested,
                clamp: Clamp::None,
            }
        }
    }
}

/// Errors of the tension controllers.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum TensionError {
    /// A parameter is outside its allowed range.
    #[error("{name} = {value} is out of range: {limit}")]
    BadParameter {
        /// The parameter.
        name: &'static str,
        /// Its value.
        value: f64,
        /// The allowed range.
        limit: &'static str,
    },
    /// An input of `update` is not finite (a NaN tension from the line, a zero time step).
    #[error("{name} = {value} is not a usable input: {limit}")]
    BadInput {
        /// The input.
        name: &'static str,
        /// Its value.
        value: f64,
        /// What it must be.
        limit: &'static str,
    },
}

pub(crate) fn check_inputs(desired_n: f64, measured_n: f64, dt_s: f64) -> Result<(), TensionError> {
    for (name, value) in [("desired_n", desired_n), ("measured_n", measured_n)] {
        if !value.is_finite() {
            return Err(TensionError::BadInput {
                name,
                value,
                limit: "a finite tension in N",
            });
        }
    }
    if !(dt_s.is_finite() && dt_s > 0.0 && dt_s <= 1.0) {
        return Err(TensionError::BadInput {
            name: "dt_s",
            value: dt_s,
            limit: "a time step in (0, 1] s",
        });
    }
    Ok(())
}

pub(crate) fn check_param(
    name: &'static str,
    value: f64,
    ok: bool,
    limit: &'static str,
) -> Result<(), TensionError> {
    if value.is_finite() && ok {
        Ok(())
    } else {
        Err(TensionError::BadParameter { name, value, limit })
    }
}

/// A per-spring tension controller.
pub trait TensionController: core::fmt::Debug + Send {
    /// One control cycle: the desired and measured tension (N) and the time since the last
    /// cycle (s) give the duty for the next cycle.
    fn update(
        &mut self,
        desired_n: f64,
        measured_n: f64,
        dt_s: f64,
    ) -> Result<DutyCommand, TensionError>;

    /// Forgets all state (integrators, learned weights, filters).
    fn reset(&mut self);

    /// Makes the controller's adaptation (its integral action) `factor` times faster, for a
    /// spring measured to cool `factor` times faster than in still air (the shakedown's fan
    /// speed-up, [`SpringShakedown::fan_speedup`]). A factor that is not finite or below 1 is
    /// taken as 1. Default: a controller without such a gain does nothing.
    fn speed_up(&mut self, factor: f64) {
        let _ = factor;
    }

    /// A short name for tables and logs (`rbf-smc`, `pid`).
    fn name(&self) -> &'static str;
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clamp_is_reported_on_both_sides() {
        assert_eq!(DutyCommand::clamped(-0.2, 0.8).clamp, Clamp::Low);
        assert_eq!(DutyCommand::clamped(0.9, 0.8).duty, 0.8);
        assert_eq!(DutyCommand::clamped(0.9, 0.8).clamp, Clamp::High);
        assert_eq!(DutyCommand::clamped(0.5, 0.8).clamp, Clamp::None);
        assert_eq!(DutyCommand::clamped(0.9, 0.8).requested, 0.9);
    }
}
