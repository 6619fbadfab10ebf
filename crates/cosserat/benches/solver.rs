//! Solver speed: cold and warm forward and inverse kinematics of the paper's robot.
//!
//! Warm = started from the solution of a neighbouring point 1 mm away, as in the control
//! loop. Run with `cargo bench -p smarod-cosserat --bench solver`.
#![allow(clippy::unwrap_used, missing_docs)]

use criterion::{Criterion, criterion_group, criterion_main};
use smarod_cosserat::{FkInput, Guess, IkInput, Robot};
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    let robot = Robot::paper();
    let tensions = [1.5, 0.8, 0.0];
    let fk = robot
        .forward(&FkInput::new(tensions), &mut Guess::default())
        .unwrap();
    let [x, y, _] = fk.tip_position_m;

    c.bench_function("fk_cold", |b| {
        b.iter(|| {
            let mut g = Guess::default();
            black_box(
                robot
                    .forward(black_box(&FkInput::new(tensions)), &mut g)
                    .unwrap(),
            )
        })
    });

    // A neighbour whose tip is about 1 mm away: 1 mm of tip motion needs ~0.03 N here.
    let neighbour = [1.5 + 0.03, 0.8, 0.0];
    let mut warm = Guess::default();
    robot.forward(&FkInput::new(neighbour), &mut warm).unwrap();
    c.bench_function("fk_warm", |b| {
        b.iter(|| {
            let mut g = warm;
            black_box(
                robot
                    .forward(black_box(&FkInput::new(tensions)), &mut g)
                    .unwrap(),
            )
        })
    });

    c.bench_function("ik_cold", |b| {
        b.iter(|| {
            let mut g = Guess::default();
            black_box(
                robot
                    .inverse(black_box(&IkInput::xy(x, y)), &mut g)
                    .unwrap(),
            )
        })
    });

    let mut warm_ik = Guess::default();
    robot
        .inverse(&IkInput::xy(x + 1e-3, y), &mut warm_ik)
        .unwrap();
    c.bench_function("ik_warm", |b| {
        b.iter(|| {
            let mut g = warm_ik;
            black_box(
                robot
                    .inverse(black_box(&IkInput::xy(x, y)), &mut g)
                    .unwrap(),
            )
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
