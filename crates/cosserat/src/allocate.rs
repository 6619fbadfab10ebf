//! Tension allocation: a section-frame moment (Mx, My) → non-negative tendon tensions.
//!
//! The three tendon moment arms split the plane into three sectors (the paper's boundary
//! lines OA, OB, OC). A moment lies in exactly one of them and only the two tendons that
//! bound it are pulled (one, on a boundary line); their tensions follow in closed form from
//! the 2×2 system of their moment arms.

use crate::{Error, Tendons};

/// Allocates non-negative tensions for the moment `moment_nm` (section frame), adding
/// `pretension_n` to all three tendons. For the symmetric routing (arms summing to zero) a
/// pretension adds no moment; for an asymmetric one (holes off their nominal angles, as
/// identified) the moment the pretension makes is taken off before the split, so the three
/// tensions still make `moment_nm`.
///
/// ```
/// use smarod_cosserat::{allocate, Tendons};
/// let t = Tendons::paper();
/// // A moment about +y bends toward +X: only tendon 1 pulls.
/// let f = allocate(&t, [0.0, 0.016], 0.0).unwrap();
/// assert!((f[0] - 2.0).abs() < 1e-12 && f[1].abs() < 1e-12 && f[2].abs() < 1e-12);
/// ```
pub fn allocate(
    tendons: &Tendons,
    moment_nm: [f64; 2],
    pretension_n: f64,
) -> Result<[f64; 3], Error> {
    if moment_nm.iter().any(|v| !v.is_finite()) {
        return Err(Error::NonFinite { what: "moment" });
    }
    if !pretension_n.is_finite() {
        return Err(Error::NonFinite { what: "pretension" });
    }
    if pretension_n < 0.0 {
        return Err(Error::InvalidParameter {
            name: "pretension_n",
            value: pretension_n,
        });
    }
    tendons.validate()?;
    let mut out = [pretension_n; 3];
    // Round-off of a symmetric routing's arms (1e-19 N·m) is not a moment to allocate.
    let pre = tendons.moment_nm(out);
    let moment_nm = if libm::hypot(pre[0], pre[1]) > 1e-12 * pretension_n * tendons.offset_m {
        [moment_nm[0] - pre[0], moment_nm[1] - pre[1]]
    } else {
        moment_nm
    };
    let mag = libm::hypot(moment_nm[0], moment_nm[1]);
    if mag == 0.0 {
        return Ok(out);
    }
    // Tolerance for round-off on a boundary line, in newtons.
    let eps = 1e-12 * mag / tendons.offset_m;
    let mut best: Option<(usize, usize, f64, f64)> = None;
    for (j, k) in [(0, 1), (1, 2), (2, 0)] {
        let a = tendons.moment_arm_m(j);
        let b = tendons.moment_arm_m(k);
        let det = a[0] * b[1] - a[1] * b[0];
        if det.abs() < 1e-300 {
            continue;
        }
        let tj = (moment_nm[0] * b[1] - moment_nm[1] * b[0]) / det;
        let tk = (a[0] * moment_nm[1] - a[1] * moment_nm[0]) / det;
        if tj >= -eps && tk >= -eps {
            best = Some((j, k, tj.max(0.0), tk.max(0.0)));
            break;
        }
    }
    let Some((j, k, tj, tk)) = best else {
        // The arms do not span the plane positively (a degenerate routing).
        return Err(Error::SingularJacobian);
    };
    out[j] += tj;
    out[k] += tk;
    Ok(out)
}
