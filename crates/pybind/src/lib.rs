//! Python bindings of smarod: `import smarod`.
//!
//! This crate builds the native module `smarod._native` (PyO3, built by maturin); the
//! pure-Python package in `python/smarod` re-exports it and adds `Status` and `read_log`.
//! Besides the rod model it carries the simulated plant (`smarod.SimPlant`) for controllers
//! written in Python.
//! It is the only crate that depends on pyo3; the parallel batch code in [`batch`] is plain
//! Rust and tested by `cargo test -p smarod-py` without Python. Install with
//! `pip install ./crates/pybind`, then:
//!
//! ```python
//! import smarod
//! robot = smarod.Robot.paper()
//! shape = robot.forward([2.0, 0.0, 0.0])          # tensions in N
//! print(shape.tip_mm, shape.iterations)
//! ik = robot.inverse([20.0, -10.0])               # tip XY target in mm
//! print(ik.tensions_n, ik.reachable)
//! ```

pub mod batch;
mod errors;
mod jobs;
mod robot;
mod sim;

/// Native core of the `smarod` Python package (import `smarod`, not this module).
#[pyo3::pymodule]
mod _native {
    #[pymodule_export]
    use crate::errors::SolveError;
    #[pymodule_export]
    use crate::jobs::{
        PyTrackReport, PyWeighReport, handover, pick_and_place, pick_and_track, track, weigh,
    };
    #[pymodule_export]
    use crate::robot::{ForwardBatch, ForwardResult, InverseBatch, InverseResult, PyRobot};
    #[pymodule_export]
    use crate::sim::{PyMeasurement, PySimPlant};

    /// Version of the Rust crates the module was built from.
    #[pymodule_export]
    const VERSION: &str = env!("CARGO_PKG_VERSION");

    /// Largest tension an SMA spring gives, N.
    #[pymodule_export]
    const MAX_TENSION_N: f64 = smarod_cosserat::MAX_TENSION_N;

    /// The batch status codes as (name, code) pairs; `smarod.Status` is checked against them.
    #[pyo3::pyfunction]
    fn status_codes() -> Vec<(&'static str, u8)> {
        crate::batch::Status::ALL
            .iter()
            .map(|(s, name)| (*name, *s as u8))
            .collect()
    }

    /// Largest carried mass the load cells read, g.
    #[pymodule_export]
    const MAX_LOAD_G: f64 = smarod_cosserat::MAX_LOAD_KG * crate::robot::G_PER_KG;
}
