//! Identifies the springs' stiffness at constant heating on the simulated plant, as an
//! operator would on the robot: hold fixed duties, let the springs settle, put a known mass
//! on the tip and read how far the tensions move at once; the controller's model (the paper's
//! robot, no calibration) gives how far each tendon's path moved, `k = ΣΔF·Δℓ / ΣΔℓ²` over the
//! tendons and poses (the rows `F_s − F_r = k·(ℓ_s − ℓ_r)` of `smarod identify`'s heat groups).
//! Nothing is read off the plant's configuration.
//!
//! `cargo run --release -p smarod-jobs --example spring_stiffness -- SEED [MASS_G]`

use smarod_controller::Hardware;
use smarod_cosserat::{FkInput, Guess, Robot};
use smarod_sim_plant::{PlantConfig, SimPlant};

type Result<T> = std::result::Result<T, Box<dyn std::error::Error>>;

fn mean_tensions(plant: &mut SimPlant, from_s: f64, seconds: f64) -> Result<[f64; 3]> {
    let mut sum = [0.0; 3];
    let n = (seconds * 50.0) as usize;
    for k in 0..n {
        plant.wait_until(from_s + k as f64 * 0.02)?;
        let m = plant.read()?;
        for i in 0..3 {
            sum[i] += m.tensions_n[i] / n as f64;
        }
    }
    Ok(sum)
}

fn lengths(robot: &Robot, tensions_n: [f64; 3], load_kg: f64) -> Result<[f64; 3]> {
    let mut input = FkInput::new(tensions_n.map(|t| t.clamp(0.0, 7.0)));
    input.load_kg = load_kg;
    Ok(robot
        .forward(&input, &mut Guess::default())?
        .tendon_lengths_m)
}

fn main() -> Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let seed: u64 = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(0);
    let mass_kg = args
        .get(2)
        .and_then(|s| s.parse::<f64>().ok())
        .unwrap_or(10.0)
        * 1e-3;
    let mut plant = SimPlant::new(PlantConfig::default(), seed)?;
    let robot = Robot::paper();
    let poses = [
        [0.3, 0.12, 0.12],
        [0.12, 0.3, 0.12],
        [0.12, 0.12, 0.3],
        [0.26, 0.26, 0.1],
        [0.1, 0.26, 0.26],
        [0.26, 0.1, 0.26],
    ];
    let (mut num, mut den) = (0.0, 0.0);
    let mut t = 0.0;
    for duties in poses {
        plant.set_duties(duties)?;
        t += 90.0;
        let before = mean_tensions(&mut plant, t, 1.0)?;
        t += 1.0;
        plant.set_load_kg(mass_kg)?;
        t += 0.2;
        let after = mean_tensions(&mut plant, t, 1.0)?;
        t += 1.0;
        plant.set_load_kg(0.0)?;
        let l0 = lengths(&robot, before, 0.0)?;
        let l1 = lengths(&robot, after, mass_kg)?;
        for i in 0..3 {
            let (df, dl) = (after[i] - before[i], l1[i] - l0[i]);
            println!(
                "duties {duties:?} tendon {}: dF {:+.4} N, dl {:+.3} mm, dF/dl {:.1} N/m",
                i + 1,
                df,
                dl * 1e3,
                df / dl
            );
            num += df * dl;
            den += dl * dl;
        }
    }
    println!("spring stiffness {:.1} N/m (seed {seed})", num / den);
    Ok(())
}
