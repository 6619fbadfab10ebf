//! smarod's control layer: the [`Hardware`] trait that both the simulated plant and the real
//! Arduino robot implement, the reference [`trajectory`] drawings, the tracking loop
//! ([`track`]) and the MCAP run [`log`].
//!
//! The code that uses the hardware defines the trait, so every test that runs on the simulator
//! runs the same code path as the real robot.
//!
//! ```
//! use smarod_controller::trajectory::{Drawing, Timing};
//! let whut = Drawing::builtin("whut").unwrap().timed(&Timing::default()).unwrap();
//! assert_eq!(whut.labels, ["W", "H", "U", "T"]);
//! ```

pub mod fault;
pub mod log;
pub mod plan;
pub mod reach;
pub mod sense;
pub mod tension;
pub mod track;
pub mod trajectory;

pub use smarod_hal::{ErrorKind, Hardware, HardwareError, Measurement, StatusFlags};
