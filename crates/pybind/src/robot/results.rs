//! `smarod.ForwardResult` and `smarod.InverseResult`: one solve, with numpy getters.

use super::{MM_PER_M, mm};
use numpy::{PyArray1, PyArray2, PyArrayMethods};
use pyo3::prelude::*;
use smarod_cosserat::{FkSolution, IkSolution};

fn array3x3<'py>(py: Python<'py>, m: &[[f64; 3]; 3]) -> PyResult<Bound<'py, PyArray2<f64>>> {
    PyArray1::from_slice(py, m.as_flattened()).reshape([3, 3])
}

fn backbone<'py>(py: Python<'py>, points_m: &[[f64; 3]]) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let flat: Vec<f64> = points_m
        .as_flattened()
        .iter()
        .map(|x| x * MM_PER_M)
        .collect();
    PyArray1::from_vec(py, flat).reshape([points_m.len(), 3])
}

/// Result of `Robot.forward`: the shape of the robot.
#[pyclass(frozen, name = "ForwardResult", module = "smarod")]
#[derive(Debug)]
pub struct ForwardResult {
    pub(super) sol: FkSolution,
}

#[pymethods]
impl ForwardResult {
    /// Tip position (3,), mm, base frame.
    #[getter]
    fn tip_mm<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &mm(self.sol.tip_position_m))
    }
    /// Tip orientation (3, 3): columns are the tip frame's axes in the base frame.
    #[getter]
    fn rotation<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        array3x3(py, &self.sol.tip_rotation)
    }
    /// Backbone polyline (K, 3), mm, from base to tip.
    #[getter]
    fn backbone_mm<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        backbone(py, &self.sol.backbone_m)
    }
    /// Path length of each tendon inside the robot (3,), mm.
    #[getter]
    fn tendon_lengths_mm<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &mm(self.sol.tendon_lengths_m))
    }
    /// Tensions that reach the tip after friction (3,), N.
    #[getter]
    fn effective_tensions_n<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.sol.effective_tensions_n)
    }
    /// Internal moment at the base (3,), N·m, base frame.
    #[getter]
    fn base_moment_nm<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.sol.base_moment_nm)
    }
    /// Angle between base and tip tangents, rad.
    #[getter]
    fn bend_angle_rad(&self) -> f64 {
        self.sol.bend_angle_rad
    }
    /// Newton iterations.
    #[getter]
    fn iterations(&self) -> u32 {
        self.sol.iterations
    }
    /// Norm of the shooting residual at the solution.
    #[getter]
    fn residual(&self) -> f64 {
        self.sol.residual
    }
    fn __repr__(&self) -> String {
        let t = mm(self.sol.tip_position_m);
        format!(
            "ForwardResult(tip_mm=[{:.3}, {:.3}, {:.3}], iterations={}, residual={:.2e})",
            t[0], t[1], t[2], self.sol.iterations, self.sol.residual
        )
    }
}

/// Result of `Robot.inverse`: the tensions and the tip they give.
#[pyclass(frozen, name = "InverseResult", module = "smarod")]
#[derive(Debug)]
pub struct InverseResult {
    pub(super) sol: IkSolution,
}

#[pymethods]
impl InverseResult {
    /// Load-cell tensions (3,), N (friction undone).
    #[getter]
    fn tensions_n<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.sol.tensions_n)
    }
    /// Section-frame tendon moment (Mx, My), N·m.
    #[getter]
    fn moment_nm<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.sol.moment_nm)
    }
    /// Tip position reached (3,), mm.
    #[getter]
    fn tip_mm<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &mm(self.sol.tip_position_m))
    }
    /// Tip orientation (3, 3).
    #[getter]
    fn rotation<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        array3x3(py, &self.sol.tip_rotation)
    }
    /// Backbone polyline (K, 3), mm, from base to tip.
    #[getter]
    fn backbone_mm<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        backbone(py, &self.sol.backbone_m)
    }
    /// Whether the target was reached (within 1 µm) with tensions in range.
    #[getter]
    fn reachable(&self) -> bool {
        self.sol.reachable
    }
    /// Whether a tension would exceed the spring's limit.
    #[getter]
    fn tension_limited(&self) -> bool {
        self.sol.tension_limited
    }
    /// Distance from the target to the tip reached, mm.
    #[getter]
    fn distance_mm(&self) -> f64 {
        self.sol.distance_m * MM_PER_M
    }
    /// Angle between base and tip tangents, rad.
    #[getter]
    fn bend_angle_rad(&self) -> f64 {
        self.sol.bend_angle_rad
    }
    /// Newton iterations.
    #[getter]
    fn iterations(&self) -> u32 {
        self.sol.iterations
    }
    /// Norm of the shooting residual.
    #[getter]
    fn residual(&self) -> f64 {
        self.sol.residual
    }
    fn __repr__(&self) -> String {
        let t = self.sol.tensions_n;
        format!(
            "InverseResult(tensions_n=[{:.4}, {:.4}, {:.4}], reachable={}, distance_mm={:.3})",
            t[0],
            t[1],
            t[2],
            if self.sol.reachable { "True" } else { "False" },
            self.sol.distance_m * MM_PER_M
        )
    }
}
