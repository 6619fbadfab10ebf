//! One SMA spring: Joule heating, natural convection, latent heat, a hysteretic martensite
//! fraction with stress-shifted transformation temperatures, and the spring force.
//!
//! # Model
//! - Energy: `C dT/dt = P − hA(ΔT)·ΔT`, `hA = (C/τ)·(ΔT/50 K)^n·(1 + draft)`, plus the latent
//!   heat `L·Δξ` released (martensite forming) or absorbed (austenite forming).
//! - Martensite fraction ξ: a grid of hysterons, each a Liang–Rogers-type element that turns
//!   to austenite when the effective temperature rises through its heating threshold α and back
//!   to martensite when it falls through its cooling threshold β < α (linear ramps of ±r). A
//!   hysteron's state only moves when the temperature pushes it (`x ← clamp(x, C(T), H(T))`),
//!   so the population has the return-point memory and smooth minor loops of a Preisach model.
//! - Stress shift (Clausius–Clapeyron): the hysterons see `T_eff = T − s·F`: force raises every
//!   transformation temperature by `s` kelvin per newton. At a constant heating power a larger
//!   load therefore turns some austenite back into martensite and the spring yields (Figure 2B).
//! - Force (Brinson-type mixture): `F = k(ξ)·(δ − ξ·δ_L)`, `1/k(ξ) = ξ/k_M + (1−ξ)/k_A`, never
//!   negative (a slack spring) and never above `max_force_n`; δ is clamped to `max_stretch_m`.
//!   Force and fraction are solved together (the force changes `T_eff`, which changes ξ).

use crate::config::{Sma, Thermal};

/// Reference temperature difference at which `convection_tau_s` is defined.
const CONVECTION_REFERENCE_K: f64 = 50.0;

/// One shape-memory-alloy spring.
#[derive(Debug, Clone)]
pub struct SmaSpring {
    sma: Sma,
    thermal: Thermal,
    /// Heating thresholds α of the hysterons, °C at zero stress.
    heat_c: Vec<f64>,
    /// Cooling thresholds β of the hysterons, °C at zero stress.
    cool_c: Vec<f64>,
    /// Martensite state of each hysteron, in [0, 1].
    state: Vec<f64>,
    temperature_c: f64,
    fraction: f64,
    force_n: f64,
    stretch_m: f64,
    at_force_limit: bool,
    at_stretch_limit: bool,
}

/// `x` limited to [lo, hi] without the panics of `f64::clamp` (NaN bounds, lo > hi): a NaN
/// bound is ignored, and hi wins over lo.
fn limit(x: f64, lo: f64, hi: f64) -> f64 {
    x.max(lo).min(hi)
}

fn ramp_down(x: f64, centre: f64, half: f64) -> f64 {
    // 1 below centre − half, 0 above centre + half, linear between.
    ((centre + half - x) / (2.0 * half)).clamp(0.0, 1.0)
}

/// The outcome of solving the spring at a given stretch or force.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpringSolution {
    /// Spring force, N.
    pub force_n: f64,
    /// Spring stretch, m.
    pub stretch_m: f64,
    /// Martensite fraction.
    pub fraction: f64,
    /// The force was limited to `max_force_n`.
    pub at_force_limit: bool,
    /// The stretch was limited to `max_stretch_m`.
    pub at_stretch_limit: bool,
}

impl SmaSpring {
    /// A cold spring (fully martensitic, at ambient) at `stretch_m`.
    pub fn new(sma: &Sma, thermal: &Thermal, stretch_m: f64) -> Self {
        let mut heat_c = Vec::with_capacity(sma.centres * sma.widths);
        let mut cool_c = Vec::with_capacity(sma.centres * sma.widths);
        for j in 0..sma.centres {
            // Cosine quantiles: the centres are distributed as Liang–Rogers kinetics.
            let p = (j as f64 + 0.5) / sma.centres as f64;
            let u = (1.0 - 2.0 * p).acos() / core::f64::consts::PI;
            let c = sma.transformation_centre_c - sma.transformation_spread_k
                + 2.0 * sma.transformation_spread_k * u;
            for k in 0..sma.widths {
                let h = if sma.widths == 1 {
                    0.5 * (sma.hysteresis_half_width_min_k + sma.hysteresis_half_width_max_k)
                } else {
                    sma.hysteresis_half_width_min_k
                        + (sma.hysteresis_half_width_max_k - sma.hysteresis_half_width_min_k)
                            * k as f64
                            / (sma.widths - 1) as f64
                };
                heat_c.push(c + h);
                cool_c.push(c - h);
            }
        }
        let n = heat_c.len();
        let mut spring = Self {
            sma: sma.clone(),
            thermal: thermal.clone(),
            heat_c,
            cool_c,
            state: vec![1.0; n],
            temperature_c: thermal.ambient_c,
            fraction: 1.0,
            force_n: 0.0,
            stretch_m,
            at_force_limit: false,
            at_stretch_limit: false,
        };
        let s = spring.solve_at_stretch(stretch_m);
        spring.commit(&s);
        spring
    }

    /// Temperature, °C.
    pub fn temperature_c(&self) -> f64 {
        self.temperature_c
    }

    /// Martensite fraction.
    pub fn fraction(&self) -> f64 {
        self.fraction
    }

    /// Force, N.
    pub fn force_n(&self) -> f64 {
        self.force_n
    }

    /// Stretch, m.
    pub fn stretch_m(&self) -> f64 {
        self.stretch_m
    }

    /// True when the last solution was limited by `max_force_n`.
    pub fn at_force_limit(&self) -> bool {
        self.at_force_limit
    }

    /// True when the last solution was limited by `max_stretch_m`.
    pub fn at_stretch_limit(&self) -> bool {
        self.at_stretch_limit
    }

    /// Advances the temperature by `dt_s` with `power_w` of Joule heating, the ambient of the
    /// configuration and a relative convection change `draft` (0 = still air); `forced` adds a
    /// fan's forced convection, as a multiple of still air's conductance at 50 K (0: no fan).
    pub fn heat(&mut self, power_w: f64, dt_s: f64, draft: f64, forced: f64) {
        let t = &self.thermal;
        let dtemp = self.temperature_c - t.ambient_c;
        let shape = (dtemp.abs() / CONVECTION_REFERENCE_K).powf(t.convection_exponent);
        let mut ha = t.heat_capacity_j_per_k / t.convection_tau_s * shape * (1.0 + draft);
        if forced > 0.0 {
            ha += t.heat_capacity_j_per_k / t.convection_tau_s * forced;
        }
        let rate = (power_w - ha * dtemp) / t.heat_capacity_j_per_k;
        // Keep the step from overshooting ambient when the conductance is large.
        let mut next = self.temperature_c + rate * dt_s;
        if power_w == 0.0 && (next - t.ambient_c) * dtemp < 0.0 {
            next = t.ambient_c;
        }
        self.temperature_c = next;
    }

    /// Martensite fraction the hysterons would reach at effective temperature `t_eff_c`,
    /// starting from their present states (does not change them).
    fn trial_fraction(&self, t_eff_c: f64) -> f64 {
        let r = self.sma.hysteron_ramp_k;
        let mut sum = 0.0;
        for ((&a, &b), &x) in self.heat_c.iter().zip(&self.cool_c).zip(&self.state) {
            let upper = ramp_down(t_eff_c, a, r);
            let lower = ramp_down(t_eff_c, b, r);
            sum += limit(x, lower, upper);
        }
        sum / self.state.len() as f64
    }

    fn stiffness_n_per_m(&self, fraction: f64) -> f64 {
        1.0 / (fraction / self.sma.stiffness_martensite_n_per_m
            + (1.0 - fraction) / self.sma.stiffness_austenite_n_per_m)
    }

    /// Elastic force at fraction ξ and stretch δ (not limited).
    fn elastic_force_n(&self, fraction: f64, stretch_m: f64) -> f64 {
        (self.stiffness_n_per_m(fraction)
            * (stretch_m - fraction * self.sma.transformation_stroke_m))
            .max(0.0)
    }

    fn t_eff(&self, force_n: f64) -> f64 {
        self.temperature_c - self.sma.stress_shift_k_per_n * force_n
    }

    /// Solves force and fraction at a given stretch (the spring held at both ends). Does not
    /// change the spring; pass the result to [`SmaSpring::commit`].
    pub fn solve_at_stretch(&self, stretch_m: f64) -> SpringSolution {
        let at_stretch_limit = stretch_m > self.sma.max_stretch_m;
        let stretch = limit(stretch_m, 0.0, self.sma.max_stretch_m);
        let f_max = self.sma.max_force_n;
        // g(F) = F − F_spring(ξ(T − sF), δ) increases with F: more force, lower effective
        // temperature, more martensite, a softer and longer spring.
        let g = |f: f64| f - self.elastic_force_n(self.trial_fraction(self.t_eff(f)), stretch);
        let g_hi = g(f_max);
        if g_hi <= 0.0 {
            return SpringSolution {
                force_n: f_max,
                stretch_m: stretch,
                fraction: self.trial_fraction(self.t_eff(f_max)),
                at_force_limit: true,
                at_stretch_limit,
            };
        }
        let (mut lo, mut hi) = (0.0, f_max);
        let (mut g_lo, mut g_hi) = (g(lo), g_hi);
        if g_lo >= 0.0 {
            return SpringSolution {
                force_n: 0.0,
                stretch_m: stretch,
                fraction: self.trial_fraction(self.t_eff(0.0)),
                at_force_limit: false,
                at_stretch_limit,
            };
        }
        // Illinois (modified regula falsi): bracketed, fast on this smooth monotone function.
        let mut side = 0i8;
        let mut f = lo;
        for _ in 0..60 {
            f = (lo * g_hi - hi * g_lo) / (g_hi - g_lo);
            let gf = g(f);
            if gf.abs() < 1e-10 || hi - lo < 1e-10 {
                break;
            }
            if gf > 0.0 {
                hi = f;
                g_hi = gf;
                if side == 1 {
                    g_lo *= 0.5;
                }
                side = 1;
            } else {
                lo = f;
                g_lo = gf;
                if side == -1 {
                    g_hi *= 0.5;
                }
                side = -1;
            }
        }
        SpringSolution {
            force_n: f,
            stretch_m: stretch,
            fraction: self.trial_fraction(self.t_eff(f)),
            at_force_limit: false,
            at_stretch_limit,
        }
    }

    /// Solves stretch and fraction under a given force (a hanging weight). Does not change the
    /// spring; pass the result to [`SmaSpring::commit`].
    pub fn solve_at_force(&self, force_n: f64) -> SpringSolution {
        let f = limit(force_n, 0.0, self.sma.max_force_n);
        let fraction = self.trial_fraction(self.t_eff(f));
        let stretch =
            f / self.stiffness_n_per_m(fraction) + fraction * self.sma.transformation_stroke_m;
        SpringSolution {
            force_n: f,
            stretch_m: stretch.min(self.sma.max_stretch_m),
            fraction,
            at_force_limit: force_n > self.sma.max_force_n,
            at_stretch_limit: stretch > self.sma.max_stretch_m,
        }
    }

    /// Makes `solution` the spring's state: moves the hysterons and applies the latent heat of
    /// the fraction change.
    pub fn commit(&mut self, solution: &SpringSolution) {
        let t_eff = self.t_eff(solution.force_n);
        let r = self.sma.hysteron_ramp_k;
        let mut sum = 0.0;
        for ((&a, &b), x) in self.heat_c.iter().zip(&self.cool_c).zip(&mut self.state) {
            *x = limit(*x, ramp_down(t_eff, b, r), ramp_down(t_eff, a, r));
            sum += *x;
        }
        let fraction = sum / self.state.len() as f64;
        // Martensite forming releases heat, austenite forming absorbs it.
        self.temperature_c += self.thermal.latent_heat_j * (fraction - self.fraction)
            / self.thermal.heat_capacity_j_per_k;
        self.fraction = fraction;
        self.force_n = solution.force_n;
        self.stretch_m = solution.stretch_m;
        self.at_force_limit = solution.at_force_limit;
        self.at_stretch_limit = solution.at_stretch_limit;
    }

    /// The zero-stress major-loop branches: (heating fraction, cooling fraction) at `t_c`,
    /// for documentation and tests.
    pub fn major_loop_fractions(&self, t_c: f64) -> (f64, f64) {
        let r = self.sma.hysteron_ramp_k;
        let n = self.heat_c.len() as f64;
        let heating = self
            .heat_c
            .iter()
            .map(|&a| ramp_down(t_c, a, r))
            .sum::<f64>()
            / n;
        let cooling = self
            .cool_c
            .iter()
            .map(|&b| ramp_down(t_c, b, r))
            .sum::<f64>()
            / n;
        (heating, cooling)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spring() -> SmaSpring {
        SmaSpring::new(&Sma::default(), &Thermal::default(), 0.07)
    }

    #[test]
    fn cold_spring_is_martensite_and_hot_spring_is_austenite() {
        let s = spring();
        assert!(s.fraction() > 0.99, "cold fraction {}", s.fraction());
        let (h_cold, _) = s.major_loop_fractions(20.0);
        let (h_hot, c_hot) = s.major_loop_fractions(100.0);
        assert_eq!(h_cold, 1.0);
        assert_eq!((h_hot, c_hot), (0.0, 0.0));
    }

    #[test]
    fn cooling_branch_lies_below_heating_branch() {
        let s = spring();
        for t in (20..90).map(f64::from) {
            let (h, c) = s.major_loop_fractions(t);
            assert!(c <= h + 1e-12, "at {t} C cooling {c} > heating {h}");
        }
        let (h, c) = s.major_loop_fractions(48.0);
        assert!(
            h - c > 0.3,
            "hysteresis at the centre too small: {h} vs {c}"
        );
    }

    #[test]
    fn force_solution_satisfies_the_spring_law() {
        let mut s = spring();
        s.temperature_c = 70.0;
        let sol = s.solve_at_stretch(0.07);
        let k = s.stiffness_n_per_m(sol.fraction);
        let f = k * (0.07 - sol.fraction * Sma::default().transformation_stroke_m);
        assert!((f - sol.force_n).abs() < 1e-6, "{f} vs {}", sol.force_n);
        assert!(sol.force_n > 0.5 && sol.force_n < 7.0, "{}", sol.force_n);
    }
}
