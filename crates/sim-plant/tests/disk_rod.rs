//! The true robot's disk rod against references: the continuous Cosserat rod in the limit of
//! many disks, the elastica of a planar cantilever, the friction hysteresis, and the paper's
//! measured Table 3 tips.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use smarod_hal::Hardware;
use smarod_sim_plant::config::TrueRobot;
use smarod_sim_plant::disks::{DiskRod, DiskRodParams};
use smarod_sim_plant::{PlantConfig, SimPlant};

/// The paper's geometry (Table 2) without any mass and without friction.
fn bare(segments: usize) -> DiskRodParams {
    let mut robot = TrueRobot {
        disks: segments,
        youngs_modulus_pa: 77.59e9,
        backbone_mass_kg: 0.0,
        disk_mass_kg: 0.0,
        tip_mass_kg: 0.0,
        capstan_mu: 0.0,
        ..TrueRobot::default()
    };
    robot.gravity = [0.0, 0.0, 1.0];
    robot.disk_params()
}

fn dist_mm(a: [f64; 3], b: [f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt() * 1e3
}

/// The continuous Cosserat answer of the controller's crate (used here only as a reference).
fn continuous_tip(tensions_n: [f64; 3], gravity: smarod_cosserat::Gravity, rho: f64) -> [f64; 3] {
    let mut robot = smarod_cosserat::Robot::paper();
    robot.rod.density_kg_per_m3 = rho;
    let mut input = smarod_cosserat::FkInput::new(tensions_n);
    input.gravity = gravity;
    robot
        .forward(&input, &mut smarod_cosserat::Guess::default())
        .unwrap()
        .tip_position_m
}

#[test]
fn many_disks_without_friction_converge_to_the_continuous_rod() {
    // Weightless rod, one tendon and two tendons: 64 disks within 0.1 mm of the continuous
    // model up to 3 N, and the gap shrinks as disks are added (8 → 64).
    let none = smarod_cosserat::Gravity::none();
    for tensions in [[1.0, 0.0, 0.0], [3.0, 0.0, 0.0], [1.5, 1.5, 0.0]] {
        let reference = continuous_tip(tensions, none, 0.0);
        let gap = |n: usize| {
            let mut p = bare(n);
            p.gravity_m_per_s2 = 0.0;
            let mut rod = DiskRod::new(p);
            dist_mm(rod.solve(tensions, 0.0).unwrap().tip_m, reference)
        };
        let (g8, g64) = (gap(8), gap(64));
        assert!(
            g64 < 0.1,
            "{tensions:?}: 64 disks {g64:.3} mm from the continuous rod"
        );
        assert!(
            g64 < g8,
            "{tensions:?}: 8 disks {g8:.3} mm, 64 disks {g64:.3} mm"
        );
    }
}

#[test]
fn many_disks_carrying_their_weight_converge_to_the_continuous_rod() {
    // Horizontal, the weight spread along the backbone as in the continuous model (ρA of the
    // paper's Table 2), with 1 N on tendon 1: 64 disks within 0.1 mm.
    let rho = 9.35e4;
    let area = core::f64::consts::PI * 0.4e-3 * 0.4e-3;
    let g = smarod_cosserat::Gravity::new([-1.0, 0.0, 0.0]).unwrap();
    let reference = continuous_tip([1.0, 0.0, 0.0], g, rho);
    let mut p = bare(64);
    p.gravity_unit = [-1.0, 0.0, 0.0];
    p.backbone_mass_kg = rho * area * 0.12;
    let mut rod = DiskRod::new(p);
    let d = dist_mm(rod.solve([1.0, 0.0, 0.0], 0.0).unwrap().tip_m, reference);
    assert!(d < 0.1, "64 disks {d:.3} mm from the continuous rod");
}

#[test]
fn planar_cantilever_under_a_tip_load_is_the_elastica() {
    // Dead load P perpendicular to the clamped axis: EI θ'' = −P cos θ gives the tip height
    // z_L = sqrt(2 EI sin θ_L / P) and the length L sqrt(2P/EI) = ∫₀¹ 2 sqrt(sin θ_L) / cos θ dt
    // with sin θ = sin θ_L (1 − t²).
    for load_kg in [0.005, 0.02] {
        let mut p = bare(8);
        p.gravity_unit = [-1.0, 0.0, 0.0];
        let ei = p.bending_stiffness_nm2();
        let mut rod = DiskRod::new(p);
        let s = rod.solve([0.0; 3], load_kg).unwrap();
        let force = load_kg * 9.81;
        let theta = s.bend_angle_rad;
        let z = (2.0 * ei * theta.sin() / force).sqrt();
        assert!(
            (s.tip_m[2] - z).abs() < 2e-5,
            "{load_kg} kg: tip z {} mm, elastica {} mm",
            s.tip_m[2] * 1e3,
            z * 1e3
        );
        let steps = 4000;
        let mut integral = 0.0;
        for k in 0..steps {
            let t = (f64::from(k) + 0.5) / f64::from(steps);
            let sin = theta.sin() * (1.0 - t * t);
            integral += 2.0 * theta.sin().sqrt() / (1.0 - sin * sin).sqrt() / f64::from(steps);
        }
        let length = 0.12 * (2.0 * force / ei).sqrt();
        assert!(
            (integral - length).abs() < 1e-3 * length,
            "{load_kg} kg: tip angle {theta} rad does not solve the elastica ({integral} vs {length})"
        );
        assert!(
            s.tip_m[0] < -0.01,
            "the load bends the rod toward -X: {:?}",
            s.tip_m
        );
    }
}

/// Tip X at 1.5 N on the way up and on the way down of a 0 → 3 → 0.3 N loop on tendon 1.
fn loop_width_mm(mu: f64) -> f64 {
    let mut p = bare(8);
    p.capstan_mu = mu;
    let mut rod = DiskRod::new(p);
    let mut up = f64::NAN;
    let mut down = f64::NAN;
    let ramp: Vec<f64> = (0..=60)
        .map(|k| 0.05 * f64::from(k))
        .chain((0..=54).map(|k| 3.0 - 0.05 * f64::from(k)))
        .collect();
    for (k, &t) in ramp.iter().enumerate() {
        let s = rod.solve([t, 0.0, 0.0], 0.0).unwrap();
        rod.commit();
        if (t - 1.5).abs() < 1e-9 {
            if k <= 60 {
                up = s.tip_m[0];
            } else {
                down = s.tip_m[0];
            }
        }
    }
    (down - up) * 1e3
}

#[test]
fn pull_then_release_hysteresis_grows_with_mu_and_vanishes_without_friction() {
    let widths = [0.0, 0.05, 0.15].map(loop_width_mm);
    assert!(widths[0].abs() < 1e-6, "mu 0: width {} mm", widths[0]);
    // Paying out, friction holds the bend: the tip lies farther toward +X on the way down.
    assert!(widths[1] > 0.5, "mu 0.05: width {} mm", widths[1]);
    assert!(widths[2] > widths[1] + 1.0, "widths {widths:?} mm");
}

#[test]
fn friction_follows_the_sliding_direction_not_the_tension_change() {
    // At a constant tendon tension a new tip load bends the rod further and pulls the tendon
    // out through the holes (its path beyond each hole grows): friction must then hold more
    // tension distally (paying out), so the tip sits lower than on the frictionless rod by
    // less than on a rod keyed on tension (which would see no change at all and stay put).
    let mut p = bare(8);
    p.capstan_mu = 0.15;
    p.gravity_unit = [-1.0, 0.0, 0.0];
    let mut rod = DiskRod::new(p);
    rod.solve([2.0, 0.0, 0.0], 0.0).unwrap();
    rod.commit();
    let before = rod.solve([2.0, 0.0, 0.0], 0.0).unwrap();
    // Adding a load on the tendon side: the tendon pays out through the holes.
    let after = rod.solve([2.0, 0.0, 0.0], 0.02).unwrap();
    assert!(after.tendon_lengths_m[0] > before.tendon_lengths_m[0]);
    assert!(
        after.tip_tensions_n[0] > before.tip_tensions_n[0] + 0.05,
        "paying out, the tip tension must rise: {} → {} N",
        before.tip_tensions_n[0],
        after.tip_tensions_n[0]
    );
}

fn table3_tip_mm(load_g: f64) -> [f64; 3] {
    let mut config = PlantConfig::default();
    config.robot.gravity = [-1.0, 0.0, 0.0];
    config.robot.tendons_slack = true;
    let mut plant = SimPlant::new(config, 3).unwrap();
    plant.set_load_kg(load_g * 1e-3).unwrap();
    plant.wait_until(0.1).unwrap();
    plant.state().tip_m.map(|x| x * 1e3)
}

#[test]
fn the_default_plant_lies_on_the_papers_measured_table_3_tips() {
    for (load_g, real, bound_mm) in [
        (0.0, [-12.0, 0.0, 119.0], 1.0),
        (10.0, [-42.0, 0.0, 111.0], 1.0),
        (20.0, [-62.0, 0.0, 100.0], 1.0),
        (30.0, [-74.0, 0.0, 91.0], 2.5),
    ] {
        let tip = table3_tip_mm(load_g);
        let d = dist_mm(tip, real) * 1e-3;
        assert!(
            d <= bound_mm,
            "{load_g} g: tip {tip:?} mm is {d:.2} mm from the real {real:?}"
        );
    }
}
