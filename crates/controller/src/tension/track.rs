//! The paper's tension-tracking experiment (Figure 7) as a reusable runner: one spring tracks
//! `offset + amplitude·sin(2πft)` through any [`Hardware`], the others stay unheated.
//!
//! Scoring: the metrics cover steady tracking, as the paper's Figure 7 shows it. The run
//! starts `settle_s` before the scored window (`t = −settle_s`) with the springs cold; during
//! this warm-up the reference is already the sine (`1.5 + sin(2πft)` at negative `t`, or
//! held at the starting value with [`Warmup::Hold`]), so the spring arrives at `t = 0` on the
//! same branch of its hysteresis as the reference. The warm-up is not scored; the window
//! `[0, duration_s]` is scored in full. `settle_s = 0` scores from a cold spring.

use smarod_hal::Hardware;

use super::drive::{DriveError, FanLoop, TensionLoop, TensionLoopError, drive_cycle_fanned};
use super::{Clamp, DutyCommand, TensionController, TensionError};

/// The spring's controller as a [`TensionLoop`] that keeps its last [`DutyCommand`], so the
/// run can score the clamps.
struct Recorder<'a> {
    controller: &'a mut dyn TensionController,
    last: Option<DutyCommand>,
}

impl TensionLoop for Recorder<'_> {
    fn update(
        &mut self,
        desired_n: f64,
        measured_n: f64,
        dt_s: f64,
    ) -> Result<f64, TensionLoopError> {
        let cmd = self.controller.update(desired_n, measured_n, dt_s)?;
        self.last = Some(cmd);
        Ok(cmd.duty)
    }
}

/// What the reference does before the scored window.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Warmup {
    /// The sine already runs (default): steady tracking from `t = 0`.
    Sine,
    /// The reference is held at its starting value (`offset_n`) until `t = 0`.
    Hold,
}

/// What to track.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TensionTrackConfig {
    /// Spring, 1-based.
    pub spring: usize,
    /// Frequency of the sine, Hz.
    pub freq_hz: f64,
    /// Length of the scored window, s.
    pub duration_s: f64,
    /// Mean tension, N.
    pub offset_n: f64,
    /// Amplitude, N.
    pub amplitude_n: f64,
    /// Control rate, Hz.
    pub rate_hz: f64,
    /// Warm-up before the scored window, s.
    pub settle_s: f64,
    /// Reference during the warm-up.
    pub warmup: Warmup,
    /// The fan, when the robot has one and the run uses it ([`FanLoop`]); `None`: heating and
    /// still air only.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub fan: Option<FanLoop>,
}

impl Default for TensionTrackConfig {
    fn default() -> Self {
        Self {
            spring: 1,
            freq_hz: 1.0 / 27.6,
            duration_s: 200.0,
            offset_n: 1.5,
            amplitude_n: 1.0,
            rate_hz: 50.0,
            settle_s: 30.0,
            warmup: Warmup::Sine,
            fan: None,
        }
    }
}

/// One control cycle.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct TensionTrackSample {
    /// Time from the start of the scored window, s (negative while settling).
    pub time_s: f64,
    /// Desired tension, N.
    pub desired_n: f64,
    /// Load-cell tension, N.
    pub measured_n: f64,
    /// Applied duty.
    pub duty: f64,
    /// Which duty limit the controller hit.
    pub clamp: Clamp,
    /// The fan's duty (0 without one).
    pub fan_duty: f64,
}

/// The outcome of a run.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct TensionTrackResult {
    /// Controller name.
    pub controller: String,
    /// What was tracked.
    pub config: TensionTrackConfig,
    /// Largest |measured − desired| in the scored window, N.
    pub max_error_n: f64,
    /// Mean |measured − desired|, N.
    pub mean_error_n: f64,
    /// Root-mean-square error, N.
    pub rms_error_n: f64,
    /// Share of scored cycles with the duty clamped at 0.
    pub clamped_low_fraction: f64,
    /// Share of scored cycles with the duty clamped at `duty_max`.
    pub clamped_high_fraction: f64,
    /// The fan's mean duty over the scored window (0 without one).
    pub mean_fan_duty: f64,
    /// Every cycle, settling included.
    pub samples: Vec<TensionTrackSample>,
}

/// Why a run stopped.
#[derive(Debug, thiserror::Error)]
pub enum TensionTrackError<E: std::error::Error + 'static> {
    /// The hardware failed.
    #[error("hardware: {0}")]
    Hardware(#[source] E),
    /// The controller refused an input.
    #[error("controller: {0}")]
    Controller(#[from] TensionError),
    /// The drive cycle failed in a way that is neither (not expected: a sign of a bug).
    #[error("drive: {0}")]
    Other(TensionLoopError),
    /// The experiment's parameters are out of range.
    #[error("{name} = {value} is out of range: {limit}")]
    BadConfig {
        /// The parameter.
        name: &'static str,
        /// Its value.
        value: f64,
        /// The allowed range.
        limit: &'static str,
    },
}

impl TensionTrackConfig {
    /// The reference at time `t_s` of the scored window (negative during the warm-up).
    pub fn reference_n(&self, t_s: f64) -> f64 {
        let t = match self.warmup {
            Warmup::Sine => t_s,
            Warmup::Hold => t_s.max(0.0),
        };
        self.offset_n + self.amplitude_n * (core::f64::consts::TAU * self.freq_hz * t).sin()
    }

    /// Checks every parameter against its range (the run does this first; a caller that does
    /// work before the run can check earlier).
    pub fn validate<E: std::error::Error>(&self) -> Result<(), TensionTrackError<E>> {
        let checks: [(&'static str, f64, bool, &'static str); 7] = [
            (
                "spring",
                self.spring as f64,
                (1..=3).contains(&self.spring),
                "1, 2 or 3",
            ),
            (
                "freq_hz",
                self.freq_hz,
                self.freq_hz >= 0.0 && self.freq_hz <= 5.0,
                "[0, 5] Hz",
            ),
            (
                "duration_s",
                self.duration_s,
                self.duration_s > 0.0 && self.duration_s <= 100_000.0,
                "(0, 100000] s",
            ),
            (
                "offset_n",
                self.offset_n,
                (0.0..=7.0).contains(&self.offset_n),
                "[0, 7] N",
            ),
            (
                "amplitude_n",
                self.amplitude_n,
                self.amplitude_n >= 0.0
                    && self.offset_n - self.amplitude_n >= 0.0
                    && self.offset_n + self.amplitude_n <= 7.0,
                "offset ± amplitude within [0, 7] N",
            ),
            (
                "rate_hz",
                self.rate_hz,
                self.rate_hz >= 1.0 && self.rate_hz <= 1000.0,
                "[1, 1000] Hz",
            ),
            (
                "settle_s",
                self.settle_s,
                (0.0..=3600.0).contains(&self.settle_s),
                "[0, 3600] s",
            ),
        ];
        for (name, value, ok, limit) in checks {
            if !(value.is_finite() && ok) {
                return Err(TensionTrackError::BadConfig { name, value, limit });
            }
        }
        Ok(())
    }
}

/// Runs the experiment on `hw` with `controller` and scores it; switches the outputs off at
/// the end (also after an error, as far as the hardware still answers).
pub fn run_tension_track<H: Hardware>(
    hw: &mut H,
    controller: &mut dyn TensionController,
    config: &TensionTrackConfig,
) -> Result<TensionTrackResult, TensionTrackError<H::Error>> {
    config.validate()?;
    let result = run_inner(hw, controller, config);
    let off = hw.outputs_off();
    let result = result?;
    off.map_err(TensionTrackError::Hardware)?;
    Ok(result)
}

fn run_inner<H: Hardware>(
    hw: &mut H,
    controller: &mut dyn TensionController,
    config: &TensionTrackConfig,
) -> Result<TensionTrackResult, TensionTrackError<H::Error>> {
    let i = config.spring - 1;
    let dt = 1.0 / config.rate_hz;
    let n_settle = (config.settle_s * config.rate_hz).round() as i64;
    let n_track = (config.duration_s * config.rate_hz).round() as i64;
    let t0 = hw.now_s();
    let mut samples = Vec::with_capacity((n_settle + n_track + 1) as usize);
    for k in 0..=(n_settle + n_track) {
        let t_hw = t0 + k as f64 * dt;
        hw.wait_until(t_hw).map_err(TensionTrackError::Hardware)?;
        let m = hw.read().map_err(TensionTrackError::Hardware)?;
        let t = (k - n_settle) as f64 * dt;
        let desired = config.reference_n(t);
        let measured = m.tensions_n[i];
        let mut desired_n = [0.0; 3];
        desired_n[i] = desired;
        let mut recorder = Recorder {
            controller: &mut *controller,
            last: None,
        };
        let mut springs: [Option<&mut Recorder<'_>>; 3] = [None, None, None];
        springs[i] = Some(&mut recorder);
        let driven = drive_cycle_fanned(
            hw,
            springs,
            desired_n,
            m.tensions_n,
            dt,
            config.fan.as_ref(),
        )
        .map_err(|e| match e {
            DriveError::Hardware(e) => TensionTrackError::Hardware(e),
            DriveError::Controller { source, .. } => match source.downcast::<TensionError>() {
                Ok(e) => TensionTrackError::Controller(*e),
                Err(other) => TensionTrackError::Other(other),
            },
        })?;
        let Some(cmd) = recorder.last else {
            return Err(TensionTrackError::Other(
                "the drive cycle did not call the spring's controller".into(),
            ));
        };
        samples.push(TensionTrackSample {
            time_s: t,
            desired_n: desired,
            measured_n: measured,
            duty: cmd.duty,
            clamp: cmd.clamp,
            fan_duty: driven.1.unwrap_or(0.0),
        });
    }
    let scored: Vec<&TensionTrackSample> = samples.iter().filter(|s| s.time_s >= 0.0).collect();
    let n = scored.len().max(1) as f64;
    let errors = scored.iter().map(|s| (s.measured_n - s.desired_n).abs());
    let max_error_n = errors.clone().fold(0.0, f64::max);
    let mean_error_n = errors.clone().sum::<f64>() / n;
    let rms_error_n = (errors.map(|e| e * e).sum::<f64>() / n).sqrt();
    let low = scored.iter().filter(|s| s.clamp == Clamp::Low).count() as f64 / n;
    let high = scored.iter().filter(|s| s.clamp == Clamp::High).count() as f64 / n;
    Ok(TensionTrackResult {
        controller: controller.name().to_string(),
        config: config.clone(),
        max_error_n,
        mean_error_n,
        rms_error_n,
        clamped_low_fraction: low,
        clamped_high_fraction: high,
        mean_fan_duty: scored.iter().map(|s| s.fan_duty).sum::<f64>() / n,
        samples,
    })
}
