//! The true robot's rod: a backbone carrying discrete disks, tendons as straight chords from
//! hole to hole, capstan friction at every hole. A model of its own (it shares no code with the
//! controller's `smarod-cosserat`), after the subsegment Cosserat rod model of Rao, Peyron,
//! Lilge and Burgner-Kahrs (2021, Frontiers in Robotics and AI, "How to model tendon-driven
//! continuum robots and benchmark modelling performance").
//!
//! # Model
//! - The backbone (length L, radius r, modulus E, Poisson ratio ν) is cut by N disks into N
//!   equal segments; disk 0 is the base plate, disk N the tip disk. Each segment is an
//!   inextensible, unshearable Cosserat rod loaded only by its own weight:
//!   `p' = R e3`, `R' = R [u]×`, `u = K⁻¹ Rᵀ m`, `n' = −ρA g`, `m' = −p' × n`
//!   (K = diag(EI, EI, GJ)), integrated with fixed-step RK4.
//! - Disks 1 … N−1 are point masses `disk_mass_kg`, the tip disk (with the suction cup) a point
//!   mass `tip_mass_kg` plus the carried load.
//! - Tendon i passes the holes `h_k = p_k + R_k r_i` (offset L0 at angle θi, no small-offset
//!   approximation) and runs as a straight chord from hole to hole; it enters the base hole
//!   along the base axis and ends at the tip disk. With `û_in` the chord into a disk and `û_out`
//!   the chord out of it, the disk takes `T_out û_out − T_in û_in` at its hole (the tip disk
//!   `−T_in û_in`), with the moment of that force about the backbone.
//! - Friction: at hole k the tendon turns by `θ_k = ∠(û_in, û_out)`; the capstan ratio
//!   `T_out / T_in = exp(−μ θ_k s_k)` with `s_k ∈ [−1, 1]`. `s_k` follows the tendon's own
//!   motion through that hole, measured by the change `x` of its path length beyond the hole
//!   (x > 0: the tendon is pulled in through the hole, s → +1, less tension distal; x < 0:
//!   it pays out, s → −1). A regularised stick–slide: within a presliding length δ the
//!   state moves across the band (Dahl's law in the sliding displacement,
//!   `ds/dx = (1 − s·sgn ẋ)/δ`, integrated exactly for a monotone step), beyond it the hole
//!   slides at the band's edge; when the tendon does not move through the hole its state and
//!   its tension ratio stay (stick). Hysteresis therefore comes from the sliding direction,
//!   never from the change of tension.
//! - One shooting problem: unknowns are the rod's internal force and moment at the start of
//!   every segment (6N), residuals the force and moment balance of every disk (6N). Every
//!   evaluation integrates all segments, so every chord (and every disk load, friction state
//!   and tension) is computed from the same consistent set of disk poses; Newton with a finite-
//!   difference Jacobian, reused while it converges, warm-started from the last answer.

use nalgebra::{DMatrix, DVector, Matrix3, Vector3};

/// Newton's target on the scaled residual (force / (EI/L²), moment / (EI/L)): 1 nN, 0.1 nN·m.
pub const RESIDUAL_TOLERANCE: f64 = 1e-8;

/// The largest scaled residual a solve returns: Newton stops short of
/// [`RESIDUAL_TOLERANCE`] only at round-off, when no step lowers the residual and it is below
/// this (1000 × the target, 0.1 µN).
pub const ACCEPTED_RESIDUAL: f64 = 1e3 * RESIDUAL_TOLERANCE;

/// Everything the disk rod needs, SI units.
#[derive(Debug, Clone, PartialEq)]
pub struct DiskRodParams {
    /// Backbone length, base plate to tip disk.
    pub length_m: f64,
    /// Backbone wire radius.
    pub radius_m: f64,
    /// Young's modulus of the backbone.
    pub youngs_modulus_pa: f64,
    /// Poisson ratio (G = E / (2 (1 + ν))).
    pub poisson_ratio: f64,
    /// Mass of the backbone wire, spread along it.
    pub backbone_mass_kg: f64,
    /// Number of segments between disks (disks 1 … N, disk N the tip disk).
    pub segments: usize,
    /// Mass of each intermediate disk.
    pub disk_mass_kg: f64,
    /// Mass of the tip disk with the suction cup.
    pub tip_mass_kg: f64,
    /// Distance of the tendon holes from the backbone.
    pub tendon_offset_m: f64,
    /// Angle of each tendon's holes about the backbone, from +X.
    pub tendon_angles_rad: [f64; 3],
    /// Base tilt: rotation of the base plate about X, then about Y, rad.
    pub base_tilt_rad: [f64; 2],
    /// Unit gravity direction in the world frame.
    pub gravity_unit: [f64; 3],
    /// Gravity magnitude.
    pub gravity_m_per_s2: f64,
    /// Capstan friction coefficient at every hole.
    pub capstan_mu: f64,
    /// Presliding length of the regularised stick–slide.
    pub presliding_m: f64,
    /// RK4 steps per segment.
    pub steps_per_segment: usize,
}

impl DiskRodParams {
    /// Bending stiffness EI.
    pub fn bending_stiffness_nm2(&self) -> f64 {
        self.youngs_modulus_pa * core::f64::consts::PI * self.radius_m.powi(4) / 4.0
    }
}

/// One solved shape.
#[derive(Debug, Clone, PartialEq)]
pub struct DiskShape {
    /// Disk centres, base plate (index 0) to tip disk, world frame.
    pub disks_m: Vec<[f64; 3]>,
    /// Tip position.
    pub tip_m: [f64; 3],
    /// Path length of each tendon from the base hole to the tip disk.
    pub tendon_lengths_m: [f64; 3],
    /// Angle between the base and tip tangents.
    pub bend_angle_rad: f64,
    /// Tension of each tendon in the chord into the tip disk.
    pub tip_tensions_n: [f64; 3],
    /// Newton iterations of this solve.
    pub iterations: u32,
    /// Scaled residual of the answer (at most [`ACCEPTED_RESIDUAL`]).
    pub residual: f64,
}

/// Why a solve failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DiskRodError {
    /// Newton did not converge.
    #[error("disk rod did not converge (residual {residual:.3e} after {iterations} iterations)")]
    NoConvergence {
        /// Final scaled residual.
        residual: f64,
        /// Iterations spent.
        iterations: u32,
    },
    /// A value in the shot went non-finite.
    #[error("disk rod shot went non-finite")]
    NonFinite,
}

/// Friction state of every hole of every tendon (holes 0 … N−1; the tip disk has none).
#[derive(Debug, Clone, PartialEq)]
struct FrictionState {
    /// Stick–slide state s ∈ [−1, 1].
    s: Vec<[f64; 3]>,
    /// Path length beyond each hole when `s` was committed.
    distal_m: Vec<[f64; 3]>,
}

/// The disk rod with its warm start and committed friction state.
#[derive(Debug, Clone)]
pub struct DiskRod {
    params: DiskRodParams,
    k_inv: [f64; 3],
    base_rotation: Matrix3<f64>,
    holes: [Vector3<f64>; 3],
    gravity: Vector3<f64>,
    guess: DVector<f64>,
    jacobian: Option<nalgebra::LU<f64, nalgebra::Dyn, nalgebra::Dyn>>,
    committed: FrictionState,
    trial: FrictionState,
    force_scale_n: f64,
    moment_scale_nm: f64,
    last: Option<DiskShape>,
    /// Tensions and load of the last successful solve.
    last_input: Option<([f64; 3], f64)>,
}

/// The result of one shot.
struct Shot {
    residual: DVector<f64>,
    positions: Vec<Vector3<f64>>,
    rotations: Vec<Matrix3<f64>>,
    friction: FrictionState,
    tendon_lengths_m: [f64; 3],
    tip_tensions_n: [f64; 3],
}

fn skew_mul(r: &Matrix3<f64>, u: &Vector3<f64>) -> Matrix3<f64> {
    // R [u]x
    let s = Matrix3::new(0.0, -u.z, u.y, u.z, 0.0, -u.x, -u.y, u.x, 0.0);
    r * s
}

/// Dahl state after a monotone sliding displacement `x` from `s0` with presliding length `d`.
fn dahl(s0: f64, x: f64, d: f64) -> f64 {
    if x >= 0.0 {
        1.0 - (1.0 - s0) * (-x / d).exp()
    } else {
        -1.0 + (1.0 + s0) * (x / d).exp()
    }
}

/// Angle between two unit vectors, robust near 0.
fn angle(a: &Vector3<f64>, b: &Vector3<f64>) -> f64 {
    a.cross(b).norm().atan2(a.dot(b))
}

impl DiskRod {
    /// A straight rod with neutral friction.
    pub fn new(params: DiskRodParams) -> Self {
        let n = params.segments.max(1);
        let ei = params.bending_stiffness_nm2();
        let g_mod = params.youngs_modulus_pa / (2.0 * (1.0 + params.poisson_ratio));
        let gj = g_mod * core::f64::consts::PI * params.radius_m.powi(4) / 2.0;
        let [ax, ay] = params.base_tilt_rad;
        let rx = nalgebra::Rotation3::from_axis_angle(&Vector3::x_axis(), ax);
        let ry = nalgebra::Rotation3::from_axis_angle(&Vector3::y_axis(), ay);
        let base_rotation = (ry * rx).into_inner();
        let holes = params.tendon_angles_rad.map(|a| {
            Vector3::new(
                params.tendon_offset_m * a.cos(),
                params.tendon_offset_m * a.sin(),
                0.0,
            )
        });
        let g = Vector3::from(params.gravity_unit) * params.gravity_m_per_s2;
        let h = params.length_m / n as f64;
        let straight = FrictionState {
            s: vec![[0.0; 3]; n],
            distal_m: (0..n).map(|k| [h * (n - k) as f64; 3]).collect(),
        };
        let force_scale_n = ei / (params.length_m * params.length_m);
        let moment_scale_nm = ei / params.length_m;
        let mut rod = Self {
            k_inv: [1.0 / ei, 1.0 / ei, 1.0 / gj],
            base_rotation,
            holes,
            gravity: g,
            guess: DVector::zeros(6 * n),
            jacobian: None,
            committed: straight.clone(),
            trial: straight,
            force_scale_n,
            moment_scale_nm,
            last: None,
            last_input: None,
            params,
        };
        rod.params.segments = n;
        rod
    }

    /// The parameters.
    pub fn params(&self) -> &DiskRodParams {
        &self.params
    }

    /// The shape of the last successful solve.
    pub fn last_shape(&self) -> Option<&DiskShape> {
        self.last.as_ref()
    }

    /// Makes the friction state of the last successful solve the rod's state (call once per
    /// time step, after the step's solve).
    pub fn commit(&mut self) {
        self.committed = self.trial.clone();
    }

    /// Forgets the friction history (every hole neutral, as after tapping the robot).
    pub fn reset_friction(&mut self) {
        let n = self.params.segments;
        let h = self.params.length_m / n as f64;
        self.committed = FrictionState {
            s: vec![[0.0; 3]; n],
            distal_m: (0..n).map(|k| [h * (n - k) as f64; 3]).collect(),
        };
        self.trial = self.committed.clone();
    }

    /// Integrates one segment from (p, R, n, m) over `h`; returns the end state.
    fn segment(
        &self,
        p: Vector3<f64>,
        r: Matrix3<f64>,
        n: Vector3<f64>,
        m: Vector3<f64>,
        h: f64,
    ) -> (Vector3<f64>, Matrix3<f64>, Vector3<f64>, Vector3<f64>) {
        let steps = self.params.steps_per_segment.max(1);
        let ds = h / steps as f64;
        let w = self.gravity * (self.params.backbone_mass_kg / self.params.length_m);
        let k = self.k_inv;
        let f = |r: &Matrix3<f64>, n: &Vector3<f64>, m: &Vector3<f64>| {
            let ml = r.transpose() * m;
            let u = Vector3::new(k[0] * ml.x, k[1] * ml.y, k[2] * ml.z);
            let e3 = r.column(2).into_owned();
            (e3, skew_mul(r, &u), -w, -e3.cross(n))
        };
        let (mut p, mut r, mut n, mut m) = (p, r, n, m);
        for _ in 0..steps {
            let (p1, r1, n1, m1) = f(&r, &n, &m);
            let h2 = 0.5 * ds;
            let (p2, r2, n2, m2) = f(&(r + r1 * h2), &(n + n1 * h2), &(m + m1 * h2));
            let (p3, r3, n3, m3) = f(&(r + r2 * h2), &(n + n2 * h2), &(m + m2 * h2));
            let (p4, r4, n4, m4) = f(&(r + r3 * ds), &(n + n3 * ds), &(m + m3 * ds));
            let c = ds / 6.0;
            p += (p1 + p2 * 2.0 + p3 * 2.0 + p4) * c;
            r += (r1 + r2 * 2.0 + r3 * 2.0 + r4) * c;
            n += (n1 + n2 * 2.0 + n3 * 2.0 + n4) * c;
            m += (m1 + m2 * 2.0 + m3 * 2.0 + m4) * c;
        }
        // Re-orthonormalise (RK4 drifts off SO(3) slowly).
        let svd = r.svd(true, true);
        if let (Some(u), Some(v_t)) = (svd.u, svd.v_t) {
            r = u * v_t;
        }
        (p, r, n, m)
    }

    /// One shot from the scaled unknowns `x`.
    fn shoot(&self, x: &DVector<f64>, base_tensions_n: [f64; 3], load_kg: f64) -> Shot {
        let nseg = self.params.segments;
        let h = self.params.length_m / nseg as f64;
        let (fs, ms) = (self.force_scale_n, self.moment_scale_nm);
        let mut positions = Vec::with_capacity(nseg + 1);
        let mut rotations = Vec::with_capacity(nseg + 1);
        let mut n_end = Vec::with_capacity(nseg);
        let mut m_end = Vec::with_capacity(nseg);
        let mut p = Vector3::zeros();
        let mut r = self.base_rotation;
        positions.push(p);
        rotations.push(r);
        for k in 0..nseg {
            let n0 = Vector3::new(x[6 * k], x[6 * k + 1], x[6 * k + 2]) * fs;
            let m0 = Vector3::new(x[6 * k + 3], x[6 * k + 4], x[6 * k + 5]) * ms;
            let (p1, r1, n1, m1) = self.segment(p, r, n0, m0, h);
            p = p1;
            r = r1;
            positions.push(p);
            rotations.push(r);
            n_end.push(n1);
            m_end.push(m1);
        }
        // Holes, chords (chord j runs from disk j−1 to disk j, j = 1 … N).
        let mut hole = vec![[Vector3::zeros(); 3]; nseg + 1];
        for k in 0..=nseg {
            for i in 0..3 {
                hole[k][i] = positions[k] + rotations[k] * self.holes[i];
            }
        }
        let mut unit = vec![[Vector3::zeros(); 3]; nseg + 1];
        let mut len = vec![[0.0; 3]; nseg + 1];
        for i in 0..3 {
            unit[0][i] = rotations[0].column(2).into_owned();
            for j in 1..=nseg {
                let c = hole[j][i] - hole[j - 1][i];
                let l = c.norm();
                len[j][i] = l;
                unit[j][i] = if l > 0.0 { c / l } else { unit[j - 1][i] };
            }
        }
        // Friction and tensions: tension[j] is the tension in chord j.
        let mut friction = FrictionState {
            s: vec![[0.0; 3]; nseg],
            distal_m: vec![[0.0; 3]; nseg],
        };
        let mut tension = vec![[0.0; 3]; nseg + 1];
        let mut tendon_lengths_m = [0.0; 3];
        let mu = self.params.capstan_mu;
        let d = self.params.presliding_m;
        for i in 0..3 {
            let mut distal = 0.0;
            for j in (1..=nseg).rev() {
                distal += len[j][i];
                friction.distal_m[j - 1][i] = distal;
            }
            tendon_lengths_m[i] = distal;
            let mut t = base_tensions_n[i].max(0.0);
            tension[0][i] = t;
            for k in 0..nseg {
                let x = self.committed.distal_m[k][i] - friction.distal_m[k][i];
                let s = dahl(self.committed.s[k][i], x, d);
                friction.s[k][i] = s;
                let theta = angle(&unit[k][i], &unit[k + 1][i]);
                t *= (-mu * theta * s).exp();
                tension[k + 1][i] = t;
            }
        }
        // Disk balances.
        let mut residual = DVector::zeros(6 * nseg);
        for k in 1..=nseg {
            let mass = if k == nseg {
                self.params.tip_mass_kg + load_kg
            } else {
                self.params.disk_mass_kg
            };
            let mut force = self.gravity * mass;
            let mut moment = Vector3::zeros();
            for i in 0..3 {
                let mut fi = -unit[k][i] * tension[k][i];
                if k < nseg {
                    fi += unit[k + 1][i] * tension[k + 1][i];
                }
                force += fi;
                moment += (hole[k][i] - positions[k]).cross(&fi);
            }
            let (n_next, m_next) = if k < nseg {
                (
                    Vector3::new(x[6 * k], x[6 * k + 1], x[6 * k + 2]) * fs,
                    Vector3::new(x[6 * k + 3], x[6 * k + 4], x[6 * k + 5]) * ms,
                )
            } else {
                (Vector3::zeros(), Vector3::zeros())
            };
            let rn = (n_next - n_end[k - 1] + force) / fs;
            let rm = (m_next - m_end[k - 1] + moment) / ms;
            let o = 6 * (k - 1);
            for a in 0..3 {
                residual[o + a] = rn[a];
                residual[o + 3 + a] = rm[a];
            }
        }
        let tip_tensions_n = tension[nseg];
        Shot {
            residual,
            positions,
            rotations,
            friction,
            tendon_lengths_m,
            tip_tensions_n,
        }
    }

    fn jacobian_at(
        &self,
        x: &DVector<f64>,
        r0: &DVector<f64>,
        tensions: [f64; 3],
        load_kg: f64,
    ) -> DMatrix<f64> {
        let n = x.len();
        let mut j = DMatrix::zeros(n, n);
        let eps = 1e-7;
        let mut xp = x.clone();
        for c in 0..n {
            let old = xp[c];
            xp[c] = old + eps;
            let rp = self.shoot(&xp, tensions, load_kg).residual;
            xp[c] = old;
            j.set_column(c, &((rp - r0) / eps));
        }
        j
    }

    /// Newton from `self.guess`; leaves the answer in `self.guess`. `careful` is the fallback's
    /// Newton: a fresh Jacobian every iteration and a step accepted when it lowers the sum of
    /// squares (always a descent direction of Newton's step), halved up to 30 times, where the
    /// fast path keeps its Jacobian and needs the largest residual to fall within 8 halvings.
    fn newton(
        &mut self,
        tensions: [f64; 3],
        load_kg: f64,
        max_iterations: u32,
        careful: bool,
    ) -> Result<(Shot, u32), DiskRodError> {
        let tol = RESIDUAL_TOLERANCE;
        let mut x = self.guess.clone();
        let mut shot = self.shoot(&x, tensions, load_kg);
        let mut norm = shot.residual.amax();
        if !norm.is_finite() {
            return Err(DiskRodError::NonFinite);
        }
        let mut iterations = 0;
        let mut fresh = false;
        while norm > tol {
            if iterations >= max_iterations {
                return Err(DiskRodError::NoConvergence {
                    residual: norm,
                    iterations,
                });
            }
            iterations += 1;
            if careful && !fresh {
                self.jacobian = None;
            }
            if self.jacobian.is_none() {
                let j = self.jacobian_at(&x, &shot.residual, tensions, load_kg);
                self.jacobian = Some(j.lu());
                fresh = true;
            }
            let Some(step) = self
                .jacobian
                .as_ref()
                .and_then(|lu| lu.solve(&shot.residual))
            else {
                self.jacobian = None;
                if fresh {
                    return Err(DiskRodError::NonFinite);
                }
                continue;
            };
            // Backtracking on the residual norm.
            let mut alpha = 1.0;
            let mut accepted = None;
            let halvings = if careful { 30 } else { 8 };
            let squares = shot.residual.norm_squared();
            for _ in 0..halvings {
                let xt = &x - &step * alpha;
                let st = self.shoot(&xt, tensions, load_kg);
                let nt = st.residual.amax();
                let better = if careful {
                    st.residual.norm_squared() < squares
                } else {
                    nt < norm
                };
                if nt.is_finite() && better {
                    accepted = Some((xt, st, nt));
                    break;
                }
                alpha *= 0.5;
            }
            match accepted {
                Some((xt, st, nt)) => {
                    let ratio = nt / norm;
                    x = xt;
                    shot = st;
                    norm = nt;
                    // A stale Jacobian that converges slowly is refreshed.
                    if ratio > 0.5 && !fresh {
                        self.jacobian = None;
                    }
                    fresh = false;
                }
                None => {
                    if norm < ACCEPTED_RESIDUAL {
                        // At round-off: no step decreases the residual any more.
                        break;
                    }
                    if fresh {
                        return Err(DiskRodError::NoConvergence {
                            residual: norm,
                            iterations,
                        });
                    }
                    self.jacobian = None;
                }
            }
        }
        self.guess = x;
        Ok((shot, iterations))
    }

    /// The fallback when both the warm-started Newton and the continuation from the straight
    /// rod fail (states after a large jump with friction, lopsided tensions under load): the
    /// careful Newton from the warm start, then continuation from the last solved tensions
    /// and load to these (the path the robot itself takes between two steps), then
    /// continuation from the straight rod, both with the careful Newton in growing numbers of
    /// steps. None when every one fails. It runs only where the fast path failed, so every
    /// state the fast path solves keeps its answer to the bit.
    fn rescue(
        &mut self,
        tensions: [f64; 3],
        load_kg: f64,
        warm: &DVector<f64>,
    ) -> Option<(Shot, u32)> {
        self.guess = warm.clone();
        self.jacobian = None;
        if let Ok(r) = self.newton(tensions, load_kg, 60, true) {
            return Some(r);
        }
        let straight = ([0.0; 3], 0.0);
        let starts = [
            self.last_input.map(|input| (input, warm.clone())),
            Some((straight, DVector::zeros(warm.len()))),
        ];
        for (from, guess) in starts.into_iter().flatten() {
            for steps in [4u32, 16, 64] {
                self.guess = guess.clone();
                self.jacobian = None;
                let mut ok = None;
                for k in 1..=steps {
                    let a = f64::from(k) / f64::from(steps);
                    let t = [0, 1, 2].map(|i| from.0[i] + a * (tensions[i] - from.0[i]));
                    let load = from.1 + a * (load_kg - from.1);
                    match self.newton(t, load, 60, true) {
                        Ok(r) => ok = Some(r),
                        Err(_) => {
                            ok = None;
                            break;
                        }
                    }
                }
                if ok.is_some() {
                    return ok;
                }
            }
        }
        None
    }

    /// Solves the rod for the tensions entering the base holes and a carried load, warm-
    /// started from the last answer (continuation from it when Newton fails directly, and
    /// the careful fallbacks of `rescue` when that fails too).
    pub fn solve(
        &mut self,
        base_tensions_n: [f64; 3],
        load_kg: f64,
    ) -> Result<DiskShape, DiskRodError> {
        let saved = self.guess.clone();
        let result = match self.newton(base_tensions_n, load_kg, 40, false) {
            Ok(r) => Ok(r),
            Err(first) => {
                // Continuation from the straight, unloaded rod in growing steps.
                self.guess = DVector::zeros(saved.len());
                self.jacobian = None;
                let mut out = Err(first);
                for steps in [4u32, 16, 64] {
                    self.guess = DVector::zeros(saved.len());
                    self.jacobian = None;
                    let mut ok = None;
                    for k in 1..=steps {
                        let a = f64::from(k) / f64::from(steps);
                        match self.newton(base_tensions_n.map(|t| t * a), load_kg * a, 40, false) {
                            Ok(r) => ok = Some(r),
                            Err(_) => {
                                ok = None;
                                break;
                            }
                        }
                    }
                    if let Some(r) = ok {
                        out = Ok(r);
                        break;
                    }
                }
                match out {
                    Ok(r) => Ok(r),
                    Err(e) => self.rescue(base_tensions_n, load_kg, &saved).ok_or(e),
                }
            }
        };
        let (shot, iterations) = match result {
            Ok(r) => r,
            Err(e) => {
                self.guess = saved;
                self.jacobian = None;
                return Err(e);
            }
        };
        let tip = shot.positions[self.params.segments];
        let t0 = shot.rotations[0].column(2).into_owned();
        let t1 = shot.rotations[self.params.segments].column(2).into_owned();
        self.trial = shot.friction;
        let shape = DiskShape {
            disks_m: shot.positions.iter().map(|p| [p.x, p.y, p.z]).collect(),
            tip_m: [tip.x, tip.y, tip.z],
            tendon_lengths_m: shot.tendon_lengths_m,
            bend_angle_rad: angle(&t0, &t1),
            tip_tensions_n: shot.tip_tensions_n,
            iterations,
            residual: shot.residual.amax(),
        };
        self.last = Some(shape.clone());
        self.last_input = Some((base_tensions_n, load_kg));
        Ok(shape)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    pub(crate) fn paper(segments: usize) -> DiskRodParams {
        DiskRodParams {
            length_m: 0.12,
            radius_m: 0.4e-3,
            youngs_modulus_pa: 77.59e9,
            poisson_ratio: 0.33,
            backbone_mass_kg: 0.0,
            segments,
            disk_mass_kg: 0.0,
            tip_mass_kg: 0.0,
            tendon_offset_m: 8e-3,
            tendon_angles_rad: [
                0.0,
                2.0 * core::f64::consts::FRAC_PI_3,
                4.0 * core::f64::consts::FRAC_PI_3,
            ],
            base_tilt_rad: [0.0; 2],
            gravity_unit: [0.0, 0.0, 1.0],
            gravity_m_per_s2: 9.81,
            capstan_mu: 0.0,
            presliding_m: 5e-5,
            steps_per_segment: 4,
        }
    }

    #[test]
    fn dahl_is_continuous_and_saturates() {
        assert!((dahl(0.3, 0.0, 1e-4) - 0.3).abs() < 1e-15);
        assert!((dahl(0.3, -1e-12, 1e-4) - 0.3).abs() < 1e-7);
        assert!((dahl(0.3, 1e-2, 1e-4) - 1.0).abs() < 1e-12);
        assert!((dahl(0.3, -1e-2, 1e-4) + 1.0).abs() < 1e-12);
    }

    #[test]
    fn straight_rod_without_load_stays_straight() {
        let mut rod = DiskRod::new(paper(8));
        let s = rod.solve([0.0; 3], 0.0).unwrap();
        assert!((s.tip_m[2] - 0.12).abs() < 1e-12, "{:?}", s.tip_m);
    }

    #[test]
    fn pulling_tendon_one_bends_toward_plus_x_and_shortens_it() {
        let mut rod = DiskRod::new(paper(8));
        let s = rod.solve([2.0, 0.0, 0.0], 0.0).unwrap();
        assert!(
            s.tip_m[0] > 0.03 && s.tip_m[1].abs() < 1e-9,
            "{:?}",
            s.tip_m
        );
        assert!(s.tendon_lengths_m[0] < 0.115, "{:?}", s.tendon_lengths_m);
        assert!(s.tendon_lengths_m[1] > 0.12);
    }
}
