//! Rod-model errors as Python exceptions: `ValueError` for bad input (the message names the
//! value and the limit), `smarod.SolveError` when the solver does not find the answer.

use pyo3::exceptions::{PyException, PyValueError};
use pyo3::prelude::*;
use smarod_cosserat::Error;

pyo3::create_exception!(
    smarod,
    SolveError,
    PyException,
    "The rod model found no solution: not converged, singular Jacobian, or unreachable target."
);

/// A `ValueError` with `message`.
pub fn bad_input(message: String) -> PyErr {
    PyValueError::new_err(message)
}

/// Whether `error` says the input was bad (as opposed to the solve failing).
pub fn is_bad_input(error: &Error) -> bool {
    matches!(
        error,
        Error::NonFinite { .. }
            | Error::TensionOutOfRange { .. }
            | Error::LoadOutOfRange { .. }
            | Error::GravityNotUnit { .. }
            | Error::InvalidParameter { .. }
    )
}

/// The Python exception for a rod-model error.
pub fn to_py_err(error: Error) -> PyErr {
    if is_bad_input(&error) {
        PyValueError::new_err(error.to_string())
    } else {
        SolveError::new_err(error.to_string())
    }
}
