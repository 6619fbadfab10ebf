//! Calibration with an external tracker before a run: the robot visits a ring of poses, and
//! the model's Young's modulus, tip mass and capstan friction are fitted so that the forward
//! kinematics of the measured tensions lands on the tracked tip (the paper's Figures 3C/D and
//! 4A/B, done by the controller itself).
//!
//! Each pose is approached once from below (the tendons pulling in) and once from above
//! (paying out), so friction, which acts the opposite way in the two, is told apart from
//! stiffness, which does not. The fit is Levenberg–Marquardt over warm-started FK with
//! finite-difference Jacobians.

use crate::track::{TensionLoop, TrackError, hardware_error};
use serde::Serialize;
use smarod_cosserat::{FkInput, Friction, Gravity, Guess, Robot, TendonMotion, Tendons, allocate};
use smarod_hal::{Hardware, Measurement};

/// Mean tensions (N) and tracked tip (m) over a pose's averaging window.
type Averages = ([f64; 3], [f64; 3]);

/// How the calibration runs.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct CalibrationConfig {
    /// Directions of the moment around the ring.
    pub directions: usize,
    /// Moment magnitudes, N·m (each direction is visited at each).
    pub moments_nm: [f64; 2],
    /// Tension added to all three tendons, N.
    pub pretension_n: f64,
    /// Overshoot of the approach from above, N.
    pub overshoot_n: f64,
    /// Time to reach a pose and settle, s.
    pub settle_s: f64,
    /// Averaging window at the end of each pose, s.
    pub average_s: f64,
    /// Control rate, Hz.
    pub rate_hz: f64,
}

impl Default for CalibrationConfig {
    fn default() -> Self {
        Self {
            directions: 6,
            moments_nm: [0.004, 0.008],
            pretension_n: 0.5,
            overshoot_n: 0.4,
            settle_s: 14.0,
            average_s: 2.0,
            rate_hz: 50.0,
        }
    }
}

/// One recorded pose.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct CalibrationSample {
    /// Averaged load-cell tensions, N.
    pub tensions_n: [f64; 3],
    /// Averaged tracked tip, m.
    pub tip_m: [f64; 3],
    /// How the tendons reached the pose.
    pub pulling_in: bool,
}

/// The fitted model.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Calibration {
    /// Young's modulus, Pa.
    pub youngs_modulus_pa: f64,
    /// Tip mass that belongs to the robot, kg.
    pub tip_mass_offset_kg: f64,
    /// Capstan friction coefficient.
    pub friction_mu: f64,
    /// RMS tip residual over the samples before the fit, m.
    pub rms_before_m: f64,
    /// RMS tip residual after the fit, m.
    pub rms_after_m: f64,
    /// Plant time the calibration took, s.
    pub duration_s: f64,
    /// The samples.
    pub samples: Vec<CalibrationSample>,
}

/// Drives the poses, records them and fits the model. Returns the calibrated robot.
#[allow(clippy::too_many_arguments)]
pub fn calibrate<H: Hardware, C: TensionLoop>(
    hw: &mut H,
    controllers: &mut [C; 3],
    robot: &Robot,
    load_kg: f64,
    gravity: Gravity,
    config: &CalibrationConfig,
) -> Result<(Robot, Calibration), TrackError> {
    let dt = 1.0 / config.rate_hz;
    let t_start = hw.now_s();
    let mut t = t_start;
    let mut samples = Vec::new();
    let drive = |hw: &mut H,
                 controllers: &mut [C; 3],
                 desired: [f64; 3],
                 duration_s: f64,
                 average_s: f64,
                 t: &mut f64|
     -> Result<Option<Averages>, TrackError> {
        let steps = (duration_s / dt).round() as usize;
        let avg_from = steps.saturating_sub((average_s / dt).round() as usize);
        let mut sum_t = [0.0; 3];
        let mut sum_p = [0.0; 3];
        let mut n = 0usize;
        for k in 0..steps {
            *t += dt;
            hw.wait_until(*t)
                .map_err(|e| hardware_error(e, *t - t_start))?;
            let m: Measurement = hw.read().map_err(|e| hardware_error(e, *t - t_start))?;
            let mut duties = [0.0; 3];
            for i in 0..3 {
                let d = controllers[i]
                    .update(desired[i], m.tensions_n[i], dt)
                    .map_err(|source| TrackError::Controller {
                        spring: i + 1,
                        time_s: *t - t_start,
                        source,
                    })?;
                duties[i] = if d.is_nan() { 0.0 } else { d.clamp(0.0, 1.0) };
            }
            hw.set_duties(duties)
                .map_err(|e| hardware_error(e, *t - t_start))?;
            if k >= avg_from {
                let Some(tip) = m.tracked_tip_m else {
                    return Err(TrackError::NoTracker);
                };
                for a in 0..3 {
                    sum_t[a] += m.tensions_n[a];
                    sum_p[a] += tip[a];
                }
                n += 1;
            }
        }
        if n == 0 {
            return Ok(None);
        }
        Ok(Some((
            sum_t.map(|v| v / n as f64),
            sum_p.map(|v| v / n as f64),
        )))
    };

    let tendons: Tendons = robot.tendons;
    let base = [config.pretension_n; 3];
    for &magnitude in &config.moments_nm {
        for k in 0..config.directions {
            let a = (k as f64 + 0.5) / config.directions as f64 * core::f64::consts::TAU;
            let moment = [magnitude * a.cos(), magnitude * a.sin()];
            let target =
                allocate(&tendons, moment, config.pretension_n).map_err(TrackError::Calibration)?;
            // From above: the pulled tendons overshoot, then pay out to the pose.
            let over = target.map(|v| {
                if v > config.pretension_n + 1e-9 {
                    v + config.overshoot_n
                } else {
                    v
                }
            });
            // From below: relax to the pretension, then pull in to the pose.
            for (start, pulling_in) in [(base, true), (over, false)] {
                drive(hw, controllers, start, config.settle_s * 0.6, 0.0, &mut t)?;
                let held = drive(
                    hw,
                    controllers,
                    target,
                    config.settle_s,
                    config.average_s,
                    &mut t,
                )?;
                if let Some((tensions_n, tip_m)) = held {
                    samples.push(CalibrationSample {
                        tensions_n,
                        tip_m,
                        pulling_in,
                    });
                }
            }
        }
    }
    let duration_s = t - t_start;
    let (fitted, before, after) = fit(robot, &samples, load_kg, gravity);
    Ok((
        fitted,
        Calibration {
            youngs_modulus_pa: fitted.rod.youngs_modulus_pa,
            tip_mass_offset_kg: fitted.tip_mass_offset_kg,
            friction_mu: fitted.friction.mu(),
            rms_before_m: before,
            rms_after_m: after,
            duration_s,
            samples,
        },
    ))
}

fn with_params(robot: &Robot, theta: [f64; 3]) -> Robot {
    let mut r = *robot;
    r.rod.youngs_modulus_pa = robot.rod.youngs_modulus_pa * theta[0].exp();
    r.tip_mass_offset_kg = theta[1].max(0.0);
    let mu = theta[2].max(0.0);
    r.friction = if mu > 0.0 {
        Friction::Capstan { mu }
    } else {
        Friction::None
    };
    r
}

fn residuals(
    robot: &Robot,
    samples: &[CalibrationSample],
    load_kg: f64,
    gravity: Gravity,
) -> Option<Vec<f64>> {
    let mut out = Vec::with_capacity(samples.len() * 3);
    for s in samples {
        let input = FkInput {
            load_kg,
            gravity,
            motion: [if s.pulling_in {
                TendonMotion::PullIn
            } else {
                TendonMotion::PayOut
            }; 3],
            ..FkInput::new(s.tensions_n.map(|v| v.clamp(0.0, robot.max_tension_n)))
        };
        let fk = robot.forward(&input, &mut Guess::default()).ok()?;
        for a in 0..3 {
            out.push(fk.tip_position_m[a] - s.tip_m[a]);
        }
    }
    Some(out)
}

fn rms(r: &[f64]) -> f64 {
    if r.is_empty() {
        return 0.0;
    }
    (r.iter().map(|v| v * v).sum::<f64>() / (r.len() / 3).max(1) as f64).sqrt()
}

/// Levenberg–Marquardt on θ = (ln E/E₀, tip mass, μ). Returns the fitted robot and the RMS
/// residual before and after; keeps the given robot if the data cannot be fitted.
fn fit(
    robot: &Robot,
    samples: &[CalibrationSample],
    load_kg: f64,
    gravity: Gravity,
) -> (Robot, f64, f64) {
    const STEP: [f64; 3] = [1e-4, 1e-5, 1e-4];
    const LOWER: [f64; 3] = [-0.7, 0.0, 0.0];
    const UPPER: [f64; 3] = [0.7, 0.05, 0.5];
    let mut theta = [0.0, robot.tip_mass_offset_kg, robot.friction.mu()];
    let Some(mut r) = residuals(robot, samples, load_kg, gravity) else {
        return (*robot, f64::NAN, f64::NAN);
    };
    let before = rms(&r);
    if samples.len() < 3 {
        return (*robot, before, before);
    }
    let mut cost: f64 = r.iter().map(|v| v * v).sum();
    let mut lambda = 1e-3;
    for _ in 0..40 {
        let mut jac = vec![[0.0; 3]; r.len()];
        for k in 0..3 {
            let mut th = theta;
            th[k] += STEP[k];
            let Some(rk) = residuals(&with_params(robot, th), samples, load_kg, gravity) else {
                return (with_params(robot, theta), before, rms(&r));
            };
            for (row, (a, b)) in jac.iter_mut().zip(rk.iter().zip(&r)) {
                row[k] = (a - b) / STEP[k];
            }
        }
        let mut jtj = [[0.0; 3]; 3];
        let mut jtr = [0.0; 3];
        for (row, &ri) in jac.iter().zip(&r) {
            for i in 0..3 {
                jtr[i] += row[i] * ri;
                for j in 0..3 {
                    jtj[i][j] += row[i] * row[j];
                }
            }
        }
        let mut improved = false;
        for _ in 0..8 {
            let mut a = jtj;
            for i in 0..3 {
                a[i][i] += lambda * jtj[i][i].max(1e-12);
            }
            let Some(delta) = solve3(a, jtr.map(|v| -v)) else {
                lambda *= 10.0;
                continue;
            };
            let mut th = theta;
            for i in 0..3 {
                th[i] = (th[i] + delta[i]).clamp(LOWER[i], UPPER[i]);
            }
            if let Some(rn) = residuals(&with_params(robot, th), samples, load_kg, gravity) {
                let cn: f64 = rn.iter().map(|v| v * v).sum();
                if cn < cost {
                    let gain = cost - cn;
                    theta = th;
                    r = rn;
                    cost = cn;
                    lambda = (lambda * 0.3).max(1e-9);
                    improved = gain > 1e-12 * cost.max(1e-30);
                    break;
                }
            }
            lambda *= 10.0;
        }
        if !improved {
            break;
        }
    }
    (with_params(robot, theta), before, rms(&r))
}

fn solve3(a: [[f64; 3]; 3], b: [f64; 3]) -> Option<[f64; 3]> {
    let m = nalgebra::Matrix3::from_fn(|i, j| a[i][j]);
    let v = nalgebra::Vector3::new(b[0], b[1], b[2]);
    let x = m.lu().solve(&v)?;
    Some([x[0], x[1], x[2]])
}
