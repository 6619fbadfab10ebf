//! Identification recovers hidden parameters from model data with 0.2 mm tip noise, and bad
//! sample files fail with the line number.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use smarod_cosserat::{Friction, Gravity, Robot};
use smarod_estimation::identify::{IdentifyError, IdentifyOptions, identify, parse_samples_csv};
use smarod_estimation::synth::{ExperimentDesign, identification_samples};

fn hidden_robot() -> Robot {
    let mut truth = Robot::paper();
    truth.rod.youngs_modulus_pa = 70.0e9;
    truth.friction = Friction::Capstan { mu: 0.08 };
    truth.tip_mass_offset_kg = 0.003;
    truth
}

#[test]
fn recovers_e_within_0_2_percent_tip_mass_within_0_01_g_and_mu_within_0_0012_from_0_2_mm_noise() {
    // docs/results.md: worst of seeds 1–3 0.173 %, 0.009 g, 0.0011; asserted at these bars.
    let truth = hidden_robot();
    for seed in [1, 2, 3] {
        let samples =
            identification_samples(&truth, &ExperimentDesign::default(), 0.2e-3, seed).unwrap();
        let fit = identify(&Robot::paper(), &samples, IdentifyOptions::default()).unwrap();
        let e_err = fit.youngs_modulus_pa.value / truth.rod.youngs_modulus_pa - 1.0;
        let m_err_g = (fit.tip_mass_offset_kg.value - truth.tip_mass_offset_kg) * 1e3;
        let mu_err = fit.friction_mu.value - 0.08;
        println!(
            "seed {seed}: E {:.4e} ({:+.3} %), offset {:.3} g ({m_err_g:+.3}), mu {:.4} ({mu_err:+.4}), rms {:.3} mm, {} it, ci E ±{:.2e} m ±{:.3} g mu ±{:.4}",
            fit.youngs_modulus_pa.value,
            e_err * 100.0,
            fit.tip_mass_offset_kg.value * 1e3,
            fit.friction_mu.value,
            fit.rms_residual_m * 1e3,
            fit.iterations,
            fit.youngs_modulus_pa.upper - fit.youngs_modulus_pa.value,
            (fit.tip_mass_offset_kg.upper - fit.tip_mass_offset_kg.value) * 1e3,
            fit.friction_mu.upper - fit.friction_mu.value,
        );
        assert!(e_err.abs() < 0.002, "E error {e_err}");
        assert!(m_err_g.abs() < 0.01, "tip mass error {m_err_g} g");
        assert!(mu_err.abs() < 0.0012, "mu error {mu_err}");
        // The residual is the noise: 0.2 mm per coordinate.
        assert!(
            (fit.rms_residual_m - 0.2e-3).abs() < 0.03e-3,
            "{}",
            fit.rms_residual_m
        );
        // The true values lie inside (or very near) the 95 % intervals.
        assert!(fit.friction_mu.lower - 0.005 < 0.08 && 0.08 < fit.friction_mu.upper + 0.005);
        assert!(fit.spring_stiffness_n_per_m.is_none());
    }
}

#[test]
fn hanging_only_data_leaves_the_tip_mass_poorly_determined_so_the_design_adds_a_side_pose() {
    // Only the paper's hanging pose (gravity +Z), loads 0–100 g: the tip mass shows only
    // through the small restoring moment of the load on the bent robot, and trades off
    // against E. The fit says so honestly: its interval is much wider than with the
    // side-lying pose of the default design, and still covers the truth.
    let truth = hidden_robot();
    let hanging = ExperimentDesign {
        loads: vec![([0.0, 0.0, 1.0], vec![0.0, 0.020, 0.050, 0.100])],
        ..ExperimentDesign::default()
    };
    let options = IdentifyOptions::default();
    let samples = identification_samples(&truth, &hanging, 0.2e-3, 4).unwrap();
    let only = identify(&Robot::paper(), &samples, options).unwrap();
    let samples = identification_samples(&truth, &ExperimentDesign::default(), 0.2e-3, 4).unwrap();
    let both = identify(&Robot::paper(), &samples, options).unwrap();
    let (s_only, s_both) = (
        only.tip_mass_offset_kg.std_error,
        both.tip_mass_offset_kg.std_error,
    );
    println!(
        "tip mass std error: hanging only {:.3} g, with side pose {:.3} g",
        s_only * 1e3,
        s_both * 1e3
    );
    assert!(s_only > 5.0 * s_both);
    assert!((only.tip_mass_offset_kg.value - 0.003).abs() < 3.0 * s_only);
    let e = only.youngs_modulus_pa;
    assert!((e.value - 70.0e9).abs() < 3.0 * e.std_error);
}

#[test]
fn one_bend_angle_cannot_separate_friction_from_stiffness() {
    // All samples with the same bend magnitude and no load variety: E and μ trade off, so the
    // fit either holds a parameter it cannot determine (with a warning) or gives μ a wide
    // interval.
    let truth = hidden_robot();
    let design = ExperimentDesign {
        directions: 6,
        moments_nm: vec![0.010],
        loads: vec![([0.0, 0.0, 1.0], vec![0.0])],
    };
    let samples = identification_samples(&truth, &design, 0.2e-3, 5).unwrap();
    match identify(&Robot::paper(), &samples, IdentifyOptions::default()) {
        Ok(fit) if !fit.held.is_empty() => {
            assert!(
                fit.held
                    .iter()
                    .all(|h| h.reason == smarod_estimation::identify::HeldReason::NotIdentifiable),
                "{:?}",
                fit.held
            );
        }
        Ok(fit) => {
            let width = fit.friction_mu.upper - fit.friction_mu.lower;
            assert!(width > 0.05, "μ interval only {width} wide: {fit:?}");
        }
        Err(e) => panic!("{e}"),
    }
}

const HEADER: &str = "f1_n,f2_n,f3_n,load_g,tip_x_mm,tip_y_mm,tip_z_mm";

#[test]
fn a_missing_column_is_named_with_the_header_line() {
    let text = "# comment\nf1_n,f2_n,load_g,tip_x_mm,tip_y_mm,tip_z_mm\n1,0,0,0,30,0,110\n";
    let e = parse_samples_csv(text, Gravity::HANGING).unwrap_err();
    assert_eq!(
        e,
        IdentifyError::Csv {
            line: 2,
            message: format!("header lacks column(s) f3_n: required are {}", HEADER)
        }
    );
}

#[test]
fn nan_and_words_are_refused_with_their_line() {
    let text = format!("{HEADER},note\n1,0,0,0,30,0,110,a\n1,0,0,0,NaN,0,110,b\n");
    let e = parse_samples_csv(&text, Gravity::HANGING).unwrap_err();
    assert_eq!(
        e.to_string(),
        "line 3: tip_x_mm = NaN: every value must be a finite number"
    );
    let text = format!("{HEADER}\n1,0,0,0,30,0,110\n\n1,0,x,0,30,0,110\n");
    let e = parse_samples_csv(&text, Gravity::HANGING).unwrap_err();
    assert_eq!(e.to_string(), "line 4: f3_n = 'x' is not a number");
    let text = format!("{HEADER}\n1,0,9,0,30,0,110\n");
    let e = parse_samples_csv(&text, Gravity::HANGING).unwrap_err();
    assert!(
        e.to_string()
            .starts_with("line 2: f3_n = 9 is out of range"),
        "{e}"
    );
    let text = format!("{HEADER}\n1,0,0,0,30\n");
    let e = parse_samples_csv(&text, Gravity::HANGING).unwrap_err();
    assert!(e.to_string().starts_with("line 2: 5 fields"), "{e}");
}

#[test]
fn fewer_samples_than_parameters_is_an_error_naming_the_last_line() {
    let text = format!("{HEADER}\n1,0,0,0,30,0,110\n0,1,0,0,-15,26,110\n");
    let samples = parse_samples_csv(&text, Gravity::HANGING).unwrap();
    assert_eq!(samples.len(), 2);
    let e = identify(&Robot::paper(), &samples, IdentifyOptions::default()).unwrap_err();
    assert_eq!(
        e,
        IdentifyError::TooFewSamples {
            samples: 2,
            parameters: 3,
            line: 3
        }
    );
}

#[test]
fn extra_columns_are_ignored_and_per_row_gravity_is_read() {
    let text = "tip_z_mm,extra,f1_n,f2_n,f3_n,load_g,tip_x_mm,tip_y_mm,gravity_x,gravity_y,gravity_z\n110,zz,1,0,0,5,30,0,-1,0,0\n";
    let s = parse_samples_csv(text, Gravity::HANGING).unwrap();
    assert_eq!(s[0].tensions_n, [1.0, 0.0, 0.0]);
    assert_eq!(s[0].tip_m, [0.030, 0.0, 0.110]);
    assert!((s[0].load_kg - 0.005).abs() < 1e-15);
    assert_eq!(s[0].gravity.unit(), [-1.0, 0.0, 0.0]);
    assert_eq!(s[0].line, 2);
}

#[test]
fn a_written_csv_reads_back_the_same_samples() {
    let samples =
        identification_samples(&hidden_robot(), &ExperimentDesign::default(), 0.2e-3, 9).unwrap();
    let text = smarod_estimation::identify::samples_to_csv(&samples);
    let back = parse_samples_csv(&text, Gravity::HANGING).unwrap();
    assert_eq!(back.len(), samples.len());
    for (a, b) in samples.iter().zip(&back) {
        assert_eq!(a.line, b.line);
        assert!((a.tip_m[0] - b.tip_m[0]).abs() < 1e-15);
        assert_eq!(a.gravity, b.gravity);
    }
}

#[test]
fn heating_groups_identify_the_spring_stiffness_within_1_percent() {
    let truth = hidden_robot();
    let poses = [
        [2.0, 0.4, 0.4],
        [0.4, 2.0, 0.4],
        [0.4, 0.4, 2.0],
        [1.5, 1.2, 0.4],
        [0.4, 1.2, 1.6],
        [1.4, 0.4, 1.4],
    ];
    // Tensions averaged over a settled second (0.001 N): unaveraged 0.005 N readings bias k
    // low by about 3 % (errors in variables: the same noisy tensions give ΔF and Δℓ).
    let options = IdentifyOptions {
        tension_noise_n: 0.001,
        ..IdentifyOptions::default()
    };
    for seed in 1..=4 {
        let mut samples =
            identification_samples(&truth, &ExperimentDesign::default(), 0.2e-3, 6).unwrap();
        let groups = smarod_estimation::synth::heat_group_samples(
            &truth,
            90.0,
            &poses,
            &[0.0, 0.02, 0.05, 0.08],
            (0.2e-3, 0.001),
            seed,
        )
        .unwrap();
        samples.extend(groups);
        let fit = identify(&Robot::paper(), &samples, options).unwrap();
        let k = fit.spring_stiffness_n_per_m.unwrap();
        println!(
            "seed {seed}: k = {:.2} ± {:.2} N/m, E {:.4e}, mu {:.4}",
            k.value, k.std_error, fit.youngs_modulus_pa.value, fit.friction_mu.value
        );
        assert!((k.value - 90.0).abs() < 0.9, "{k:?}");
        assert!((k.value - 90.0).abs() < 4.0 * k.std_error, "{k:?}");
        assert!((fit.youngs_modulus_pa.value / 70.0e9 - 1.0).abs() < 0.01);
        assert!((fit.friction_mu.value - 0.08).abs() < 0.01);
    }
}

/// A free fit that puts the tip mass below zero (here: every sample told 3 g more than it
/// carried, as a weighed load read heavy would) is done again with the tip mass held at 0, so
/// the E and μ given with the robot are the ones that fit with the tip mass it has. Before,
/// the fit's −3 g was replaced by 0 after E and μ had been fitted with it: the robot written
/// placed fig11a's ball 4.2 mm from its target instead of 0.4 mm (docs/load-and-identify.md).
#[test]
fn a_negative_tip_mass_is_held_at_zero_and_the_rest_fitted_again() {
    use smarod_estimation::identify::{Fixed, HeldReason};
    let mut truth = hidden_robot();
    truth.tip_mass_offset_kg = 0.0;
    let mut samples =
        identification_samples(&truth, &ExperimentDesign::default(), 0.2e-3, 1).unwrap();
    for s in &mut samples {
        s.load_kg += 0.003;
    }
    // The free fit's offset, and the fit with the tip mass held at 0 by hand.
    let by_hand = IdentifyOptions {
        fixed: Fixed {
            tip_mass_offset_kg: Some(0.0),
            ..Fixed::default()
        },
        ..IdentifyOptions::default()
    };
    let held = identify(&Robot::paper(), &samples, by_hand).unwrap();
    let fit = identify(&Robot::paper(), &samples, IdentifyOptions::default()).unwrap();
    // It is the fit with the tip mass held at 0, said so.
    assert_eq!(fit.robot, held.robot);
    assert_eq!(fit.robot.tip_mass_offset_kg, 0.0);
    assert_eq!(fit.tip_mass_offset_kg.value, 0.0);
    assert_eq!(fit.youngs_modulus_pa, held.youngs_modulus_pa);
    assert_eq!(fit.rms_residual_m, held.rms_residual_m);
    let reasons = |f: &smarod_estimation::identify::Identification| -> Vec<_> {
        f.held.iter().map(|h| (h.parameter, h.reason)).collect()
    };
    let mut expected = reasons(&held);
    expected[0].1 = HeldReason::AtBound;
    assert_eq!(expected[0].0, "tip_mass_offset_g");
    assert_eq!(reasons(&fit), expected);
    // The samples do want a negative tip mass (so the bound is what acted): held at −3 g,
    // the fit is closer than at 0.
    let at_minus_3 = IdentifyOptions {
        fixed: Fixed {
            tip_mass_offset_kg: Some(-0.003),
            ..Fixed::default()
        },
        ..IdentifyOptions::default()
    };
    let minus = identify(&Robot::paper(), &samples, at_minus_3).unwrap();
    assert!(
        minus.rms_residual_m < held.rms_residual_m,
        "{} {}",
        minus.rms_residual_m,
        held.rms_residual_m
    );
}
