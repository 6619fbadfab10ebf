//! The distributed friction form (`Friction::Distributed`): tension F·e^(−μψ(s)) along the
//! rod, ψ(s) the angle turned through from the base up to s.
//!
//! Without gravity a single tendon bends the rod in a plane with no internal moment from
//! external loads, so the curvature is κ(s) = T(s)·L0/EI. With T = F·e^(−μψ) and ψ' = κ that
//! has the closed form e^(μψ(s)) = 1 + μ·a·s, a = F·L0/EI: the first reference. The second is
//! a rod with n disks whose tendon loses e^(−μ·wrap) at every hole (constant curvature between
//! holes, the wrap at a hole the turn of the segment before it), as the many-disk limit.
#![allow(clippy::unwrap_used)]

use smarod_cosserat::{FkInput, Friction, Gravity, Guess, Robot, TendonMotion};

const F_N: f64 = 3.0;

fn robot(friction: Friction) -> Robot {
    Robot {
        friction,
        ..Robot::paper()
    }
}

fn weightless(tensions_n: [f64; 3], motion: [TendonMotion; 3]) -> FkInput {
    FkInput {
        gravity: Gravity::none(),
        motion,
        ..FkInput::new(tensions_n)
    }
}

/// Lateral reach and height of the tip, m.
fn planar_tip(robot: &Robot, input: &FkInput) -> (f64, f64, f64) {
    let fk = robot.forward(input, &mut Guess::default()).unwrap();
    let p = fk.tip_position_m;
    (p[0].hypot(p[1]), p[2], fk.effective_tensions_n[0])
}

fn a_per_m(robot: &Robot) -> f64 {
    F_N * robot.tendons.offset_m / robot.rod.bending_stiffness_nm2()
}

/// ψ(s) = ln(1 + μ a s)/μ integrated for the tip: (reach, height).
fn closed_form(robot: &Robot, mu: f64) -> (f64, f64) {
    let (a, len) = (a_per_m(robot), robot.rod.length_m);
    let n = 20_000;
    let h = len / n as f64;
    let (mut x, mut z) = (0.0, 0.0);
    for k in 0..n {
        let s = (k as f64 + 0.5) * h;
        let psi = if mu > 0.0 {
            (1.0 + mu * a * s).ln() / mu
        } else {
            a * s
        };
        x += psi.sin() * h;
        z += psi.cos() * h;
    }
    (x, z)
}

/// A rod with `disks` equal segments; the tendon's tension drops by e^(−μ·wrap) at each hole.
fn many_disks(robot: &Robot, mu: f64, disks: usize) -> (f64, f64) {
    let (a, len) = (a_per_m(robot), robot.rod.length_m);
    let h = len / disks as f64;
    let (mut x, mut z, mut psi, mut turned) = (0.0, 0.0, 0.0, 0.0f64);
    for _ in 0..disks {
        let kappa = a * (-mu * turned).exp();
        let next = psi + kappa * h;
        x += (psi.cos() - next.cos()) / kappa;
        z += (next.sin() - psi.sin()) / kappa;
        turned += kappa * h;
        psi = next;
    }
    (x, z)
}

#[test]
fn without_friction_the_distributed_form_is_the_frictionless_rod() {
    let input = weightless([F_N, 0.0, 0.0], [TendonMotion::PullIn; 3]);
    let (r0, z0, _) = planar_tip(&robot(Friction::None), &input);
    let (r1, z1, _) = planar_tip(&robot(Friction::Distributed { mu: 0.0 }), &input);
    assert!((r0 - r1).abs() < 1e-12 && (z0 - z1).abs() < 1e-12);
}

#[test]
fn distributed_form_matches_the_closed_form_and_a_64_disk_rod() {
    for mu in [0.05, 0.1, 0.2] {
        let r = robot(Friction::Distributed { mu });
        let input = weightless([F_N, 0.0, 0.0], [TendonMotion::PullIn; 3]);
        let (reach, z, tip_tension) = planar_tip(&r, &input);
        let (cx, cz) = closed_form(&r, mu);
        let d_closed = (reach - cx).hypot(z - cz);
        assert!(
            d_closed < 1e-6,
            "mu {mu}: {d_closed:e} m from the closed form"
        );
        // The disk rod converges to it at first order in the disk spacing.
        let (dx, dz) = many_disks(&r, mu, 64);
        let d_disks = (reach - dx).hypot(z - dz);
        assert!(d_disks < 0.25e-3, "mu {mu}: {d_disks:e} m from 64 disks");
        let (fx, fz) = many_disks(&r, mu, 256);
        let d_fine = (reach - fx).hypot(z - fz);
        assert!(
            d_fine < 0.3 * d_disks,
            "mu {mu}: {d_fine:e} m from 256 disks"
        );
        // The tip tension: ψ(L) from the closed form.
        let psi_l = (1.0 + mu * a_per_m(&r) * r.rod.length_m).ln() / mu;
        assert!((tip_tension - F_N * (-mu * psi_l).exp()).abs() < 1e-6);
    }
}

#[test]
fn the_paper_form_keeps_less_tension_near_the_base_and_bends_less() {
    let mu = 0.1;
    let input = weightless([F_N, 0.0, 0.0], [TendonMotion::PullIn; 3]);
    let (rd, zd, td) = planar_tip(&robot(Friction::Distributed { mu }), &input);
    let (rp, zp, tp) = planar_tip(&robot(Friction::Capstan { mu }), &input);
    let (dx, dz) = many_disks(&robot(Friction::None), mu, 64);
    let gap_paper = (rp - dx).hypot(zp - dz);
    let gap_dist = (rd - dx).hypot(zd - dz);
    assert!(
        rd > rp,
        "distributed reach {rd} must exceed the paper's {rp}"
    );
    assert!(
        gap_paper > 10.0 * gap_dist && gap_paper > 1e-3,
        "paper form {gap_paper:e} m, distributed {gap_dist:e} m from 64 disks"
    );
    // The two agree on the tension at the tip within the difference of ψ(L) and φ, which
    // vanish together with μ; and both forms tend to the frictionless rod as μ → 0.
    assert!((td - tp).abs() < F_N * 0.2);
    let small = 1e-9;
    let (r_s, z_s, _) = planar_tip(&robot(Friction::Distributed { mu: small }), &input);
    let (r_p, z_p, _) = planar_tip(&robot(Friction::Capstan { mu: small }), &input);
    assert!((r_s - r_p).hypot(z_s - z_p) < 1e-9);
}

#[test]
fn paying_out_carries_more_tension_toward_the_tip_and_bends_further() {
    let r = robot(Friction::Distributed { mu: 0.1 });
    let pull = weightless([F_N, 0.0, 0.0], [TendonMotion::PullIn; 3]);
    let pay = weightless([F_N, 0.0, 0.0], [TendonMotion::PayOut; 3]);
    let (r_in, _, t_in) = planar_tip(&r, &pull);
    let (r_out, _, t_out) = planar_tip(&r, &pay);
    assert!(r_out > r_in && t_out > F_N && t_in < F_N);
}

#[test]
fn inverse_kinematics_with_distributed_friction_round_trips() {
    let r = robot(Friction::Distributed { mu: 0.12 });
    let fk = r
        .forward(&FkInput::new([2.5, 0.0, 0.8]), &mut Guess::default())
        .unwrap();
    let [x, y, _] = fk.tip_position_m;
    let ik = r
        .inverse(&smarod_cosserat::IkInput::xy(x, y), &mut Guess::default())
        .unwrap();
    let back = r
        .forward(&FkInput::new(ik.tensions_n), &mut Guess::default())
        .unwrap();
    let d = (back.tip_position_m[0] - x).hypot(back.tip_position_m[1] - y);
    assert!(d < 1e-6, "round trip {d:e} m");
    // The load cell carries more than the tip: e^(μψ(L)).
    for i in 0..3 {
        let want = ik.effective_tensions_n[i] * (0.12 * ik.friction_angle_rad).exp();
        assert!((ik.tensions_n[i] - want).abs() < 1e-9);
    }
    assert_eq!(ik.load_cell_tensions_n([1.0; 3]), ik.tensions_n.map(|t| t));
}

#[test]
fn distributed_friction_with_the_tip_moment_model_is_refused() {
    let r = Robot {
        tendon_model: smarod_cosserat::TendonModel::TipMoment,
        ..robot(Friction::Distributed { mu: 0.1 })
    };
    assert!(
        r.forward(&FkInput::new([1.0, 0.0, 0.0]), &mut Guess::default())
            .is_err()
    );
}
