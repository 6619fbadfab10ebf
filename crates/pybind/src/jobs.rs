//! `smarod.track` and `smarod.weigh`: the CLI's jobs (crate smarod-jobs) as functions, on the
//! simulated plant, with the GIL released. Same options (mm, g, mm/s) and same numbers as
//! `smarod track --json` / `smarod weigh --json` for the same seed.

use pyo3::exceptions::PyRuntimeError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use smarod_jobs::{
    ControllerKind, CorrectionKind, JobError, LoadBelief, LogChoice, Observation, PlantSpec,
    ShakedownChoice, TrackOptions, TrackOutcome, WeighOptions, WeighOutcome,
};

use crate::errors::bad_input;
use crate::robot::PyRobot;

fn job_err(e: JobError) -> PyErr {
    match e {
        JobError::BadOption { .. } | JobError::BadInput(_) => bad_input(e.to_string()),
        other => PyRuntimeError::new_err(other.to_string()),
    }
}

/// A TOML value from a Python scalar or list.
fn toml_value(key: &str, v: &Bound<'_, PyAny>) -> PyResult<toml::Value> {
    if let Ok(b) = v.extract::<bool>() {
        return Ok(toml::Value::Boolean(b));
    }
    if let Ok(i) = v.extract::<i64>() {
        return Ok(toml::Value::Integer(i));
    }
    if let Ok(f) = v.extract::<f64>() {
        return Ok(toml::Value::Float(f));
    }
    if let Ok(s) = v.extract::<String>() {
        return Ok(toml::Value::String(s));
    }
    if let Ok(list) = v.cast::<PyList>() {
        let items = list
            .iter()
            .map(|x| toml_value(key, &x))
            .collect::<PyResult<Vec<_>>>()?;
        return Ok(toml::Value::Array(items));
    }
    Err(bad_input(format!(
        "plant_config key '{key}': a number, bool, string or list, not {}",
        v.get_type().name()?
    )))
}

/// The plant: None (default), a dict of dotted overrides on the default TOML, or a TOML path.
fn plant_of(plant_config: Option<&Bound<'_, PyAny>>) -> PyResult<PlantSpec> {
    let Some(c) = plant_config else {
        return Ok(PlantSpec::default());
    };
    if let Ok(d) = c.cast::<PyDict>() {
        let mut overrides = Vec::with_capacity(d.len());
        for (k, v) in d.iter() {
            let key: String = k
                .extract()
                .map_err(|_| bad_input("plant_config: keys must be strings".into()))?;
            let value = toml_value(&key, &v)?;
            overrides.push((key, value));
        }
        return PlantSpec::with_overrides(&overrides).map_err(job_err);
    }
    if let Ok(path) = c.extract::<std::path::PathBuf>() {
        return PlantSpec::load(Some(&path)).map_err(job_err);
    }
    Err(bad_input(
        "plant_config must be None, a dict of dotted keys ({'thermal.ambient_c': 30}) or a TOML file path"
            .into(),
    ))
}

/// The result of `smarod.track`: the keys of `smarod track --json`.
#[pyclass(frozen, name = "TrackReport", module = "smarod")]
#[derive(Debug)]
pub struct PyTrackReport {
    outcome: TrackOutcome,
    seed: u64,
}

#[pymethods]
impl PyTrackReport {
    /// `completed` or `stopped`.
    #[getter]
    fn status(&self) -> &'static str {
        smarod_controller::track::status_str(self.outcome.report.status)
    }
    /// Trajectory name.
    #[getter]
    fn trajectory(&self) -> String {
        self.outcome.report.trajectory.clone()
    }
    /// Largest error of the true (tracked) tip, % of the rod length.
    #[getter]
    fn max_error_pct(&self) -> Option<f64> {
        self.outcome.report.tracked.map(|s| s.max_pct)
    }
    /// Mean error of the true tip, %.
    #[getter]
    fn mean_error_pct(&self) -> Option<f64> {
        self.outcome.report.tracked.map(|s| s.mean_pct)
    }
    /// Largest error of the estimated tip (shape sensing), %.
    #[getter]
    fn max_error_est_pct(&self) -> f64 {
        self.outcome.report.estimated.max_pct
    }
    /// Mean error of the estimated tip, %.
    #[getter]
    fn mean_error_est_pct(&self) -> f64 {
        self.outcome.report.estimated.mean_pct
    }
    /// Drawing points.
    #[getter]
    fn points(&self) -> usize {
        self.outcome.report.points
    }
    /// Control cycles run.
    #[getter]
    fn cycles(&self) -> u64 {
        self.outcome.report.cycles
    }
    /// Plant time of the run, s.
    #[getter]
    fn plant_time_s(&self) -> f64 {
        self.outcome.report.plant_time_s
    }
    /// Largest tension tracking error, N.
    #[getter]
    fn max_tension_error_n(&self) -> f64 {
        self.outcome.report.max_tension_error_n
    }
    /// Cycles whose FK failed.
    #[getter]
    fn fk_failures(&self) -> u64 {
        self.outcome.report.fk_failures
    }
    /// The load on the plant, g.
    #[getter]
    fn true_load_g(&self) -> f64 {
        self.outcome.true_load_g
    }
    /// The load the controller used, g.
    #[getter]
    fn believed_load_g(&self) -> f64 {
        self.outcome.believed_load_g
    }
    /// The plant's noise seed.
    #[getter]
    fn seed(&self) -> u64 {
        self.seed
    }
    /// The run log path, or None.
    #[getter]
    fn log(&self) -> Option<String> {
        self.outcome
            .report
            .log
            .as_ref()
            .map(|p| p.display().to_string())
    }

    /// Everything as a dict with the keys of `smarod track --json` (plus `seed`).
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let d = py
            .import("json")?
            .call_method1("loads", (self.outcome.json().to_string(),))?;
        d.set_item("seed", self.seed)?;
        Ok(d)
    }

    fn __repr__(&self) -> String {
        format!(
            "TrackReport({} {}: max {} % true, {:.3} % estimated, {} cycles)",
            self.outcome.report.trajectory,
            smarod_controller::track::status_str(self.outcome.report.status),
            self.max_error_pct()
                .map_or("-".to_string(), |v| format!("{v:.3}")),
            self.max_error_est_pct(),
            self.outcome.report.cycles
        )
    }
}

fn controller_of(name: &str) -> PyResult<ControllerKind> {
    match name {
        "rbf" => Ok(ControllerKind::Rbf),
        "pid" => Ok(ControllerKind::Pid),
        _ => Err(bad_input(format!(
            "controller '{name}': expected 'rbf' or 'pid'"
        ))),
    }
}

fn correction_of(name: &str) -> PyResult<CorrectionKind> {
    match name {
        "off" => Ok(CorrectionKind::Off),
        "estimated" => Ok(CorrectionKind::Estimated),
        "tracked" => Ok(CorrectionKind::Tracked),
        _ => Err(bad_input(format!(
            "correction '{name}': expected 'off', 'estimated' or 'tracked'"
        ))),
    }
}

fn shakedown_of(name: &str) -> PyResult<ShakedownChoice> {
    match name {
        "auto" => Ok(ShakedownChoice::Auto),
        "on" => Ok(ShakedownChoice::On),
        "off" => Ok(ShakedownChoice::Off),
        _ => Err(bad_input(format!(
            "shakedown '{name}': expected 'auto', 'on' or 'off'"
        ))),
    }
}

/// Tracks a drawing on the simulated plant: `smarod track` as a function.
///
/// `plant_config`: None (the default plant), a dict of dotted overrides on the default plant
/// TOML (`{"thermal.ambient_c": 30}`; an unknown key is a ValueError), or a TOML file path.
/// `robot`: the controller's model (default `Robot.paper()`). The other options are the CLI's
/// flags with underscores; `log=None` writes no run log. The GIL is released while it runs.
#[pyfunction]
#[pyo3(signature = (
    trajectory, plant_config=None, robot=None, seed=0, *, load_g=0.0, assume_load_g=None,
    adapt=false, controller="rbf", max_speed_mm_s=None, ease_in_mm=None, corner_dwell_s=None,
    pretension_n=None, correction="off", correction_gain_per_s=None, calibrate=true, mu=None,
    log=None, shakedown="auto", load_profile=None, online_load=false, told_load_profile=false,
    spring_stiffness_n_per_m=None
))]
#[allow(clippy::too_many_arguments)]
pub fn track(
    py: Python<'_>,
    trajectory: String,
    plant_config: Option<&Bound<'_, PyAny>>,
    robot: Option<PyRef<'_, PyRobot>>,
    seed: u64,
    load_g: f64,
    assume_load_g: Option<f64>,
    adapt: bool,
    controller: &str,
    max_speed_mm_s: Option<f64>,
    ease_in_mm: Option<f64>,
    corner_dwell_s: Option<f64>,
    pretension_n: Option<f64>,
    correction: &str,
    correction_gain_per_s: Option<f64>,
    calibrate: bool,
    mu: Option<f64>,
    log: Option<std::path::PathBuf>,
    shakedown: &str,
    load_profile: Option<String>,
    online_load: bool,
    told_load_profile: bool,
    spring_stiffness_n_per_m: Option<f64>,
) -> PyResult<PyTrackReport> {
    let load_belief = LoadBelief::from_flags(online_load, told_load_profile).map_err(job_err)?;
    let d = TrackOptions::default();
    let options = TrackOptions {
        trajectory,
        robot: robot.map_or(d.robot, |r| r.inner),
        mu,
        load_g,
        assume_load_g,
        adapt,
        controller: controller_of(controller)?,
        max_speed_mm_s: max_speed_mm_s.unwrap_or(d.max_speed_mm_s),
        ease_in_mm: ease_in_mm.unwrap_or(d.ease_in_mm),
        corner_dwell_s: corner_dwell_s.unwrap_or(d.corner_dwell_s),
        pretension_n: pretension_n.unwrap_or(d.pretension_n),
        correction: correction_of(correction)?,
        correction_gain_per_s: correction_gain_per_s.unwrap_or(d.correction_gain_per_s),
        calibrate,
        shakedown: shakedown_of(shakedown)?,
        log: log.map_or(LogChoice::Off, LogChoice::File),
        load_profile,
        load_belief,
        spring_stiffness_n_per_m,
        ..d
    };
    let plant = plant_of(plant_config)?;
    let outcome = py
        .detach(|| smarod_jobs::track_simulated(&options, &plant, seed, &mut Default::default()))
        .map_err(job_err)?;
    Ok(PyTrackReport { outcome, seed })
}

/// The result of `smarod.weigh`: the keys of `smarod weigh --json`.
#[pyclass(frozen, name = "WeighReport", module = "smarod")]
#[derive(Debug)]
pub struct PyWeighReport {
    outcome: WeighOutcome,
    seed: u64,
}

#[pymethods]
impl PyWeighReport {
    /// `ok`, `over_range`, `unexplained` or `not_observable` (of the first load).
    #[getter]
    fn status(&self) -> &'static str {
        self.outcome.first().verdict.status.name()
    }
    /// Estimated load, g (None unless `ok`).
    #[getter]
    fn estimated_load_g(&self) -> Option<f64> {
        self.outcome
            .first()
            .verdict
            .estimate
            .map(|e| e.estimated_load_kg * 1e3)
    }
    /// 1σ uncertainty, g.
    #[getter]
    fn uncertainty_g(&self) -> Option<f64> {
        self.outcome
            .first()
            .verdict
            .estimate
            .map(|e| e.uncertainty_kg * 1e3)
    }
    /// Estimate − truth, g.
    #[getter]
    fn error_g(&self) -> Option<f64> {
        self.estimated_load_g()
            .map(|e| e - self.outcome.first().load_g)
    }
    /// Everything as a dict with the keys of `smarod weigh --json`.
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let text = self.outcome.json("simulation", Some(self.seed)).to_string();
        py.import("json")?.call_method1("loads", (text,))
    }

    fn __repr__(&self) -> String {
        format!(
            "WeighReport({}: {} g, true {} g)",
            self.status(),
            self.estimated_load_g()
                .map_or("-".to_string(), |v| format!("{v:.3}")),
            self.outcome.first().load_g
        )
    }
}

/// Weighs `load_g` (a number, or a list weighed in order on one plant) on the simulated plant:
/// `smarod weigh` as a function (GIL released).
#[pyfunction]
#[pyo3(signature = (
    load_g=None, plant_config=None, seed=0, *, settle_s=None, record_s=None, warm_up_s=None,
    shakedown_g=None, scale_g=None, scale_passes=None, duties=None, bend_n=None, observation="auto"
))]
#[allow(clippy::too_many_arguments)]
pub fn weigh(
    py: Python<'_>,
    load_g: Option<&Bound<'_, PyAny>>,
    plant_config: Option<&Bound<'_, PyAny>>,
    seed: u64,
    settle_s: Option<f64>,
    record_s: Option<f64>,
    warm_up_s: Option<f64>,
    shakedown_g: Option<f64>,
    scale_g: Option<Vec<f64>>,
    scale_passes: Option<usize>,
    duties: Option<[f64; 3]>,
    bend_n: Option<f64>,
    observation: &str,
) -> PyResult<PyWeighReport> {
    let d = WeighOptions::default();
    let loads: Vec<f64> = match load_g {
        None => vec![d.load_g],
        Some(v) => match v.extract::<f64>() {
            Ok(x) => vec![x],
            Err(_) => v.extract::<Vec<f64>>()?,
        },
    };
    let Some((&first, more)) = loads.split_first() else {
        return Err(bad_input("load_g: an empty list".into()));
    };
    let options = WeighOptions {
        load_g: first,
        more_loads_g: more.to_vec(),
        scale_g: scale_g.unwrap_or(d.scale_g.clone()),
        scale_passes: scale_passes.unwrap_or(d.scale_passes),
        pose: match (duties, bend_n) {
            (Some(_), Some(_)) => {
                return Err(bad_input(
                    "duties and bend_n: give one (fixed duties, or the bend tension to find)"
                        .into(),
                ));
            }
            (Some(d), None) => smarod_jobs::WeighPose::Duties(d),
            (None, Some(b)) => smarod_jobs::WeighPose::Bend(smarod_jobs::BendTarget {
                bend_n: b,
                slack_duty: smarod_jobs::DEFAULT_SLACK_DUTY,
            }),
            (None, None) => d.pose,
        },
        shakedown_g: shakedown_g.unwrap_or(d.shakedown_g),
        warm_up_s: warm_up_s.unwrap_or(d.warm_up_s),
        settle_s: settle_s.unwrap_or(d.settle_s),
        record_s: record_s.unwrap_or(d.record_s),
        observation: match observation {
            "auto" => Observation::Auto,
            "tensions" => Observation::Tensions,
            "tracker" => Observation::Tracker,
            _ => {
                return Err(bad_input(format!(
                    "observation '{observation}': expected auto, tensions or tracker"
                )));
            }
        },
        ..d
    };
    let plant = plant_of(plant_config)?;
    let outcome = py
        .detach(|| smarod_jobs::weigh_simulated(&options, &plant, seed, None))
        .map_err(job_err)?;
    Ok(PyWeighReport { outcome, seed })
}

/// The paper's workflow as one task, on a fresh simulated plant with `seed` (as
/// `smarod task pick-and-track --json`): the robot identified unloaded on the simulator unless
/// `robot` gives it, an `object_g` object gripped by the suction pump (hidden from the
/// controller), weighed from the tensions alone, `trajectory` tracked carrying it, released.
/// `load_profile` is carried besides the object during the drawing (starting at 0 g), with
/// `online_load`, `told_load_profile` and `spring_stiffness_n_per_m` as on [`track`].
/// Returns the CLI's JSON object as a dict.
#[pyfunction]
#[pyo3(signature = (
    trajectory="square", object_g=20.0, plant_config=None, robot=None, seed=0, *,
    shakedown="auto", load_profile=None, online_load=false, told_load_profile=false,
    spring_stiffness_n_per_m=None
))]
#[allow(clippy::too_many_arguments)]
pub fn pick_and_track<'py>(
    py: Python<'py>,
    trajectory: &str,
    object_g: f64,
    plant_config: Option<&Bound<'py, PyAny>>,
    robot: Option<PyRef<'py, PyRobot>>,
    seed: u64,
    shakedown: &str,
    load_profile: Option<String>,
    online_load: bool,
    told_load_profile: bool,
    spring_stiffness_n_per_m: Option<f64>,
) -> PyResult<Bound<'py, PyAny>> {
    let options = TrackOptions {
        trajectory: trajectory.to_string(),
        log: LogChoice::Off,
        shakedown: shakedown_of(shakedown)?,
        load_profile,
        load_belief: LoadBelief::from_flags(online_load, told_load_profile).map_err(job_err)?,
        spring_stiffness_n_per_m,
        ..TrackOptions::default()
    };
    let identified = robot.map(|r| r.inner);
    let plant = plant_of(plant_config)?;
    let outcome = py
        .detach(|| {
            smarod_jobs::pick_and_track_simulated(
                &options,
                identified,
                object_g,
                &plant,
                seed,
                &mut Default::default(),
            )
        })
        .map_err(job_err)?;
    let text = outcome.json(seed).to_string();
    py.import("json")?.call_method1("loads", (text,))
}

/// A scene file for a task: its path, read and checked as the CLI's `--scene`.
fn scene_of(scene: &Bound<'_, PyAny>) -> PyResult<smarod_jobs::scene::Scene> {
    let path: std::path::PathBuf = scene.extract()?;
    smarod_jobs::scene::Scene::load(&path)
        .map_err(|e| bad_input(format!("scene {}: {e}", path.display())))
}

/// `smarod task pick-and-place --scene S --json` as a dict (Figure 11A): the scene's first
/// robot identifies itself, grips and weighs the object, carries it on a clear path to the
/// target (simulated plant). `seed`: the plant's (default: the scene's).
#[pyfunction]
#[pyo3(signature = (scene, seed=None, *, max_speed_mm_s=0.8))]
pub fn pick_and_place<'py>(
    py: Python<'py>,
    scene: &Bound<'py, PyAny>,
    seed: Option<u64>,
    max_speed_mm_s: f64,
) -> PyResult<Bound<'py, PyAny>> {
    let scene = scene_of(scene)?;
    let options = smarod_jobs::PlaceOptions {
        seed,
        max_speed_mm_s,
        ..smarod_jobs::PlaceOptions::default()
    };
    let outcome = py
        .detach(|| smarod_jobs::pick_and_place_simulated(&scene, &options, &mut Default::default()))
        .map_err(job_err)?;
    let text = outcome.json().to_string();
    py.import("json")?.call_method1("loads", (text,))
}

/// `smarod task handover --scene S --json` as a dict (Figure 11B): robot a picks, weighs and
/// brings the object, robot b takes it, the handover confirmed from both robots' tensions, b
/// places it (two simulated plants). `seed`: robot i gets `seed + i` (default: the scene's).
/// A handover that failed is a dict with `success` false and `failure` saying why.
#[pyfunction]
#[pyo3(signature = (scene, seed=None, *, max_speed_mm_s=0.8))]
pub fn handover<'py>(
    py: Python<'py>,
    scene: &Bound<'py, PyAny>,
    seed: Option<u64>,
    max_speed_mm_s: f64,
) -> PyResult<Bound<'py, PyAny>> {
    let scene = scene_of(scene)?;
    let options = smarod_jobs::HandoverOptions {
        seed,
        max_speed_mm_s,
        ..smarod_jobs::HandoverOptions::default()
    };
    let outcome = py
        .detach(|| smarod_jobs::handover_simulated(&scene, &options, &mut Default::default()))
        .map_err(job_err)?;
    let text = outcome.json().to_string();
    py.import("json")?.call_method1("loads", (text,))
}
