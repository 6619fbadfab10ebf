//! One drive cycle, the same for every loop that heats springs (tracking, calibration,
//! tension tracking): each spring's controller turns (desired, measured) into a duty, the
//! duty is clamped into [0, 1] (a NaN becomes 0), and the three duties go to the hardware.

use smarod_hal::Hardware;

use super::TensionController;

/// The error a [`TensionLoop`] may return.
pub type TensionLoopError = Box<dyn std::error::Error + Send + Sync>;

/// What a drive cycle needs of a per-spring tension controller: from the desired and measured
/// load-cell tension to a PWM duty. [`drive_cycle`] clamps the returned duty into [0, 1] (a NaN
/// becomes 0).
///
/// Every [`TensionController`] (RBF-SMC, PID, `dyn TensionController`) is a `TensionLoop`
/// through a blanket impl (its clamped [`super::DutyCommand::duty`]); a closure fits through
/// [`FnController`].
pub trait TensionLoop {
    /// One control step of `dt_s` seconds; returns the duty.
    fn update(
        &mut self,
        desired_n: f64,
        measured_n: f64,
        dt_s: f64,
    ) -> Result<f64, TensionLoopError>;
}

impl<T: TensionController + ?Sized> TensionLoop for T {
    fn update(
        &mut self,
        desired_n: f64,
        measured_n: f64,
        dt_s: f64,
    ) -> Result<f64, TensionLoopError> {
        Ok(TensionController::update(self, desired_n, measured_n, dt_s)?.duty)
    }
}

/// A boxed controller is a controller (and so, through the blanket impl, a [`TensionLoop`]).
impl<T: TensionController + ?Sized> TensionController for Box<T> {
    fn update(
        &mut self,
        desired_n: f64,
        measured_n: f64,
        dt_s: f64,
    ) -> Result<super::DutyCommand, super::TensionError> {
        (**self).update(desired_n, measured_n, dt_s)
    }

    fn reset(&mut self) {
        (**self).reset();
    }

    fn speed_up(&mut self, factor: f64) {
        (**self).speed_up(factor);
    }

    fn name(&self) -> &'static str {
        (**self).name()
    }
}

/// A closure `FnMut(desired_n, measured_n, dt_s) -> duty` as a [`TensionLoop`].
#[derive(Debug, Clone)]
pub struct FnController<F>(pub F);

impl<F: FnMut(f64, f64, f64) -> f64> TensionLoop for FnController<F> {
    fn update(
        &mut self,
        desired_n: f64,
        measured_n: f64,
        dt_s: f64,
    ) -> Result<f64, TensionLoopError> {
        Ok((self.0)(desired_n, measured_n, dt_s))
    }
}

/// Why a drive cycle failed.
#[derive(Debug, thiserror::Error)]
pub enum DriveError<E: std::error::Error + 'static> {
    /// A spring's controller refused its inputs.
    #[error("tension controller of spring {spring}: {source}")]
    Controller {
        /// Spring 1, 2 or 3.
        spring: usize,
        /// The controller's error.
        source: TensionLoopError,
    },
    /// The hardware refused the duties.
    #[error("hardware: {0}")]
    Hardware(#[source] E),
}

/// Clamps a controller's duty into [0, 1]; a NaN becomes 0 (no heat).
pub fn clamp_duty(duty: f64) -> f64 {
    if duty.is_nan() {
        0.0
    } else {
        duty.clamp(0.0, 1.0)
    }
}

/// One drive cycle: for every spring with a controller, `update(desired, measured, dt)`,
/// clamped by [`clamp_duty`]; a spring without one (`None`) gets duty 0. Sends the three
/// duties with [`Hardware::set_duties`] and returns them.
pub fn drive_cycle<H: Hardware, C: TensionLoop + ?Sized>(
    hw: &mut H,
    controllers: [Option<&mut C>; 3],
    desired_n: [f64; 3],
    measured_n: [f64; 3],
    dt_s: f64,
) -> Result<[f64; 3], DriveError<H::Error>> {
    let mut duties = [0.0; 3];
    for (i, c) in controllers.into_iter().enumerate() {
        if let Some(c) = c {
            let d = c
                .update(desired_n[i], measured_n[i], dt_s)
                .map_err(|source| DriveError::Controller {
                    spring: i + 1,
                    source,
                })?;
            duties[i] = clamp_duty(d);
        }
    }
    hw.set_duties(duties).map_err(DriveError::Hardware)?;
    Ok(duties)
}

/// When a robot's fan runs ([`Hardware::set_fan`]): heating stays with each spring's PWM,
/// cooling gets the fan. A spring the loop drives whose heater is off (its controller asks for
/// no heat) and whose tension is still above its reference needs cooling the heater cannot
/// give; the fan runs at `(excess − dead_n)/band_n` of full (0..1) for the largest such excess.
/// A spring being heated is never the reason the fan runs, so the fan does not fight the PWM of
/// the spring it serves.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FanLoop {
    /// Excess of a tension over its reference below which the fan stays off, N.
    pub dead_n: f64,
    /// Further excess over which the fan goes from off to full, N.
    pub band_n: f64,
}

impl Default for FanLoop {
    /// Off within 0.04 N (seven times the default plant's 6 mN reading noise, inside the
    /// 0.02-0.06 N the tension loop swings by when it holds a point), full at 0.12 N. Chosen on
    /// the simulated plant with a fan (seed 0): one spring's 13.8 s sine 0.691 / 0.235 N, the
    /// heart 2.42 / 0.654 % of L; a fan that starts at 0.02 N and is full at 0.07 N stirs the
    /// heart's heated springs so often that it tracks worse than without a fan (2.80 / 1.08).
    fn default() -> Self {
        Self {
            dead_n: 0.04,
            band_n: 0.08,
        }
    }
}

/// A duty at or below this is "no heat" (the fan's cue, and the slow-down's for a spring that
/// cannot cool faster); at or above `1 −` this, full heat.
pub const NO_HEAT_DUTY: f64 = 0.005;

impl FanLoop {
    /// The fan's duty for this cycle: `driven[i]` when spring i has a controller.
    pub fn duty(
        &self,
        driven: [bool; 3],
        duties: [f64; 3],
        desired_n: [f64; 3],
        measured_n: [f64; 3],
    ) -> f64 {
        let excess = (0..3)
            .filter(|&i| driven[i] && duties[i] <= NO_HEAT_DUTY)
            .map(|i| measured_n[i] - desired_n[i])
            .fold(0.0, f64::max);
        let d = (excess - self.dead_n) / self.band_n;
        if d.is_nan() { 0.0 } else { d.clamp(0.0, 1.0) }
    }
}

/// What a drive cycle sent: the three duties and the fan's (`None`: no fan driven).
pub type Driven = ([f64; 3], Option<f64>);

/// [`drive_cycle`] and then, with `fan`, the fan's duty by [`FanLoop::duty`] sent with
/// [`Hardware::set_fan`] (only to a robot that has one); returns the duties and the fan's.
pub fn drive_cycle_fanned<H: Hardware, C: TensionLoop + ?Sized>(
    hw: &mut H,
    controllers: [Option<&mut C>; 3],
    desired_n: [f64; 3],
    measured_n: [f64; 3],
    dt_s: f64,
    fan: Option<&FanLoop>,
) -> Result<Driven, DriveError<H::Error>> {
    let driven = [0, 1, 2].map(|i| controllers[i].is_some());
    let duties = drive_cycle(hw, controllers, desired_n, measured_n, dt_s)?;
    let Some(fan) = fan.filter(|_| hw.has_fan()) else {
        return Ok((duties, None));
    };
    let f = fan.duty(driven, duties, desired_n, measured_n);
    hw.set_fan(f).map_err(DriveError::Hardware)?;
    Ok((duties, Some(f)))
}

/// [`drive_cycle`] with a controller on every spring.
pub fn drive_all<H: Hardware, C: TensionLoop>(
    hw: &mut H,
    controllers: &mut [C; 3],
    desired_n: [f64; 3],
    measured_n: [f64; 3],
    dt_s: f64,
) -> Result<[f64; 3], DriveError<H::Error>> {
    drive_cycle(
        hw,
        controllers.each_mut().map(Some),
        desired_n,
        measured_n,
        dt_s,
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tension::{Pid, PidConfig, RbfSmc, RbfSmcConfig};

    #[test]
    fn controllers_plug_in_with_their_clamped_duty() {
        let mut boxed: Box<dyn TensionController> =
            Box::new(Pid::new(PidConfig::default()).unwrap());
        let duty = TensionLoop::update(&mut boxed, 7.0, 0.0, 0.02).unwrap();
        assert_eq!(duty, 1.0);
        let mut rbf = RbfSmc::new(RbfSmcConfig::default()).unwrap();
        assert!(TensionLoop::update(&mut rbf, 1.0, 1.0, 0.02).is_ok());
        assert!(TensionLoop::update(&mut rbf, 1.0, f64::NAN, 0.02).is_err());
    }

    #[test]
    fn the_fan_serves_a_spring_that_cannot_cool_and_never_one_that_is_heated() {
        let fan = FanLoop::default();
        let driven = [true, true, false];
        // Spring 1 unheated and 0.08 N above its reference: half the fan.
        let f = fan.duty(driven, [0.0, 0.4, 0.0], [1.0, 1.0, 0.5], [1.08, 0.5, 0.5]);
        assert!((f - 0.5).abs() < 1e-12, "{f}");
        // The same excess on a heated spring, or on one without a controller: no fan.
        assert_eq!(
            fan.duty(driven, [0.3, 0.4, 0.0], [1.0, 1.0, 0.5], [1.08, 1.0, 0.5]),
            0.0
        );
        assert_eq!(
            fan.duty(driven, [0.3, 0.4, 0.0], [1.0, 1.0, 0.5], [1.0, 1.0, 2.0]),
            0.0
        );
        // Within the dead band: off; far above: full; a NaN reading: off.
        assert_eq!(fan.duty(driven, [0.0; 3], [1.0; 3], [1.03, 1.0, 1.0]), 0.0);
        assert_eq!(fan.duty(driven, [0.0; 3], [1.0; 3], [2.0, 1.0, 1.0]), 1.0);
        assert_eq!(
            fan.duty(driven, [0.0; 3], [1.0; 3], [f64::NAN, 1.0, 1.0]),
            0.0
        );
    }

    #[test]
    fn duties_are_clamped_and_nan_is_no_heat() {
        assert_eq!(clamp_duty(f64::NAN), 0.0);
        assert_eq!(clamp_duty(-0.5), 0.0);
        assert_eq!(clamp_duty(1.5), 1.0);
        assert_eq!(clamp_duty(0.25), 0.25);
    }
}
