//! `smarod.SimPlant`: the simulated robot (three SMA springs, load cells, the true rod) for
//! people who write their own controllers in Python. Same plant as `smarod track` uses.

use std::sync::{Mutex, MutexGuard};

use numpy::PyArray1;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use smarod_controller::{Hardware, Measurement};
use smarod_sim_plant::{DEFAULT_TOML, PlantConfig, PlantError, SimPlant};

use crate::errors::{SolveError, bad_input};
use crate::robot::{G_PER_KG, KG_PER_G, MM_PER_M};

fn plant_err(e: PlantError) -> PyErr {
    match e {
        PlantError::Rod { .. } => SolveError::new_err(e.to_string()),
        _ => bad_input(e.to_string()),
    }
}

fn mm(v: [f64; 3]) -> [f64; 3] {
    v.map(|x| x * MM_PER_M)
}

/// A plant configuration from `None` (the default), TOML text, or a dict of TOML tables.
fn config_of(config: Option<&Bound<'_, PyAny>>) -> PyResult<PlantConfig> {
    let Some(c) = config else {
        return Ok(PlantConfig::default());
    };
    if let Ok(text) = c.extract::<String>() {
        return PlantConfig::from_toml(&text).map_err(plant_err);
    }
    if c.cast::<PyDict>().is_ok() {
        // A dict goes through JSON: same keys and defaults as the TOML file.
        let json: String = c
            .py()
            .import("json")?
            .call_method1("dumps", (c,))?
            .extract()?;
        let config: PlantConfig =
            serde_json::from_str(&json).map_err(|e| bad_input(format!("plant config: {e}")))?;
        config.validate().map_err(plant_err)?;
        return Ok(config);
    }
    Err(bad_input(
        "config must be None, TOML text or a dict of TOML tables".into(),
    ))
}

/// One reading of the simulated robot, as the controller sees it.
#[pyclass(frozen, name = "Measurement", module = "smarod")]
#[derive(Debug)]
pub struct PyMeasurement {
    m: Measurement,
}

#[pymethods]
impl PyMeasurement {
    /// Simulated time of the reading, s.
    #[getter]
    fn time_s(&self) -> f64 {
        self.m.time_s
    }
    /// Load-cell tensions (3,), N.
    #[getter]
    fn tensions_n<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.m.tensions_n)
    }
    /// Status flags (bits of the firmware's telemetry).
    #[getter]
    fn status(&self) -> u16 {
        self.m.status.0
    }
    /// Tip from the simulated external tracker (3,), mm, or None without a tracker.
    #[getter]
    fn tracked_tip_mm<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray1<f64>>> {
        self.m
            .tracked_tip_m
            .map(|t| PyArray1::from_slice(py, &mm(t)))
    }
    fn __repr__(&self) -> String {
        let t = self.m.tensions_n;
        format!(
            "Measurement(time_s={:.3}, tensions_n=[{:.4}, {:.4}, {:.4}])",
            self.m.time_s, t[0], t[1], t[2]
        )
    }
}

/// The simulated robot: SMA springs heated by PWM, HX711 load cells, the true Cosserat rod.
/// Time is simulated: `step` advances it by `dt_s` and returns the new reading.
#[pyclass(frozen, name = "SimPlant", module = "smarod")]
#[derive(Debug)]
pub struct PySimPlant {
    plant: Mutex<SimPlant>,
}

impl PySimPlant {
    fn lock(&self) -> PyResult<MutexGuard<'_, SimPlant>> {
        self.plant
            .lock()
            .map_err(|_| SolveError::new_err("the plant failed in another thread"))
    }
}

#[pymethods]
impl PySimPlant {
    /// A plant for `config` (None: the default; TOML text; or a dict of TOML tables) with its
    /// noise from `seed`. The same seed gives the same run, bit for bit.
    #[new]
    #[pyo3(signature = (config=None, seed=0))]
    fn new(config: Option<&Bound<'_, PyAny>>, seed: u64) -> PyResult<Self> {
        let plant = SimPlant::new(config_of(config)?, seed).map_err(plant_err)?;
        Ok(PySimPlant {
            plant: Mutex::new(plant),
        })
    }

    /// The default configuration, as commented TOML.
    #[staticmethod]
    fn default_config() -> &'static str {
        DEFAULT_TOML
    }

    /// This plant's configuration as TOML.
    fn config(&self) -> PyResult<String> {
        self.lock()?.config().to_toml().map_err(plant_err)
    }

    /// Applies the PWM `duties` (3 values in [0, 1]), advances the simulation by `dt_s`
    /// seconds and returns the reading at the new time.
    #[pyo3(signature = (duties, dt_s=0.02))]
    fn step(&self, duties: [f64; 3], dt_s: f64) -> PyResult<PyMeasurement> {
        if !(dt_s.is_finite() && dt_s > 0.0 && dt_s <= 10.0) {
            return Err(bad_input(format!("dt_s = {dt_s} s must lie in (0, 10] s")));
        }
        let mut plant = self.lock()?;
        plant.set_duties(duties).map_err(plant_err)?;
        let until = plant.now_s() + dt_s;
        plant.wait_until(until).map_err(plant_err)?;
        let m = plant.read().map_err(plant_err)?;
        Ok(PyMeasurement { m })
    }

    /// The latest reading, without advancing time.
    fn read(&self) -> PyResult<PyMeasurement> {
        let m = self.lock()?.read().map_err(plant_err)?;
        Ok(PyMeasurement { m })
    }

    /// Simulated time, s.
    #[getter]
    fn time_s(&self) -> PyResult<f64> {
        Ok(self.lock()?.now_s())
    }

    /// Sets the mass carried at the tip, g.
    fn set_load_g(&self, load_g: f64) -> PyResult<()> {
        let max_g = smarod_sim_plant::plant::MAX_LOAD_KG * G_PER_KG;
        if !(load_g.is_finite() && (0.0..=max_g).contains(&load_g)) {
            return Err(bad_input(format!(
                "load_g = {load_g} g is out of range: [0, {max_g}] g"
            )));
        }
        self.lock()?
            .set_load_kg(load_g * KG_PER_G)
            .map_err(plant_err)
    }

    /// Switches the suction pump.
    fn set_pump(&self, on: bool) -> PyResult<()> {
        self.lock()?.set_pump(on).map_err(plant_err)
    }

    /// Tares the load cells.
    fn tare(&self) -> PyResult<()> {
        self.lock()?.tare().map_err(plant_err)
    }

    /// What only the simulator knows: temperatures, martensite fractions, true forces,
    /// stretches, tendon lengths, the true tip (mm), load (g), limits.
    fn state<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let s = self.lock()?.state();
        let d = PyDict::new(py);
        d.set_item("time_s", s.time_s)?;
        d.set_item(
            "temperatures_c",
            PyArray1::from_slice(py, &s.temperatures_c),
        )?;
        d.set_item("fractions", PyArray1::from_slice(py, &s.fractions))?;
        d.set_item("forces_n", PyArray1::from_slice(py, &s.forces_n))?;
        d.set_item("stretches_mm", PyArray1::from_slice(py, &mm(s.stretches_m)))?;
        d.set_item(
            "tendon_lengths_mm",
            PyArray1::from_slice(py, &mm(s.tendon_lengths_m)),
        )?;
        d.set_item("tip_mm", PyArray1::from_slice(py, &mm(s.tip_m)))?;
        d.set_item("duties", PyArray1::from_slice(py, &s.duties))?;
        d.set_item("load_g", s.load_kg * G_PER_KG)?;
        d.set_item("pump_on", s.pump_on)?;
        d.set_item("at_force_limit", s.at_force_limit.to_vec())?;
        d.set_item("at_stretch_limit", s.at_stretch_limit.to_vec())?;
        d.set_item("rod_solves", s.rod_solves)?;
        d.set_item("rod_failures", s.rod_failures)?;
        Ok(d)
    }

    fn __repr__(&self) -> PyResult<String> {
        Ok(format!("SimPlant(time_s={:.3})", self.lock()?.now_s()))
    }
}
