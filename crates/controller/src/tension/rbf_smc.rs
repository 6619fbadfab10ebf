//! The paper's tension controller: an RBF neural network with a sliding-mode term.
//!
//! The paper prints the structure and the numbers but its equations did not survive in our
//! copy beyond `e(k) = x(k) − x_d(k)`, `s(k) = c·e(k) + …` and the RBF layer; this is the
//! standard RBF-compensated sliding-mode law of that family, written out:
//!
//! - error `e = x − x_d` (N) and its filtered rate `ė` (N/s); sliding variable `s = c·e + ė`;
//! - network input `X = [x, e]` (measured tension, error), hidden layer
//!   `h_n = exp(−‖X − D_n‖² / (2σ_n²))`, output `u_rbf = Wᵀ H` (volts);
//! - weights learn by gradient descent on `s²/2`: `w_n ← w_n − α·s·h_n` each cycle
//!   (α per cycle, the paper's 0.05 at the default 50 Hz), bounded to `±weight_limit_v`;
//! - switching term `u_sw = −k·sat(s/φ)` (a boundary layer instead of `sign`, against
//!   chattering on a PWM-driven thermal actuator);
//! - optional feed-forward from a model inverse, `u_ff = V·(d₀ + g·x_d + r·ẋ_d)` (our
//!   addition, off in the paper; documented in docs/plant-and-tension.md);
//! - `u = u_ff + u_rbf + u_sw` is a heating voltage; duty `= u / V_supply`, clamped to
//!   `[0, duty_max]` and reported. While the duty is clamped the weights do not learn in the
//!   direction that would push it further (anti-windup).
//!
//! With the paper's width σ = 35 and inputs of a few newtons every `h_n` is close to 1, so the
//! network acts as an adaptive bias whose learning makes the loop behave like an adaptive PI
//! controller on `s`; the centres matter only at the per-mille level. That is the paper's
//! tuning, kept as the default; every number can be changed.

use super::{Clamp, DutyCommand, TensionController, TensionError, check_inputs, check_param};

/// Feed-forward from a model inverse of the spring (steady duty for a tension, and the extra
/// duty per N/s of desired tension rate).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FeedForward {
    /// Duty at zero desired tension.
    pub offset_duty: f64,
    /// Duty per newton of desired tension.
    pub gain_duty_per_n: f64,
    /// Duty per N/s of desired tension rate.
    pub rate_duty_s_per_n: f64,
}

/// Parameters of [`RbfSmc`]; the defaults are the paper's where the paper gives a number.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RbfSmcConfig {
    /// Neuron centres `D_n` in the input space `[x (N), e (N)]`; paper: 5 neurons,
    /// D = [−1, 0.5, 2, 3.5, 5; −0.5, −0.25, 0, 0.25, 0.5].
    pub centres: Vec<[f64; 2]>,
    /// Widths σ_n, one per neuron (paper: 35).
    pub widths: Vec<f64>,
    /// Learning rate α per control cycle (paper: 0.05).
    pub learning_rate: f64,
    /// Sliding-surface slope c, 1/s.
    pub sliding_slope_per_s: f64,
    /// Switching gain k, volts.
    pub switching_gain_v: f64,
    /// Boundary layer φ of the switching term, N/s.
    pub boundary_layer_n_per_s: f64,
    /// Time constant of the error-rate filter, s.
    pub rate_filter_s: f64,
    /// Bound on each weight, volts.
    pub weight_limit_v: f64,
    /// Initial weights (volts), one per neuron.
    pub initial_weights_v: Vec<f64>,
    /// Supply voltage that turns the controller's volts into a duty.
    pub supply_v: f64,
    /// Largest duty the controller asks for.
    pub duty_max: f64,
    /// Optional model-inverse feed-forward.
    pub feedforward: Option<FeedForward>,
}

impl Default for RbfSmcConfig {
    fn default() -> Self {
        let d1 = [-1.0, 0.5, 2.0, 3.5, 5.0];
        let d2 = [-0.5, -0.25, 0.0, 0.25, 0.5];
        Self {
            centres: (0..5).map(|n| [d1[n], d2[n]]).collect(),
            widths: vec![35.0; 5],
            learning_rate: 0.05,
            sliding_slope_per_s: 1.0,
            switching_gain_v: 0.3,
            boundary_layer_n_per_s: 0.5,
            rate_filter_s: 0.1,
            weight_limit_v: 5.0,
            initial_weights_v: vec![0.0; 5],
            supply_v: 5.0,
            duty_max: 1.0,
            feedforward: None,
        }
    }
}

impl RbfSmcConfig {
    /// Checks every parameter; the error names it and its range.
    pub fn validate(&self) -> Result<(), TensionError> {
        let n = self.centres.len();
        check_param(
            "centres (count)",
            n as f64,
            (1..=64).contains(&n),
            "1 to 64 neurons",
        )?;
        check_param(
            "widths (count)",
            self.widths.len() as f64,
            self.widths.len() == n,
            "one width per centre",
        )?;
        check_param(
            "initial_weights_v (count)",
            self.initial_weights_v.len() as f64,
            self.initial_weights_v.len() == n,
            "one weight per centre",
        )?;
        for c in &self.centres {
            for &v in c {
                check_param("centres", v, true, "finite numbers")?;
            }
        }
        for &w in &self.widths {
            check_param("widths", w, w > 0.0, "> 0")?;
        }
        for &w in &self.initial_weights_v {
            check_param("initial_weights_v", w, true, "finite numbers")?;
        }
        let l = self.learning_rate;
        check_param("learning_rate", l, l >= 0.0, ">= 0")?;
        let c = self.sliding_slope_per_s;
        check_param("sliding_slope_per_s", c, c >= 0.0, ">= 0")?;
        let k = self.switching_gain_v;
        check_param("switching_gain_v", k, k >= 0.0, ">= 0")?;
        let p = self.boundary_layer_n_per_s;
        check_param("boundary_layer_n_per_s", p, p > 0.0, "> 0")?;
        let f = self.rate_filter_s;
        check_param("rate_filter_s", f, f >= 0.0, ">= 0")?;
        let w = self.weight_limit_v;
        check_param("weight_limit_v", w, w > 0.0, "> 0")?;
        let v = self.supply_v;
        check_param("supply_v", v, v > 0.0, "> 0")?;
        let d = self.duty_max;
        check_param("duty_max", d, d > 0.0 && d <= 1.0, "(0, 1]")?;
        if let Some(ff) = &self.feedforward {
            check_param("feedforward.offset_duty", ff.offset_duty, true, "finite")?;
            check_param(
                "feedforward.gain_duty_per_n",
                ff.gain_duty_per_n,
                true,
                "finite",
            )?;
            check_param(
                "feedforward.rate_duty_s_per_n",
                ff.rate_duty_s_per_n,
                true,
                "finite",
            )?;
        }
        Ok(())
    }
}

/// RBF network + sliding-mode tension controller.
#[derive(Debug, Clone)]
pub struct RbfSmc {
    config: RbfSmcConfig,
    weights_v: Vec<f64>,
    hidden: Vec<f64>,
    last_error_n: Option<f64>,
    error_rate_n_per_s: f64,
    last_desired_n: Option<f64>,
    desired_rate_n_per_s: f64,
    last_clamp: Clamp,
}

impl RbfSmc {
    /// A controller with `config` (validated).
    pub fn new(config: RbfSmcConfig) -> Result<Self, TensionError> {
        config.validate()?;
        let n = config.centres.len();
        Ok(Self {
            weights_v: config.initial_weights_v.clone(),
            hidden: vec![0.0; n],
            config,
            last_error_n: None,
            error_rate_n_per_s: 0.0,
            last_desired_n: None,
            desired_rate_n_per_s: 0.0,
            last_clamp: Clamp::None,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &RbfSmcConfig {
        &self.config
    }

    /// The present network weights, volts.
    pub fn weights_v(&self) -> &[f64] {
        &self.weights_v
    }

    /// The last sliding variable's error rate estimate, N/s.
    pub fn error_rate_n_per_s(&self) -> f64 {
        self.error_rate_n_per_s
    }
}

impl TensionController for RbfSmc {
    fn update(
        &mut self,
        desired_n: f64,
        measured_n: f64,
        dt_s: f64,
    ) -> Result<DutyCommand, TensionError> {
        check_inputs(desired_n, measured_n, dt_s)?;
        let cfg = &self.config;
        let e = measured_n - desired_n;
        let a = dt_s / (cfg.rate_filter_s + dt_s);
        if let Some(prev) = self.last_error_n {
            let raw = (e - prev) / dt_s;
            self.error_rate_n_per_s += a * (raw - self.error_rate_n_per_s);
        }
        self.last_error_n = Some(e);
        if let Some(prev) = self.last_desired_n {
            let raw = (desired_n - prev) / dt_s;
            self.desired_rate_n_per_s += a * (raw - self.desired_rate_n_per_s);
        }
        self.last_desired_n = Some(desired_n);

        let s = cfg.sliding_slope_per_s * e + self.error_rate_n_per_s;
        let x = [measured_n, e];
        let mut u_rbf = 0.0;
        for ((h, c), (&sigma, &w)) in self
            .hidden
            .iter_mut()
            .zip(&cfg.centres)
            .zip(cfg.widths.iter().zip(&self.weights_v))
        {
            let d2 = (x[0] - c[0]).powi(2) + (x[1] - c[1]).powi(2);
            *h = (-d2 / (2.0 * sigma * sigma)).exp();
            u_rbf += w * *h;
        }
        let u_sw = -cfg.switching_gain_v * (s / cfg.boundary_layer_n_per_s).clamp(-1.0, 1.0);
        let u_ff = cfg.feedforward.as_ref().map_or(0.0, |ff| {
            cfg.supply_v
                * (ff.offset_duty
                    + ff.gain_duty_per_n * desired_n
                    + ff.rate_duty_s_per_n * self.desired_rate_n_per_s)
        });
        let u = u_ff + u_rbf + u_sw;
        let cmd = DutyCommand::clamped(u / cfg.supply_v, cfg.duty_max);

        // Learn; s > 0 (too much tension) lowers the weights. Skip a step that would drive a
        // clamped duty further into its limit.
        let winding = (cmd.clamp == Clamp::High && s < 0.0) || (cmd.clamp == Clamp::Low && s > 0.0);
        if !winding {
            let lim = cfg.weight_limit_v;
            for (w, &h) in self.weights_v.iter_mut().zip(&self.hidden) {
                *w = (*w - cfg.learning_rate * s * h).clamp(-lim, lim);
            }
        }
        self.last_clamp = cmd.clamp;
        Ok(cmd)
    }

    fn reset(&mut self) {
        self.weights_v.clone_from(&self.config.initial_weights_v);
        self.last_error_n = None;
        self.error_rate_n_per_s = 0.0;
        self.last_desired_n = None;
        self.desired_rate_n_per_s = 0.0;
        self.last_clamp = Clamp::None;
    }

    /// The learning rate × `factor`: the network's learning is the loop's integral action,
    /// and the paper's rate suits springs that cool in still air. A faster one only winds the
    /// duty down to 0 on the falling side, where passive cooling cannot follow; with a fan the
    /// falling side is `factor` times faster and the learning can be too. [`Self::reset`] keeps
    /// the new rate.
    fn speed_up(&mut self, factor: f64) {
        if factor.is_finite() && factor > 1.0 {
            self.config.learning_rate *= factor;
        }
    }

    fn name(&self) -> &'static str {
        "rbf-smc"
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn speed_up_scales_the_learning_and_nothing_else() {
        let mut c = RbfSmc::new(RbfSmcConfig::default()).unwrap();
        for bad in [f64::NAN, f64::INFINITY, 0.5, 1.0, -3.0] {
            c.speed_up(bad);
            assert_eq!(c.config().learning_rate, 0.05, "{bad}");
        }
        c.speed_up(4.0);
        assert!((c.config().learning_rate - 0.2).abs() < 1e-15);
        c.reset();
        assert!(
            (c.config().learning_rate - 0.2).abs() < 1e-15,
            "kept by reset"
        );
        // The same error (too little tension: heat, not clamped) moves the weights four times
        // as far in one cycle.
        let mut slow = RbfSmc::new(RbfSmcConfig::default()).unwrap();
        slow.update(1.0, 0.9, 0.02).unwrap();
        c.update(1.0, 0.9, 0.02).unwrap();
        let (a, b) = (slow.weights_v()[0], c.weights_v()[0]);
        assert!(a > 0.0 && (b - 4.0 * a).abs() < 1e-12, "{a} {b}");
        assert_eq!(c.config().switching_gain_v, slow.config().switching_gain_v);
    }

    #[test]
    fn paper_defaults_are_the_defaults() {
        let c = RbfSmcConfig::default();
        assert_eq!(c.centres.len(), 5);
        assert_eq!(c.centres[0], [-1.0, -0.5]);
        assert_eq!(c.centres[4], [5.0, 0.5]);
        assert!(c.widths.iter().all(|&w| w == 35.0));
        assert_eq!(c.learning_rate, 0.05);
    }

    #[test]
    fn too_little_tension_raises_the_duty_over_time() {
        let mut c = RbfSmc::new(RbfSmcConfig::default()).unwrap();
        let first = c.update(1.5, 1.0, 0.02).unwrap().duty;
        let mut later = first;
        for _ in 0..50 {
            later = c.update(1.5, 1.0, 0.02).unwrap().duty;
        }
        assert!(later > first, "{first} -> {later}");
    }

    #[test]
    fn saturated_duty_does_not_wind_up_the_weights() {
        let mut c = RbfSmc::new(RbfSmcConfig::default()).unwrap();
        for _ in 0..5000 {
            let cmd = c.update(6.0, 0.0, 0.02).unwrap();
            assert!(cmd.duty <= 1.0);
        }
        let sum: f64 = c.weights_v().iter().sum();
        // Learning stops once the duty is pinned at 1 (u = 5 V): the weights stay near 5 V.
        assert!(sum < 6.0, "weights wound up to {sum} V");
        // And the controller comes off the limit at once when the error reverses.
        let mut cmd = c.update(0.5, 3.0, 0.02).unwrap();
        for _ in 0..100 {
            cmd = c.update(0.5, 3.0, 0.02).unwrap();
        }
        assert!(cmd.duty < 0.5, "still at {}", cmd.duty);
    }

    #[test]
    fn feedforward_adds_the_model_inverse_duty() {
        let ff = FeedForward {
            offset_duty: 0.1,
            gain_duty_per_n: 0.1,
            rate_duty_s_per_n: 0.0,
        };
        let mut with = RbfSmc::new(RbfSmcConfig {
            feedforward: Some(ff),
            ..RbfSmcConfig::default()
        })
        .unwrap();
        let mut without = RbfSmc::new(RbfSmcConfig::default()).unwrap();
        let a = with.update(2.0, 2.0, 0.02).unwrap().duty;
        let b = without.update(2.0, 2.0, 0.02).unwrap().duty;
        assert!((a - b - 0.3).abs() < 1e-12, "{a} vs {b}");
    }

    #[test]
    fn nan_tension_and_bad_parameters_are_refused_by_name() {
        let mut c = RbfSmc::new(RbfSmcConfig::default()).unwrap();
        let e = c.update(1.5, f64::NAN, 0.02).unwrap_err();
        assert!(e.to_string().contains("measured_n"), "{e}");
        let bad = RbfSmcConfig {
            widths: vec![35.0; 4],
            ..RbfSmcConfig::default()
        };
        assert!(RbfSmc::new(bad).unwrap_err().to_string().contains("widths"));
    }
}
