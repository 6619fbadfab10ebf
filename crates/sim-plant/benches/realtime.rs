//! Real-time factor of the simulated plant: simulated seconds per wall-clock second for the
//! tension loop (RBF-SMC at 50 Hz, disk rod solved with the springs every 10 ms step).
//! `cargo bench -p smarod-sim-plant`; the plant-time throughput criterion prints as
//! "elem/s" is the real-time factor.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use smarod_controller::tension::{RbfSmc, RbfSmcConfig, TensionTrackConfig, run_tension_track};
use smarod_sim_plant::config::RodModel;
use smarod_sim_plant::{PlantConfig, SimPlant};

fn tension_loop(c: &mut Criterion, name: &str, model: RodModel, plant_s: f64) {
    let mut group = c.benchmark_group("plant");
    group.sample_size(10);
    // One "element" per simulated second: elements/s is the real-time factor.
    group.throughput(Throughput::Elements(plant_s as u64));
    group.bench_function(name, |b| {
        b.iter(|| {
            let mut config = PlantConfig::default();
            config.robot.model = model;
            let mut plant = SimPlant::new(config, 1).unwrap();
            let mut ctl = RbfSmc::new(RbfSmcConfig::default()).unwrap();
            let cfg = TensionTrackConfig {
                freq_hz: 1.0 / 27.6,
                duration_s: plant_s,
                settle_s: 0.0,
                ..TensionTrackConfig::default()
            };
            run_tension_track(&mut plant, &mut ctl, &cfg)
                .unwrap()
                .rms_error_n
        })
    });
    group.finish();
}

fn benches(c: &mut Criterion) {
    tension_loop(c, "tension_track_200s_disks", RodModel::Disks, 200.0);
    tension_loop(
        c,
        "tension_track_200s_constant_curvature",
        RodModel::ConstantCurvature,
        200.0,
    );
}

criterion_group!(plant, benches);
criterion_main!(plant);
