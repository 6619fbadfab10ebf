//! The robot TOML file: the model parameters `smarod identify --write` produces and
//! `smarod fk`, `ik`, `weigh` read with `--robot FILE`.
//!
//! Every key is optional and defaults to the paper's value, so a file may name only what was
//! identified. Unknown keys are refused (a typo must not silently fall back to the paper).
//!
//! ```toml
//! [rod]
//! youngs_modulus_pa = 7.0e10
//! [friction]
//! mu = 0.08
//! [tip]
//! mass_offset_kg = 0.003
//! [spring]
//! stiffness_n_per_m = 100.0
//! ```

use serde::{Deserialize, Serialize};
use smarod_cosserat::{FkInput, Friction, Gravity, Guess, MAX_LOAD_KG, Robot, RodParams, Tendons};

/// The poses a robot file's model must solve when loaded: straight, and bent by one tendon at
/// 1 N over the others' 0.2 N (tensions 1, 2, 3, N).
pub const PLAUSIBILITY_POSES_N: [[f64; 3]; 2] = [[0.0, 0.0, 0.0], [1.0, 0.2, 0.2]];

/// Why a robot file cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum RobotFileError {
    /// The file is not valid TOML or has an unknown key.
    #[error("robot file: {0}")]
    Parse(String),
    /// A value is outside its physical range.
    #[error("robot file: {0}")]
    Invalid(String),
}

/// `[rod]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RodSection {
    /// Backbone length L.
    pub length_m: f64,
    /// Backbone radius r.
    pub radius_m: f64,
    /// Young's modulus E.
    pub youngs_modulus_pa: f64,
    /// Poisson's ratio ν.
    pub poisson_ratio: f64,
    /// Equivalent density ρ.
    pub density_kg_per_m3: f64,
}

impl Default for RodSection {
    fn default() -> Self {
        let p = RodParams::paper();
        RodSection {
            length_m: p.length_m,
            radius_m: p.radius_m,
            youngs_modulus_pa: p.youngs_modulus_pa,
            poisson_ratio: p.poisson_ratio,
            density_kg_per_m3: p.density_kg_per_m3,
        }
    }
}

/// `[tendons]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TendonSection {
    /// Distance L0 of the tendons from the backbone.
    pub offset_m: f64,
    /// Angles of tendons 1, 2, 3 about +Z from +X, degrees.
    pub angles_deg: [f64; 3],
}

impl Default for TendonSection {
    fn default() -> Self {
        let t = Tendons::paper();
        TendonSection {
            offset_m: t.offset_m,
            angles_deg: t.angles_rad.map(f64::to_degrees),
        }
    }
}

/// `[friction]`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FrictionSection {
    /// Capstan friction coefficient μ (0 = none).
    pub mu: f64,
}

/// `[tip]`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TipSection {
    /// Mass at the tip that belongs to the robot, added to every load.
    pub mass_offset_kg: f64,
}

/// `[spring]`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SpringSection {
    /// Stiffness of the SMA spring at constant heating (tension change per metre of tendon
    /// path change), when known.
    pub stiffness_n_per_m: Option<f64>,
}

/// The whole file.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RobotFile {
    /// The backbone.
    pub rod: RodSection,
    /// The tendon routing.
    pub tendons: TendonSection,
    /// Tendon–disk friction.
    pub friction: FrictionSection,
    /// Tip mass offset.
    pub tip: TipSection,
    /// The SMA springs.
    pub spring: SpringSection,
}

impl RobotFile {
    /// Parses and checks a file's text.
    pub fn parse(text: &str) -> Result<Self, RobotFileError> {
        let file: RobotFile = toml::from_str(text).map_err(|e: toml::de::Error| {
            // One line, as every error the CLI prints: the line number and the reason.
            let line = e
                .span()
                .and_then(|s| text.get(..s.start))
                .map_or(1, |t| t.matches('\n').count() + 1);
            let why = e.message().trim().replace('\n', " ");
            RobotFileError::Parse(format!("line {line}: {why}"))
        })?;
        file.robot()?;
        file.check_plausible()?;
        Ok(file)
    }

    /// Checks that the file describes a robot the model can use, beyond each value's range:
    /// the three tendons surround the backbone (every gap between neighbouring angles below
    /// 180°, else a whole half-plane of bends is out of reach), the tip mass is at most
    /// [`MAX_LOAD_KG`], and the model solves the
    /// straight pose and a bent one ([`PLAUSIBILITY_POSES_N`], hanging, no load) to a finite
    /// shape no longer than the rod. A model that fails is refused naming the key whose
    /// paper value makes it solve (or every key that differs from the paper's, if no single
    /// one does).
    pub fn check_plausible(&self) -> Result<(), RobotFileError> {
        let mut deg = self.tendons.angles_deg.map(|a| a.rem_euclid(360.0));
        deg.sort_by(f64::total_cmp);
        let gaps = [deg[1] - deg[0], deg[2] - deg[1], deg[0] + 360.0 - deg[2]];
        if let Some(gap) = gaps.into_iter().find(|g| *g >= 180.0) {
            return Err(RobotFileError::Invalid(format!(
                "tendons.angles_deg = {:?}: the tendons leave a gap of {gap:.1}° (must be below \
                 180°, so they surround the backbone and can bend it every way)",
                self.tendons.angles_deg
            )));
        }
        let tip_kg = self.tip.mass_offset_kg;
        if tip_kg > MAX_LOAD_KG {
            return Err(RobotFileError::Invalid(format!(
                "tip.mass_offset_kg = {tip_kg} is out of range: the robot's own tip mass must \
                 be at most the {MAX_LOAD_KG} kg the model carries"
            )));
        }
        let Err(why) = self.solves() else {
            return Ok(());
        };
        let paper = RobotFile::default();
        let keys: [(&str, f64, RobotFile); 7] = [
            ("rod.length_m", self.rod.length_m, {
                let mut f = *self;
                f.rod.length_m = paper.rod.length_m;
                f
            }),
            ("rod.radius_m", self.rod.radius_m, {
                let mut f = *self;
                f.rod.radius_m = paper.rod.radius_m;
                f
            }),
            ("rod.youngs_modulus_pa", self.rod.youngs_modulus_pa, {
                let mut f = *self;
                f.rod.youngs_modulus_pa = paper.rod.youngs_modulus_pa;
                f
            }),
            ("rod.density_kg_per_m3", self.rod.density_kg_per_m3, {
                let mut f = *self;
                f.rod.density_kg_per_m3 = paper.rod.density_kg_per_m3;
                f
            }),
            ("tendons.offset_m", self.tendons.offset_m, {
                let mut f = *self;
                f.tendons.offset_m = paper.tendons.offset_m;
                f
            }),
            ("friction.mu", self.friction.mu, {
                let mut f = *self;
                f.friction.mu = paper.friction.mu;
                f
            }),
            ("tip.mass_offset_kg", self.tip.mass_offset_kg, {
                let mut f = *self;
                f.tip.mass_offset_kg = paper.tip.mass_offset_kg;
                f
            }),
        ];
        let changed: Vec<&(&str, f64, RobotFile)> =
            keys.iter().filter(|(_, _, f)| f != self).collect();
        let culprit = changed.iter().find(|(_, _, f)| f.solves().is_ok());
        let named = match culprit {
            Some((key, value, _)) => format!("{key} = {value}"),
            None => changed
                .iter()
                .map(|(key, value, _)| format!("{key} = {value}"))
                .collect::<Vec<_>>()
                .join(", "),
        };
        Err(RobotFileError::Invalid(format!(
            "{named}: the model cannot solve this robot ({why}); check the value and its unit"
        )))
    }

    /// Solves the plausibility poses; the first failure in words.
    fn solves(&self) -> Result<(), String> {
        let robot = self.robot().map_err(|e| e.to_string())?;
        for tensions_n in PLAUSIBILITY_POSES_N {
            let input = FkInput {
                gravity: Gravity::HANGING,
                ..FkInput::new(tensions_n)
            };
            let fk = robot
                .forward(&input, &mut Guess::default())
                .map_err(|e| format!("tensions {tensions_n:?} N: {e}"))?;
            let finite = fk.backbone_m.iter().flatten().all(|v| v.is_finite())
                && fk.tendon_lengths_m.iter().all(|v| v.is_finite())
                && fk.bend_angle_rad.is_finite();
            let reach_m = fk.tip_position_m.iter().map(|v| v * v).sum::<f64>().sqrt();
            let within = reach_m.is_finite() && reach_m <= robot.rod.length_m * (1.0 + 1e-6);
            if !finite || !within {
                return Err(format!(
                    "tensions {tensions_n:?} N give a tip {reach_m} m from the base of a {} m rod",
                    robot.rod.length_m
                ));
            }
        }
        Ok(())
    }

    /// The file of a robot (and its spring stiffness, if known).
    pub fn from_robot(robot: &Robot, spring_stiffness_n_per_m: Option<f64>) -> Self {
        RobotFile {
            rod: RodSection {
                length_m: robot.rod.length_m,
                radius_m: robot.rod.radius_m,
                youngs_modulus_pa: robot.rod.youngs_modulus_pa,
                poisson_ratio: robot.rod.poisson_ratio,
                density_kg_per_m3: robot.rod.density_kg_per_m3,
            },
            tendons: TendonSection {
                offset_m: robot.tendons.offset_m,
                angles_deg: robot
                    .tendons
                    .angles_rad
                    .map(|a| (a.to_degrees() * 1e9).round() / 1e9),
            },
            friction: FrictionSection {
                mu: robot.friction.mu(),
            },
            tip: TipSection {
                mass_offset_kg: robot.tip_mass_offset_kg,
            },
            spring: SpringSection {
                stiffness_n_per_m: spring_stiffness_n_per_m,
            },
        }
    }

    /// The file as TOML text.
    pub fn to_toml(&self) -> String {
        // Serialising plain numbers cannot fail; fall back to an empty file defensively.
        toml::to_string(self).unwrap_or_default()
    }

    /// The model robot (paper defaults for what the file does not say), checked.
    pub fn robot(&self) -> Result<Robot, RobotFileError> {
        let mut robot = Robot::paper();
        robot.rod = RodParams {
            length_m: self.rod.length_m,
            radius_m: self.rod.radius_m,
            youngs_modulus_pa: self.rod.youngs_modulus_pa,
            poisson_ratio: self.rod.poisson_ratio,
            density_kg_per_m3: self.rod.density_kg_per_m3,
        };
        robot.tendons = Tendons {
            offset_m: self.tendons.offset_m,
            angles_rad: self.tendons.angles_deg.map(f64::to_radians),
        };
        robot.friction = if self.friction.mu > 0.0 {
            Friction::Capstan {
                mu: self.friction.mu,
            }
        } else if self.friction.mu == 0.0 {
            Friction::None
        } else {
            return Err(RobotFileError::Invalid(format!(
                "friction.mu = {} is out of range: must be finite and >= 0",
                self.friction.mu
            )));
        };
        robot.tip_mass_offset_kg = self.tip.mass_offset_kg;
        robot
            .validate()
            .map_err(|e| RobotFileError::Invalid(e.to_string()))?;
        if let Some(k) = self.spring.stiffness_n_per_m {
            if !(k.is_finite() && k > 0.0) {
                return Err(RobotFileError::Invalid(format!(
                    "spring.stiffness_n_per_m = {k} is out of range: must be finite and > 0"
                )));
            }
        }
        Ok(robot)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_written_file_reads_back_the_same_robot() {
        let mut robot = Robot::paper();
        robot.rod.youngs_modulus_pa = 7.1e10;
        robot.friction = Friction::Capstan { mu: 0.08 };
        robot.tip_mass_offset_kg = 0.003;
        let text = RobotFile::from_robot(&robot, Some(95.0)).to_toml();
        let back = RobotFile::parse(&text).unwrap();
        let r = back.robot().unwrap();
        assert_eq!(r.rod, robot.rod);
        assert_eq!(r.friction, robot.friction);
        assert_eq!(r.tip_mass_offset_kg, 0.003);
        assert!((r.tendons.angles_rad[1] - robot.tendons.angles_rad[1]).abs() < 1e-12);
        assert_eq!(back.spring.stiffness_n_per_m, Some(95.0));
    }

    #[test]
    fn a_partial_file_defaults_to_the_paper_and_typos_are_refused() {
        let f = RobotFile::parse("[friction]\nmu = 0.05\n").unwrap();
        let r = f.robot().unwrap();
        assert_eq!(r.rod, RodParams::paper());
        assert_eq!(r.friction, Friction::Capstan { mu: 0.05 });
        let e = RobotFile::parse("[friction]\nmuu = 0.05\n").unwrap_err();
        assert!(e.to_string().contains("muu"), "{e}");
        let e = RobotFile::parse("[rod]\nyoungs_modulus_pa = -1.0\n").unwrap_err();
        assert!(e.to_string().contains("youngs_modulus_pa"), "{e}");
    }
}
