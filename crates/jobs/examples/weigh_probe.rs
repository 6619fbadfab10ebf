//! Probe of the weighing's limits: the grasps of `smarod weigh` over `SimPlant`, with the
//! conditioning grasp on or off and the plant's friction and drafts overridable, then the scale
//! estimator on them.
//!
//! `weigh_probe SEED COND SETTLE_S LOADS DUTIES` with COND 0 (no conditioning) or 5 (the mass
//! on for 100 s and off before each grasp, as the routine does); LOADS a list whose first
//! `CAL` (default 14) are the calibration (each mass twice), the rest weighed. Environment:
//! `HEAT` (warm-up s, default 800), `MU` (capstan μ), `DRAFT` (draft rms). Prints each grasp's
//! response, then each weighed load's tracker and tensions-only error.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::print_stdout)]
use smarod_controller::Hardware;
use smarod_estimation::scale::{
    Evidence, Response, ScaleCalibration, ScalePoint, ScaleWeighConfig,
};
use smarod_sim_plant::{PlantConfig, SimPlant};

fn rec(p: &mut SimPlant, secs: f64) -> ([f64; 3], [f64; 3]) {
    let n = (secs / 0.05) as usize;
    let t0 = p.now_s();
    let (mut f, mut x) = ([0.0; 3], [0.0; 3]);
    for i in 0..n {
        p.wait_until(t0 + (i + 1) as f64 * 0.05).unwrap();
        let m = p.read().unwrap();
        let tip = m.tracked_tip_m.unwrap();
        for k in 0..3 {
            f[k] += m.tensions_n[k] / n as f64;
            x[k] += tip[k] / n as f64;
        }
    }
    (f, x)
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let seed: u64 = args.get(1).map(|s| s.parse().unwrap()).unwrap_or(0);
    let cond: u32 = args.get(2).map(|s| s.parse().unwrap()).unwrap_or(1);
    let settle: f64 = args.get(3).map(|s| s.parse().unwrap()).unwrap_or(200.0);
    let loads: Vec<f64> = args
        .get(4)
        .map(|s| s.split(',').map(|v| v.parse().unwrap()).collect())
        .unwrap_or(vec![
            0.0, 50.0, 100.0, 20.0, 95.0, 7.0, 61.0, 0.0, 33.0, 80.0, 50.0,
        ]);
    let duties: [f64; 3] = args
        .get(5)
        .map(|s| {
            let v: Vec<f64> = s.split(',').map(|v| v.parse().unwrap()).collect();
            [v[0], v[1], v[2]]
        })
        .unwrap_or([0.45, 0.15, 0.15]);
    let mut config = PlantConfig::default();
    let env = |k: &str| std::env::var(k).ok().and_then(|v| v.parse::<f64>().ok());
    if let Some(v) = env("MU") {
        config.robot.capstan_mu = v;
    }
    if let Some(v) = env("DRAFT") {
        config.thermal.draft_rms = v;
    }
    if let Some(v) = env("SHIFT") {
        config.sma.stress_shift_k_per_n = v;
    }
    let mut p = SimPlant::new(config, seed).unwrap();
    p.set_duties(duties).unwrap();
    let heat: f64 = std::env::var("HEAT")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(800.0);
    let t = p.now_s() + heat;
    p.wait_until(t).unwrap();
    let ncal: usize = std::env::var("CAL")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(14);
    let mut responses = Vec::new();
    for &w in &loads {
        match cond {
            1 => {
                // move away and back
                p.set_duties([0.15, 0.45, 0.15]).unwrap();
                let t = p.now_s() + 60.0;
                p.wait_until(t).unwrap();
                p.set_duties(duties).unwrap();
            }
            2 => {
                p.set_duties([0.0, 0.0, 0.0]).unwrap();
                let t = p.now_s() + 60.0;
                p.wait_until(t).unwrap();
                p.set_duties(duties).unwrap();
            }
            3 => {
                p.set_duties(duties.map(|d| (d + 0.15_f64).min(1.0)))
                    .unwrap();
                let t = p.now_s() + 40.0;
                p.wait_until(t).unwrap();
                p.set_duties(duties).unwrap();
            }
            4 => {
                p.set_duties([(duties[0] + 0.2_f64).min(1.0), duties[1], duties[2]])
                    .unwrap();
                let t = p.now_s() + 40.0;
                p.wait_until(t).unwrap();
                p.set_duties(duties).unwrap();
            }
            5 => {
                p.set_load_kg(w * 1e-3).unwrap();
                let t = p.now_s() + 100.0;
                p.wait_until(t).unwrap();
                p.set_load_kg(0.0).unwrap();
            }
            _ => {}
        }
        let t = p.now_s() + settle;
        p.wait_until(t).unwrap();
        let (fb, xb) = rec(&mut p, 10.0);
        p.set_load_kg(w * 1e-3).unwrap();
        let t = p.now_s() + settle;
        p.wait_until(t).unwrap();
        let (fa, xa) = rec(&mut p, 10.0);
        p.set_load_kg(0.0).unwrap();
        let r = Response {
            rows: [
                fa[0] - fb[0],
                fa[1] - fb[1],
                fa[2] - fb[2],
                xa[0] - xb[0],
                xa[1] - xb[1],
                xa[2] - xb[2],
            ],
        };
        responses.push((w, r));
        println!(
            "{w} {} {} {} {} {} {} {} {} {}",
            fa[0] - fb[0],
            fa[1] - fb[1],
            fa[2] - fb[2],
            (xa[0] - xb[0]) * 1e3,
            (xa[1] - xb[1]) * 1e3,
            (xa[2] - xb[2]) * 1e3,
            fb[0],
            fb[1],
            fb[2]
        );
    }
    let points: Vec<ScalePoint> = responses[..ncal.min(responses.len())]
        .iter()
        .map(|(w, r)| ScalePoint {
            mass_kg: w * 1e-3,
            response: *r,
        })
        .collect();
    let cal = ScaleCalibration::fit(&points).unwrap();
    let config = ScaleWeighConfig::default();
    let mut worst = [0.0f64; 2];
    for (w, r) in &responses[ncal.min(responses.len())..] {
        let mut line = format!("weighed {w:5.1} g:");
        for (k, e) in [Evidence::Tracker, Evidence::Tensions]
            .into_iter()
            .enumerate()
        {
            match cal.weigh(r, e, &config) {
                Ok(est) => {
                    let err = est.estimated_load_kg * 1e3 - w;
                    worst[k] = worst[k].max(err.abs());
                    line += &format!("  {e:?} {err:+.2} ± {:.2} g", est.uncertainty_kg * 1e3);
                }
                Err(x) => {
                    worst[k] = f64::INFINITY;
                    line += &format!("  {e:?} {x}");
                }
            }
        }
        println!("{line}");
    }
    println!(
        "worst: tracker {:.2} g, tensions {:.2} g",
        worst[0], worst[1]
    );
}
