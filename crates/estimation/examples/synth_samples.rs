//! Writes an identification sample CSV generated from the rod model with hidden parameters
//! (E = 70 GPa, tip mass 3 g, μ = 0.08) and 0.2 mm tip noise, for trying `smarod identify`.
//!
//! `cargo run -p smarod-estimation --example synth_samples -- samples.csv [seed]`
#![allow(clippy::unwrap_used, clippy::expect_used)]

use smarod_cosserat::{Friction, Robot};
use smarod_estimation::identify::samples_to_csv;
use smarod_estimation::synth::{ExperimentDesign, identification_samples};

fn main() {
    let mut args = std::env::args().skip(1);
    let path = args.next().unwrap_or_else(|| "samples.csv".into());
    let seed: u64 = args
        .next()
        .map_or(1, |s| s.parse().expect("seed is an integer"));
    let mut truth = Robot::paper();
    truth.rod.youngs_modulus_pa = 70.0e9;
    truth.friction = Friction::Capstan { mu: 0.08 };
    truth.tip_mass_offset_kg = 0.003;
    let samples = identification_samples(&truth, &ExperimentDesign::default(), 0.2e-3, seed)
        .expect("model samples");
    std::fs::write(&path, samples_to_csv(&samples)).expect("write the CSV");
    println!("{} samples written to {path}", samples.len());
}
