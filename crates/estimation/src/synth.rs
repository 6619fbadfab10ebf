//! Reproducible synthetic data from the rod model: the identification experiment design, an
//! ideal linear SMA spring in series with each tendon, and a seeded Gaussian noise source.
//! Tests, benches and `smarod identify --simulate` use it; nothing here touches hardware.

use crate::identify::Sample;
use smarod_cosserat::{Error, FkInput, FkSolution, Gravity, Guess, Robot, TendonMotion, allocate};

/// A seeded normal random source (SplitMix64 + Box–Muller): same seed, same numbers, on
/// every platform.
#[derive(Debug, Clone)]
pub struct Noise {
    state: u64,
    spare: Option<f64>,
}

impl Noise {
    /// A source for `seed`.
    pub fn new(seed: u64) -> Self {
        Noise {
            state: seed ^ 0x5DEE_CE66_D1A4_F87B,
            spare: None,
        }
    }

    fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in (0, 1).
    pub fn uniform(&mut self) -> f64 {
        ((self.next_u64() >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }

    /// Standard normal.
    pub fn normal(&mut self) -> f64 {
        if let Some(v) = self.spare.take() {
            return v;
        }
        let (u1, u2) = (self.uniform(), self.uniform());
        let r = (-2.0 * u1.ln()).sqrt();
        let a = core::f64::consts::TAU * u2;
        self.spare = Some(r * a.sin());
        r * a.cos()
    }
}

/// The identification experiment: bends in `directions` evenly spaced directions, with
/// section moments `moments_nm` (several bend angles, so E and μ separate), each under every
/// (gravity, load) pair of `loads` (so the tip-mass offset shows).
#[derive(Debug, Clone, PartialEq)]
pub struct ExperimentDesign {
    /// Number of bend directions over the full circle.
    pub directions: usize,
    /// Magnitudes of the section moment, N·m.
    pub moments_nm: Vec<f64>,
    /// (gravity direction, carried loads in kg).
    pub loads: Vec<([f64; 3], Vec<f64>)>,
}

impl Default for ExperimentDesign {
    /// 8 directions × 3 bends × (hanging with 0, 20, 50, 100 g; lying on its side, gravity −X,
    /// with 0, 5, 10 g): 168 samples.
    fn default() -> Self {
        ExperimentDesign {
            directions: 8,
            moments_nm: vec![0.004, 0.010, 0.016],
            loads: vec![
                ([0.0, 0.0, 1.0], vec![0.0, 0.020, 0.050, 0.100]),
                ([-1.0, 0.0, 0.0], vec![0.0, 0.005, 0.010]),
            ],
        }
    }
}

/// Samples of `truth` for `design`, with Gaussian noise of `tip_noise_m` per tip coordinate.
pub fn identification_samples(
    truth: &Robot,
    design: &ExperimentDesign,
    tip_noise_m: f64,
    seed: u64,
) -> Result<Vec<Sample>, Error> {
    let mut noise = Noise::new(seed);
    let mut out = Vec::new();
    for (gdir, loads) in &design.loads {
        let gravity = Gravity::new(*gdir)?;
        for &load_kg in loads {
            let mut guess = Guess::default();
            for d in 0..design.directions {
                // Offset by half a step so no bend sits exactly on a tendon.
                let a = core::f64::consts::TAU * (d as f64 + 0.5) / design.directions as f64;
                for &m in &design.moments_nm {
                    let tensions_n = allocate(&truth.tendons, [m * a.cos(), m * a.sin()], 0.1)?;
                    let input = FkInput {
                        load_kg,
                        gravity,
                        ..FkInput::new(tensions_n)
                    };
                    let fk = truth.forward(&input, &mut guess)?;
                    let tip_m = fk.tip_position_m.map(|v| v + tip_noise_m * noise.normal());
                    out.push(Sample {
                        line: out.len() + 2,
                        tensions_n,
                        load_kg,
                        tip_m,
                        gravity,
                        heat_id: None,
                        motion: [TendonMotion::PullIn; 3],
                    });
                }
            }
        }
    }
    Ok(out)
}

/// Three ideal linear springs in series with the tendons of a rod: at constant heating each
/// spring pulls with F_i = k·(ℓ_i − c_i) (ℓ_i the tendon path length inside the robot, c_i
/// set by the heating), or 0 when slack. Solving the spring and the rod together gives the
/// tensions a load produces.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpringRod {
    /// The rod.
    pub robot: Robot,
    /// Spring stiffness k, N/m.
    pub stiffness_n_per_m: f64,
    /// Gravity.
    pub gravity: Gravity,
}

impl SpringRod {
    /// The heating offsets c_i that give `tensions_n` with `load_kg` on the tip.
    pub fn heating_for(&self, tensions_n: [f64; 3], load_kg: f64) -> Result<[f64; 3], Error> {
        let fk = self.fk(tensions_n, load_kg, &mut Guess::default())?;
        let mut c = [0.0; 3];
        for i in 0..3 {
            c[i] = fk.tendon_lengths_m[i] - tensions_n[i] / self.stiffness_n_per_m;
        }
        Ok(c)
    }

    fn fk(
        &self,
        tensions_n: [f64; 3],
        load_kg: f64,
        guess: &mut Guess,
    ) -> Result<FkSolution, Error> {
        let input = FkInput {
            load_kg,
            gravity: self.gravity,
            ..FkInput::new(tensions_n)
        };
        self.robot.forward(&input, guess)
    }

    /// The equilibrium tensions and shape for heating offsets `heating_m` and `load_kg`,
    /// from the start `tensions_n` (a damped fixed point; the spring–rod loop gain k·∂ℓ/∂F is
    /// about 0.5 for the paper's robot and a 100 N/m spring).
    pub fn equilibrium(
        &self,
        heating_m: [f64; 3],
        load_kg: f64,
        mut tensions_n: [f64; 3],
    ) -> Result<([f64; 3], FkSolution), Error> {
        let mut guess = Guess::default();
        let k = self.stiffness_n_per_m;
        for iterations in 0..400u32 {
            let fk = self.fk(tensions_n, load_kg, &mut guess)?;
            let mut change: f64 = 0.0;
            for i in 0..3 {
                let target = (k * (fk.tendon_lengths_m[i] - heating_m[i]))
                    .clamp(0.0, self.robot.max_tension_n);
                let next = tensions_n[i] + 0.6 * (target - tensions_n[i]);
                change = change.max((next - tensions_n[i]).abs());
                tensions_n[i] = next;
            }
            if change < 1e-10 {
                let fk = self.fk(tensions_n, load_kg, &mut guess)?;
                return Ok((tensions_n, fk));
            }
            if iterations == 399 {
                return Err(Error::NotConverged {
                    residual: change,
                    iterations,
                });
            }
        }
        Err(Error::NotConverged {
            residual: f64::NAN,
            iterations: 400,
        })
    }
}

/// Samples at constant heating: for each pose (the unloaded tensions), the heating is held
/// while each load of `loads_kg` is hung on the tip; the springs (`stiffness_n_per_m`) and the
/// rod settle together. Every pose gets its own `heat_id`. Noise: `tip_noise_m` per tip
/// coordinate, `tension_noise_n` per tension.
pub fn heat_group_samples(
    truth: &Robot,
    stiffness_n_per_m: f64,
    poses_n: &[[f64; 3]],
    loads_kg: &[f64],
    (tip_noise_m, tension_noise_n): (f64, f64),
    seed: u64,
) -> Result<Vec<Sample>, Error> {
    let mut noise = Noise::new(seed);
    let plant = SpringRod {
        robot: *truth,
        stiffness_n_per_m,
        gravity: Gravity::HANGING,
    };
    let mut out = Vec::new();
    for (id, pose) in poses_n.iter().enumerate() {
        let heat = plant.heating_for(*pose, 0.0)?;
        let mut start = *pose;
        for &load_kg in loads_kg {
            let (f, fk) = plant.equilibrium(heat, load_kg, start)?;
            start = f;
            out.push(Sample {
                line: out.len() + 2,
                tensions_n: f.map(|v| (v + tension_noise_n * noise.normal()).max(0.0)),
                load_kg,
                tip_m: fk.tip_position_m.map(|v| v + tip_noise_m * noise.normal()),
                gravity: Gravity::HANGING,
                heat_id: Some(id as u64),
                motion: [TendonMotion::PullIn; 3],
            });
        }
    }
    Ok(out)
}
