//! `smarod task pick-and-place --scene S`: every refusal before anything moves is exit 2 with
//! one line naming the problem; docs/scenes/fig11a.toml on one seed places the ball within
//! 5 mm of the target without a collision of the plant's body.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::process::Command;

const ROOT: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../..");

fn smarod(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_smarod"))
        .args(args)
        .output()
        .expect("run smarod")
}

fn fig11a() -> String {
    std::fs::read_to_string(format!("{ROOT}/docs/scenes/fig11a.toml")).unwrap()
}

/// Runs the task on `text` and expects exit 2 and one line on stderr containing `needle`.
fn refused(text: &str, needle: &str) {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("scene.toml");
    std::fs::write(&path, text).unwrap();
    let out = smarod(&["task", "pick-and-place", "--scene", path.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{needle}: {err}");
    assert!(err.contains(needle), "{needle}: {err}");
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    assert!(
        out.stdout.is_empty(),
        "{}",
        String::from_utf8_lossy(&out.stdout)
    );
}

#[test]
fn unusable_scenes_are_refused_with_exit_2_and_one_line() {
    let a = fig11a();
    let sub = |from: &str, to: &str| {
        let t = a.replacen(from, to, 1);
        assert_ne!(t, a, "{from}");
        t
    };
    refused(
        &sub("mass_g = 10.0", "mass_g = 800.0"),
        "object 'ball' weighs 800 g: more than the 500 g the robot can carry",
    );
    refused(
        &sub("at_mm = [-30.0, 20.0]", "at_mm = [-130.0, 20.0]"),
        "object 'ball' at (-130.0, 20.0) mm is off the workspace",
    );
    refused(
        &sub("object = \"ball\"", "object = \"cube\""),
        "targets[0].object = \"cube\": no such object (the scene has: ball)",
    );
    refused(
        &format!("{a}\n[[robots]]\nname = \"b\"\nbase_mm = [5.0, 0.0, 0.0]\nsimulator = {{}}\n"),
        "robots 'a' and 'b' overlap: their bases are 5.0 mm apart",
    );
    refused(
        &sub("radius_mm = 8.0", "radius_mm = 0.0"),
        "objects[0].radius_mm = 0",
    );
    refused(&sub("yaw_deg = 0.0", "yaw = 0.0"), "unknown field `yaw`");
    refused(
        &sub("simulator = { seed = 0 }", "port = \"/dev/ttyACM0\""),
        "robot 'a' is the robot on /dev/ttyACM0: the task cannot identify it there (no tip tracker); give it its robot_file",
    );
    refused(
        &sub("simulator = { seed = 0 }", "robot_file = \"robot.toml\""),
        "robots[0].simulator/port = 0 given: give exactly one of simulator, port",
    );
    refused(
        &sub(
            "simulator = { seed = 0 }",
            "simulator = { seed = 0 }\nrobot_file = \"missing.toml\"",
        ),
        "robot 'a': robot_file ",
    );
    let scene = format!("{ROOT}/docs/scenes/fig11a.toml");
    let out = smarod(&[
        "task",
        "pick-and-place",
        "--scene",
        &scene,
        "--max-speed-mm-s",
        "0",
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.starts_with("error: --max-speed-mm-s 0 is out of range"),
        "{err}"
    );
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    // `--fan on` where the scene's plants have none: refused before anything moves, in both
    // scene tasks (the handover's scene has two such robots).
    let scene_b = format!("{ROOT}/docs/scenes/fig11b.toml");
    for (task, scene) in [("pick-and-place", &scene), ("handover", &scene_b)] {
        let out = smarod(&["task", task, "--scene", scene, "--fan", "on"]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{task}: {err}");
        assert!(
            err.starts_with("error: --fan on: the robot has no fan"),
            "{task}: {err}"
        );
        assert_eq!(err.trim_end().lines().count(), 1, "{task}: {err}");
    }
    let out = smarod(&[
        "task",
        "pick-and-place",
        "--scene",
        "/nonexistent/scene.toml",
    ]);
    assert_eq!(out.status.code(), Some(2));
    assert!(
        String::from_utf8_lossy(&out.stderr).starts_with("error: --scene /nonexistent/scene.toml")
    );
}

/// fig11a with the walls replaced by a pocket of four low boxes around a target at (40, 0)
/// mm: every way in passes the tip through a box, the target itself is clear (2 mm margin).
fn pocket() -> String {
    let a = fig11a();
    let from = a.find("# Two walls").unwrap();
    let to = a.find("# The table under").unwrap();
    let mut ring = String::new();
    for (name, min, max) in [
        ("pocket west", [13.0, -21.0, 110.0], [17.0, 21.0, 200.0]),
        ("pocket east", [57.0, -21.0, 97.0], [61.0, 21.0, 200.0]),
        ("pocket north", [13.0, 17.0, 97.0], [61.0, 21.0, 200.0]),
        ("pocket south", [13.0, -21.0, 97.0], [61.0, -17.0, 200.0]),
    ] {
        ring += &format!(
            "[[obstacles]]\nname = \"{name}\"\nkind = \"box\"\nmin_mm = {min:?}\nmax_mm = {max:?}\n"
        );
    }
    format!("{}{ring}{}", &a[..from], &a[to..])
        .replace("margin_mm = 4.0", "margin_mm = 2.0")
        .replace("at_mm = [55.0, 0.0]", "at_mm = [40.0, 0.0]")
}

#[test]
fn a_scene_with_no_clear_path_is_refused_naming_the_blocking_box() {
    let p = pocket();
    assert!(p.contains("at_mm = [40.0, 0.0]") && p.contains("margin_mm = 2.0"));
    refused(
        &p,
        "object to the target: no clear path from start to goal: obstacle 0 'pocket west' blocks it",
    );
    // A pick point whose body is inside a box: refused naming it too.
    refused(
        &p.replace("at_mm = [-30.0, 20.0]", "at_mm = [40.0, 19.0]"),
        "'pocket north'",
    );
}

/// docs/tasks.md: fig11a on seed 0 (one run, deterministic): placed 1.77 mm from the target,
/// the plant's body at least 5.28 mm from every obstacle, no collision, 10.31 g weighed of
/// 10 g. Held here at the bars (5 mm, no collision, ±5 g) and the documented numbers
/// within 1 mm / 0.5 g.
#[test]
fn fig11a_places_the_ball_within_5_mm_without_touching_a_wall() {
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("carry.mcap");
    let scale = dir.path().join("scale.json");
    let out = smarod(&[
        "task",
        "pick-and-place",
        "--scene",
        &format!("{ROOT}/docs/scenes/fig11a.toml"),
        "--seed",
        "0",
        "--log",
        log.to_str().unwrap(),
        "--scale-file",
        scale.to_str().unwrap(),
        "--json",
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let f = |k: &str| v[k].as_f64().unwrap_or(f64::NAN);
    assert_eq!(v["success"], true, "{v}");
    assert_eq!(v["status"], "completed");
    assert!(f("placed_error_mm") <= 5.0, "{v}");
    assert_eq!(v["collisions"].as_array().map(Vec::len), Some(0), "{v}");
    assert!(f("min_clearance_mm") > 0.0, "{v}");
    assert!(v["min_clearance_obstacle"].is_string(), "{v}");
    assert!((f("weighed_g") - 10.0).abs() <= 5.0, "{v}");
    assert!(f("plant_time_s") > 1000.0, "{v}");
    let phases: Vec<&str> = v["phases"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p["name"].as_str().unwrap())
        .collect();
    assert_eq!(
        phases,
        [
            "check",
            "identify",
            "rest",
            "approach",
            "rest",
            "grip_and_weigh",
            "plan",
            "carry"
        ]
    );
    // The carry's run log: the robot moving along the planned path, in the scene's world, with
    // its estimated body's clearance over time (seed 0: 4.95 mm at least against the plant's
    // 5.34 mm; held within 1 mm of the plant's and clear of every obstacle).
    assert_eq!(v["log"].as_str(), log.to_str(), "{v}");
    assert!(std::fs::metadata(&log).unwrap().len() > 100_000, "{v}");
    let data = smarod_controller::log::read_log(&log).unwrap();
    assert_eq!(
        data.scene_entities,
        [
            "obstacle/north wall",
            "obstacle/south wall",
            "obstacle/table",
            "object/ball",
            "target/ball"
        ]
    );
    let backbones = data.count("/robot/backbone");
    assert!(backbones > 1000, "{backbones}");
    assert_eq!(data.clearance.len(), backbones);
    let est_min_mm = data
        .clearance
        .iter()
        .map(|c| c.clearance_m * 1e3)
        .fold(f64::INFINITY, f64::min);
    assert!(est_min_mm > 0.0, "{est_min_mm}");
    assert!(
        (est_min_mm - f("min_clearance_mm")).abs() <= 1.0,
        "{est_min_mm} {v}"
    );
    // The documented numbers.
    assert!((f("placed_error_mm") - 1.77).abs() <= 1.0, "{v}");
    assert!((f("min_clearance_mm") - 5.28).abs() <= 1.0, "{v}");
    assert!((f("weighed_g") - 10.31).abs() <= 0.5, "{v}");
    assert_eq!(v["scale_reused"], false, "{v}");
    // The weighing's scale calibration was saved: 7 masses twice, measured on this plant.
    let record: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&scale).unwrap()).unwrap();
    assert_eq!(
        record["grasps"].as_array().map(Vec::len),
        Some(14),
        "{record}"
    );
    assert!(
        record["measured_on"]
            .as_str()
            .unwrap()
            .starts_with("simulation, seed 0, plant built-in"),
        "{record}"
    );
    reuse_the_saved_scale(&scale);
}

/// docs/tasks.md "Reusing the scale calibration": with the scale calibration of the run above
/// and a 600 s warm-up, the task skips the 14 grasps: 2,772.9 s of plant time against
/// 12,992.9 s (the bend search took 60 s longer than the warm-up), the ball weighed 9.60 g and
/// placed 1.05 mm from the target (one run,
/// deterministic; held at the bars and within 0.5 g / 1 mm of these). The same file
/// on another seed's plant is refused before anything moves.
fn reuse_the_saved_scale(scale: &std::path::Path) {
    let scene = format!("{ROOT}/docs/scenes/fig11a.toml");
    let out = smarod(&[
        "task",
        "pick-and-place",
        "--scene",
        &scene,
        "--seed",
        "0",
        "--scale-file",
        scale.to_str().unwrap(),
        "--weigh-warm-up-s",
        "600",
        "--json",
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let f = |k: &str| v[k].as_f64().unwrap_or(f64::NAN);
    assert_eq!(v["success"], true, "{v}");
    assert_eq!(v["scale_reused"], true, "{v}");
    assert_eq!(v["collisions"].as_array().map(Vec::len), Some(0), "{v}");
    assert!(f("placed_error_mm") <= 5.0, "{v}");
    assert!((f("weighed_g") - 10.0).abs() <= 5.0, "{v}");
    assert!((f("plant_time_s") - 2772.9).abs() <= 1.0, "{v}");
    assert!((f("weighed_g") - 9.60).abs() <= 0.5, "{v}");
    assert!((f("placed_error_mm") - 1.05).abs() <= 1.0, "{v}");
    for (args, needle) in [
        (
            vec!["--seed", "1"],
            "--scale-file was measured on simulation, seed 0",
        ),
        (
            vec!["--seed", "0", "--weigh-warm-up-s", "-1"],
            "--weigh-warm-up-s -1 is out of range",
        ),
    ] {
        let mut a = vec![
            "task",
            "pick-and-place",
            "--scene",
            &scene,
            "--scale-file",
            scale.to_str().unwrap(),
        ];
        a.extend(args);
        let out = smarod(&a);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{needle}: {err}");
        assert!(err.contains(needle), "{needle}: {err}");
        assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    }
}
