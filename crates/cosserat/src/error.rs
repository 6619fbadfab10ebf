//! The one error type of the rod model.

use core::fmt;

/// Everything that can go wrong in the rod model. Every variant is reachable through the
/// public API (see the crate's tests).
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub enum Error {
    /// An input was NaN or infinite.
    NonFinite {
        /// Which input.
        what: &'static str,
    },
    /// A tendon tension is below 0 or above the spring's limit.
    TensionOutOfRange {
        /// Tendon index, 0-based (tendon 1 is index 0).
        index: usize,
        /// The offending tension.
        tension_n: f64,
        /// The upper limit.
        max_n: f64,
    },
    /// The carried mass is below 0 or above the limit.
    LoadOutOfRange {
        /// The offending mass.
        load_kg: f64,
        /// The upper limit.
        max_kg: f64,
    },
    /// The gravity direction is not a unit vector (a zero vector, or a norm far from 1).
    GravityNotUnit {
        /// Norm of the given vector.
        norm: f64,
    },
    /// A model parameter is outside its physical range (a non-positive length or modulus, a
    /// negative friction coefficient).
    InvalidParameter {
        /// Parameter name.
        name: &'static str,
        /// The offending value.
        value: f64,
    },
    /// The shooting solver did not reach its tolerance.
    NotConverged {
        /// Final residual (dimensionless: tip moment error over EI/L, tip error over L).
        residual: f64,
        /// Iterations spent.
        iterations: u32,
    },
    /// The solver's Jacobian could not be inverted.
    SingularJacobian,
    /// The target tip position is off the reachable surface (returned by
    /// [`crate::IkSolution::require_reachable`]).
    TargetUnreachable {
        /// Distance from the target to the nearest reachable point found, metres.
        distance_m: f64,
    },
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Error::NonFinite { what } => write!(f, "{what} is not a finite number"),
            Error::TensionOutOfRange {
                index,
                tension_n,
                max_n,
            } => write!(
                f,
                "tension {} of tendon {} is out of range: must be within 0..={max_n} N",
                tension_n,
                index + 1
            ),
            Error::LoadOutOfRange { load_kg, max_kg } => write!(
                f,
                "load {} g is out of range: must be within 0..={} g",
                load_kg * 1e3,
                max_kg * 1e3
            ),
            Error::GravityNotUnit { norm } => write!(
                f,
                "gravity direction has norm {norm}: it must be a unit vector (norm 1 within 1e-3)"
            ),
            Error::InvalidParameter { name, value } => {
                write!(
                    f,
                    "parameter {name} = {value} is outside its physical range"
                )
            }
            Error::NotConverged {
                residual,
                iterations,
            } => write!(
                f,
                "shooting solver did not converge: residual {residual:e} after {iterations} iterations"
            ),
            Error::SingularJacobian => f.write_str("shooting solver hit a singular Jacobian"),
            Error::TargetUnreachable { distance_m } => write!(
                f,
                "target is unreachable: the nearest reachable tip position is {:.3} mm away",
                distance_m * 1e3
            ),
        }
    }
}

impl core::error::Error for Error {}
