//! The README's results table, checked on the default simulated plant (seed 0, the CLI's
//! defaults, nothing of the plant told to the controller). Each bound is the README's number
//! plus 10 % (the runs are deterministic for a seed; the margin covers floating-point
//! differences between machines), and never looser than the paper's figure where the paper
//! gives one.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
// 3.14 below is a measured error in % of L, not π.
#![allow(clippy::approx_constant)]

use std::process::Command;

fn track(args: &[&str]) -> serde_json::Value {
    let out = Command::new(env!("CARGO_BIN_EXE_smarod"))
        .args(["track", "--json", "--no-log", "--seed", "0"])
        .args(args)
        .output()
        .expect("run smarod");
    assert!(
        out.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("json")
}

fn f(v: &serde_json::Value, key: &str) -> f64 {
    v[key]
        .as_f64()
        .unwrap_or_else(|| panic!("{key} missing in {v}"))
}

/// README value + 10 %, capped by the paper's bar when there is one.
fn bound(readme: f64, paper: Option<f64>) -> f64 {
    let b = readme * 1.1;
    paper.map_or(b, |p| b.min(p.max(readme)))
}

#[test]
fn heart_within_the_readme_numbers_on_the_default_plant() {
    let v = track(&["--trajectory", "heart"]);
    assert_eq!(v["status"], "completed");
    let (max, mean) = (f(&v, "max_error_pct"), f(&v, "mean_error_pct"));
    let (max_est, mean_est) = (f(&v, "max_error_est_pct"), f(&v, "mean_error_est_pct"));
    assert!(max <= bound(2.53, Some(3.1)), "heart max true {max}");
    // The paper's bar, 0.72 %, is tighter than README + 10 % here.
    assert!(mean <= bound(0.671, Some(0.72)), "heart mean true {mean}");
    assert!(
        max_est <= bound(2.19, Some(3.6)),
        "heart max estimated {max_est}"
    );
    assert!(
        mean_est <= bound(0.55, None),
        "heart mean estimated {mean_est}"
    );
    // The bar: the estimate's mean error within 1.25 × the true tip's.
    assert!(
        mean_est <= 1.25 * mean,
        "heart mean estimated {mean_est} vs true {mean}"
    );
    let pretension = f(&v, "pretension_n");
    assert!(
        (pretension - 0.5).abs() < 1e-12,
        "pretension {pretension}: no spring rests above 0.5 N"
    );
    // An honest 2σ bound: neither too tight nor padded (docs/results.md: 95.0 % with the
    // tracker's check, 96.5 % unchecked).
    let coverage = f(&v, "coverage_2sigma");
    assert!((0.90..=0.99).contains(&coverage), "2σ coverage {coverage}");
    let unchecked = f(&v, "coverage_2sigma_unchecked");
    assert!(
        (0.90..=0.99).contains(&unchecked),
        "unchecked 2σ coverage {unchecked}"
    );
}

#[test]
fn whut_letters_within_the_readme_numbers_on_the_default_plant() {
    let v = track(&["--trajectory", "whut"]);
    // (letter, README max true, paper max, README mean true, README max estimated)
    let rows = [
        ("W", 3.17, 13.8, 1.01, 2.70),
        ("H", 3.08, 7.7, 0.82, 2.77),
        ("U", 2.67, 6.7, 0.98, 2.73),
        ("T", 2.72, 7.8, 0.92, 2.41),
    ];
    let letters = v["letters"].as_array().expect("letters");
    for (name, max_r, paper, mean_r, est_r) in rows {
        let l = letters
            .iter()
            .find(|l| l["label"] == name)
            .unwrap_or_else(|| panic!("no letter {name}"));
        let (max, mean, est) = (
            f(l, "max_error_pct"),
            f(l, "mean_error_pct"),
            f(l, "max_error_est_pct"),
        );
        assert!(max <= bound(max_r, Some(paper)), "{name} max true {max}");
        assert!(mean <= bound(mean_r, None), "{name} mean true {mean}");
        // The bar (the paper's model is within 3.6 % of L of the measured shape).
        assert!(est <= bound(est_r, Some(3.6)), "{name} max estimated {est}");
        let mean_est = f(l, "mean_error_est_pct");
        assert!(
            mean_est <= 1.25 * mean,
            "{name} mean estimated {mean_est} vs true {mean}"
        );
    }
    // docs/results.md: 95.1 % of the whut's cycles inside the 2σ bound (98.6 % unchecked).
    let coverage = f(&v, "coverage_2sigma");
    assert!((0.90..=0.99).contains(&coverage), "2σ coverage {coverage}");
}

#[test]
fn circle_with_10_g_and_square_with_20_g_within_the_readme_numbers() {
    // (drawing, load g, README max / mean true, README max / mean estimated)
    for (traj, load, max_r, mean_r, max_est_r, mean_est_r) in [
        ("circle", "10", 2.40, 0.61, 2.07, 0.49),
        ("square", "20", 2.17, 0.56, 1.92, 0.39),
    ] {
        let v = track(&["--trajectory", traj, "--load-g", load]);
        let (max, mean) = (f(&v, "max_error_pct"), f(&v, "mean_error_pct"));
        assert!(max <= bound(max_r, None), "{traj} {load} g max true {max}");
        assert!(
            mean <= bound(mean_r, None),
            "{traj} {load} g mean true {mean}"
        );
        let (max_est, mean_est) = (f(&v, "max_error_est_pct"), f(&v, "mean_error_est_pct"));
        assert!(
            max_est <= bound(max_est_r, Some(3.6)),
            "{traj} {load} g max estimated {max_est}"
        );
        assert!(
            mean_est <= bound(mean_est_r, None),
            "{traj} {load} g mean estimated {mean_est}"
        );
    }
}

/// A warm room (ambient 35 °C, the rest of the default plant): the heated springs rest at
/// 0.6–0.7 N, above the 0.5 N pretension, and the run must find that in its calibration and
/// hold the tendons above it (heart mean 4.29 % of L without). docs/results.md: 2.41 / 0.71 %, 0.91 N.
#[test]
fn heart_in_a_warm_room_raises_the_pretension_above_the_springs_floor() {
    let dir = tempfile::tempdir().unwrap();
    let path = variant(
        dir.path(),
        "warm.toml",
        "ambient_c = 22.0",
        "ambient_c = 35.0",
    );
    let v = track(&[
        "--trajectory",
        "heart",
        "--plant-config",
        path.to_str().unwrap(),
    ]);
    let pretension = f(&v, "pretension_n");
    assert!(pretension > 0.8, "pretension {pretension}");
    let (max, mean) = (f(&v, "max_error_pct"), f(&v, "mean_error_pct"));
    assert!(max <= bound(2.41, Some(3.1)), "warm heart max true {max}");
    assert!(mean <= bound(0.71, None), "warm heart mean true {mean}");
}

/// Holes drilled off their place (0.03, −0.02, 0 rad, the rest of the default plant): the
/// calibration finds the angles and the heart stays near the default's (1.20 % mean with the
/// nominal angles). README: 2.59 / 0.69 %, found 0.034, −0.017, 0.007 rad.
#[test]
fn heart_with_misplaced_holes_finds_the_hole_angles() {
    let dir = tempfile::tempdir().unwrap();
    let path = variant(
        dir.path(),
        "holes.toml",
        "hole_angle_errors_rad = [0.0, 0.0, 0.0]",
        "hole_angle_errors_rad = [0.03, -0.02, 0.0]",
    );
    let v = track(&[
        "--trajectory",
        "heart",
        "--plant-config",
        path.to_str().unwrap(),
    ]);
    let found = v["calibration"]["hole_angle_errors_rad"]
        .as_array()
        .unwrap();
    for (i, want) in [0.03, -0.02, 0.0].into_iter().enumerate() {
        let got = found[i].as_f64().unwrap();
        assert!(
            (got - want).abs() < 0.01,
            "hole {i}: found {got} rad for {want}"
        );
    }
    let (max, mean) = (f(&v, "max_error_pct"), f(&v, "mean_error_pct"));
    assert!(max <= bound(2.59, Some(3.1)), "holes heart max true {max}");
    assert!(
        mean <= bound(0.69, Some(0.72)),
        "holes heart mean true {mean}"
    );
}

/// The default plant with one line of its configuration replaced.
fn variant(dir: &std::path::Path, name: &str, from: &str, to: &str) -> std::path::PathBuf {
    let out = Command::new(env!("CARGO_BIN_EXE_smarod"))
        .arg("plant-config")
        .output()
        .expect("run smarod");
    let toml = String::from_utf8(out.stdout).unwrap();
    assert!(toml.contains(from), "{from}");
    let path = dir.join(name);
    std::fs::write(&path, toml.replace(from, to)).unwrap();
    path
}

/// More friction (μ 0.2) and twice the load-cell noise: the heart's true and estimated tip
/// within docs/results.md's numbers for those plants (+ 10 %, as every row here): μ 0.2
/// 2.71 / 0.76 true, 2.12 / 0.56 estimated; twice the noise 2.60 / 0.70 and 2.31 / 0.62.
#[test]
fn heart_estimate_holds_with_more_friction_and_twice_the_noise() {
    let dir = tempfile::tempdir().unwrap();
    for (name, from, to, doc) in [
        (
            "mu.toml",
            "capstan_mu = 0.12",
            "capstan_mu = 0.2",
            [2.71, 0.76, 2.12, 0.56],
        ),
        (
            "noise.toml",
            "noise_counts_rms = 2000.0",
            "noise_counts_rms = 4000.0",
            [2.60, 0.70, 2.31, 0.62],
        ),
    ] {
        let path = variant(dir.path(), name, from, to);
        let v = track(&[
            "--trajectory",
            "heart",
            "--plant-config",
            path.to_str().unwrap(),
        ]);
        for (key, doc) in [
            "max_error_pct",
            "mean_error_pct",
            "max_error_est_pct",
            "mean_error_est_pct",
        ]
        .into_iter()
        .zip(doc)
        {
            let got = f(&v, key);
            assert!(
                got <= bound(doc, None),
                "{to}: heart {key} {got}, documented {doc}"
            );
        }
    }
}

/// Issue #25 on the plants where the estimate and its bound broke before: a warm room (35 °C),
/// springs 30 % slower to cool (`convection_tau_s = 14.3`) and a cool room (15 °C).
/// docs/tracking.md's table (seed 0): 35 °C `whut` estimated letters W 3.50, H 3.03, U 2.83,
/// T 3.04 (U was 4.24 before the drawing waited for its springs); slower cooling W 2.60, H 3.11,
/// U 2.89, T 2.80 with a lead-in past 30 s (W was 5.12 behind a 30 s lead-in); 15 °C heart 2σ
/// coverage 0.950 with the tracker's check (0.585 unchecked). Bars: the 3.6 % of L,
/// estimated mean ≤ 1.25 × the true, coverage 0.90–0.99.
#[test]
fn the_estimate_and_its_bound_hold_on_a_warm_a_cool_and_a_slow_cooling_plant() {
    let dir = tempfile::tempdir().unwrap();
    let warm = variant(
        dir.path(),
        "warm.toml",
        "ambient_c = 22.0",
        "ambient_c = 35.0",
    );
    let slow = variant(
        dir.path(),
        "slow.toml",
        "convection_tau_s = 11.0",
        "convection_tau_s = 14.3",
    );
    let cool = variant(
        dir.path(),
        "cool.toml",
        "ambient_c = 22.0",
        "ambient_c = 15.0",
    );
    for (plant, path, drawing) in [
        ("35 °C", &warm, "whut"),
        ("tau 14.3 s", &slow, "whut"),
        ("15 °C", &cool, "heart"),
    ] {
        let v = track(&[
            "--trajectory",
            drawing,
            "--plant-config",
            path.to_str().unwrap(),
        ]);
        let coverage = f(&v, "coverage_2sigma");
        assert!(
            (0.90..=0.99).contains(&coverage),
            "{plant} {drawing}: 2σ coverage {coverage}"
        );
        let parts: Vec<&serde_json::Value> = match v["letters"].as_array() {
            Some(l) if !l.is_empty() => l.iter().collect(),
            _ => vec![&v],
        };
        for p in parts {
            let est = f(p, "max_error_est_pct");
            assert!(
                est <= 3.6,
                "{plant} {drawing} {}: max estimated {est}",
                p["label"]
            );
            let (mean_est, mean) = (f(p, "mean_error_est_pct"), f(p, "mean_error_pct"));
            assert!(
                mean_est <= 1.25 * mean,
                "{plant} {drawing} {}: mean estimated {mean_est} vs true {mean}",
                p["label"]
            );
        }
        if plant == "tau 14.3 s" {
            let lead_in = f(&v, "lead_in_s");
            assert!(
                lead_in > 30.0,
                "lead-in {lead_in} s: it waited for no spring"
            );
            assert_eq!(v["settled"], true);
        }
    }
}
