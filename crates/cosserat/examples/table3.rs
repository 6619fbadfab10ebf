//! Prints the paper's Table 3 (horizontal robot, tip loads 0–30 g) beside this model, with
//! Table 2's parameters. `cargo run -p smarod-cosserat --example table3`
#![allow(clippy::unwrap_used)]

use smarod_cosserat::{FkInput, Gravity, Guess, Robot};

fn main() {
    let real = [
        (-12.0, 119.0),
        (-42.0, 111.0),
        (-62.0, 100.0),
        (-74.0, 91.0),
    ];
    let paper_sim = [(-12.9, 119.2), (-42.9, 110.4), (-61.8, 98.9), (-73.1, 88.9)];
    let robot = Robot::paper();
    println!(
        "| load | real (x, z) mm | paper sim (x, z) mm | smarod (x, z) mm | smarod error mm |"
    );
    println!("|---|---|---|---|---|");
    for (k, load_g) in [0.0, 10.0, 20.0, 30.0].into_iter().enumerate() {
        let input = FkInput {
            load_kg: load_g * 1e-3,
            gravity: Gravity::new([-1.0, 0.0, 0.0]).unwrap(),
            ..FkInput::new([0.0; 3])
        };
        let p = robot
            .forward(&input, &mut Guess::default())
            .unwrap()
            .tip_position_m;
        let (x, z) = (p[0] * 1e3, p[2] * 1e3);
        let e = ((x - real[k].0).powi(2) + (z - real[k].1).powi(2)).sqrt();
        println!(
            "| {load_g} g | ({}, {}) | ({}, {}) | ({x:.1}, {z:.1}) | {e:.2} |",
            real[k].0, real[k].1, paper_sim[k].0, paper_sim[k].1
        );
    }
}
