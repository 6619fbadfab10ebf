//! Sector allocation of tendon tensions.

use smarod_cosserat::{Tendons, allocate};

#[test]
fn at_most_two_tendons_pull_and_the_moment_is_reproduced() {
    let t = Tendons::paper();
    for k in 0..360 {
        let a = (k as f64).to_radians();
        let m = [0.02 * a.cos(), 0.02 * a.sin()];
        let f = allocate(&t, m, 0.0).unwrap();
        assert!(f.iter().all(|&v| v >= 0.0), "{k}°: {f:?}");
        assert!(f.iter().filter(|&&v| v > 1e-12).count() <= 2, "{k}°: {f:?}");
        let back = t.moment_nm(f);
        assert!((back[0] - m[0]).abs() < 1e-15 && (back[1] - m[1]).abs() < 1e-15);
    }
}

#[test]
fn a_moment_on_a_boundary_line_pulls_one_tendon() {
    let t = Tendons::paper();
    let arm = t.moment_arm_m(1);
    let f = allocate(&t, [arm[0] * 3.0, arm[1] * 3.0], 0.0).unwrap();
    assert!(
        (f[1] - 3.0).abs() < 1e-12 && f[0] == 0.0 && f[2] == 0.0,
        "{f:?}"
    );
}

#[test]
fn pretension_is_added_to_all_three_without_moment() {
    let t = Tendons::paper();
    let f = allocate(&t, [0.0, 0.0], 0.5).unwrap();
    assert_eq!(f, [0.5; 3]);
    let m = t.moment_nm(f);
    assert!(m[0].abs() < 1e-15 && m[1].abs() < 1e-15);
    assert!(allocate(&t, [0.0, 0.0], -1.0).is_err());
}

/// Holes off their nominal angles (as a calibration identifies them): the pretension makes a
/// moment of its own, which the allocation takes off, so the three tensions still make the
/// asked-for moment and none is below the pretension.
#[test]
fn asymmetric_holes_still_make_the_asked_moment_with_a_pretension() {
    let mut t = smarod_cosserat::Tendons::paper();
    t.angles_rad[0] += 0.03;
    t.angles_rad[1] -= 0.02;
    for k in 0..12 {
        let a = f64::from(k) / 12.0 * core::f64::consts::TAU;
        let m = [0.004 * a.cos(), 0.004 * a.sin()];
        let f = smarod_cosserat::allocate(&t, m, 0.5).unwrap();
        let got = t.moment_nm(f);
        assert!(
            (got[0] - m[0]).abs() < 1e-12 && (got[1] - m[1]).abs() < 1e-12,
            "{m:?} -> {got:?}"
        );
        assert!(f.iter().all(|&v| v >= 0.5 - 1e-9), "{f:?}");
    }
}
