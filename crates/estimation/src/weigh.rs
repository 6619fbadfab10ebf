//! Weighing: the carried mass from the tendon tensions before and after a grasp at constant
//! heating (and/or a tracked tip position).
//!
//! At constant heating each SMA spring behaves as a spring of stiffness k about a rest point
//! set by the heating, so between the two readings
//!
//! ```text
//! F_after,i − F_before,i = k·(ℓ_i(F_after, w) − ℓ_i(F_before, w_before))      i = 1, 2, 3
//! ```
//!
//! with ℓ_i the model's tendon path lengths. The carried mass w is the one unknown; three
//! equations over-determine it, and the misfit tells whether any load explains the pattern.
//! With a tracked tip the rows of the tip's motion, (p(F_after, w) − p(F_before, w_before)) −
//! (p_tracked,after − p_tracked,before), add (or replace) the evidence; using the motion
//! rather than the absolute tip cancels most of a model's bias (a modulus a few % off).
//!
//! The fit is generalised least squares: the covariance C of the residual rows comes from the
//! sensor noise propagated through the model (finite differences over every input), the rows
//! are whitened with C's Cholesky factor, and a scalar Gauss–Newton solves for w. The
//! uncertainty is 1/|J| of the whitened rows, the misfit χ²/dof of the whitened residual.
//! A hanging straight robot observes nothing (its axial load bends nothing): the estimator
//! answers [`WeighError::NotObservable`] rather than a number.

use crate::lm::cholesky;
use smarod_cosserat::{FkInput, Gravity, Guess, MAX_LOAD_KG, Robot, TendonMotion};

/// One settled reading.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Snapshot {
    /// Load-cell tensions (averaged over the settled window).
    pub tensions_n: [f64; 3],
    /// Tracked tip position, when a tracker sees the tip.
    pub tracked_tip_m: Option<[f64; 3]>,
}

/// Which evidence to use.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ObservationChoice {
    /// Tensions and tracker when the snapshots have a tracked tip, else tensions.
    #[default]
    Auto,
    /// The tension changes and spring stiffness only.
    Tensions,
    /// The tracked tip only.
    Tracker,
    /// Both.
    Both,
}

/// The evidence an estimate used.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Observation {
    /// Tension changes through the spring stiffness.
    Tensions,
    /// Tracked tip position.
    Tracker,
    /// Both.
    TensionsAndTracker,
}

impl Observation {
    /// A short name for tables and JSON.
    pub fn name(self) -> &'static str {
        match self {
            Observation::Tensions => "tensions",
            Observation::Tracker => "tracker",
            Observation::TensionsAndTracker => "tensions+tracker",
        }
    }
}

/// Settings of [`estimate_load`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WeighConfig {
    /// Gravity in the base frame.
    pub gravity: Gravity,
    /// Stiffness of each spring at its present heating, N/m (an SMA spring's rate depends on
    /// its martensite fraction, so a hot and a cool spring differ). 0 leaves that tendon's
    /// row out.
    pub spring_stiffness_n_per_m: [f64; 3],
    /// Standard deviation of one snapshot tension (of the average, if averaged).
    pub tension_noise_n: f64,
    /// Standard deviation of one tracked tip coordinate.
    pub tracker_noise_m: f64,
    /// Model error allowed on each tension row (added in quadrature), N.
    pub model_tension_n: f64,
    /// Model error allowed on each tip row (added in quadrature), m.
    pub model_tip_m: f64,
    /// A tendon reading below this in either snapshot is slack: its spring law does not hold
    /// (a slack spring pulls nothing however the path changes), so its row is left out.
    pub slack_tension_n: f64,
    /// Mass carried during the "before" snapshot.
    pub before_load_kg: f64,
    /// Which way friction acts on each tendon in the two snapshots.
    pub motion: MotionRule,
    /// Largest load reported as a number (an estimate more than 3 uncertainties above it is
    /// [`WeighError::OverRange`]).
    pub max_load_kg: f64,
    /// Largest misfit (√(χ²/dof) of the whitened residual) of an explained pattern.
    pub max_misfit: f64,
    /// Largest uncertainty of a usable estimate.
    pub max_uncertainty_kg: f64,
}

impl Default for WeighConfig {
    fn default() -> Self {
        WeighConfig {
            gravity: Gravity::HANGING,
            spring_stiffness_n_per_m: [100.0; 3],
            tension_noise_n: 0.005,
            tracker_noise_m: 0.2e-3,
            model_tension_n: 0.0,
            model_tip_m: 0.0,
            slack_tension_n: 0.05,
            before_load_kg: 0.0,
            motion: MotionRule::default(),
            max_load_kg: 0.100,
            max_misfit: 5.0,
            max_uncertainty_kg: 0.010,
        }
    }
}

/// Which way friction acts (matters only with a frictional robot model).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum MotionRule {
    /// From the readings: before the grasp, a tendon whose path is shorter than the straight
    /// rod's was pulled in to make the bend and the others paid out; after it, a tendon whose
    /// tension rose by more than `deadband_n` paid out (the load pulled its path longer
    /// against its spring), one whose tension fell was pulled in, and one within the
    /// deadband kept its direction.
    #[default]
    Auto,
    /// Friction keyed on the tension change instead of the tendon's sliding direction: every
    /// tendon counts as pulled in before the grasp (all tensions rose while heating), and
    /// after it a tendon whose tension rose counts as pulled in, one whose tension fell as
    /// paying out (deadband as in `Auto`). This is the convention of the simulated plant's
    /// Dahl friction; physically a load that stretches a spring pays its tendon out.
    TensionRise,
    /// Given directions.
    Fixed {
        /// Before the grasp.
        before: [TendonMotion; 3],
        /// After it.
        after: [TendonMotion; 3],
    },
}

/// Tension change below which a tendon keeps its friction direction (the rule of
/// [`MotionRule::Auto`]), N.
pub const MOTION_DEADBAND_N: f64 = 0.05;

/// A load estimate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WeighEstimate {
    /// Carried mass (beyond the "before" load and the robot's own tip mass).
    pub estimated_load_kg: f64,
    /// One standard deviation, from the sensor noise propagated through the model.
    pub uncertainty_kg: f64,
    /// The evidence used.
    pub observation: Observation,
    /// √(χ²/dof) of the whitened residual (about 1 when the model explains the readings).
    pub misfit: f64,
    /// Gauss–Newton iterations.
    pub iterations: u32,
}

/// Why there is no number.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum WeighError {
    /// The rod model failed.
    #[error("rod model: {0}")]
    Model(#[from] smarod_cosserat::Error),
    /// A setting is outside its range.
    #[error("weighing setting {name} = {value} is out of range")]
    InvalidConfig {
        /// Setting.
        name: &'static str,
        /// Value.
        value: f64,
    },
    /// The tracker was asked for but a snapshot has no tracked tip.
    #[error("the tracker was asked for but the {which} snapshot has no tracked tip")]
    NoTrackedTip {
        /// "before" or "after".
        which: &'static str,
    },
    /// The pose does not reveal the load (a straight, hanging robot).
    #[error(
        "the load is not observable in this pose: uncertainty {:.1} g exceeds {:.1} g (bend the robot first)",
        uncertainty_kg * 1e3, limit_kg * 1e3
    )]
    NotObservable {
        /// The uncertainty the estimate would have.
        uncertainty_kg: f64,
        /// The limit.
        limit_kg: f64,
    },
    /// The estimate exceeds what the model is trusted for.
    #[error(
        "load over range: about {:.0} g, above the {:.0} g the model is trusted for",
        estimated_kg * 1e3, max_kg * 1e3
    )]
    OverRange {
        /// The (unreliable) estimate.
        estimated_kg: f64,
        /// The limit.
        max_kg: f64,
    },
    /// No load produces these readings.
    #[error(
        "no load explains these readings: misfit {misfit:.1} (limit {limit:.1}) at a best fit of {:.1} g",
        estimated_kg * 1e3
    )]
    Unexplained {
        /// √(χ²/dof) at the best fit.
        misfit: f64,
        /// The limit.
        limit: f64,
        /// The best fit.
        estimated_kg: f64,
    },
}

/// Inputs as one vector: F_before (3), F_after (3), tracked tip after (3, when used).
struct Problem<'a> {
    robot: &'a Robot,
    config: &'a WeighConfig,
    use_tensions: bool,
    use_tracker: bool,
    /// Tendons whose rows are used (taut in both snapshots).
    taut: [bool; 3],
    motion_before: [TendonMotion; 3],
    motion_after: [TendonMotion; 3],
    guess_after: Guess,
    guess_before: Guess,
}

/// Load step of the finite differences, kg.
const DW: f64 = 2e-4;

impl Problem<'_> {
    fn rows(&self) -> usize {
        let taut = self.taut.iter().filter(|t| **t).count();
        taut * self.use_tensions as usize + 3 * self.use_tracker as usize
    }

    /// Raw residual rows at load `w` (N for tension rows, m for tip rows). Loads below 0 (or
    /// above the model's range) are linearly extrapolated from the edge.
    fn residual(&mut self, w: f64, x: &[f64; 12]) -> Result<Vec<f64>, WeighError> {
        let edge = w.clamp(0.0, MAX_LOAD_KG - DW);
        if edge != w {
            let r0 = self.residual_at(edge, x)?;
            let r1 = self.residual_at(edge + if w < 0.0 { DW } else { -DW }, x)?;
            let t = (w - edge) / if w < 0.0 { DW } else { -DW };
            return Ok(r0.iter().zip(&r1).map(|(a, b)| a + t * (b - a)).collect());
        }
        self.residual_at(w, x)
    }

    fn residual_at(&mut self, w: f64, x: &[f64; 12]) -> Result<Vec<f64>, WeighError> {
        let after = FkInput {
            load_kg: w + self.config.before_load_kg,
            gravity: self.config.gravity,
            motion: self.motion_after,
            ..FkInput::new([x[3], x[4], x[5]])
        };
        let fa = self.robot.forward(&after, &mut self.guess_after)?;
        let before = FkInput {
            load_kg: self.config.before_load_kg,
            gravity: self.config.gravity,
            motion: self.motion_before,
            ..FkInput::new([x[0], x[1], x[2]])
        };
        let fb = self.robot.forward(&before, &mut self.guess_before)?;
        let mut r = Vec::with_capacity(6);
        if self.use_tensions {
            let k = self.config.spring_stiffness_n_per_m;
            for i in (0..3).filter(|&i| self.taut[i]) {
                r.push(
                    (x[3 + i] - x[i]) - k[i] * (fa.tendon_lengths_m[i] - fb.tendon_lengths_m[i]),
                );
            }
        }
        if self.use_tracker {
            // The tip's motion, so that a bias of the model's absolute tip cancels.
            for i in 0..3 {
                let model = fa.tip_position_m[i] - fb.tip_position_m[i];
                r.push(model - (x[6 + i] - x[9 + i]));
            }
        }
        Ok(r)
    }

    /// Residual covariance from the input noise (finite differences) plus the model floor.
    fn covariance(&mut self, w: f64, x: &[f64; 12]) -> Result<Vec<Vec<f64>>, WeighError> {
        let m = self.rows();
        let mut c = vec![vec![0.0; m]; m];
        let sigma = |j: usize| {
            if j < 6 {
                self.config.tension_noise_n
            } else {
                self.config.tracker_noise_m
            }
        };
        for j in 0..12 {
            if j >= 6 && !self.use_tracker {
                continue;
            }
            let h = if j < 6 { 1e-4 } else { 1e-5 };
            let (mut xp, mut xm) = (*x, *x);
            xp[j] += h;
            xm[j] -= h;
            if j < 6 {
                // Tensions stay within the model's range: one-sided at the limits.
                xp[j] = xp[j].min(self.robot.max_tension_n);
                xm[j] = xm[j].max(0.0);
            }
            let (rp, rm) = (self.residual(w, &xp)?, self.residual(w, &xm)?);
            let s = sigma(j);
            let span = xp[j] - xm[j];
            let d: Vec<f64> = rp
                .iter()
                .zip(&rm)
                .map(|(a, b)| (a - b) / span * s)
                .collect();
            for a in 0..m {
                for b in 0..m {
                    c[a][b] += d[a] * d[b];
                }
            }
        }
        let tension_rows = m - 3 * self.use_tracker as usize;
        for a in 0..m {
            let tension_row = a < tension_rows;
            let floor = if tension_row {
                self.config.model_tension_n
            } else {
                self.config.model_tip_m
            };
            c[a][a] += floor * floor;
        }
        Ok(c)
    }
}

fn forward_sub(l: &[Vec<f64>], b: &[f64]) -> Vec<f64> {
    let n = b.len().min(l.len());
    let mut y = vec![0.0; n];
    for i in 0..n {
        let mut s = b[i];
        for k in 0..i {
            s -= l[i][k] * y[k];
        }
        y[i] = s / l[i][i];
    }
    y
}

/// Gauss–Newton on the scalar w with whitening factor `l`.
fn solve_w(
    p: &mut Problem<'_>,
    l: &[Vec<f64>],
    x: &[f64; 12],
    mut w: f64,
    iterations: &mut u32,
) -> Result<(f64, Vec<f64>, Vec<f64>), WeighError> {
    let lo = -0.05;
    let hi = MAX_LOAD_KG;
    for _ in 0..40 {
        *iterations += 1;
        let r = forward_sub(l, &p.residual(w, x)?);
        let rp = forward_sub(l, &p.residual(w + DW, x)?);
        let rm = forward_sub(l, &p.residual(w - DW, x)?);
        let j: Vec<f64> = rp
            .iter()
            .zip(&rm)
            .map(|(a, b)| (a - b) / (2.0 * DW))
            .collect();
        let jj: f64 = j.iter().map(|v| v * v).sum();
        if jj.is_nan() || jj <= 0.0 || !jj.is_finite() {
            return Ok((w, r, j));
        }
        let step = -j.iter().zip(&r).map(|(a, b)| a * b).sum::<f64>() / jj;
        let next = (w + step).clamp(lo, hi);
        let done = (next - w).abs() < 1e-9;
        w = next;
        if done {
            let r = forward_sub(l, &p.residual(w, x)?);
            return Ok((w, r, j));
        }
    }
    let r = forward_sub(l, &p.residual(w, x)?);
    let rp = forward_sub(l, &p.residual(w + DW, x)?);
    let rm = forward_sub(l, &p.residual(w - DW, x)?);
    let j = rp
        .iter()
        .zip(&rm)
        .map(|(a, b)| (a - b) / (2.0 * DW))
        .collect();
    Ok((w, r, j))
}

/// Friction directions of the two snapshots.
fn motions(
    robot: &Robot,
    config: &WeighConfig,
    before: &Snapshot,
    after: &Snapshot,
) -> Result<([TendonMotion; 3], [TendonMotion; 3]), WeighError> {
    match config.motion {
        MotionRule::Fixed { before, after } => Ok((before, after)),
        MotionRule::TensionRise => {
            let b = [TendonMotion::PullIn; 3];
            let mut a = b;
            for i in 0..3 {
                let df = after.tensions_n[i] - before.tensions_n[i];
                if df < -MOTION_DEADBAND_N {
                    a[i] = TendonMotion::PayOut;
                }
            }
            Ok((b, a))
        }
        MotionRule::Auto => {
            if robot.friction.mu() == 0.0 {
                return Ok(([TendonMotion::PullIn; 3], [TendonMotion::PullIn; 3]));
            }
            let input = FkInput {
                load_kg: config.before_load_kg,
                gravity: config.gravity,
                ..FkInput::new(before.tensions_n)
            };
            let fk = robot.forward(&input, &mut Guess::default())?;
            let straight = robot.rod.length_m;
            let mut b = [TendonMotion::PullIn; 3];
            let mut a = [TendonMotion::PullIn; 3];
            for i in 0..3 {
                b[i] = if fk.tendon_lengths_m[i] < straight {
                    TendonMotion::PullIn
                } else {
                    TendonMotion::PayOut
                };
                let df = after.tensions_n[i] - before.tensions_n[i];
                a[i] = if df > MOTION_DEADBAND_N {
                    TendonMotion::PayOut
                } else if df < -MOTION_DEADBAND_N {
                    TendonMotion::PullIn
                } else {
                    b[i]
                };
            }
            Ok((b, a))
        }
    }
}

/// Estimates the carried mass from the `before` and `after` snapshots.
pub fn estimate_load(
    robot: &Robot,
    config: &WeighConfig,
    before: &Snapshot,
    after: &Snapshot,
    choice: ObservationChoice,
) -> Result<WeighEstimate, WeighError> {
    let positive = [
        ("tension_noise_n", config.tension_noise_n),
        ("tracker_noise_m", config.tracker_noise_m),
        ("max_load_kg", config.max_load_kg),
        ("max_misfit", config.max_misfit),
        ("max_uncertainty_kg", config.max_uncertainty_kg),
        ("slack_tension_n", config.slack_tension_n),
    ];
    for (name, value) in positive {
        if !(value.is_finite() && value > 0.0) {
            return Err(WeighError::InvalidConfig { name, value });
        }
    }
    for value in config.spring_stiffness_n_per_m {
        if !(value.is_finite() && value >= 0.0) {
            return Err(WeighError::InvalidConfig {
                name: "spring_stiffness_n_per_m",
                value,
            });
        }
    }
    for (name, value) in [
        ("model_tension_n", config.model_tension_n),
        ("model_tip_m", config.model_tip_m),
        ("before_load_kg", config.before_load_kg),
    ] {
        if !(value.is_finite() && value >= 0.0) {
            return Err(WeighError::InvalidConfig { name, value });
        }
    }
    // A slack tendon reads noise about zero: a mean slightly below zero is zero.
    let slack = |s: &Snapshot| Snapshot {
        tensions_n: s.tensions_n.map(|f| {
            if (-config.slack_tension_n..0.0).contains(&f) {
                0.0
            } else {
                f
            }
        }),
        ..*s
    };
    let (before, after) = (&slack(before), &slack(after));
    robot.check_tensions(before.tensions_n)?;
    robot.check_tensions(after.tensions_n)?;
    let have_tip = after.tracked_tip_m.is_some() && before.tracked_tip_m.is_some();
    let (use_tensions, use_tracker) = match choice {
        ObservationChoice::Auto => (true, have_tip),
        ObservationChoice::Tensions => (true, false),
        ObservationChoice::Tracker => (false, true),
        ObservationChoice::Both => (true, true),
    };
    let (tip, tip_before) = match (use_tracker, after.tracked_tip_m, before.tracked_tip_m) {
        (false, _, _) => ([0.0; 3], [0.0; 3]),
        (true, Some(a), Some(b)) => (a, b),
        (true, None, _) => return Err(WeighError::NoTrackedTip { which: "after" }),
        (true, _, None) => return Err(WeighError::NoTrackedTip { which: "before" }),
    };
    if tip.iter().chain(&tip_before).any(|v| !v.is_finite()) {
        return Err(smarod_cosserat::Error::NonFinite {
            what: "tracked tip",
        }
        .into());
    }
    let observation = match (use_tensions, use_tracker) {
        (true, true) => Observation::TensionsAndTracker,
        (false, true) => Observation::Tracker,
        _ => Observation::Tensions,
    };
    let x = [
        before.tensions_n[0],
        before.tensions_n[1],
        before.tensions_n[2],
        after.tensions_n[0],
        after.tensions_n[1],
        after.tensions_n[2],
        tip[0],
        tip[1],
        tip[2],
        tip_before[0],
        tip_before[1],
        tip_before[2],
    ];
    let mut taut = [false; 3];
    for i in 0..3 {
        taut[i] = before.tensions_n[i] >= config.slack_tension_n
            && after.tensions_n[i] >= config.slack_tension_n
            && config.spring_stiffness_n_per_m[i] > 0.0;
    }
    let (motion_before, motion_after) = motions(robot, config, before, after)?;
    let mut p = Problem {
        robot,
        config,
        use_tensions,
        use_tracker,
        taut,
        motion_before,
        motion_after,
        guess_after: Guess::default(),
        guess_before: Guess::default(),
    };
    let mut iterations = 0;
    // First pass: the covariance at a mid-range load, then the covariance at the estimate.
    let mut w: f64 = 0.02;
    let mut result = None;
    for _ in 0..2 {
        let c = p.covariance(w.clamp(0.0, MAX_LOAD_KG), &x)?;
        let l = cholesky(&c).ok_or(smarod_cosserat::Error::SingularJacobian)?;
        let (wn, r, j) = solve_w(&mut p, &l, &x, w, &mut iterations)?;
        w = wn;
        result = Some((r, j));
    }
    let Some((r, j)) = result else {
        return Err(smarod_cosserat::Error::SingularJacobian.into());
    };
    let jj: f64 = j.iter().map(|v| v * v).sum();
    let uncertainty_kg = if jj > 0.0 {
        1.0 / jj.sqrt()
    } else {
        f64::INFINITY
    };
    if r.is_empty() {
        return Err(WeighError::NotObservable {
            uncertainty_kg: f64::INFINITY,
            limit_kg: config.max_uncertainty_kg,
        });
    }
    let dof = (r.len().saturating_sub(1)).max(1) as f64;
    let misfit = (r.iter().map(|v| v * v).sum::<f64>() / dof).sqrt();
    check_estimate(
        w,
        uncertainty_kg,
        misfit,
        config.max_uncertainty_kg,
        config.max_misfit,
        config.max_load_kg,
    )?;
    Ok(WeighEstimate {
        estimated_load_kg: w,
        uncertainty_kg,
        observation,
        misfit,
        iterations,
    })
}

/// The verdicts every weighing shares: an estimate `w` ± `uncertainty_kg` is refused when it is
/// not observable (σ above `max_uncertainty_kg`), unexplained (misfit above `max_misfit`, or
/// below zero by more than the noise explains) or over range (above `max_load_kg` by more than
/// 3σ).
pub(crate) fn check_estimate(
    w: f64,
    uncertainty_kg: f64,
    misfit: f64,
    max_uncertainty_kg: f64,
    max_misfit: f64,
    max_load_kg: f64,
) -> Result<(), WeighError> {
    if uncertainty_kg.is_nan() || uncertainty_kg > max_uncertainty_kg {
        return Err(WeighError::NotObservable {
            uncertainty_kg,
            limit_kg: max_uncertainty_kg,
        });
    }
    if misfit > max_misfit || w < -(3.0 * uncertainty_kg).max(0.002) {
        return Err(WeighError::Unexplained {
            misfit,
            limit: max_misfit,
            estimated_kg: w,
        });
    }
    if w - 3.0 * uncertainty_kg > max_load_kg {
        return Err(WeighError::OverRange {
            estimated_kg: w,
            max_kg: max_load_kg,
        });
    }
    Ok(())
}

/// Spring stiffnesses calibrated with a known mass.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StiffnessCalibration {
    /// Stiffness of each spring, N/m; 0 where the tendon was slack or its path did not change
    /// enough to tell.
    pub stiffness_n_per_m: [f64; 3],
    /// One standard deviation from the tension noise, N/m (infinite where not calibrated).
    pub uncertainty_n_per_m: [f64; 3],
}

/// Calibrates each spring's stiffness at the present heating from a known mass: with w known,
/// k_i = ΔF_i / Δℓ_i over the model's tendon paths (a scale's calibration weight; the same
/// routine as weighing, with `known_load_kg` on the tip). A spring whose path changes by less
/// than 10 tension-noise steps' worth, or that is slack, is left uncalibrated (0).
pub fn calibrate_stiffness(
    robot: &Robot,
    config: &WeighConfig,
    before: &Snapshot,
    after: &Snapshot,
    known_load_kg: f64,
) -> Result<StiffnessCalibration, WeighError> {
    if !(known_load_kg.is_finite() && known_load_kg > 0.0 && known_load_kg <= MAX_LOAD_KG) {
        return Err(WeighError::InvalidConfig {
            name: "known_load_kg",
            value: known_load_kg,
        });
    }
    robot.check_tensions(before.tensions_n)?;
    robot.check_tensions(after.tensions_n)?;
    let (motion_before, motion_after) = motions(robot, config, before, after)?;
    let solve = |f: [f64; 3], load_kg: f64, motion: [TendonMotion; 3]| {
        let input = FkInput {
            load_kg,
            gravity: config.gravity,
            motion,
            ..FkInput::new(f)
        };
        robot.forward(&input, &mut Guess::default())
    };
    let fb = solve(before.tensions_n, config.before_load_kg, motion_before)?;
    let fa = solve(
        after.tensions_n,
        config.before_load_kg + known_load_kg,
        motion_after,
    )?;
    let sigma_df = config.tension_noise_n * core::f64::consts::SQRT_2;
    let mut k = [0.0; 3];
    let mut sigma = [f64::INFINITY; 3];
    for i in 0..3 {
        if before.tensions_n[i].min(after.tensions_n[i]) < config.slack_tension_n {
            continue;
        }
        let dl = fa.tendon_lengths_m[i] - fb.tendon_lengths_m[i];
        let df = after.tensions_n[i] - before.tensions_n[i];
        let ki = df / dl;
        // The path change must stand out of the noise (10 σ of ΔF at a 200 N/m spring).
        if dl.abs() * 200.0 < 10.0 * sigma_df || !(ki.is_finite() && ki > 0.0) {
            continue;
        }
        k[i] = ki;
        sigma[i] = sigma_df / dl.abs();
    }
    if k.iter().all(|v| *v == 0.0) {
        return Err(WeighError::NotObservable {
            uncertainty_kg: f64::INFINITY,
            limit_kg: config.max_uncertainty_kg,
        });
    }
    Ok(StiffnessCalibration {
        stiffness_n_per_m: k,
        uncertainty_n_per_m: sigma,
    })
}
