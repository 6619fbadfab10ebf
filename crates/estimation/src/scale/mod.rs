//! Weighing by differences against a scale calibration with known masses.
//!
//! A model-based estimator would need the rod model's absolute answer to a load; when the
//! model's kinematics differ from the robot's by millimetres (a continuous rod against a
//! robot of discrete disks, a spring law that is not linear) its predicted response is off by
//! 10–20 % and no load explains the readings. This estimator uses no rod model. It weighs the
//! way a kitchen scale does:
//!
//! - **Response of a grasp**: at one pose and constant heating, the change of the readings
//!   from just before the grasp to after it, r = (ΔF₁, ΔF₂, ΔF₃, Δp_x, Δp_y, Δp_z) (tensions,
//!   and the tracked tip when there is a tracker). Every grasp starts from an empty tip after
//!   the same settling, so the robot's own offsets (the model error, the springs' rest state)
//!   cancel to first order.
//! - **Scale calibration** (once, on the robot): the response of known masses, each weighed
//!   at least twice (ascending and descending, so each mass is reached once after a lighter
//!   and once after a heavier one). The mean response per mass, with r(0) = 0, is
//!   interpolated in the mass by a monotone piecewise-cubic Hermite curve (PCHIP, per row);
//!   the scatter of the repeats about their mean is the repeatability covariance C of one
//!   grasp (history, drafts, the springs' and the friction's state, sensor noise).
//! - **Weighing**: the mass w whose calibrated response is nearest the measured one, in the
//!   rows of the chosen evidence (tensions or tracker), weighted by 1/C_jj; its 1σ is the
//!   sandwich (aᵀ C' a)^½ of that weighted fit with the full covariance C' = C·(1 + 1/n) (the
//!   new grasp's scatter plus the scatter of an n-fold calibration mean), so correlated rows
//!   count once, widened by Student's t over the normal quantile for the covariance's few
//!   degrees of freedom (×1.21 for 7). The misfit is the Mahalanobis distance of the residual
//!   over C' per degree of freedom: about 1 when the load acts like the calibration masses,
//!   large when it does not (hung off the tip, the robot pushed, a tendon slack).
//! - **Tracker and tensions together**: at heavy loads the hot spring transforms a little
//!   during each grasp, by an amount the drafts decide (at 100 g on the default plant: a
//!   random 0–0.7 % of martensite, ±0.3 mm of tip motion, ±1.3 g read from the tip alone).
//!   That extra transformation moves the tip further, as more load would, but drops tension 1,
//!   as less load would (at a fixed load the tip-only error and ΔF₁ correlate at −0.96…−0.99).
//!   With a tracker the weighing therefore has a second estimator beside the tip alone: all
//!   six rows fitted at once, weighted by the inverse of C' whose correlations are shrunk
//!   towards zero by the intensity the calibration's repeats support
//!   ([`ScaleCalibration::shrinkage`], Schäfer–Strimmer).
//! - **Which tracker estimator** ([`ScaleCalibration::tracker_selection`]): chosen on the
//!   calibration's own grasps, leave one grasp out: each grasp is weighed by both estimators
//!   against the calibration made from the other grasps, and the one with the smaller rms
//!   error is used (no constant set for a robot: whether the tensions' scatter cancels the
//!   tip's on this robot is read off its own repeats, the way the real robot would). Its 1σ is multiplied by the rms
//!   of the held-out errors over their own 1σ when that exceeds 1. The joint estimate is
//!   reported only when it is also the more certain and agrees with the tip's alone within
//!   twice the standard deviation of their difference (a Hausman-type test: tensions that
//!   something else moved after the calibration, which its grasps cannot show, do not pull
//!   the camera's reading), else the tip's.

mod gls;
mod stats;

pub use gls::ScaleWeighConfig;
use stats::pchip_slopes;
pub use stats::t_over_normal;

use crate::weigh::{Observation, Snapshot, WeighError, WeighEstimate};

/// Rows of a response: three tension changes (N), then three tip motions (m).
pub const ROWS: usize = 6;

/// Which rows weigh.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Evidence {
    /// The tension changes only (all an Arduino robot reports).
    Tensions,
    /// The tracked tip's motion (a camera), refined by the tensions when they agree with it.
    Tracker,
}

impl Evidence {
    fn rows(self) -> core::ops::Range<usize> {
        match self {
            Evidence::Tensions => 0..3,
            Evidence::Tracker => 3..6,
        }
    }

    /// What the estimate reports as its evidence.
    pub fn observation(self) -> Observation {
        match self {
            Evidence::Tensions => Observation::Tensions,
            Evidence::Tracker => Observation::Tracker,
        }
    }
}

/// The change of the readings over one grasp.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Response {
    /// ΔF (3, N) then Δp (3, m); the tip rows are NaN without a tracker.
    pub rows: [f64; ROWS],
}

impl Response {
    /// From the recordings before and after the grasp.
    pub fn between(before: &Snapshot, after: &Snapshot) -> Response {
        let mut rows = [f64::NAN; ROWS];
        for i in 0..3 {
            rows[i] = after.tensions_n[i] - before.tensions_n[i];
        }
        if let (Some(a), Some(b)) = (after.tracked_tip_m, before.tracked_tip_m) {
            for i in 0..3 {
                rows[3 + i] = a[i] - b[i];
            }
        }
        Response { rows }
    }

    /// True when the tip rows are there.
    pub fn has_tip(&self) -> bool {
        self.rows[3..].iter().all(|v| v.is_finite())
    }
}

/// One calibration grasp: a known mass and its response.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScalePoint {
    /// The known mass, kg.
    pub mass_kg: f64,
    /// Its response.
    pub response: Response,
}

/// Why a scale calibration cannot be made.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ScaleError {
    /// A mass is not a finite positive number.
    #[error("calibration mass {value_kg} kg is out of range: must be finite and > 0")]
    BadMass {
        /// The mass.
        value_kg: f64,
    },
    /// A response row is not finite.
    #[error("the response of the {mass_g} g calibration grasp is not finite")]
    NonFinite {
        /// Its mass, g.
        mass_g: f64,
    },
    /// Some mass was weighed once only: its scatter is unknown.
    #[error(
        "calibration mass {mass_g} g was weighed {count} time(s): every mass needs two or more"
    )]
    TooFewRepeats {
        /// The mass, g.
        mass_g: f64,
        /// How often.
        count: usize,
    },
    /// Fewer than two distinct masses.
    #[error("a scale calibration needs at least two distinct masses, got {0}")]
    TooFewMasses(usize),
}

/// What the calibration learnt about one mass.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScaleKnot {
    /// The mass, kg.
    pub mass_kg: f64,
    /// Mean response of its repeats.
    pub mean: [f64; ROWS],
    /// Repeats.
    pub count: usize,
    /// Largest difference between repeats, expressed in grams through the curve's local
    /// slope, for the tension rows and the tip rows (NaN without a tracker).
    pub spread_g: [f64; 2],
}

/// A scale calibration: the interpolated response curve and the repeatability.
#[derive(Debug, Clone, PartialEq)]
pub struct ScaleCalibration {
    /// Knots, the implicit zero first (mass 0, response 0, no repeats).
    knots: Vec<ScaleKnot>,
    /// PCHIP slopes per knot and row, per kg.
    slopes: Vec<[f64; ROWS]>,
    /// Repeatability covariance of one grasp's response.
    covariance: [[f64; ROWS]; ROWS],
    /// Smallest repeat count of a knot.
    min_repeats: usize,
    /// Degrees of freedom of the covariance (repeats beyond the first, summed over masses).
    dof: usize,
    /// True when every calibration grasp had a tracked tip.
    has_tip: bool,
    /// Helmert contrasts of each mass's repeats: `dof` independent draws of the scatter.
    contrasts: Vec<[f64; ROWS]>,
    /// The grasps it was made from, for the leave-one-grasp-out selection of the tracker's
    /// estimator.
    points: Vec<ScalePoint>,
}

/// The tracker's two estimators.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TrackerFit {
    /// The tip's motion alone, rows weighted by 1/C'_jj.
    TipAlone,
    /// The tip's motion and the tensions together, weighted by the shrunk inverse of C'.
    Joint,
}

impl TrackerFit {
    /// Its name in the output.
    pub fn name(self) -> &'static str {
        match self {
            TrackerFit::TipAlone => "tip_alone",
            TrackerFit::Joint => "joint",
        }
    }
}

/// Which tracker estimator the calibration's own grasps favour: each grasp weighed by both
/// against the calibration made from all the other grasps (leave one grasp out).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackerSelection {
    /// The estimator with the smaller held-out rms error.
    pub picked: TrackerFit,
    /// Held-out rms error of the tip alone, kg.
    pub tip_rms_kg: f64,
    /// Held-out rms error of the joint fit, kg.
    pub joint_rms_kg: f64,
    /// rms of the tip alone's held-out errors over its own 1σ: its uncertainty is multiplied
    /// by this when it exceeds 1.
    pub tip_z_rms: f64,
    /// The same for the joint fit.
    pub joint_z_rms: f64,
    /// Grasps weighed by both (those both could weigh).
    pub grasps: usize,
    /// Student's t of the joint fit's gain, the tip alone's squared held-out errors minus the
    /// joint's averaged per mass, over the masses (positive: the joint fit is the better): how
    /// sure the pick is, for the log (above about 2 for 7 masses: the one-sided 95 % level).
    pub paired_t: f64,
}

/// One weighted fit of a response to the calibrated curve.
impl ScaleCalibration {
    /// Builds the calibration from its grasps (each mass at least twice).
    pub fn fit(points: &[ScalePoint]) -> Result<Self, ScaleError> {
        Self::fit_with(points, 2)
    }

    /// [`ScaleCalibration::fit`] with masses weighed `min_count` times or more (1: a grasp
    /// left out of a pair leaves its mass's mean and no scatter).
    fn fit_with(points: &[ScalePoint], min_count: usize) -> Result<Self, ScaleError> {
        for p in points {
            if !(p.mass_kg.is_finite() && p.mass_kg > 0.0) {
                return Err(ScaleError::BadMass {
                    value_kg: p.mass_kg,
                });
            }
            if p.response.rows[..3].iter().any(|v| !v.is_finite()) {
                return Err(ScaleError::NonFinite {
                    mass_g: p.mass_kg * 1e3,
                });
            }
        }
        let has_tip = !points.is_empty() && points.iter().all(|p| p.response.has_tip());
        let mut masses: Vec<f64> = points.iter().map(|p| p.mass_kg).collect();
        masses.sort_by(f64::total_cmp);
        masses.dedup();
        if masses.len() < 2 {
            return Err(ScaleError::TooFewMasses(masses.len()));
        }
        let used = if has_tip { ROWS } else { 3 };
        let mut knots = vec![ScaleKnot {
            mass_kg: 0.0,
            mean: [0.0; ROWS],
            count: 0,
            spread_g: [0.0; 2],
        }];
        let mut covariance = [[0.0; ROWS]; ROWS];
        let mut dof = 0usize;
        let mut contrasts: Vec<[f64; ROWS]> = Vec::new();
        let mut min_repeats = usize::MAX;
        for &m in &masses {
            let group: Vec<&ScalePoint> = points.iter().filter(|p| p.mass_kg == m).collect();
            if group.len() < min_count {
                return Err(ScaleError::TooFewRepeats {
                    mass_g: m * 1e3,
                    count: group.len(),
                });
            }
            min_repeats = min_repeats.min(group.len());
            let mut mean = [0.0; ROWS];
            for p in &group {
                for (j, v) in mean.iter_mut().enumerate().take(used) {
                    *v += p.response.rows[j] / group.len() as f64;
                }
            }
            if !has_tip {
                for v in &mut mean[3..] {
                    *v = f64::NAN;
                }
            }
            for p in &group {
                for a in 0..used {
                    for b in 0..used {
                        covariance[a][b] +=
                            (p.response.rows[a] - mean[a]) * (p.response.rows[b] - mean[b]);
                    }
                }
            }
            dof += group.len() - 1;
            for jj in 1..group.len() {
                let norm = ((jj * (jj + 1)) as f64).sqrt();
                contrasts.push(core::array::from_fn(|a| {
                    if a >= used {
                        return f64::NAN;
                    }
                    let sum: f64 = group[..jj].iter().map(|p| p.response.rows[a]).sum();
                    (sum - jj as f64 * group[jj].response.rows[a]) / norm
                }));
            }
            knots.push(ScaleKnot {
                mass_kg: m,
                mean,
                count: group.len(),
                spread_g: [f64::NAN; 2],
            });
        }
        for row in covariance.iter_mut() {
            for v in row.iter_mut() {
                *v /= dof.max(1) as f64;
            }
        }
        if !has_tip {
            for (a, row) in covariance.iter_mut().enumerate() {
                for (b, v) in row.iter_mut().enumerate() {
                    if a >= 3 || b >= 3 {
                        *v = f64::NAN;
                    }
                }
            }
        }
        let x: Vec<f64> = knots.iter().map(|k| k.mass_kg).collect();
        let mut slopes = vec![[f64::NAN; ROWS]; knots.len()];
        for j in 0..used {
            let y: Vec<f64> = knots.iter().map(|k| k.mean[j]).collect();
            for (i, s) in pchip_slopes(&x, &y).into_iter().enumerate() {
                slopes[i][j] = s;
            }
        }
        let mut cal = ScaleCalibration {
            knots,
            slopes,
            covariance,
            min_repeats,
            dof,
            has_tip,
            contrasts,
            points: points.to_vec(),
        };
        // The spread of each mass's repeats in grams, for the log.
        for k in 1..cal.knots.len() {
            let m = cal.knots[k].mass_kg;
            let group: Vec<&ScalePoint> = points.iter().filter(|p| p.mass_kg == m).collect();
            let slope = cal.slope(m);
            let mut spread = [f64::NAN; 2];
            for (e, evidence) in [Evidence::Tensions, Evidence::Tracker].iter().enumerate() {
                if *evidence == Evidence::Tracker && !has_tip {
                    continue;
                }
                let rows = evidence.rows();
                let norm2: f64 = rows.clone().map(|j| slope[j] * slope[j]).sum();
                let mut worst: f64 = 0.0;
                for a in &group {
                    for b in &group {
                        // The difference projected on the curve's direction, in kg.
                        let d: f64 = rows
                            .clone()
                            .map(|j| (a.response.rows[j] - b.response.rows[j]) * slope[j])
                            .sum::<f64>()
                            / norm2.max(f64::MIN_POSITIVE);
                        worst = worst.max(d.abs());
                    }
                }
                spread[e] = worst * 1e3;
            }
            cal.knots[k].spread_g = spread;
        }
        Ok(cal)
    }

    /// Shrinkage intensity of the scatter's correlations over `rows` towards zero, estimated
    /// from the calibration's own repeats (Schäfer and Strimmer 2005, target "diagonal,
    /// unequal variances"): the summed sampling variance of the correlations over their summed
    /// squares, within 0..=1. A correlation that few repeats cannot pin down is trusted less.
    pub fn shrinkage(&self, rows: &[usize]) -> f64 {
        let n = self.contrasts.len();
        if n < 2 {
            return 1.0;
        }
        let nf = n as f64;
        let sd: Vec<f64> = rows
            .iter()
            .map(|&a| (self.contrasts.iter().map(|c| c[a] * c[a]).sum::<f64>() / nf).sqrt())
            .collect();
        let (mut num, mut den) = (0.0, 0.0);
        for (i, &a) in rows.iter().enumerate() {
            for (j, &b) in rows.iter().enumerate() {
                if i == j || !(sd[i] > 0.0 && sd[j] > 0.0) {
                    continue;
                }
                let w: Vec<f64> = self
                    .contrasts
                    .iter()
                    .map(|c| c[a] * c[b] / (sd[i] * sd[j]))
                    .collect();
                let mean = w.iter().sum::<f64>() / nf;
                num += w.iter().map(|x| (x - mean).powi(2)).sum::<f64>() * nf / (nf - 1.0).powi(3);
                den += (mean * nf / (nf - 1.0)).powi(2);
            }
        }
        if den > 0.0 && num.is_finite() {
            (num / den).clamp(0.0, 1.0)
        } else {
            1.0
        }
    }

    /// The calibrated masses with their mean responses and spreads (the zero knot left out).
    pub fn knots(&self) -> &[ScaleKnot] {
        &self.knots[1..]
    }

    /// Heaviest calibrated mass, kg.
    pub fn max_mass_kg(&self) -> f64 {
        self.knots.last().map_or(0.0, |k| k.mass_kg)
    }

    /// True when the calibration has tip rows.
    pub fn has_tip(&self) -> bool {
        self.has_tip
    }

    /// Repeatability (1σ of one grasp) of each row: N for tensions, m for the tip.
    pub fn repeatability(&self) -> [f64; ROWS] {
        core::array::from_fn(|j| self.covariance[j][j].sqrt())
    }

    /// The calibrated response at mass `w_kg` (linear beyond the knots).
    pub fn response_at(&self, w_kg: f64) -> [f64; ROWS] {
        let k = &self.knots;
        let n = k.len();
        let mut out = [0.0; ROWS];
        for (j, o) in out.iter_mut().enumerate() {
            *o = if w_kg <= k[0].mass_kg {
                k[0].mean[j] + self.slopes[0][j] * (w_kg - k[0].mass_kg)
            } else if w_kg >= k[n - 1].mass_kg {
                k[n - 1].mean[j] + self.slopes[n - 1][j] * (w_kg - k[n - 1].mass_kg)
            } else {
                let i = k
                    .windows(2)
                    .position(|p| w_kg >= p[0].mass_kg && w_kg <= p[1].mass_kg)
                    .unwrap_or(0);
                let h = k[i + 1].mass_kg - k[i].mass_kg;
                let s = (w_kg - k[i].mass_kg) / h;
                let h00 = 2.0 * s.powi(3) - 3.0 * s * s + 1.0;
                let h10 = s.powi(3) - 2.0 * s * s + s;
                let h01 = -2.0 * s.powi(3) + 3.0 * s * s;
                let h11 = s.powi(3) - s * s;
                h00 * k[i].mean[j]
                    + h10 * h * self.slopes[i][j]
                    + h01 * k[i + 1].mean[j]
                    + h11 * h * self.slopes[i + 1][j]
            };
        }
        out
    }

    /// d response / d mass at `w_kg`, per kg (central difference of the curve).
    pub fn slope(&self, w_kg: f64) -> [f64; ROWS] {
        let h = 1e-4;
        let (a, b) = (self.response_at(w_kg + h), self.response_at(w_kg - h));
        core::array::from_fn(|j| (a[j] - b[j]) / (2.0 * h))
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;

    /// A smooth, saturating response like the robot's (tension N, tip m), plus `noise`.
    fn response(w: f64, noise: [f64; ROWS]) -> Response {
        let s = 1.0 - (-w / 0.06).exp();
        let rows = [
            0.6 * s,
            -0.15 * s,
            -0.15 * s,
            -0.055 * s,
            0.0,
            0.05 * s - 0.1 * w * w,
        ];
        Response {
            rows: core::array::from_fn(|j| rows[j] + noise[j]),
        }
    }

    /// Deterministic noise of about `sd` (N rows) and `sd_tip` (m rows).
    fn noise(k: u64, sd: f64, sd_tip: f64) -> [f64; ROWS] {
        core::array::from_fn(|j| {
            let x = (k * 7919 + j as u64 * 104_729) % 1000;
            let u = x as f64 / 1000.0 - 0.5;
            u * 3.46 * if j < 3 { sd } else { sd_tip }
        })
    }

    fn calibration() -> ScaleCalibration {
        let masses = [0.005, 0.010, 0.020, 0.035, 0.050, 0.070, 0.100];
        let mut points = Vec::new();
        for pass in 0..2u64 {
            for (i, &m) in masses.iter().enumerate() {
                points.push(ScalePoint {
                    mass_kg: m,
                    response: response(m, noise(pass * 10 + i as u64, 0.005, 0.2e-3)),
                });
            }
        }
        ScaleCalibration::fit(&points).unwrap()
    }

    #[test]
    fn a_mass_between_the_knots_is_weighed_within_its_uncertainty() {
        let cal = calibration();
        assert_eq!(cal.knots().len(), 7);
        assert!(cal.has_tip());
        let config = ScaleWeighConfig::default();
        for (k, w) in [0.0, 0.007, 0.033, 0.061, 0.095].into_iter().enumerate() {
            let r = response(w, noise(100 + k as u64, 0.005, 0.2e-3));
            for evidence in [Evidence::Tensions, Evidence::Tracker] {
                let e = cal.weigh(&r, evidence, &config).unwrap();
                let err = e.estimated_load_kg - w;
                assert!(e.uncertainty_kg > 0.0);
                // 4σ: a deterministic test of a statistical claim, with room.
                assert!(
                    err.abs() < 4.0 * e.uncertainty_kg + 1e-4,
                    "{w} {evidence:?}: {err} ± {}",
                    e.uncertainty_kg
                );
                assert!(e.misfit < config.max_misfit, "{}", e.misfit);
            }
        }
    }

    /// A nuisance like the hot spring's draft-driven transformation: the tip moves further
    /// (as under more load) while tension 1 falls (as under less), growing with the load.
    fn nuisance(w: f64, eta: f64) -> [f64; ROWS] {
        let s = eta * (w / 0.1).powi(2);
        [
            -0.02 * s,
            0.001 * s,
            0.001 * s,
            -0.3e-3 * s,
            0.0,
            0.5e-3 * s,
        ]
    }

    #[test]
    fn the_tip_and_the_tensions_together_cancel_a_nuisance_that_moves_them_apart() {
        let masses = [0.005, 0.010, 0.020, 0.035, 0.050, 0.070, 0.100];
        let eta = [
            0.9, -1.1, 0.4, -0.6, 1.3, -0.2, 0.7, -1.0, 0.1, 1.2, -0.8, 0.5, -1.3, 0.3,
        ];
        let mut points = Vec::new();
        for pass in 0..2usize {
            for (i, &m) in masses.iter().enumerate() {
                let k = pass * masses.len() + i;
                let n = noise(k as u64, 0.5e-3, 0.02e-3);
                let d = nuisance(m, eta[k]);
                points.push(ScalePoint {
                    mass_kg: m,
                    response: response(m, core::array::from_fn(|j| n[j] + d[j])),
                });
            }
        }
        let cal = ScaleCalibration::fit(&points).unwrap();
        let config = ScaleWeighConfig::default();
        // Left out one at a time, the calibration's own grasps are weighed better together
        // (held-out rms 0.20 g against 0.30 g measured).
        let selection = cal.tracker_selection(&config).unwrap();
        assert_eq!(selection.picked, TrackerFit::Joint, "{selection:?}");
        assert!(
            selection.joint_rms_kg < 0.8 * selection.tip_rms_kg,
            "{selection:?}"
        );
        assert_eq!(selection.grasps, 14);
        let w = 0.095;
        let r = response(w, nuisance(w, 1.0));
        // What a typical nuisance alone shifts the tip's reading by: about 1.4 g.
        let slope = cal.slope(w);
        let shift_g = (nuisance(w, 1.0)[3] / slope[3]).abs() * 1e3;
        assert!(shift_g > 1.0, "{shift_g}");
        let e = cal.weigh(&r, Evidence::Tracker, &config).unwrap();
        let err_g = (e.estimated_load_kg - w) * 1e3;
        let lambda = cal.shrinkage(&[0, 1, 2, 3, 4, 5]);
        assert!(
            err_g.abs() < 0.4 * shift_g,
            "{err_g} g against {shift_g} g (shrinkage {lambda})"
        );
        assert!(
            err_g.abs() < 3.0 * e.uncertainty_kg * 1e3,
            "{err_g} ± {}",
            e.uncertainty_kg * 1e3
        );
        // The repeats agree on strong correlations here: they are shrunk less than the chance
        // correlations of independent scatter.
        let independent = calibration().shrinkage(&[0, 1, 2, 3, 4, 5]);
        assert!(lambda < independent, "{lambda} against {independent}");
    }

    /// Uniform in −½…½ from a counter (a 64-bit mix), for draws of many calibrations.
    fn unit(k: u64) -> f64 {
        let mut x = k
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        x ^= x >> 33;
        x = x.wrapping_mul(0xff51_afd7_ed55_8ccd);
        x ^= x >> 33;
        (x % 1_000_000) as f64 / 1e6 - 0.5
    }

    #[test]
    fn the_selection_keeps_the_tip_alone_when_the_tensions_carry_a_nuisance_unrelated_to_it() {
        // Each grasp's tensions move along their own load direction by a random amount
        // (0.05 N rms, some 25 g) that has nothing to do with the load or with the tip's
        // scatter: the tensions add no information, and fitting them with correlations
        // estimated from 13 contrasts only adds the chance ones. Over 40 such calibrations
        // the held-out errors pick the tip alone in most (29 of 40 measured; a selection
        // that always took the joint fit picks it in none, a coin in about 20).
        let masses = [0.005, 0.010, 0.020, 0.035, 0.050, 0.070, 0.100];
        let config = ScaleWeighConfig::default();
        let mut tip_alone = 0;
        for draw in 0..40u64 {
            let mut points = Vec::new();
            for pass in 0..2u64 {
                for (i, &m) in masses.iter().enumerate() {
                    let k = draw * 1000 + pass * 100 + i as u64 * 10;
                    let e = unit(k + 7) * 3.46 * 0.05;
                    let n: [f64; ROWS] = [
                        e + unit(k + 8) * 1e-3,
                        -0.25 * e + unit(k + 9) * 1e-3,
                        -0.25 * e + unit(k + 4) * 1e-3,
                        unit(k) * 3.46 * 0.02e-3,
                        unit(k + 1) * 3.46 * 0.02e-3,
                        unit(k + 2) * 3.46 * 0.02e-3,
                    ];
                    points.push(ScalePoint {
                        mass_kg: m,
                        response: response(m, n),
                    });
                }
            }
            let cal = ScaleCalibration::fit(&points).unwrap();
            let selection = cal.tracker_selection(&config).unwrap();
            if selection.picked == TrackerFit::TipAlone {
                tip_alone += 1;
            }
        }
        assert!(tip_alone >= 25, "tip alone picked in {tip_alone} of 40");
    }

    #[test]
    fn a_response_off_the_curve_is_unexplained_and_a_heavy_one_over_range() {
        let cal = calibration();
        let config = ScaleWeighConfig::default();
        // The tip moves sideways: no mass on the tip does that.
        let mut r = response(0.05, [0.0; ROWS]);
        r.rows[4] = 5e-3;
        let e = cal.weigh(&r, Evidence::Tracker, &config).unwrap_err();
        assert!(matches!(e, WeighError::Unexplained { .. }), "{e}");
        assert!(e.to_string().contains("no load explains"), "{e}");
        // All three tensions rise: a tip load slackens tendons 2 and 3.
        let mut r = response(0.05, [0.0; ROWS]);
        r.rows[1] = 0.1;
        r.rows[2] = 0.1;
        let e = cal.weigh(&r, Evidence::Tensions, &config).unwrap_err();
        assert!(matches!(e, WeighError::Unexplained { .. }), "{e}");
        // Far beyond the heaviest calibration mass (the curve extrapolates linearly).
        let far = cal.response_at(0.14);
        let e = cal
            .weigh(&Response { rows: far }, Evidence::Tracker, &config)
            .unwrap_err();
        assert!(matches!(e, WeighError::OverRange { .. }), "{e}");
    }

    #[test]
    fn a_calibration_needs_repeats_and_two_masses_and_the_tracker_needs_tips() {
        let p = |m: f64| ScalePoint {
            mass_kg: m,
            response: response(m, [0.0; ROWS]),
        };
        assert!(matches!(
            ScaleCalibration::fit(&[p(0.01), p(0.01), p(0.02)]),
            Err(ScaleError::TooFewRepeats { count: 1, .. })
        ));
        assert!(matches!(
            ScaleCalibration::fit(&[p(0.01), p(0.01)]),
            Err(ScaleError::TooFewMasses(1))
        ));
        assert!(matches!(
            ScaleCalibration::fit(&[p(-0.01), p(0.01)]),
            Err(ScaleError::BadMass { .. })
        ));
        let no_tip = |m: f64| {
            let mut q = p(m);
            q.response.rows[3..].fill(f64::NAN);
            q
        };
        let cal = ScaleCalibration::fit(&[no_tip(0.01), no_tip(0.01), no_tip(0.05), no_tip(0.05)])
            .unwrap();
        assert!(!cal.has_tip());
        let r = no_tip(0.03).response;
        let e = cal
            .weigh(&r, Evidence::Tracker, &ScaleWeighConfig::default())
            .unwrap_err();
        assert!(matches!(e, WeighError::NoTrackedTip { .. }), "{e}");
        // Identical repeats: the uncertainty is the noise floor's, not zero.
        let e = cal
            .weigh(&r, Evidence::Tensions, &ScaleWeighConfig::default())
            .unwrap();
        assert!(e.uncertainty_kg > 0.0 && (e.estimated_load_kg - 0.03).abs() < 0.002);
    }
}
