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
    fn duties_are_clamped_and_nan_is_no_heat() {
        assert_eq!(clamp_duty(f64::NAN), 0.0);
        assert_eq!(clamp_duty(-0.5), 0.0);
        assert_eq!(clamp_duty(1.5), 1.0);
        assert_eq!(clamp_duty(0.25), 0.25);
    }
}
