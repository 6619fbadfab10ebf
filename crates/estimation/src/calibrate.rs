//! Calibration with an external tracker before a run: the robot visits a ring of poses
//! ([`calibrate`]) or given ones ([`calibrate_at`], e.g. the drawing's own from
//! [`trajectory_moments_nm`]), and the model's Young's modulus, tip mass, capstan friction and
//! the angles of the tendons' holes are fitted so that the forward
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

/// The pose moments (section frame, N·m) of `count` waypoints spread evenly along a drawing
/// whose projected load-cell tensions are `tensions_n`, for [`calibrate_at`]: the
/// calibration then visits the poses the run will work in.
///
/// Why: the controller's model is not the robot's (a continuous rod with whole-rod friction
/// against, on the simulated plant, discrete disks with friction at every hole), so the fitted
/// E, tip mass and μ are a compromise whose residual is smallest where the samples lie;
/// fitting over a ring of poses outside the drawing spends the compromise there. `None` when
/// no waypoint needs [`MIN_POSE_MOMENT_NM`] (a drawing on the axis, where friction cannot
/// show): use the ring ([`calibrate`]) then.
pub fn trajectory_moments_nm(
    tendons: &Tendons,
    tensions_n: &[[f64; 3]],
    count: usize,
) -> Option<Vec<[f64; 2]>> {
    let n = tensions_n.len();
    if n == 0 || count == 0 {
        return None;
    }
    let moments: Vec<[f64; 2]> = (0..count)
        .map(|j| tendons.moment_nm(tensions_n[(j * n) / count]))
        .filter(|m| m[0].is_finite() && m[1].is_finite())
        .collect();
    let largest = moments.iter().map(|m| m[0].hypot(m[1])).fold(0.0, f64::max);
    (largest >= MIN_POSE_MOMENT_NM).then_some(moments)
}

/// Smallest moment, N·m, one of the drawing's poses must need for
/// [`trajectory_moments_nm`] (1 mN·m bends the paper's robot by about 4°).
pub const MIN_POSE_MOMENT_NM: f64 = 0.001;

/// One recorded pose.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct CalibrationSample {
    /// Averaged load-cell tensions, N.
    pub tensions_n: [f64; 3],
    /// Averaged tracked tip, m.
    pub tip_m: [f64; 3],
    /// How the tendons reached the pose.
    pub pulling_in: bool,
    /// The tensions the pose asked for, N.
    pub target_n: [f64; 3],
}

/// Per spring, the lowest tension it held, averaged over a pose, where the pose asked for the
/// pretension alone (the spring on the slack side, its heater off or nearly), N; `None` for a
/// spring never on the slack side. When a spring cannot cool down to the pretension (a warm
/// room, a spring that rests high after its first heating) this is where it rests instead.
pub fn slack_floor_n(samples: &[CalibrationSample], pretension_n: f64) -> [Option<f64>; 3] {
    let mut floor = [None; 3];
    for s in samples {
        for (i, f) in floor.iter_mut().enumerate() {
            if s.target_n[i] <= pretension_n + 1e-9 && s.tensions_n[i].is_finite() {
                let t = s.tensions_n[i];
                *f = Some(f.map_or(t, |v: f64| v.min(t)));
            }
        }
    }
    floor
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
    /// Each tendon's hole angle about the backbone minus the nominal one, rad.
    pub hole_angle_errors_rad: [f64; 3],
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
    let moments = config.ring_moments_nm();
    calibrate_at(hw, controllers, robot, load_kg, gravity, config, &moments)
}

impl CalibrationConfig {
    /// The ring's pose moments: `directions` directions at each of `moments_nm`.
    pub fn ring_moments_nm(&self) -> Vec<[f64; 2]> {
        let mut out = Vec::new();
        for &magnitude in &self.moments_nm {
            for k in 0..self.directions {
                let a = (k as f64 + 0.5) / self.directions as f64 * core::f64::consts::TAU;
                out.push([magnitude * a.cos(), magnitude * a.sin()]);
            }
        }
        out
    }
}

/// [`calibrate`] at the given pose moments (section frame, N·m) instead of the ring; each pose
/// is approached from below and from above as there.
#[allow(clippy::too_many_arguments)]
pub fn calibrate_at<H: Hardware, C: TensionLoop>(
    hw: &mut H,
    controllers: &mut [C; 3],
    robot: &Robot,
    load_kg: f64,
    gravity: Gravity,
    config: &CalibrationConfig,
    moments_nm: &[[f64; 2]],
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
    for &moment in moments_nm {
        {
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
                        target_n: target,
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
            hole_angle_errors_rad: core::array::from_fn(|i| {
                fitted.tendons.angles_rad[i] - robot.tendons.angles_rad[i]
            }),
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
/// the starting μ), then the tendons' hole angles with those held, then E, tip mass and μ
/// again at the fitted angles (kept only when that lowers the residual). Returns the fitted
/// robot, the RMS Euclidean tip error before and after, and μ's standard error from the fit
/// that was kept; keeps the given robot if the samples cannot be fitted.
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
    let Ok(first) = identify(robot, &samples, options) else {
        return (*robot, f64::NAN, f64::NAN, f64::NAN);
    };
    let before = first.rms_start_m * per_sample;
    let after = first.rms_residual_m * per_sample;
    // Then where the holes are, and E, tip mass and μ again with them.
    let Some(angled) = fit_hole_angles(&first.robot, &samples, options.tip_noise_m) else {
        return (first.robot, before, after, first.friction_mu.std_error);
    };
    let mut start = *robot;
    start.tendons = angled.tendons;
    match identify(&start, &samples, options) {
        Ok(second) if second.rms_residual_m * per_sample < after => (
            second.robot,
            before,
            second.rms_residual_m * per_sample,
            second.friction_mu.std_error,
        ),
        _ => (first.robot, before, after, first.friction_mu.std_error),
    }
}

/// Largest hole angle error, rad, the calibration accepts (a hole 11° off its place is another
/// robot, not a tolerance); a fit beyond it keeps the nominal angles.
pub const MAX_HOLE_ANGLE_ERROR_RAD: f64 = 0.2;

/// Fits the angle of each tendon's holes about the backbone (E, tip mass and μ held at
/// `robot`'s) to the samples: the tracked tips show a bend direction rotated off the nominal
/// one when a tendon's holes are drilled off their place. `None` when the fit fails or moves
/// a hole by more than [`MAX_HOLE_ANGLE_ERROR_RAD`].
fn fit_hole_angles(robot: &Robot, samples: &[Sample], tip_noise_m: f64) -> Option<Robot> {
    let nominal = robot.tendons.angles_rad;
    let mut guesses = vec![smarod_cosserat::Guess::default(); samples.len()];
    let mut residuals = |d: &[f64]| -> Result<Vec<f64>, smarod_cosserat::Error> {
        let mut r = *robot;
        for i in 0..3 {
            r.tendons.angles_rad[i] = nominal[i] + d[i];
        }
        let mut out = Vec::with_capacity(3 * samples.len());
        for (s, g) in samples.iter().zip(guesses.iter_mut()) {
            let input = smarod_cosserat::FkInput {
                load_kg: s.load_kg,
                gravity: s.gravity,
                motion: s.motion,
                ..smarod_cosserat::FkInput::new(s.tensions_n)
            };
            let tip = r.forward(&input, g)?.tip_position_m;
            for k in 0..3 {
                out.push((tip[k] - s.tip_m[k]) / tip_noise_m);
            }
        }
        Ok(out)
    };
    let fit = crate::lm::levenberg_marquardt(
        &[0.0; 3],
        &[1e-4; 3],
        crate::lm::LmOptions::default(),
        &mut residuals,
    )
    .ok()?;
    if fit
        .params
        .iter()
        .any(|d| !d.is_finite() || d.abs() > MAX_HOLE_ANGLE_ERROR_RAD)
    {
        return None;
    }
    let mut r = *robot;
    for i in 0..3 {
        r.tendons.angles_rad[i] = nominal[i] + fit.params[i];
    }
    Some(r)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ring_moments_are_the_configured_magnitudes_in_every_direction() {
        let c = CalibrationConfig::default();
        let m = c.ring_moments_nm();
        assert_eq!(m.len(), c.directions * c.moments_nm.len());
        for (k, v) in m.iter().enumerate() {
            let want = c.moments_nm[k / c.directions];
            assert!((v[0].hypot(v[1]) - want).abs() < 1e-12);
        }
    }

    #[test]
    fn trajectory_poses_are_the_drawings_own_moments_evenly_spread() {
        let robot = Robot::paper();
        let tendons = robot.tendons;
        // 100 waypoints on a circle of moments of 3 mN·m, at a pretension of 0.5 N.
        let wanted: Vec<[f64; 2]> = (0..100)
            .map(|k| {
                let a = f64::from(k) / 100.0 * core::f64::consts::TAU;
                [0.003 * a.cos(), 0.003 * a.sin()]
            })
            .collect();
        let tensions: Vec<[f64; 3]> = wanted
            .iter()
            .map(|&m| allocate(&tendons, m, 0.5))
            .collect::<Result<_, _>>()
            .unwrap_or_default();
        assert_eq!(tensions.len(), 100);
        let poses = trajectory_moments_nm(&tendons, &tensions, 12).unwrap_or_default();
        assert_eq!(poses.len(), 12);
        for (j, p) in poses.iter().enumerate() {
            let w = wanted[j * 100 / 12];
            assert!((p[0] - w[0]).abs() < 1e-9 && (p[1] - w[1]).abs() < 1e-9);
        }
        // A drawing that needs no bend (equal tensions) falls back to the ring.
        assert!(trajectory_moments_nm(&tendons, &[[0.5; 3]; 10], 12).is_none());
        assert!(trajectory_moments_nm(&tendons, &[], 12).is_none());
    }

    #[test]
    fn slack_floor_is_the_lowest_slack_side_tension_of_each_spring() {
        let sample = |target_n: [f64; 3], tensions_n: [f64; 3]| CalibrationSample {
            tensions_n,
            tip_m: [0.0; 3],
            pulling_in: true,
            target_n,
        };
        let samples = [
            sample([1.2, 0.5, 0.5], [1.2, 0.71, 0.52]),
            sample([1.2, 0.5, 0.5], [1.19, 0.66, 0.55]),
            sample([0.5, 1.0, 0.9], [0.8, 1.0, 0.9]),
        ];
        let floor = slack_floor_n(&samples, 0.5);
        assert_eq!(floor, [Some(0.8), Some(0.66), Some(0.52)]);
        // Spring 1 is never on the slack side here.
        assert_eq!(slack_floor_n(&samples[..2], 0.5)[0], None);
    }

    #[test]
    fn hole_angles_are_recovered_from_tips_of_a_robot_with_misplaced_holes() {
        let nominal = Robot::paper();
        let mut truth = nominal;
        let errors = [0.03, -0.02, 0.01];
        for i in 0..3 {
            truth.tendons.angles_rad[i] += errors[i];
        }
        let mut samples = Vec::new();
        for (line, m) in CalibrationConfig::default()
            .ring_moments_nm()
            .into_iter()
            .enumerate()
        {
            let tensions_n = allocate(&truth.tendons, m, 0.5).unwrap_or([0.5; 3]);
            let input = smarod_cosserat::FkInput::new(tensions_n);
            let tip = truth
                .forward(&input, &mut smarod_cosserat::Guess::default())
                .map(|f| f.tip_position_m)
                .unwrap_or([f64::NAN; 3]);
            samples.push(Sample {
                line: line + 1,
                tensions_n,
                load_kg: 0.0,
                tip_m: tip,
                gravity: Gravity::HANGING,
                heat_id: None,
                motion: [TendonMotion::PullIn; 3],
            });
        }
        let fitted = fit_hole_angles(&nominal, &samples, 0.2e-3);
        let angles = fitted.map(|r| r.tendons.angles_rad);
        for i in 0..3 {
            let got = angles.map_or(f64::NAN, |a| a[i] - nominal.tendons.angles_rad[i]);
            assert!(
                (got - errors[i]).abs() < 1e-4,
                "tendon {i}: {got} for {}",
                errors[i]
            );
        }
    }
}
