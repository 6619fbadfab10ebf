//! `smarod task handover --scene S`: a scene it cannot use is refused with exit 2 and one
//! line; docs/scenes/fig11b.toml on seed 0 passes the ball from robot a to robot b, the
//! handover confirmed from both robots' tensions, and b places it within 5 mm of the target
//! without a collision.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::process::Command;

const ROOT: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../..");

fn smarod(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_smarod"))
        .args(args)
        .output()
        .expect("run smarod")
}

fn fig11b() -> String {
    std::fs::read_to_string(format!("{ROOT}/docs/scenes/fig11b.toml")).unwrap()
}

/// Runs the task on `text` and expects exit 2 and one line on stderr containing `needle`.
fn refused(text: &str, needle: &str) {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("scene.toml");
    std::fs::write(&path, text).unwrap();
    let out = smarod(&["task", "handover", "--scene", path.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{needle}: {err}");
    assert!(err.contains(needle), "{needle}: {err}");
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    assert!(out.stdout.is_empty());
}

#[test]
fn unusable_handover_scenes_are_refused_with_exit_2_and_one_line() {
    let s = fig11b();
    let sub = |from: &str, to: &str| {
        let t = s.replacen(from, to, 1);
        assert_ne!(t, s, "{from}");
        t
    };
    // One robot only.
    let from = s.find("[[robots]]\nname = \"b\"").unwrap();
    let to = s.find("[[obstacles]]").unwrap();
    refused(
        &format!("{}{}", &s[..from], &s[to..]),
        "a handover needs two [[robots]], the scene has 1",
    );
    // Bases 200 mm apart: the point midway is out of both robots' reach.
    refused(
        &sub("base_mm = [100.0, 0.0, 0.0]", "base_mm = [200.0, 0.0, 0.0]")
            .replace("at_mm = [140.0, 0.0]", "at_mm = [240.0, 0.0]"),
        "the handover point (100.0, 0.0) mm (midway between the bases) is off robot 'a''s workspace",
    );
    refused(
        &sub("simulator = { seed = 1 }", "port = \"/dev/ttyACM0\""),
        "robot 'b': port is not yet supported by handover",
    );
    refused(
        &sub("mass_g = 10.0", "mass_g = 800.0"),
        "object 'ball' weighs 800 g: more than the 500 g the robot can carry",
    );
}

/// docs/tasks.md: fig11b on seed 0 (robot a seed 0, robot b seed 1), one deterministic run:
/// the bars (confirmed from both robots' tensions, each weighing within 5 g of the
/// 10 g ball, placed within 5 mm, no collision) and the documented numbers within 1 mm /
/// 0.5 g.
#[test]
fn fig11b_hands_the_ball_over_confirmed_from_both_robots_tensions() {
    let out = smarod(&[
        "task",
        "handover",
        "--scene",
        &format!("{ROOT}/docs/scenes/fig11b.toml"),
        "--seed",
        "0",
        "--json",
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let f = |k: &str| v[k].as_f64().unwrap_or(f64::NAN);
    assert_eq!(v["success"], true, "{v}");
    assert_eq!(v["seeds"], serde_json::json!([0, 1]), "{v}");
    assert_eq!(v["sealed"], true, "{v}");
    assert_eq!(v["confirmed"], true, "{v}");
    assert_eq!(v["status"], "completed", "{v}");
    assert_eq!(v["collisions"].as_array().map(Vec::len), Some(0), "{v}");
    assert!(f("placed_error_mm") <= 5.0, "{v}");
    assert!(f("min_clearance_mm") > 0.0, "{v}");
    let w = &v["weighed_g"];
    let g = |robot: &str, k: &str| w[robot][k].as_f64().unwrap_or(f64::NAN);
    for (robot, k) in [
        ("a", "pick_g"),
        ("a", "handover_fall_g"),
        ("b", "handover_rise_g"),
    ] {
        assert!((g(robot, k) - 10.0).abs() <= 5.0, "{robot} {k}: {v}");
    }
    let phases: Vec<(String, String)> = v["phases"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| {
            (
                p["robot"].as_str().unwrap_or("both").to_string(),
                p["name"].as_str().unwrap().to_string(),
            )
        })
        .collect();
    for want in [
        ("a", "identify"),
        ("b", "identify"),
        ("a", "grip_and_weigh"),
        ("a", "carry"),
        ("b", "approach"),
        ("both", "handover"),
        ("b", "carry"),
    ] {
        assert!(
            phases.iter().any(|(r, n)| r == want.0 && n == want.1),
            "{want:?}: {phases:?}"
        );
    }
    // The documented numbers (docs/tasks.md, seed 0).
    assert!((f("placed_error_mm") - 1.35).abs() <= 1.0, "{v}");
    assert!((g("a", "pick_g") - 10.43).abs() <= 0.5, "{v}");
    assert!((g("a", "handover_fall_g") - 10.54).abs() <= 0.5, "{v}");
    assert!((g("b", "handover_rise_g") - 9.93).abs() <= 0.5, "{v}");
}
