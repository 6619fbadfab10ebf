//! The weighing job (`smarod weigh`, `smarod.weigh`): the carried mass from the tensions
//! before and after a grasp at constant heating, after an optional stiffness calibration with
//! a known mass.

use smarod_controller::Hardware;
use smarod_cosserat::{Gravity, Robot};
use smarod_estimation::routine::{GraspRecord, WeighRoutine, record_grasp};
use smarod_estimation::weigh::{
    MotionRule, ObservationChoice, WeighConfig, WeighError, WeighEstimate, calibrate_stiffness,
    estimate_load,
};
use smarod_sim_plant::SimPlant;

use crate::track::Weighing;
use crate::{Guarded, JobError, JobResult, PlantSpec, in_range, limits, positive_up_to};

/// Evidence the estimator uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Observation {
    /// Tensions and the tracker when the measurements have a tracked tip.
    #[default]
    Auto,
    /// Tension changes through the spring stiffness only.
    Tensions,
    /// The tracked tip only.
    Tracker,
    /// Both.
    Both,
}

/// Friction direction rule of the model.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum FrictionRule {
    /// By the tendon's sliding direction (physical).
    #[default]
    Sliding,
    /// By the sign of the tension change.
    Tension,
}

/// Everything a weighing takes besides the plant and the seed, in the CLI's units.
#[derive(Debug, Clone, PartialEq)]
pub struct WeighOptions {
    /// Simulation: grams put on the tip after the first recording (hidden from the estimator).
    pub load_g: f64,
    /// The estimator's model of the robot.
    pub robot: Robot,
    /// Spring stiffness at constant heating, N/m, and where it comes from (`robot file`, the
    /// CLI flag); `None` calibrates it with `calibration_g`.
    pub spring_stiffness: Option<(f64, String)>,
    /// Known mass for the stiffness calibration, g.
    pub calibration_g: f64,
    /// Constant duties that bend the robot for weighing.
    pub duties: [f64; 3],
    /// Mass put on and taken off once first (SMA shakedown), g; 0 skips it.
    pub shakedown_g: f64,
    /// Settling time after each load change, s (the heating settles for 4×).
    pub settle_s: f64,
    /// Averaging window of each recording, s.
    pub record_s: f64,
    /// Friction direction rule of the model.
    pub friction_rule: FrictionRule,
    /// Evidence to use.
    pub observation: Observation,
    /// Gravity direction, base frame.
    pub gravity: Gravity,
}

impl Default for WeighOptions {
    fn default() -> Self {
        Self {
            load_g: 20.0,
            robot: Robot::paper(),
            spring_stiffness: None,
            calibration_g: 50.0,
            duties: [0.45, 0.15, 0.15],
            shakedown_g: 100.0,
            // The simulated springs drift for minutes after a load comes off: 60 s left 7 g of
            // drift, 200 s 0.03 g.
            settle_s: 200.0,
            record_s: 10.0,
            friction_rule: FrictionRule::Sliding,
            observation: Observation::Auto,
            gravity: Gravity::HANGING,
        }
    }
}

/// How the weighing ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WeighStatus {
    /// An estimate.
    Ok,
    /// The load is above what the estimator may report.
    OverRange,
    /// The model does not explain the change.
    Unexplained,
    /// The pose does not show the load.
    NotObservable,
}

impl WeighStatus {
    /// The name the CLI and Python report.
    pub fn name(self) -> &'static str {
        match self {
            WeighStatus::Ok => "ok",
            WeighStatus::OverRange => "over_range",
            WeighStatus::Unexplained => "unexplained",
            WeighStatus::NotObservable => "not_observable",
        }
    }
}

/// The result of a weighing.
#[derive(Debug, Clone, PartialEq)]
pub struct WeighOutcome {
    /// How it ended.
    pub status: WeighStatus,
    /// Why there is no estimate, when there is none.
    pub message: Option<String>,
    /// The estimate, when there is one.
    pub estimate: Option<WeighEstimate>,
    /// The two recordings (before and after the grasp).
    pub record: GraspRecord,
    /// Spring stiffness used, N/m.
    pub stiffness_n_per_m: [f64; 3],
    /// Where it came from (`calibrated`, `robot file`, …).
    pub stiffness_source: String,
    /// Its 1σ uncertainty when calibrated, N/m.
    pub stiffness_uncertainty_n_per_m: Option<[f64; 3]>,
    /// The estimator's settings (noise from the recordings).
    pub config: WeighConfig,
}

fn hw_err<H: Hardware>(hw: &Guarded<'_, H>, e: impl std::fmt::Display) -> JobError {
    if hw.stopped() {
        JobError::Stopped
    } else {
        JobError::Runtime(e.to_string())
    }
}

/// Checked routine settings.
struct Plan {
    routine: WeighRoutine,
    base: WeighConfig,
    shakedown_kg: f64,
    calibration_kg: f64,
    choice: ObservationChoice,
}

fn plan(options: &WeighOptions, load_checked: bool) -> JobResult<Plan> {
    // The estimator reports up to its range; heavier loads only make the plant's rod slow.
    let max_g = WeighConfig::default().max_load_kg * 1e3 * 2.0;
    if load_checked {
        in_range("load_g", options.load_g, 0.0, max_g, "g")?;
    }
    positive_up_to("calibration_g", options.calibration_g, max_g, "g")?;
    if let Some((k, _)) = &options.spring_stiffness {
        if !(k.is_finite() && *k > 0.0) {
            return Err(JobError::bad(
                "spring_stiffness_n_per_m",
                format!("{k} is out of range: must be finite and > 0"),
            ));
        }
    }
    for (i, d) in options.duties.iter().enumerate() {
        if !(d.is_finite() && (0.0..=1.0).contains(d)) {
            return Err(JobError::bad(
                "duties",
                format!(
                    "duty {d} of spring {} is out of range: must be within 0..=1",
                    i + 1
                ),
            ));
        }
    }
    positive_up_to("settle_s", options.settle_s, 3600.0, "s")?;
    positive_up_to("record_s", options.record_s, 3600.0, "s")?;
    in_range("shakedown_g", options.shakedown_g, 0.0, max_g, "g")?;
    let routine = WeighRoutine {
        duties: options.duties,
        settle_heating_s: options.settle_s.max(1.0) * 4.0,
        settle_load_s: options.settle_s,
        record_s: options.record_s,
        ..WeighRoutine::default()
    };
    // Heating, shakedown, calibration grasp, weighing grasp.
    let grasp_s = 2.0 * (routine.settle_load_s + routine.record_s);
    let plant_time_s = routine.settle_heating_s + routine.settle_load_s + 2.0 * grasp_s;
    if plant_time_s > limits::MAX_PLANT_TIME_S {
        return Err(JobError::bad(
            "settle_s",
            format!(
                "{}: the weighing would take {plant_time_s:.0} s of plant time (limit {} s)",
                options.settle_s,
                limits::MAX_PLANT_TIME_S
            ),
        ));
    }
    Ok(Plan {
        routine,
        base: WeighConfig {
            gravity: options.gravity,
            motion: match options.friction_rule {
                FrictionRule::Sliding => MotionRule::Auto,
                FrictionRule::Tension => MotionRule::TensionRise,
            },
            ..WeighConfig::default()
        },
        shakedown_kg: options.shakedown_g * 1e-3,
        calibration_kg: options.calibration_g * 1e-3,
        choice: match options.observation {
            Observation::Auto => ObservationChoice::Auto,
            Observation::Tensions => ObservationChoice::Tensions,
            Observation::Tracker => ObservationChoice::Tracker,
            Observation::Both => ObservationChoice::Both,
        },
    })
}

/// The estimator's noise from what the recordings measured (standard errors of the means).
fn noise_config(base: WeighConfig, r: &GraspRecord) -> WeighConfig {
    WeighConfig {
        tension_noise_n: r
            .before
            .tension_noise_of_mean_n()
            .max(r.after.tension_noise_of_mean_n())
            .max(1e-6),
        tracker_noise_m: r
            .before
            .tracker_noise_of_mean_m()
            .max(r.after.tracker_noise_of_mean_m())
            .max(1e-7),
        ..base
    }
}

#[derive(Debug, thiserror::Error)]
#[error("{0}")]
struct Place(String);

/// The routine over any backend: bend and settle, shakedown, optional stiffness calibration
/// with a known mass, then the weighing proper. `place(hw, kg)` puts `kg` on the tip (0
/// removes it, NaN: the unknown object).
fn weigh_core<H: Hardware>(
    hw: &mut Guarded<'_, H>,
    robot: &Robot,
    plan: &Plan,
    stiffness: Option<(f64, String)>,
    load_kg: f64,
    place: &mut dyn FnMut(&mut H, f64) -> Result<(), String>,
) -> JobResult<WeighOutcome> {
    let routine = plan.routine;
    let mut put = |hw: &mut Guarded<'_, H>, kg: f64| -> Result<(), String> {
        if hw.stopped() {
            return Err("stopped".into());
        }
        place(hw.inner(), kg)
    };
    // Bend at constant heating and let the springs settle.
    hw.set_duties(routine.duties).map_err(|e| hw_err(hw, e))?;
    let t = hw.now_s() + routine.settle_heating_s;
    hw.wait_until(t).map_err(|e| hw_err(hw, e))?;
    // Shakedown: the first loading of an SMA spring at constant heating also transforms
    // (the stress shift makes it yield); after one heavier load the springs answer elastically
    // to anything lighter.
    if plan.shakedown_kg > 0.0 {
        put(hw, plan.shakedown_kg).map_err(|e| hw_err(hw, e))?;
        let t = hw.now_s() + routine.settle_load_s;
        hw.wait_until(t).map_err(|e| hw_err(hw, e))?;
        put(hw, 0.0).map_err(|e| hw_err(hw, e))?;
    }
    let settled = WeighRoutine {
        settle_heating_s: routine.settle_load_s,
        ..routine
    };
    let (k, source, k_sigma) = match stiffness {
        Some((k, source)) => ([k; 3], source, None),
        None => {
            let cal = record_grasp(hw, &settled, |hw: &mut Guarded<'_, H>| {
                put(hw, plan.calibration_kg).map_err(Place)
            })
            .map_err(|e| hw_err(hw, e))?;
            let config = noise_config(plan.base, &cal);
            let c = calibrate_stiffness(
                robot,
                &config,
                &cal.before.snapshot,
                &cal.after.snapshot,
                plan.calibration_kg,
            )
            .map_err(|e| {
                JobError::Runtime(format!(
                    "stiffness calibration with {} g: {e}",
                    plan.calibration_kg * 1e3
                ))
            })?;
            put(hw, 0.0).map_err(|e| hw_err(hw, e))?;
            (
                c.stiffness_n_per_m,
                "calibrated".to_string(),
                Some(c.uncertainty_n_per_m),
            )
        }
    };
    let record = record_grasp(hw, &settled, |hw: &mut Guarded<'_, H>| {
        put(hw, load_kg).map_err(Place)
    })
    .map_err(|e| hw_err(hw, e))?;
    let config = WeighConfig {
        spring_stiffness_n_per_m: k,
        ..noise_config(plan.base, &record)
    };
    let result = estimate_load(
        robot,
        &config,
        &record.before.snapshot,
        &record.after.snapshot,
        plan.choice,
    );
    let (status, message, estimate) = match result {
        Ok(e) => (WeighStatus::Ok, None, Some(e)),
        Err(e @ WeighError::OverRange { .. }) => {
            (WeighStatus::OverRange, Some(e.to_string()), None)
        }
        Err(e @ WeighError::Unexplained { .. }) => {
            (WeighStatus::Unexplained, Some(e.to_string()), None)
        }
        Err(e @ WeighError::NotObservable { .. }) => {
            (WeighStatus::NotObservable, Some(e.to_string()), None)
        }
        Err(e) => return Err(JobError::Runtime(e.to_string())),
    };
    Ok(WeighOutcome {
        status,
        message,
        estimate,
        record,
        stiffness_n_per_m: k,
        stiffness_source: source,
        stiffness_uncertainty_n_per_m: k_sigma,
        config,
    })
}

/// Weighs `options.load_g` on a fresh simulated plant with `seed`.
pub fn weigh_simulated(
    options: &WeighOptions,
    plant: &PlantSpec,
    seed: u64,
    stop: Option<std::sync::Arc<std::sync::atomic::AtomicBool>>,
) -> JobResult<WeighOutcome> {
    let plan = plan(options, true)?;
    let mut sim = plant.plant(seed)?;
    let mut hw = Guarded::new(&mut sim, stop);
    let mut place = |p: &mut SimPlant, kg: f64| p.set_load_kg(kg).map_err(|e| e.to_string());
    weigh_core(
        &mut hw,
        &options.robot,
        &plan,
        options.spring_stiffness.clone(),
        options.load_g * 1e-3,
        &mut place,
    )
}

/// Weighs on a hardware (the robot, the twin); `place(hw, kg)` puts `kg` on the tip (0:
/// remove it). The object weighed is `object_kg`, or with `None` an unknown one (`place` gets
/// NaN: ask the operator). `options.load_g` is not used.
pub fn weigh_on_hardware<H: Hardware>(
    options: &WeighOptions,
    hardware: &mut H,
    stop: Option<std::sync::Arc<std::sync::atomic::AtomicBool>>,
    object_kg: Option<f64>,
    mut place: impl FnMut(&mut H, f64) -> Result<(), String>,
) -> JobResult<WeighOutcome> {
    let plan = plan(options, false)?;
    let mut hw = Guarded::new(hardware, stop);
    weigh_core(
        &mut hw,
        &options.robot,
        &plan,
        options.spring_stiffness.clone(),
        object_kg.unwrap_or(f64::NAN),
        &mut place,
    )
}

/// The weighing of `track --adapt`: the default routine (no known stiffness) on a simulated
/// plant carrying nothing yet. Puts `load_kg` on and returns the estimate (kg, ≥ 0). The load
/// and the heating stay on.
pub(crate) fn weigh_for_adapt(
    hw: &mut Guarded<'_, SimPlant>,
    robot: &Robot,
    gravity: Gravity,
    load_kg: f64,
) -> JobResult<(f64, Weighing)> {
    let options = WeighOptions {
        gravity,
        ..WeighOptions::default()
    };
    let plan = plan(&options, false)?;
    let mut place = |p: &mut SimPlant, kg: f64| p.set_load_kg(kg).map_err(|e| e.to_string());
    let o = weigh_core(hw, robot, &plan, None, load_kg, &mut place)?;
    let est = o.estimate.ok_or_else(|| {
        JobError::Runtime(format!(
            "adapt: weighing gave no load: {}",
            o.message.unwrap_or_default()
        ))
    })?;
    Ok((
        est.estimated_load_kg.max(0.0),
        Weighing {
            estimated_load_g: est.estimated_load_kg * 1e3,
            uncertainty_g: est.uncertainty_kg * 1e3,
            observation: est.observation.name(),
        },
    ))
}
