//! The weighing routine over the `Hardware` trait, on a quasi-static double of the robot: the
//! cosserat rod with ideal linear springs whose rest point the PWM duty sets, a first-order lag
//! toward equilibrium, HX711-like tension noise and a noisy tracker.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use smarod_controller::{ErrorKind, Hardware, HardwareError, Measurement, StatusFlags};
use smarod_cosserat::{Gravity, Robot};
use smarod_estimation::routine::{WeighRoutine, record_grasp};
use smarod_estimation::synth::{Noise, SpringRod};
use smarod_estimation::weigh::{ObservationChoice, WeighConfig, estimate_load};

#[derive(Debug, thiserror::Error)]
#[error("double: {0}")]
struct DoubleError(String);

impl HardwareError for DoubleError {
    fn kind(&self) -> ErrorKind {
        ErrorKind::Other
    }
}

/// Spring stroke per unit duty: duty 1 shortens the spring's rest point by 30 mm.
const STROKE_M: f64 = 0.030;
const K: f64 = 100.0;
const NOISE_N: f64 = 0.0046; // 2000 counts at 438000 counts/N
const TRACKER_M: f64 = 0.2e-3;
const TAU_S: f64 = 3.0;

struct Double {
    plant: SpringRod,
    duties: [f64; 3],
    load_kg: f64,
    time_s: f64,
    tensions_n: [f64; 3],
    target: ([f64; 3], [f64; 3]),
    noise: Noise,
}

impl Double {
    fn new(seed: u64) -> Self {
        let mut d = Double {
            plant: SpringRod {
                robot: Robot::paper(),
                stiffness_n_per_m: K,
                gravity: Gravity::HANGING,
            },
            duties: [0.0; 3],
            load_kg: 0.0,
            time_s: 0.0,
            tensions_n: [0.0; 3],
            target: ([0.0; 3], [0.0, 0.0, 0.12]),
            noise: Noise::new(seed),
        };
        d.update().unwrap();
        d.tensions_n = d.target.0;
        d
    }

    fn update(&mut self) -> Result<(), DoubleError> {
        let straight = self.plant.robot.rod.length_m;
        // A small pretension keeps every tendon taut at zero duty.
        let heat = self.duties.map(|d| straight - 0.004 - d * STROKE_M);
        let (f, fk) = self
            .plant
            .equilibrium(heat, self.load_kg, self.target.0)
            .map_err(|e| DoubleError(e.to_string()))?;
        self.target = (f, fk.tip_position_m);
        Ok(())
    }
}

impl Hardware for Double {
    type Error = DoubleError;
    fn read(&mut self) -> Result<Measurement, DoubleError> {
        let tensions_n = self.tensions_n.map(|f| f + NOISE_N * self.noise.normal());
        let tip = self.target.1.map(|p| p + TRACKER_M * self.noise.normal());
        Ok(Measurement {
            time_s: self.time_s,
            tensions_n,
            status: StatusFlags::default(),
            tracked_tip_m: Some(tip),
        })
    }
    fn set_duties(&mut self, duties: [f64; 3]) -> Result<(), DoubleError> {
        self.duties = duties;
        self.update()
    }
    fn set_pump(&mut self, _on: bool) -> Result<(), DoubleError> {
        Ok(())
    }
    fn tare(&mut self) -> Result<(), DoubleError> {
        Ok(())
    }
    fn now_s(&self) -> f64 {
        self.time_s
    }
    fn wait_until(&mut self, time_s: f64) -> Result<(), DoubleError> {
        if time_s > self.time_s {
            let a = (-(time_s - self.time_s) / TAU_S).exp();
            for i in 0..3 {
                self.tensions_n[i] = self.target.0[i] + (self.tensions_n[i] - self.target.0[i]) * a;
            }
            self.time_s = time_s;
        }
        Ok(())
    }
}

fn weigh(load_g: f64, seed: u64, choice: ObservationChoice) -> (f64, f64) {
    let mut hw = Double::new(seed);
    let routine = WeighRoutine {
        duties: [0.8, 0.1, 0.1],
        settle_heating_s: 30.0,
        settle_load_s: 30.0,
        record_s: 8.0,
        ..WeighRoutine::default()
    };
    let rec = record_grasp(&mut hw, &routine, |hw: &mut Double| {
        hw.load_kg = load_g * 1e-3;
        hw.update()
    })
    .unwrap();
    let config = WeighConfig {
        spring_stiffness_n_per_m: [K; 3],
        tension_noise_n: rec
            .before
            .tension_noise_of_mean_n()
            .max(rec.after.tension_noise_of_mean_n()),
        tracker_noise_m: rec.after.tracker_noise_of_mean_m(),
        ..WeighConfig::default()
    };
    let e = estimate_load(
        &Robot::paper(),
        &config,
        &rec.before.snapshot,
        &rec.after.snapshot,
        choice,
    )
    .unwrap();
    (e.estimated_load_kg * 1e3, e.uncertainty_kg * 1e3)
}

#[test]
fn the_routine_weighs_0_to_100_g_within_2_g_from_tensions_and_1_g_with_the_tracker() {
    for (i, load_g) in [0.0, 5.0, 10.0, 20.0, 35.0, 50.0, 75.0, 100.0]
        .into_iter()
        .enumerate()
    {
        let (t, ts) = weigh(load_g, 100 + i as u64, ObservationChoice::Tensions);
        let (b, bs) = weigh(load_g, 200 + i as u64, ObservationChoice::Both);
        println!(
            "{load_g:5.1} g: tensions {:+.3} ± {ts:.3} g, both {:+.3} ± {bs:.3} g",
            t - load_g,
            b - load_g
        );
        assert!((t - load_g).abs() < 2.0, "{load_g} g: tensions {t}");
        assert!((b - load_g).abs() < 1.0, "{load_g} g: both {b}");
    }
}

#[test]
fn the_routine_is_reproducible_for_a_seed() {
    assert_eq!(
        weigh(30.0, 5, ObservationChoice::Both),
        weigh(30.0, 5, ObservationChoice::Both)
    );
}

#[test]
fn a_duty_above_one_is_refused_before_anything_moves() {
    let mut hw = Double::new(1);
    let routine = WeighRoutine {
        duties: [1.2, 0.0, 0.0],
        ..WeighRoutine::default()
    };
    let e = record_grasp(
        &mut hw,
        &routine,
        |_: &mut Double| Ok::<(), DoubleError>(()),
    )
    .unwrap_err();
    assert!(e.to_string().contains("duty = 1.2"), "{e}");
    assert_eq!(hw.duties, [0.0; 3]);
}
