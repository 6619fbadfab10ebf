//! Python bindings of smarod: `import smarod`.
//!
//! This crate builds the native module `smarod._native` (PyO3, built by maturin); the
//! pure-Python package in `python/smarod` wraps it with keyword arguments, docstrings and
//! type stubs. Install it with `pip install ./crates/pybind`, then:
//!
//! ```python
//! import smarod
//! print(smarod.__version__)
//! ```
use pyo3::prelude::*;

/// Native core of the `smarod` Python package (use `smarod`, not this module).
#[pymodule]
mod _native {
    use pyo3::prelude::*;

    /// Version of the Rust crates the module was built from.
    #[pymodule_export]
    const VERSION: &str = env!("CARGO_PKG_VERSION");

    /// Euclidean norm of three numbers (proves the build; removed once the rod model lands).
    #[pyfunction]
    fn norm3(x: f64, y: f64, z: f64) -> f64 {
        (x * x + y * y + z * z).sqrt()
    }
}
