//! The carried mass while the robot moves, from the measured tensions alone.
//!
//! The load cells do not see the load: its weight bends the robot, which changes the tendon
//! paths, which stretches the springs. While the tension loop holds the tensions the loop
//! itself hides a slow change (the heating takes it up); what it cannot hide is the spring's
//! elastic answer to a load that changes faster than the springs can heat or cool: at the
//! springs' present temperature a change `Δw` moves the tensions at once by
//!
//! `ΔF = (I − k·∂ℓ/∂F)⁻¹ · k · ∂ℓ/∂w · Δw = h·Δw`
//!
//! (`k` the identified spring stiffness, `ℓ` the model's tendon path lengths at the present
//! shape, `∂ℓ/∂F` through the estimator's friction state; [`Sensor::load_response`]).
//!
//! Every cycle the observer tests for a step between the last [`LoadObserverConfig::before_cycles`]
//! readings and the [`LoadObserverConfig::after_cycles`] after them: per tendon a straight line
//! through the readings before (the heating's own trend) is extrapolated over the readings
//! after, and the innovation `ν` is the mean after minus the line there; its variance `r` is
//! the line's residual variance (the cells' noise and the heating's wiggle, measured in that
//! very window) times `1/M + 1/N + (x̄_after − x̄_before)²/Sxx`. The least-squares step
//! `Δŵ = hᵀR⁻¹ν / hᵀR⁻¹h` (σ_Δ² = 1/hᵀR⁻¹h) is followed while it stands out,
//! `|Δŵ|/σ_Δ > detect_sigmas`, to its peak (the first cycle its statistic falls: the step then
//! sits at the windows' boundary); the step at the peak is taken when the three innovations
//! agree with a load (the misfit `χ²` of `ν − h·Δŵ` over its two degrees of freedom at most
//! [`LoadObserverConfig::max_misfit`], each tendon's variance `r_i + (model·Δŵ·h_i)²`: the
//! model's response is not the robot's), its σ_Δ is at most
//! [`LoadObserverConfig::max_step_sigma_kg`] (a pose where the tensions barely answer a load
//! gives no evidence), what the loop asked for ran straight through the windows (a corner
//! of the drawing turns it, and the loop's lag is no load), and the loop was holding its
//! tensions before it: the line's change over the window before and the mean error there
//! (what the loop was still closing), each read as a load the way the step is, are at most
//! [`LoadObserverConfig::max_trend_ratio`] and [`LoadObserverConfig::max_standing_ratio`]
//! times the step (a loop swinging through its own transient bends away from any line by about
//! the error it is closing), and no tendon carrying [`LoadObserverConfig::evidence_share`] of
//! the step's information had its heater off in the window before (a duty at most
//! [`LoadObserverConfig::heater_off_duty`]: the loop at its limit while the spring cools by
//! itself); then the windows start afresh. Otherwise the mass holds. The carried
//! mass is a random walk: its variance grows by `drift²·dt` every cycle (a load that changes
//! too slowly to show as a step is not seen, and the 1σ says so), and by
//! `σ_Δ² + (model·Δŵ)²` at every step taken (the model's load response is not the robot's:
//! [`LoadObserverConfig::model_rel_uncertainty`]).
//!
//! So the rate of response is the step test's: a step is taken about `after_cycles` after it
//! happens, or not at all; a ramp slower than the springs' heating is not followed. Longer
//! windows see smaller steps and take them later; a lower `detect_sigmas` takes smaller steps
//! and more false ones on a constant load.

use super::Sensor;
use serde::Serialize;

/// How the online load estimate runs.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct LoadObserverConfig {
    /// The springs' stiffness at constant heating, N/m (identified, never the plant's).
    pub spring_stiffness_n_per_m: f64,
    /// 1σ of the load the run starts with (told or weighed), kg.
    pub initial_sigma_kg: f64,
    /// Growth of the mass's 1σ, kg/√s (what a change too slow to show as a step may add).
    pub drift_kg_per_sqrt_s: f64,
    /// Readings before a tested step (the trend's line is fitted to them).
    pub before_cycles: usize,
    /// Readings after a tested step.
    pub after_cycles: usize,
    /// A step is taken when it is this many of its σ away from zero.
    pub detect_sigmas: f64,
    /// Largest misfit of the three innovations to a load step (χ² per degree of freedom).
    pub max_misfit: f64,
    /// Largest 1σ of a step that is taken, kg: where the tensions barely answer a load (the
    /// robot nearly straight) a step that stands out is a transient of the heating, not a
    /// load.
    pub max_step_sigma_kg: f64,
    /// Largest change of the line before a step over its window, read as a load, as a
    /// multiple of the step.
    pub max_trend_ratio: f64,
    /// Largest mean tension error in the window before a step (what the loop was still
    /// closing), read as a load, as a multiple of the step.
    pub max_standing_ratio: f64,
    /// A duty at or below which a heater counts as off (the loop at its limit: it cannot cool
    /// the spring faster).
    pub heater_off_duty: f64,
    /// A tendon carrying at least this share of a step's information (`h_i²/r_i` over the
    /// sum) must have had its heater on through the window before the step.
    pub evidence_share: f64,
    /// Relative uncertainty of the model's load response, in each step's variance and in the
    /// misfit's.
    pub model_rel_uncertainty: f64,
    /// The load response is refreshed every this many cycles.
    pub refresh_every: u32,
}

impl Default for LoadObserverConfig {
    fn default() -> Self {
        Self {
            spring_stiffness_n_per_m: f64::NAN,
            initial_sigma_kg: 0.5e-3,
            drift_kg_per_sqrt_s: 0.05e-3,
            before_cycles: 50,
            after_cycles: 15,
            detect_sigmas: 6.5,
            max_misfit: 6.9,
            max_step_sigma_kg: 2e-3,
            max_trend_ratio: 1.0,
            max_standing_ratio: 1.5,
            heater_off_duty: 0.02,
            evidence_share: 0.4,
            model_rel_uncertainty: 0.2,
            refresh_every: 10,
        }
    }
}

/// Why the observer refused its configuration.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum LoadObserverError {
    /// A setting is out of range.
    #[error("load observer: {name} = {value} is out of range: {limit}")]
    BadConfig {
        /// The setting.
        name: &'static str,
        /// Its value.
        value: f64,
        /// The allowed range.
        limit: &'static str,
    },
}

/// The online load estimate (see the module's documentation).
#[derive(Debug, Clone)]
pub struct LoadObserver {
    config: LoadObserverConfig,
    mass_kg: f64,
    variance_kg2: f64,
    history_n: std::collections::VecDeque<[f64; 3]>,
    /// The desired tensions of the same cycles.
    desired_history_n: std::collections::VecDeque<[f64; 3]>,
    /// The duties of the same cycles.
    duty_history: std::collections::VecDeque<[f64; 3]>,
    candidate: Option<Candidate>,
    response: Option<[f64; 3]>,
    cycles: u64,
    last_time_s: Option<f64>,
    steps: u64,
}

impl LoadObserver {
    /// Starts at `mass_kg` (the load told or weighed before the run).
    pub fn new(config: LoadObserverConfig, mass_kg: f64) -> Result<Self, LoadObserverError> {
        let check = |name, value: f64, ok: bool, limit| {
            if ok && value.is_finite() {
                Ok(())
            } else {
                Err(LoadObserverError::BadConfig { name, value, limit })
            }
        };
        let c = &config;
        check(
            "spring stiffness (N/m)",
            c.spring_stiffness_n_per_m,
            c.spring_stiffness_n_per_m > 0.0 && c.spring_stiffness_n_per_m <= 1e4,
            "must be in (0, 1e4] N/m (identified)",
        )?;
        check(
            "initial sigma (kg)",
            c.initial_sigma_kg,
            c.initial_sigma_kg >= 0.0,
            "must be >= 0 kg",
        )?;
        check(
            "drift (kg/sqrt s)",
            c.drift_kg_per_sqrt_s,
            c.drift_kg_per_sqrt_s >= 0.0,
            "must be >= 0",
        )?;
        check(
            "cycles before a step",
            c.before_cycles as f64,
            (3..=1000).contains(&c.before_cycles),
            "must be in [3, 1000]",
        )?;
        check(
            "cycles after a step",
            c.after_cycles as f64,
            (1..=1000).contains(&c.after_cycles),
            "must be in [1, 1000]",
        )?;
        check(
            "detect sigmas",
            c.detect_sigmas,
            c.detect_sigmas > 0.0,
            "must be > 0",
        )?;
        check(
            "max misfit",
            c.max_misfit,
            c.max_misfit > 0.0,
            "must be > 0",
        )?;
        check(
            "max trend ratio",
            c.max_trend_ratio,
            c.max_trend_ratio > 0.0,
            "must be > 0",
        )?;
        check(
            "max standing ratio",
            c.max_standing_ratio,
            c.max_standing_ratio > 0.0,
            "must be > 0",
        )?;
        check(
            "heater off duty",
            c.heater_off_duty,
            (0.0..1.0).contains(&c.heater_off_duty),
            "must be in [0, 1)",
        )?;
        check(
            "evidence share",
            c.evidence_share,
            c.evidence_share > 0.0 && c.evidence_share <= 1.0,
            "must be in (0, 1]",
        )?;
        check(
            "model relative uncertainty",
            c.model_rel_uncertainty,
            c.model_rel_uncertainty >= 0.0,
            "must be >= 0",
        )?;
        check(
            "refresh every",
            f64::from(c.refresh_every),
            c.refresh_every >= 1,
            "must be >= 1",
        )?;
        check(
            "start mass (kg)",
            mass_kg,
            (0.0..=smarod_cosserat::MAX_LOAD_KG).contains(&mass_kg),
            "must be in [0, 0.5] kg",
        )?;
        Ok(Self {
            config,
            mass_kg,
            variance_kg2: config.initial_sigma_kg * config.initial_sigma_kg,
            history_n: std::collections::VecDeque::with_capacity(
                config.before_cycles + config.after_cycles + 1,
            ),
            desired_history_n: std::collections::VecDeque::with_capacity(
                config.before_cycles + config.after_cycles + 1,
            ),
            duty_history: std::collections::VecDeque::with_capacity(
                config.before_cycles + config.after_cycles + 1,
            ),
            candidate: None,
            response: None,
            cycles: 0,
            last_time_s: None,
            steps: 0,
        })
    }

    /// The carried mass now, kg.
    pub fn mass_kg(&self) -> f64 {
        self.mass_kg
    }

    /// Its 1σ, kg.
    pub fn sigma_kg(&self) -> f64 {
        self.variance_kg2.max(0.0).sqrt()
    }

    /// Steps taken so far.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// The configuration.
    pub fn config(&self) -> &LoadObserverConfig {
        &self.config
    }

    /// One cycle's measured tensions at `time_s`, the tensions the loop asked for in it
    /// (`desired_n`) and the duties it drove, after `sensor` took them (its shape and friction state give the load
    /// response). The test runs on the tension errors, measured − desired: what the loop asks
    /// for turns at the drawing's corners, the error does not.
    pub fn update(
        &mut self,
        time_s: f64,
        measured_n: [f64; 3],
        desired_n: [f64; 3],
        duties: [f64; 3],
        sensor: &Sensor,
    ) {
        let error_n = [0, 1, 2].map(|i| measured_n[i] - desired_n[i]);
        if !(time_s.is_finite() && error_n.iter().all(|f| f.is_finite())) {
            return;
        }
        let dt = self
            .last_time_s
            .map_or(0.0, |last| (time_s - last).max(0.0));
        self.last_time_s = Some(time_s);
        let drift = self.config.drift_kg_per_sqrt_s;
        self.variance_kg2 += drift * drift * dt;
        if self.response.is_none() || self.cycles % u64::from(self.config.refresh_every) == 0 {
            if let Some(h) = sensor.load_response(self.config.spring_stiffness_n_per_m) {
                self.response = Some(h);
            }
        }
        self.cycles += 1;
        let (n, m) = (self.config.before_cycles, self.config.after_cycles);
        self.history_n.push_back(error_n);
        self.desired_history_n.push_back(desired_n);
        self.duty_history.push_back(duties);
        if self.history_n.len() > n + m {
            self.history_n.pop_front();
            self.desired_history_n.pop_front();
            self.duty_history.pop_front();
        }
        let (Some(h), true) = (self.response, self.history_n.len() == n + m) else {
            return;
        };
        // The peak is the statistic's, whether or not that window may take a step: a window
        // refused on the way up must not end the rise early with a part of the step.
        let now = self
            .step_test(h)
            .filter(|x| x.sigmas > self.config.detect_sigmas);
        match (self.candidate, now) {
            (Some(c), Some(x)) if x.sigmas > c.sigmas => self.candidate = Some(x),
            (Some(c), _) => {
                self.candidate = None;
                if c.eligible {
                    self.take_step(c);
                    self.history_n.clear();
                    self.desired_history_n.clear();
                    self.duty_history.clear();
                }
            }
            (None, x) => self.candidate = x,
        }
    }

    /// The step at the windows' boundary (response `h`, N/kg), and whether it may be taken.
    fn step_test(&self, h: [f64; 3]) -> Option<Candidate> {
        let n = self.config.before_cycles;
        let m = self.config.after_cycles;
        let mut nu = [0.0; 3];
        let mut r = [0.0; 3];
        let mut trend = [0.0; 3];
        let mut standing = [0.0; 3];
        let mut straight = true;
        for i in 0..3 {
            let (innovation, variance, slope) = innovation(
                self.history_n.iter().map(|f| f[i]).take(n),
                self.history_n.iter().map(|f| f[i]).skip(n),
                n,
                m,
            )?;
            // What the loop asked for must run straight through the windows: a corner of the
            // drawing turns the desired tension, and the loop's lag behind it is no load.
            let (turn, _) = innovation_or_zero(
                self.desired_history_n.iter().map(|f| f[i]).take(n),
                self.desired_history_n.iter().map(|f| f[i]).skip(n),
                n,
                m,
            );
            straight &= turn.abs() <= SMOOTH_SIGMAS * variance.sqrt();
            nu[i] = innovation;
            r[i] = variance;
            trend[i] = slope * n as f64;
            standing[i] = self.history_n.iter().map(|f| f[i]).take(n).sum::<f64>() / n as f64;
        }
        let w = r.map(|v| 1.0 / v);
        let info: f64 = (0..3).map(|i| h[i] * h[i] * w[i]).sum();
        if !(info.is_finite() && info > 0.0) {
            return None;
        }
        let step_kg = (0..3).map(|i| h[i] * w[i] * nu[i]).sum::<f64>() / info;
        let var_step_kg2 = 1.0 / info;
        let sigmas = step_kg.abs() / var_step_kg2.sqrt();
        // The model's response is uncertain by its relative uncertainty: a large step misfits
        // by that much without being any less a load.
        let u = self.config.model_rel_uncertainty * step_kg;
        let misfit = (0..3)
            .map(|i| (nu[i] - h[i] * step_kg).powi(2) / (r[i] + (u * h[i]).powi(2)))
            .sum::<f64>()
            / 2.0;
        let informative = var_step_kg2.sqrt() <= self.config.max_step_sigma_kg;
        // The windows before, read as a load the way the step is: the line's change over them
        // and the mean error the loop was still closing. A step smaller than either is the
        // loop's own transient bending away from the line (a heater at its limit, a spring
        // catching up), not a load.
        let as_load = |y: &[f64; 3]| (0..3).map(|i| h[i] * w[i] * y[i]).sum::<f64>() / info;
        let quiet = as_load(&trend).abs() <= self.config.max_trend_ratio * step_kg.abs();
        let settled = as_load(&standing).abs() <= self.config.max_standing_ratio * step_kg.abs();
        // A tendon that carries the step's evidence had its heater on throughout the window
        // before: with it off the loop cannot cool that spring faster, and its tension error is
        // the spring cooling by itself.
        let heated = (0..3).all(|i| {
            h[i] * h[i] * w[i] / info < self.config.evidence_share
                || self
                    .duty_history
                    .iter()
                    .take(n)
                    .all(|d| d[i] > self.config.heater_off_duty)
        });
        Some(Candidate {
            step_kg,
            var_step_kg2,
            sigmas,
            eligible: informative
                && straight
                && quiet
                && settled
                && heated
                && misfit <= self.config.max_misfit,
        })
    }

    fn take_step(&mut self, c: Candidate) {
        let model = self.config.model_rel_uncertainty * c.step_kg;
        self.variance_kg2 += c.var_step_kg2 + model * model;
        self.mass_kg = (self.mass_kg + c.step_kg).clamp(0.0, smarod_cosserat::MAX_LOAD_KG);
        self.steps += 1;
    }
}

/// The desired tensions' own departure from a straight line over the windows may be at most
/// this many σ of the error's innovation for a step to be tested.
const SMOOTH_SIGMAS: f64 = 1.0;

/// [`innovation`], with a departure of 0 for readings that do not scatter (a straight line).
fn innovation_or_zero(
    before: impl Iterator<Item = f64>,
    after: impl Iterator<Item = f64>,
    n: usize,
    m: usize,
) -> (f64, f64) {
    let before: Vec<f64> = before.collect();
    let after: Vec<f64> = after.collect();
    let line = line_through(&before);
    let x_after = n as f64 + (m as f64 - 1.0) / 2.0;
    match line {
        Some((mean, slope, x_mean, _)) if after.len() == m => {
            let mean_after = after.iter().sum::<f64>() / m as f64;
            (mean_after - mean - slope * (x_after - x_mean), 0.0)
        }
        _ => (0.0, 0.0),
    }
}

/// Mean, slope, mean abscissa and residual variance of the least-squares line through `y`
/// (abscissae 0, 1, ...); `None` for fewer than three readings.
fn line_through(y: &[f64]) -> Option<(f64, f64, f64, f64)> {
    let n = y.len();
    if n < 3 {
        return None;
    }
    let nf = n as f64;
    let x_mean = (nf - 1.0) / 2.0;
    let y_mean = y.iter().sum::<f64>() / nf;
    let sxx: f64 = (0..n).map(|x| (x as f64 - x_mean).powi(2)).sum();
    let slope = (0..n)
        .map(|x| (x as f64 - x_mean) * (y[x] - y_mean))
        .sum::<f64>()
        / sxx;
    let residual2 = (0..n)
        .map(|x| (y[x] - y_mean - slope * (x as f64 - x_mean)).powi(2))
        .sum::<f64>()
        / (nf - 2.0);
    Some((y_mean, slope, x_mean, residual2))
}

/// A step the test found.
#[derive(Debug, Clone, Copy)]
struct Candidate {
    step_kg: f64,
    var_step_kg2: f64,
    sigmas: f64,
    /// It fits a load, is informative and the desired tensions ran straight.
    eligible: bool,
}

/// The mean of the `m` readings `after` minus the line through the `n` readings `before`
/// extrapolated over them, its variance from the line's residuals, and the line's slope per
/// reading; `None` when the readings do not fill the windows or do not scatter at all.
fn innovation(
    before: impl Iterator<Item = f64>,
    after: impl Iterator<Item = f64>,
    n: usize,
    m: usize,
) -> Option<(f64, f64, f64)> {
    let y: Vec<f64> = before.collect();
    let after: Vec<f64> = after.collect();
    if y.len() != n || after.len() != m {
        return None;
    }
    let (y_mean, slope, x_mean, residual2) = line_through(&y)?;
    let nf = n as f64;
    let sxx: f64 = (0..n).map(|x| (x as f64 - x_mean).powi(2)).sum();
    let x_after = nf + (m as f64 - 1.0) / 2.0;
    let predicted = y_mean + slope * (x_after - x_mean);
    let mean_after = after.iter().sum::<f64>() / m as f64;
    let variance = residual2 * (1.0 / m as f64 + 1.0 / nf + (x_after - x_mean).powi(2) / sxx);
    (variance > 0.0 && variance.is_finite()).then_some((mean_after - predicted, variance, slope))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sense::SenseConfig;

    /// A hanging paper robot held at one pose, readings with a deterministic 3 mN scatter; the
    /// load-cell tensions jump by the model's own response to `step_kg` at cycle 150.
    fn run(step_kg: f64) -> LoadObserver {
        run_with(LoadObserverConfig::default(), 0.0, |k| {
            if k >= 150 { step_kg } else { 0.0 }
        })
    }

    /// Every heater on at a third.
    const ON: [f64; 3] = [0.3; 3];

    /// The same pose and scatter, the tension errors at cycle `k` the model's response to
    /// `error_kg(k)` (what the loop has not closed, read as a load), with `gates`' settings,
    /// starting from `start_kg`.
    fn run_with(
        gates: LoadObserverConfig,
        start_kg: f64,
        error_kg: impl Fn(u32) -> f64,
    ) -> LoadObserver {
        run_driven(gates, start_kg, error_kg, |_| ON)
    }

    /// [`run_with`] with the duties of cycle `k` `duties(k)`.
    fn run_driven(
        gates: LoadObserverConfig,
        start_kg: f64,
        error_kg: impl Fn(u32) -> f64,
        duties: impl Fn(u32) -> [f64; 3],
    ) -> LoadObserver {
        let robot = smarod_cosserat::Robot::paper();
        let config = SenseConfig {
            noise_n: Some(0.003),
            ..SenseConfig::default()
        };
        let mut sensor = Sensor::new(&robot, config).unwrap();
        let observer_config = LoadObserverConfig {
            spring_stiffness_n_per_m: 30.0,
            ..gates
        };
        let mut observer = LoadObserver::new(observer_config, start_kg).unwrap();
        let desired_n = [1.2, 0.5, 0.5];
        let mut seed: u64 = 7;
        let mut scatter = || {
            // A uniform scatter of 3 mN rms from a linear congruential generator.
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 0.003 * 12f64.sqrt()
        };
        // The response at the pose (none before the first reading: the first carries no error).
        let mut h = [0.0; 3];
        for k in 0..300 {
            let t = f64::from(k) * 0.02;
            let e = error_kg(k);
            let measured_n = [0, 1, 2].map(|i| desired_n[i] + h[i] * e + scatter());
            sensor.update(t, measured_n).unwrap();
            if k == 0 {
                h = sensor.load_response(30.0).unwrap();
            }
            observer.update(t, measured_n, desired_n, duties(k), &sensor);
        }
        observer
    }

    #[test]
    fn a_10_g_step_in_the_tensions_is_taken_as_one_step_of_about_10_g() {
        let o = run(0.010);
        assert_eq!(o.steps(), 1);
        assert!((o.mass_kg() - 0.010).abs() < 1.5e-3, "{}", o.mass_kg());
        // Its 1σ carries the model's 20 % of the step besides the step's own.
        assert!(
            o.sigma_kg() > 0.2 * o.mass_kg() && o.sigma_kg() < 4e-3,
            "{}",
            o.sigma_kg()
        );
    }

    #[test]
    fn steady_tensions_take_no_step_and_the_sigma_grows_by_the_drift() {
        let o = run(0.0);
        assert_eq!(o.steps(), 0);
        assert_eq!(o.mass_kg(), 0.0);
        // 0.5 g at the start, (0.05 g)²/s over the 6 s.
        let want = (0.5e-3f64.powi(2) + 0.05e-3f64.powi(2) * 5.98).sqrt();
        assert!((o.sigma_kg() - want).abs() < 1e-6, "{}", o.sigma_kg());
    }

    /// Without the gates (ratios too large to bind), the same readings.
    fn ungated() -> LoadObserverConfig {
        LoadObserverConfig {
            max_trend_ratio: 1e9,
            max_standing_ratio: 1e9,
            ..LoadObserverConfig::default()
        }
    }

    #[test]
    fn a_loop_closing_half_a_standing_error_at_once_is_no_step() {
        // The loop held an error worth 20 g and closes 10 g of it in a cycle (a heater coming
        // off its limit): the jump alone is a 10 g step, twice smaller than the error before.
        let closing = |k| if k < 150 { -0.020 } else { -0.010 };
        let o = run_with(LoadObserverConfig::default(), 0.0, closing);
        assert_eq!((o.steps(), o.mass_kg()), (0, 0.0));
        let taken = run_with(ungated(), 0.0, closing);
        assert_eq!(taken.steps(), 1, "the readings show a step to refuse");
        // A true 10 g step on a loop that still has 5 g of error to close is taken.
        let o = run_with(LoadObserverConfig::default(), 0.0, |k| {
            if k < 150 { -0.005 } else { 0.005 }
        });
        assert_eq!(o.steps(), 1);
        assert!((o.mass_kg() - 0.010).abs() < 1.5e-3, "{}", o.mass_kg());
    }

    #[test]
    fn a_transient_that_stops_rising_is_no_step() {
        // The error rises by 60 g's worth a second from the start until cycle 150 and then
        // holds: the line through the rise overshoots the readings after by about 8 g.
        let transient = |k: u32| 0.060 * f64::from(k.min(150)) / 50.0;
        let o = run_with(LoadObserverConfig::default(), 0.050, transient);
        assert_eq!((o.steps(), o.mass_kg()), (0, 0.050));
        let taken = run_with(ungated(), 0.050, transient);
        assert_eq!(taken.steps(), 1, "the readings show a step to refuse");
        assert!(taken.mass_kg() < 0.045, "{}", taken.mass_kg());
    }

    #[test]
    fn a_step_after_the_pulled_springs_heater_was_off_is_no_step() {
        let step = |k| if k >= 150 { 0.010 } else { 0.0 };
        // Tendon 1 (pulled to 1.2 N) carries the evidence; its heater off for a moment in the
        // second before: the loop was at its limit there.
        let off_once = |k| if k == 120 { [0.0, 0.3, 0.3] } else { ON };
        let o = run_driven(LoadObserverConfig::default(), 0.0, step, off_once);
        assert_eq!((o.steps(), o.mass_kg()), (0, 0.0));
        let no_gate = LoadObserverConfig {
            evidence_share: 1.0,
            ..LoadObserverConfig::default()
        };
        let taken = run_driven(no_gate, 0.0, step, off_once);
        assert_eq!(taken.steps(), 1, "only the heater gate refuses it");
        // The slack tendons' heaters off (as they often are at the pretension) refuse nothing.
        let slack_off = |_| [0.3, 0.0, 0.0];
        let o = run_driven(LoadObserverConfig::default(), 0.0, step, slack_off);
        assert_eq!(o.steps(), 1);
        assert!((o.mass_kg() - 0.010).abs() < 1.5e-3, "{}", o.mass_kg());
    }

    #[test]
    fn an_unidentified_spring_stiffness_is_refused() {
        let e = LoadObserver::new(LoadObserverConfig::default(), 0.0).unwrap_err();
        assert!(e.to_string().contains("spring stiffness"), "{e}");
    }
}
