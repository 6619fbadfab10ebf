//! Grid search of the disk rod's E, disk mass and tip mass against the paper's Table 3 real
//! tips (horizontal, no tendon tension). `cargo run --release -p smarod-sim-plant --example
//! fit_table3`; prints the best candidates (how the defaults were chosen).
#![allow(clippy::unwrap_used, clippy::expect_used)]

use smarod_sim_plant::config::TrueRobot;
use smarod_sim_plant::disks::DiskRod;

const REAL_MM: [[f64; 2]; 4] = [
    [-12.0, 119.0],
    [-42.0, 111.0],
    [-62.0, 100.0],
    [-74.0, 91.0],
];

fn main() {
    let mut best = Vec::new();
    for ie in 0..=24 {
        let e = 40e9 + f64::from(ie) * 2e9;
        for id in 0..=10 {
            let disk = 0.2e-3 + f64::from(id) * 0.08e-3;
            for it in 0..=24 {
                let tip = 0.5e-3 + f64::from(it) * 0.25e-3;
                let mut robot = TrueRobot {
                    gravity: [-1.0, 0.0, 0.0],
                    youngs_modulus_pa: e,
                    disk_mass_kg: disk,
                    tip_mass_kg: tip,
                    ..TrueRobot::default()
                };
                robot.capstan_mu = 0.0;
                let mut rod = DiskRod::new(robot.disk_params());
                let mut errs = [0.0; 4];
                for (k, real) in REAL_MM.iter().enumerate() {
                    let s = rod.solve([0.0; 3], 0.01 * k as f64).unwrap();
                    let dx = s.tip_m[0] * 1e3 - real[0];
                    let dz = s.tip_m[2] * 1e3 - real[1];
                    errs[k] = (dx * dx + dz * dz).sqrt();
                }
                let worst3 = errs[..3].iter().copied().fold(0.0, f64::max);
                let score = worst3.max(errs[3] / 2.5);
                best.push((score, e, disk, tip, errs));
            }
        }
    }
    best.sort_by(|a, b| a.0.total_cmp(&b.0));
    for (score, e, disk, tip, errs) in best.iter().take(15) {
        println!(
            "score {score:.3}  E {:.1} GPa  disk {:.2} g  tip {:.2} g  errors mm {:.2} {:.2} {:.2} {:.2}",
            e / 1e9,
            disk * 1e3,
            tip * 1e3,
            errs[0],
            errs[1],
            errs[2],
            errs[3]
        );
    }
}
