//! Probe of what the drafts do to a weighing grasp: the simulator's own spring state (spring 1's
//! temperature, martensite fraction, force, and the true tip) over repeated grasps of one mass
//! at the weighing duties 0.5/0.1/0.1, each as `smarod weigh` does it (the mass on for 100 s
//! and off, 210 s empty, on, 210 s loaded, off), after a 1 h warm-up.
//!
//! `draft_probe SEED MASS_G`; environment `DRAFT` overrides the draft rms. Prints per grasp the
//! range of spring 1's effective temperature T − s·F in each hold, the 10 s means before and
//! after, and their differences (Δξ, ΔF, tip Δx, Δz in mm).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::print_stdout)]
use smarod_controller::Hardware;
use smarod_sim_plant::{PlantConfig, SimPlant};

/// Means over the last `rec` s of a hold, and the effective-temperature range over all of it.
struct Hold {
    temperature_c: f64,
    fraction: f64,
    force_n: f64,
    tip_m: [f64; 3],
    t_eff_min_c: f64,
    t_eff_max_c: f64,
}

fn hold(p: &mut SimPlant, secs: f64, rec: f64, shift_k_per_n: f64) -> Hold {
    let t0 = p.now_s();
    let steps = (secs / 0.05) as usize;
    let n = (rec / 0.05) as usize;
    let mut h = Hold {
        temperature_c: 0.0,
        fraction: 0.0,
        force_n: 0.0,
        tip_m: [0.0; 3],
        t_eff_min_c: f64::MAX,
        t_eff_max_c: f64::MIN,
    };
    for i in 0..steps {
        p.wait_until(t0 + (i + 1) as f64 * 0.05).unwrap();
        let st = p.state();
        let t_eff = st.temperatures_c[0] - shift_k_per_n * st.forces_n[0];
        h.t_eff_min_c = h.t_eff_min_c.min(t_eff);
        h.t_eff_max_c = h.t_eff_max_c.max(t_eff);
        if i >= steps - n {
            h.temperature_c += st.temperatures_c[0] / n as f64;
            h.fraction += st.fractions[0] / n as f64;
            h.force_n += st.forces_n[0] / n as f64;
            for k in 0..3 {
                h.tip_m[k] += st.tip_m[k] / n as f64;
            }
        }
    }
    h
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let seed: u64 = args.get(1).map(|s| s.parse().unwrap()).unwrap_or(0);
    let mass_g: f64 = args.get(2).map(|s| s.parse().unwrap()).unwrap_or(100.0);
    let mut config = PlantConfig::default();
    if let Ok(v) = std::env::var("DRAFT") {
        config.thermal.draft_rms = v.parse().unwrap();
    }
    let shift = config.sma.stress_shift_k_per_n;
    let mut p = SimPlant::new(config, seed).unwrap();
    p.set_duties([0.5, 0.1, 0.1]).unwrap();
    let t = p.now_s() + 3600.0;
    p.wait_until(t).unwrap();
    for _ in 0..12 {
        p.set_load_kg(mass_g * 1e-3).unwrap();
        let c = hold(&mut p, 100.0, 10.0, shift);
        p.set_load_kg(0.0).unwrap();
        let b = hold(&mut p, 210.0, 10.0, shift);
        p.set_load_kg(mass_g * 1e-3).unwrap();
        let a = hold(&mut p, 210.0, 10.0, shift);
        p.set_load_kg(0.0).unwrap();
        println!(
            "cond Teff [{:.2}, {:.2}] | before T {:.2} xi {:.4} F {:.3} Teff [{:.2}, {:.2}] | \
             after T {:.2} xi {:.4} F {:.3} Teff [{:.2}, {:.2}] | dxi {:.4} dF {:.3} \
             dtip x {:.3} z {:.3} mm",
            c.t_eff_min_c,
            c.t_eff_max_c,
            b.temperature_c,
            b.fraction,
            b.force_n,
            b.t_eff_min_c,
            b.t_eff_max_c,
            a.temperature_c,
            a.fraction,
            a.force_n,
            a.t_eff_min_c,
            a.t_eff_max_c,
            a.fraction - b.fraction,
            a.force_n - b.force_n,
            (a.tip_m[0] - b.tip_m[0]) * 1e3,
            (a.tip_m[2] - b.tip_m[2]) * 1e3
        );
    }
}
