//! Repeats one solver case many times, for instruction counting under
//! `valgrind --tool=callgrind` (load-independent, unlike wall time on a shared machine):
//! `cargo build --release -p smarod-cosserat --example solver_cost` then
//! `valgrind --tool=callgrind target/release/examples/solver_cost fk_warm 1000`.
#![allow(clippy::unwrap_used)]

use smarod_cosserat::{FkInput, Guess, IkInput, Robot};
use std::hint::black_box;

fn main() {
    let mut args = std::env::args().skip(1);
    let case = args.next().unwrap_or_else(|| "fk_warm".into());
    let n: usize = args.next().and_then(|s| s.parse().ok()).unwrap_or(1000);
    let robot = Robot::paper();
    let t = [1.5, 0.8, 0.0];
    let fk = robot
        .forward(&FkInput::new(t), &mut Guess::default())
        .unwrap();
    let [x, y, _] = fk.tip_position_m;
    let mut warm_fk = Guess::default();
    robot
        .forward(&FkInput::new([1.53, 0.8, 0.0]), &mut warm_fk)
        .unwrap();
    let mut warm_ik = Guess::default();
    robot
        .inverse(&IkInput::xy(x + 1e-3, y), &mut warm_ik)
        .unwrap();
    let mut iters = 0;
    for _ in 0..n {
        match case.as_str() {
            "fk_cold" => {
                iters += robot
                    .forward(black_box(&FkInput::new(t)), &mut Guess::default())
                    .unwrap()
                    .iterations
            }
            "fk_warm" => {
                iters += robot
                    .forward(black_box(&FkInput::new(t)), &mut warm_fk.clone())
                    .unwrap()
                    .iterations
            }
            "ik_cold" => {
                iters += robot
                    .inverse(black_box(&IkInput::xy(x, y)), &mut Guess::default())
                    .unwrap()
                    .iterations
            }
            _ => {
                iters += robot
                    .inverse(black_box(&IkInput::xy(x, y)), &mut warm_ik.clone())
                    .unwrap()
                    .iterations
            }
        }
    }
    println!("{case}: {} iterations per solve", iters as f64 / n as f64);
}
