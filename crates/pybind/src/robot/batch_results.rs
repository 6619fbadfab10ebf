//! `smarod.ForwardBatch` and `smarod.InverseBatch`: one row per input row, failed rows marked
//! by status and message.

use super::{MM_PER_M, mm};
use crate::batch::{self, Status};
use numpy::{PyArray1, PyArray2, PyArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use smarod_cosserat::Error;

fn errors_dict<'py, T>(py: Python<'py>, results: &[Result<T, Error>]) -> PyResult<Py<PyDict>> {
    let d = PyDict::new(py);
    for (row, r) in results.iter().enumerate() {
        if let Err(e) = r {
            d.set_item(row, e.to_string())?;
        }
    }
    Ok(d.unbind())
}

fn status_of<T>(r: &Result<T, Error>) -> u8 {
    match r {
        Ok(_) => Status::Ok as u8,
        Err(e) => Status::of(e) as u8,
    }
}

/// Result of `Robot.forward_batch` / `Robot.workspace`: one row per input row.
#[pyclass(frozen, get_all, name = "ForwardBatch", module = "smarod")]
#[derive(Debug)]
pub struct ForwardBatch {
    /// Input tensions (N, 3), N.
    tensions_n: Py<PyArray2<f64>>,
    /// Tip positions (N, 3), mm; NaN where the row failed.
    tip_mm: Py<PyArray2<f64>>,
    /// Bend angle per row, rad (NaN where failed).
    bend_angle_rad: Py<PyArray1<f64>>,
    /// Newton iterations per row (0 where failed).
    iterations: Py<PyArray1<u32>>,
    /// Shooting residual per row (NaN where failed).
    residual: Py<PyArray1<f64>>,
    /// `smarod.Status` code per row (0 = ok).
    status: Py<PyArray1<u8>>,
    /// True where the row was solved.
    ok: Py<PyArray1<bool>>,
    /// {row: message} for every failed row.
    errors: Py<PyDict>,
    /// Number of rows.
    rows: usize,
}

impl ForwardBatch {
    pub(super) fn build(
        py: Python<'_>,
        rows: Vec<[f64; 3]>,
        results: &[Result<batch::FkRow, Error>],
    ) -> PyResult<Self> {
        let n = results.len();
        let mut tip = Vec::with_capacity(3 * n);
        let mut bend = Vec::with_capacity(n);
        let mut iters = Vec::with_capacity(n);
        let mut res = Vec::with_capacity(n);
        for r in results {
            match r {
                Ok(row) => {
                    tip.extend_from_slice(&mm(row.tip_position_m));
                    bend.push(row.bend_angle_rad);
                    iters.push(row.iterations);
                    res.push(row.residual);
                }
                Err(_) => {
                    tip.extend_from_slice(&[f64::NAN; 3]);
                    bend.push(f64::NAN);
                    iters.push(0);
                    res.push(f64::NAN);
                }
            }
        }
        let status: Vec<u8> = results.iter().map(status_of).collect();
        let ok: Vec<bool> = results.iter().map(Result::is_ok).collect();
        let flat_rows: Vec<f64> = rows.as_flattened().to_vec();
        Ok(ForwardBatch {
            tensions_n: PyArray1::from_vec(py, flat_rows).reshape([n, 3])?.unbind(),
            tip_mm: PyArray1::from_vec(py, tip).reshape([n, 3])?.unbind(),
            bend_angle_rad: PyArray1::from_vec(py, bend).unbind(),
            iterations: PyArray1::from_vec(py, iters).unbind(),
            residual: PyArray1::from_vec(py, res).unbind(),
            status: PyArray1::from_vec(py, status).unbind(),
            ok: PyArray1::from_vec(py, ok).unbind(),
            errors: errors_dict(py, results)?,
            rows: n,
        })
    }
}

#[pymethods]
impl ForwardBatch {
    fn __len__(&self) -> usize {
        self.rows
    }
    fn __repr__(&self, py: Python<'_>) -> String {
        let failed = self.errors.bind(py).len();
        format!("ForwardBatch(rows={}, failed={failed})", self.rows)
    }
}

/// Result of `Robot.inverse_batch`: one row per target.
#[pyclass(frozen, get_all, name = "InverseBatch", module = "smarod")]
#[derive(Debug)]
pub struct InverseBatch {
    /// Load-cell tensions (N, 3), N; NaN where the row failed.
    tensions_n: Py<PyArray2<f64>>,
    /// Tip reached (N, 3), mm.
    tip_mm: Py<PyArray2<f64>>,
    /// Whether each target was reached with tensions in range.
    reachable: Py<PyArray1<bool>>,
    /// Whether a tension would exceed the spring's limit.
    tension_limited: Py<PyArray1<bool>>,
    /// Distance from each target to the tip reached, mm.
    distance_mm: Py<PyArray1<f64>>,
    /// Newton iterations per row.
    iterations: Py<PyArray1<u32>>,
    /// Shooting residual per row.
    residual: Py<PyArray1<f64>>,
    /// `smarod.Status` code per row (0 = ok).
    status: Py<PyArray1<u8>>,
    /// True where the row was solved.
    ok: Py<PyArray1<bool>>,
    /// {row: message} for every failed row.
    errors: Py<PyDict>,
    /// Number of rows.
    rows: usize,
}

impl InverseBatch {
    pub(super) fn build(py: Python<'_>, results: &[Result<batch::IkRow, Error>]) -> PyResult<Self> {
        let n = results.len();
        let mut tensions = Vec::with_capacity(3 * n);
        let mut tip = Vec::with_capacity(3 * n);
        let mut reachable = Vec::with_capacity(n);
        let mut limited = Vec::with_capacity(n);
        let mut distance = Vec::with_capacity(n);
        let mut iters = Vec::with_capacity(n);
        let mut res = Vec::with_capacity(n);
        for r in results {
            match r {
                Ok(row) => {
                    tensions.extend_from_slice(&row.tensions_n);
                    tip.extend_from_slice(&mm(row.tip_position_m));
                    reachable.push(row.reachable);
                    limited.push(row.tension_limited);
                    distance.push(row.distance_m * MM_PER_M);
                    iters.push(row.iterations);
                    res.push(row.residual);
                }
                Err(_) => {
                    tensions.extend_from_slice(&[f64::NAN; 3]);
                    tip.extend_from_slice(&[f64::NAN; 3]);
                    reachable.push(false);
                    limited.push(false);
                    distance.push(f64::NAN);
                    iters.push(0);
                    res.push(f64::NAN);
                }
            }
        }
        let status: Vec<u8> = results.iter().map(status_of).collect();
        let ok: Vec<bool> = results.iter().map(Result::is_ok).collect();
        Ok(InverseBatch {
            tensions_n: PyArray1::from_vec(py, tensions).reshape([n, 3])?.unbind(),
            tip_mm: PyArray1::from_vec(py, tip).reshape([n, 3])?.unbind(),
            reachable: PyArray1::from_vec(py, reachable).unbind(),
            tension_limited: PyArray1::from_vec(py, limited).unbind(),
            distance_mm: PyArray1::from_vec(py, distance).unbind(),
            iterations: PyArray1::from_vec(py, iters).unbind(),
            residual: PyArray1::from_vec(py, res).unbind(),
            status: PyArray1::from_vec(py, status).unbind(),
            ok: PyArray1::from_vec(py, ok).unbind(),
            errors: errors_dict(py, results)?,
            rows: n,
        })
    }
}

#[pymethods]
impl InverseBatch {
    fn __len__(&self) -> usize {
        self.rows
    }
    fn __repr__(&self, py: Python<'_>) -> String {
        let failed = self.errors.bind(py).len();
        format!("InverseBatch(rows={}, failed={failed})", self.rows)
    }
}
