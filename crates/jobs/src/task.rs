//! The paper's workflow as one task (its Figures 10 and 11A): identify unloaded, grip an
//! unknown object with the pump, weigh it from the tensions, track carrying it, release.

use serde_json::json;
use smarod_controller::Hardware;
use smarod_controller::log::RunStatus;
use smarod_controller::tension::Shakedown;
use smarod_cosserat::Robot;
use smarod_sim_plant::load_profile::LoadProfile;

use crate::plant::{PlantRod, plant_error};
use crate::track::{
    TrackHooks, TrackOptions, TrackOutcome, calibration_json, controllers, logged_fault,
    pre_run_calibration, prepare, run_config, run_identified, shake,
};
use crate::{Guarded, JobError, JobResult, PlantSpec, in_range, with_onsets};

/// What [`pick_and_track_simulated`] did and found.
#[derive(Debug, Clone, PartialEq)]
pub struct TaskOutcome {
    /// The tracking run, carrying the object (its `weighing` is the pick's; its `calibration`
    /// the identification run unloaded first, `None` when the robot was given).
    pub track: TrackOutcome,
    /// The object the pump gripped, g (on the plant only; the controller never sees it).
    pub object_g: f64,
    /// What the tensions-only weighing found, g, and its 1σ.
    pub weighed_g: f64,
    /// 1σ of `weighed_g`, g.
    pub weighed_sigma_g: f64,
}

/// The paper's workflow as one task (its Figures 10 and 11A), on a fresh simulated plant with
/// `seed`: the robot identified once, unloaded (the pre-run calibration with the simulator's
/// tip tracker, on the drawing's poses) unless `identified` gives it (a robot file from
/// `smarod identify --write`); then, from the tensions alone, the scale calibration with known
/// masses, a pick: the suction pump grips `object_g` (the plant's `pump_object_kg`, hidden from
/// the controller), the weighing, the model told the weighed load, the drawing tracked carrying
/// the object, and the object released at the end. `options` gives the drawing and the loop's
/// settings; its load, `assume_load_g`, `adapt` and `calibrate` are the task's to set and must
/// be left at their defaults.
pub fn pick_and_track_simulated(
    options: &TrackOptions,
    identified: Option<Robot>,
    object_g: f64,
    plant: &PlantSpec,
    seed: u64,
    hooks: &mut TrackHooks<'_>,
) -> JobResult<TaskOutcome> {
    let out = pick_and_track_run(options, identified, object_g, plant, seed, hooks);
    with_onsets(out, &plant.config.faults, |o| &mut o.track.faults)
}

fn pick_and_track_run(
    options: &TrackOptions,
    identified: Option<Robot>,
    object_g: f64,
    plant: &PlantSpec,
    seed: u64,
    hooks: &mut TrackHooks<'_>,
) -> JobResult<TaskOutcome> {
    let object_g = in_range("object_g", object_g, 0.0, 200.0, "g")?;
    if options.load_g != 0.0 || options.assume_load_g.is_some() || options.adapt {
        return Err(JobError::bad(
            "load_g",
            "the task weighs the object it picks: leave load_g, assume_load_g and adapt unset",
        ));
    }
    // The tracking run's options: no calibration of its own (the identification is the
    // task's), the model told the weighed load below.
    let run_options = TrackOptions {
        calibrate: false,
        robot: identified.unwrap_or(options.robot),
        ..options.clone()
    };
    let mut prepared = prepare(&run_options)?;
    let profile = carried_profile(&mut prepared, plant, object_g)?;
    let mut sim = plant.plant(seed)?;
    // The profile starts with the drawing (below): the weighing places its own masses.
    sim.set_load_profile(None);
    sim.set_pump_object_kg(object_g * 1e-3)
        .map_err(plant_error)?;
    let mut hw = Guarded::new(&mut sim, hooks.stop.clone());
    let mut ctl = controllers(options.controller)?;
    // The run's configuration before the weighing, for a log of a fault before the tracking.
    let before = run_config(
        &run_options,
        &prepared,
        None,
        Some(seed),
        plant.source.as_deref(),
        None,
    );
    let log_path = prepared.log.clone();
    let logged = |e| logged_fault(log_path.as_deref(), &before, e);
    // 1. Identify the robot unloaded (only when no robot was given).
    let identification = if identified.is_none() {
        let id = pre_run_calibration(options, &prepared, &mut hw, &mut ctl)
            .map_err(logged)?
            .ok_or_else(|| {
                JobError::Runtime("the simulated plant has no tip tracker to identify with".into())
            })?;
        Some(id)
    } else {
        None
    };
    // What the springs can do today, unloaded (the identification measured their floors on
    // its own poses).
    let shakedown = if options.shakedown.runs(identification.is_some()) {
        Some(shake(&mut hw).map_err(logged)?)
    } else {
        None
    };
    // 2. Pick and weigh, from the tensions alone.
    let (estimate_kg, weighing, _) =
        crate::weigh::weigh_pick(&mut hw, &crate::PickWeighing::default()).map_err(logged)?;
    prepared.believe(estimate_kg);
    let config = run_config(
        &run_options,
        &prepared,
        Some(&weighing),
        Some(seed),
        plant.source.as_deref(),
        None,
    );
    let (weighed_g, weighed_sigma_g) = (weighing.estimated_load_g, weighing.uncertainty_g);
    if let Some(profile) = profile {
        // Carried besides the object from the drawing's start on (0 g until then), and scored
        // against the two together.
        let carried = profile.plus_kg(object_g * 1e-3);
        let origin = hw.inner().set_load_profile_from_later_start(profile);
        prepared.load_profile = Some((carried, origin));
    }
    // 3. Track carrying it.
    let mut track = run_identified(
        &run_options,
        prepared,
        identification,
        shakedown,
        &mut hw,
        &mut ctl,
        &config,
        Some(weighing),
        hooks,
    )?;
    // 4. Release it (a fault already let go: every output is off).
    if track.report.status != RunStatus::Fault {
        hw.set_pump(false)
            .map_err(|e| JobError::Runtime(format!("releasing the object: {e}")))?;
    }
    track.true_load_g = object_g;
    track.plant_rod = Some(PlantRod::of(hw.inner()));
    Ok(TaskOutcome {
        track,
        object_g,
        weighed_g,
        weighed_sigma_g,
    })
}

/// The load profile carried besides the object during the drawing (`options`' else the plant
/// config's `[robot] load_profile`), taken out of `prepared` (the task installs it after the
/// weighing). It must start at 0 g, as the weighing weighs only what is on before the drawing,
/// and with the object stay within the plant's load limit.
fn carried_profile(
    prepared: &mut crate::track::Prepared,
    plant: &PlantSpec,
    object_g: f64,
) -> JobResult<Option<LoadProfile>> {
    let (profile, option, what) = match prepared.load_profile.take() {
        Some((p, _)) => (p, "load_profile", String::new()),
        None => match plant.config.robot.load_profile().map_err(plant_error)? {
            Some(p) => {
                let text = plant.config.robot.load_profile.clone().unwrap_or_default();
                (
                    p,
                    "plant_config",
                    format!("[robot] load_profile = \"{text}\" "),
                )
            }
            None => return Ok(None),
        },
    };
    // Grams as the profile was written (its masses are kept in kg).
    let g = |kg: f64| crate::num((kg * 1e9).round() / 1e6);
    let first_kg = profile.mass_kg_at(0.0);
    if first_kg != 0.0 {
        return Err(JobError::bad(
            option,
            format!(
                "{what}starts at {} g: on the task a profile is carried besides the object the \
                 pump grips, from the drawing's start, and must start at 0 g (the weighing \
                 weighs what is on before the drawing)",
                g(first_kg)
            ),
        ));
    }
    let limit_kg = smarod_sim_plant::plant::MAX_LOAD_KG;
    let most_kg = profile.max_kg() + object_g * 1e-3;
    if most_kg > limit_kg {
        return Err(JobError::bad(
            option,
            format!(
                "{what}reaches {} g with the {} g object: the plant carries at most {} g",
                g(most_kg),
                crate::num(object_g),
                g(limit_kg)
            ),
        ));
    }
    Ok(Some(profile))
}

impl TaskOutcome {
    /// The one JSON object of `smarod task pick-and-track --json` (and of Python's
    /// `smarod.pick_and_track(...).to_dict()`): the weighing, the true and estimated tip
    /// errors (% of L), the identification when the task made one.
    pub fn json(&self, seed: u64) -> serde_json::Value {
        let o = self;
        let identified_here = o.track.calibration.is_some();
        let r = &o.track.report;
        let identification = o.track.calibration.as_ref().map(calibration_json);
        let mut v = json!({
            "status": smarod_controller::track::status_str(r.status),
            "trajectory": r.trajectory,
            "seed": seed,
            "identified_here": identified_here,
            "identification": identification,
            "object_g": o.object_g,
            "weighed_g": o.weighed_g,
            "weighed_sigma_g": o.weighed_sigma_g,
            "weighing_error_g": o.weighed_g - o.object_g,
            "pretension_n": o.track.pretension_n,
            "shakedown": o.track.shakedown.as_ref().map(Shakedown::json),
            "max_error_pct": r.tracked.map(|s| s.max_pct),
            "mean_error_pct": r.tracked.map(|s| s.mean_pct),
            "max_error_est_pct": r.estimated.max_pct,
            "mean_error_est_pct": r.estimated.mean_pct,
            "plant_time_s": r.plant_time_s,
            "log": r.log.as_ref().map(|p| p.display().to_string()),
        });
        if let (Some(obj), serde_json::Value::Object(f)) = (v.as_object_mut(), o.track.fault_json())
        {
            obj.extend(f);
            obj.extend(o.track.load_json());
        }
        v
    }
}
