//! The plant configuration: every number of the simulation, in one TOML file.
//!
//! [`DEFAULT_TOML`] is the documented default (what `smarod plant-config` prints); a test keeps
//! it equal to [`PlantConfig::default`]. A file may give any subset of the keys; the rest keep
//! their defaults. Unknown keys are refused, so a typo never passes silently.

use serde::{Deserialize, Serialize};

use crate::error::PlantError;

/// The documented default plant configuration, as TOML.
pub const DEFAULT_TOML: &str = r#"# smarod simulated plant: the default configuration.
# SI units everywhere, except temperatures in degrees Celsius (_c) and kelvin differences (_k).
# Any subset of the keys may be given; the others keep these defaults.

[electrical]
# Heating supply across MOSFET + spring; the paper heats with 5 V.
supply_v = 5.0
# Electrical resistance of one SMA spring (0.6 mm NiTi wire).
spring_resistance_ohm = 1.2
# Resistance in series with the spring (MOSFET, wiring, current-limit resistor).
# Full duty puts V^2 R_s / (R_s + R_series)^2 = 4.12 W into the spring.
series_resistance_ohm = 1.5
# PWM resolution: duties are quantised to 1/pwm_levels (Arduino analogWrite: 255).
pwm_levels = 255
# Duty cap applied by the (simulated) firmware; a larger request is limited and flagged.
duty_cap = 1.0

[thermal]
# Still-air ambient temperature.
ambient_c = 22.0
# Heat capacity of one spring (wire mass x specific heat, plus crimps).
heat_capacity_j_per_k = 0.35
# Convective time constant C / (h A), taken at 50 K above ambient, latent heat not included.
convection_tau_s = 11.0
# Natural convection: h grows as (dT / 50 K)^exponent (0 = linear Newton cooling).
convection_exponent = 0.25
# Heat absorbed by a full martensite -> austenite transformation (released on the way back).
latent_heat_j = 4.0
# Drafts: relative fluctuation (rms) of the convection coefficient, and its correlation time.
draft_rms = 0.03
draft_correlation_s = 5.0

[sma]
# Martensite fraction: a population of hysterons (Liang-Rogers cosine kinetics resolved into
# a Preisach grid). Hysteron centres spread over centre +- spread (cosine quantiles), their
# half-widths uniformly over [min, max]. Zero-stress branches that result:
# heating As ~ 37 C .. Af ~ 77 C, cooling Ms ~ 59 C .. Mf ~ 19 C.
transformation_centre_c = 48.0
transformation_spread_k = 14.0
hysteresis_half_width_min_k = 3.0
hysteresis_half_width_max_k = 15.0
# Half-width of each hysteron's switching ramp (smooths the quantisation of the population).
hysteron_ramp_k = 2.0
centres = 9
widths = 5
# Stress-shifted transformation temperatures (Clausius-Clapeyron): every newton of spring
# force raises all transformation temperatures by this much.
stress_shift_k_per_n = 6.0
# Spring rate of the fully austenitic (hot) and fully martensitic (cold) spring.
stiffness_austenite_n_per_m = 108.0
stiffness_martensite_n_per_m = 40.0
# Recoverable transformation stroke: the cold spring is slack up to this stretch.
transformation_stroke_m = 0.070
# Hard limits of the spring (paper, Table 1).
max_force_n = 7.0
max_stretch_m = 0.085

[mounting]
# Spring stretch with the robot straight (set when the tendons are tied).
prestretch_m = 0.075

[load_cell]
# HX711-like amplifier: 24-bit counts = offset + counts_per_n * tension + noise.
# 500 g cell, 1 mV/V at 5 V, gain 128: ~4300 counts per gram.
counts_per_n = 438000.0
offset_counts = [81234, -51200, 12007]
noise_counts_rms = 2000.0
sample_rate_hz = 80.0
# What the host believes until it tares: scale and offsets from an earlier calibration.
host_counts_per_n = 439000.0
host_offset_counts = [81900, -50600, 11500]
# Readings averaged by one tare (as the HX711 library's tare(times)).
tare_samples = 16

[robot]
# Rod model of the true robot: "cosserat" (quasi-static Cosserat rod, warm-started FK) or
# "constant-curvature" (closed form, no gravity; fast, approximate).
model = "cosserat"
# The true robot differs from the controller's model (cosserat paper defaults).
youngs_modulus_scale = 1.04
tip_mass_offset_kg = 0.002
capstan_mu = 0.12
# Tension change over which the friction turns from pulling-in to paying-out (Dahl model).
friction_band_n = 0.15
load_kg = 0.0
# Unit gravity vector in the base frame; the paper's robot hangs tip-down.
gravity = [0.0, 0.0, 1.0]
# Mass gripped when the suction pump switches on (0 = nothing under the cup).
pump_object_kg = 0.0

[tracker]
# External tip tracker reported in every Measurement.
enabled = true
noise_m_rms = 0.0002

[solver]
# Plant integration step (a wait_until is split into steps of at most this).
step_s = 0.02
# Spring-rod fixed point: tolerance on the spring forces and iteration cap per step.
rod_tolerance_n = 2e-4
rod_max_iterations = 6
"#;

/// Electrical drive of the springs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Electrical {
    /// Heating supply voltage.
    pub supply_v: f64,
    /// Resistance of one spring.
    pub spring_resistance_ohm: f64,
    /// Resistance in series with the spring.
    pub series_resistance_ohm: f64,
    /// PWM resolution (duties are quantised to 1/pwm_levels).
    pub pwm_levels: u32,
    /// Duty cap of the simulated firmware.
    pub duty_cap: f64,
}

/// Heating and cooling of one spring.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Thermal {
    /// Ambient temperature.
    pub ambient_c: f64,
    /// Heat capacity of one spring.
    pub heat_capacity_j_per_k: f64,
    /// Convective time constant at 50 K above ambient.
    pub convection_tau_s: f64,
    /// Natural-convection exponent on the temperature difference.
    pub convection_exponent: f64,
    /// Latent heat of a full transformation.
    pub latent_heat_j: f64,
    /// Relative rms fluctuation of the convection coefficient.
    pub draft_rms: f64,
    /// Correlation time of that fluctuation.
    pub draft_correlation_s: f64,
}

/// The shape-memory alloy: transformation, hysteresis, spring rates, limits.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Sma {
    /// Mean hysteron centre temperature.
    pub transformation_centre_c: f64,
    /// Half range of the hysteron centres.
    pub transformation_spread_k: f64,
    /// Smallest hysteron half-width.
    pub hysteresis_half_width_min_k: f64,
    /// Largest hysteron half-width.
    pub hysteresis_half_width_max_k: f64,
    /// Switching ramp half-width of each hysteron.
    pub hysteron_ramp_k: f64,
    /// Number of hysteron centres.
    pub centres: usize,
    /// Number of hysteron widths.
    pub widths: usize,
    /// Shift of the transformation temperatures per newton of force.
    pub stress_shift_k_per_n: f64,
    /// Spring rate, fully austenitic.
    pub stiffness_austenite_n_per_m: f64,
    /// Spring rate, fully martensitic.
    pub stiffness_martensite_n_per_m: f64,
    /// Recoverable transformation stroke.
    pub transformation_stroke_m: f64,
    /// Maximum spring force.
    pub max_force_n: f64,
    /// Maximum spring stretch.
    pub max_stretch_m: f64,
}

/// How the springs are tied to the robot.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Mounting {
    /// Spring stretch with the robot straight.
    pub prestretch_m: f64,
}

/// HX711-like load cells.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LoadCell {
    /// True scale, counts per newton.
    pub counts_per_n: f64,
    /// True zero offsets, counts.
    pub offset_counts: [i32; 3],
    /// Noise, counts rms.
    pub noise_counts_rms: f64,
    /// Sample rate of each amplifier.
    pub sample_rate_hz: f64,
    /// Scale the host uses.
    pub host_counts_per_n: f64,
    /// Offsets the host uses until it tares.
    pub host_offset_counts: [i32; 3],
    /// Readings averaged by one tare.
    pub tare_samples: u32,
}

/// Which rod model answers for the true robot.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RodModel {
    /// The quasi-static Cosserat rod of `smarod-cosserat`.
    Cosserat,
    /// Closed-form constant curvature without gravity.
    ConstantCurvature,
}

/// The true robot (differs from the controller's model).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrueRobot {
    /// Rod model.
    pub model: RodModel,
    /// Young's modulus as a multiple of the paper's.
    pub youngs_modulus_scale: f64,
    /// Tip mass the model does not know about.
    pub tip_mass_offset_kg: f64,
    /// Capstan friction coefficient between tendons and disks.
    pub capstan_mu: f64,
    /// Tension change over which friction reverses direction (Dahl model).
    pub friction_band_n: f64,
    /// Carried load at the start.
    pub load_kg: f64,
    /// Unit gravity vector, base frame.
    pub gravity: [f64; 3],
    /// Mass gripped when the pump switches on.
    pub pump_object_kg: f64,
}

/// External tip tracker.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Tracker {
    /// Report a tracked tip position.
    pub enabled: bool,
    /// Tracker noise, metres rms per axis.
    pub noise_m_rms: f64,
}

/// Numerical settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Solver {
    /// Largest integration step.
    pub step_s: f64,
    /// Tolerance of the spring-rod fixed point on the spring forces.
    pub rod_tolerance_n: f64,
    /// Iteration cap of the spring-rod fixed point.
    pub rod_max_iterations: u32,
}

/// Every parameter of the simulated plant.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(default, deny_unknown_fields)]
pub struct PlantConfig {
    /// Electrical drive.
    pub electrical: Electrical,
    /// Heating and cooling.
    pub thermal: Thermal,
    /// The alloy and the spring.
    pub sma: Sma,
    /// Spring mounting.
    pub mounting: Mounting,
    /// Load cells.
    pub load_cell: LoadCell,
    /// The true robot.
    pub robot: TrueRobot,
    /// Tip tracker.
    pub tracker: Tracker,
    /// Numerics.
    pub solver: Solver,
}

impl Default for Electrical {
    fn default() -> Self {
        Self {
            supply_v: 5.0,
            spring_resistance_ohm: 1.2,
            series_resistance_ohm: 1.5,
            pwm_levels: 255,
            duty_cap: 1.0,
        }
    }
}

impl Default for Thermal {
    fn default() -> Self {
        Self {
            ambient_c: 22.0,
            heat_capacity_j_per_k: 0.35,
            convection_tau_s: 11.0,
            convection_exponent: 0.25,
            latent_heat_j: 4.0,
            draft_rms: 0.03,
            draft_correlation_s: 5.0,
        }
    }
}

impl Default for Sma {
    fn default() -> Self {
        Self {
            transformation_centre_c: 48.0,
            transformation_spread_k: 14.0,
            hysteresis_half_width_min_k: 3.0,
            hysteresis_half_width_max_k: 15.0,
            hysteron_ramp_k: 2.0,
            centres: 9,
            widths: 5,
            stress_shift_k_per_n: 6.0,
            stiffness_austenite_n_per_m: 108.0,
            stiffness_martensite_n_per_m: 40.0,
            transformation_stroke_m: 0.070,
            max_force_n: 7.0,
            max_stretch_m: 0.085,
        }
    }
}

impl Default for Mounting {
    fn default() -> Self {
        Self {
            prestretch_m: 0.075,
        }
    }
}

impl Default for LoadCell {
    fn default() -> Self {
        Self {
            counts_per_n: 438_000.0,
            offset_counts: [81_234, -51_200, 12_007],
            noise_counts_rms: 2000.0,
            sample_rate_hz: 80.0,
            host_counts_per_n: 439_000.0,
            host_offset_counts: [81_900, -50_600, 11_500],
            tare_samples: 16,
        }
    }
}

impl Default for TrueRobot {
    fn default() -> Self {
        Self {
            model: RodModel::Cosserat,
            youngs_modulus_scale: 1.04,
            tip_mass_offset_kg: 0.002,
            capstan_mu: 0.12,
            friction_band_n: 0.15,
            load_kg: 0.0,
            gravity: [0.0, 0.0, 1.0],
            pump_object_kg: 0.0,
        }
    }
}

impl Default for Tracker {
    fn default() -> Self {
        Self {
            enabled: true,
            noise_m_rms: 0.0002,
        }
    }
}

impl Default for Solver {
    fn default() -> Self {
        Self {
            step_s: 0.02,
            rod_tolerance_n: 2e-4,
            rod_max_iterations: 6,
        }
    }
}

fn positive(name: &'static str, value: f64) -> Result<(), PlantError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(PlantError::BadConfig {
            key: name,
            reason: format!("{value} must be a finite number > 0"),
        })
    }
}

fn non_negative(name: &'static str, value: f64) -> Result<(), PlantError> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(PlantError::BadConfig {
            key: name,
            reason: format!("{value} must be a finite number >= 0"),
        })
    }
}

fn finite(name: &'static str, value: f64) -> Result<(), PlantError> {
    if value.is_finite() {
        Ok(())
    } else {
        Err(PlantError::BadConfig {
            key: name,
            reason: format!("{value} must be finite"),
        })
    }
}

impl PlantConfig {
    /// Parses a TOML plant configuration (missing keys keep their defaults) and validates it.
    pub fn from_toml(text: &str) -> Result<Self, PlantError> {
        let config: PlantConfig =
            toml::from_str(text).map_err(|e| PlantError::ConfigParse(e.to_string()))?;
        config.validate()?;
        Ok(config)
    }

    /// The configuration from a TOML file, or the default without one.
    pub fn load(path: Option<&std::path::Path>) -> Result<Self, PlantError> {
        match path {
            None => Ok(Self::default()),
            Some(p) => {
                let text = std::fs::read_to_string(p).map_err(|e| {
                    PlantError::ConfigParse(format!("cannot read {}: {e}", p.display()))
                })?;
                Self::from_toml(&text)
            }
        }
    }

    /// The configuration as TOML (without the comments of [`DEFAULT_TOML`]).
    pub fn to_toml(&self) -> Result<String, PlantError> {
        toml::to_string(self).map_err(|e| PlantError::ConfigParse(e.to_string()))
    }

    /// Full-duty heating power of one spring, watts.
    pub fn full_duty_power_w(&self) -> f64 {
        let e = &self.electrical;
        let r = e.spring_resistance_ohm + e.series_resistance_ohm;
        e.supply_v * e.supply_v * e.spring_resistance_ohm / (r * r)
    }

    /// Checks every number for range; the error names the key and the limit.
    pub fn validate(&self) -> Result<(), PlantError> {
        let e = &self.electrical;
        positive("electrical.supply_v", e.supply_v)?;
        positive("electrical.spring_resistance_ohm", e.spring_resistance_ohm)?;
        non_negative("electrical.series_resistance_ohm", e.series_resistance_ohm)?;
        if e.pwm_levels == 0 {
            return Err(PlantError::BadConfig {
                key: "electrical.pwm_levels",
                reason: "0 must be at least 1".into(),
            });
        }
        if !(e.duty_cap.is_finite() && e.duty_cap > 0.0 && e.duty_cap <= 1.0) {
            return Err(PlantError::BadConfig {
                key: "electrical.duty_cap",
                reason: format!("{} must lie in (0, 1]", e.duty_cap),
            });
        }
        let t = &self.thermal;
        finite("thermal.ambient_c", t.ambient_c)?;
        if !(-40.0..=60.0).contains(&t.ambient_c) {
            return Err(PlantError::BadConfig {
                key: "thermal.ambient_c",
                reason: format!("{} C must lie in [-40, 60] C", t.ambient_c),
            });
        }
        positive("thermal.heat_capacity_j_per_k", t.heat_capacity_j_per_k)?;
        positive("thermal.convection_tau_s", t.convection_tau_s)?;
        non_negative("thermal.convection_exponent", t.convection_exponent)?;
        non_negative("thermal.latent_heat_j", t.latent_heat_j)?;
        non_negative("thermal.draft_rms", t.draft_rms)?;
        if t.draft_rms >= 0.5 {
            return Err(PlantError::BadConfig {
                key: "thermal.draft_rms",
                reason: format!("{} must be < 0.5", t.draft_rms),
            });
        }
        positive("thermal.draft_correlation_s", t.draft_correlation_s)?;
        let s = &self.sma;
        finite("sma.transformation_centre_c", s.transformation_centre_c)?;
        non_negative("sma.transformation_spread_k", s.transformation_spread_k)?;
        positive("sma.hysteron_ramp_k", s.hysteron_ramp_k)?;
        positive(
            "sma.hysteresis_half_width_min_k",
            s.hysteresis_half_width_min_k,
        )?;
        if !(s.hysteresis_half_width_max_k.is_finite()
            && s.hysteresis_half_width_max_k >= s.hysteresis_half_width_min_k)
        {
            return Err(PlantError::BadConfig {
                key: "sma.hysteresis_half_width_max_k",
                reason: format!(
                    "{} must be >= hysteresis_half_width_min_k ({})",
                    s.hysteresis_half_width_max_k, s.hysteresis_half_width_min_k
                ),
            });
        }
        if s.hysteron_ramp_k >= s.hysteresis_half_width_min_k {
            return Err(PlantError::BadConfig {
                key: "sma.hysteron_ramp_k",
                reason: format!(
                    "{} must be < hysteresis_half_width_min_k ({})",
                    s.hysteron_ramp_k, s.hysteresis_half_width_min_k
                ),
            });
        }
        for (key, n) in [("sma.centres", s.centres), ("sma.widths", s.widths)] {
            if !(1..=64).contains(&n) {
                return Err(PlantError::BadConfig {
                    key,
                    reason: format!("{n} must lie in [1, 64]"),
                });
            }
        }
        non_negative("sma.stress_shift_k_per_n", s.stress_shift_k_per_n)?;
        positive(
            "sma.stiffness_austenite_n_per_m",
            s.stiffness_austenite_n_per_m,
        )?;
        positive(
            "sma.stiffness_martensite_n_per_m",
            s.stiffness_martensite_n_per_m,
        )?;
        non_negative("sma.transformation_stroke_m", s.transformation_stroke_m)?;
        positive("sma.max_force_n", s.max_force_n)?;
        positive("sma.max_stretch_m", s.max_stretch_m)?;
        let m = &self.mounting;
        positive("mounting.prestretch_m", m.prestretch_m)?;
        if m.prestretch_m > s.max_stretch_m {
            return Err(PlantError::BadConfig {
                key: "mounting.prestretch_m",
                reason: format!(
                    "{} m must be <= sma.max_stretch_m ({} m)",
                    m.prestretch_m, s.max_stretch_m
                ),
            });
        }
        let l = &self.load_cell;
        positive("load_cell.counts_per_n", l.counts_per_n)?;
        positive("load_cell.host_counts_per_n", l.host_counts_per_n)?;
        non_negative("load_cell.noise_counts_rms", l.noise_counts_rms)?;
        positive("load_cell.sample_rate_hz", l.sample_rate_hz)?;
        if l.tare_samples == 0 {
            return Err(PlantError::BadConfig {
                key: "load_cell.tare_samples",
                reason: "0 must be at least 1".into(),
            });
        }
        let r = &self.robot;
        positive("robot.youngs_modulus_scale", r.youngs_modulus_scale)?;
        finite("robot.tip_mass_offset_kg", r.tip_mass_offset_kg)?;
        non_negative("robot.capstan_mu", r.capstan_mu)?;
        positive("robot.friction_band_n", r.friction_band_n)?;
        non_negative("robot.load_kg", r.load_kg)?;
        non_negative("robot.pump_object_kg", r.pump_object_kg)?;
        for g in r.gravity {
            finite("robot.gravity", g)?;
        }
        non_negative("tracker.noise_m_rms", self.tracker.noise_m_rms)?;
        let v = &self.solver;
        positive("solver.step_s", v.step_s)?;
        if v.step_s > 0.05 {
            return Err(PlantError::BadConfig {
                key: "solver.step_s",
                reason: format!("{} s must be <= 0.05 s", v.step_s),
            });
        }
        positive("solver.rod_tolerance_n", v.rod_tolerance_n)?;
        if v.rod_max_iterations == 0 {
            return Err(PlantError::BadConfig {
                key: "solver.rod_max_iterations",
                reason: "0 must be at least 1".into(),
            });
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_toml_equals_default_config() {
        let parsed = PlantConfig::from_toml(DEFAULT_TOML).unwrap();
        assert_eq!(parsed, PlantConfig::default());
    }

    #[test]
    fn partial_file_keeps_other_defaults() {
        let c = PlantConfig::from_toml("[thermal]\nambient_c = 30.0\n").unwrap();
        assert_eq!(c.thermal.ambient_c, 30.0);
        assert_eq!(c.sma, Sma::default());
    }

    #[test]
    fn unknown_key_and_bad_value_are_refused_by_name() {
        let e = PlantConfig::from_toml("[thermal]\nambiant_c = 30.0\n").unwrap_err();
        assert!(e.to_string().contains("ambiant_c"), "{e}");
        let e = PlantConfig::from_toml("[thermal]\nconvection_tau_s = -1.0\n").unwrap_err();
        assert!(e.to_string().contains("thermal.convection_tau_s"), "{e}");
    }

    #[test]
    fn round_trip_through_toml_is_exact() {
        let c = PlantConfig::default();
        let text = c.to_toml().unwrap();
        assert_eq!(PlantConfig::from_toml(&text).unwrap(), c);
    }
}
