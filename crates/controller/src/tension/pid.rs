//! The PID baseline: parallel form on the tension error, derivative on the filtered
//! measurement (no kick when the reference jumps), back-calculation anti-windup.

use super::{DutyCommand, TensionController, TensionError, check_inputs, check_param};

/// Parameters of [`Pid`]. The defaults are a hand tune on the default simulated plant
/// (a scan over kp ∈ [0.4, 4], ki ∈ [0.15, 2.5]; derivative off because the load-cell noise
/// differentiated at 50 Hz costs more than it gains): a fair baseline, not a weak one.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PidConfig {
    /// Proportional gain, duty per N.
    pub kp_per_n: f64,
    /// Integral gain, duty per (N·s).
    pub ki_per_n_s: f64,
    /// Derivative gain, duty per (N/s).
    pub kd_s_per_n: f64,
    /// Time constant of the derivative filter, s.
    pub derivative_filter_s: f64,
    /// Back-calculation time constant of the anti-windup, s.
    pub antiwindup_s: f64,
    /// Largest duty the controller asks for.
    pub duty_max: f64,
}

impl Default for PidConfig {
    fn default() -> Self {
        Self {
            kp_per_n: 2.0,
            ki_per_n_s: 1.0,
            kd_s_per_n: 0.0,
            derivative_filter_s: 0.2,
            antiwindup_s: 1.0,
            duty_max: 1.0,
        }
    }
}

impl PidConfig {
    /// Checks every parameter.
    pub fn validate(&self) -> Result<(), TensionError> {
        check_param("kp_per_n", self.kp_per_n, self.kp_per_n >= 0.0, ">= 0")?;
        check_param(
            "ki_per_n_s",
            self.ki_per_n_s,
            self.ki_per_n_s >= 0.0,
            ">= 0",
        )?;
        check_param(
            "kd_s_per_n",
            self.kd_s_per_n,
            self.kd_s_per_n >= 0.0,
            ">= 0",
        )?;
        let f = self.derivative_filter_s;
        check_param("derivative_filter_s", f, f >= 0.0, ">= 0")?;
        let a = self.antiwindup_s;
        check_param("antiwindup_s", a, a > 0.0, "> 0")?;
        let d = self.duty_max;
        check_param("duty_max", d, d > 0.0 && d <= 1.0, "(0, 1]")?;
        Ok(())
    }
}

/// PID tension controller with anti-windup.
#[derive(Debug, Clone)]
pub struct Pid {
    config: PidConfig,
    integral: f64,
    last_measured_n: Option<f64>,
    rate_n_per_s: f64,
}

impl Pid {
    /// A controller with `config` (validated).
    pub fn new(config: PidConfig) -> Result<Self, TensionError> {
        config.validate()?;
        Ok(Self {
            config,
            integral: 0.0,
            last_measured_n: None,
            rate_n_per_s: 0.0,
        })
    }

    /// The integral term, duty.
    pub fn integral(&self) -> f64 {
        self.integral
    }
}

impl TensionController for Pid {
    fn update(
        &mut self,
        desired_n: f64,
        measured_n: f64,
        dt_s: f64,
    ) -> Result<DutyCommand, TensionError> {
        check_inputs(desired_n, measured_n, dt_s)?;
        let c = &self.config;
        let e = desired_n - measured_n;
        if let Some(prev) = self.last_measured_n {
            let a = dt_s / (c.derivative_filter_s + dt_s);
            self.rate_n_per_s += a * ((measured_n - prev) / dt_s - self.rate_n_per_s);
        }
        self.last_measured_n = Some(measured_n);
        let u = c.kp_per_n * e + self.integral - c.kd_s_per_n * self.rate_n_per_s;
        let cmd = DutyCommand::clamped(u, c.duty_max);
        // Back-calculation: bleed the integrator by the part of the request that was clamped.
        self.integral += dt_s * (c.ki_per_n_s * e + (cmd.duty - u) / c.antiwindup_s);
        Ok(cmd)
    }

    fn reset(&mut self) {
        self.integral = 0.0;
        self.last_measured_n = None;
        self.rate_n_per_s = 0.0;
    }

    fn name(&self) -> &'static str {
        "pid"
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn integrator_removes_a_constant_error() {
        let mut c = Pid::new(PidConfig::default()).unwrap();
        let mut last = 0.0;
        for _ in 0..500 {
            last = c.update(1.0, 0.98, 0.02).unwrap().duty;
        }
        // 10 s of a 0.02 N error: proportional 2 * 0.02 plus integral 1 * 0.02 * 10.
        assert!((last - 0.24).abs() < 0.01, "{last}");
    }

    #[test]
    fn antiwindup_keeps_the_integrator_bounded_while_clamped() {
        let mut c = Pid::new(PidConfig::default()).unwrap();
        for _ in 0..10_000 {
            let cmd = c.update(7.0, 0.0, 0.02).unwrap();
            assert_eq!(cmd.duty, 1.0);
        }
        // Without anti-windup the integral would be 1 * 7 * 200 = 1400.
        assert!(c.integral() < 2.0, "integral {}", c.integral());
    }
}
