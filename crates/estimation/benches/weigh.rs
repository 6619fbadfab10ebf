//! Cost of one load estimate (tensions alone, and tensions + tracker) and of one
//! identification of E, tip mass and μ over the default 168-sample design.
//!
//! `cargo bench -p smarod-estimation --bench weigh`
#![allow(clippy::unwrap_used, missing_docs)]

use criterion::{Criterion, criterion_group, criterion_main};
use smarod_cosserat::{Friction, Gravity, Robot};
use smarod_estimation::identify::{IdentifyOptions, identify};
use smarod_estimation::synth::{ExperimentDesign, SpringRod, identification_samples};
use smarod_estimation::weigh::{ObservationChoice, Snapshot, WeighConfig, estimate_load};
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    let plant = SpringRod {
        robot: Robot::paper(),
        stiffness_n_per_m: 100.0,
        gravity: Gravity::HANGING,
    };
    let pose = [2.0, 0.2, 0.2];
    let heat = plant.heating_for(pose, 0.0).unwrap();
    let (f0, fk0) = plant.equilibrium(heat, 0.0, pose).unwrap();
    let (f1, fk1) = plant.equilibrium(heat, 0.040, f0).unwrap();
    let before = Snapshot {
        tensions_n: f0,
        tracked_tip_m: Some(fk0.tip_position_m),
    };
    let after = Snapshot {
        tensions_n: f1,
        tracked_tip_m: Some(fk1.tip_position_m),
    };
    let config = WeighConfig {
        tension_noise_n: 0.001,
        ..WeighConfig::default()
    };
    let robot = Robot::paper();
    for (name, choice) in [
        ("weigh_tensions", ObservationChoice::Tensions),
        ("weigh_tensions_and_tracker", ObservationChoice::Both),
    ] {
        c.bench_function(name, |b| {
            b.iter(|| {
                estimate_load(
                    black_box(&robot),
                    &config,
                    black_box(&before),
                    black_box(&after),
                    choice,
                )
                .unwrap()
            })
        });
    }

    let mut truth = Robot::paper();
    truth.rod.youngs_modulus_pa = 70.0e9;
    truth.friction = Friction::Capstan { mu: 0.08 };
    truth.tip_mass_offset_kg = 0.003;
    let samples = identification_samples(&truth, &ExperimentDesign::default(), 0.2e-3, 1).unwrap();
    let mut group = c.benchmark_group("identify");
    group.sample_size(10);
    group.bench_function("identify_168_samples", |b| {
        b.iter(|| {
            identify(
                &Robot::paper(),
                black_box(&samples),
                IdentifyOptions::default(),
            )
            .unwrap()
        })
    });
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
