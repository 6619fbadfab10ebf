//! Warm starts and continuation, shared by the forward and the inverse kinematics (both use
//! them; neither imports the other).

use crate::Error;
use crate::newton::BaseMomentGuess;
use nalgebra::{SMatrix, SVector};

/// Unknowns of the inverse kinematics: base moment (3) and section-frame tendon moment (2),
/// dimensionless with EI/L.
pub(crate) type V5 = SVector<f64, 5>;
/// Jacobian of [tip boundary residual (3); tip position / L (3)] by the five unknowns.
pub(crate) type J6 = SMatrix<f64, 6, 5>;

/// Warm-start state kept by the caller between solves (the control loop solves every
/// cycle from the previous answer). `Guess::default()` is a cold start from the straight rod.
#[derive(Debug, Clone, Copy, Default)]
pub struct Guess {
    pub(crate) base: BaseMomentGuess,
    pub(crate) bend_angle_rad: f64,
    pub(crate) ik: Option<IkGuess>,
}

impl Guess {
    /// A cold start.
    pub fn cold() -> Self {
        Self::default()
    }
}

/// Warm-start state of the inverse kinematics.
#[derive(Debug, Clone, Copy)]
pub(crate) struct IkGuess {
    pub x: V5,
    pub jacobian: Option<J6>,
}

/// Continuation from a scaled-down load case: solves at fractions `first_step/steps ..= 1`
/// for 4, then 16, then 64 steps, each warm-started from the last, and leaves the answer's
/// warm start in `guess`. Returns `first` (the direct solve's error) if every attempt fails.
pub(crate) fn continuation<S>(
    first: Error,
    first_step: u32,
    guess: &mut Guess,
    mut solve: impl FnMut(f64, &mut Guess) -> Result<S, Error>,
) -> Result<S, Error> {
    let mut steps = 4u32;
    while steps <= 64 {
        let mut g = Guess::default();
        let mut last = None;
        for k in first_step..=steps {
            match solve(k as f64 / steps as f64, &mut g) {
                Ok(sol) => last = Some(sol),
                Err(_) => {
                    last = None;
                    break;
                }
            }
        }
        if let Some(sol) = last {
            *guess = g;
            return Ok(sol);
        }
        steps *= 4;
    }
    Err(first)
}

/// Refuses NaN and infinite entries, naming `what`.
pub(crate) fn check_finite3(v: &[f64], what: &'static str) -> Result<(), Error> {
    if v.iter().any(|x| !x.is_finite()) {
        return Err(Error::NonFinite { what });
    }
    Ok(())
}
