//! Runs the real `smarod` binary.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::process::{Command, Output};

fn smarod(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_smarod"))
        .args(args)
        .output()
        .expect("run smarod")
}

fn json(out: &Output) -> serde_json::Value {
    serde_json::from_slice(&out.stdout).expect("one JSON object on stdout")
}

#[test]
fn fk_json_has_the_documented_keys() {
    let out = smarod(&["fk", "--tensions", "0,2,0", "--json"]);
    assert!(out.status.success());
    let v = json(&out);
    let tip = v["tip_mm"].as_array().unwrap();
    assert_eq!(tip.len(), 3);
    // Tendon 2 sits at 120°: the tip swings that way.
    let (x, y) = (tip[0].as_f64().unwrap(), tip[1].as_f64().unwrap());
    assert!((y.atan2(x).to_degrees() - 120.0).abs() < 1e-6);
    assert_eq!(v["tip_rotation"].as_array().unwrap().len(), 9);
    assert_eq!(
        v["backbone_mm"].as_array().unwrap().len(),
        smarod_cosserat::BACKBONE_POINTS
    );
    assert!(v["iterations"].as_u64().is_some());
    assert!(v["residual"].as_f64().unwrap() < 1e-8);
}

#[test]
fn ik_accepts_a_negative_target_and_round_trips_through_fk() {
    let out = smarod(&["ik", "--target-mm", "-37.5,4", "--json"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v = json(&out);
    assert_eq!(v["reachable"], true);
    let t: Vec<f64> = v["tensions_n"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    assert_eq!(v["moment_nm"].as_array().unwrap().len(), 2);
    assert!(v["distance_mm"].as_f64().unwrap() < 1e-6);
    let arg = format!("{},{},{}", t[0], t[1], t[2]);
    let back = json(&smarod(&["fk", "--tensions", &arg, "--json"]));
    let tip = back["tip_mm"].as_array().unwrap();
    assert!((tip[0].as_f64().unwrap() + 37.5).abs() < 1e-6);
    assert!((tip[1].as_f64().unwrap() - 4.0).abs() < 1e-6);
}

#[test]
fn bad_input_exits_2_with_one_line_naming_value_and_limit() {
    let cases: [(&[&str], &str); 5] = [
        (&["fk", "--tensions", "NaN,0,0"], "NaN"),
        (&["fk", "--tensions", "9,0,0"], "7 N"),
        (
            &["fk", "--tensions", "1,0,0", "--gravity", "0,0,0"],
            "norm 0",
        ),
        (&["ik", "--target-mm", "200,0"], "unreachable"),
        (&["fk", "--tensions", "1,0,0", "--load-g", "900"], "500 g"),
    ];
    for (args, needle) in cases {
        let out = smarod(args);
        assert_eq!(out.status.code(), Some(2), "{args:?}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(err.trim().lines().count(), 1, "{args:?}: {err}");
        assert!(err.contains(needle), "{args:?}: {err}");
    }
}

#[test]
fn unreachable_ik_still_prints_the_nearest_point() {
    let out = smarod(&["ik", "--target-mm", "200,0", "--json"]);
    assert_eq!(out.status.code(), Some(2));
    let v = json(&out);
    assert_eq!(v["reachable"], false);
    assert!(v["distance_mm"].as_f64().unwrap() > 100.0);
}

#[test]
fn tables_name_their_units() {
    let out = smarod(&["fk", "--tensions", "1,0,0"]);
    let s = String::from_utf8_lossy(&out.stdout);
    assert!(s.contains("mm") && s.contains(" N"));
}
