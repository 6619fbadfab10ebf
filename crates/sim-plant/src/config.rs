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
# Drift of a cheap 500 g bar cell (Seeed Studio "Weight Sensor (Load Cell) 0-500g",
# specification: creep (30 min) 0.05 % F.S., temperature effect on zero 0.05 % F.S./10 C).
# Rated capacity of the cell (500 g).
full_scale_n = 4.903325
# Creep: under a load step the reading moves by creep_pct_fs % of full scale (for a
# full-scale step) within creep_period_s, first order with time constant creep_tau_s (the
# time constant is not in the datasheet: an assumption).
creep_pct_fs = 0.05
creep_period_s = 1800.0
creep_tau_s = 600.0
# Zero drift: each cell's zero moves by up to zero_tempco_pct_fs_per_10k % of full scale per
# 10 K (its coefficient drawn within +-this bound per seed) with the room's temperature, which
# wanders about its mean (Ornstein-Uhlenbeck: rms and correlation time; an assumption).
zero_tempco_pct_fs_per_10k = 0.05
room_temperature_rms_k = 1.0
room_temperature_correlation_s = 3600.0

[springs]
# Per-spring variation (spring 1, 2, 3), multiplying the [sma] values: spring rates (both
# phases), the force limit, and the Joule heating power (a spring of other resistance or
# contact). A spring 15 % weaker than the others: stiffness_scale = [0.85, 1.0, 1.0].
stiffness_scale = [1.0, 1.0, 1.0]
max_force_scale = [1.0, 1.0, 1.0]
heating_scale = [1.0, 1.0, 1.0]

[robot]
# Rod model of the true robot: "disks" (a backbone with discrete disks, tendons as chords
# from hole to hole, capstan friction at every hole; see docs/plant-and-tension.md) or
# "constant-curvature" (closed form, no gravity, no friction; fast, approximate).
model = "disks"
# Segments between disks (disks 1 .. N, disk N the tip disk; the paper's Figure 4B: 8).
disks = 8
# Backbone wire (superelastic NiTi): length, radius, Young's modulus, Poisson ratio, mass.
# E, disk and tip mass are fitted to the paper's measured Table 3 tips (horizontal, no
# tension; crates/sim-plant/examples/fit_table3.rs).
length_m = 0.120
backbone_radius_m = 0.0004
youngs_modulus_pa = 78.0e9
poisson_ratio = 0.33
backbone_mass_kg = 0.0006
# Each intermediate disk, and the tip disk with the suction cup, as point masses.
disk_mass_kg = 0.00076
tip_mass_kg = 0.00125
# Tendon holes: distance from the backbone, and each tendon's angle error (a hole drilled
# off its nominal 0, 120, 240 degrees), rad.
tendon_offset_m = 0.008
# Radius of the disks: the body the plant checks against a scene's obstacles (the backbone
# inflated by it; no contact mechanics, docs/tasks.md).
disk_radius_m = 0.010
hole_angle_errors_rad = [0.0, 0.0, 0.0]
# Capstan friction coefficient at every hole, and the presliding length of the regularised
# stick-slide (the tendon's motion through a hole over which friction turns around).
capstan_mu = 0.12
presliding_m = 0.00005
# Tilt of the base plate: rotation about X, then about Y, rad.
base_tilt_rad = [0.0, 0.0]
# No tendon tension whatever the rod does (the paper's "without tendon tension" set-up).
tendons_slack = false
load_kg = 0.0
# Unit gravity vector in the base frame; the paper's robot hangs tip-down.
gravity = [0.0, 0.0, 1.0]
# Mass gripped when the suction pump switches on (0 = nothing under the cup).
pump_object_kg = 0.0
# A carried load that changes over time, replacing load_kg: "T:G,T:G,..." (plant time in s
# from the start of the drawing : grams), linear between points, held after the last; a step
# is two points at the same time. Unset: the load is load_kg.
# load_profile = "0:0,60:20"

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

# A fan blowing on the springs (absent by default; the robot has none unless one is added).
# Its air speed at full duty gives each blown spring a forced-convection conductance on top of
# still air's: Hilpert's correlation for a cylinder (the 0.6 mm wire) in cross-flow against
# Churchill-Chu's natural convection at 50 K (Incropera, Fundamentals of Heat and Mass Transfer,
# 6th ed., eqs. 7.52 and 9.34, air at 325 K); at 1.5 m/s a spring at 50 K cools 5.6 times
# faster than in still air (published for SMA actuators with airflow or heat sinks: 3.6-5.8).
# The fan's speed follows its duty with the spin-up time constant. For example:
# [fan]
# present = true
# springs = [1, 2, 3]
# air_speed_m_s = 1.5
# wire_diameter_m = 0.0006
# spin_up_s = 0.5

# Injected faults (none by default). Each [[faults]] entry breaks one part of spring 1, 2 or 3
# from plant time at_s (s) on: "cell-stall" (the converter repeats its last counts exactly),
# "cell-unplugged" (the cell stops answering; after 0.2 s the firmware's SENSOR_FAULT),
# "spring-break" (the spring pulls no more), "heater-open" (no heating whatever the duty),
# "tendon-snap" (the tendon is cut between the cell and the robot). For example:
# [[faults]]
# kind = "heater-open"
# spring = 2
# at_s = 30.0
"#;

/// A fan that blows on some of the springs, driven by a PWM duty.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Fan {
    /// Whether the robot has the fan.
    pub present: bool,
    /// The springs it blows on, 1-based.
    pub springs: Vec<usize>,
    /// Air speed over the springs at full duty, m/s.
    pub air_speed_m_s: f64,
    /// Diameter of the spring wire the correlation is taken for, m.
    pub wire_diameter_m: f64,
    /// Time constant of the fan's speed after a change of duty, s.
    pub spin_up_s: f64,
}

impl Default for Fan {
    fn default() -> Self {
        Self {
            present: false,
            springs: vec![1, 2, 3],
            air_speed_m_s: 1.5,
            wire_diameter_m: 0.6e-3,
            spin_up_s: 0.5,
        }
    }
}

/// Air at 325 K (Incropera, Table A.4, between 300 and 350 K): kinematic viscosity, m²/s.
const AIR_NU_M2_PER_S: f64 = 18.4e-6;
/// Prandtl number of air at 325 K.
const AIR_PR: f64 = 0.703;
/// Thermal diffusivity of air at 325 K, m²/s.
const AIR_ALPHA_M2_PER_S: f64 = 26.2e-6;

impl Fan {
    /// True when there is no fan (what an unchanged configuration says).
    pub fn is_absent(&self) -> bool {
        *self == Fan::default()
    }

    /// Whether spring `i` (0-based) is blown on.
    pub fn blows_on(&self, i: usize) -> bool {
        self.present && self.springs.contains(&(i + 1))
    }

    /// Forced-convection coefficient over natural convection at 50 K, at `speed_m_s` of air:
    /// Hilpert's `Nu = C·Re^m·Pr^(1/3)` for a cylinder in cross-flow against Churchill–Chu's
    /// horizontal cylinder at 50 K (both for [`Fan::wire_diameter_m`], air at 325 K).
    pub fn forced_over_natural(&self, speed_m_s: f64) -> f64 {
        let d = self.wire_diameter_m;
        let re = speed_m_s.max(0.0) * d / AIR_NU_M2_PER_S;
        if re <= 0.0 {
            return 0.0;
        }
        let (c, m) = match re {
            r if r < 4.0 => (0.989, 0.330),
            r if r < 40.0 => (0.911, 0.385),
            r if r < 4000.0 => (0.683, 0.466),
            r if r < 40_000.0 => (0.193, 0.618),
            _ => (0.027, 0.805),
        };
        let nu_forced = c * re.powf(m) * AIR_PR.cbrt();
        // Churchill–Chu at 50 K over ambient (film 325 K, β = 1/T_film).
        let ra = 9.81 / 325.0 * 50.0 * d.powi(3) / (AIR_NU_M2_PER_S * AIR_ALPHA_M2_PER_S);
        let denom = (1.0 + (0.559 / AIR_PR).powf(9.0 / 16.0)).powf(8.0 / 27.0);
        let nu_natural = (0.60 + 0.387 * ra.powf(1.0 / 6.0) / denom).powi(2);
        // The same wire in the same air: h = Nu·k/d, so k and d cancel.
        nu_forced / nu_natural
    }
}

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
    /// Rated capacity of the cell, N (the 500 g bar cell: 0.5 kg × 9.80665 m/s²). The
    /// datasheet's creep and temperature effects are percentages of it.
    pub full_scale_n: f64,
    /// Creep, % of full scale: the reading's change within [`Self::creep_period_s`] after a
    /// full-scale load step (a smaller step creeps in proportion). Seeed Studio, "Weight
    /// Sensor (Load Cell) 0-500g" (wiki.seeedstudio.com/Weight_Sensor_Load_Cell_0-500g),
    /// specification "Creep(30min) %.F.S 0.05". 0 turns creep off.
    pub creep_pct_fs: f64,
    /// The period the datasheet's creep figure is given for, s (30 min).
    pub creep_period_s: f64,
    /// Time constant of the first-order creep, s. Not in the datasheet (an assumption: a
    /// strain-gauge cell creeps mostly within minutes); with it, a step creeps towards
    /// `creep_pct_fs / (1 − exp(−creep_period_s / creep_tau_s))` % of the step.
    pub creep_tau_s: f64,
    /// Bound of each cell's temperature effect on zero, % of full scale per 10 K. The same
    /// datasheet: "Temperature effect on zero %F.S/10℃ 0.05". Each cell's coefficient is drawn
    /// uniformly within ± this bound from the plant's seed. 0 turns zero drift off.
    pub zero_tempco_pct_fs_per_10k: f64,
    /// Rms of the room temperature's wander about its mean, K (an Ornstein-Uhlenbeck process
    /// shared by the three cells; an assumption for a lab room, not from a datasheet). It moves
    /// the cells' zero only, not the springs' ambient.
    pub room_temperature_rms_k: f64,
    /// Correlation time of the room temperature's wander, s.
    pub room_temperature_correlation_s: f64,
}

/// Which rod model answers for the true robot.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RodModel {
    /// Backbone with discrete disks, chord tendons and friction at every hole.
    Disks,
    /// Closed-form constant curvature without gravity or friction.
    ConstantCurvature,
}

/// Per-spring variation (multipliers on the `[sma]` and heating values).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Springs {
    /// Spring rates of spring 1, 2, 3 as multiples of the `[sma]` rates.
    pub stiffness_scale: [f64; 3],
    /// Force limits as multiples of `sma.max_force_n`.
    pub max_force_scale: [f64; 3],
    /// Joule heating power as multiples of the nominal.
    pub heating_scale: [f64; 3],
}

/// The true robot (differs from the controller's model, in structure and parameters).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrueRobot {
    /// Rod model.
    pub model: RodModel,
    /// Segments between disks.
    pub disks: usize,
    /// Backbone length.
    pub length_m: f64,
    /// Backbone wire radius.
    pub backbone_radius_m: f64,
    /// Young's modulus of the backbone.
    pub youngs_modulus_pa: f64,
    /// Poisson ratio of the backbone.
    pub poisson_ratio: f64,
    /// Mass of the backbone wire.
    pub backbone_mass_kg: f64,
    /// Mass of each intermediate disk.
    pub disk_mass_kg: f64,
    /// Mass of the tip disk with the suction cup.
    pub tip_mass_kg: f64,
    /// Distance of the tendon holes from the backbone.
    pub tendon_offset_m: f64,
    /// Radius of the disks (the body checked against obstacles).
    pub disk_radius_m: f64,
    /// Angle errors of the tendon holes, rad.
    pub hole_angle_errors_rad: [f64; 3],
    /// Capstan friction coefficient at every hole.
    pub capstan_mu: f64,
    /// Presliding length of the regularised stick-slide.
    pub presliding_m: f64,
    /// Base plate tilt about X then Y, rad.
    pub base_tilt_rad: [f64; 2],
    /// The tendons carry no tension.
    pub tendons_slack: bool,
    /// Carried load at the start.
    pub load_kg: f64,
    /// Unit gravity vector, base frame.
    pub gravity: [f64; 3],
    /// Mass gripped when the pump switches on.
    pub pump_object_kg: f64,
    /// A carried load that changes over time, `T:G,T:G,...` (plant time in s from the start of
    /// the drawing : grams; [`crate::load_profile::LoadProfile`]); replaces `load_kg` when set.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub load_profile: Option<String>,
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
    /// Per-spring variation.
    pub springs: Springs,
    /// The true robot.
    pub robot: TrueRobot,
    /// Tip tracker.
    pub tracker: Tracker,
    /// Numerics.
    pub solver: Solver,
    /// A fan on the springs (absent by default, and then left out when the config is
    /// written, so a run without one logs what it did before fans existed).
    #[serde(skip_serializing_if = "Fan::is_absent")]
    pub fan: Fan,
    /// Faults injected at given plant times (`[[faults]]` entries; none by default, and then
    /// left out when the config is written, so a fault-free run's log is what it was).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub faults: Vec<FaultSpec>,
}

/// What breaks in an injected fault.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum FaultKind {
    /// The load cell's converter keeps handing out its last reading (no noise, no change):
    /// nothing on the line says so.
    CellStall,
    /// The load cell stops answering: the firmware marks its channel stale (SENSOR_FAULT).
    CellUnplugged,
    /// The SMA spring breaks: it pulls no more, whatever its temperature.
    SpringBreak,
    /// The heater's circuit opens: a duty heats nothing.
    HeaterOpen,
    /// The tendon snaps between the load cell and the robot: the cell reads no tension and
    /// the robot is pulled by the other two.
    TendonSnap,
}

impl FaultKind {
    /// The name used in the plant config and in reports (`cell-stall`, ...).
    pub fn as_str(self) -> &'static str {
        match self {
            FaultKind::CellStall => "cell-stall",
            FaultKind::CellUnplugged => "cell-unplugged",
            FaultKind::SpringBreak => "spring-break",
            FaultKind::HeaterOpen => "heater-open",
            FaultKind::TendonSnap => "tendon-snap",
        }
    }

    /// This kind's bit in a [`FaultMask`](crate::plant::FaultMask) (1, 2, 4, 8, 16 in the
    /// order of [`FaultKind::ALL`]).
    pub fn bit(self) -> u8 {
        match self {
            FaultKind::CellStall => 1,
            FaultKind::CellUnplugged => 2,
            FaultKind::SpringBreak => 4,
            FaultKind::HeaterOpen => 8,
            FaultKind::TendonSnap => 16,
        }
    }

    /// Every kind, in the order of the docs.
    pub const ALL: [FaultKind; 5] = [
        FaultKind::CellStall,
        FaultKind::CellUnplugged,
        FaultKind::SpringBreak,
        FaultKind::HeaterOpen,
        FaultKind::TendonSnap,
    ];
}

/// One injected fault: `[[faults]]` with `kind`, `spring` (1..3: the spring, its heater, its
/// tendon or its load cell) and `at_s` (plant time of the onset, s).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FaultSpec {
    /// What breaks.
    pub kind: FaultKind,
    /// Which spring (1, 2 or 3).
    pub spring: usize,
    /// Plant time of the onset, s.
    pub at_s: f64,
}

impl FaultSpec {
    /// The spring's index (0, 1, 2).
    pub fn index(&self) -> usize {
        self.spring.saturating_sub(1)
    }

    /// True once the plant's clock has reached the onset.
    pub fn active_at(&self, time_s: f64) -> bool {
        time_s >= self.at_s
    }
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
            full_scale_n: 4.903_325,
            creep_pct_fs: 0.05,
            creep_period_s: 1800.0,
            creep_tau_s: 600.0,
            zero_tempco_pct_fs_per_10k: 0.05,
            room_temperature_rms_k: 1.0,
            room_temperature_correlation_s: 3600.0,
        }
    }
}

impl Default for Springs {
    fn default() -> Self {
        Self {
            stiffness_scale: [1.0; 3],
            max_force_scale: [1.0; 3],
            heating_scale: [1.0; 3],
        }
    }
}

impl Default for TrueRobot {
    fn default() -> Self {
        Self {
            model: RodModel::Disks,
            disks: 8,
            length_m: 0.120,
            backbone_radius_m: 0.0004,
            youngs_modulus_pa: 78.0e9,
            poisson_ratio: 0.33,
            backbone_mass_kg: 0.0006,
            disk_mass_kg: 0.00076,
            tip_mass_kg: 0.00125,
            tendon_offset_m: 0.008,
            disk_radius_m: 0.010,
            hole_angle_errors_rad: [0.0; 3],
            capstan_mu: 0.12,
            presliding_m: 0.00005,
            base_tilt_rad: [0.0; 2],
            tendons_slack: false,
            load_kg: 0.0,
            gravity: [0.0, 0.0, 1.0],
            pump_object_kg: 0.0,
            load_profile: None,
        }
    }
}

/// Largest carried load the plant accepts, kg (the cosserat model's limit).
pub const MAX_LOAD_KG: f64 = 0.5;

impl TrueRobot {
    /// The parsed `load_profile`, if any.
    pub fn load_profile(&self) -> Result<Option<crate::load_profile::LoadProfile>, PlantError> {
        self.load_profile
            .as_deref()
            .map(|text| {
                crate::load_profile::LoadProfile::parse(text, MAX_LOAD_KG).map_err(|e| {
                    PlantError::BadConfig {
                        key: "robot.load_profile",
                        reason: e.to_string(),
                    }
                })
            })
            .transpose()
    }

    /// The disk rod's parameters.
    pub fn disk_params(&self) -> crate::disks::DiskRodParams {
        let third = 2.0 * core::f64::consts::FRAC_PI_3;
        crate::disks::DiskRodParams {
            length_m: self.length_m,
            radius_m: self.backbone_radius_m,
            youngs_modulus_pa: self.youngs_modulus_pa,
            poisson_ratio: self.poisson_ratio,
            backbone_mass_kg: self.backbone_mass_kg,
            segments: self.disks,
            disk_mass_kg: self.disk_mass_kg,
            tip_mass_kg: self.tip_mass_kg,
            tendon_offset_m: self.tendon_offset_m,
            tendon_angles_rad: [0, 1, 2].map(|i| third * i as f64 + self.hole_angle_errors_rad[i]),
            base_tilt_rad: self.base_tilt_rad,
            gravity_unit: {
                let n = self.gravity.iter().map(|g| g * g).sum::<f64>().sqrt();
                self.gravity.map(|g| g / n)
            },
            gravity_m_per_s2: crate::GRAVITY_M_PER_S2,
            capstan_mu: self.capstan_mu,
            presliding_m: self.presliding_m,
            steps_per_segment: (32 / self.disks.max(1)).clamp(1, 4),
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

/// A TOML error as one line: where, which key, why.
fn one_line(e: &toml::de::Error, text: &str) -> String {
    let message = e.message().trim().replace('\n', " ");
    match e.span() {
        Some(span) => {
            let start = span.start.min(text.len());
            let line = text[..start].matches('\n').count() + 1;
            let key = text.get(span.clone()).unwrap_or("").trim();
            if message.starts_with("unknown field") {
                format!("line {line}: unknown key `{key}` ({message})")
            } else if key.is_empty() || key.contains('\n') {
                format!("line {line}: {message}")
            } else {
                format!("line {line}, `{key}`: {message}")
            }
        }
        None => message,
    }
}

/// The largest load-cell noise a plant may have, counts rms: 1 % of the HX711's 2^23 counts.
pub const MAX_NOISE_COUNTS_RMS: f64 = 83_886.0;
/// The highest load-cell conversion rate a plant may have, Hz.
pub const MAX_SAMPLE_RATE_HZ: f64 = 1000.0;

fn in_range(
    name: &'static str,
    value: f64,
    lo: f64,
    hi: f64,
    unit: &str,
) -> Result<(), PlantError> {
    if value.is_finite() && (lo..=hi).contains(&value) {
        Ok(())
    } else {
        Err(PlantError::BadConfig {
            key: name,
            reason: format!(
                "{}{unit} must lie in [{}, {}]{unit}",
                num(value),
                num(lo),
                num(hi)
            ),
        })
    }
}

impl PlantConfig {
    /// Parses a TOML plant configuration (missing keys keep their defaults) and validates it.
    pub fn from_toml(text: &str) -> Result<Self, PlantError> {
        let config: PlantConfig =
            toml::from_str(text).map_err(|e| PlantError::ConfigParse(one_line(&e, text)))?;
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
        let fan = &self.fan;
        if let Some(&s) = fan.springs.iter().find(|s| !(1..=3).contains(*s)) {
            return Err(PlantError::BadConfig {
                key: "fan.springs",
                reason: format!("{s} must be 1, 2 or 3"),
            });
        }
        positive("fan.air_speed_m_s", fan.air_speed_m_s)?;
        if fan.air_speed_m_s > 20.0 {
            return Err(PlantError::BadConfig {
                key: "fan.air_speed_m_s",
                reason: format!("{} m/s must be at most 20 m/s", fan.air_speed_m_s),
            });
        }
        positive("fan.wire_diameter_m", fan.wire_diameter_m)?;
        if fan.wire_diameter_m > 5e-3 {
            return Err(PlantError::BadConfig {
                key: "fan.wire_diameter_m",
                reason: format!("{} m must be at most 0.005 m", fan.wire_diameter_m),
            });
        }
        non_negative("fan.spin_up_s", fan.spin_up_s)?;
        for f in &self.faults {
            if !(1..=3).contains(&f.spring) {
                return Err(PlantError::BadConfig {
                    key: "faults.spring",
                    reason: format!(
                        "{} must be 1, 2 or 3 (in a {} fault)",
                        f.spring,
                        f.kind.as_str()
                    ),
                });
            }
            if !(f.at_s.is_finite() && f.at_s >= 0.0 && f.at_s <= 1e6) {
                return Err(PlantError::BadConfig {
                    key: "faults.at_s",
                    reason: format!(
                        "{} s must lie in [0, 1e6] s (in a {} fault)",
                        f.at_s,
                        f.kind.as_str()
                    ),
                });
            }
        }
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
        in_range("sma.max_force_n", s.max_force_n, 0.1, 20.0, " N")?;
        in_range(
            "sma.stiffness_austenite_n_per_m",
            s.stiffness_austenite_n_per_m,
            1.0,
            1e4,
            " N/m",
        )?;
        in_range(
            "sma.stiffness_martensite_n_per_m",
            s.stiffness_martensite_n_per_m,
            1.0,
            1e4,
            " N/m",
        )?;
        in_range(
            "sma.transformation_stroke_m",
            s.transformation_stroke_m,
            0.0,
            0.2,
            " m",
        )?;
        in_range("sma.max_stretch_m", s.max_stretch_m, 1e-3, 0.5, " m")?;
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
        // An HX711 reads ±2^23 counts: noise past 1 % of that range is no load cell any more.
        in_range(
            "load_cell.noise_counts_rms",
            l.noise_counts_rms,
            0.0,
            MAX_NOISE_COUNTS_RMS,
            " counts",
        )?;
        // The HX711 converts at 10 or 80 Hz; past 1 kHz a run of minutes takes hours to simulate.
        in_range(
            "load_cell.sample_rate_hz",
            l.sample_rate_hz,
            1.0,
            MAX_SAMPLE_RATE_HZ,
            " Hz",
        )?;
        if l.tare_samples == 0 {
            return Err(PlantError::BadConfig {
                key: "load_cell.tare_samples",
                reason: "0 must be at least 1".into(),
            });
        }
        positive("load_cell.full_scale_n", l.full_scale_n)?;
        non_negative("load_cell.creep_pct_fs", l.creep_pct_fs)?;
        if l.creep_pct_fs > 10.0 {
            return Err(PlantError::BadConfig {
                key: "load_cell.creep_pct_fs",
                reason: format!(
                    "{} % of full scale must be <= 10 % (a load cell's creep is a fraction of a per cent)",
                    l.creep_pct_fs
                ),
            });
        }
        positive("load_cell.creep_period_s", l.creep_period_s)?;
        positive("load_cell.creep_tau_s", l.creep_tau_s)?;
        non_negative(
            "load_cell.zero_tempco_pct_fs_per_10k",
            l.zero_tempco_pct_fs_per_10k,
        )?;
        non_negative("load_cell.room_temperature_rms_k", l.room_temperature_rms_k)?;
        positive(
            "load_cell.room_temperature_correlation_s",
            l.room_temperature_correlation_s,
        )?;
        let sp = &self.springs;
        for (key, v) in [
            ("springs.stiffness_scale", sp.stiffness_scale),
            ("springs.max_force_scale", sp.max_force_scale),
            ("springs.heating_scale", sp.heating_scale),
        ] {
            for x in v {
                in_range(key, x, 0.5, 1.5, "")?;
            }
        }
        let r = &self.robot;
        if !(1..=64).contains(&r.disks) {
            return Err(PlantError::BadConfig {
                key: "robot.disks",
                reason: format!("{} must lie in [1, 64]", r.disks),
            });
        }
        in_range("robot.length_m", r.length_m, 0.02, 0.5, " m")?;
        in_range(
            "robot.backbone_radius_m",
            r.backbone_radius_m,
            5e-5,
            3e-3,
            " m",
        )?;
        in_range(
            "robot.youngs_modulus_pa",
            r.youngs_modulus_pa,
            1e9,
            300e9,
            " Pa",
        )?;
        in_range("robot.poisson_ratio", r.poisson_ratio, 0.0, 0.49, "")?;
        in_range(
            "robot.backbone_mass_kg",
            r.backbone_mass_kg,
            0.0,
            0.05,
            " kg",
        )?;
        in_range("robot.disk_mass_kg", r.disk_mass_kg, 0.0, 0.05, " kg")?;
        in_range("robot.tip_mass_kg", r.tip_mass_kg, 0.0, 0.1, " kg")?;
        in_range("robot.tendon_offset_m", r.tendon_offset_m, 5e-4, 0.05, " m")?;
        in_range("robot.disk_radius_m", r.disk_radius_m, 1e-3, 0.1, " m")?;
        for e in r.hole_angle_errors_rad {
            in_range("robot.hole_angle_errors_rad", e, -0.5, 0.5, " rad")?;
        }
        in_range("robot.capstan_mu", r.capstan_mu, 0.0, 1.0, "")?;
        in_range("robot.presliding_m", r.presliding_m, 1e-7, 1e-2, " m")?;
        for t in r.base_tilt_rad {
            in_range("robot.base_tilt_rad", t, -1.5, 1.5, " rad")?;
        }
        in_range("robot.load_kg", r.load_kg, 0.0, 0.5, " kg")?;
        in_range("robot.pump_object_kg", r.pump_object_kg, 0.0, 0.5, " kg")?;
        r.load_profile()?;
        for g in r.gravity {
            finite("robot.gravity", g)?;
        }
        let norm = r.gravity.iter().map(|g| g * g).sum::<f64>().sqrt();
        if (norm - 1.0).abs() > 1e-3 {
            return Err(PlantError::BadConfig {
                key: "robot.gravity",
                reason: format!(
                    "{:?} has norm {norm}, must be a unit vector (1 +- 1e-3)",
                    r.gravity
                ),
            });
        }
        non_negative("tracker.noise_m_rms", self.tracker.noise_m_rms)?;
        let v = &self.solver;
        in_range("solver.step_s", v.step_s, 1e-4, 0.05, " s")?;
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

/// A number as a person reads it in a message: `1e308`, not 309 digits.
fn num(v: f64) -> String {
    let a = v.abs();
    if v.is_finite() && a != 0.0 && !(1e-4..1e9).contains(&a) {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

#[cfg(test)]
mod tests {

    #[test]
    fn faults_parse_and_bad_ones_are_refused_by_key() {
        let c = PlantConfig::from_toml(
            "[[faults]]\nkind = \"cell-stall\"\nspring = 2\nat_s = 12.5\n\n\
             [[faults]]\nkind = \"tendon-snap\"\nspring = 3\nat_s = 0\n",
        )
        .unwrap();
        assert_eq!(c.faults.len(), 2);
        assert_eq!(c.faults[0].kind, FaultKind::CellStall);
        assert_eq!(c.faults[0].index(), 1);
        assert!(!c.faults[0].active_at(12.0) && c.faults[0].active_at(12.5));
        let bad =
            PlantConfig::from_toml("[[faults]]\nkind = \"cell-stall\"\nspring = 4\nat_s = 1\n")
                .unwrap_err()
                .to_string();
        assert!(bad.contains("faults.spring") && bad.contains('4'), "{bad}");
        let bad = PlantConfig::from_toml("[[faults]]\nkind = \"fire\"\nspring = 1\nat_s = 1\n")
            .unwrap_err()
            .to_string();
        assert!(bad.contains("fire"), "{bad}");
        // A fault-free config writes no `faults` key (logs of fault-free runs keep their bytes).
        let text = toml::to_string(&PlantConfig::default()).unwrap();
        assert!(!text.contains("faults"), "{text}");
    }

    use super::*;

    #[test]
    fn the_fan_cools_a_spring_several_times_faster_than_still_air() {
        let fan = Fan::default();
        assert!(fan.is_absent());
        assert!(!fan.blows_on(0));
        let at_full = 1.0 + fan.forced_over_natural(fan.air_speed_m_s);
        // DEFAULT_TOML's comment: 5.6 times at 1.5 m/s (published: 3.6-5.8).
        assert!((at_full - 5.6).abs() < 0.05, "{at_full}");
        assert_eq!(fan.forced_over_natural(0.0), 0.0);
        assert!(fan.forced_over_natural(3.0) > fan.forced_over_natural(1.5));
        let c = PlantConfig::from_toml("[fan]\npresent = true\nsprings = [2]\n").unwrap();
        assert!(c.fan.blows_on(1) && !c.fan.blows_on(0));
        assert!(c.to_toml().unwrap().contains("[fan]"));
        assert!(!PlantConfig::default().to_toml().unwrap().contains("fan"));
        let e = PlantConfig::from_toml("[fan]\nsprings = [4]\n").unwrap_err();
        assert!(e.to_string().contains("fan.springs"), "{e}");
        let e = PlantConfig::from_toml("[fan]\nair_speed_m_s = 30.0\n").unwrap_err();
        assert!(e.to_string().contains("20 m/s"), "{e}");
    }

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
    fn bad_load_cell_drift_keys_are_refused_by_name_and_value() {
        for (text, key, value) in [
            ("creep_pct_fs = -0.1", "load_cell.creep_pct_fs", "-0.1"),
            ("creep_pct_fs = 25.0", "load_cell.creep_pct_fs", "25"),
            ("creep_tau_s = 0.0", "load_cell.creep_tau_s", "0"),
            ("creep_period_s = -5.0", "load_cell.creep_period_s", "-5"),
            ("full_scale_n = 0.0", "load_cell.full_scale_n", "0"),
            (
                "zero_tempco_pct_fs_per_10k = -0.05",
                "load_cell.zero_tempco_pct_fs_per_10k",
                "-0.05",
            ),
            (
                "room_temperature_rms_k = nan",
                "load_cell.room_temperature_rms_k",
                "NaN",
            ),
            (
                "room_temperature_correlation_s = 0.0",
                "load_cell.room_temperature_correlation_s",
                "0",
            ),
        ] {
            let e = PlantConfig::from_toml(&format!("[load_cell]\n{text}\n"))
                .unwrap_err()
                .to_string();
            assert!(e.contains(key) && e.contains(value), "{text}: {e}");
        }
        let off = PlantConfig::from_toml(
            "[load_cell]\ncreep_pct_fs = 0.0\nzero_tempco_pct_fs_per_10k = 0.0\n\
             room_temperature_rms_k = 0.0\n",
        )
        .unwrap();
        assert_eq!(off.load_cell.creep_pct_fs, 0.0);
    }

    #[test]
    fn round_trip_through_toml_is_exact() {
        let c = PlantConfig::default();
        let text = c.to_toml().unwrap();
        assert_eq!(PlantConfig::from_toml(&text).unwrap(), c);
    }
}
