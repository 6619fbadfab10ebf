//! Damped Newton on the base moment, with a Jacobian by finite differences that is reused
//! and Broyden-updated between calls (warm starts in the control loop cost two or three
//! shots).

use crate::Error;
use crate::rod::{BACKBONE_POINTS, Shot, ShotEnd};
use nalgebra::{Matrix3, Vector3};

const FD_STEP: f64 = 1e-7;

/// Warm-start state of the base-moment Newton loop.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct BaseMomentGuess {
    /// Dimensionless base moment m(0)·L/EI.
    pub x: Vector3<f64>,
    pub jacobian: Option<Matrix3<f64>>,
}

pub(crate) struct Solved {
    pub end: ShotEnd,
    pub iterations: u32,
    pub residual: f64,
}

fn residual(
    shot: &Shot,
    mt: [f64; 3],
    x: &Vector3<f64>,
    scale: f64,
    backbone: Option<&mut [[f64; 3]; BACKBONE_POINTS]>,
) -> (ShotEnd, Vector3<f64>) {
    let m0 = [x[0] * scale, x[1] * scale, x[2] * scale];
    let end = shot.run(m0, mt, backbone);
    let r = end.boundary_residual_nm(shot, mt);
    (end, Vector3::new(r[0], r[1], r[2]) / scale)
}

fn fd_jacobian(
    shot: &Shot,
    mt: [f64; 3],
    x: &Vector3<f64>,
    r: &Vector3<f64>,
    scale: f64,
) -> Matrix3<f64> {
    let mut j = Matrix3::zeros();
    for c in 0..3 {
        let mut xp = *x;
        xp[c] += FD_STEP;
        let (_, rp) = residual(shot, mt, &xp, scale, None);
        j.set_column(c, &((rp - r) / FD_STEP));
    }
    j
}

/// Solves m(L) = 0 (or m(L) = R(L) M_t) for the base moment, starting from `guess` and
/// leaving the solution in it. `backbone` receives the converged shape.
pub(crate) fn solve_base_moment(
    shot: &Shot,
    mt: [f64; 3],
    guess: &mut BaseMomentGuess,
    tolerance: f64,
    max_iterations: u32,
    backbone: &mut [[f64; 3]; BACKBONE_POINTS],
) -> Result<Solved, Error> {
    let scale = shot.moment_scale_nm();
    let mut x = guess.x;
    if x.iter().any(|v| !v.is_finite()) {
        x = Vector3::zeros();
        guess.jacobian = None;
    }
    let mut trial = [[0.0; 3]; BACKBONE_POINTS];
    let (mut end, mut r) = residual(shot, mt, &x, scale, Some(backbone));
    let mut rn = r.norm();
    let mut jac = guess.jacobian;
    let mut fresh = false;
    let mut iterations = 0;
    while rn > tolerance {
        if !rn.is_finite() {
            guess.jacobian = None;
            return Err(Error::NotConverged {
                residual: rn,
                iterations,
            });
        }
        if iterations >= max_iterations {
            guess.x = x;
            guess.jacobian = None;
            return Err(Error::NotConverged {
                residual: rn,
                iterations,
            });
        }
        iterations += 1;
        let j = match jac {
            Some(j) => j,
            None => {
                fresh = true;
                fd_jacobian(shot, mt, &x, &r, scale)
            }
        };
        let Some(dx) = j.lu().solve(&(-r)) else {
            if fresh {
                guess.jacobian = None;
                return Err(Error::SingularJacobian);
            }
            jac = None;
            continue;
        };
        // Damping: limit the step (dimensionless ~ radians of bend) and backtrack.
        let mut alpha = 1.0_f64.min(1.0 / dx.norm().max(1e-300));
        let mut accepted = false;
        let mut next = (end, r);
        for _ in 0..30 {
            let xn = x + dx * alpha;
            let (e, rr) = residual(shot, mt, &xn, scale, Some(&mut trial));
            if rr.norm().is_finite() && rr.norm() < (1.0 - 1e-4 * alpha) * rn {
                next = (e, rr);
                accepted = true;
                break;
            }
            alpha *= 0.5;
        }
        if !accepted {
            if fresh {
                guess.jacobian = None;
                return Err(Error::NotConverged {
                    residual: rn,
                    iterations,
                });
            }
            // The reused Jacobian led nowhere: start again from a fresh one.
            jac = None;
            continue;
        }
        let step = dx * alpha;
        let (e, rr) = next;
        // Broyden rank-one update keeps the Jacobian current for the next call.
        let dr = rr - r;
        let denom = step.dot(&step);
        let mut jn = j;
        if denom > 0.0 {
            jn += (dr - j * step) * step.transpose() / denom;
        }
        jac = Some(jn);
        fresh = false;
        x += step;
        end = e;
        r = rr;
        rn = r.norm();
        core::mem::swap(backbone, &mut trial);
    }
    guess.x = x;
    guess.jacobian = jac;
    Ok(Solved {
        end,
        iterations,
        residual: rn,
    })
}
