//! The shakedown: a short test before a run, from the load cells alone, of what each spring
//! can do on the day (the room's temperature, the spring's own stiffness and heater).
//!
//! With every heater off the springs rest for `rest_s`: the mean tension over the last
//! second is each spring's **cold rest**. Then, one spring at a time, the heater runs at
//! `heat_duty` until the load cell reads `target_n` (or `heat_max_s` passes): the highest
//! tension is its **reach**, the mean slope its **rise speed**. The heater goes off and the
//! spring cools for `cool_s` while its tension is recorded every `curve_step_s`: its
//! **cooling curve**, from which the fall speed and the tension it has cooled back to after
//! any time (its **warm floor**, [`SpringShakedown::cooled_to_n`]) are read. A spring in a
//! warm room, or one that rests high after its first heating, cools back slowly and not far:
//! the run that follows must not ask it for less.
//!
//! On a robot with a fan ([`Hardware::has_fan`]) each spring is heated a second time to the
//! same target and cools for `cool_s` again with the fan at full: its **fan-on cooling curve**
//! and fall speed, and so the fan's **speed-up** of that spring's cooling (fan-on over fan-off
//! fall speed, [`SpringShakedown::fan_speedup`]). Without a fan nothing of this runs.
//!
//! Nothing here knows a plant: it is the routine an operator would run on the robot.

use smarod_hal::Hardware;

/// How the shakedown runs.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ShakedownConfig {
    /// Rest with every heater off before the cold reading, s.
    pub rest_s: f64,
    /// Tension at which the heating stops, N.
    pub target_n: f64,
    /// Duty while heating.
    pub heat_duty: f64,
    /// Longest heating, s (a spring that has not reached `target_n` by then is reported so).
    pub heat_max_s: f64,
    /// Cooling recorded after each heating, s.
    pub cool_s: f64,
    /// Spacing of the cooling curve's points, s (each the mean of the readings around it).
    pub curve_step_s: f64,
    /// Reading rate, Hz.
    pub rate_hz: f64,
}

impl Default for ShakedownConfig {
    fn default() -> Self {
        Self {
            rest_s: 10.0,
            target_n: 3.5,
            heat_duty: 1.0,
            heat_max_s: 40.0,
            cool_s: 45.0,
            curve_step_s: 0.5,
            rate_hz: 50.0,
        }
    }
}

/// What one spring showed.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SpringShakedown {
    /// Mean tension with every heater off after the rest, N.
    pub cold_rest_n: f64,
    /// The load cell's reading noise over the rest, N rms ([`crate::fault::reading_noise_n`];
    /// 0 in a file written before it was measured).
    #[serde(default)]
    pub noise_n: f64,
    /// Tension when the heating started, N.
    pub heat_start_n: f64,
    /// Highest tension while heating (and just after, while the heat still spreads), N.
    pub reach_n: f64,
    /// Whether the load cell read `target_n` within `heat_max_s`.
    pub reached_target: bool,
    /// How long the heater was on, s.
    pub heat_s: f64,
    /// Mean rise of the tension while heating, N/s.
    pub rise_n_per_s: f64,
    /// Mean fall over the first half of the excursion back from the reach towards the cold
    /// rest, N/s (0 when it never got that far within `cool_s`).
    pub fall_n_per_s: f64,
    /// The cooling curve: (time since the heater went off in s, tension in N).
    pub cooling_curve: Vec<(f64, f64)>,
    /// The heating curve: (time since the heater went on in s, tension in N), one point per
    /// `curve_step_s` (each the mean of its readings; empty in a file written before it was
    /// recorded).
    #[serde(default)]
    pub heating_curve: Vec<(f64, f64)>,
    /// The second heating's cooling with the fan at full, on a robot with a fan.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fan: Option<FanCooling>,
}

/// One spring's cooling with the fan at full (after a second heating to the same target).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct FanCooling {
    /// Highest tension of the second heating, N.
    pub reach_n: f64,
    /// Mean fall over the first half of the excursion back from the reach towards the cold
    /// rest, N/s (as [`SpringShakedown::fall_n_per_s`]; 0 when it never got that far).
    pub fall_n_per_s: f64,
    /// The cooling curve with the fan on: (time since the heater went off in s, tension in N).
    pub cooling_curve: Vec<(f64, f64)>,
}

impl SpringShakedown {
    /// The spring's passive cooling for the fault monitor's test of a heated spring that cools
    /// like an unheated one ([`crate::fault::Supervised::with_passive_cooling`]): this spring
    /// (`spring`, 1–3) heated at `heat_duty` (the shakedown's [`ShakedownConfig::heat_duty`]).
    pub fn passive_cooling(
        &self,
        spring: usize,
        heat_duty: f64,
    ) -> Result<crate::fault::PassiveCooling, crate::fault::CoolingError> {
        crate::fault::PassiveCooling::from_curves(
            spring,
            &self.cooling_curve,
            &self.heating_curve,
            heat_duty,
        )
    }

    /// The tension the spring had cooled back to `after_s` seconds after its heater went off
    /// (linear between the curve's points), N; `None` beyond the recorded cooling.
    pub fn cooled_to_n(&self, after_s: f64) -> Option<f64> {
        let c = &self.cooling_curve;
        let (first, last) = (c.first()?, c.last()?);
        if !after_s.is_finite() || after_s > last.0 + 1e-9 {
            return None;
        }
        if after_s <= first.0 {
            return Some(first.1);
        }
        c.windows(2).find_map(|w| {
            let ((t0, f0), (t1, f1)) = (w[0], w[1]);
            (after_s <= t1).then(|| f0 + (f1 - f0) * (after_s - t0) / (t1 - t0).max(1e-12))
        })
    }

    /// How many times faster the spring falls with the fan at full than in still air (fan-on
    /// over fan-off fall speed); `None` without a fan or when either cooling did not get half
    /// way back to the cold rest.
    pub fn fan_speedup(&self) -> Option<f64> {
        let fan = self.fan.as_ref()?;
        (fan.fall_n_per_s > 0.0 && self.fall_n_per_s > 0.0)
            .then(|| fan.fall_n_per_s / self.fall_n_per_s)
    }

    /// The tension at the end of the recorded cooling, N.
    pub fn warm_floor_n(&self) -> f64 {
        self.cooling_curve.last().map_or(self.reach_n, |p| p.1)
    }

    /// The lowest tension a run can count on this spring holding: its warm floor, or its cold
    /// rest if higher, N.
    pub fn floor_n(&self) -> f64 {
        self.warm_floor_n().max(self.cold_rest_n)
    }
}

/// The outcome: every spring's capability.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Shakedown {
    /// How it ran.
    pub config: ShakedownConfig,
    /// Springs 1, 2, 3.
    pub springs: [SpringShakedown; 3],
    /// Hardware time it took, s.
    pub duration_s: f64,
}

/// How many of the load cells' noise σ a warm floor must be above the nominal floor (the
/// pretension, a reference's trough) before a run raises that floor: well outside what the
/// noise of a mean makes, well inside what the tension loop holds.
pub const FLOOR_TOLERANCE_SIGMAS: f64 = 10.0;

/// What a run measured of its springs at rest, for [`raised_floor_n`].
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct AtRest {
    /// The springs' cold rest, every heater off, N (the shakedown's rest, or the first reading
    /// of a run).
    pub cold_rest_n: f64,
    /// The load cells' reading noise, N rms (the highest of the three).
    pub noise_n: f64,
}

impl AtRest {
    /// How far above the nominal floor a warm floor counts as higher, N:
    /// [`FLOOR_TOLERANCE_SIGMAS`] × the noise.
    pub fn tolerance_n(&self) -> f64 {
        FLOOR_TOLERANCE_SIGMAS * self.noise_n
    }

    /// The margin a raised floor keeps above a warm floor, N: the nominal floor's own margin
    /// over the measured cold rest (0.5 N over a cold rest of about 0.2 N keeps 0.3 N), at
    /// least the tolerance.
    pub fn margin_n(&self, nominal_n: f64) -> f64 {
        (nominal_n - self.cold_rest_n).max(self.tolerance_n())
    }
}

/// The lowest tension a run may ask of springs that cool back only to `warm_floor_n`:
/// `nominal_n` when the springs get below it (within [`AtRest::tolerance_n`]), else the warm
/// floor plus [`AtRest::margin_n`], as the nominal floor keeps its margin over a cold spring's
/// rest. Capped at `cap_n`.
pub fn raised_floor_n(warm_floor_n: f64, nominal_n: f64, cap_n: f64, rest: &AtRest) -> f64 {
    if warm_floor_n > nominal_n + rest.tolerance_n() {
        (warm_floor_n + rest.margin_n(nominal_n)).min(cap_n)
    } else {
        nominal_n
    }
}

impl Shakedown {
    /// The highest warm floor of the 1-based `springs` (their tension at the end of the
    /// recorded cooling, or their cold rest if higher), N.
    pub fn warm_floor_n(&self, springs: &[usize]) -> f64 {
        springs
            .iter()
            .filter_map(|&k| self.springs.get(k.wrapping_sub(1)))
            .map(SpringShakedown::floor_n)
            .fold(f64::NEG_INFINITY, f64::max)
    }

    /// What the rest showed of the 1-based `springs`: their mean cold rest and their cells'
    /// highest noise.
    pub fn at_rest(&self, springs: &[usize]) -> AtRest {
        let chosen: Vec<&SpringShakedown> = springs
            .iter()
            .filter_map(|&k| self.springs.get(k.wrapping_sub(1)))
            .collect();
        let n = chosen.len().max(1) as f64;
        AtRest {
            cold_rest_n: chosen.iter().map(|s| s.cold_rest_n).sum::<f64>() / n,
            noise_n: chosen.iter().map(|s| s.noise_n).fold(0.0, f64::max),
        }
    }

    /// The floor (pretension, a reference's trough) a run on the 1-based `springs` should
    /// use instead of `nominal_n`: [`raised_floor_n`] of their warm floor, with the margin and
    /// tolerance of their own rest ([`Shakedown::at_rest`]).
    pub fn floor_for_n(&self, springs: &[usize], nominal_n: f64, cap_n: f64) -> f64 {
        raised_floor_n(
            self.warm_floor_n(springs),
            nominal_n,
            cap_n,
            &self.at_rest(springs),
        )
    }

    /// One JSON object, keys with units.
    pub fn json(&self) -> serde_json::Value {
        let springs: Vec<serde_json::Value> = self
            .springs
            .iter()
            .map(|s| {
                let mut j = serde_json::json!({
                    "cold_rest_n": s.cold_rest_n,
                    "noise_n": s.noise_n,
                    "reach_n": s.reach_n,
                    "reached_target": s.reached_target,
                    "heat_s": s.heat_s,
                    "rise_n_per_s": s.rise_n_per_s,
                    "fall_n_per_s": s.fall_n_per_s,
                    "warm_floor_n": s.warm_floor_n(),
                    "cooling_curve_s_n": s.cooling_curve,
                });
                if let Some(fan) = &s.fan {
                    j["fan_reach_n"] = fan.reach_n.into();
                    j["fan_fall_n_per_s"] = fan.fall_n_per_s.into();
                    j["fan_speedup"] = s.fan_speedup().into();
                    j["fan_cooling_curve_s_n"] = serde_json::json!(fan.cooling_curve);
                }
                j
            })
            .collect();
        serde_json::json!({
            "target_n": self.config.target_n,
            "cool_s": self.config.cool_s,
            "duration_s": self.duration_s,
            "springs": springs,
        })
    }
}

/// Why the shakedown stopped.
#[derive(Debug, thiserror::Error)]
pub enum ShakedownError<E: std::error::Error + 'static> {
    /// The hardware failed.
    #[error("hardware: {0}")]
    Hardware(#[source] E),
    /// A parameter is out of range.
    #[error("shakedown {name} = {value} is out of range: {limit}")]
    BadConfig {
        /// The parameter.
        name: &'static str,
        /// Its value.
        value: f64,
        /// The allowed range.
        limit: &'static str,
    },
    /// A load cell gave no finite reading.
    #[error("load cell {spring} read {value} N during the shakedown")]
    BadReading {
        /// 1-based spring.
        spring: usize,
        /// The reading.
        value: f64,
    },
}

impl ShakedownConfig {
    fn validate<E: std::error::Error>(&self) -> Result<(), ShakedownError<E>> {
        let checks: [(&'static str, f64, bool, &'static str); 7] = [
            (
                "rest_s",
                self.rest_s,
                (1.0..=600.0).contains(&self.rest_s),
                "[1, 600] s",
            ),
            (
                "target_n",
                self.target_n,
                self.target_n > 0.0 && self.target_n <= 6.0,
                "(0, 6] N",
            ),
            (
                "heat_duty",
                self.heat_duty,
                self.heat_duty > 0.0 && self.heat_duty <= 1.0,
                "(0, 1]",
            ),
            (
                "heat_max_s",
                self.heat_max_s,
                self.heat_max_s > 0.0 && self.heat_max_s <= 300.0,
                "(0, 300] s",
            ),
            (
                "cool_s",
                self.cool_s,
                self.cool_s >= 1.0 && self.cool_s <= 600.0,
                "[1, 600] s",
            ),
            (
                "curve_step_s",
                self.curve_step_s,
                self.curve_step_s > 0.0 && self.curve_step_s <= self.cool_s,
                "(0, cool_s] s",
            ),
            (
                "rate_hz",
                self.rate_hz,
                (1.0..=1000.0).contains(&self.rate_hz),
                "[1, 1000] Hz",
            ),
        ];
        for (name, value, ok, limit) in checks {
            if !(value.is_finite() && ok) {
                return Err(ShakedownError::BadConfig { name, value, limit });
            }
        }
        Ok(())
    }
}

/// Paces the readings at the configured rate.
struct Clock {
    t0_s: f64,
    dt_s: f64,
    k: u64,
}

impl Clock {
    fn tick<H: Hardware>(
        &mut self,
        hw: &mut H,
    ) -> Result<(f64, [f64; 3]), ShakedownError<H::Error>> {
        self.k += 1;
        let t = self.t0_s + self.k as f64 * self.dt_s;
        hw.wait_until(t).map_err(ShakedownError::Hardware)?;
        let m = hw.read().map_err(ShakedownError::Hardware)?;
        for (i, v) in m.tensions_n.iter().enumerate() {
            if !v.is_finite() {
                return Err(ShakedownError::BadReading {
                    spring: i + 1,
                    value: *v,
                });
            }
        }
        Ok((self.k as f64 * self.dt_s, m.tensions_n))
    }
}

/// Runs the shakedown on `hw`; switches the outputs off at the end (also after an error, as
/// far as the hardware still answers).
pub fn run_shakedown<H: Hardware>(
    hw: &mut H,
    config: &ShakedownConfig,
) -> Result<Shakedown, ShakedownError<H::Error>> {
    config.validate()?;
    let result = shakedown_inner(hw, config);
    let off = hw.outputs_off();
    let result = result?;
    off.map_err(ShakedownError::Hardware)?;
    Ok(result)
}

fn shakedown_inner<H: Hardware>(
    hw: &mut H,
    config: &ShakedownConfig,
) -> Result<Shakedown, ShakedownError<H::Error>> {
    let dt = 1.0 / config.rate_hz;
    let mut clock = Clock {
        t0_s: hw.now_s(),
        dt_s: dt,
        k: 0,
    };
    hw.set_duties([0.0; 3]).map_err(ShakedownError::Hardware)?;
    // Cold rest: the mean over the rest's last second.
    let n_rest = (config.rest_s * config.rate_hz).round() as u64;
    let n_mean = config.rate_hz.round().max(1.0) as u64;
    let mut cold = [0.0; 3];
    let mut rest_readings: [Vec<f64>; 3] = Default::default();
    for k in 0..n_rest {
        let (_, t) = clock.tick(hw)?;
        for i in 0..3 {
            rest_readings[i].push(t[i]);
        }
        if k + n_mean >= n_rest {
            for i in 0..3 {
                cold[i] += t[i] / n_mean.min(n_rest) as f64;
            }
        }
    }
    let rest = |i: usize| {
        (
            cold[i],
            crate::fault::reading_noise_n(&rest_readings[i]).unwrap_or(0.0),
        )
    };
    // One spring after the other (array elements are evaluated in order).
    let springs = [
        shake_one(hw, config, &mut clock, 0, rest(0))?,
        shake_one(hw, config, &mut clock, 1, rest(1))?,
        shake_one(hw, config, &mut clock, 2, rest(2))?,
    ];
    let duration_s = clock.k as f64 * dt;
    Ok(Shakedown {
        config: config.clone(),
        springs,
        duration_s,
    })
}

fn shake_one<H: Hardware>(
    hw: &mut H,
    config: &ShakedownConfig,
    clock: &mut Clock,
    i: usize,
    (cold_rest_n, noise_n): (f64, f64),
) -> Result<SpringShakedown, ShakedownError<H::Error>> {
    let heated = heat(hw, config, clock, i)?;
    let (cooling_curve, peak_n) = cool(hw, config, clock, i)?;
    let fall_n_per_s = fall_speed_n_per_s(&cooling_curve, cold_rest_n, clock.dt_s);
    let fan = if hw.has_fan() {
        // The same heating again, then the same cooling with the fan at full; the fan goes
        // off after it (and with every output if anything fails: `run_shakedown`).
        let again = heat(hw, config, clock, i)?;
        hw.set_fan(1.0).map_err(ShakedownError::Hardware)?;
        let (curve, peak) = cool(hw, config, clock, i)?;
        hw.set_fan(0.0).map_err(ShakedownError::Hardware)?;
        Some(FanCooling {
            reach_n: again.reach_n.max(peak),
            fall_n_per_s: fall_speed_n_per_s(&curve, cold_rest_n, clock.dt_s),
            cooling_curve: curve,
        })
    } else {
        None
    };
    Ok(SpringShakedown {
        cold_rest_n,
        noise_n,
        heat_start_n: heated.start_n,
        reach_n: heated.reach_n.max(peak_n),
        reached_target: heated.reached_target,
        heat_s: heated.heat_s,
        rise_n_per_s: heated.rise_n_per_s,
        fall_n_per_s,
        cooling_curve,
        heating_curve: heated.curve,
        fan,
    })
}

/// What one heating of one spring showed.
struct Heated {
    start_n: f64,
    reach_n: f64,
    reached_target: bool,
    heat_s: f64,
    rise_n_per_s: f64,
    /// (time since the heater went on in s, tension in N), one point per `curve_step_s`.
    curve: Vec<(f64, f64)>,
}

/// Heats spring `i` at `heat_duty` from its present tension until a short mean reads
/// `target_n` or `heat_max_s` passes; the heater is off when it returns.
fn heat<H: Hardware>(
    hw: &mut H,
    config: &ShakedownConfig,
    clock: &mut Clock,
    i: usize,
) -> Result<Heated, ShakedownError<H::Error>> {
    // Start from the spring's present tension, averaged like the cold rest.
    let n_mean = (config.rate_hz * 0.2).round().max(1.0) as u64;
    let mut start_n = 0.0;
    for _ in 0..n_mean {
        start_n += clock.tick(hw)?.1[i] / n_mean as f64;
    }
    let mut duties = [0.0; 3];
    duties[i] = config.heat_duty;
    hw.set_duties(duties).map_err(ShakedownError::Hardware)?;
    let t_on = clock.k as f64 * clock.dt_s;
    let mut reach_n = start_n;
    let mut reached_target = false;
    let mut heat_s = 0.0;
    // The readings are noisy: the target counts as reached when a short mean reads it.
    let mut window: Vec<f64> = Vec::with_capacity(n_mean as usize);
    let per_point = (config.curve_step_s * config.rate_hz).round().max(1.0) as u64;
    let mut curve = Vec::new();
    let (mut sum, mut t_sum, mut count) = (0.0, 0.0, 0u64);
    while heat_s < config.heat_max_s {
        let (t, tensions) = clock.tick(hw)?;
        heat_s = t - t_on;
        sum += tensions[i];
        t_sum += heat_s;
        count += 1;
        if count == per_point {
            curve.push((t_sum / count as f64, sum / count as f64));
            (sum, t_sum, count) = (0.0, 0.0, 0);
        }
        if window.len() == n_mean as usize {
            window.remove(0);
        }
        window.push(tensions[i]);
        let mean = window.iter().sum::<f64>() / window.len() as f64;
        reach_n = reach_n.max(mean);
        if mean >= config.target_n {
            reached_target = true;
            break;
        }
    }
    if count > 0 {
        curve.push((t_sum / count as f64, sum / count as f64));
    }
    hw.set_duties([0.0; 3]).map_err(ShakedownError::Hardware)?;
    Ok(Heated {
        start_n,
        reach_n,
        reached_target,
        heat_s,
        rise_n_per_s: (reach_n - start_n) / heat_s.max(clock.dt_s),
        curve,
    })
}

/// A cooling curve: (time since the heater went off in s, tension in N).
type CoolingCurve = Vec<(f64, f64)>;

/// Records spring `i`'s cooling for `cool_s`, one point per `curve_step_s`, each the mean of
/// its readings; returns the curve and its highest point, N.
fn cool<H: Hardware>(
    hw: &mut H,
    config: &ShakedownConfig,
    clock: &mut Clock,
    i: usize,
) -> Result<(CoolingCurve, f64), ShakedownError<H::Error>> {
    let t_off = clock.k as f64 * clock.dt_s;
    let per_point = (config.curve_step_s * config.rate_hz).round().max(1.0) as u64;
    let n_points = (config.cool_s / config.curve_step_s).round().max(1.0) as u64;
    let mut curve = Vec::with_capacity(n_points as usize);
    let mut peak_n = f64::NEG_INFINITY;
    for _ in 0..n_points {
        let (mut sum, mut t_sum) = (0.0, 0.0);
        for _ in 0..per_point {
            let (t, tensions) = clock.tick(hw)?;
            sum += tensions[i];
            t_sum += t - t_off;
        }
        let f = sum / per_point as f64;
        peak_n = peak_n.max(f);
        curve.push((t_sum / per_point as f64, f));
    }
    Ok((curve, peak_n))
}

/// Fall speed of a cooling curve: from its peak to half-way back to the cold rest, N/s (0
/// when it never gets there).
fn fall_speed_n_per_s(curve: &[(f64, f64)], cold_rest_n: f64, dt_s: f64) -> f64 {
    let (i_peak, peak) =
        curve
            .iter()
            .enumerate()
            .fold((0, (0.0, f64::NEG_INFINITY)), |best, (k, p)| {
                if p.1 > best.1.1 { (k, *p) } else { best }
            });
    let half = 0.5 * (peak.1 + cold_rest_n);
    curve
        .get(i_peak..)
        .unwrap_or_default()
        .iter()
        .find(|p| p.1 <= half)
        .map_or(0.0, |p| (peak.1 - p.1) / (p.0 - peak.0).max(dt_s))
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::panic)]

    use super::*;
    use smarod_hal::{ErrorKind, HardwareError, Measurement, StatusFlags};

    #[derive(Debug, thiserror::Error)]
    #[error("test spring: {0}")]
    struct Fault(ErrorKind);

    impl HardwareError for Fault {
        fn kind(&self) -> ErrorKind {
            self.0
        }
    }

    /// Three first-order springs: the tension relaxes towards `rest + gain·duty` with `tau_s`;
    /// after a heating a spring's rest is `warm_rest_n` (it does not cool back all the way).
    struct Springs {
        time_s: f64,
        tension_n: [f64; 3],
        duty: [f64; 3],
        rest_n: [f64; 3],
        warm_rest_n: [f64; 3],
        gain_n: [f64; 3],
        tau_s: f64,
        nan_after_s: Option<f64>,
        /// A fan: the time constant with it at full (None: no fan), and its duty.
        fan_tau_s: Option<f64>,
        fan_duty: f64,
    }

    impl Springs {
        fn new() -> Self {
            Self {
                time_s: 0.0,
                tension_n: [0.2; 3],
                duty: [0.0; 3],
                rest_n: [0.2; 3],
                warm_rest_n: [0.2, 0.9, 0.2],
                gain_n: [6.0, 6.0, 2.0],
                tau_s: 5.0,
                nan_after_s: None,
                fan_tau_s: None,
                fan_duty: 0.0,
            }
        }
    }

    impl Hardware for Springs {
        type Error = Fault;

        fn read(&mut self) -> Result<Measurement, Fault> {
            let mut tensions_n = self.tension_n;
            if self.nan_after_s.is_some_and(|t| self.time_s >= t) {
                tensions_n[1] = f64::NAN;
            }
            Ok(Measurement {
                time_s: self.time_s,
                tensions_n,
                status: StatusFlags(0),
                tracked_tip_m: None,
            })
        }

        fn set_duties(&mut self, duties: [f64; 3]) -> Result<(), Fault> {
            if duties.iter().any(|d| !(0.0..=1.0).contains(d)) {
                return Err(Fault(ErrorKind::OutOfRange));
            }
            for i in 0..3 {
                if duties[i] > 0.0 {
                    self.rest_n[i] = self.warm_rest_n[i];
                }
            }
            self.duty = duties;
            Ok(())
        }

        fn set_pump(&mut self, _on: bool) -> Result<(), Fault> {
            Ok(())
        }

        fn has_fan(&self) -> bool {
            self.fan_tau_s.is_some()
        }

        fn set_fan(&mut self, duty: f64) -> Result<(), Fault> {
            if !(0.0..=1.0).contains(&duty) || (self.fan_tau_s.is_none() && duty > 0.0) {
                return Err(Fault(ErrorKind::OutOfRange));
            }
            self.fan_duty = duty;
            Ok(())
        }

        fn tare(&mut self) -> Result<(), Fault> {
            Ok(())
        }

        fn now_s(&self) -> f64 {
            self.time_s
        }

        fn wait_until(&mut self, time_s: f64) -> Result<(), Fault> {
            let dt = time_s - self.time_s;
            if dt > 0.0 {
                let tau_s = match self.fan_tau_s {
                    Some(fan_s) if self.fan_duty > 0.0 => fan_s,
                    _ => self.tau_s,
                };
                let decay = (-dt / tau_s).exp();
                for i in 0..3 {
                    let target = self.rest_n[i] + self.gain_n[i] * self.duty[i];
                    self.tension_n[i] = target + (self.tension_n[i] - target) * decay;
                }
                self.time_s = time_s;
            }
            Ok(())
        }
    }

    #[test]
    fn measures_rest_reach_speed_and_warm_floor_per_spring() {
        let mut hw = Springs::new();
        let config = ShakedownConfig {
            heat_max_s: 20.0,
            cool_s: 30.0,
            ..ShakedownConfig::default()
        };
        let s = run_shakedown(&mut hw, &config).unwrap();
        assert_eq!(hw.duty, [0.0; 3], "heaters off at the end");
        for p in &s.springs {
            assert!((p.cold_rest_n - 0.2).abs() < 1e-3, "{p:?}");
        }
        // Spring 1 reaches 3.5 N when 0.2 + 6 (1 − e^(−t/5)) = 3.5, at t = 4.0 s (its 0.2 s
        // mean lags by 0.1 s); spring 2, resting higher once heated, sooner.
        let p = &s.springs[0];
        assert!(p.reached_target, "{p:?}");
        assert!((p.heat_s - 4.1).abs() < 0.15, "{p:?}");
        assert!((p.rise_n_per_s - 3.3 / 4.1).abs() < 0.05, "{p:?}");
        assert!(p.fall_n_per_s > 0.0, "{p:?}");
        assert!(s.springs[1].reached_target && s.springs[1].heat_s < p.heat_s);
        // Spring 3's heater can only give 2.2 N: reported, not a failure.
        let weak = &s.springs[2];
        assert!(!weak.reached_target && weak.heat_s >= 20.0, "{weak:?}");
        assert!(weak.reach_n > 2.0 && weak.reach_n < 2.25, "{weak:?}");
        // Spring 2 cools back only to 0.9 N (+ what is left after 30 s: e^(−6) of 2.6 N).
        let warm = s.springs[1].warm_floor_n();
        assert!((warm - 0.9).abs() < 0.02, "{warm}");
        assert!((s.springs[0].warm_floor_n() - 0.2).abs() < 0.02);
        // The curve starts near the reach and falls.
        let c = &s.springs[0].cooling_curve;
        assert!(c[0].1 > 3.0 && c.last().unwrap().1 < c[0].1);
        // The heating curve: one point per 0.5 s of the 4.1 s heating, rising from the rest
        // to the target.
        let h = &s.springs[0].heating_curve;
        assert_eq!(h.len(), 9, "{h:?}");
        assert!(h[0].1 < 0.6 && h.last().unwrap().1 > 3.2, "{h:?}");
        assert!(
            h.windows(2).all(|w| w[1].0 > w[0].0 && w[1].1 > w[0].1),
            "{h:?}"
        );
        let mid = s.springs[0].cooled_to_n(5.0).unwrap();
        assert!((mid - (0.2 + 3.3 * (-1.0f64).exp())).abs() < 0.05, "{mid}");
        assert_eq!(s.springs[0].cooled_to_n(31.0), None);
        assert!(s.duration_s > 3.0 * 30.0);
        // The floor a run must use: spring 2's warm floor + the margin; the others' nominal.
        let raised = s.floor_for_n(&[1, 2, 3], 0.5, 3.5);
        let rest = s.at_rest(&[1, 2, 3]);
        assert!((rest.cold_rest_n - 0.2).abs() < 1e-3, "{rest:?}");
        assert!((raised - (warm + 0.5 - rest.cold_rest_n)).abs() < 1e-12);
        assert_eq!(s.floor_for_n(&[1, 3], 0.5, 3.5), 0.5);
        assert_eq!(s.floor_for_n(&[2], 0.5, 1.0), 1.0, "capped");
        let j = s.json();
        assert_eq!(j["springs"][1]["reached_target"], true);
        assert!(j["springs"][2]["reach_n"].as_f64().unwrap() < 2.25);
    }

    #[test]
    fn a_fan_gets_a_second_cooling_per_spring_and_its_speed_up() {
        let config = ShakedownConfig {
            heat_max_s: 20.0,
            cool_s: 30.0,
            ..ShakedownConfig::default()
        };
        let without = run_shakedown(&mut Springs::new(), &config).unwrap();
        assert!(without.springs.iter().all(|p| p.fan.is_none()));
        assert!(
            without.json()["springs"][0]
                .get("fan_fall_n_per_s")
                .is_none()
        );
        let mut hw = Springs::new();
        hw.fan_tau_s = Some(1.25);
        let s = run_shakedown(&mut hw, &config).unwrap();
        assert_eq!(
            (hw.duty, hw.fan_duty),
            ([0.0; 3], 0.0),
            "all off at the end"
        );
        // The fan-off part is the same measurement as without a fan.
        assert_eq!(s.springs[0].fall_n_per_s, without.springs[0].fall_n_per_s);
        for p in &s.springs[..2] {
            // First order: the fall to half-way takes τ ln 2, so the speed-up is the ratio of
            // the time constants (5 / 1.25), within the curve's 0.5 s steps.
            let k = p.fan_speedup().unwrap();
            assert!((k - 4.0).abs() < 0.8, "{k} {p:?}");
            assert!(p.fan.as_ref().unwrap().cooling_curve.len() == 60);
        }
        // Spring 3 never gets near the target, yet both its falls are measured.
        assert!(s.springs[2].fan_speedup().unwrap() > 3.0);
        let j = s.json();
        assert!(j["springs"][1]["fan_fall_n_per_s"].as_f64().unwrap() > 0.0);
        assert!(j["springs"][1]["fan_speedup"].as_f64().unwrap() > 3.0);
        assert!(s.duration_s > 6.0 * 30.0);
    }

    #[test]
    fn raised_floor_only_beyond_the_tolerance_with_the_measured_margin() {
        let rest = AtRest {
            cold_rest_n: 0.2,
            noise_n: 0.004,
        };
        // Ten σ: 0.04 N.
        assert_eq!(raised_floor_n(0.5 + 0.039, 0.5, 3.5, &rest), 0.5);
        let r = raised_floor_n(0.5 + 0.041, 0.5, 3.5, &rest);
        assert!((r - (0.541 + 0.3)).abs() < 1e-12, "{r}");
        // A noisier cell tolerates more; a spring resting higher cold keeps a smaller margin.
        let noisy = AtRest {
            noise_n: 0.01,
            ..rest
        };
        assert_eq!(raised_floor_n(0.59, 0.5, 3.5, &noisy), 0.5);
        let high = AtRest {
            cold_rest_n: 0.35,
            ..rest
        };
        let r = raised_floor_n(0.8, 0.5, 3.5, &high);
        assert!((r - 0.95).abs() < 1e-12, "{r}");
        // Cold rest above the nominal floor: the margin is the tolerance, never negative.
        let above = AtRest {
            cold_rest_n: 0.7,
            ..rest
        };
        let r = raised_floor_n(0.8, 0.5, 3.5, &above);
        assert!((r - 0.84).abs() < 1e-12, "{r}");
        assert_eq!(raised_floor_n(0.8, 0.5, 0.82, &rest), 0.82, "capped");
    }

    #[test]
    fn bad_config_and_bad_readings_are_errors_with_the_value() {
        let mut hw = Springs::new();
        for (config, name) in [
            (
                ShakedownConfig {
                    target_n: 9.0,
                    ..ShakedownConfig::default()
                },
                "target_n",
            ),
            (
                ShakedownConfig {
                    cool_s: f64::NAN,
                    ..ShakedownConfig::default()
                },
                "cool_s",
            ),
        ] {
            match run_shakedown(&mut hw, &config) {
                Err(ShakedownError::BadConfig { name: n, .. }) => assert_eq!(n, name),
                other => panic!("{name}: {other:?}"),
            }
        }
        assert_eq!(hw.time_s, 0.0, "nothing moved");
        hw.nan_after_s = Some(12.0);
        match run_shakedown(&mut hw, &ShakedownConfig::default()) {
            Err(ShakedownError::BadReading { spring: 2, .. }) => {}
            other => panic!("{other:?}"),
        }
        assert_eq!(hw.duty, [0.0; 3], "heaters off after the error");
    }
}
