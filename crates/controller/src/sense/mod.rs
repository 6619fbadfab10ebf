//! Shape sensing from the three load-cell tensions: an estimator, not a single FK.
//!
//! Every reading goes through three stages:
//!
//! 1. **Tension filter** ([`TensionFilter`]), one per tendon: a constant-rate Kalman filter
//!    matched to the HX711: each reading is one conversion at
//!    [`SenseConfig::conversion_rate_hz`] (80 Hz), taken on average half a conversion period
//!    before it is read, so the filter predicts to the conversion's time; a reading repeated
//!    bit for bit (the loop ran faster than the converter) is not a new measurement. The
//!    reading noise is not a setting read off anything: it is estimated from the second
//!    differences of the first [`SenseConfig::noise_window`] readings (the run starts still
//!    or moving smoothly), unless the identified robot file gives it
//!    ([`SenseConfig::noise_n`]).
//! 2. **Friction state** per tendon, a Dahl-type state `s ∈ [−1, 1]` (+1 pulling in: the tip
//!    sees `T·exp(−μφ)`; −1 paying out: `T·exp(+μφ)`) driven by the change of the tendon's path
//!    length inside the robot: when the path shortens by `dx` the state moves toward +1 as
//!    `s ← 1 + (s − 1)·exp(−dx/x₀)` (and toward −1 when it lengthens), with
//!    `x₀` = [`SenseConfig::slip_length_m`]. It never flips at a threshold. Two things keep it
//!    honest: the path length first passes a play (backlash) of 3σ of the path noise that the
//!    filtered tensions' variance makes through the FK (noise alone does not slide a tendon
//!    back and forth and drag its state to mid-band), and the state is solved together with
//!    the shape it makes (a state change changes the effective tension, the bend and so the
//!    path: solving `s = dahl(s_old, slide(s))` instead of taking the slide of the last
//!    shape keeps it from overshooting and zig-zagging from reading to reading).
//! 3. **Forward kinematics** of the effective tensions (the identified robot's E, tip mass,
//!    with friction applied by the state above over the previous reading's bend angle),
//!    warm-started.
//!
//! The tip's uncertainty is propagated through the FK's Jacobian `J = ∂tip/∂T_eff`
//! (finite differences, refreshed every [`SenseConfig::jacobian_every`] updates):
//! `Σ_tip = J·Σ_eff·Jᵀ + σ_model²·I`, where `Σ_eff` is diagonal with the filtered tension's
//! variance (scaled by the friction factor) and the friction band
//! `(μ·φ·T_eff)²·((1 − |s|)²/3 + (s·σ_μ/μ)²)` (a state mid-band could be anywhere in what is
//! left of the band; a sliding tendon carries the identification's relative uncertainty of μ,
//! [`SenseConfig::mu_rel_uncertainty`]), and
//! `σ_model` is the identified model's tip residual ([`SenseConfig::model_sigma_m`], e.g. the
//! calibration's rms residual per axis). The scalar [`ShapeEstimate::tip_sigma_m`] is
//! `√trace Σ_tip` (the rms radial error); "inside the 2σ bound" means a tip error at most
//! twice that.
//!
//! **The bound checked where there is evidence.** The model term comes from poses the
//! calibration fitted, at rest; while the robot moves, on a plant unlike the one the defaults
//! were chosen on, the error can be larger (or smaller) than that. When a tracker is there,
//! [`Sensor::check_bound`] compares each estimate with the tracked tip and scales the whole
//! covariance by `k²`: an adaptive conformal update (Gibbs & Candès, *Adaptive conformal
//! inference under distribution shift*, NeurIPS 2021) on `ln k`,
//! `ln k ← ln k + γ·(miss − α)`, with a miss the tracked tip outside `2kσ`, the aimed-for
//! miss rate `α` = 1 − [`BoundCheck::coverage`] and `γ` = [`BoundCheck::gain`]. Whatever the
//! errors' distribution or how they correlate in time, the fraction of misses over `n` checks
//! stays within `(ln k_max − ln k_min + γ)/(γ·n)` of `α`. The estimate itself does not move;
//! [`ShapeEstimate::bound_scale`] says by how much the bound was widened (`k > 1`) or
//! narrowed, and [`SenseStats`] keeps the coverage the unchecked bound would have had.
//! Without a tracker `k` stays 1.
//!
//! ```
//! use smarod_controller::sense::{SenseConfig, Sensor};
//! let robot = smarod_cosserat::Robot::paper();
//! let mut sensor = Sensor::new(&robot, SenseConfig::default()).unwrap();
//! let mut last = None;
//! for k in 0..20 {
//!     last = Some(sensor.update(k as f64 / 50.0, [1.0, 0.5, 0.5]).unwrap());
//! }
//! let shape = last.unwrap();
//! assert!(shape.tip_m[0].abs() > 1e-3); // bent toward tendon 1
//! assert!(shape.tip_sigma_m > 0.0);
//! ```

mod filter;
mod load;

pub use filter::TensionFilter;
pub use load::{LoadObserver, LoadObserverConfig, LoadObserverError};

use serde::Serialize;
use smarod_cosserat::{BACKBONE_POINTS, FkInput, FkSolution, Friction, Gravity, Guess, Robot};

/// How the estimator runs.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SenseConfig {
    /// Rate of the readings, Hz (the loop's rate); used when two readings carry the same time.
    pub rate_hz: f64,
    /// Conversion rate of the load-cell amplifier, Hz (HX711 with RATE high: 80 Hz).
    pub conversion_rate_hz: f64,
    /// Reading noise, N rms, when the identified robot file gives it; `None`: estimated from
    /// the first [`SenseConfig::noise_window`] readings.
    pub noise_n: Option<f64>,
    /// Readings the noise estimate averages over.
    pub noise_window: u32,
    /// Largest rate of change of a tension's rate, N/s², the filter expects (its process
    /// noise): larger follows faster, smaller smooths more.
    pub tension_accel_n_per_s2: f64,
    /// Tendon slide over which the friction state moves 63 % of the way to the new direction
    /// (Dahl's characteristic length), m.
    pub slip_length_m: f64,
    /// Relative uncertainty of the identified friction coefficient (adds `μ·φ·T·this` to the
    /// effective tension's band).
    pub mu_rel_uncertainty: f64,
    /// The identified model's tip residual per axis, m (1σ).
    pub model_sigma_m: f64,
    /// The FK Jacobian is refreshed every this many updates.
    pub jacobian_every: u32,
    /// Carried mass, kg.
    pub load_kg: f64,
    /// Gravity direction in the base frame (unit vector).
    pub gravity: [f64; 3],
    /// How the bound is checked against a tracker ([`Sensor::check_bound`]).
    pub bound_check: BoundCheck,
}

/// The online check of the 2σ bound against a tracker (see the module's documentation).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct BoundCheck {
    /// Fraction of tracked tips the 2σ bound aims to hold.
    pub coverage: f64,
    /// Step of `ln k` per check (a miss widens the bound by `exp(γ·(1 − α))`, a hit narrows it
    /// by `exp(−γ·α)`).
    pub gain: f64,
    /// Smallest and largest scale `k` of the stated σ.
    pub scale_range: [f64; 2],
}

impl Default for BoundCheck {
    fn default() -> Self {
        // 0.95: the middle of what a 2σ bound of a roughly Gaussian error holds in 2-D (0.86)
        // and 3-D (0.99). γ = 0.05: a miss widens by 4.9 %, 19 hits narrow by the same; over
        // the heart's 9,882 checks the miss rate is within (ln 50 + γ)/(γ n) = 0.008 of α.
        Self {
            coverage: 0.95,
            gain: 0.05,
            scale_range: [0.2, 10.0],
        }
    }
}

impl Default for SenseConfig {
    fn default() -> Self {
        Self {
            rate_hz: 50.0,
            conversion_rate_hz: 80.0,
            noise_n: None,
            noise_window: 100,
            tension_accel_n_per_s2: 2.0,
            slip_length_m: 1e-3,
            mu_rel_uncertainty: 0.25,
            model_sigma_m: 0.0,
            jacobian_every: 5,
            load_kg: 0.0,
            gravity: Gravity::HANGING.unit(),
            bound_check: BoundCheck::default(),
        }
    }
}

/// Why the estimator refused a setting or a reading.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SenseError {
    /// A setting is out of range.
    #[error("{name} = {value} is out of range: {limit}")]
    BadConfig {
        /// The setting.
        name: &'static str,
        /// Its value.
        value: f64,
        /// The allowed range.
        limit: &'static str,
    },
    /// A reading is not a finite number.
    #[error("tension of spring {spring} is {tension_n} at {time_s:.2} s")]
    BadTension {
        /// Spring 1, 2 or 3.
        spring: usize,
        /// The reading, N.
        tension_n: f64,
        /// Time of the reading, s.
        time_s: f64,
    },
    /// The forward kinematics failed (the estimator keeps its filter and friction states;
    /// the next reading starts the solver cold).
    #[error("forward kinematics at {time_s:.2} s: {source}")]
    Fk {
        /// Time of the reading, s.
        time_s: f64,
        /// The solver's error.
        source: smarod_cosserat::Error,
    },
}

/// One estimate of the shape.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ShapeEstimate {
    /// Time of the reading, s.
    pub time_s: f64,
    /// Filtered load-cell tensions, N.
    pub tensions_n: [f64; 3],
    /// Tensions that reach the tip after friction, N.
    pub effective_tensions_n: [f64; 3],
    /// Friction state per tendon, −1 paying out … +1 pulling in.
    pub friction_state: [f64; 3],
    /// Reading noise per tendon the filter uses, N rms.
    pub noise_n: [f64; 3],
    /// Tip position, base frame, m.
    pub tip_m: [f64; 3],
    /// Backbone, base to tip, m.
    #[serde(skip)]
    pub backbone_m: [[f64; 3]; BACKBONE_POINTS],
    /// Angle between base and tip tangents, rad.
    pub bend_angle_rad: f64,
    /// Tip covariance, m².
    pub tip_covariance_m2: [[f64; 3]; 3],
    /// 1σ tip uncertainty, `√trace Σ_tip`, m (with the bound's scale).
    pub tip_sigma_m: f64,
    /// The scale `k` the tracker's check has put on σ (1: unchecked or unchanged).
    pub bound_scale: f64,
}

/// How well the estimate did against a true tip (the simulator's tracker).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct SenseStats {
    /// Estimates scored.
    pub samples: u64,
    /// Fraction of them whose true tip lay within 2σ of the estimate.
    pub coverage_2sigma: f64,
    /// Largest distance estimate–true tip, m.
    pub max_error_m: f64,
    /// Mean distance estimate–true tip, m.
    pub mean_error_m: f64,
    /// Mean 1σ, m.
    pub mean_sigma_m: f64,
    /// Fraction whose true tip lay within 2σ of the bound before the tracker's check (k = 1):
    /// what the tension-only bound alone would have held.
    pub coverage_2sigma_unchecked: f64,
    /// The bound's scale `k` at the end, and the smallest and largest it took.
    pub bound_scale: [f64; 3],
    /// Estimates checked against a tracker ([`Sensor::check_bound`]).
    pub bound_checks: u64,
}

/// The shape estimator.
#[derive(Debug, Clone)]
pub struct Sensor {
    fk_robot: Robot,
    mu: f64,
    config: SenseConfig,
    gravity: Gravity,
    filters: [TensionFilter; 3],
    friction_state: [f64; 3],
    last_solve: Option<LastSolve>,
    play_m: Option<[f64; 3]>,
    bend_angle_rad: f64,
    guess: Guess,
    jacobian: Option<Jacobians>,
    updates: u64,
    last: Option<ShapeEstimate>,
    scored: u64,
    inside: u64,
    inside_unchecked: u64,
    bound_scale: f64,
    bound_scale_range: [f64; 2],
    bound_checks: u64,
    max_error_m: f64,
    sum_error_m: f64,
    sum_sigma_m: f64,
}

/// Finite-difference step of the Jacobian, N.
const JACOBIAN_STEP_N: f64 = 0.02;

/// Half-width of the path-length play in standard deviations of the path's noise: a move the
/// tension noise alone would make less than once in 300 readings (Gaussian, two-sided).
const PLAY_SIGMAS: f64 = 3.0;

/// Bisection steps of the friction state (2⁻⁴⁰ of the band).
const STATE_BISECTIONS: u32 = 40;

/// Gauss–Seidel sweeps over the three tendons' states.
const STATE_SWEEPS: u32 = 3;

/// ∂tip/∂T_eff and ∂(path lengths)/∂T_eff at the last refresh.
#[derive(Debug, Clone, Copy)]
struct Jacobians {
    tip: [[f64; 3]; 3],
    lengths: [[f64; 3]; 3],
}

/// The last solved shape's tendon path lengths and the effective tensions that made it.
#[derive(Debug, Clone, Copy)]
struct LastSolve {
    lengths_m: [f64; 3],
    effective_n: [f64; 3],
}

/// Dahl's law integrated exactly over a monotone slide `pull_in_m` (> 0: pulled in).
fn dahl(state: f64, pull_in_m: f64, slip_length_m: f64) -> f64 {
    let target = if pull_in_m >= 0.0 { 1.0 } else { -1.0 };
    target + (state - target) * (-pull_in_m.abs() / slip_length_m).exp()
}

/// The play (backlash) operator: the output follows `input` only once it is more than
/// `half_width` away. A bound that is not a number leaves the output where it was (where
/// `clamp` would panic).
fn play(output: f64, input: f64, half_width: f64) -> f64 {
    output.max(input - half_width).min(input + half_width)
}

impl Sensor {
    /// An estimator for the identified `robot` (its friction coefficient is applied by the
    /// friction state; E, tip mass and the rest by the FK).
    pub fn new(robot: &Robot, config: SenseConfig) -> Result<Self, SenseError> {
        let check = |name, value: f64, ok: bool, limit| {
            if ok && value.is_finite() {
                Ok(())
            } else {
                Err(SenseError::BadConfig { name, value, limit })
            }
        };
        check(
            "rate (Hz)",
            config.rate_hz,
            config.rate_hz > 0.0,
            "must be > 0 Hz",
        )?;
        check(
            "conversion rate (Hz)",
            config.conversion_rate_hz,
            config.conversion_rate_hz > 0.0,
            "must be > 0 Hz",
        )?;
        if let Some(n) = config.noise_n {
            check("noise (N)", n, n > 0.0, "must be > 0 N")?;
        }
        check(
            "noise window",
            f64::from(config.noise_window),
            config.noise_window >= 3,
            "must be >= 3 readings",
        )?;
        check(
            "tension acceleration (N/s^2)",
            config.tension_accel_n_per_s2,
            config.tension_accel_n_per_s2 > 0.0,
            "must be > 0 N/s^2",
        )?;
        check(
            "slip length (m)",
            config.slip_length_m,
            config.slip_length_m > 0.0,
            "must be > 0 m",
        )?;
        check(
            "mu relative uncertainty",
            config.mu_rel_uncertainty,
            config.mu_rel_uncertainty >= 0.0,
            "must be >= 0",
        )?;
        check(
            "model sigma (m)",
            config.model_sigma_m,
            config.model_sigma_m >= 0.0,
            "must be >= 0 m",
        )?;
        let b = config.bound_check;
        check(
            "bound coverage",
            b.coverage,
            b.coverage > 0.0 && b.coverage < 1.0,
            "must be in (0, 1)",
        )?;
        check("bound gain", b.gain, b.gain >= 0.0, "must be >= 0")?;
        check(
            "bound smallest scale",
            b.scale_range[0],
            b.scale_range[0] > 0.0 && b.scale_range[0] <= 1.0,
            "must be in (0, 1]",
        )?;
        check(
            "bound largest scale",
            b.scale_range[1],
            b.scale_range[1] >= 1.0,
            "must be >= 1",
        )?;
        check(
            "jacobian every",
            f64::from(config.jacobian_every),
            config.jacobian_every >= 1,
            "must be >= 1",
        )?;
        check(
            "load (kg)",
            config.load_kg,
            (0.0..=smarod_cosserat::MAX_LOAD_KG).contains(&config.load_kg),
            "must be in [0, 0.5] kg",
        )?;
        let gravity = Gravity::new(config.gravity).map_err(|_| SenseError::BadConfig {
            name: "gravity (norm)",
            value: config.gravity.iter().map(|g| g * g).sum::<f64>().sqrt(),
            limit: "must be a unit vector",
        })?;
        let mu = robot.friction.mu();
        check("friction mu", mu, mu >= 0.0, "must be >= 0")?;
        let mut fk_robot = *robot;
        fk_robot.friction = Friction::None;
        let filter = TensionFilter::new(
            config.conversion_rate_hz,
            config.tension_accel_n_per_s2,
            config.noise_n,
            config.noise_window,
        );
        Ok(Self {
            fk_robot,
            mu,
            config,
            gravity,
            filters: [filter.clone(), filter.clone(), filter],
            friction_state: [1.0; 3],
            last_solve: None,
            play_m: None,
            bend_angle_rad: 0.0,
            guess: Guess::default(),
            jacobian: None,
            updates: 0,
            last: None,
            scored: 0,
            inside: 0,
            inside_unchecked: 0,
            bound_scale: 1.0,
            bound_scale_range: [1.0, 1.0],
            bound_checks: 0,
            max_error_m: 0.0,
            sum_error_m: 0.0,
            sum_sigma_m: 0.0,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &SenseConfig {
        &self.config
    }

    /// The last estimate, if any update succeeded.
    pub fn last(&self) -> Option<&ShapeEstimate> {
        self.last.as_ref()
    }

    /// One reading of the three load cells at `time_s` → the shape.
    pub fn update(
        &mut self,
        time_s: f64,
        tensions_n: [f64; 3],
    ) -> Result<ShapeEstimate, SenseError> {
        for (i, &t) in tensions_n.iter().enumerate() {
            if !t.is_finite() {
                return Err(SenseError::BadTension {
                    spring: i + 1,
                    tension_n: t,
                    time_s,
                });
            }
        }
        if !time_s.is_finite() {
            return Err(SenseError::BadConfig {
                name: "time (s)",
                value: time_s,
                limit: "must be finite",
            });
        }
        self.updates += 1;
        let max_n = self.fk_robot.max_tension_n;
        let mut filtered = [0.0; 3];
        let mut variance = [0.0; 3];
        let mut noise = [0.0; 3];
        for i in 0..3 {
            let f = &mut self.filters[i];
            f.update(time_s, tensions_n[i], self.config.rate_hz);
            filtered[i] = f.tension_n().clamp(0.0, max_n);
            variance[i] = f.variance_n2();
            noise[i] = f.noise_n();
        }
        let phi = self.bend_angle_rad;
        let mu_phi = self.mu * phi;
        // Friction state: each tendon's slide since the last reading, solved together with
        // the effective tension the state gives (the state changes the shape, which changes
        // the slide).
        if let (Some(j), Some(last)) = (self.jacobian, self.last_solve) {
            // The jitter of a filtered tension: its variance, but never more than a raw
            // reading's (a stale reading's variance grows without the estimate moving).
            let jitter = [0, 1, 2].map(|i| variance[i].min(noise[i] * noise[i]));
            self.friction_state = self.slide(&j, &last, filtered, jitter, mu_phi);
        }
        let mut effective = [0.0; 3];
        for i in 0..3 {
            effective[i] =
                (filtered[i] * (-mu_phi * self.friction_state[i]).exp()).clamp(0.0, max_n);
        }
        let solved = self.solve(effective).and_then(|fk| {
            let finite = fk.backbone_m.iter().flatten().all(|v| v.is_finite())
                && fk.tendon_lengths_m.iter().all(|v| v.is_finite())
                && fk.bend_angle_rad.is_finite();
            if finite {
                Ok(fk)
            } else {
                Err(smarod_cosserat::Error::NonFinite { what: "shape" })
            }
        });
        let fk = match solved {
            Ok(fk) => fk,
            Err(source) => {
                self.guess = Guess::default();
                self.jacobian = None;
                self.last_solve = None;
                return Err(SenseError::Fk { time_s, source });
            }
        };
        if self.play_m.is_none() {
            self.play_m = Some(fk.tendon_lengths_m);
        }
        self.last_solve = Some(LastSolve {
            lengths_m: fk.tendon_lengths_m,
            effective_n: effective,
        });
        self.bend_angle_rad = fk.bend_angle_rad;

        let refresh = self.jacobian.is_none()
            || (self.updates - 1) % u64::from(self.config.jacobian_every) == 0;
        if refresh {
            self.jacobian = self.jacobian_at(effective, &fk);
        }
        let mut cov = [[0.0; 3]; 3];
        if let Some(Jacobians { tip: j, .. }) = self.jacobian {
            let mu_phi_now = self.mu * fk.bend_angle_rad;
            let mut var_eff = [0.0; 3];
            for i in 0..3 {
                let state = self.friction_state[i];
                let factor = (-mu_phi_now * state).exp();
                // ∂T_eff/∂s = −μφ·T_eff and ∂T_eff/∂μ = −φ·s·T_eff: the state's spread
                // (uniform over what is left of the band) and μ's, independent.
                let sigma_state = (1.0 - state.abs()) / 3f64.sqrt();
                let sigma_mu = state * self.config.mu_rel_uncertainty;
                let band = mu_phi_now * effective[i] * sigma_state.hypot(sigma_mu);
                var_eff[i] = factor * factor * variance[i] + band * band;
            }
            for a in 0..3 {
                for b in 0..3 {
                    cov[a][b] = (0..3).map(|i| j[a][i] * var_eff[i] * j[b][i]).sum();
                }
            }
        }
        let model = self.config.model_sigma_m * self.config.model_sigma_m;
        for (a, row) in cov.iter_mut().enumerate() {
            row[a] += model;
        }
        let k2 = self.bound_scale * self.bound_scale;
        for row in &mut cov {
            for v in row.iter_mut() {
                *v *= k2;
            }
        }
        let trace = cov[0][0] + cov[1][1] + cov[2][2];
        let estimate = ShapeEstimate {
            time_s,
            tensions_n: filtered,
            effective_tensions_n: effective,
            friction_state: self.friction_state,
            noise_n: noise,
            tip_m: fk.tip_position_m,
            backbone_m: fk.backbone_m,
            bend_angle_rad: fk.bend_angle_rad,
            tip_covariance_m2: cov,
            tip_sigma_m: trace.max(0.0).sqrt(),
            bound_scale: self.bound_scale,
        };
        self.last = Some(estimate.clone());
        Ok(estimate)
    }

    /// Scores the last estimate against a true tip (coverage of the 2σ bound, error).
    pub fn score(&mut self, true_tip_m: [f64; 3]) {
        let Some(est) = &self.last else { return };
        let e = dist3(est.tip_m, true_tip_m);
        self.scored += 1;
        if e <= 2.0 * est.tip_sigma_m {
            self.inside += 1;
        }
        if e <= 2.0 * est.tip_sigma_m / est.bound_scale {
            self.inside_unchecked += 1;
        }
        self.max_error_m = self.max_error_m.max(e);
        self.sum_error_m += e;
        self.sum_sigma_m += est.tip_sigma_m;
    }

    /// Scores so far; `None` before the first [`Sensor::score`].
    pub fn stats(&self) -> Option<SenseStats> {
        (self.scored > 0).then(|| {
            let n = self.scored as f64;
            SenseStats {
                samples: self.scored,
                coverage_2sigma: self.inside as f64 / n,
                max_error_m: self.max_error_m,
                mean_error_m: self.sum_error_m / n,
                mean_sigma_m: self.sum_sigma_m / n,
                coverage_2sigma_unchecked: self.inside_unchecked as f64 / n,
                bound_scale: [
                    self.bound_scale,
                    self.bound_scale_range[0],
                    self.bound_scale_range[1],
                ],
                bound_checks: self.bound_checks,
            }
        })
    }

    /// Checks the last estimate's 2σ bound against a tracked tip and updates its scale `k`
    /// for the next estimates (the module's documentation says how). Call it after
    /// [`Sensor::score`] for the same tip, so that a score never sees its own check.
    pub fn check_bound(&mut self, tracked_tip_m: [f64; 3]) {
        let Some(est) = &self.last else { return };
        let b = self.config.bound_check;
        let e = dist3(est.tip_m, tracked_tip_m);
        if !e.is_finite() || !est.tip_sigma_m.is_finite() {
            return;
        }
        let miss = if e > 2.0 * est.tip_sigma_m { 1.0 } else { 0.0 };
        let ln_k = self.bound_scale.ln() + b.gain * (miss - (1.0 - b.coverage));
        self.bound_scale = ln_k.exp().clamp(b.scale_range[0], b.scale_range[1]);
        self.bound_scale_range = [
            self.bound_scale_range[0].min(self.bound_scale),
            self.bound_scale_range[1].max(self.bound_scale),
        ];
        self.bound_checks += 1;
    }

    /// Sets the carried mass the forward kinematics uses from the next reading on, kg.
    pub fn set_load_kg(&mut self, load_kg: f64) {
        self.config.load_kg = load_kg;
    }

    /// The load-cell tensions' elastic answer to the carried mass at the last estimate's shape
    /// and friction state, N/kg: `h = (I − k·∂ℓ/∂F)⁻¹·k·∂ℓ/∂w` for springs of stiffness
    /// `spring_stiffness_n_per_m` at constant heating ([`LoadObserver`]); `None` before the
    /// first estimate or when a probe fails.
    pub fn load_response(&self, spring_stiffness_n_per_m: f64) -> Option<[f64; 3]> {
        let (last, est, j) = (self.last_solve?, self.last.as_ref()?, self.jacobian?);
        let k = spring_stiffness_n_per_m;
        let mut input = self.input(last.effective_n);
        let base = self
            .fk_robot
            .forward(&input, &mut self.guess.clone())
            .ok()?;
        input.load_kg += LOAD_STEP_KG;
        let probe = self
            .fk_robot
            .forward(&input, &mut self.guess.clone())
            .ok()?;
        let dl_dw = [0, 1, 2]
            .map(|a| (probe.tendon_lengths_m[a] - base.tendon_lengths_m[a]) / LOAD_STEP_KG);
        // ∂ℓ/∂F through the friction factor of each tendon (T_eff = F·factor).
        let factor = [0, 1, 2].map(|i| {
            if est.tensions_n[i] > 1e-9 {
                last.effective_n[i] / est.tensions_n[i]
            } else {
                1.0
            }
        });
        let mut a = [[0.0; 3]; 3];
        for (r, row) in a.iter_mut().enumerate() {
            for (c, v) in row.iter_mut().enumerate() {
                *v = f64::from(u8::from(r == c)) - k * j.lengths[r][c] * factor[c];
            }
        }
        let h = solve3(a, dl_dw.map(|d| k * d))?;
        h.iter().all(|v| v.is_finite()).then_some(h)
    }

    fn input(&self, effective_n: [f64; 3]) -> FkInput {
        let mut input = FkInput::new(effective_n);
        input.load_kg = self.config.load_kg;
        input.gravity = self.gravity;
        input
    }

    fn solve(&mut self, effective_n: [f64; 3]) -> Result<FkSolution, smarod_cosserat::Error> {
        let input = self.input(effective_n);
        self.fk_robot.forward(&input, &mut self.guess)
    }

    /// The friction states after the slide from the last solve to the filtered tensions
    /// `filtered_n` (jitter variance `variance_n2`), with `mu_phi` = μ·φ of the last shape.
    ///
    /// Tendon i's path length is linear in the effective tensions around the last solve,
    /// `L(s) = L_last + G·(T_eff(s) − T_eff_last)`, `T_eff,j = T_j·exp(−μφ·s_j)`; it passes a
    /// play of half-width [`PLAY_SIGMAS`] × the path noise the filtered tensions' variance makes
    /// through `G` (so the noise alone does not slide the tendon back and forth), and the state
    /// is the root of `s = dahl(s_old, y_old − y(L(s)))`. That residual increases with `s`
    /// (more state, less effective tension, a longer path, less pull-in), so each tendon's root
    /// is unique and found by bisection on [−1, 1]; a few Gauss–Seidel sweeps couple the
    /// tendons. Solving the state with the shape it makes is what keeps it from overshooting
    /// and zig-zagging from reading to reading.
    fn slide(
        &mut self,
        j: &Jacobians,
        last: &LastSolve,
        filtered_n: [f64; 3],
        variance_n2: [f64; 3],
        mu_phi: f64,
    ) -> [f64; 3] {
        let old = self.friction_state;
        let g = j.lengths;
        let play_old = self.play_m.unwrap_or(last.lengths_m);
        let eff = |i: usize, s: f64| filtered_n[i] * (-mu_phi * s).exp();
        let mut width = [0.0; 3];
        for (i, w) in width.iter_mut().enumerate() {
            let var: f64 = (0..3)
                .map(|k| {
                    let f = (-mu_phi * old[k]).exp();
                    (g[i][k] * f).powi(2) * variance_n2[k]
                })
                .sum();
            *w = PLAY_SIGMAS * var.sqrt();
        }
        let x0 = self.config.slip_length_m;
        let mut s = old;
        let length = |i: usize, s: &[f64; 3]| {
            last.lengths_m[i]
                + (0..3)
                    .map(|k| g[i][k] * (eff(k, s[k]) - last.effective_n[k]))
                    .sum::<f64>()
        };
        for _ in 0..STATE_SWEEPS {
            for i in 0..3 {
                let residual = |si: f64, s: &[f64; 3]| {
                    let mut trial = *s;
                    trial[i] = si;
                    let y = play(play_old[i], length(i, &trial), width[i]);
                    si - dahl(old[i], play_old[i] - y, x0)
                };
                let (mut lo, mut hi) = (-1.0f64, 1.0f64);
                for _ in 0..STATE_BISECTIONS {
                    let mid = 0.5 * (lo + hi);
                    if residual(mid, &s) > 0.0 {
                        hi = mid;
                    } else {
                        lo = mid;
                    }
                }
                s[i] = 0.5 * (lo + hi);
            }
        }
        let mut play_new = play_old;
        for i in 0..3 {
            play_new[i] = play(play_old[i], length(i, &s), width[i]);
        }
        self.play_m = Some(play_new);
        s
    }

    /// ∂tip/∂T_eff and ∂L/∂T_eff by forward differences from the solved shape; `None` if a
    /// probe fails.
    fn jacobian_at(&self, effective_n: [f64; 3], fk: &FkSolution) -> Option<Jacobians> {
        let max_n = self.fk_robot.max_tension_n;
        let mut j = [[0.0; 3]; 3];
        let mut jl = [[0.0; 3]; 3];
        for i in 0..3 {
            let mut t = effective_n;
            // Step down near the top of the range so the probe stays inside it.
            let h = if t[i] + JACOBIAN_STEP_N <= max_n {
                JACOBIAN_STEP_N
            } else {
                -JACOBIAN_STEP_N
            };
            t[i] += h;
            let mut guess = self.guess;
            let probe = self.fk_robot.forward(&self.input(t), &mut guess).ok()?;
            for a in 0..3 {
                j[a][i] = (probe.tip_position_m[a] - fk.tip_position_m[a]) / h;
                jl[a][i] = (probe.tendon_lengths_m[a] - fk.tendon_lengths_m[a]) / h;
            }
        }
        let finite = j.iter().chain(&jl).flatten().all(|v| v.is_finite());
        finite.then_some(Jacobians {
            tip: j,
            lengths: jl,
        })
    }
}

/// Load step of the load response's finite difference, kg.
const LOAD_STEP_KG: f64 = 1e-3;

/// `a·x = b` for a 3×3 `a` (Cramer's rule); `None` when `a` is singular.
fn solve3(a: [[f64; 3]; 3], b: [f64; 3]) -> Option<[f64; 3]> {
    let det = |m: [[f64; 3]; 3]| {
        m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
            - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
            + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
    };
    let d = det(a);
    if !(d.is_finite() && d.abs() > 1e-12) {
        return None;
    }
    Some([0, 1, 2].map(|c| {
        let mut m = a;
        for r in 0..3 {
            m[r][c] = b[r];
        }
        det(m) / d
    }))
}

fn dist3(a: [f64; 3], b: [f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

#[cfg(test)]
mod tests;
