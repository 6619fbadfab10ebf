//! The rod model against closed-form mechanics and the paper.
#![allow(clippy::unwrap_used)] // test helpers outside #[test] fns

use smarod_cosserat::{
    Error, FkInput, Friction, Gravity, Guess, IkInput, Robot, RodParams, Target, TendonModel,
    TendonMotion,
};

fn weightless(robot: &Robot) -> Robot {
    Robot {
        rod: RodParams {
            density_kg_per_m3: 0.0,
            ..robot.rod
        },
        ..*robot
    }
}

fn fk(robot: &Robot, input: &FkInput) -> smarod_cosserat::FkSolution {
    robot.forward(input, &mut Guess::default()).unwrap()
}

#[test]
fn pure_tip_moment_gives_circular_arc() {
    for model in [TendonModel::SectionMoment, TendonModel::TipMoment] {
        let robot = Robot {
            tendon_model: model,
            ..Robot::paper()
        };
        let l = robot.rod.length_m;
        let ei = robot.rod.bending_stiffness_nm2();
        for tension in [0.5, 1.0, 2.0, 3.0] {
            let input = FkInput {
                gravity: Gravity::none(),
                ..FkInput::new([tension, 0.0, 0.0])
            };
            let sol = fk(&robot, &input);
            let kappa = tension * robot.tendons.offset_m / ei;
            let theta = kappa * l;
            let x = (1.0 - theta.cos()) / kappa;
            let z = theta.sin() / kappa;
            let p = sol.tip_position_m;
            let err = ((p[0] - x).powi(2) + p[1].powi(2) + (p[2] - z).powi(2)).sqrt();
            assert!(
                err < 1e-6 * l,
                "{model:?} {tension} N: tip error {err:e} m vs arc ({x}, {z}), bend {theta} rad"
            );
            assert!((sol.bend_angle_rad - theta).abs() < 1e-6);
        }
    }
}

#[test]
fn small_tip_load_matches_linear_beam_theory() {
    // Weightless rod lying horizontal (+Z sideways, gravity along −X), 0.2 g at the tip.
    let robot = weightless(&Robot::paper());
    let l = robot.rod.length_m;
    let ei = robot.rod.bending_stiffness_nm2();
    let mass_kg = 0.2e-3;
    let input = FkInput {
        load_kg: mass_kg,
        gravity: Gravity::new([-1.0, 0.0, 0.0]).unwrap(),
        ..FkInput::new([0.0; 3])
    };
    let sol = fk(&robot, &input);
    let p = mass_kg * 9.81;
    let linear = p * l.powi(3) / (3.0 * ei);
    let deflection = -sol.tip_position_m[0];
    let rel = (deflection - linear).abs() / linear;
    assert!(
        rel < 0.005,
        "deflection {deflection} vs PL³/3EI {linear} ({rel:e})"
    );
}

#[test]
fn large_tip_load_matches_the_elastica() {
    // Cantilever elastica with a dead end load, α = PL²/EI (Bisshopp & Drucker, 1945):
    // α, horizontal tip shortening Δx/L, vertical tip deflection δ/L.
    const TABLE: [(f64, f64, f64); 5] = [
        (1.0, 0.05643, 0.30172),
        (2.0, 0.16064, 0.49346),
        (3.0, 0.25442, 0.60325),
        (5.0, 0.38763, 0.71379),
        (10.0, 0.55500, 0.81061),
    ];
    let robot = weightless(&Robot::paper());
    let l = robot.rod.length_m;
    let ei = robot.rod.bending_stiffness_nm2();
    let mut guess = Guess::default();
    for (alpha, dx, dy) in TABLE {
        let mass_kg = alpha * ei / (l * l) / 9.81;
        let input = FkInput {
            load_kg: mass_kg,
            gravity: Gravity::new([-1.0, 0.0, 0.0]).unwrap(),
            ..FkInput::new([0.0; 3])
        };
        let sol = robot.forward(&input, &mut guess).unwrap();
        let p = sol.tip_position_m;
        let ours_dy = -p[0] / l;
        let ours_dx = 1.0 - p[2] / l;
        assert!(
            (ours_dy - dy).abs() < 0.005 * dy,
            "α={alpha}: δ/L {ours_dy} vs {dy}"
        );
        assert!(
            (ours_dx - dx).abs() < 0.005 * dx,
            "α={alpha}: Δx/L {ours_dx} vs {dx}"
        );
    }
}

#[test]
fn rotating_tensions_by_one_tendon_rotates_tip_by_120_degrees() {
    let robot = Robot::paper();
    let t = [1.7, 0.6, 0.0];
    let a = fk(&robot, &FkInput::new(t)).tip_position_m;
    let b = fk(&robot, &FkInput::new([t[2], t[0], t[1]])).tip_position_m;
    let (s, c) = (120f64.to_radians().sin(), 120f64.to_radians().cos());
    let rotated = [c * a[0] - s * a[1], s * a[0] + c * a[1], a[2]];
    for i in 0..3 {
        assert!(
            (rotated[i] - b[i]).abs() < 1e-9,
            "axis {i}: {} vs {}",
            rotated[i],
            b[i]
        );
    }
}

#[test]
fn pulling_tendon_one_bends_toward_plus_x() {
    let sol = fk(&Robot::paper(), &FkInput::new([2.0, 0.0, 0.0]));
    assert!(sol.tip_position_m[0] > 0.05);
    assert!(sol.tip_position_m[1].abs() < 1e-12);
    // Bending toward tendon 1 shortens its path and lengthens the other two.
    let l = Robot::paper().rod.length_m;
    assert!(sol.tendon_lengths_m[0] < l - 1e-3);
    assert!(sol.tendon_lengths_m[1] > l && sol.tendon_lengths_m[2] > l);
}

#[test]
fn tendon_length_change_matches_arc_geometry() {
    // For a planar arc of bend θ, tendon i shortens by θ·L0·cos(θi).
    let robot = Robot::paper();
    let input = FkInput {
        gravity: Gravity::none(),
        ..FkInput::new([1.5, 0.0, 0.0])
    };
    let sol = fk(&robot, &input);
    let l = robot.rod.length_m;
    for i in 0..3 {
        let expect =
            l - sol.bend_angle_rad * robot.tendons.offset_m * robot.tendons.angles_rad[i].cos();
        assert!(
            (sol.tendon_lengths_m[i] - expect).abs() < 1e-9,
            "tendon {i}"
        );
    }
}

#[test]
fn the_two_tendon_models_agree_in_planar_bending_and_differ_out_of_plane() {
    let section = Robot::paper();
    let tip = Robot {
        tendon_model: TendonModel::TipMoment,
        ..section
    };
    let planar = FkInput::new([2.0, 0.0, 0.0]);
    let a = fk(&section, &planar).tip_position_m;
    let b = fk(&tip, &planar).tip_position_m;
    for i in 0..3 {
        assert!((a[i] - b[i]).abs() < 1e-9);
    }
    // Sideways gravity makes the bend three-dimensional: the models part.
    let sideways = FkInput {
        gravity: Gravity::new([0.0, -1.0, 0.0]).unwrap(),
        load_kg: 0.02,
        ..FkInput::new([2.0, 0.0, 0.0])
    };
    let a = fk(&section, &sideways).tip_position_m;
    let b = fk(&tip, &sideways).tip_position_m;
    let d = ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt();
    assert!(d > 1e-4, "models differ by only {d} m");
}

#[test]
fn friction_reduces_the_bend_and_gives_hysteresis() {
    let plain = Robot::paper();
    let rough = Robot {
        friction: Friction::Capstan { mu: 0.2 },
        ..plain
    };
    let pull = FkInput::new([2.5, 0.0, 0.0]);
    let pay = FkInput {
        motion: [TendonMotion::PayOut; 3],
        ..pull
    };
    let b0 = fk(&plain, &pull).bend_angle_rad;
    let sol_in = fk(&rough, &pull);
    let sol_out = fk(&rough, &pay);
    assert!(sol_in.bend_angle_rad < b0 && b0 < sol_out.bend_angle_rad);
    // The effective tension is exactly F·exp(−μφ) at the solved bend.
    let expect = 2.5 * (-0.2 * sol_in.bend_angle_rad).exp();
    assert!((sol_in.effective_tensions_n[0] - expect).abs() < 1e-8);
}

#[test]
fn ik_of_an_xyz_target_off_the_surface_returns_the_nearest_point() {
    let robot = Robot::paper();
    let on = fk(&robot, &FkInput::new([1.2, 0.4, 0.0])).tip_position_m;
    // Move the target 5 mm along −Z (off the surface): the answer is close to `on`.
    let target = [on[0], on[1], on[2] - 5e-3];
    let ik = robot
        .inverse(
            &IkInput {
                target: Target::Xyz(target),
                ..IkInput::xy(0.0, 0.0)
            },
            &mut Guess::default(),
        )
        .unwrap();
    assert!(!ik.reachable);
    assert!(
        ik.distance_m > 1e-3 && ik.distance_m <= 5e-3 + 1e-9,
        "{}",
        ik.distance_m
    );
    // An XYZ target on the surface is reached exactly.
    let ik = robot
        .inverse(
            &IkInput {
                target: Target::Xyz(on),
                ..IkInput::xy(0.0, 0.0)
            },
            &mut Guess::default(),
        )
        .unwrap();
    assert!(ik.reachable && ik.distance_m < 1e-9);
    assert!((ik.tensions_n[0] - 1.2).abs() < 1e-6 && (ik.tensions_n[1] - 0.4).abs() < 1e-6);
}

#[test]
fn ik_beyond_the_workspace_flags_the_target_and_stops_at_the_greatest_reach() {
    let robot = Robot::paper();
    let ik = robot
        .inverse(&IkInput::xy(0.2, 0.0), &mut Guess::default())
        .unwrap();
    assert!(!ik.reachable);
    let reach = ik.tip_position_m[0];
    assert!(reach > 0.07 && reach < 0.1, "greatest reach {reach}");
    assert!((ik.distance_m - (0.2 - reach)).abs() < 1e-9);
    // Points a little inside that reach are reachable.
    let inside = robot
        .inverse(&IkInput::xy(reach - 2e-3, 0.0), &mut Guess::default())
        .unwrap();
    assert!(inside.reachable);
    assert!(matches!(
        ik.require_reachable(robot.max_tension_n),
        Err(Error::TargetUnreachable { .. })
    ));
}

#[test]
fn ik_returns_the_smaller_bend_where_an_xy_target_has_two_answers() {
    // 7 N on tendon 1 bends the hanging robot past its greatest lateral reach.
    let robot = Robot::paper();
    let far = fk(&robot, &FkInput::new([7.0, 0.0, 0.0]));
    let ik = robot
        .inverse(
            &IkInput::xy(far.tip_position_m[0], far.tip_position_m[1]),
            &mut Guess::default(),
        )
        .unwrap();
    assert!(ik.reachable);
    assert!(ik.bend_angle_rad < far.bend_angle_rad - 0.5);
    assert!(ik.tensions_n[0] < 7.0);
    // Both shapes put the tip over the same XY point.
    assert!((ik.tip_position_m[0] - far.tip_position_m[0]).abs() < 1e-9);
}

#[test]
fn ik_warm_start_follows_a_path() {
    let robot = Robot::paper();
    let mut guess = Guess::default();
    for k in 0..50 {
        let a = k as f64 / 50.0 * std::f64::consts::TAU;
        let (x, y) = (0.04 * a.cos(), 0.04 * a.sin());
        let ik = robot.inverse(&IkInput::xy(x, y), &mut guess).unwrap();
        assert!(ik.reachable, "point {k}");
        assert!(ik.tensions_n.iter().filter(|&&t| t > 1e-9).count() <= 2);
        let check = fk(&robot, &FkInput::new(ik.tensions_n)).tip_position_m;
        assert!((check[0] - x).abs() < 1e-9 && (check[1] - y).abs() < 1e-9);
    }
}

#[test]
fn ik_with_load_and_pretension_round_trips() {
    let robot = Robot {
        friction: Friction::Capstan { mu: 0.15 },
        ..Robot::paper()
    };
    let input = IkInput {
        load_kg: 0.02,
        pretension_n: 0.3,
        ..IkInput::xy(-0.02, 0.03)
    };
    let ik = robot.inverse(&input, &mut Guess::default()).unwrap();
    assert!(ik.reachable);
    assert!(ik.tensions_n.iter().all(|&t| t >= 0.3));
    let back = fk(
        &robot,
        &FkInput {
            load_kg: 0.02,
            ..FkInput::new(ik.tensions_n)
        },
    );
    assert!((back.tip_position_m[0] + 0.02).abs() < 1e-9);
    assert!((back.tip_position_m[1] - 0.03).abs() < 1e-9);
}

#[test]
fn paper_table_3_self_weight_sags_like_the_robot() {
    // Horizontal robot, no tension. Paper, measured: (−12, 119), (−42, 111), (−62, 100),
    // (−74, 91) mm for 0, 10, 20, 30 g. Our model with Table 2 is stiffer at 0 g (see the
    // README); with load it comes within 5 mm.
    let robot = Robot::paper();
    let real = [
        (-12.0, 119.0),
        (-42.0, 111.0),
        (-62.0, 100.0),
        (-74.0, 91.0),
    ];
    let mut last_x = 0.0;
    for (k, load_g) in [0.0, 10.0, 20.0, 30.0].into_iter().enumerate() {
        let input = FkInput {
            load_kg: load_g * 1e-3,
            gravity: Gravity::new([-1.0, 0.0, 0.0]).unwrap(),
            ..FkInput::new([0.0; 3])
        };
        let p = fk(&robot, &input).tip_position_m.map(|v| v * 1e3);
        assert!(p[0] < last_x, "sag grows with load");
        last_x = p[0];
        assert!(p[1].abs() < 1e-9);
        let err = ((p[0] - real[k].0).powi(2) + (p[2] - real[k].1).powi(2)).sqrt();
        assert!(
            err < 5.0,
            "{load_g} g: ours ({:.1}, {:.1}) vs real {:?}",
            p[0],
            p[2],
            real[k]
        );
    }
}

#[test]
fn cold_start_converges_with_heavy_loads_over_the_whole_tension_range() {
    // Newton alone from the straight rod fails on many of these (e.g. 100 g hanging with
    // 4 N on tendon 1); the continuation in `forward` must reach them all.
    let robot = Robot::paper();
    for load_g in [0.0, 100.0, 300.0, 500.0] {
        for tensions in [
            [7.0, 0.0, 0.0],
            [4.0, 0.0, 0.0],
            [3.0, 3.0, 0.0],
            [0.0, 0.0, 0.0],
        ] {
            for g in [[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, 0.0, -1.0]] {
                let input = FkInput {
                    load_kg: load_g * 1e-3,
                    gravity: Gravity::new(g).unwrap(),
                    ..FkInput::new(tensions)
                };
                let sol = robot
                    .forward(&input, &mut Guess::default())
                    .unwrap_or_else(|e| panic!("{load_g} g, {tensions:?} N, g {g:?}: {e}"));
                assert!(sol.residual < 1e-8);
                // The tip stays on the rod's reach.
                let p = sol.tip_position_m;
                assert!((p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt() <= 0.12 + 1e-9);
            }
        }
    }
}
