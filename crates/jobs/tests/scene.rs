//! Scene files: the ready scenes parse and validate, every refusal names its key or thing,
//! the value and the limit, and the world-to-base transform puts things where they are.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use smarod_controller::plan::Shape;
use smarod_cosserat::Robot;
use smarod_jobs::scene::{Scene, SceneError, SourceKind};

const ROOT: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../..");

fn ready(name: &str) -> Scene {
    Scene::load(std::path::Path::new(&format!(
        "{ROOT}/docs/scenes/{name}.toml"
    )))
    .unwrap()
}

/// A one-robot scene with a ball at `ball` and its target at `target` (world mm), `extra`
/// appended to the TOML.
fn scene(ball: [f64; 2], mass_g: f64, target: [f64; 2], extra: &str) -> String {
    format!(
        r#"
[[robots]]
name = "a"
simulator = {{ seed = 0 }}
{extra}
[[objects]]
name = "ball"
mass_g = {mass_g}
radius_mm = 8
at_mm = [{}, {}]
[[targets]]
object = "ball"
at_mm = [{}, {}]
"#,
        ball[0], ball[1], target[0], target[1]
    )
}

#[test]
fn the_ready_scenes_parse_and_validate() {
    let a = ready("fig11a");
    assert_eq!(a.robots.len(), 1);
    assert_eq!(a.robots[0].source(), SourceKind::Simulator);
    assert_eq!(a.obstacles.len(), 3);
    assert_eq!(a.objects[0].mass_g, 10.0);
    a.validate(&Robot::paper()).unwrap();
    let b = ready("fig11b");
    assert_eq!(b.robots.len(), 2);
    b.validate(&Robot::paper()).unwrap();
}

#[test]
fn world_points_and_obstacles_land_in_each_robots_base_frame_in_metres() {
    let b = ready("fig11b");
    // Robot b sits at x = 100 mm turned by 180 degrees: the target 40 mm beyond it along +X
    // is 40 mm along its own -X.
    let p = b.to_base_xy_m(1, [140.0, 0.0]);
    assert!((p[0] + 0.040).abs() < 1e-12 && p[1].abs() < 1e-12, "{p:?}");
    let w = b.to_world_mm(1, [p[0], p[1], 0.1]);
    assert!((w[0] - 140.0).abs() < 1e-9 && w[1].abs() < 1e-9 && (w[2] - 100.0).abs() < 1e-9);
    let a = ready("fig11a");
    let obstacles = a.obstacles_in_base(0).unwrap();
    assert_eq!(obstacles[0].name, "north wall");
    match obstacles[0].shape {
        Shape::Box { min_m, max_m } => {
            assert!((min_m[0] - 0.023).abs() < 1e-12 && (min_m[1] - 0.018).abs() < 1e-12);
            assert!((max_m[2] - 0.200).abs() < 1e-12);
        }
        ref s => panic!("{s:?}"),
    }
    // The table 150 mm below the base: a point 10 mm above it is 10 mm clear.
    assert!((obstacles[2].signed_distance_m([0.0, 0.0, 0.140]) - 0.010).abs() < 1e-12);
}

#[test]
fn an_object_over_the_load_limit_is_refused_with_the_limit() {
    let s = Scene::parse(&scene([-40.0, 0.0], 600.0, [40.0, 0.0], "")).unwrap();
    let e = s.validate(&Robot::paper()).unwrap_err();
    assert!(
        matches!(e, SceneError::TooHeavy { limit_g, .. } if limit_g == 500.0),
        "{e}"
    );
    assert!(
        e.to_string().contains("600 g") && e.to_string().contains("500 g"),
        "{e}"
    );
}

#[test]
fn a_pick_or_target_point_off_the_workspace_is_refused_with_the_reach() {
    let s = Scene::parse(&scene([-150.0, 0.0], 10.0, [40.0, 0.0], "")).unwrap();
    let e = s.validate(&Robot::paper()).unwrap_err();
    let SceneError::OffWorkspace {
        radius_mm,
        reach_mm,
        ref what,
        ..
    } = e
    else {
        panic!("{e}")
    };
    assert_eq!(what, "object 'ball'");
    assert!((radius_mm - 150.0).abs() < 1e-9);
    // The paper robot reaches 84 mm along +X with 10 g (docs/planning.md).
    assert!((60.0..100.0).contains(&reach_mm), "{e}");
    let s = Scene::parse(&scene([-40.0, 0.0], 10.0, [0.0, 120.0], "")).unwrap();
    let e = s.validate(&Robot::paper()).unwrap_err().to_string();
    assert!(
        e.starts_with("target of 'ball' at (0.0, 120.0) mm is off the workspace"),
        "{e}"
    );
}

#[test]
fn overlapping_bases_are_refused() {
    let extra = "[[robots]]\nname = \"b\"\nbase_mm = [15, 0, 0]\nport = \"/dev/ttyACM0\"\n";
    let s = Scene::parse(&scene([-40.0, 0.0], 10.0, [40.0, 0.0], extra)).unwrap();
    let e = s.validate(&Robot::paper()).unwrap_err();
    assert!(
        matches!(e, SceneError::Overlap { distance_mm, min_mm, .. } if distance_mm == 15.0 && min_mm == 20.0),
        "{e}"
    );
}

#[test]
fn a_target_of_an_unknown_object_is_refused_naming_the_objects_there_are() {
    let text = scene([-40.0, 0.0], 10.0, [40.0, 0.0], "")
        .replace("object = \"ball\"", "object = \"cube\"");
    let e = Scene::parse(&text)
        .unwrap()
        .validate(&Robot::paper())
        .unwrap_err()
        .to_string();
    assert_eq!(
        e,
        "targets[0].object = \"cube\": no such object (the scene has: ball)"
    );
}

#[test]
fn values_out_of_range_and_unknown_keys_are_refused_naming_the_key() {
    let base = scene([-40.0, 0.0], 10.0, [40.0, 0.0], "");
    for (from, to, needle) in [
        (
            "radius_mm = 8",
            "radius_mm = -1",
            "objects[0].radius_mm = -1: must be within 0 (exclusive)..=100 mm",
        ),
        ("mass_g = 10", "mass_g = nan", "objects[0].mass_g = NaN"),
        (
            "at_mm = [-40, 0]",
            "at_mm = [-4e6, 0]",
            "objects[0].at_mm = [-4000000, 0]: every coordinate must be finite and within ±10000 mm",
        ),
        (
            "simulator = { seed = 0 }",
            "",
            "give exactly one of simulator, port",
        ),
        (
            "simulator = { seed = 0 }",
            "simulator = { seed = 0 }\nport = \"/dev/ttyACM0\"",
            "robots[0].simulator/port = 2 given",
        ),
        (
            "simulator = { seed = 0 }",
            "robot_file = \"robot.toml\"",
            "robots[0].simulator/port = 0 given",
        ),
        (
            "mass_g = 10",
            "mass_g = 10\ncolour = \"red\"",
            "unknown field `colour`",
        ),
    ] {
        let text = base.replacen(from, to, 1);
        assert_ne!(text, base, "{from}");
        let e = Scene::parse(&text).unwrap_err().to_string();
        assert!(e.contains(needle), "{to}: {e}");
        assert_eq!(e.lines().count(), 1, "{e}");
    }
    let e = Scene::parse("[[robots]]\nname = \"a\"\nsimulator = {}\n[[obstacles]]\nname = \"w\"\nkind = \"box\"\nmin_mm = [0, 0, 0]\nmax_mm = [1, 0, 1]\n")
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("obstacles[0].max_mm = [1, 0, 1]: must exceed min_mm [0, 0, 0]"),
        "{e}"
    );
    let e = Scene::parse("[[robots]]\nname = \"a\"\nsimulator = {}\n[[obstacles]]\nname = \"w\"\nkind = \"sphere\"\n")
        .unwrap_err();
    assert!(matches!(e, SceneError::Parse { line: 4..=6, .. }), "{e}");
    assert!(
        Scene::parse("robots = []")
            .unwrap_err()
            .to_string()
            .contains("at least one")
    );
}

#[test]
fn a_box_beside_a_robot_turned_off_the_axes_is_refused_naming_the_box() {
    let mut s = ready("fig11a");
    s.robots[0].yaw_deg = 30.0;
    let e = s.obstacles_in_base(0).unwrap_err().to_string();
    assert!(
        e.starts_with("robots[0].yaw_deg = 30: obstacles[0] 'north wall' is a box"),
        "{e}"
    );
    s.robots[0].yaw_deg = 90.0;
    let o = s.obstacles_in_base(0).unwrap();
    // Turned by 90 degrees, the robot sees the world's +Y as its +X and the world's +X as its
    // -Y: the wall at world x = 23..27, y = 18..80 mm is at its x = 18..80, y = -27..-23 mm.
    let Shape::Box { min_m, max_m } = o[0].shape else {
        panic!()
    };
    assert!(
        (min_m[0] - 0.018).abs() < 1e-12 && (max_m[0] - 0.080).abs() < 1e-12,
        "{min_m:?} {max_m:?}"
    );
    assert!((min_m[1] + 0.027).abs() < 1e-12 && (max_m[1] + 0.023).abs() < 1e-12);
}

#[test]
fn a_scene_built_in_code_gets_the_files_checks_when_validated() {
    let mut s = ready("fig11a");
    s.robots.clear();
    let e = s.validate(&Robot::paper()).unwrap_err().to_string();
    assert!(e.contains("a scene needs at least one [[robots]]"), "{e}");
    let mut s = ready("fig11a");
    s.objects[0].radius_mm = f64::NAN;
    let e = s.validate(&Robot::paper()).unwrap_err().to_string();
    assert!(e.starts_with("objects[0].radius_mm = NaN"), "{e}");
}
