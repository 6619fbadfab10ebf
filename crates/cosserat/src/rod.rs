//! The rod's equations and their fixed-step Runge–Kutta integration (one "shot").
//!
//! State along s: position p (3), orientation as a unit quaternion q (4, body to base), the
//! internal moment m of the external loads in the base frame (3), and the curvature integrals
//! ∫ux, ∫uy, ∫uz² that give the tendon paths (3). The internal force is known in closed form, n(s) = (w + ρA(L − s))·g·ĝ.

use crate::{Robot, TendonModel};

/// Integration steps per shot (fixed at compile time). RK4 with 16 steps keeps the tip of a
/// 2 rad arc within 6e-8 m (5e-7 of L) of the exact circle; the error falls as the fourth
/// power of the step (see the `rk4_converges_at_fourth_order` test).
pub const STEPS: usize = 16;
/// Number of backbone samples returned by the solvers: the base, then one per step.
pub const BACKBONE_POINTS: usize = STEPS + 1;

/// 13 states of the rod, then the friction angle ψ and the tension factors e^(−μψ), e^(μψ).
const N: usize = 16;
type State = [f64; N];

/// Constants of one shot, precomputed from the robot and the load case.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Shot {
    pub length_m: f64,
    /// 1/EI, 1/EI, 1/GJ.
    pub k_inv: [f64; 3],
    /// ρA·g·ĝ, weight per unit length (N/m) as a vector.
    pub weight_per_length: [f64; 3],
    /// tip mass · g·ĝ (N).
    pub tip_force: [f64; 3],
    pub tendon_xy_m: [[f64; 2]; 3],
    pub tip_moment_model: bool,
    /// μ of [`crate::Friction::Distributed`] (0 otherwise).
    pub distributed_mu: f64,
    /// True with distributed friction: `mt` of a shot is the base-side section moment of the
    /// tendons pulling in (scaled by e^(−μψ(s)) along the rod) and `pay_out_mt` that of the
    /// tendons paying out (scaled by e^(μψ(s))).
    pub distributed: bool,
    /// Base-side section moment of the tendons paying out (distributed friction only).
    pub pay_out_mt: [f64; 3],
}

impl Shot {
    pub fn new(robot: &Robot, tip_mass_kg: f64, gravity_m_per_s2: [f64; 3]) -> Self {
        let ei = robot.rod.bending_stiffness_nm2();
        let gj = robot.rod.torsional_stiffness_nm2();
        let rho_a = robot.rod.mass_per_length_kg_per_m();
        Shot {
            length_m: robot.rod.length_m,
            k_inv: [1.0 / ei, 1.0 / ei, 1.0 / gj],
            weight_per_length: gravity_m_per_s2.map(|g| g * rho_a),
            tip_force: gravity_m_per_s2.map(|g| g * tip_mass_kg),
            tendon_xy_m: [
                robot.tendons.position_m(0),
                robot.tendons.position_m(1),
                robot.tendons.position_m(2),
            ],
            tip_moment_model: robot.tendon_model == TendonModel::TipMoment,
            distributed_mu: robot.friction.mu(),
            distributed: robot.friction.is_distributed(),
            pay_out_mt: [0.0; 3],
        }
    }

    /// Tendon path lengths from the curvature integrals (∫ux, ∫uy, ∫uz²).
    ///
    /// A tendon at r = (rx, ry) in the section frame runs along |e3 + u × r| =
    /// sqrt(a² + b), a = 1 + ux·ry − uy·rx, b = uz²·|r|². With b ≪ a² (twist × L0 below 1e-2)
    /// that is a + b/2 to better than 1e-9 of the length, so each path is
    /// L + ry·∫ux − rx·∫uy + ½|r|²·∫uz².
    fn tendon_lengths_m(&self, integrals: [f64; 3]) -> [f64; 3] {
        let mut out = [0.0; 3];
        for (o, r) in out.iter_mut().zip(&self.tendon_xy_m) {
            *o = self.length_m + r[1] * integrals[0] - r[0] * integrals[1]
                + 0.5 * (r[0] * r[0] + r[1] * r[1]) * integrals[2];
        }
        out
    }

    /// Dimensionless moment scale EI/L.
    pub fn moment_scale_nm(&self) -> f64 {
        1.0 / (self.k_inv[0] * self.length_m)
    }

    #[inline(always)]
    fn deriv<const FULL: bool, const TIP: bool, const DIST: bool>(
        &self,
        s: f64,
        y: &State,
        mt: [f64; 3],
    ) -> State {
        let (qw, qx, qy, qz) = (y[3], y[4], y[5], y[6]);
        let (xx, yy, zz) = (qx * qx, qy * qy, qz * qz);
        let (xy, xz, yz) = (qx * qy, qx * qz, qy * qz);
        let (wx, wy, wz) = (qw * qx, qw * qy, qw * qz);
        let r00 = 1.0 - 2.0 * (yy + zz);
        let r01 = 2.0 * (xy - wz);
        let r02 = 2.0 * (xz + wy);
        let r10 = 2.0 * (xy + wz);
        let r11 = 1.0 - 2.0 * (xx + zz);
        let r12 = 2.0 * (yz - wx);
        let r20 = 2.0 * (xz - wy);
        let r21 = 2.0 * (yz + wx);
        let r22 = 1.0 - 2.0 * (xx + yy);
        let (m0, m1, m2) = (y[7], y[8], y[9]);
        // Section-frame moment Rᵀ m (+ the tendon moment in the section-moment model).
        let mut b0 = r00 * m0 + r10 * m1 + r20 * m2;
        let mut b1 = r01 * m0 + r11 * m1 + r21 * m2;
        let mut b2 = r02 * m0 + r12 * m1 + r22 * m2;
        if DIST {
            let (wi, wo) = (y[14], y[15]);
            let p = &self.pay_out_mt;
            b0 += mt[0] * wi + p[0] * wo;
            b1 += mt[1] * wi + p[1] * wo;
            b2 += mt[2] * wi + p[2] * wo;
        } else if !TIP {
            b0 += mt[0];
            b1 += mt[1];
            b2 += mt[2];
        }
        let ux = b0 * self.k_inv[0];
        let uy = b1 * self.k_inv[1];
        let uz = b2 * self.k_inv[2];
        // p' = R e3
        let (t0, t1, t2) = (r02, r12, r22);
        // n(s) = tip force + weight of the rod beyond s
        let rest = self.length_m - s;
        let n0 = self.tip_force[0] + self.weight_per_length[0] * rest;
        let n1 = self.tip_force[1] + self.weight_per_length[1] * rest;
        let n2 = self.tip_force[2] + self.weight_per_length[2] * rest;
        // m' = −p' × n = n × p'
        let dm0 = n1 * t2 - n2 * t1;
        let dm1 = n2 * t0 - n0 * t2;
        let dm2 = n0 * t1 - n1 * t0;
        // q' = ½ q ⊗ (0, u)
        let dqw = -0.5 * (qx * ux + qy * uy + qz * uz);
        let dqx = 0.5 * (qw * ux + qy * uz - qz * uy);
        let dqy = 0.5 * (qw * uy + qz * ux - qx * uz);
        let dqz = 0.5 * (qw * uz + qx * uy - qy * ux);
        // Tendon paths follow from ∫ux, ∫uy and ∫uz² (see `ShotEnd::from_state`).
        let (du0, du1, du2) = if FULL {
            (ux, uy, uz * uz)
        } else {
            (0.0, 0.0, 0.0)
        };
        // ψ' = |(ux, uy)|, (e^(∓μψ))' = ∓μψ'·e^(∓μψ).
        let (dpsi, dwi, dwo) = if DIST {
            let k = libm::sqrt(ux * ux + uy * uy);
            let mk = self.distributed_mu * k;
            (k, -mk * y[14], mk * y[15])
        } else {
            (0.0, 0.0, 0.0)
        };
        [
            t0, t1, t2, dqw, dqx, dqy, dqz, dm0, dm1, dm2, du0, du1, du2, dpsi, dwi, dwo,
        ]
    }

    /// Integrates from the base (p = 0, R = I, m = `m0`) to the tip with the section-frame
    /// tendon moment `mt`, recording the backbone when asked.
    ///
    /// Without `backbone` (finite-difference shots) the tendon lengths are not integrated
    /// and come back as zero.
    pub fn run(
        &self,
        m0: [f64; 3],
        mt: [f64; 3],
        backbone: Option<&mut [[f64; 3]; BACKBONE_POINTS]>,
    ) -> ShotEnd {
        match (backbone, self.tip_moment_model, self.distributed) {
            (Some(b), _, true) => self.run_steps::<STEPS, true, false, true>(m0, mt, Some(b)),
            (None, _, true) => self.run_steps::<STEPS, false, false, true>(m0, mt, None),
            (Some(b), false, false) => self.run_steps::<STEPS, true, false, false>(m0, mt, Some(b)),
            (Some(b), true, false) => self.run_steps::<STEPS, true, true, false>(m0, mt, Some(b)),
            (None, false, false) => self.run_steps::<STEPS, false, false, false>(m0, mt, None),
            (None, true, false) => self.run_steps::<STEPS, false, true, false>(m0, mt, None),
        }
    }

    /// [`Shot::run`] with a chosen step count (the convergence-order test uses it).
    pub fn run_steps<const S: usize, const FULL: bool, const TIP: bool, const DIST: bool>(
        &self,
        m0: [f64; 3],
        mt: [f64; 3],
        mut backbone: Option<&mut [[f64; 3]; BACKBONE_POINTS]>,
    ) -> ShotEnd {
        let h = self.length_m / S as f64;
        let mut y: State = [0.0; N];
        y[3] = 1.0;
        y[7] = m0[0];
        y[8] = m0[1];
        y[9] = m0[2];
        y[14] = 1.0;
        y[15] = 1.0;
        if let Some(b) = backbone.as_deref_mut() {
            b[0] = [0.0; 3];
        }
        for k in 0..S {
            let s = k as f64 * h;
            let k1 = self.deriv::<FULL, TIP, DIST>(s, &y, mt);
            let k2 = self.deriv::<FULL, TIP, DIST>(s + 0.5 * h, &axpy(&y, 0.5 * h, &k1), mt);
            let k3 = self.deriv::<FULL, TIP, DIST>(s + 0.5 * h, &axpy(&y, 0.5 * h, &k2), mt);
            let k4 = self.deriv::<FULL, TIP, DIST>(s + h, &axpy(&y, h, &k3), mt);
            for i in 0..N {
                y[i] += h / 6.0 * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i]);
            }
            // Renormalise q. RK4 keeps |q|² within ~1e-7 of 1 per step, so one Newton step
            // for 1/sqrt, (3 − |q|²)/2, is exact to ~1e-14 without a square root or a
            // division on the critical path.
            let n2 = y[3] * y[3] + y[4] * y[4] + y[5] * y[5] + y[6] * y[6];
            let inv = 0.5 * (3.0 - n2);
            for v in &mut y[3..7] {
                *v *= inv;
            }
            if S == STEPS {
                if let Some(b) = backbone.as_deref_mut() {
                    b[k + 1] = [y[0], y[1], y[2]];
                }
            }
        }
        ShotEnd::from_state(&y, self)
    }
}

#[inline(always)]
fn axpy(y: &State, a: f64, k: &State) -> State {
    let mut out = *y;
    for i in 0..N {
        out[i] += a * k[i];
    }
    out
}

/// The tip state at the end of a shot.
#[derive(Debug, Clone, Copy)]
pub(crate) struct ShotEnd {
    pub position_m: [f64; 3],
    /// Row-major rotation matrix R(L).
    pub rotation: [[f64; 3]; 3],
    pub moment_nm: [f64; 3],
    pub tendon_lengths_m: [f64; 3],
    /// ψ(L), the angle turned through along the rod (distributed friction only, else 0).
    pub friction_angle_rad: f64,
}

impl ShotEnd {
    fn from_state(y: &State, shot: &Shot) -> Self {
        let (qw, qx, qy, qz) = (y[3], y[4], y[5], y[6]);
        let rotation = [
            [
                1.0 - 2.0 * (qy * qy + qz * qz),
                2.0 * (qx * qy - qw * qz),
                2.0 * (qx * qz + qw * qy),
            ],
            [
                2.0 * (qx * qy + qw * qz),
                1.0 - 2.0 * (qx * qx + qz * qz),
                2.0 * (qy * qz - qw * qx),
            ],
            [
                2.0 * (qx * qz - qw * qy),
                2.0 * (qy * qz + qw * qx),
                1.0 - 2.0 * (qx * qx + qy * qy),
            ],
        ];
        ShotEnd {
            position_m: [y[0], y[1], y[2]],
            rotation,
            moment_nm: [y[7], y[8], y[9]],
            tendon_lengths_m: shot.tendon_lengths_m([y[10], y[11], y[12]]),
            friction_angle_rad: y[13],
        }
    }

    /// Angle between the base and tip tangents, arccos(e3 · R(L) e3).
    pub fn bend_angle_rad(&self) -> f64 {
        let c = self.rotation[2][2];
        let s = libm::sqrt(
            self.rotation[0][2] * self.rotation[0][2] + self.rotation[1][2] * self.rotation[1][2],
        );
        libm::atan2(s, c)
    }

    /// The boundary residual at the tip: m(L) (section model) or m(L) − R(L)·M_t (tip model).
    pub fn boundary_residual_nm(&self, shot: &Shot, mt: [f64; 3]) -> [f64; 3] {
        let mut r = self.moment_nm;
        if shot.tip_moment_model {
            for (i, ri) in r.iter_mut().enumerate() {
                *ri -= self.rotation[i][0] * mt[0]
                    + self.rotation[i][1] * mt[1]
                    + self.rotation[i][2] * mt[2];
            }
        }
        r
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Gravity, Robot};

    /// Tip error of a pure-moment arc (no gravity) against the exact circle, with S steps.
    fn arc_error<const S: usize>(robot: &Robot, moment_nm: f64) -> f64 {
        let shot = Shot::new(robot, 0.0, Gravity::none().vector_m_per_s2());
        let end = shot.run_steps::<S, false, false, false>([0.0; 3], [0.0, moment_nm, 0.0], None);
        let kappa = moment_nm / robot.rod.bending_stiffness_nm2();
        let l = robot.rod.length_m;
        let theta = kappa * l;
        let x = (1.0 - libm::cos(theta)) / kappa;
        let z = libm::sin(theta) / kappa;
        libm::hypot(end.position_m[0] - x, end.position_m[2] - z)
    }

    #[test]
    fn rk4_converges_at_fourth_order() {
        let robot = Robot::paper();
        // A bend of about 2 rad (the far end of the workspace).
        let m = 2.0 * robot.rod.bending_stiffness_nm2() / robot.rod.length_m;
        let e8 = arc_error::<8>(&robot, m);
        let e16 = arc_error::<16>(&robot, m);
        let e32 = arc_error::<32>(&robot, m);
        std::println!("{e8:e} {e16:e} {e32:e}");
        let order1 = libm::log2(e8 / e16);
        let order2 = libm::log2(e16 / e32);
        assert!((3.6..4.6).contains(&order1), "order {order1}");
        assert!((3.6..4.6).contains(&order2), "order {order2}");
    }
}
