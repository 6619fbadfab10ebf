//! The true robot seen by the springs: tendon path lengths (and the tip) for given load-cell
//! tensions and carried load. Kept behind one small trait so the spring–rod coupling does not
//! care which rod model answers.

use crate::config::{RodModel, TrueRobot};
use crate::disks::DiskRod;
use crate::error::PlantError;

/// The rod model the configuration names.
pub fn from_config(robot: &TrueRobot) -> Result<Box<dyn TendonPath>, PlantError> {
    match robot.model {
        RodModel::ConstantCurvature => Ok(Box::new(ConstantCurvature::new(robot))),
        RodModel::Disks => Ok(Box::new(DiskPath::new(robot))),
    }
}

/// The true robot as the disk rod of [`crate::disks`], friction at every hole included.
#[derive(Debug, Clone)]
pub struct DiskPath {
    rod: DiskRod,
}

impl DiskPath {
    /// The disk rod the configuration describes.
    pub fn new(robot: &TrueRobot) -> Self {
        Self {
            rod: DiskRod::new(robot.disk_params()),
        }
    }

    /// The rod itself.
    pub fn rod(&self) -> &DiskRod {
        &self.rod
    }
}

impl TendonPath for DiskPath {
    fn solve(&mut self, base_tensions_n: [f64; 3], load_kg: f64) -> Result<RodSample, String> {
        let s = self
            .rod
            .solve(base_tensions_n, load_kg)
            .map_err(|e| e.to_string())?;
        Ok(RodSample {
            tendon_lengths_m: s.tendon_lengths_m,
            tip_m: s.tip_m,
            bend_angle_rad: s.bend_angle_rad,
        })
    }

    fn commit(&mut self) {
        self.rod.commit();
    }

    fn backbone_m(&self) -> Vec<[f64; 3]> {
        self.rod
            .last_shape()
            .map(|s| s.disks_m.clone())
            .unwrap_or_default()
    }

    fn straight_length_m(&self) -> f64 {
        self.rod.params().length_m
    }
}

/// The rod's answer for one set of tensions.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RodSample {
    /// Path length of each tendon inside the robot, m.
    pub tendon_lengths_m: [f64; 3],
    /// Tip position in the base frame, m.
    pub tip_m: [f64; 3],
    /// Angle between the base and tip tangents, rad (the capstan wrap angle).
    pub bend_angle_rad: f64,
}

/// A rod model that maps tensions to tendon lengths.
pub trait TendonPath: core::fmt::Debug + Send {
    /// Solves the rod for the tensions entering the robot at the base (the spring forces; a
    /// model with friction applies it at the holes) and a carried `load_kg`. A model with
    /// friction keeps the solve's friction state as a trial until [`TendonPath::commit`].
    fn solve(&mut self, base_tensions_n: [f64; 3], load_kg: f64) -> Result<RodSample, String>;

    /// Makes the last solve's friction state the model's state (once per time step).
    fn commit(&mut self) {}

    /// Tendon path length of the straight rod, m.
    fn straight_length_m(&self) -> f64;

    /// The backbone of the last successful solve, base to tip, points equally spaced in arc
    /// length (the disk rod: the disk centres); empty when the model does not say.
    fn backbone_m(&self) -> Vec<[f64; 3]> {
        Vec::new()
    }
}

/// Paper geometry used by the closed-form model (Table 2).
const LENGTH_M: f64 = 0.120;
const RADIUS_M: f64 = 0.0004;
const OFFSET_M: f64 = 0.008;

/// Constant-curvature rod without gravity: a closed-form stand-in for the Cosserat rod, used
/// where speed matters more than fidelity (and to test the coupling on its own).
#[derive(Debug, Clone)]
pub struct ConstantCurvature {
    bending_stiffness_nm2: f64,
}

impl ConstantCurvature {
    /// The paper's rod with the true robot's modulus scale and friction.
    pub fn new(robot: &TrueRobot) -> Self {
        let i = core::f64::consts::PI * RADIUS_M.powi(4) / 4.0;
        Self {
            bending_stiffness_nm2: robot.youngs_modulus_pa * i,
        }
    }
}

impl TendonPath for ConstantCurvature {
    fn solve(
        &mut self,
        effective_tensions_n: [f64; 3],
        _load_kg: f64,
    ) -> Result<RodSample, String> {
        let angles = [
            0.0,
            2.0 * core::f64::consts::FRAC_PI_3,
            4.0 * core::f64::consts::FRAC_PI_3,
        ];
        let mut m = [0.0; 2];
        for i in 0..3 {
            m[0] += -effective_tensions_n[i] * OFFSET_M * angles[i].sin();
            m[1] += effective_tensions_n[i] * OFFSET_M * angles[i].cos();
        }
        let u = [
            m[0] / self.bending_stiffness_nm2,
            m[1] / self.bending_stiffness_nm2,
        ];
        let mut lengths = [0.0; 3];
        for (i, l) in lengths.iter_mut().enumerate() {
            let r = [OFFSET_M * angles[i].cos(), OFFSET_M * angles[i].sin()];
            *l = LENGTH_M * (1.0 + u[0] * r[1] - u[1] * r[0]);
        }
        let kappa = (u[0] * u[0] + u[1] * u[1]).sqrt();
        let tip = if kappa * LENGTH_M < 1e-9 {
            [0.0, 0.0, LENGTH_M]
        } else {
            // Bending toward the direction (u_y, −u_x) in the base XY plane.
            let dir = [u[1] / kappa, -u[0] / kappa];
            let radial = (1.0 - (kappa * LENGTH_M).cos()) / kappa;
            [
                dir[0] * radial,
                dir[1] * radial,
                (kappa * LENGTH_M).sin() / kappa,
            ]
        };
        Ok(RodSample {
            tendon_lengths_m: lengths,
            tip_m: tip,
            bend_angle_rad: kappa * LENGTH_M,
        })
    }

    fn straight_length_m(&self) -> f64 {
        LENGTH_M
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pulling_tendon_one_shortens_it_and_bends_toward_plus_x() {
        let mut rod = ConstantCurvature::new(&TrueRobot::default());
        let s = rod.solve([2.0, 0.0, 0.0], 0.0).unwrap();
        assert!(
            s.tendon_lengths_m[0] < LENGTH_M - 0.005,
            "{:?}",
            s.tendon_lengths_m
        );
        assert!(s.tendon_lengths_m[1] > LENGTH_M);
        assert!(
            s.tip_m[0] > 0.02 && s.tip_m[1].abs() < 1e-9,
            "{:?}",
            s.tip_m
        );
    }
}
