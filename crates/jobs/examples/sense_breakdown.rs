//! Where the shape estimate's error comes from, on the default simulated plant.
//!
//! `cargo run --release -p smarod-jobs --example sense_breakdown -- heart|whut [SEED [PLANT.toml]]`
//!
//! `BREAKDOWN_CACHE=FILE` keeps the recorded run in FILE (and re-reads it next time, so the
//! estimators can be re-run offline on the same readings); `BREAKDOWN_CSV=FILE` writes the
//! per-cycle series; `SLIP_UM` sets the estimator's slip length; `LOAD_G` the carried load.
//!
//! Runs the CLI's default tracking job (calibration included) on a recording wrapper of the
//! simulated plant, then re-runs estimators offline on the recorded streams and prints, per
//! letter, the max / mean distance to the plant's noise-free tip of:
//! - `est`: the tracking loop's estimate (measured tensions);
//! - `clean`: the same estimator on the noise-free spring forces (no load-cell noise, no lag);
//! - `plant-s`: the estimator's Dahl state driven by the plant's own tendon path lengths
//!   (instead of the FK's), on the noise-free forces;
//! - `best-s`: the best friction state per cycle out of a grid over [−1, 1]³ (what no
//!   friction state of the one-effective-tension model can beat: the model's own error);
//! - `mu0`: FK of the noise-free forces without friction;
//! - `offline`: the estimator as it is now on the recorded (measured) tensions, against the
//!   true tip and against the reference (what `track` reports as "estimated").
//!
//! Diagnosis only: it reads the plant's truth, which no estimator may.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::cell::RefCell;
use std::rc::Rc;

use smarod_controller::sense::{SenseConfig, Sensor};
use smarod_controller::{Hardware, Measurement};
use smarod_cosserat::{FkInput, Friction, Guess, Robot};
use smarod_jobs::{LogChoice, PlantSpec, TrackHooks, TrackOptions, track_on_hardware};
use smarod_sim_plant::{PlantError, PlantState, SimPlant};

struct Recorder<'a> {
    plant: &'a mut SimPlant,
    last: Rc<RefCell<Option<(Measurement, PlantState)>>>,
}

impl Hardware for Recorder<'_> {
    type Error = PlantError;
    fn read(&mut self) -> Result<Measurement, PlantError> {
        let m = self.plant.read()?;
        *self.last.borrow_mut() = Some((m, self.plant.state()));
        Ok(m)
    }
    fn set_duties(&mut self, duties: [f64; 3]) -> Result<(), PlantError> {
        self.plant.set_duties(duties)
    }
    fn set_pump(&mut self, on: bool) -> Result<(), PlantError> {
        self.plant.set_pump(on)
    }
    fn tare(&mut self) -> Result<(), PlantError> {
        self.plant.tare()
    }
    fn now_s(&self) -> f64 {
        self.plant.now_s()
    }
    fn wait_until(&mut self, time_s: f64) -> Result<(), PlantError> {
        self.plant.wait_until(time_s)
    }
}

#[derive(Clone)]
struct Row {
    t: f64,
    label: Option<String>,
    scored: bool,
    reference: [f64; 3],
    est: [f64; 3],
    measured: [f64; 3],
    forces: [f64; 3],
    tip: [f64; 3],
    lengths: [f64; 3],
}

fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

/// FK of the frictionless robot at effective tensions `t·exp(−μφs)`, φ iterated twice.
fn fk_with_state(
    robot: &Robot,
    mu: f64,
    forces: [f64; 3],
    s: [f64; 3],
    phi0: f64,
    guess: &mut Guess,
) -> ([f64; 3], [f64; 3], f64) {
    let mut phi = phi0;
    let mut out = ([0.0; 3], [0.0; 3], phi0);
    for _ in 0..2 {
        let eff = [0, 1, 2].map(|i| (forces[i] * (-mu * phi * s[i]).exp()).clamp(0.0, 7.0));
        let mut input = FkInput::new(eff);
        input.load_kg = load_g() * 1e-3;
        let sol = robot.forward(&input, guess).expect("fk");
        phi = sol.bend_angle_rad;
        out = (sol.tip_position_m, sol.tendon_lengths_m, phi);
    }
    out
}

type Cal = [f64; 5];

fn load_g() -> f64 {
    std::env::var("LOAD_G").map_or(0.0, |v| v.parse().unwrap())
}

fn record(
    trajectory: &str,
    seed: u64,
    plant_file: Option<&std::path::Path>,
) -> (Cal, Vec<Row>, String) {
    let spec = PlantSpec::load(plant_file).expect("plant");
    let mut plant = SimPlant::new(spec.config.clone(), seed).expect("plant");
    plant.set_load_kg(load_g() * 1e-3).expect("load");
    let last = Rc::new(RefCell::new(None));
    let rows = Rc::new(RefCell::new(Vec::<Row>::new()));
    let mut rec = Recorder {
        plant: &mut plant,
        last: last.clone(),
    };
    let options = TrackOptions {
        trajectory: trajectory.into(),
        load_g: load_g(),
        log: LogChoice::Off,
        ..TrackOptions::default()
    };
    let outcome = {
        let rows = rows.clone();
        let last = last.clone();
        let mut hooks = TrackHooks {
            observer: Some(Box::new(move |r| {
                let (m, st) = (*last.borrow()).expect("a reading");
                rows.borrow_mut().push(Row {
                    t: r.time_s,
                    label: r.reference_label.map(str::to_owned),
                    scored: !r.lead_in,
                    reference: r.reference_tip_m,
                    est: r.estimated_tip_m,
                    measured: m.tensions_n,
                    forces: st.forces_n,
                    tip: st.tip_m,
                    lengths: st.tendon_lengths_m,
                });
            })),
            ..TrackHooks::default()
        };
        track_on_hardware(&options, &mut rec, "sim", &mut hooks).expect("track")
    };
    let c = outcome.calibration.expect("calibrated");
    let rows = rows.borrow().clone();
    let report = format!(
        "{:?}",
        outcome
            .report
            .sensing
            .map(|s| (s.coverage_2sigma, s.mean_sigma_m * 1e3))
    );
    (
        [
            c.youngs_modulus_pa,
            c.tip_mass_offset_kg,
            c.friction_mu,
            c.rms_after_m,
            c.friction_mu_std_error,
        ],
        rows,
        report,
    )
}

fn save(c: &Cal, rows: &[Row]) -> String {
    let mut out = c.map(|v| format!("{v:e}")).join(",") + "\n";
    for r in rows {
        let mut v = vec![
            r.t.to_string(),
            r.label.clone().unwrap_or_default(),
            r.scored.to_string(),
        ];
        for a in [r.reference, r.est, r.measured, r.forces, r.tip, r.lengths] {
            v.extend(a.iter().map(|x| format!("{x:e}")));
        }
        out += &(v.join(",") + "\n");
    }
    out
}

fn load(text: &str) -> (Cal, Vec<Row>) {
    let mut lines = text.lines();
    let c: Vec<f64> = lines
        .next()
        .unwrap()
        .split(',')
        .map(|v| v.parse().unwrap())
        .collect();
    let rows = lines
        .map(|line| {
            let f: Vec<&str> = line.split(',').collect();
            let a = |i: usize| -> [f64; 3] { [0, 1, 2].map(|j| f[3 + 3 * i + j].parse().unwrap()) };
            Row {
                t: f[0].parse().unwrap(),
                label: (!f[1].is_empty()).then(|| f[1].to_owned()),
                scored: f[2] == "true",
                reference: a(0),
                est: a(1),
                measured: a(2),
                forces: a(3),
                tip: a(4),
                lengths: a(5),
            }
        })
        .collect();
    ([c[0], c[1], c[2], c[3], c[4]], rows)
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let trajectory = args.get(1).cloned().unwrap_or_else(|| "heart".into());
    let seed: u64 = args.get(2).map_or(0, |s| s.parse().expect("seed"));
    let plant_file = args.get(3).map(std::path::PathBuf::from);
    let cache = std::env::var("BREAKDOWN_CACHE").ok();
    let cached = cache.as_ref().and_then(|p| std::fs::read_to_string(p).ok());
    let (c, rows, report) = match cached {
        Some(text) => {
            let (c, rows) = load(&text);
            (c, rows, None)
        }
        None => {
            let (c, rows, report) = record(&trajectory, seed, plant_file.as_deref());
            if let Some(p) = &cache {
                std::fs::write(p, save(&c, &rows)).unwrap();
            }
            (c, rows, Some(report))
        }
    };
    println!(
        "calibrated: E {:.2} GPa, tip mass {:.3} g, mu {:.4}, residual {:.3} mm rms",
        c[0] * 1e-9,
        c[1] * 1e3,
        c[2],
        c[3] * 1e3
    );
    let mut robot = Robot::paper();
    robot.rod.youngs_modulus_pa = c[0];
    robot.tip_mass_offset_kg = c[1];
    robot.friction = Friction::Capstan { mu: c[2] };
    let mu = c[2];
    let mut frictionless = robot;
    frictionless.friction = Friction::None;
    let l = robot.rod.length_m;
    let config = SenseConfig {
        model_sigma_m: c[3] / 3f64.sqrt(),
        load_kg: load_g() * 1e-3,
        slip_length_m: std::env::var("SLIP_UM").map_or(1e-3, |v| v.parse::<f64>().unwrap() * 1e-6),
        mu_rel_uncertainty: if (c[4] / c[2]).is_finite() {
            c[4] / c[2]
        } else {
            0.25
        },
        ..SenseConfig::default()
    };

    // Offline estimates.
    let mut sensor_meas = Sensor::new(&robot, config).unwrap();
    let mut sensor_clean = Sensor::new(&robot, config).unwrap();
    let n = rows.len();
    let mut meas = vec![[0.0; 3]; n];
    let mut sigma = vec![0.0; n];
    let mut clean = vec![[0.0; 3]; n];
    let mut plant_s = vec![[0.0; 3]; n];
    let mut best_s = vec![[f64::NAN; 3]; n];
    let mut best_state = vec![[f64::NAN; 3]; n];
    let mut mu0 = vec![[0.0; 3]; n];
    let mut state_plant = [1.0f64; 3];
    let mut state_est = vec![[0.0; 3]; n];
    let mut phi_plant = 0.0;
    let (mut g1, mut g2, mut g3) = (Guess::default(), Guess::default(), Guess::default());
    let x0 = config.slip_length_m;
    let grid = [-1.0, -0.5, 0.0, 0.5, 1.0];
    for (k, r) in rows.iter().enumerate() {
        let e = sensor_meas.update(r.t, r.measured).unwrap();
        meas[k] = e.tip_m;
        sigma[k] = e.tip_sigma_m;
        state_est[k] = e.friction_state;
        clean[k] = sensor_clean.update(r.t, r.forces).unwrap().tip_m;
        if k > 0 {
            for i in 0..3 {
                let pull = rows[k - 1].lengths[i] - r.lengths[i];
                let target = if pull >= 0.0 { 1.0 } else { -1.0 };
                state_plant[i] = target + (state_plant[i] - target) * (-pull.abs() / x0).exp();
            }
        }
        let (tip, _, phi) =
            fk_with_state(&frictionless, mu, r.forces, state_plant, phi_plant, &mut g1);
        phi_plant = phi;
        plant_s[k] = tip;
        let mut input = FkInput::new(r.forces.map(|f| f.clamp(0.0, 7.0)));
        input.load_kg = load_g() * 1e-3;
        mu0[k] = frictionless
            .forward(&input, &mut g2)
            .unwrap()
            .tip_position_m;
        if r.scored && k % 4 == 0 {
            let mut best = (f64::INFINITY, [0.0; 3], [0.0; 3]);
            for &a in &grid {
                for &b in &grid {
                    for &cc in &grid {
                        let mut g = g3;
                        let (tip, _, _) =
                            fk_with_state(&frictionless, mu, r.forces, [a, b, cc], phi, &mut g);
                        let d = dist(tip, r.tip);
                        if d < best.0 {
                            best = (d, tip, [a, b, cc]);
                            g3 = g;
                        }
                    }
                }
            }
            best_s[k] = best.1;
            best_state[k] = best.2;
        }
    }

    let mut labels: Vec<Option<String>> = vec![None];
    for r in &rows {
        if r.label.is_some() && !labels.contains(&r.label) {
            labels.push(r.label.clone());
        }
    }
    let pct = |m: f64| 100.0 * m / l;
    println!(
        "{:>6} {:>15} {:>15} {:>15} {:>15} {:>15} {:>15} {:>15} {:>15} {:>15}  (max/mean % L)",
        "part",
        "true-ref",
        "est-ref",
        "est-true",
        "clean-true",
        "plant_s-true",
        "best_s-true",
        "mu0-true",
        "offline-true",
        "offline-ref"
    );
    for lab in &labels {
        let sel: Vec<usize> = (0..n)
            .filter(|&k| rows[k].scored && (lab.is_none() || rows[k].label == *lab))
            .collect();
        if sel.is_empty() {
            continue;
        }
        let stat = |f: &dyn Fn(usize) -> f64| {
            let v: Vec<f64> = sel
                .iter()
                .map(|&k| f(k))
                .filter(|x| x.is_finite())
                .collect();
            let max = v.iter().cloned().fold(0.0, f64::max);
            let mean = v.iter().sum::<f64>() / v.len() as f64;
            format!("{:6.2}/{:5.2}", pct(max), pct(mean))
        };
        println!(
            "{:>6} {:>15} {:>15} {:>15} {:>15} {:>15} {:>15} {:>15} {:>15} {:>15}",
            lab.clone().unwrap_or_else(|| "all".into()),
            stat(&|k| dist(rows[k].tip, rows[k].reference)),
            stat(&|k| dist(rows[k].est, rows[k].reference)),
            stat(&|k| dist(rows[k].est, rows[k].tip)),
            stat(&|k| dist(clean[k], rows[k].tip)),
            stat(&|k| dist(plant_s[k], rows[k].tip)),
            stat(&|k| dist(best_s[k], rows[k].tip)),
            stat(&|k| dist(mu0[k], rows[k].tip)),
            stat(&|k| dist(meas[k], rows[k].tip)),
            stat(&|k| dist(meas[k], rows[k].reference)),
        );
        for (what, pick) in [
            (
                "offline-true",
                &(|k: usize| dist(meas[k], rows[k].tip)) as &dyn Fn(usize) -> f64,
            ),
            ("offline-ref", &|k: usize| dist(meas[k], rows[k].reference)),
        ] {
            let &kw = sel
                .iter()
                .max_by(|&&a, &&b| pick(a).total_cmp(&pick(b)))
                .unwrap();
            let r = &rows[kw];
            let kb = (kw / 4) * 4;
            let dl = [0, 1, 2].map(|i| {
                ((rows[kw].lengths[i] - rows[kw.saturating_sub(50)].lengths[i]) * 1e6).round()
            });
            println!(
                "        worst {what} at t {:.2}: {:.2} mm; true-ref {:.2} clean-true {:.2} s {:?} best s(t {:.2}) {:?} plant dL/1s {:?} um, forces {:?}",
                r.t,
                pick(kw) * 1e3,
                dist(r.tip, r.reference) * 1e3,
                dist(clean[kw], r.tip) * 1e3,
                state_est[kw].map(|s| (s * 100.0).round() / 100.0),
                rows[kb].t,
                best_state[kb],
                dl,
                r.forces.map(|s| (s * 1000.0).round() / 1000.0),
            );
        }
        // The worst cycle of the estimate against the reference.
        let &kmax = sel
            .iter()
            .max_by(|&&a, &&b| {
                dist(rows[a].est, rows[a].reference)
                    .total_cmp(&dist(rows[b].est, rows[b].reference))
            })
            .unwrap();
        let r = &rows[kmax];
        println!(
            "        worst est-ref at t {:.1} s: est-ref {:.2} true-ref {:.2} est-true {:.2} clean-true {:.2} plant_s-true {:.2} mu0-true {:.2} (mm); s_est {:?} forces {:?}",
            r.t,
            dist(r.est, r.reference) * 1e3,
            dist(r.tip, r.reference) * 1e3,
            dist(r.est, r.tip) * 1e3,
            dist(clean[kmax], r.tip) * 1e3,
            dist(plant_s[kmax], r.tip) * 1e3,
            dist(mu0[kmax], r.tip) * 1e3,
            state_est[kmax].map(|s| (s * 100.0).round() / 100.0),
            r.forces.map(|s| (s * 1000.0).round() / 1000.0),
        );
    }
    let scored: Vec<usize> = (0..n).filter(|&k| rows[k].scored).collect();
    let inside = scored
        .iter()
        .filter(|&&k| dist(meas[k], rows[k].tip) <= 2.0 * sigma[k])
        .count();
    let mean_sigma = scored.iter().map(|&k| sigma[k]).sum::<f64>() / scored.len() as f64;
    println!(
        "2σ coverage of the noise-free tip {:.4}, mean σ {:.3} mm; report: {:?}",
        inside as f64 / scored.len() as f64,
        mean_sigma * 1e3,
        report
    );
    if let Ok(path) = std::env::var("BREAKDOWN_CSV") {
        let mut out = String::from(
            "t,label,scored,ref_x,ref_y,tip_x,tip_y,tip_z,est_x,est_y,est_z,sigma,f1,f2,f3,m1,m2,m3,s1,s2,s3,clean_x,clean_y,clean_z\n",
        );
        for (k, r) in rows.iter().enumerate() {
            out += &format!(
                "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}\n",
                r.t,
                r.label.clone().unwrap_or_default(),
                r.scored,
                r.reference[0],
                r.reference[1],
                r.tip[0],
                r.tip[1],
                r.tip[2],
                meas[k][0],
                meas[k][1],
                meas[k][2],
                sigma[k],
                r.forces[0],
                r.forces[1],
                r.forces[2],
                r.measured[0],
                r.measured[1],
                r.measured[2],
                state_est[k][0],
                state_est[k][1],
                state_est[k][2],
                clean[k][0],
                clean[k][1],
                clean[k][2],
            );
        }
        std::fs::write(path, out).unwrap();
    }
}
