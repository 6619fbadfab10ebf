//! Bench experiments on the plant, as one would run them on the real springs: a heating and
//! cooling step, a spring under a hanging weight (the paper's Figure 2B), a slow heat/cool
//! cycle at a fixed stretch (the hysteresis loop), and a blocked-force test.

use smarod_hal::Hardware;

use crate::config::PlantConfig;
use crate::error::PlantError;
use crate::plant::SimPlant;
use crate::sma::SmaSpring;

/// One sample of a step experiment.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct StepSample {
    /// Time, s.
    pub time_s: f64,
    /// Load-cell tension of the heated spring, N.
    pub tension_n: f64,
    /// Its temperature, °C.
    pub temperature_c: f64,
}

/// The result of a heating/cooling step.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct StepResponse {
    /// Spring that was heated, 1-based.
    pub spring: usize,
    /// Duty during heating.
    pub duty: f64,
    /// Largest load-cell tension, N.
    pub peak_force_n: f64,
    /// Tension before heating, N.
    pub initial_force_n: f64,
    /// Time from 10 % to 90 % of the way from the initial to the peak tension, s.
    pub rise_time_s: f64,
    /// Time after switch-off for the temperature to fall 63 % of the way to ambient, s
    /// (NaN if it did not within the cooling phase).
    pub cooling_tau_s: f64,
    /// Time after switch-off for the tension to fall from 90 % to 10 % of its rise, s
    /// (NaN if it did not).
    pub force_fall_time_s: f64,
    /// Highest temperature, °C.
    pub peak_temperature_c: f64,
    /// Samples at `sample_period_s`.
    pub samples: Vec<StepSample>,
}

fn first_crossing(
    samples: &[StepSample],
    from: usize,
    pred: impl Fn(&StepSample) -> bool,
) -> Option<f64> {
    samples[from..].iter().find(|s| pred(s)).map(|s| s.time_s)
}

/// Heats spring `spring` (1-based) of the plant at `duty` for `heat_s`, then lets it cool for
/// `cool_s`, reading the load cell every 20 ms.
pub fn step_response(
    plant: &mut SimPlant,
    spring: usize,
    duty: f64,
    heat_s: f64,
    cool_s: f64,
) -> Result<StepResponse, PlantError> {
    if !(1..=3).contains(&spring) {
        return Err(PlantError::InputOutOfRange {
            name: "spring",
            value: spring as f64,
            limit: "1, 2 or 3",
        });
    }
    for (name, v) in [("heat_s", heat_s), ("cool_s", cool_s)] {
        if !(v.is_finite() && v > 0.0 && v <= 3600.0) {
            return Err(PlantError::InputOutOfRange {
                name,
                value: v,
                limit: "(0, 3600] s",
            });
        }
    }
    let i = spring - 1;
    let mut duties = [0.0; 3];
    duties[i] = duty;
    let period = 0.02;
    let t0 = plant.now_s();
    let mut samples = Vec::new();
    let n_heat = (heat_s / period).round() as usize;
    let n_total = ((heat_s + cool_s) / period).round() as usize;
    plant.set_duties(duties)?;
    for k in 0..=n_total {
        if k == n_heat {
            plant.set_duties([0.0; 3])?;
        }
        plant.wait_until(t0 + k as f64 * period)?;
        let m = plant.read()?;
        samples.push(StepSample {
            time_s: k as f64 * period,
            tension_n: m.tensions_n[i],
            temperature_c: plant.state().temperatures_c[i],
        });
    }
    let initial = samples[0].tension_n;
    let heat_part = &samples[..=n_heat];
    let peak = samples.iter().map(|s| s.tension_n).fold(f64::MIN, f64::max);
    let rise = peak - initial;
    let lo = initial + 0.1 * rise;
    let hi = initial + 0.9 * rise;
    let t10 = first_crossing(heat_part, 0, |s| s.tension_n >= lo);
    let t90 = first_crossing(heat_part, 0, |s| s.tension_n >= hi);
    let rise_time_s = match (t10, t90) {
        (Some(a), Some(b)) => b - a,
        _ => f64::NAN,
    };
    let ambient = plant.config().thermal.ambient_c;
    let t_off = samples[n_heat].temperature_c;
    let target = ambient + (t_off - ambient) * (-1.0f64).exp();
    let cooling_tau_s = first_crossing(&samples, n_heat, |s| s.temperature_c <= target)
        .map_or(f64::NAN, |t| t - heat_s);
    let f_off = samples[n_heat].tension_n;
    let f90 = initial + 0.9 * (f_off - initial);
    let f10 = initial + 0.1 * (f_off - initial);
    let force_fall_time_s = match (
        first_crossing(&samples, n_heat, |s| s.tension_n <= f90),
        first_crossing(&samples, n_heat, |s| s.tension_n <= f10),
    ) {
        (Some(a), Some(b)) => b - a,
        _ => f64::NAN,
    };
    let peak_temperature_c = samples
        .iter()
        .map(|s| s.temperature_c)
        .fold(f64::MIN, f64::max);
    Ok(StepResponse {
        spring,
        duty,
        peak_force_n: peak,
        initial_force_n: initial,
        rise_time_s,
        cooling_tau_s,
        force_fall_time_s,
        peak_temperature_c,
        samples,
    })
}

fn check_duty(duty: f64) -> Result<(), PlantError> {
    if duty.is_finite() && (0.0..=1.0).contains(&duty) {
        Ok(())
    } else {
        Err(PlantError::DutyOutOfRange { spring: 1, duty })
    }
}

/// A single spring hanging from a fixed hook, heated at a constant `duty` (1.0 = the full
/// 5 V), loaded in turn with each of `masses_kg` and left `settle_s` at each. Returns the
/// spring's extension at the end of each load (Figure 2B of the paper).
pub fn hanging_extensions_m(
    config: &PlantConfig,
    duty: f64,
    masses_kg: &[f64],
    settle_s: f64,
) -> Result<Vec<f64>, PlantError> {
    check_duty(duty)?;
    config.validate()?;
    let mut spring = SmaSpring::new(&config.sma, &config.thermal, 0.0);
    let dt = config.solver.step_s;
    let power = duty * config.full_duty_power_w();
    let steps = (settle_s / dt).round() as usize;
    let mut out = Vec::with_capacity(masses_kg.len());
    for &m in masses_kg {
        let force = m * crate::GRAVITY_M_PER_S2;
        for _ in 0..steps {
            spring.heat(power, dt, 0.0, 0.0);
            let s = spring.solve_at_force(force);
            spring.commit(&s);
        }
        out.push(spring.stretch_m());
    }
    Ok(out)
}

/// One sample of a bench experiment at a fixed stretch.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct BenchSample {
    /// Time, s.
    pub time_s: f64,
    /// Duty applied.
    pub duty: f64,
    /// Temperature, °C.
    pub temperature_c: f64,
    /// Force, N.
    pub force_n: f64,
    /// Martensite fraction.
    pub fraction: f64,
}

/// A spring held at `stretch_m` (its far end blocked) and driven with `duty(t)` for
/// `duration_s`; samples every `dt`.
pub fn bench_run(
    config: &PlantConfig,
    stretch_m: f64,
    duration_s: f64,
    duty: impl Fn(f64) -> f64,
) -> Result<Vec<BenchSample>, PlantError> {
    config.validate()?;
    let mut spring = SmaSpring::new(&config.sma, &config.thermal, stretch_m);
    let dt = config.solver.step_s;
    let steps = (duration_s / dt).round() as usize;
    let power_full = config.full_duty_power_w();
    let mut out = Vec::with_capacity(steps);
    for k in 0..steps {
        let t = k as f64 * dt;
        let d = duty(t);
        check_duty(d)?;
        spring.heat(d * power_full, dt, 0.0, 0.0);
        let s = spring.solve_at_stretch(stretch_m);
        spring.commit(&s);
        out.push(BenchSample {
            time_s: t + dt,
            duty: d,
            temperature_c: spring.temperature_c(),
            force_n: spring.force_n(),
            fraction: spring.fraction(),
        });
    }
    Ok(out)
}

/// Area of the closed loop traced in the (temperature, force) plane, N·K (shoelace; positive
/// when the cooling branch lies above the heating branch, as for an SMA).
pub fn loop_area_n_k(samples: &[BenchSample]) -> f64 {
    let mut a = 0.0;
    for w in samples.windows(2) {
        a += w[0].temperature_c * w[1].force_n - w[1].temperature_c * w[0].force_n;
    }
    if let (Some(first), Some(last)) = (samples.first(), samples.last()) {
        a += last.temperature_c * first.force_n - first.temperature_c * last.force_n;
    }
    0.5 * a
}
