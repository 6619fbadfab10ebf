//! Whole-body planning on the workspace surface: obstacle distances, clearance, A* with
//! line-of-sight smoothing against a dense grid, and the refusals.
#![allow(clippy::unwrap_used, clippy::panic)] // tests may unwrap (STANDARDS.md), helpers included

use smarod_controller::plan::{
    Blocking, BodyModel, Endpoint, Obstacle, PlanError, PlanOptions, Search, backbone_clearance,
    body_clearance, grid_path, plan, reach_m,
};
use smarod_controller::trajectory::{ProjectionOptions, project};
use smarod_cosserat::{Gravity, Guess, IkInput, Robot, Target};

const LOAD_KG: f64 = 0.010;
const PRETENSION_N: f64 = 0.2;
const DISK_RADIUS_M: f64 = 0.010;
const MARGIN_M: f64 = 0.002;
const START_M: [f64; 2] = [-0.050, 0.0];
const GOAL_M: [f64; 2] = [0.050, 0.0];

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol
}

fn options() -> PlanOptions {
    let mut o = PlanOptions::new(BodyModel::new(DISK_RADIUS_M, MARGIN_M));
    o.load_kg = LOAD_KG;
    o.pretension_n = PRETENSION_N;
    // Faster than the tracking default so the test's reference has fewer samples to check.
    o.max_speed_m_per_s = 2e-3;
    o
}

/// Two thin walls in the plane x = 0, from z = 75 mm (below the base) down, with a slot
/// between y = `slot_m[0]` and y = `slot_m[1]`.
fn walls(slot_m: [f64; 2]) -> Vec<Obstacle> {
    vec![
        Obstacle::cuboid("lower wall", [-0.002, -0.2, 0.075], [0.002, slot_m[0], 0.3]),
        Obstacle::cuboid("upper wall", [-0.002, slot_m[1], 0.075], [0.002, 0.2, 0.3]),
    ]
}

/// Body clearance of the configuration at tip `xy_m`, from IK then FK, as the planner does.
fn clearance_at(xy_m: [f64; 2], obstacles: &[Obstacle], o: &PlanOptions) -> f64 {
    let robot = Robot::paper();
    let mut guess = Guess::default();
    let ik = robot
        .inverse(
            &IkInput {
                target: Target::Xy(xy_m),
                load_kg: o.load_kg,
                gravity: o.gravity,
                pretension_n: o.pretension_n,
            },
            &mut guess,
        )
        .unwrap();
    assert!(ik.reachable);
    body_clearance(
        &robot,
        obstacles,
        &o.body,
        ik.tensions_n,
        o.load_kg,
        o.gravity,
        &mut guess,
    )
    .unwrap()
    .clearance_m
}

#[test]
fn box_signed_distance_matches_hand_values() {
    let b = Obstacle::cuboid("b", [0.0, 0.0, 0.0], [0.02, 0.04, 0.06]);
    // In front of a face: the distance to that face.
    assert!(close(b.signed_distance_m([0.03, 0.02, 0.03]), 0.01, 1e-15));
    // Beyond an edge: the distance to the edge, sqrt(3² + 4²) mm.
    assert!(close(
        b.signed_distance_m([-0.003, 0.044, 0.03]),
        0.005,
        1e-15
    ));
    // Beyond a corner: sqrt(1 + 4 + 4) = 3 mm.
    assert!(close(
        b.signed_distance_m([0.021, 0.042, 0.062]),
        0.003,
        1e-15
    ));
    // Inside: minus the distance to the nearest face (x = 0 face, 4 mm).
    assert!(close(
        b.signed_distance_m([0.004, 0.02, 0.03]),
        -0.004,
        1e-15
    ));
    // On the surface.
    assert!(close(b.signed_distance_m([0.02, 0.01, 0.01]), 0.0, 1e-15));
}

#[test]
fn cylinder_signed_distance_matches_hand_values() {
    // Vertical, radius 5 mm, z from 10 to 50 mm, axis at (20, 0) mm.
    let c = Obstacle::vertical_cylinder("c", [0.02, 0.0], 0.01, 0.05, 0.005);
    // Beside the mantle: 12 mm from the axis.
    assert!(close(
        c.signed_distance_m([0.02, 0.012, 0.03]),
        0.007,
        1e-15
    ));
    // Above a cap, inside the radius.
    assert!(close(
        c.signed_distance_m([0.021, 0.0, 0.053]),
        0.003,
        1e-15
    ));
    // Beyond the rim: 3 mm out radially and 4 mm beyond the cap: 5 mm.
    assert!(close(
        c.signed_distance_m([0.028, 0.0, 0.054]),
        0.005,
        1e-15
    ));
    // Inside: 2 mm from the mantle, 15 mm from the caps.
    assert!(close(
        c.signed_distance_m([0.023, 0.0, 0.025]),
        -0.002,
        1e-15
    ));
    // Inside near a cap: 1 mm from it.
    assert!(close(
        c.signed_distance_m([0.02, 0.0, 0.011]),
        -0.001,
        1e-15
    ));

    // Any axis: along (1, 1, 0)/sqrt(2) from the origin, 10 mm long, radius 2 mm.
    let a = 0.01 / 2f64.sqrt();
    let d = Obstacle::cylinder("d", [0.0; 3], [a, a, 0.0], 0.002);
    // 6 mm above the axis's middle: 4 mm out.
    assert!(close(
        d.signed_distance_m([0.5 * a, 0.5 * a, 0.006]),
        0.004,
        1e-15
    ));
    // 3 mm past the far cap along the axis.
    let u = 1.0 / 2f64.sqrt();
    assert!(close(
        d.signed_distance_m([a + 0.003 * u, a + 0.003 * u, 0.0]),
        0.003,
        1e-15
    ));
}

#[test]
fn half_space_signed_distance_matches_hand_values() {
    // A floor 130 mm below the base, free space toward the base (normal −Z), any normal length.
    let floor = Obstacle::half_space("floor", [0.0, 0.0, 0.13], [0.0, 0.0, -2.0]);
    assert!(close(
        floor.signed_distance_m([0.01, 0.02, 0.12]),
        0.01,
        1e-15
    ));
    assert!(close(
        floor.signed_distance_m([0.0, 0.0, 0.135]),
        -0.005,
        1e-15
    ));
    // A tilted plane through (10, 0, 0) mm with normal (1, 1, 0): (30, 20, 5) mm is
    // (20 + 20)/sqrt(2) mm in front of it.
    let wall = Obstacle::half_space("wall", [0.01, 0.0, 0.0], [1.0, 1.0, 0.0]);
    assert!(close(
        wall.signed_distance_m([0.03, 0.02, 0.005]),
        0.04 / 2f64.sqrt(),
        1e-15
    ));
}

#[test]
fn straight_rod_clearance_is_found_at_the_tip_and_against_the_nearest_obstacle() {
    let robot = Robot::paper();
    let body = BodyModel::new(0.005, 0.001);
    let obstacles = vec![
        // Far to the side: 40 − 10 − 5 = 25 mm from the inflated body.
        Obstacle::vertical_cylinder("post", [0.04, 0.0], 0.0, 0.2, 0.01),
        // The floor 130 mm below the base: the tip at 120 mm is 10 − 5 = 5 mm from it.
        Obstacle::half_space("floor", [0.0, 0.0, 0.13], [0.0, 0.0, -1.0]),
    ];
    let c = body_clearance(
        &robot,
        &obstacles,
        &body,
        [0.0; 3],
        0.0,
        Gravity::HANGING,
        &mut Guess::default(),
    )
    .unwrap();
    assert_eq!(c.obstacle, Some(1));
    assert!(close(c.clearance_m, 0.005, 1e-9), "{}", c.clearance_m);
    assert!(close(c.arc_length_m, 0.12, 1e-12), "{}", c.arc_length_m);
    // Each obstacle's own minimum.
    let mut per = [0.0; 2];
    let backbone: Vec<[f64; 3]> = (0..=16)
        .map(|k| [0.0, 0.0, 0.12 * k as f64 / 16.0])
        .collect();
    let c2 = backbone_clearance(&backbone, 0.12, &obstacles, &body, Some(&mut per));
    assert!(
        close(per[0], 0.025, 1e-12) && close(per[1], 0.005, 1e-12),
        "{per:?}"
    );
    assert_eq!(c2.obstacle, Some(1));
}

#[test]
fn slot_path_keeps_the_margin_and_is_within_1_2x_of_a_dense_grid() {
    let robot = Robot::paper();
    let o = options();
    let obstacles = walls([0.005, 0.065]);
    // The straight line is blocked: its middle (the straight rod) runs through the wall.
    let mid = clearance_at([0.0, 0.0], &obstacles, &o);
    assert!(mid < MARGIN_M, "straight line's middle has {mid} m");

    let t0 = std::time::Instant::now();
    let p = plan(&robot, &obstacles, START_M, GOAL_M, &o).unwrap();
    let planning_s = t0.elapsed().as_secs_f64();

    // Every sample of the reference, solved again independently (FK at the plan's
    // tensions), keeps the margin.
    let mut guess = Guess::default();
    let mut min = f64::INFINITY;
    for (w, t) in p.trajectory.points.iter().zip(&p.tensions_n) {
        let c = body_clearance(
            &robot, &obstacles, &o.body, *t, o.load_kg, o.gravity, &mut guess,
        )
        .unwrap();
        assert!(
            c.clearance_m >= MARGIN_M,
            "sample at {:?} m has {} m",
            w.xy_m,
            c.clearance_m
        );
        min = min.min(c.clearance_m);
    }
    assert_eq!(p.trajectory.points.len(), p.tensions_n.len());
    // The guard covers the configurations between two checks: the clearance changes by less
    // than guard_m over a check step of tip motion (the largest rate over the samples).
    let rate = p
        .trajectory
        .points
        .windows(2)
        .zip(p.clearance_m.windows(2))
        .filter_map(|(w, c)| {
            let d = (w[1].xy_m[0] - w[0].xy_m[0]).hypot(w[1].xy_m[1] - w[0].xy_m[1]);
            (d > 1e-6).then(|| (c[1] - c[0]).abs() / d)
        })
        .fold(0.0, f64::max);
    println!("largest clearance change per tip travel: {rate:.3} mm/mm");
    assert!(
        rate * o.check_step_m < o.guard_m,
        "{rate} m/m over {} m steps",
        o.check_step_m
    );
    assert!(close(min, p.min_clearance.clearance_m, 1e-9));
    // It goes through the slot: some sample crosses x = 0 between the walls.
    let crossing = p
        .trajectory
        .points
        .windows(2)
        .find(|w| w[0].xy_m[0] < 0.0 && w[1].xy_m[0] >= 0.0)
        .unwrap();
    assert!(
        crossing
            .iter()
            .all(|w| (0.005..=0.065).contains(&w.xy_m[1])),
        "crosses x = 0 at {:?}",
        crossing[1].xy_m
    );

    // The dense reference: a 4x finer grid, plain Dijkstra, no smoothing.
    let mut dense = o;
    dense.cell_m = o.cell_m / 4.0;
    dense.check_step_m = dense.cell_m;
    let g = grid_path(
        &robot,
        &obstacles,
        START_M,
        GOAL_M,
        &dense,
        Search::Dijkstra,
    )
    .unwrap();
    let ratio = p.length_m / g.length_m;
    println!(
        "slot: plan {:.2} mm ({} corners), dense grid {:.2} mm, ratio {ratio:.3}; min clearance \
         {:.2} mm over {} samples, at s = {:.1} mm from obstacle {:?}; planning {planning_s:.3} s, \
         {} of {} nodes, {} segment checks",
        p.length_m * 1e3,
        p.corners_m.len(),
        g.length_m * 1e3,
        min * 1e3,
        p.trajectory.points.len(),
        p.min_clearance.arc_length_m * 1e3,
        p.min_clearance.obstacle,
        p.stats.nodes_evaluated,
        p.stats.nodes_in_disc,
        p.stats.segment_checks
    );
    assert!(ratio <= 1.2, "plan is {ratio} times the dense grid's path");
    // Smoothing did shorten the coarse grid path.
    let grid_len: f64 = p
        .grid_path_m
        .windows(2)
        .map(|w| (w[0][0] - w[1][0]).hypot(w[0][1] - w[1][1]))
        .sum();
    assert!(p.length_m < grid_len, "{} vs {grid_len}", p.length_m);
}

#[test]
fn timing_is_speed_limited_rest_to_rest_and_projects_onto_the_surface() {
    let robot = Robot::paper();
    let o = options();
    let obstacles = walls([0.005, 0.065]);
    let p = plan(&robot, &obstacles, START_M, GOAL_M, &o).unwrap();
    let t = &p.trajectory;
    assert!(t.max_speed_m_per_s() <= o.max_speed_m_per_s * (1.0 + 1e-9));
    // Rest-to-rest quintic on every segment: T = 1.875 D / v_max each.
    let expected: f64 = p
        .corners_m
        .windows(2)
        .map(|w| 1.875 * (w[0][0] - w[1][0]).hypot(w[0][1] - w[1][1]) / o.max_speed_m_per_s)
        .sum();
    assert!(close(t.duration_s(), expected, 1e-9), "{}", t.duration_s());
    // Starts and ends where asked, and slowly: the first and last steps are far below v_max.
    let first = t.points[1].xy_m;
    let step = (first[0] - START_M[0]).hypot(first[1] - START_M[1]) / t.points[1].time_s;
    assert!(step < 0.05 * o.max_speed_m_per_s, "first step {step} m/s");
    assert_eq!(t.points[0].xy_m, START_M);
    assert_eq!(t.points.last().unwrap().xy_m, GOAL_M);
    // The tracking loop's projection takes it as it is and gives the plan's tensions.
    let proj = project(
        t,
        &robot,
        &ProjectionOptions {
            load_kg: o.load_kg,
            gravity: o.gravity,
            pretension_n: o.pretension_n,
        },
    )
    .unwrap();
    let worst = proj
        .tensions_n
        .iter()
        .zip(&p.tensions_n)
        .flat_map(|(a, b)| (0..3).map(move |i| (a[i] - b[i]).abs()))
        .fold(0.0, f64::max);
    assert!(worst < 1e-6, "tensions differ by {worst} N");
}

#[test]
fn a_slot_too_narrow_is_refused_naming_the_wall_on_the_straight_line() {
    let robot = Robot::paper();
    let o = options();
    // 15 mm of slot for a body 20 mm across plus margins.
    let obstacles = walls([0.020, 0.035]);
    let err = plan(&robot, &obstacles, START_M, GOAL_M, &o).unwrap_err();
    let PlanError::NoPath {
        obstacle,
        ref name,
        at_xy_mm,
        reason,
    } = err
    else {
        panic!("expected NoPath, got {err}");
    };
    println!("{err}");
    // Removing the lower wall opens the straight line; removing the upper one only a detour.
    assert_eq!((obstacle, name.as_str()), (0, "lower wall"));
    assert_eq!(reason, Blocking::Sole);
    // Where it blocks: that configuration's body really is too close to the lower wall.
    let at = [at_xy_mm[0] * 1e-3, at_xy_mm[1] * 1e-3];
    let c = clearance_at(at, &obstacles[..1], &o);
    assert!(c < o.body.margin_m + o.guard_m, "{c} m at {at_xy_mm:?} mm");
    assert!(err.to_string().contains("lower wall"));
}

#[test]
fn two_walls_that_each_block_alone_are_told_apart_by_the_straight_line() {
    let robot = Robot::paper();
    let o = options();
    // Two full walls, the second thicker: removing either leaves the other blocking.
    let obstacles = vec![
        Obstacle::cuboid("thin wall", [-0.002, -0.2, 0.075], [0.002, 0.2, 0.3]),
        Obstacle::cuboid("thick wall", [-0.003, -0.2, 0.075], [0.003, 0.2, 0.3]),
    ];
    let err = plan(&robot, &obstacles, START_M, GOAL_M, &o).unwrap_err();
    let PlanError::NoPath {
        obstacle,
        reason: Blocking::StraightLine { fraction },
        ..
    } = err
    else {
        panic!("expected NoPath on the straight line, got {err}");
    };
    println!("{err}");
    // Count, independently, how much of the straight line each wall alone blocks.
    let steps = 100;
    let blocked = |k: usize| {
        (0..=steps)
            .filter(|&q| {
                let t = q as f64 / steps as f64;
                let p = [
                    START_M[0] + t * (GOAL_M[0] - START_M[0]),
                    START_M[1] + t * (GOAL_M[1] - START_M[1]),
                ];
                clearance_at(p, &obstacles[k..=k], &o) < o.body.margin_m + o.guard_m
            })
            .count() as f64
            / (steps + 1) as f64
    };
    let (thin, thick) = (blocked(0), blocked(1));
    assert!(thick > thin, "thin {thin}, thick {thick}");
    assert_eq!(obstacle, 1);
    assert!(close(fraction, thick, 0.03), "{fraction} vs {thick}");
}

#[test]
fn an_unreachable_goal_is_refused_with_the_reach() {
    let robot = Robot::paper();
    let o = options();
    let reach = reach_m(&robot, 0.0, &o);
    let goal = [reach + 0.005, 0.0];
    let err = plan(&robot, &walls([0.005, 0.065]), START_M, goal, &o).unwrap_err();
    let PlanError::Unreachable {
        which,
        radius_mm,
        reach_mm,
        off_surface_mm,
        ..
    } = err
    else {
        panic!("expected Unreachable, got {err}");
    };
    assert_eq!(which, Endpoint::Goal);
    assert!(close(radius_mm, goal[0] * 1e3, 1e-9));
    assert!(close(reach_mm, reach * 1e3, 0.02), "{reach_mm} vs {reach}");
    assert!(off_surface_mm > 0.0);
    // The reach is the inverse kinematics' own limit: just inside it the point is reachable.
    let mut g = Guess::default();
    let mut ik = IkInput::xy(reach - 1e-4, 0.0);
    ik.load_kg = o.load_kg;
    ik.pretension_n = o.pretension_n;
    assert!(robot.inverse(&ik, &mut g).unwrap().reachable);
    let msg = err.to_string();
    assert!(
        msg.contains("goal") && msg.contains(&format!("{reach_mm:.2}")),
        "{msg}"
    );
}

#[test]
fn a_start_inside_the_wall_is_refused_with_the_clearance_and_the_margin() {
    let robot = Robot::paper();
    let o = options();
    let err = plan(&robot, &walls([0.005, 0.065]), [0.0, 0.0], GOAL_M, &o).unwrap_err();
    let PlanError::EndpointBlocked {
        which,
        ref name,
        clearance_mm,
        required_mm,
        ..
    } = err
    else {
        panic!("expected EndpointBlocked, got {err}");
    };
    assert_eq!((which, name.as_str()), (Endpoint::Start, "lower wall"));
    assert!(clearance_mm < required_mm);
    assert!(close(required_mm, (MARGIN_M + o.guard_m) * 1e3, 1e-12));
}

#[test]
fn bad_inputs_are_typed_errors_not_panics() {
    let robot = Robot::paper();
    let o = options();
    let obstacles = walls([0.005, 0.065]);
    let nan = plan(&robot, &obstacles, [f64::NAN, 0.0], GOAL_M, &o).unwrap_err();
    assert!(matches!(nan, PlanError::BadOption { .. }), "{nan}");
    let mut heavy = o;
    heavy.load_kg = 0.6;
    let e = plan(&robot, &obstacles, START_M, GOAL_M, &heavy).unwrap_err();
    assert!(
        matches!(e, PlanError::BadOption { name: "load_kg", value, .. } if value == 0.6),
        "{e}"
    );
    let mut coarse = o;
    coarse.cell_m = 0.0;
    assert!(matches!(
        plan(&robot, &obstacles, START_M, GOAL_M, &coarse),
        Err(PlanError::BadOption { name: "cell_m", .. })
    ));
    let flat = vec![Obstacle::cuboid("flat", [0.0; 3], [0.01, 0.0, 0.01])];
    let e = plan(&robot, &flat, START_M, GOAL_M, &o).unwrap_err();
    assert!(matches!(e, PlanError::BadObstacle { index: 0, .. }), "{e}");
    let no_normal = vec![Obstacle::half_space("p", [0.0; 3], [0.0; 3])];
    assert!(matches!(
        plan(&robot, &no_normal, START_M, GOAL_M, &o),
        Err(PlanError::BadObstacle { .. })
    ));
    let no_radius = vec![Obstacle::vertical_cylinder("c", [0.0; 2], 0.0, 0.1, -1.0)];
    assert!(matches!(
        plan(&robot, &no_radius, START_M, GOAL_M, &o),
        Err(PlanError::BadObstacle { .. })
    ));
}

#[test]
fn without_obstacles_the_plan_is_the_straight_line() {
    let robot = Robot::paper();
    let o = options();
    let p = plan(&robot, &[], START_M, GOAL_M, &o).unwrap();
    assert_eq!(p.corners_m, vec![START_M, GOAL_M]);
    assert!(close(p.length_m, 0.1, 1e-12));
    assert_eq!(p.min_clearance.obstacle, None);
}

/// A small deterministic generator (no dependency): xorshift64*.
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        (self.0.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 11) as f64 / (1u64 << 53) as f64
    }
    fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.next()
    }
}

#[test]
fn random_scenes_give_a_clear_plan_or_a_typed_refusal() {
    let robot = Robot::paper();
    let mut o = options();
    o.cell_m = 4e-3;
    let mut rng = Rng(0x5eed_2222);
    let (mut planned, mut refused, mut detours, mut no_path) = (0, 0, 0, 0);
    for _ in 0..12 {
        let mut obstacles = Vec::new();
        for k in 0..5 {
            let c = [
                rng.range(-0.06, 0.06),
                rng.range(-0.06, 0.06),
                rng.range(0.07, 0.13),
            ];
            let h = [
                rng.range(0.002, 0.015),
                rng.range(0.002, 0.015),
                rng.range(0.005, 0.04),
            ];
            obstacles.push(match k % 3 {
                0 => Obstacle::cuboid(
                    "box",
                    [c[0] - h[0], c[1] - h[1], c[2] - h[2]],
                    [c[0] + h[0], c[1] + h[1], c[2] + h[2]],
                ),
                1 => Obstacle::cylinder(
                    "post",
                    [c[0], c[1], c[2]],
                    [c[0] + h[0], c[1] - h[1], c[2] + h[2]],
                    h[0],
                ),
                _ => Obstacle::half_space(
                    "floor",
                    [0.0, 0.0, rng.range(0.14, 0.2)],
                    [rng.range(-0.3, 0.3), rng.range(-0.3, 0.3), -1.0],
                ),
            });
        }
        // Endpoints drawn until a pair is not refused outright (at most 10 tries).
        for _ in 0..10 {
            let mut end = || {
                let (r, a) = (rng.range(0.0, 0.085), rng.range(0.0, std::f64::consts::TAU));
                [r * a.cos(), r * a.sin()]
            };
            let (start, goal) = (end(), end());
            match plan(&robot, &obstacles, start, goal, &o) {
                Ok(p) => {
                    planned += 1;
                    detours += usize::from(p.corners_m.len() > 2);
                    assert_eq!(p.trajectory.points[0].xy_m, start);
                    assert_eq!(p.trajectory.points.last().unwrap().xy_m, goal);
                    assert!(p.clearance_m.iter().all(|&c| c >= MARGIN_M));
                    assert!(p.trajectory.max_speed_m_per_s() <= o.max_speed_m_per_s * (1.0 + 1e-9));
                    break;
                }
                Err(e @ PlanError::NoPath { .. }) => {
                    no_path += 1;
                    println!("refused: {e}");
                    break;
                }
                Err(e) => {
                    refused += 1;
                    assert!(
                        matches!(
                            e,
                            PlanError::Unreachable { .. } | PlanError::EndpointBlocked { .. }
                        ),
                        "{e}"
                    );
                    assert!(!e.to_string().is_empty());
                }
            }
        }
    }
    println!(
        "random scenes: {planned} planned ({detours} around an obstacle), {no_path} without a \
         path, {refused} endpoints refused"
    );
    assert!(planned + no_path > 0);
    // The scenes do exercise the search, not only the straight line.
    assert!(detours >= 1);
}

/// A ball carried under the cup is part of the body: a floor 15 mm below the straight rod's
/// tip leaves the 10 mm disks 5 mm, and an 8 mm ball under the cup (its centre 8 mm beyond
/// the tip, its bottom 16 mm) 1 mm into it.
#[test]
fn a_ball_under_the_cup_counts_in_the_clearance() {
    let backbone: Vec<[f64; 3]> = (0..17).map(|k| [0.0, 0.0, 0.0075 * k as f64]).collect();
    let floor = vec![Obstacle::half_space(
        "floor",
        [0.0, 0.0, 0.135],
        [0.0, 0.0, -1.0],
    )];
    let mut body = BodyModel::new(0.010, 0.002);
    let c = backbone_clearance(&backbone, 0.120, &floor, &body, None);
    assert!((c.clearance_m - 0.005).abs() < 1e-12, "{c:?}");
    body.payload_radius_m = 0.008;
    let c = backbone_clearance(&backbone, 0.120, &floor, &body, None);
    assert!((c.clearance_m + 0.001).abs() < 1e-12, "{c:?}");
    assert!((c.arc_length_m - 0.128).abs() < 1e-12 && (c.point_m[2] - 0.128).abs() < 1e-12);
}
