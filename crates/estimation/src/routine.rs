//! The weighing routine over any [`Hardware`]: hold a bending pose at constant heating, let it
//! settle, record; add the load; settle, record. The two recordings feed the
//! scale weighing of [`crate::scale`].
//!
//! The same code runs on the simulated plant and on the robot. How the load gets onto the tip
//! (the simulator's hidden load, a suction pump, an operator) is the caller's `add_load`.

use crate::weigh::Snapshot;
use smarod_controller::{Hardware, Measurement};

/// Settings of the routine.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WeighRoutine {
    /// Constant PWM duties that bend the robot (the load is unobservable on a straight,
    /// hanging robot).
    pub duties: [f64; 3],
    /// Wait after switching the heating on, s.
    pub settle_heating_s: f64,
    /// Wait after adding the load, s.
    pub settle_load_s: f64,
    /// Averaging window of each recording, s.
    pub record_s: f64,
    /// Reading period, s.
    pub period_s: f64,
}

impl Default for WeighRoutine {
    fn default() -> Self {
        WeighRoutine {
            duties: [0.45, 0.15, 0.15],
            settle_heating_s: 90.0,
            settle_load_s: 60.0,
            record_s: 4.0,
            period_s: 0.05,
        }
    }
}

/// One averaged recording.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Recording {
    /// Mean tensions and mean tracked tip.
    pub snapshot: Snapshot,
    /// Largest per-tendon standard deviation of single readings, N.
    pub tension_std_n: f64,
    /// Largest per-axis standard deviation of single tracker readings, m (0 without tracker).
    pub tracker_std_m: f64,
    /// Readings averaged.
    pub readings: usize,
    /// Time at the end of the window, s.
    pub time_s: f64,
}

impl Recording {
    /// Standard error of the mean tension (what the estimator's `tension_noise_n` is).
    pub fn tension_noise_of_mean_n(&self) -> f64 {
        self.tension_std_n / (self.readings.max(1) as f64).sqrt()
    }

    /// Standard error of the mean tracked tip coordinate.
    pub fn tracker_noise_of_mean_m(&self) -> f64 {
        self.tracker_std_m / (self.readings.max(1) as f64).sqrt()
    }
}

/// The routine's two recordings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GraspRecord {
    /// Before the load.
    pub before: Recording,
    /// After the load.
    pub after: Recording,
}

/// Why the routine stopped.
#[derive(Debug, thiserror::Error)]
pub enum RoutineError<E: std::error::Error + 'static, L: std::error::Error + 'static> {
    /// The hardware failed.
    #[error("hardware: {0}")]
    Hardware(#[source] E),
    /// Adding the load failed.
    #[error("adding the load: {0}")]
    AddLoad(#[source] L),
    /// A setting is outside its range.
    #[error("weighing routine setting {name} = {value} is out of range")]
    InvalidSetting {
        /// Setting.
        name: &'static str,
        /// Value.
        value: f64,
    },
}

/// Runs the routine. On a hardware error every output is switched off.
pub fn record_grasp<H, L>(
    hw: &mut H,
    routine: &WeighRoutine,
    add_load: impl FnOnce(&mut H) -> Result<(), L>,
) -> Result<GraspRecord, RoutineError<H::Error, L>>
where
    H: Hardware,
    L: std::error::Error + 'static,
{
    for (name, value) in [
        ("settle_heating_s", routine.settle_heating_s),
        ("settle_load_s", routine.settle_load_s),
    ] {
        if !(value.is_finite() && value >= 0.0) {
            return Err(RoutineError::InvalidSetting { name, value });
        }
    }
    for (name, value) in [
        ("record_s", routine.record_s),
        ("period_s", routine.period_s),
    ] {
        if !(value.is_finite() && value > 0.0) {
            return Err(RoutineError::InvalidSetting { name, value });
        }
    }
    for d in routine.duties {
        if !(d.is_finite() && (0.0..=1.0).contains(&d)) {
            return Err(RoutineError::InvalidSetting {
                name: "duty",
                value: d,
            });
        }
    }
    let result = (|| {
        hw.set_duties(routine.duties)
            .map_err(RoutineError::Hardware)?;
        let t0 = hw.now_s();
        hw.wait_until(t0 + routine.settle_heating_s)
            .map_err(RoutineError::Hardware)?;
        let before = record(hw, routine).map_err(RoutineError::Hardware)?;
        add_load(hw).map_err(RoutineError::AddLoad)?;
        let t1 = hw.now_s();
        hw.wait_until(t1 + routine.settle_load_s)
            .map_err(RoutineError::Hardware)?;
        let after = record(hw, routine).map_err(RoutineError::Hardware)?;
        Ok(GraspRecord { before, after })
    })();
    if let Err(RoutineError::Hardware(_)) = &result {
        // Best effort: the error that stopped the routine is the one to report.
        let _ = hw.outputs_off();
    }
    result
}

/// A weighing pose set by what it shows rather than by duties: spring 1 heated until the bend
/// tension `T1 − (T2 + T3)/2` reads `bend_n`, springs 2 and 3 held at `slack_duty`. The same
/// duties bend the robot differently in another room (22 °C → 35 °C at 0.5, 0.1, 0.1: the bend
/// tension from 3.3 to 4.2 N, at 15 °C 2.6 N), and with it how a load shows; the same bend
/// tension is the same bend of the same robot in any room.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct BendTarget {
    /// Bend tension to reach, N.
    pub bend_n: f64,
    /// Duty of springs 2 and 3 (the slack side).
    pub slack_duty: f64,
}

/// The search for a [`BendTarget`]: spring 1's duty stepped by the secant on what each step
/// reads, every step held for `settle_s` and recorded over `record_s`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BendSearch {
    /// What to reach.
    pub target: BendTarget,
    /// Spring 1's first duty.
    pub start_duty: f64,
    /// Spring 1's highest duty (the firmware's heat limit is raised to it for the weighing).
    pub max_duty: f64,
    /// Hold of each step before its recording, s.
    pub settle_s: f64,
    /// Averaging window of each step, s.
    pub record_s: f64,
    /// Reading period, s.
    pub period_s: f64,
    /// Reached when within this of the target, N.
    pub tolerance_n: f64,
    /// Steps at most.
    pub max_steps: usize,
}

impl BendSearch {
    /// The search for `target` with the default settings: from 0.3 up to 0.8 duty, 90 s a
    /// step (about eight of the springs' 11 s thermal time constants at 22 °C, measured in
    /// `smarod shakedown`), within 0.05 N (about one PWM level of 255 on spring 1), at most
    /// ten steps.
    pub fn new(target: BendTarget) -> Self {
        BendSearch {
            target,
            start_duty: 0.3,
            max_duty: 0.8,
            settle_s: 90.0,
            record_s: 5.0,
            period_s: 0.05,
            tolerance_n: 0.05,
            max_steps: 10,
        }
    }
}

/// One step of the search.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct BendStep {
    /// Spring 1's duty.
    pub duty: f64,
    /// Bend tension read, N.
    pub bend_n: f64,
    /// Time at the end of the recording, s.
    pub time_s: f64,
}

/// The pose the search found.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct BendPose {
    /// The duties to hold.
    pub duties: [f64; 3],
    /// Bend tension read at them, N.
    pub bend_n: f64,
    /// Every step, in order.
    pub steps: Vec<BendStep>,
}

/// Why the search found no pose.
#[derive(Debug, thiserror::Error)]
pub enum BendError<E: std::error::Error + 'static> {
    /// The hardware failed.
    #[error("hardware: {0}")]
    Hardware(#[source] E),
    /// A setting is outside its range.
    #[error("weighing pose: {name} = {value} is out of range: {limit}")]
    InvalidSetting {
        /// Setting.
        name: &'static str,
        /// Value.
        value: f64,
        /// The range.
        limit: &'static str,
    },
    /// Spring 1 at its highest duty does not bend the robot that far.
    #[error(
        "weighing pose: spring 1 at its highest duty {max_duty:.2} bends the robot to {bend_n:.3} N, \
         short of the {target_n:.3} N asked for (a weaker heater, a colder room, or a bend tension \
         to lower)"
    )]
    Unreachable {
        /// The highest duty.
        max_duty: f64,
        /// What it read there, N.
        bend_n: f64,
        /// The target, N.
        target_n: f64,
    },
    /// Spring 1 unheated already bends the robot further.
    #[error(
        "weighing pose: with spring 1 off the robot already bends to {bend_n:.3} N, past the \
         {target_n:.3} N asked for"
    )]
    TooBent {
        /// What it read, N.
        bend_n: f64,
        /// The target, N.
        target_n: f64,
    },
    /// No step came within the tolerance.
    #[error(
        "weighing pose: after {steps} steps the closest bend tension was {bend_n:.3} N against \
         {target_n:.3} ± {tolerance_n:.3} N (duty → N: {trace})"
    )]
    NotReached {
        /// Steps taken.
        steps: usize,
        /// Every step, `duty → bend tension`.
        trace: String,
        /// The closest read, N.
        bend_n: f64,
        /// The target, N.
        target_n: f64,
        /// The tolerance, N.
        tolerance_n: f64,
    },
}

/// The bend tension of a reading, N.
pub fn bend_tension_n(tensions_n: [f64; 3]) -> f64 {
    tensions_n[0] - 0.5 * (tensions_n[1] + tensions_n[2])
}

/// Finds the duties of `search.target`, always approaching it from below: an SMA spring's
/// tension at one duty depends on whether it was reached heating or cooling (at 22 °C, 0.53 →
/// 0.51 duty left the bend tension where it was, 3.47 N), so only steps up are read as the
/// heating curve. Spring 1's duty goes up by a fixed 0.1 until two steps give the slope, then
/// by 0.8 of the secant's step (at least one PWM level of 255, at most 0.15); a step past the
/// target by more than the tolerance is an upper bracket: spring 1 goes off for a step (a
/// spring cooled by a little keeps its tension: at 15 °C, 0.62 → 0.53 → 0.60 duty read 3.50 N
/// where heating to 0.60 reads about 3.3 N), then heats to the interpolation between the
/// highest step below and the bracket (0.1 below the bracket when none was below). The duties are left on. On a hardware error every output
/// is switched off.
pub fn find_bend<H: Hardware>(
    hw: &mut H,
    search: &BendSearch,
) -> Result<BendPose, BendError<H::Error>> {
    let t = search.target;
    let unit = "must be within 0..=1";
    for (name, value, ok, limit) in [
        (
            "bend_n",
            t.bend_n,
            t.bend_n > 0.0 && t.bend_n <= 20.0,
            "must be within (0, 20] N",
        ),
        (
            "slack_duty",
            t.slack_duty,
            (0.0..=1.0).contains(&t.slack_duty),
            unit,
        ),
        (
            "start_duty",
            search.start_duty,
            (0.0..=1.0).contains(&search.start_duty),
            unit,
        ),
        (
            "max_duty",
            search.max_duty,
            search.max_duty > 0.0 && search.max_duty <= 1.0,
            unit,
        ),
        (
            "settle_s",
            search.settle_s,
            search.settle_s > 0.0 && search.settle_s <= 3600.0,
            "must be within (0, 3600] s",
        ),
        (
            "record_s",
            search.record_s,
            search.record_s > 0.0 && search.record_s <= 600.0,
            "must be within (0, 600] s",
        ),
        (
            "period_s",
            search.period_s,
            search.period_s > 0.0 && search.period_s <= search.record_s,
            "must be within (0, record_s] s",
        ),
        (
            "tolerance_n",
            search.tolerance_n,
            search.tolerance_n > 0.0 && search.tolerance_n <= 1.0,
            "must be within (0, 1] N",
        ),
    ] {
        if !(value.is_finite() && ok) {
            return Err(BendError::InvalidSetting { name, value, limit });
        }
    }
    if !(1..=100).contains(&search.max_steps) {
        return Err(BendError::InvalidSetting {
            name: "max_steps",
            value: search.max_steps as f64,
            limit: "must be within 1..=100",
        });
    }
    let result = (|| {
        let routine = WeighRoutine {
            record_s: search.record_s,
            period_s: search.period_s,
            ..WeighRoutine::default()
        };
        let duties_of = |d: f64| [d, t.slack_duty, t.slack_duty];
        let level = 1.0 / 255.0;
        let mut duty = search.start_duty.min(search.max_duty);
        let mut steps: Vec<BendStep> = Vec::with_capacity(search.max_steps);
        // The highest step below the target, the lowest above it, and the step before this one
        // on the same rise.
        let mut below: Option<BendStep> = None;
        let mut above: Option<BendStep> = None;
        let mut rise: Option<BendStep> = None;
        for _ in 0..search.max_steps {
            hw.set_duties(duties_of(duty))
                .map_err(BendError::Hardware)?;
            let start = hw.now_s();
            hw.wait_until(start + search.settle_s)
                .map_err(BendError::Hardware)?;
            let r = record(hw, &routine).map_err(BendError::Hardware)?;
            let here = BendStep {
                duty,
                bend_n: bend_tension_n(r.snapshot.tensions_n),
                time_s: r.time_s,
            };
            steps.push(here);
            let miss = t.bend_n - here.bend_n;
            if miss.abs() <= search.tolerance_n {
                return Ok(BendPose {
                    duties: duties_of(duty),
                    bend_n: here.bend_n,
                    steps,
                });
            }
            if miss > 0.0 {
                if below.is_none_or(|b| b.duty < duty) {
                    below = Some(here);
                }
                let target_duty = match (above, rise) {
                    (Some(a), _) => {
                        duty + (a.duty - duty) * miss / (a.bend_n - here.bend_n).max(1e-6)
                    }
                    (None, Some(p)) if (here.bend_n - p.bend_n) / (duty - p.duty) >= 1.0 => {
                        duty + 0.8 * miss * (duty - p.duty) / (here.bend_n - p.bend_n)
                    }
                    _ => duty + 0.1,
                };
                let next = duty + (target_duty - duty).clamp(level, 0.15);
                if duty >= search.max_duty {
                    return Err(BendError::Unreachable {
                        max_duty: search.max_duty,
                        bend_n: here.bend_n,
                        target_n: t.bend_n,
                    });
                }
                rise = Some(here);
                duty = next.min(search.max_duty);
            } else {
                if above.is_none_or(|a| a.duty > duty) {
                    above = Some(here);
                }
                if duty <= 0.0 {
                    return Err(BendError::TooBent {
                        bend_n: here.bend_n,
                        target_n: t.bend_n,
                    });
                }
                // Down below the bracket, then up to the interpolation.
                let next = match below {
                    Some(b) => {
                        b.duty
                            + (duty - b.duty) * (t.bend_n - b.bend_n)
                                / (here.bend_n - b.bend_n).max(1e-6)
                    }
                    None => duty - 0.1,
                };
                hw.set_duties(duties_of(0.0)).map_err(BendError::Hardware)?;
                let start = hw.now_s();
                hw.wait_until(start + search.settle_s)
                    .map_err(BendError::Hardware)?;
                rise = None;
                duty = next.clamp(0.0, search.max_duty);
            }
        }
        let best = steps
            .iter()
            .min_by(|a, b| {
                (a.bend_n - t.bend_n)
                    .abs()
                    .total_cmp(&(b.bend_n - t.bend_n).abs())
            })
            .copied();
        let trace = steps
            .iter()
            .map(|s| format!("{:.3} → {:.3}", s.duty, s.bend_n))
            .collect::<Vec<_>>()
            .join(", ");
        Err(BendError::NotReached {
            steps: steps.len(),
            trace,
            bend_n: best.map_or(f64::NAN, |b| b.bend_n),
            target_n: t.bend_n,
            tolerance_n: search.tolerance_n,
        })
    })();
    if let Err(BendError::Hardware(_)) = &result {
        // Best effort: the error that stopped the search is the one to report.
        let _ = hw.outputs_off();
    }
    result
}

fn record<H: Hardware>(hw: &mut H, routine: &WeighRoutine) -> Result<Recording, H::Error> {
    let n = ((routine.record_s / routine.period_s).round() as usize).max(2);
    let mut readings: Vec<Measurement> = Vec::with_capacity(n);
    let start = hw.now_s();
    for i in 0..n {
        hw.wait_until(start + (i + 1) as f64 * routine.period_s)?;
        readings.push(hw.read()?);
    }
    let count = readings.len() as f64;
    let mut mean = [0.0; 3];
    for m in &readings {
        for i in 0..3 {
            mean[i] += m.tensions_n[i] / count;
        }
    }
    let mut std: f64 = 0.0;
    for i in 0..3 {
        let var = readings
            .iter()
            .map(|m| (m.tensions_n[i] - mean[i]).powi(2))
            .sum::<f64>()
            / (count - 1.0);
        std = std.max(var.sqrt());
    }
    let tips: Vec<[f64; 3]> = readings.iter().filter_map(|m| m.tracked_tip_m).collect();
    let (tip, tracker_std_m) = if tips.len() == readings.len() {
        let mut t = [0.0; 3];
        for p in &tips {
            for i in 0..3 {
                t[i] += p[i] / count;
            }
        }
        let mut s: f64 = 0.0;
        for i in 0..3 {
            let var = tips.iter().map(|p| (p[i] - t[i]).powi(2)).sum::<f64>() / (count - 1.0);
            s = s.max(var.sqrt());
        }
        (Some(t), s)
    } else {
        (None, 0.0)
    };
    Ok(Recording {
        snapshot: Snapshot {
            tensions_n: mean,
            tracked_tip_m: tip,
        },
        tension_std_n: std,
        tracker_std_m,
        readings: readings.len(),
        time_s: hw.now_s(),
    })
}
