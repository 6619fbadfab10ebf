//! Calibration with an external tracker before a run: the robot visits a ring of poses, and
//! the model's Young's modulus, tip mass and capstan friction are fitted so that the forward
//! kinematics of the measured tensions lands on the tracked tip (the paper's Figures 3C/D and
//! 4A/B, done by the controller itself).
//!
//! Each pose is approached once from below (the tendons pulling in) and once from above
//! (paying out), so friction, which acts the opposite way in the two, is told apart from
//! stiffness, which does not. The fit is [`identify`](crate::identify::identify), the one
//! identification of the crate, with each sample's tendon motion.

use crate::identify::{IdentifyOptions, Sample, identify};
use serde::Serialize;
use smarod_controller::tension::drive_all;
use smarod_controller::track::{TensionLoop, TrackError, drive_error};
use smarod_controller::{Hardware, HardwareError, Measurement};
use smarod_cosserat::{Gravity, Robot, TendonMotion, Tendons, allocate};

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
    /// Standard error of the fitted μ (from the fit's residual and Jacobian; 0 when μ was held,
    /// NaN when the samples could not be fitted).
    pub friction_mu_std_error: f64,
    /// RMS of the tip error (Euclidean, over the samples) before the fit, m.
    pub rms_before_m: f64,
    /// RMS of the tip error (Euclidean, over the samples) after the fit, m.
    pub rms_after_m: f64,
    /// Plant time the calibration took, s.
    pub duration_s: f64,
    /// The samples.
    pub samples: Vec<CalibrationSample>,
}

/// Drives the poses, records them and fits the model. Returns the calibrated robot (the given
/// one when the samples cannot be fitted).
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
            drive_all(hw, controllers, desired, m.tensions_n, dt)
                .map_err(|e| drive_error(e, *t - t_start))?;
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
    let (fitted, before, after, mu_std_error) = fit(robot, &samples, load_kg, gravity);
    Ok((
        fitted,
        Calibration {
            youngs_modulus_pa: fitted.rod.youngs_modulus_pa,
            tip_mass_offset_kg: fitted.tip_mass_offset_kg,
            friction_mu: fitted.friction.mu(),
            friction_mu_std_error: mu_std_error,
            rms_before_m: before,
            rms_after_m: after,
            duration_s,
            samples,
        },
    ))
}

fn hardware_error<E: HardwareError>(e: E, time_s: f64) -> TrackError {
    TrackError::Hardware {
        kind: e.kind(),
        time_s,
        source: Box::new(e),
    }
}

/// Fits E, tip mass and μ to the samples with [`identify`], starting from `robot` (its μ is
/// the starting μ). Returns the fitted robot, the RMS Euclidean tip error before and after and
/// μ's standard error; keeps the given robot if the samples cannot be fitted.
fn fit(
    robot: &Robot,
    samples: &[CalibrationSample],
    load_kg: f64,
    gravity: Gravity,
) -> (Robot, f64, f64, f64) {
    let samples: Vec<Sample> = samples
        .iter()
        .enumerate()
        .map(|(i, s)| Sample {
            line: i + 1,
            tensions_n: s.tensions_n.map(|v| v.clamp(0.0, robot.max_tension_n)),
            load_kg,
            tip_m: s.tip_m,
            gravity,
            heat_id: None,
            motion: [if s.pulling_in {
                TendonMotion::PullIn
            } else {
                TendonMotion::PayOut
            }; 3],
        })
        .collect();
    let options = IdentifyOptions {
        initial_mu: robot.friction.mu(),
        ..IdentifyOptions::default()
    };
    // identify reports the RMS over coordinates; the calibration's is over samples.
    let per_sample = 3f64.sqrt();
    match identify(robot, &samples, options) {
        Ok(fit) => (
            fit.robot,
            fit.rms_start_m * per_sample,
            fit.rms_residual_m * per_sample,
            fit.friction_mu.std_error,
        ),
        Err(_) => (*robot, f64::NAN, f64::NAN, f64::NAN),
    }
}
