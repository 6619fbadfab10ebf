//! smarod's control layer: the [`Hardware`] trait that both the simulated plant and the real
//! Arduino robot implement, and (as the workspace grows) the tension controllers, the
//! trajectories, the tracking loop and the MCAP run log.
//!
//! The code that uses the hardware defines the trait, so every test that runs on the simulator
//! runs the same code path as the real robot.

pub mod hardware;
pub mod tension;

pub use hardware::{ErrorKind, Hardware, HardwareError, Measurement, StatusFlags};
