//! The simulator's typed errors, with the [`ErrorKind`] the control loop reasons about.

use smarod_hal::{ErrorKind, HardwareError};

/// Everything that can go wrong in the simulated plant.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum PlantError {
    /// A duty outside [0, 1] or not a number was requested.
    #[error("duty {duty} for spring {spring} is outside [0, 1]")]
    DutyOutOfRange {
        /// Spring number, 1-based.
        spring: usize,
        /// The refused duty.
        duty: f64,
    },
    /// A fan duty outside [0, 1] or not a number was requested.
    #[error("fan duty {duty} is outside [0, 1]")]
    FanDutyOutOfRange {
        /// The refused duty.
        duty: f64,
    },
    /// A fan duty was sent to a plant without a fan.
    #[error("fan duty {duty} for a plant without a fan (its config has no [fan] present = true)")]
    NoFan {
        /// The refused duty.
        duty: f64,
    },
    /// An obstacle given to the plant ([`crate::SimPlant::set_obstacles`]) is unusable.
    #[error("obstacle '{name}': {rule}")]
    BadObstacle {
        /// Its name.
        name: String,
        /// The rule it breaks.
        rule: &'static str,
    },
    /// A time, load or other input is not finite or out of its range.
    #[error("{name} = {value} is out of range: {limit}")]
    InputOutOfRange {
        /// What the input is.
        name: &'static str,
        /// The refused value.
        value: f64,
        /// The allowed range.
        limit: &'static str,
    },
    /// The TOML could not be read or has an unknown key or a wrong type (one line: where,
    /// which key, why).
    #[error("plant config: {0}")]
    ConfigParse(String),
    /// A configuration value is out of range.
    #[error("plant config: {key} = {reason}")]
    BadConfig {
        /// The TOML key.
        key: &'static str,
        /// Why it was refused (value and limit).
        reason: String,
    },
    /// The true robot's rod model failed (at the start, or more than
    /// [`MAX_CONSECUTIVE_ROD_FAILURES`](crate::plant::MAX_CONSECUTIVE_ROD_FAILURES) times in a
    /// row).
    #[error(
        "true-robot rod model failed at tensions {tensions_n:?} N with a load of {load_kg} kg \
         ({in_a_row} solves in a row failed): {message}"
    )]
    Rod {
        /// Tensions entering the robot at the failure.
        tensions_n: [f64; 3],
        /// Load carried at the tip at the failure, kg.
        load_kg: f64,
        /// Failed solves in a row.
        in_a_row: u32,
        /// The rod solver's message.
        message: String,
    },
    /// A load cell stopped answering (an unplugged cell): its channel is stale, as the
    /// firmware reports it, and a tare is refused.
    #[error(
        "load cell {cell} has not answered for more than {timeout_s} s (at {time_s} s): \
         sensor fault"
    )]
    CellNotAnswering {
        /// Cell number, 1-based.
        cell: usize,
        /// Plant time of the refusal, s.
        time_s: f64,
        /// The stale-channel timeout, s.
        timeout_s: f64,
    },
}

impl HardwareError for PlantError {
    fn kind(&self) -> ErrorKind {
        match self {
            PlantError::DutyOutOfRange { .. }
            | PlantError::FanDutyOutOfRange { .. }
            | PlantError::NoFan { .. }
            | PlantError::InputOutOfRange { .. } => ErrorKind::OutOfRange,
            PlantError::CellNotAnswering { .. } => ErrorKind::SensorFault,
            _ => ErrorKind::Other,
        }
    }
}
