use super::*;

/// A small deterministic normal generator (xorshift + Box–Muller) for test noise.
struct Noise(u64);

impl Noise {
    fn uniform(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        ((self.0 >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }
    fn normal(&mut self) -> f64 {
        let (u, v) = (self.uniform(), self.uniform());
        (-2.0 * u.ln()).sqrt() * (2.0 * std::f64::consts::PI * v).cos()
    }
}

#[test]
fn the_noise_is_estimated_from_a_still_period() {
    for sigma in [0.005, 0.02] {
        let mut f = TensionFilter::new(80.0, 2.0, None, 100);
        let mut noise = Noise(7);
        for k in 0..200 {
            f.update(k as f64 / 50.0, 1.0 + sigma * noise.normal(), 50.0);
        }
        let est = f.noise_n();
        assert!(
            (est / sigma - 1.0).abs() < 0.2,
            "noise {sigma} N estimated as {est} N"
        );
    }
}

#[test]
fn the_filter_smooths_noise_and_follows_a_ramp_without_lag() {
    let sigma = 0.01;
    let mut f = TensionFilter::new(80.0, 2.0, None, 100);
    let mut noise = Noise(11);
    let (mut sum_raw, mut sum_filt, mut sum_bias, mut n) = (0.0, 0.0, 0.0, 0.0);
    for k in 0..1500 {
        let t = k as f64 / 50.0;
        // Still for 4 s, then a 0.2 N/s ramp; the reading is the conversion half a period old.
        let truth = |t: f64| 1.0 + 0.2 * (t - 4.0).max(0.0);
        let raw = truth(t - 1.0 / 160.0) + sigma * noise.normal();
        f.update(t, raw, 50.0);
        if k > 400 {
            let e = f.tension_n() - truth(t);
            sum_raw += (raw - truth(t)).powi(2);
            sum_filt += e * e;
            sum_bias += e;
            n += 1.0;
        }
    }
    let (rms_raw, rms_filt) = ((sum_raw / n).sqrt(), (sum_filt / n).sqrt());
    // Measured: 0.0100 N raw, 0.0051 N filtered (seeded noise).
    assert!(
        rms_filt < 0.6 * rms_raw,
        "raw {rms_raw} N, filtered {rms_filt} N"
    );
    assert!((sum_bias / n).abs() < 0.002, "lag bias {} N", sum_bias / n);
}

#[test]
fn a_repeated_conversion_is_not_a_new_measurement() {
    let mut a = TensionFilter::new(80.0, 2.0, Some(0.01), 100);
    let mut b = a.clone();
    for k in 0..50 {
        let t = k as f64 / 50.0;
        let z = 1.0 + 0.001 * (k % 3) as f64;
        a.update(t, z, 100.0);
        b.update(t, z, 100.0);
        // b reads the same conversion again 10 ms later.
        b.update(t + 0.01, z, 100.0);
    }
    // The repeat only predicts: b's variance grows instead of shrinking with a fake update.
    assert!(
        b.variance_n2() >= a.variance_n2(),
        "{} < {}",
        b.variance_n2(),
        a.variance_n2()
    );
}

fn friction_robot(mu: f64) -> Robot {
    let mut robot = Robot::paper();
    robot.friction = Friction::Capstan { mu };
    robot
}

#[test]
fn the_friction_state_follows_the_tendon_through_a_band_not_a_flip() {
    let robot = friction_robot(0.15);
    let mut sensor = Sensor::new(&robot, SenseConfig::default()).expect("config");
    let mut states = Vec::new();
    // Pull tendon 1 in (bend toward it), then let it out.
    for k in 0..300 {
        let t = k as f64 / 50.0;
        let t1 = if k < 150 {
            0.5 + 1.5 * k as f64 / 150.0
        } else {
            2.0 - 1.5 * (k - 150) as f64 / 150.0
        };
        let e = sensor.update(t, [t1, 0.5, 0.5]).expect("fk");
        states.push(e.friction_state[0]);
    }
    assert!(states[140] > 0.99, "pulling in: {}", states[140]);
    assert!(states[299] < -0.99, "paying out: {}", states[299]);
    // The turn takes several cycles through intermediate values, monotonically.
    let between = states[150..].iter().filter(|s| s.abs() < 0.9).count();
    assert!(between >= 2, "{between} cycles inside the band");
    // Monotone through the turn: the state is solved with the shape it makes, so it does not
    // overshoot and zig-zag from reading to reading (it did by up to 0.4 when it took the
    // slide of the last shape).
    for w in states[150..].windows(2) {
        assert!(w[1] <= w[0] + 1e-9, "state rose from {} to {}", w[0], w[1]);
    }
}

#[test]
fn load_cell_noise_alone_does_not_drag_the_friction_state_to_mid_band() {
    // HX711-like noise (5 mN rms) on all three cells: pull tendon 1 in, then hold 10 s.
    let robot = friction_robot(0.15);
    let mut sensor = Sensor::new(&robot, SenseConfig::default()).expect("config");
    let mut noise = Noise(3);
    let mut last = None;
    for k in 0..650 {
        let t1 = 0.5 + 1.5 * (k.min(150) as f64 / 150.0);
        let z = [t1, 0.5, 0.5].map(|t| t + 0.005 * noise.normal());
        last = Some(sensor.update(k as f64 / 50.0, z).expect("fk"));
    }
    let s = last.expect("an estimate").friction_state[0];
    // Measured: 1.00; 0.82 when every noisy reading slid the tendon (before the play).
    assert!(s > 0.9, "state after the hold {s}");
}

#[test]
fn the_estimate_with_friction_lies_between_the_two_directions() {
    let robot = friction_robot(0.15);
    let tensions = [1.6, 0.5, 0.5];
    let mut sensor = Sensor::new(&robot, SenseConfig::default()).expect("config");
    let mut est = None;
    for k in 0..100 {
        est = Some(sensor.update(k as f64 / 50.0, tensions).expect("fk"));
    }
    let est = est.expect("an estimate");
    let fk = |motion| {
        let mut input = FkInput::new(tensions);
        input.motion = [motion; 3];
        robot
            .forward(&input, &mut Guess::default())
            .expect("fk")
            .tip_position_m[0]
    };
    let pull = fk(smarod_cosserat::TendonMotion::PullIn);
    let pay = fk(smarod_cosserat::TendonMotion::PayOut);
    let (lo, hi) = (pull.min(pay), pull.max(pay));
    assert!(
        est.tip_m[0] >= lo - 1e-6 && est.tip_m[0] <= hi + 1e-6,
        "{} outside [{lo}, {hi}]",
        est.tip_m[0]
    );
}

#[test]
fn the_uncertainty_grows_with_the_noise_and_covers_the_noise_spread() {
    let robot = Robot::paper();
    let sigma_for = |noise_n: f64| {
        let mut sensor = Sensor::new(&robot, SenseConfig::default()).expect("config");
        let mut noise = Noise(5);
        let mut tips = Vec::new();
        let mut sigma = 0.0;
        for k in 0..400 {
            let z = [1.2, 0.6, 0.4].map(|t| t + noise_n * noise.normal());
            let e = sensor.update(k as f64 / 50.0, z).expect("fk");
            if k >= 200 {
                tips.push(e.tip_m);
                sigma = e.tip_sigma_m;
            }
        }
        let n = tips.len() as f64;
        let mean: Vec<f64> = (0..3)
            .map(|a| tips.iter().map(|p| p[a]).sum::<f64>() / n)
            .collect();
        let spread = (tips
            .iter()
            .map(|p| (0..3).map(|a| (p[a] - mean[a]).powi(2)).sum::<f64>())
            .sum::<f64>()
            / n)
            .sqrt();
        (sigma, spread)
    };
    let (s1, spread1) = sigma_for(0.01);
    let (s2, spread2) = sigma_for(0.02);
    assert!(s2 > 1.5 * s1, "sigma {s1} -> {s2} m for twice the noise");
    // The stated 1σ is of the order of the estimate's own scatter (within 3×).
    for (s, spread) in [(s1, spread1), (s2, spread2)] {
        assert!(
            s > spread / 3.0 && s < 3.0 * spread,
            "sigma {s} m, scatter {spread} m"
        );
    }
}

#[test]
fn bad_settings_and_readings_are_refused() {
    let robot = Robot::paper();
    let bad = SenseConfig {
        slip_length_m: -1.0,
        ..SenseConfig::default()
    };
    let err = Sensor::new(&robot, bad).expect_err("negative slip");
    assert!(err.to_string().contains("slip length"), "{err}");
    let mut sensor = Sensor::new(&robot, SenseConfig::default()).expect("config");
    let err = sensor.update(0.0, [1.0, f64::NAN, 0.5]).expect_err("NaN");
    assert!(err.to_string().contains("spring 2"), "{err}");
}

#[test]
fn the_play_operator_keeps_its_output_when_a_bound_is_not_a_number() {
    assert_eq!(play(0.1, 0.5, 0.2), 0.3);
    assert_eq!(play(0.1, 0.15, 0.2), 0.1);
    assert_eq!(play(0.1, f64::NAN, 0.2), 0.1);
    assert_eq!(play(0.1, 0.5, f64::NAN), 0.1);
}

#[test]
fn a_robot_the_model_cannot_solve_gives_errors_or_finite_shapes_never_a_panic() {
    let mut soft = Robot::paper();
    soft.rod.youngs_modulus_pa = 1e3;
    let mut dense = Robot::paper();
    dense.rod.density_kg_per_m3 = 1e30;
    let mut heavy = Robot::paper();
    heavy.tip_mass_offset_kg = 1e6;
    for robot in [soft, dense, heavy] {
        let mut sensor = Sensor::new(&robot, SenseConfig::default()).expect("config");
        let mut noise = Noise(9);
        for k in 0..100 {
            let t = k as f64 * 0.02;
            let f = [1.0 + 0.5 * (t * 3.0).sin(), 0.3, 0.3].map(|v| v + 0.005 * noise.normal());
            match sensor.update(t, f) {
                Ok(e) => assert!(
                    e.tip_m.iter().all(|v| v.is_finite()) && e.tip_sigma_m.is_finite(),
                    "{e:?}"
                ),
                Err(SenseError::Fk { .. }) => {}
                Err(e) => panic!("{e}"),
            }
        }
    }
}

/// The tracker's check of the bound: whatever σ the model states, the fraction of tracked
/// tips outside 2σ converges on 1 − coverage, within the adaptive-conformal bound.
#[test]
fn the_bound_check_widens_a_bound_that_is_too_tight_and_narrows_one_too_loose() {
    let robot = Robot::paper();
    for (model_sigma_m, widens) in [(3e-4, true), (2e-3, false)] {
        let config = SenseConfig {
            noise_n: Some(0.005),
            model_sigma_m,
            ..SenseConfig::default()
        };
        let mut sensor = Sensor::new(&robot, config).expect("config");
        let mut noise = Noise(11);
        let n = 2000;
        for k in 0..n {
            let z = [1.2, 0.6, 0.4].map(|t| t + 0.005 * noise.normal());
            let e = sensor.update(k as f64 / 50.0, z).expect("fk");
            // A "tracker" 1 mm rms per axis off the estimate: the model's σ is 0.3 mm (too
            // tight) or 2 mm (too loose), both within the scale's range of a true σ.
            let tracked = [0, 1, 2].map(|a| e.tip_m[a] + 1e-3 * noise.normal());
            sensor.score(tracked);
            sensor.check_bound(tracked);
        }
        let s = sensor.stats().expect("scored");
        let b = SenseConfig::default().bound_check;
        let (lo, hi) = (b.scale_range[0], b.scale_range[1]);
        let slack = ((hi / lo).ln() + b.gain) / (b.gain * n as f64);
        assert!(
            (s.coverage_2sigma - b.coverage).abs() <= slack,
            "coverage {} vs {} ± {slack}",
            s.coverage_2sigma,
            b.coverage
        );
        assert_eq!(s.bound_checks, n);
        if widens {
            assert!(s.bound_scale[0] > 2.0, "{:?}", s.bound_scale);
            assert!(
                s.coverage_2sigma_unchecked < 0.5,
                "{}",
                s.coverage_2sigma_unchecked
            );
        } else {
            assert!(s.bound_scale[0] < 0.8, "{:?}", s.bound_scale);
            assert!(
                s.coverage_2sigma_unchecked > 0.99,
                "{}",
                s.coverage_2sigma_unchecked
            );
        }
    }
}

#[test]
fn without_a_tracker_the_bound_keeps_its_scale() {
    let robot = Robot::paper();
    let mut sensor = Sensor::new(&robot, SenseConfig::default()).expect("config");
    let mut last = None;
    for k in 0..50 {
        last = Some(sensor.update(k as f64 / 50.0, [1.0, 0.5, 0.5]).expect("fk"));
    }
    assert_eq!(last.expect("estimate").bound_scale, 1.0);
}
