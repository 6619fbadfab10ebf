//! `smarod.Robot`: the rod model of smarod-cosserat, numpy in, numpy out. SI inside; positions
//! in mm and loads in g at the Python edge, as in the CLI. Its results are in `robot/results.rs`
//! (one solve) and `robot/batch_results.rs` (one row per input row).

mod batch_results;
mod results;

pub use batch_results::{ForwardBatch, InverseBatch};
pub use results::{ForwardResult, InverseResult};

use numpy::{AllowTypeChange, PyArrayLike1, PyArrayLikeDyn, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use smarod_cosserat::{
    FkInput, Friction, Gravity, Guess, IkInput, MAX_LOAD_KG, MAX_TENSION_N, Robot, Target,
    TendonModel, TendonMotion,
};

use crate::batch::{self, Loads, Start};
use crate::errors::{bad_input, to_py_err};

// Unit conversions at the Python edge, written exactly as the CLI writes them (multiplying by
// 1e3 and 1e-3), so the same inputs give the same bits in both.
/// Millimetres per metre: positions leave in mm.
pub const MM_PER_M: f64 = 1e3;
/// Metres per millimetre: targets arrive in mm.
pub const M_PER_MM: f64 = 1e-3;
/// Grams per kilogram.
pub const G_PER_KG: f64 = 1e3;
/// Kilograms per gram: loads arrive in g.
pub const KG_PER_G: f64 = 1e-3;

// The Python signatures spell the spring limit out as `7.0` (a literal shows in the
// signature and the stubs); keep it equal to the model's.
const _: () = assert!(MAX_TENSION_N == 7.0);

pub(crate) fn mm(v: [f64; 3]) -> [f64; 3] {
    v.map(|x| x * MM_PER_M)
}

/// Values of a 1-D array-like that must hold exactly `N` numbers.
fn fixed<const N: usize>(
    name: &str,
    a: &PyArrayLike1<'_, f64, AllowTypeChange>,
) -> PyResult<[f64; N]> {
    let view = a.as_array();
    if view.len() != N {
        return Err(bad_input(format!(
            "{name} must hold {N} numbers, got {}",
            view.len()
        )));
    }
    let mut out = [0.0; N];
    for (o, v) in out.iter_mut().zip(view.iter()) {
        *o = *v;
    }
    Ok(out)
}

/// The rows of an (N, c) array-like, c one of `allowed`, as rows of 3 numbers (zero padded
/// when c = 2), and c.
fn rows_of(
    name: &str,
    a: &PyArrayLikeDyn<'_, f64, AllowTypeChange>,
    allowed: &[usize],
) -> PyResult<(Vec<[f64; 3]>, usize)> {
    let shape = a.shape();
    let want = allowed
        .iter()
        .map(|c| c.to_string())
        .collect::<Vec<_>>()
        .join(" or ");
    let cols = match shape {
        [_, c] if allowed.contains(c) => *c,
        _ => {
            return Err(bad_input(format!(
                "{name} must have shape (N, {want}), got {shape:?}"
            )));
        }
    };
    let view = a.as_array();
    let rows = view
        .rows()
        .into_iter()
        .map(|r| {
            let mut t = [0.0; 3];
            for (o, v) in t.iter_mut().zip(r.iter()) {
                *o = *v;
            }
            t
        })
        .collect();
    Ok((rows, cols))
}

fn load_kg(load_g: f64) -> PyResult<f64> {
    let max_g = MAX_LOAD_KG * G_PER_KG;
    if !load_g.is_finite() || !(0.0..=max_g).contains(&load_g) {
        return Err(bad_input(format!(
            "load_g = {load_g} g is outside the load cells' range 0..{max_g} g"
        )));
    }
    Ok(load_g * KG_PER_G)
}

fn gravity_of(g: &PyArrayLike1<'_, f64, AllowTypeChange>) -> PyResult<Gravity> {
    let v = fixed::<3>("gravity", g)?;
    Gravity::new(v).map_err(to_py_err)
}

fn motion_of(motion: &str) -> PyResult<[TendonMotion; 3]> {
    match motion {
        "pull_in" => Ok([TendonMotion::PullIn; 3]),
        "pay_out" => Ok([TendonMotion::PayOut; 3]),
        other => Err(bad_input(format!(
            "motion = {other:?} is not one of \"pull_in\", \"pay_out\""
        ))),
    }
}

fn friction_of(mu: f64) -> PyResult<Friction> {
    if !mu.is_finite() || mu < 0.0 {
        return Err(bad_input(format!("mu = {mu} must be finite and >= 0")));
    }
    Ok(if mu == 0.0 {
        Friction::None
    } else {
        Friction::Capstan { mu }
    })
}

/// Per-row loads in kg from `float | (N,)` grams.
#[derive(FromPyObject)]
enum LoadsArg<'py> {
    Same(f64),
    PerRow(PyArrayLike1<'py, f64, AllowTypeChange>),
}

fn loads_kg(arg: Option<&LoadsArg<'_>>, rows: usize) -> PyResult<Vec<f64>> {
    match arg {
        None => Ok(vec![0.0; rows]),
        Some(LoadsArg::Same(g)) => Ok(vec![load_kg(*g)?; rows]),
        Some(LoadsArg::PerRow(a)) => {
            let view = a.as_array();
            if view.len() != rows {
                return Err(bad_input(format!(
                    "loads_g must be a number or hold one load per row ({rows}), got {}",
                    view.len()
                )));
            }
            // Checked per row by the solver: a bad load fails its row, not the batch.
            Ok(view.iter().map(|g| g * KG_PER_G).collect())
        }
    }
}

/// A pickled robot: 13 numbers (see `__reduce__`), the iteration limit, the tip-moment flag.
type PickledRobot = (Vec<f64>, u32, bool);

/// The tendon-driven continuum robot: rod, tendons, tendon model, friction.
///
/// All keyword arguments are optional and default to the paper's robot (Table 2).
#[pyclass(frozen, name = "Robot", module = "smarod")]
#[derive(Debug, Clone)]
pub struct PyRobot {
    pub inner: Robot,
}

impl PyRobot {
    /// The robot with the per-call friction `mu`, or its own when `None`.
    fn with_mu(&self, mu: Option<f64>) -> PyResult<Robot> {
        let mut robot = self.inner;
        if let Some(mu) = mu {
            robot.friction = friction_of(mu)?;
        }
        Ok(robot)
    }
}

// Python keyword arguments, not a Rust API: one per option.
#[allow(clippy::too_many_arguments)]
#[pymethods]
impl PyRobot {
    #[new]
    #[pyo3(signature = (*, length_m=None, radius_m=None, youngs_modulus_pa=None, poisson_ratio=None,
        density_kg_per_m3=None, tendon_offset_m=None, tendon_angles_deg=None, tendon_model="section",
        mu=0.0, tip_mass_offset_kg=0.0, max_tension_n=7.0, tolerance=None,
        max_iterations=None))]
    fn new(
        length_m: Option<f64>,
        radius_m: Option<f64>,
        youngs_modulus_pa: Option<f64>,
        poisson_ratio: Option<f64>,
        density_kg_per_m3: Option<f64>,
        tendon_offset_m: Option<f64>,
        tendon_angles_deg: Option<PyArrayLike1<'_, f64, AllowTypeChange>>,
        tendon_model: &str,
        mu: f64,
        tip_mass_offset_kg: f64,
        max_tension_n: f64,
        tolerance: Option<f64>,
        max_iterations: Option<u32>,
    ) -> PyResult<Self> {
        let mut r = Robot::paper();
        r.rod.length_m = length_m.unwrap_or(r.rod.length_m);
        r.rod.radius_m = radius_m.unwrap_or(r.rod.radius_m);
        r.rod.youngs_modulus_pa = youngs_modulus_pa.unwrap_or(r.rod.youngs_modulus_pa);
        r.rod.poisson_ratio = poisson_ratio.unwrap_or(r.rod.poisson_ratio);
        r.rod.density_kg_per_m3 = density_kg_per_m3.unwrap_or(r.rod.density_kg_per_m3);
        r.tendons.offset_m = tendon_offset_m.unwrap_or(r.tendons.offset_m);
        if let Some(a) = tendon_angles_deg {
            r.tendons.angles_rad = fixed::<3>("tendon_angles_deg", &a)?.map(f64::to_radians);
        }
        r.tendon_model = match tendon_model {
            "section" => TendonModel::SectionMoment,
            "tip" => TendonModel::TipMoment,
            other => {
                return Err(bad_input(format!(
                    "tendon_model = {other:?} is not one of \"section\", \"tip\""
                )));
            }
        };
        r.friction = friction_of(mu)?;
        r.tip_mass_offset_kg = tip_mass_offset_kg;
        r.max_tension_n = max_tension_n;
        if let Some(tol) = tolerance {
            if !(tol.is_finite() && tol > 0.0) {
                return Err(bad_input(format!(
                    "tolerance = {tol} must be finite and > 0"
                )));
            }
            r.solver.tolerance = tol;
        }
        if let Some(n) = max_iterations {
            if n == 0 {
                return Err(bad_input("max_iterations = 0 must be at least 1".into()));
            }
            r.solver.max_iterations = n;
        }
        r.validate().map_err(to_py_err)?;
        Ok(PyRobot { inner: r })
    }

    /// The robot of the paper (Table 2): L = 120 mm, r = 0.4 mm, E = 77.59 GPa, L0 = 8 mm.
    #[staticmethod]
    fn paper() -> Self {
        PyRobot {
            inner: Robot::paper(),
        }
    }

    /// Pickling (multiprocessing, joblib): the exact parameters, angles in radians.
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<(Bound<'py, PyAny>, PickledRobot)> {
        let r = &slf.get().inner;
        let state = vec![
            r.rod.length_m,
            r.rod.radius_m,
            r.rod.youngs_modulus_pa,
            r.rod.poisson_ratio,
            r.rod.density_kg_per_m3,
            r.tendons.offset_m,
            r.tendons.angles_rad[0],
            r.tendons.angles_rad[1],
            r.tendons.angles_rad[2],
            r.friction.mu(),
            r.tip_mass_offset_kg,
            r.max_tension_n,
            r.solver.tolerance,
        ];
        let tip_model = r.tendon_model == TendonModel::TipMoment;
        let rebuild = slf.get_type().getattr("_from_state")?;
        Ok((rebuild, (state, r.solver.max_iterations, tip_model)))
    }

    /// Rebuilds a pickled robot (see `__reduce__`).
    #[staticmethod]
    fn _from_state(state: Vec<f64>, max_iterations: u32, tip_model: bool) -> PyResult<Self> {
        let [l, rad, e, nu, rho, off, a0, a1, a2, mu, tip, tmax, tol] = state[..] else {
            return Err(bad_input(format!(
                "a pickled Robot holds 13 numbers, got {}",
                state.len()
            )));
        };
        let mut r = Robot::paper();
        r.rod.length_m = l;
        r.rod.radius_m = rad;
        r.rod.youngs_modulus_pa = e;
        r.rod.poisson_ratio = nu;
        r.rod.density_kg_per_m3 = rho;
        r.tendons.offset_m = off;
        r.tendons.angles_rad = [a0, a1, a2];
        r.friction = friction_of(mu)?;
        r.tip_mass_offset_kg = tip;
        r.max_tension_n = tmax;
        r.solver.tolerance = tol;
        r.solver.max_iterations = max_iterations;
        r.tendon_model = if tip_model {
            TendonModel::TipMoment
        } else {
            TendonModel::SectionMoment
        };
        r.validate().map_err(to_py_err)?;
        Ok(PyRobot { inner: r })
    }

    fn __eq__(&self, other: &Bound<'_, PyAny>) -> bool {
        other
            .cast::<PyRobot>()
            .map(|o| o.get().inner == self.inner)
            .unwrap_or(false)
    }

    /// The parameters as a dict (SI units, named with their unit).
    fn params<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let r = &self.inner;
        let d = PyDict::new(py);
        d.set_item("length_m", r.rod.length_m)?;
        d.set_item("radius_m", r.rod.radius_m)?;
        d.set_item("youngs_modulus_pa", r.rod.youngs_modulus_pa)?;
        d.set_item("poisson_ratio", r.rod.poisson_ratio)?;
        d.set_item("density_kg_per_m3", r.rod.density_kg_per_m3)?;
        d.set_item("tendon_offset_m", r.tendons.offset_m)?;
        d.set_item(
            "tendon_angles_deg",
            r.tendons.angles_rad.map(f64::to_degrees).to_vec(),
        )?;
        d.set_item(
            "tendon_model",
            match r.tendon_model {
                TendonModel::TipMoment => "tip",
                _ => "section",
            },
        )?;
        d.set_item("mu", r.friction.mu())?;
        d.set_item("tip_mass_offset_kg", r.tip_mass_offset_kg)?;
        d.set_item("max_tension_n", r.max_tension_n)?;
        d.set_item("tolerance", r.solver.tolerance)?;
        d.set_item("max_iterations", r.solver.max_iterations)?;
        Ok(d)
    }

    fn __repr__(&self) -> String {
        let r = &self.inner;
        format!(
            "Robot(length_m={}, radius_m={}, youngs_modulus_pa={}, tendon_offset_m={}, mu={})",
            r.rod.length_m,
            r.rod.radius_m,
            r.rod.youngs_modulus_pa,
            r.tendons.offset_m,
            r.friction.mu()
        )
    }

    /// Shape from the three load-cell tensions (N). `load_g`: carried mass; `gravity`: unit
    /// vector in the base frame; `mu`: capstan friction (None: the robot's own).
    #[pyo3(signature = (tensions_n, load_g=0.0, gravity=None, mu=None, motion="pull_in"))]
    fn forward(
        &self,
        tensions_n: PyArrayLike1<'_, f64, AllowTypeChange>,
        load_g: f64,
        gravity: Option<PyArrayLike1<'_, f64, AllowTypeChange>>,
        mu: Option<f64>,
        motion: &str,
    ) -> PyResult<ForwardResult> {
        let robot = self.with_mu(mu)?;
        let input = FkInput {
            tensions_n: fixed::<3>("tensions_n", &tensions_n)?,
            load_kg: load_kg(load_g)?,
            gravity: match gravity {
                Some(g) => gravity_of(&g)?,
                None => Gravity::HANGING,
            },
            motion: motion_of(motion)?,
        };
        robot
            .forward(&input, &mut Guess::default())
            .map(|sol| ForwardResult { sol })
            .map_err(to_py_err)
    }

    /// Tensions (N) that bring the tip to `target_mm`: (x, y) on the reachable surface, or
    /// (x, y, z). A target off the surface gives the nearest reachable point with
    /// `reachable = False`.
    #[pyo3(signature = (target_mm, load_g=0.0, gravity=None, mu=None, pretension_n=0.0))]
    fn inverse(
        &self,
        target_mm: PyArrayLike1<'_, f64, AllowTypeChange>,
        load_g: f64,
        gravity: Option<PyArrayLike1<'_, f64, AllowTypeChange>>,
        mu: Option<f64>,
        pretension_n: f64,
    ) -> PyResult<InverseResult> {
        let robot = self.with_mu(mu)?;
        let target = target_of(&target_mm)?;
        let input = IkInput {
            target,
            load_kg: load_kg(load_g)?,
            gravity: match gravity {
                Some(g) => gravity_of(&g)?,
                None => Gravity::HANGING,
            },
            pretension_n: pretension_of(pretension_n)?,
        };
        robot
            .inverse(&input, &mut Guess::default())
            .map(|sol| InverseResult { sol })
            .map_err(to_py_err)
    }

    /// Forward kinematics of every row of `tensions_n` (N, 3), in parallel with the GIL
    /// released. `loads_g`: one mass for all rows or one per row. A failed row has NaN
    /// results and its reason in `status` / `errors`; it never stops the batch.
    /// `warm_start=True` solves runs of 256 rows in order, each from the previous row's
    /// answer: faster for rows along a path, equal to single calls to the solver tolerance
    /// (not bit for bit); the default starts every row cold, exactly like `forward`.
    #[pyo3(signature = (tensions_n, loads_g=None, gravity=None, mu=None, motion="pull_in", warm_start=false))]
    fn forward_batch(
        &self,
        py: Python<'_>,
        tensions_n: PyArrayLikeDyn<'_, f64, AllowTypeChange>,
        loads_g: Option<LoadsArg<'_>>,
        gravity: Option<PyArrayLike1<'_, f64, AllowTypeChange>>,
        mu: Option<f64>,
        motion: &str,
        warm_start: bool,
    ) -> PyResult<ForwardBatch> {
        let start = start_of(warm_start);
        let robot = self.with_mu(mu)?;
        let (rows, _) = rows_of("tensions_n", &tensions_n, &[3])?;
        let loads = loads_kg(loads_g.as_ref(), rows.len())?;
        let gravity = match gravity {
            Some(g) => gravity_of(&g)?,
            None => Gravity::HANGING,
        };
        let motion = motion_of(motion)?;
        let results = py.detach(|| {
            batch::forward_rows(&robot, &rows, Loads::PerRow(&loads), gravity, motion, start)
        });
        ForwardBatch::build(py, rows, &results)
    }

    /// Inverse kinematics of every target row (N, 2) or (N, 3) in mm, in parallel with the
    /// GIL released; a failed row is reported in `status` / `errors`. `warm_start` as in
    /// `forward_batch`.
    #[pyo3(signature = (targets_mm, loads_g=None, gravity=None, mu=None, pretension_n=0.0, warm_start=false))]
    fn inverse_batch(
        &self,
        py: Python<'_>,
        targets_mm: PyArrayLikeDyn<'_, f64, AllowTypeChange>,
        loads_g: Option<LoadsArg<'_>>,
        gravity: Option<PyArrayLike1<'_, f64, AllowTypeChange>>,
        mu: Option<f64>,
        pretension_n: f64,
        warm_start: bool,
    ) -> PyResult<InverseBatch> {
        let start = start_of(warm_start);
        let robot = self.with_mu(mu)?;
        let (rows, cols) = rows_of("targets_mm", &targets_mm, &[2, 3])?;
        let targets: Vec<Target> = rows
            .iter()
            .map(|r| {
                if cols == 2 {
                    Target::Xy([r[0] * M_PER_MM, r[1] * M_PER_MM])
                } else {
                    Target::Xyz(r.map(|x| x * M_PER_MM))
                }
            })
            .collect();
        let loads = loads_kg(loads_g.as_ref(), rows.len())?;
        let gravity = match gravity {
            Some(g) => gravity_of(&g)?,
            None => Gravity::HANGING,
        };
        let pretension_n = pretension_of(pretension_n)?;
        let results = py.detach(|| {
            batch::inverse_rows(
                &robot,
                &targets,
                Loads::PerRow(&loads),
                gravity,
                pretension_n,
                start,
            )
        });
        InverseBatch::build(py, &results)
    }

    /// The reachable surface: FK over a `grid` × `grid` lattice of the two pulled tensions
    /// in each of the three sectors, 0..`max_tension_n`. Returns a ForwardBatch of
    /// 3·grid² rows (`.tensions_n` holds the lattice; reshape tips to (3, grid, grid, 3)).
    /// Neighbouring lattice rows warm-start each other unless `warm_start=False`.
    #[pyo3(signature = (grid=25, max_tension_n=7.0, load_g=0.0, gravity=None, mu=None, warm_start=true))]
    fn workspace(
        &self,
        py: Python<'_>,
        grid: usize,
        max_tension_n: f64,
        load_g: f64,
        gravity: Option<PyArrayLike1<'_, f64, AllowTypeChange>>,
        mu: Option<f64>,
        warm_start: bool,
    ) -> PyResult<ForwardBatch> {
        if !(2..=1000).contains(&grid) {
            return Err(bad_input(format!("grid = {grid} must lie in 2..=1000")));
        }
        let limit_n = self.inner.max_tension_n;
        if !(max_tension_n > 0.0 && max_tension_n <= limit_n) {
            return Err(bad_input(format!(
                "max_tension_n = {max_tension_n} N must lie in (0, {limit_n}] N"
            )));
        }
        let robot = self.with_mu(mu)?;
        let rows = batch::workspace_tensions(grid, max_tension_n);
        let kg = load_kg(load_g)?;
        let gravity = match gravity {
            Some(g) => gravity_of(&g)?,
            None => Gravity::HANGING,
        };
        let results = py.detach(|| {
            batch::forward_rows(
                &robot,
                &rows,
                Loads::Same(kg),
                gravity,
                [TendonMotion::PullIn; 3],
                start_of(warm_start),
            )
        });
        ForwardBatch::build(py, rows, &results)
    }
}

fn start_of(warm_start: bool) -> Start {
    if warm_start { Start::Warm } else { Start::Cold }
}

fn pretension_of(pretension_n: f64) -> PyResult<f64> {
    if !pretension_n.is_finite() || !(0.0..=MAX_TENSION_N).contains(&pretension_n) {
        return Err(bad_input(format!(
            "pretension_n = {pretension_n} N is outside 0..{MAX_TENSION_N} N"
        )));
    }
    Ok(pretension_n)
}

fn target_of(t: &PyArrayLike1<'_, f64, AllowTypeChange>) -> PyResult<Target> {
    let view = t.as_array();
    let v: Vec<f64> = view.iter().map(|x| x * M_PER_MM).collect();
    match v.as_slice() {
        [x, y] => Ok(Target::Xy([*x, *y])),
        [x, y, z] => Ok(Target::Xyz([*x, *y, *z])),
        _ => Err(bad_input(format!(
            "target_mm must hold 2 (x, y) or 3 (x, y, z) numbers, got {}",
            v.len()
        ))),
    }
}
