//! Every error variant is reachable through the public API.

use smarod_cosserat::{
    Error, FkInput, Friction, Gravity, Guess, IkInput, Robot, SolverOptions, Target, Tendons,
    allocate,
};

fn fk(robot: &Robot, input: FkInput) -> Result<smarod_cosserat::FkSolution, Error> {
    robot.forward(&input, &mut Guess::default())
}

#[test]
fn nan_tension_is_non_finite() {
    let e = fk(&Robot::paper(), FkInput::new([f64::NAN, 0.0, 0.0])).unwrap_err();
    assert_eq!(e, Error::NonFinite { what: "tension" });
    assert!(e.to_string().contains("not a finite number"));
}

#[test]
fn nine_newtons_is_out_of_range() {
    let e = fk(&Robot::paper(), FkInput::new([0.0, 9.0, 0.0])).unwrap_err();
    assert_eq!(
        e,
        Error::TensionOutOfRange {
            index: 1,
            tension_n: 9.0,
            max_n: 7.0
        }
    );
    assert!(e.to_string().contains("tension 9 of tendon 2"));
    assert!(e.to_string().contains("0..=7 N"));
    let e = fk(&Robot::paper(), FkInput::new([-0.1, 0.0, 0.0])).unwrap_err();
    assert!(matches!(e, Error::TensionOutOfRange { index: 0, .. }));
}

#[test]
fn load_above_half_a_kilogram_is_out_of_range() {
    let input = FkInput {
        load_kg: 0.6,
        ..FkInput::new([0.0; 3])
    };
    let e = fk(&Robot::paper(), input).unwrap_err();
    assert!(matches!(e, Error::LoadOutOfRange { max_kg, .. } if max_kg == 0.5));
    assert!(e.to_string().contains("600 g"));
    let e = Robot::paper()
        .inverse(
            &IkInput {
                load_kg: -0.001,
                ..IkInput::xy(0.0, 0.0)
            },
            &mut Guess::default(),
        )
        .unwrap_err();
    assert!(matches!(e, Error::LoadOutOfRange { .. }));
}

#[test]
fn zero_or_long_gravity_is_not_unit() {
    assert_eq!(
        Gravity::new([0.0, 0.0, 0.0]).unwrap_err(),
        Error::GravityNotUnit { norm: 0.0 }
    );
    assert!(matches!(
        Gravity::new([0.0, 0.0, 2.0]),
        Err(Error::GravityNotUnit { .. })
    ));
    assert!(matches!(
        Gravity::new([f64::INFINITY, 0.0, 0.0]),
        Err(Error::NonFinite { .. })
    ));
    // Within 1e-3 it is accepted and normalised.
    let g = Gravity::new([0.7072, 0.7072, 0.0]).unwrap();
    let u = g.unit();
    assert!(((u[0] * u[0] + u[1] * u[1] + u[2] * u[2]) - 1.0).abs() < 1e-15);
}

#[test]
fn negative_friction_and_bad_rod_are_invalid_parameters() {
    let robot = Robot {
        friction: Friction::Capstan { mu: -0.1 },
        ..Robot::paper()
    };
    assert!(matches!(
        fk(&robot, FkInput::new([1.0, 0.0, 0.0])),
        Err(Error::InvalidParameter {
            name: "friction mu",
            ..
        })
    ));
    let mut robot = Robot::paper();
    robot.rod.youngs_modulus_pa = 0.0;
    assert!(matches!(
        fk(&robot, FkInput::new([1.0, 0.0, 0.0])),
        Err(Error::InvalidParameter { .. })
    ));
}

#[test]
fn iteration_limit_gives_not_converged_with_the_residual() {
    let robot = Robot {
        solver: SolverOptions {
            tolerance: 1e-9,
            max_iterations: 1,
        },
        ..Robot::paper()
    };
    let e = fk(&robot, FkInput::new([6.0, 1.0, 0.0])).unwrap_err();
    match e {
        Error::NotConverged {
            residual,
            iterations,
        } => {
            assert!(residual > 1e-9);
            assert_eq!(iterations, 1);
        }
        other => panic!("expected NotConverged, got {other:?}"),
    }
}

#[test]
fn degenerate_tendon_routing_gives_a_singular_jacobian() {
    // All three tendons on one side: their arms cannot make a moment toward −X.
    let tendons = Tendons {
        offset_m: 8e-3,
        angles_rad: [0.0, 0.0, 0.0],
    };
    assert_eq!(
        allocate(&tendons, [0.0, -0.01], 0.0).unwrap_err(),
        Error::SingularJacobian
    );
}

#[test]
fn unreachable_target_reports_its_distance() {
    let robot = Robot::paper();
    let ik = robot
        .inverse(
            &IkInput {
                target: Target::Xyz([0.0, 0.0, 0.2]),
                ..IkInput::xy(0.0, 0.0)
            },
            &mut Guess::default(),
        )
        .unwrap();
    assert!(!ik.reachable);
    assert!((ik.distance_m - 0.08).abs() < 1e-9, "{}", ik.distance_m);
    let e = ik.require_reachable(robot.max_tension_n).unwrap_err();
    assert!(
        matches!(e, Error::TargetUnreachable { distance_m } if (distance_m - 0.08).abs() < 1e-9)
    );
    assert!(e.to_string().contains("80.000 mm"));
}

#[test]
fn target_needing_more_than_seven_newtons_is_tension_limited() {
    // With heavy friction the far workspace needs more than the springs can give.
    let robot = Robot {
        friction: Friction::Capstan { mu: 0.5 },
        ..Robot::paper()
    };
    let ik = robot
        .inverse(&IkInput::xy(0.08, 0.0), &mut Guess::default())
        .unwrap();
    assert!(ik.tension_limited && !ik.reachable, "{:?}", ik.tensions_n);
    assert!(matches!(
        ik.require_reachable(robot.max_tension_n),
        Err(Error::TensionOutOfRange { index: 0, .. })
    ));
}

#[test]
fn nan_target_and_moment_are_non_finite() {
    let e = Robot::paper()
        .inverse(&IkInput::xy(f64::NAN, 0.0), &mut Guess::default())
        .unwrap_err();
    assert_eq!(e, Error::NonFinite { what: "target" });
    assert!(matches!(
        allocate(&Tendons::paper(), [f64::NAN, 0.0], 0.0),
        Err(Error::NonFinite { .. })
    ));
}
