//! Model parameters, in SI units with the unit in every name.

use crate::Error;
use core::f64::consts::PI;

/// Spring force limit of the SMA springs (paper: max force 7 N).
pub const MAX_TENSION_N: f64 = 7.0;
/// Largest carried mass the model accepts (the load cells read 0–500 g).
pub const MAX_LOAD_KG: f64 = 0.5;
/// Largest capstan friction coefficient the model accepts: a tendon on a disk's hole (steel or
/// fishing line on plastic or metal) has μ of a few tenths; 1 already loses 96 % of a tension
/// over a half turn of bend.
pub const MAX_FRICTION_MU: f64 = 1.0;
/// Standard gravity.
pub const STANDARD_GRAVITY_M_PER_S2: f64 = 9.81;

/// The backbone rod: a superelastic NiTi wire carrying the disks.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RodParams {
    /// Length L of the backbone, base to tip.
    pub length_m: f64,
    /// Radius r of the backbone wire.
    pub radius_m: f64,
    /// Young's modulus E.
    pub youngs_modulus_pa: f64,
    /// Poisson's ratio ν (shear modulus G = E / (2 (1 + ν))).
    pub poisson_ratio: f64,
    /// Equivalent density ρ = (disk mass + backbone mass) / backbone volume, so that ρ·A is
    /// the robot's weight per unit length.
    pub density_kg_per_m3: f64,
}

impl RodParams {
    /// The paper's robot (Table 2): L = 120 mm, r = 0.4 mm, E = 77.59 GPa, ν = 0.33,
    /// ρ = 9.35·10⁴ kg/m³.
    pub const fn paper() -> Self {
        RodParams {
            length_m: 0.120,
            radius_m: 0.4e-3,
            youngs_modulus_pa: 77.59e9,
            poisson_ratio: 0.33,
            density_kg_per_m3: 9.35e4,
        }
    }

    /// Cross-section area A = π r².
    pub fn area_m2(&self) -> f64 {
        PI * self.radius_m * self.radius_m
    }

    /// Second moment of area I = π r⁴ / 4.
    pub fn second_moment_m4(&self) -> f64 {
        let r2 = self.radius_m * self.radius_m;
        PI * r2 * r2 / 4.0
    }

    /// Shear modulus G = E / (2 (1 + ν)).
    pub fn shear_modulus_pa(&self) -> f64 {
        self.youngs_modulus_pa / (2.0 * (1.0 + self.poisson_ratio))
    }

    /// Bending stiffness E·I.
    pub fn bending_stiffness_nm2(&self) -> f64 {
        self.youngs_modulus_pa * self.second_moment_m4()
    }

    /// Torsional stiffness G·J with J = 2 I.
    pub fn torsional_stiffness_nm2(&self) -> f64 {
        self.shear_modulus_pa() * 2.0 * self.second_moment_m4()
    }

    /// Mass per unit length ρ·A.
    pub fn mass_per_length_kg_per_m(&self) -> f64 {
        self.density_kg_per_m3 * self.area_m2()
    }

    /// Checks every parameter is finite and physical.
    pub fn validate(&self) -> Result<(), Error> {
        let positive = [
            ("length_m", self.length_m),
            ("radius_m", self.radius_m),
            ("youngs_modulus_pa", self.youngs_modulus_pa),
        ];
        for (name, value) in positive {
            if !value.is_finite() || value <= 0.0 {
                return Err(Error::InvalidParameter { name, value });
            }
        }
        if !self.density_kg_per_m3.is_finite() || self.density_kg_per_m3 < 0.0 {
            return Err(Error::InvalidParameter {
                name: "density_kg_per_m3",
                value: self.density_kg_per_m3,
            });
        }
        if !(self.poisson_ratio.is_finite()
            && -1.0 < self.poisson_ratio
            && self.poisson_ratio < 0.5)
        {
            return Err(Error::InvalidParameter {
                name: "poisson_ratio",
                value: self.poisson_ratio,
            });
        }
        Ok(())
    }
}

impl Default for RodParams {
    fn default() -> Self {
        Self::paper()
    }
}

/// Where the three tendons pass the disks.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tendons {
    /// Distance L0 of every tendon from the backbone.
    pub offset_m: f64,
    /// Angle θi of tendon i about +Z, measured from +X.
    pub angles_rad: [f64; 3],
}

impl Tendons {
    /// The paper's routing: L0 = 8 mm, θ = 0°, 120°, 240° (tendon 1 on +X).
    pub fn paper() -> Self {
        Tendons {
            offset_m: 8e-3,
            angles_rad: [0.0, 2.0 * PI / 3.0, 4.0 * PI / 3.0],
        }
    }

    /// Position of tendon i in the section frame (x, y).
    pub fn position_m(&self, i: usize) -> [f64; 2] {
        let a = self.angles_rad[i];
        [self.offset_m * libm::cos(a), self.offset_m * libm::sin(a)]
    }

    /// Moment arm of tendon i: the section-frame moment (x, y) per newton of tension,
    /// L0 · (−sin θi, cos θi).
    pub fn moment_arm_m(&self, i: usize) -> [f64; 2] {
        let a = self.angles_rad[i];
        [-self.offset_m * libm::sin(a), self.offset_m * libm::cos(a)]
    }

    /// The section-frame moment (Mx, My) of three tendon tensions.
    pub fn moment_nm(&self, tensions_n: [f64; 3]) -> [f64; 2] {
        let mut m = [0.0; 2];
        for (i, t) in tensions_n.iter().enumerate() {
            let arm = self.moment_arm_m(i);
            m[0] += t * arm[0];
            m[1] += t * arm[1];
        }
        m
    }

    pub(crate) fn validate(&self) -> Result<(), Error> {
        if !self.offset_m.is_finite() || self.offset_m <= 0.0 {
            return Err(Error::InvalidParameter {
                name: "tendon offset_m",
                value: self.offset_m,
            });
        }
        for a in self.angles_rad {
            if !a.is_finite() {
                return Err(Error::NonFinite {
                    what: "tendon angle",
                });
            }
        }
        Ok(())
    }
}

impl Default for Tendons {
    fn default() -> Self {
        Self::paper()
    }
}

/// How the tendon tensions load the rod.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum TendonModel {
    /// Straight routing with the small-offset approximation: a moment fixed in the section
    /// frame at every s, M_t = Σ Ti·L0·(−sin θi, cos θi, 0), added to the curvature law.
    #[default]
    SectionMoment,
    /// The paper's form: the tendon moment as a point moment at the tip, m(L) = R(L)·M_t,
    /// carried down the rod by m' = −p' × n. Agrees with `SectionMoment` in planar bending.
    TipMoment,
}

/// Friction between the tendons and the disks.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum Friction {
    /// No friction: the tip sees the load-cell tension.
    #[default]
    None,
    /// Capstan friction over the tendon's total change of direction φ (the angle between the
    /// base and tip tangents): T = F·exp(−μφ) pulling in, F·exp(+μφ) paying out.
    Capstan {
        /// Friction coefficient μ (dimensionless, ≥ 0).
        mu: f64,
    },
    /// Capstan friction where it happens, all along the rod: the tension a tendon carries at
    /// s is F·exp(−μψ(s)) pulling in (F·exp(+μψ(s)) paying out), ψ(s) the angle the backbone
    /// has turned through from the base up to s (ψ' = |(ux, uy)|), so the tendon moment falls
    /// along the rod instead of being the tip's everywhere. The limit of a tendon with
    /// capstan friction at many closely spaced holes. Reduces to [`Friction::Capstan`] where
    /// μψ is small along the whole rod (both → the frictionless rod) and, for the tension at
    /// the tip, everywhere on a constant-curvature bend (ψ(L) = φ). Section-moment tendon
    /// model only.
    Distributed {
        /// Friction coefficient μ (dimensionless, ≥ 0).
        mu: f64,
    },
}

impl Friction {
    /// The friction coefficient (0 without friction).
    pub fn mu(&self) -> f64 {
        match *self {
            Friction::None => 0.0,
            Friction::Capstan { mu } | Friction::Distributed { mu } => mu,
        }
    }

    /// True for [`Friction::Distributed`].
    pub fn is_distributed(&self) -> bool {
        matches!(self, Friction::Distributed { .. })
    }

    /// The same form of friction with coefficient `mu` (`Capstan` when there was none), for
    /// a fit that changes μ but not the form.
    pub fn with_mu(self, mu: f64) -> Self {
        match self {
            Friction::Distributed { .. } => Friction::Distributed { mu },
            Friction::None | Friction::Capstan { .. } => Friction::Capstan { mu },
        }
    }

    /// Effective tension over load-cell tension at friction angle `phi_rad` (the bend angle φ
    /// for [`Friction::Capstan`], ψ(L) for [`Friction::Distributed`]).
    pub fn factor(&self, motion: TendonMotion, phi_rad: f64) -> f64 {
        let mu = self.mu();
        if mu == 0.0 {
            return 1.0;
        }
        match motion {
            TendonMotion::PullIn => libm::exp(-mu * phi_rad),
            TendonMotion::PayOut => libm::exp(mu * phi_rad),
        }
    }

    pub(crate) fn validate(&self) -> Result<(), Error> {
        let mu = self.mu();
        if !mu.is_finite() || !(0.0..=MAX_FRICTION_MU).contains(&mu) {
            return Err(Error::InvalidParameter {
                name: "friction mu",
                value: mu,
            });
        }
        Ok(())
    }
}

/// Whether a tendon is being pulled in (spring contracting) or paying out; friction opposes
/// the motion, which gives the model the robot's hysteresis.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum TendonMotion {
    /// The spring contracts: the tip sees less than the load cell.
    #[default]
    PullIn,
    /// The spring relaxes: the tip sees more than the load cell.
    PayOut,
}

/// Gravity: a unit direction in the base frame and a magnitude.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gravity {
    unit: [f64; 3],
    magnitude_m_per_s2: f64,
}

impl Gravity {
    /// The paper's robot hangs with the tip below the base: ĝ = (0, 0, 1).
    pub const HANGING: Gravity = Gravity {
        unit: [0.0, 0.0, 1.0],
        magnitude_m_per_s2: STANDARD_GRAVITY_M_PER_S2,
    };

    /// Standard gravity along `direction`, which must be a unit vector (norm 1 within 1e-3;
    /// it is normalised exactly).
    pub fn new(direction: [f64; 3]) -> Result<Self, Error> {
        if direction.iter().any(|v| !v.is_finite()) {
            return Err(Error::NonFinite {
                what: "gravity direction",
            });
        }
        let norm = libm::sqrt(direction.iter().map(|v| v * v).sum());
        if (norm - 1.0).abs() > 1e-3 {
            return Err(Error::GravityNotUnit { norm });
        }
        Ok(Gravity {
            unit: [
                direction[0] / norm,
                direction[1] / norm,
                direction[2] / norm,
            ],
            magnitude_m_per_s2: STANDARD_GRAVITY_M_PER_S2,
        })
    }

    /// No gravity at all (a weightless rod, for tests against closed-form results).
    pub const fn none() -> Self {
        Gravity {
            unit: [0.0, 0.0, 1.0],
            magnitude_m_per_s2: 0.0,
        }
    }

    /// The unit direction ĝ.
    pub fn unit(&self) -> [f64; 3] {
        self.unit
    }

    /// The magnitude g.
    pub fn magnitude_m_per_s2(&self) -> f64 {
        self.magnitude_m_per_s2
    }

    /// The gravity vector g·ĝ.
    pub fn vector_m_per_s2(&self) -> [f64; 3] {
        [
            self.unit[0] * self.magnitude_m_per_s2,
            self.unit[1] * self.magnitude_m_per_s2,
            self.unit[2] * self.magnitude_m_per_s2,
        ]
    }
}

impl Default for Gravity {
    fn default() -> Self {
        Self::HANGING
    }
}

/// Tolerances and limits of the shooting solver.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SolverOptions {
    /// Convergence tolerance on the dimensionless residual (moment error over EI/L, tip error
    /// over L).
    pub tolerance: f64,
    /// Iteration limit of each Newton loop.
    pub max_iterations: u32,
}

impl Default for SolverOptions {
    fn default() -> Self {
        SolverOptions {
            tolerance: 1e-9,
            max_iterations: 60,
        }
    }
}

/// Everything the model knows about one robot.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Robot {
    /// The backbone.
    pub rod: RodParams,
    /// The tendon routing.
    pub tendons: Tendons,
    /// How the tendon load enters the rod.
    pub tendon_model: TendonModel,
    /// Tendon–disk friction.
    pub friction: Friction,
    /// Mass at the tip that is part of the robot (end disk, suction cup), added to every load.
    pub tip_mass_offset_kg: f64,
    /// Upper limit of a load-cell tension (the spring's maximum force).
    pub max_tension_n: f64,
    /// Solver settings.
    pub solver: SolverOptions,
}

impl Robot {
    /// The paper's robot: Table 2, section-frame tendon moment, no friction, no tip offset.
    pub fn paper() -> Self {
        Robot {
            rod: RodParams::paper(),
            tendons: Tendons::paper(),
            tendon_model: TendonModel::SectionMoment,
            friction: Friction::None,
            tip_mass_offset_kg: 0.0,
            max_tension_n: MAX_TENSION_N,
            solver: SolverOptions::default(),
        }
    }

    /// Checks every parameter.
    pub fn validate(&self) -> Result<(), Error> {
        self.rod.validate()?;
        self.tendons.validate()?;
        self.friction.validate()?;
        if self.friction.is_distributed() && self.tendon_model == TendonModel::TipMoment {
            return Err(Error::InvalidParameter {
                name: "distributed friction needs the section-moment tendon model; tendon_model",
                value: 1.0,
            });
        }
        if !self.tip_mass_offset_kg.is_finite() || self.tip_mass_offset_kg < 0.0 {
            return Err(Error::InvalidParameter {
                name: "tip_mass_offset_kg",
                value: self.tip_mass_offset_kg,
            });
        }
        if !self.max_tension_n.is_finite() || self.max_tension_n <= 0.0 {
            return Err(Error::InvalidParameter {
                name: "max_tension_n",
                value: self.max_tension_n,
            });
        }
        Ok(())
    }

    pub(crate) fn check_load(&self, load_kg: f64) -> Result<(), Error> {
        if !load_kg.is_finite() {
            return Err(Error::NonFinite { what: "load" });
        }
        if !(0.0..=MAX_LOAD_KG).contains(&load_kg) {
            return Err(Error::LoadOutOfRange {
                load_kg,
                max_kg: MAX_LOAD_KG,
            });
        }
        Ok(())
    }
}

impl Default for Robot {
    fn default() -> Self {
        Self::paper()
    }
}
