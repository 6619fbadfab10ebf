//! Inverse kinematics: a target tip position → the tendon tensions that produce it.
//!
//! Unknowns: the base moment m(0) and the section-frame tendon moment (Mx, My), five in all,
//! made dimensionless with EI/L. Each iteration solves the equality-constrained Gauss–Newton
//! step
//!
//! ```text
//! min |Je δ + e|²  subject to  Jc δ = −c
//! ```
//!
//! where c is the tip boundary residual (equilibrium, 3 rows) and e the tip error (2 rows for
//! an XY target, 3 for XYZ). For a reachable XY target this is Newton's method on the square
//! 5×5 system; for an XYZ target, or an XY target beyond the workspace, it converges to the
//! nearest reachable point. Steps are limited and backtracked, so a cold start from the
//! straight rod follows the branch connected to it (the smaller bend).

use crate::allocate::allocate;
use crate::guess::{Guess, IkGuess, J6, V5, check_finite3, continuation};
use crate::newton::{BaseMomentGuess, solve_base_moment};
use crate::rod::{BACKBONE_POINTS, Shot, ShotEnd};
use crate::{Error, Gravity, Robot, TendonMotion};
use nalgebra::{SMatrix, SVector};

/// Distance below which a target counts as reached.
pub const REACH_TOLERANCE_M: f64 = 1e-6;
const FD_STEP: f64 = 1e-7;
const MAX_STEP: f64 = 0.5;

/// A target tip position in the base frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Target {
    /// An XY position; z follows from the reachable surface.
    Xy([f64; 2]),
    /// A full 3D position; answered with the nearest reachable point and its distance.
    Xyz([f64; 3]),
}

/// One inverse-kinematics case.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IkInput {
    /// Where the tip should go.
    pub target: Target,
    /// Carried mass at the tip.
    pub load_kg: f64,
    /// Gravity in the base frame.
    pub gravity: Gravity,
    /// Tension added to all three tendons.
    pub pretension_n: f64,
}

impl IkInput {
    /// An XY target with no load, the hanging robot and no pretension.
    pub fn xy(x_m: f64, y_m: f64) -> Self {
        IkInput {
            target: Target::Xy([x_m, y_m]),
            load_kg: 0.0,
            gravity: Gravity::HANGING,
            pretension_n: 0.0,
        }
    }
}

/// The answer of the inverse kinematics.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IkSolution {
    /// Load-cell tensions for every tendon pulling in: the [`IkSolution::effective_tensions_n`]
    /// with the friction of a pulling tendon undone. A caller that knows a tendon pays out
    /// (or turns over) uses [`IkSolution::load_cell_tensions_n`] instead.
    pub tensions_n: [f64; 3],
    /// Tensions the tendons carry past the friction, at the tip. With [`crate::Friction::Capstan`]
    /// (and none) the allocation of `moment_nm` plus the pretension; with
    /// [`crate::Friction::Distributed`] (where `moment_nm` and the pretension are the base's)
    /// the load-cell tensions times e^(−μψ(L)).
    pub effective_tensions_n: [f64; 3],
    /// The angle the tendon friction acts over, rad: the bend angle φ in the paper's form,
    /// ψ(L) (the angle turned through along the rod) in the distributed form.
    pub friction_angle_rad: f64,
    /// The friction coefficient the solution was made with.
    pub friction_mu: f64,
    /// Section-frame tendon moment (Mx, My) that reaches the tip.
    pub moment_nm: [f64; 2],
    /// Tip position reached (the target, or the nearest reachable point).
    pub tip_position_m: [f64; 3],
    /// Tip orientation, row-major.
    pub tip_rotation: [[f64; 3]; 3],
    /// Backbone from base to tip.
    pub backbone_m: [[f64; 3]; BACKBONE_POINTS],
    /// True when the target is reached within [`REACH_TOLERANCE_M`] with tensions in range.
    pub reachable: bool,
    /// True when a tension would exceed the spring's limit.
    pub tension_limited: bool,
    /// Distance from the target to the tip position reached.
    pub distance_m: f64,
    /// Angle between base and tip tangents.
    pub bend_angle_rad: f64,
    /// Path length of each tendon inside the robot, base to tip, at the solution (as
    /// [`crate::FkSolution::tendon_lengths_m`]).
    pub tendon_lengths_m: [f64; 3],
    /// Final dimensionless equilibrium residual.
    pub residual: f64,
    /// Iterations spent.
    pub iterations: u32,
}

impl IkSolution {
    /// Load-cell tensions for a friction state per tendon, `direction` in [−1, 1]: +1
    /// pulling in (the load cell must read T·e^(μφ)), −1 paying out (T·e^(−μφ)), values
    /// between for a tendon turning over; T the effective tension.
    pub fn load_cell_tensions_n(&self, direction: [f64; 3]) -> [f64; 3] {
        let mu_phi = self.friction_mu * self.friction_angle_rad;
        core::array::from_fn(|i| {
            let d = if direction[i].is_nan() {
                1.0
            } else {
                direction[i].clamp(-1.0, 1.0)
            };
            self.effective_tensions_n[i] * libm::exp(mu_phi * d)
        })
    }

    /// This solution if the target was reached, else the reason as an error
    /// ([`Error::TargetUnreachable`] or [`Error::TensionOutOfRange`]).
    pub fn require_reachable(self, max_tension_n: f64) -> Result<Self, Error> {
        if self.distance_m > REACH_TOLERANCE_M {
            return Err(Error::TargetUnreachable {
                distance_m: self.distance_m,
            });
        }
        for (index, &t) in self.tensions_n.iter().enumerate() {
            if t > max_tension_n {
                return Err(Error::TensionOutOfRange {
                    index,
                    tension_n: t,
                    max_n: max_tension_n,
                });
            }
        }
        Ok(self)
    }
}

struct Eval {
    end: ShotEnd,
    /// [c (3); p/L (3)]
    out: SVector<f64, 6>,
}

impl Robot {
    /// Inverse kinematics for `input`, warm-started from `guess` (and leaving its answer
    /// there for the next call). Friction is undone for every tendon pulling in.
    ///
    /// When the solve fails from the guess (a heavy load, from a cold start), the load is
    /// approached by continuation from zero in steps, each warm-started from the last.
    pub fn inverse(&self, input: &IkInput, guess: &mut Guess) -> Result<IkSolution, Error> {
        let first = match self.inverse_from(input, guess) {
            Ok(sol) => return Ok(sol),
            Err(e @ (Error::NotConverged { .. } | Error::SingularJacobian)) => e,
            Err(e) => return Err(e),
        };
        if input.load_kg <= 0.0 {
            return Err(first);
        }
        continuation(first, 0, guess, |f, g| {
            let scaled = IkInput {
                load_kg: input.load_kg * f,
                ..*input
            };
            self.inverse_from(&scaled, g)
        })
    }

    /// One solve from `guess`, without continuation.
    fn inverse_from(&self, input: &IkInput, guess: &mut Guess) -> Result<IkSolution, Error> {
        let motion = [TendonMotion::PullIn; 3];
        self.validate()?;
        self.check_load(input.load_kg)?;
        if !input.pretension_n.is_finite() {
            return Err(Error::NonFinite { what: "pretension" });
        }
        let (target, rows) = match input.target {
            Target::Xy(t) => {
                check_finite3(&t, "target")?;
                ([t[0], t[1], 0.0], 2)
            }
            Target::Xyz(t) => {
                check_finite3(&t, "target")?;
                (t, 3)
            }
        };
        let shot = Shot::new(
            self,
            input.load_kg + self.tip_mass_offset_kg,
            input.gravity.vector_m_per_s2(),
        );
        let scale = shot.moment_scale_nm();
        let len = shot.length_m;
        let eval = |x: &V5, bb: Option<&mut [[f64; 3]; BACKBONE_POINTS]>| -> Eval {
            let m0 = [x[0] * scale, x[1] * scale, x[2] * scale];
            let mt = [x[3] * scale, x[4] * scale, 0.0];
            let end = shot.run(m0, mt, bb);
            let c = end.boundary_residual_nm(&shot, mt);
            let p = end.position_m;
            let out = SVector::<f64, 6>::new(
                c[0] / scale,
                c[1] / scale,
                c[2] / scale,
                p[0] / len,
                p[1] / len,
                p[2] / len,
            );
            Eval { end, out }
        };
        let tgt = [target[0] / len, target[1] / len, target[2] / len];
        let split = |o: &SVector<f64, 6>| -> (f64, f64, [f64; 3]) {
            let c2 = o[0] * o[0] + o[1] * o[1] + o[2] * o[2];
            let mut e = [0.0; 3];
            let mut e2 = 0.0;
            for r in 0..rows {
                e[r] = o[3 + r] - tgt[r];
                e2 += e[r] * e[r];
            }
            (libm::sqrt(c2), e2, e)
        };
        let fd = |x: &V5, base: &SVector<f64, 6>| -> J6 {
            let mut j = J6::zeros();
            for c in 0..5 {
                let mut xp = *x;
                xp[c] += FD_STEP;
                let o = eval(&xp, None).out;
                j.set_column(c, &((o - base) / FD_STEP));
            }
            j
        };

        let (mut x, mut jac) = match guess.ik {
            Some(g) if g.x.iter().all(|v| v.is_finite()) => (g.x, g.jacobian),
            _ => (cold_start(&shot, target), None),
        };
        let tol = self.solver.tolerance;
        let max_it = self.solver.max_iterations.max(1) * 2;
        let mut backbone = [[0.0; 3]; BACKBONE_POINTS];
        let mut trial = [[0.0; 3]; BACKBONE_POINTS];
        let mut cur = eval(&x, Some(&mut backbone));
        let (mut cn, mut e2, mut e) = split(&cur.out);
        let merit = |cn: f64, e2: f64| e2 + 1e2 * cn * cn + cn;
        let mut iterations = 0;
        let mut fresh = false;
        let mut lambda = 0.0_f64;
        let mut stall = 0;
        loop {
            if !(cn.is_finite() && e2.is_finite()) {
                guess.ik = None;
                return Err(Error::NotConverged {
                    residual: cn,
                    iterations,
                });
            }
            if cn <= tol && libm::sqrt(e2) <= tol {
                break;
            }
            if iterations >= max_it {
                break; // the polish below restores equilibrium, or reports why it cannot
            }
            iterations += 1;
            let j = match jac {
                Some(j) => j,
                None => {
                    fresh = true;
                    fd(&x, &cur.out)
                }
            };
            let Some(dx) = kkt_step(&j, &cur.out, &e, rows, lambda) else {
                if fresh {
                    if lambda == 0.0 {
                        lambda = 1e-9;
                        continue;
                    }
                    guess.ik = None;
                    return Err(Error::SingularJacobian);
                }
                jac = None;
                continue;
            };
            let dn = dx.norm();
            let mut alpha = if dn > MAX_STEP { MAX_STEP / dn } else { 1.0 };
            let m_now = merit(cn, e2);
            let mut accepted = None;
            for _ in 0..30 {
                let xn = x + dx * alpha;
                let ev = eval(&xn, Some(&mut trial));
                let (c1, e21, e1) = split(&ev.out);
                let m1 = merit(c1, e21);
                if m1.is_finite() && m1 < m_now {
                    accepted = Some((xn, ev, c1, e21, e1));
                    break;
                }
                alpha *= 0.5;
            }
            let Some((xn, ev, c1, e21, e1)) = accepted else {
                if fresh {
                    if lambda < 1e3 {
                        lambda = if lambda == 0.0 { 1e-6 } else { lambda * 10.0 };
                        continue;
                    }
                    break; // no further descent: the nearest reachable point
                }
                jac = None;
                continue;
            };
            let step = xn - x;
            let dout = ev.out - cur.out;
            let denom = step.dot(&step);
            let mut jn = j;
            if denom > 0.0 {
                jn += (dout - j * step) * step.transpose() / denom;
            }
            jac = Some(jn);
            fresh = false;
            let gain = m_now - merit(c1, e21);
            if gain <= 1e-10 * m_now || step.norm() < 1e-12 {
                stall += 1;
            } else {
                stall = 0;
            }
            x = xn;
            cur = ev;
            cn = c1;
            e2 = e21;
            e = e1;
            core::mem::swap(&mut backbone, &mut trial);
            if stall >= 4 {
                break; // stationary: the nearest reachable point
            }
        }
        let mut end = cur.end;
        if cn > tol {
            // Off the surface (nearest point): restore equilibrium exactly at this moment.
            let mut base = BaseMomentGuess {
                x: nalgebra::Vector3::new(x[0], x[1], x[2]),
                jacobian: None,
            };
            let mt = [x[3] * scale, x[4] * scale, 0.0];
            let solved = solve_base_moment(
                &shot,
                mt,
                &mut base,
                tol,
                self.solver.max_iterations,
                &mut backbone,
            )?;
            x[0] = base.x[0];
            x[1] = base.x[1];
            x[2] = base.x[2];
            end = solved.end;
            cn = solved.residual;
            jac = None;
        }
        guess.ik = Some(IkGuess { x, jacobian: jac });

        let tip = end.position_m;
        let dz = if rows == 3 { tip[2] - target[2] } else { 0.0 };
        let distance_m = libm::sqrt(
            (tip[0] - target[0]) * (tip[0] - target[0])
                + (tip[1] - target[1]) * (tip[1] - target[1])
                + dz * dz,
        );
        let moment_nm = [x[3] * scale, x[4] * scale];
        let phi = end.bend_angle_rad();
        let effective = allocate(&self.tendons, moment_nm, input.pretension_n.max(0.0))?;
        if input.pretension_n < 0.0 {
            return Err(Error::InvalidParameter {
                name: "pretension_n",
                value: input.pretension_n,
            });
        }
        // Whole-rod friction: the allocation is the tip's tension, the load cell reads more.
        // Distributed: the unknown moment is the base's, so the allocation is the load cell's
        // and the tip sees e^(−μψ(L)) of it.
        let (tensions_n, effective, friction_angle) = if self.friction.is_distributed() {
            let psi = end.friction_angle_rad;
            let tip = effective.map(|t| t * self.friction.factor(TendonMotion::PullIn, psi));
            (effective, tip, psi)
        } else {
            let mut tensions_n = effective;
            for (t, m) in tensions_n.iter_mut().zip(motion) {
                *t /= self.friction.factor(m, phi);
            }
            (tensions_n, effective, phi)
        };
        let tension_limited = tensions_n.iter().any(|&t| t > self.max_tension_n);
        guess.bend_angle_rad = phi;
        Ok(IkSolution {
            tensions_n,
            effective_tensions_n: effective,
            friction_angle_rad: friction_angle,
            friction_mu: self.friction.mu(),
            moment_nm,
            tip_position_m: tip,
            tip_rotation: end.rotation,
            tendon_lengths_m: end.tendon_lengths_m,
            backbone_m: backbone,
            reachable: distance_m <= REACH_TOLERANCE_M && !tension_limited,
            tension_limited,
            distance_m,
            bend_angle_rad: phi,
            residual: cn,
            iterations,
        })
    }
}

/// A cold start from the constant-curvature arc through the target's XY: the bend θ with
/// lateral reach L(1 − cos θ)/θ = r, toward the target's azimuth ψ, so M·L/EI = θ·(−sin ψ,
/// cos ψ); the base moment of the weights with the rod taken straight from base to tip. It
/// saves the first Newton steps out of the straight rod and stays on the smaller-bend branch.
fn cold_start(shot: &Shot, target: [f64; 3]) -> V5 {
    let len = shot.length_m;
    let r = libm::hypot(target[0], target[1]);
    if r.is_nan() || r <= 0.0 {
        return V5::zeros();
    }
    // Greatest reach of an arc: θ ≈ 2.33 rad, r/L ≈ 0.7246.
    const THETA_MAX: f64 = 2.33;
    let rho = (r / len).min(0.72);
    let mut theta = 2.0 * rho;
    for _ in 0..8 {
        let (sn, cs) = (libm::sin(theta), libm::cos(theta));
        let f = (1.0 - cs) / theta - rho;
        let df = sn / theta - (1.0 - cs) / (theta * theta);
        if df.abs() < 1e-12 {
            break;
        }
        theta = (theta - f / df).clamp(1e-9, THETA_MAX);
    }
    let psi = libm::atan2(target[1], target[0]);
    let (sp, cp) = (libm::sin(psi), libm::cos(psi));
    let reach = len * (1.0 - libm::cos(theta)) / theta;
    let tip = [reach * cp, reach * sp, len * libm::sin(theta) / theta];
    let load: [f64; 3] =
        core::array::from_fn(|a| shot.weight_per_length[a] * len * 0.5 + shot.tip_force[a]);
    let m0 = [
        tip[1] * load[2] - tip[2] * load[1],
        tip[2] * load[0] - tip[0] * load[2],
        tip[0] * load[1] - tip[1] * load[0],
    ];
    let scale = shot.moment_scale_nm();
    V5::new(
        m0[0] / scale,
        m0[1] / scale,
        m0[2] / scale,
        -theta * sp,
        theta * cp,
    )
}

/// Solves the KKT system of the constrained Gauss–Newton step. For an XY target without
/// damping that is plain Newton on the square system [Jc; Je] δ = −[c; e].
fn kkt_step(j: &J6, out: &SVector<f64, 6>, e: &[f64; 3], rows: usize, lambda: f64) -> Option<V5> {
    if rows == 2 && lambda == 0.0 {
        let a = j.fixed_rows::<5>(0).into_owned();
        let b = V5::new(-out[0], -out[1], -out[2], -e[0], -e[1]);
        let dx = a.lu().solve(&b)?;
        return dx.iter().all(|v| v.is_finite()).then_some(dx);
    }
    let mut k = SMatrix::<f64, 8, 8>::zeros();
    let mut rhs = SVector::<f64, 8>::zeros();
    // H = Jeᵀ Je + λ I, g = Jeᵀ e
    for a in 0..5 {
        for b in 0..5 {
            let mut h = 0.0;
            for r in 0..rows {
                h += j[(3 + r, a)] * j[(3 + r, b)];
            }
            k[(a, b)] = h;
        }
        k[(a, a)] += lambda;
        let mut g = 0.0;
        for r in 0..rows {
            g += j[(3 + r, a)] * e[r];
        }
        rhs[a] = -g;
    }
    for c in 0..3 {
        for a in 0..5 {
            k[(5 + c, a)] = j[(c, a)];
            k[(a, 5 + c)] = j[(c, a)];
        }
        rhs[5 + c] = -out[c];
    }
    let sol = k.lu().solve(&rhs)?;
    let dx = V5::new(sol[0], sol[1], sol[2], sol[3], sol[4]);
    if dx.iter().all(|v| v.is_finite()) {
        Some(dx)
    } else {
        None
    }
}
