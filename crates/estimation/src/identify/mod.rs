//! Parameter identification: Young's modulus, a tip-mass offset, the capstan friction μ and
//! (when the data allows it) the SMA spring stiffness, fitted by least squares over the rod
//! model.
//!
//! Each sample is a measured (tensions, carried load, tip position) triple. The residual of
//! a sample is the model's tip, [`Robot::forward`] of the measured tensions and load, minus
//! the measured tip, divided by the tip noise. Levenberg–Marquardt with central-difference
//! Jacobians minimises the sum of squares; each sample keeps its own warm-start
//! [`Guess`]. Confidence intervals come from the residual variance and (JᵀJ)⁻¹.
//!
//! The spring stiffness k needs more than tip positions: samples taken at the same heating
//! (`heat_id` column) obey F_s − F_r = k·(ℓ_s − ℓ_r) between any two of them (ℓ the model's
//! tendon path lengths), which adds 3 rows per extra sample of a group. Without groups k is
//! not fitted.
//!
//! Identifiability: E and μ enter the bend as φ·exp(μφ) ∝ F/E, so they separate only when the
//! data spans different bend angles φ; the tip-mass offset shows only when gravity has a
//! component across the bent backbone (several loads, bends in several directions).

mod csv;

pub use csv::{REQUIRED_COLUMNS, parse_samples_csv, samples_to_csv};

use crate::lm::{LmError, LmOptions, levenberg_marquardt};
use smarod_cosserat::{FkInput, Friction, Gravity, Guess, MAX_LOAD_KG, Robot, TendonMotion};

/// One measured sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    /// Line of the sample in its file (1 = header), 0 when not from a file.
    pub line: usize,
    /// Load-cell tensions of tendons 1, 2, 3.
    pub tensions_n: [f64; 3],
    /// Known carried mass (the robot's own tip-mass offset is fitted on top).
    pub load_kg: f64,
    /// Measured tip position, base frame.
    pub tip_m: [f64; 3],
    /// Gravity during the sample.
    pub gravity: Gravity,
    /// Samples with the same id were taken at the same heating of the springs.
    pub heat_id: Option<u64>,
    /// How each tendon reached the sample (friction acts against the motion).
    pub motion: [TendonMotion; 3],
}

/// Settings of [`identify`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IdentifyOptions {
    /// Standard deviation of one tip coordinate (weights the tip rows).
    pub tip_noise_m: f64,
    /// Standard deviation of one tension reading (weights the spring rows).
    pub tension_noise_n: f64,
    /// Two-sided confidence level of the reported intervals (normal approximation).
    pub confidence_z: f64,
    /// Initial friction coefficient of the search.
    pub initial_mu: f64,
    /// Initial spring stiffness of the search, N/m.
    pub initial_stiffness_n_per_m: f64,
    /// Parameters held at a given value instead of fitted.
    pub fixed: Fixed,
}

impl Default for IdentifyOptions {
    fn default() -> Self {
        IdentifyOptions {
            tip_noise_m: 0.2e-3,
            tension_noise_n: 0.005,
            confidence_z: 1.96,
            initial_mu: 0.05,
            initial_stiffness_n_per_m: 100.0,
            fixed: Fixed::default(),
        }
    }
}

/// Values to hold parameters at (`None`: fit it).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Fixed {
    /// Young's modulus, Pa.
    pub youngs_modulus_pa: Option<f64>,
    /// Tip-mass offset, kg.
    pub tip_mass_offset_kg: Option<f64>,
    /// Capstan friction coefficient.
    pub friction_mu: Option<f64>,
    /// Spring stiffness, N/m.
    pub spring_stiffness_n_per_m: Option<f64>,
}

/// Why a parameter was held instead of fitted.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum HeldReason {
    /// The caller fixed it ([`IdentifyOptions::fixed`]).
    Fixed,
    /// The samples do not determine it; it stays at its starting value.
    NotIdentifiable,
    /// The free fit put it past its physical bound (a negative tip-mass offset); it is held at
    /// the bound and the others fitted again with it there.
    AtBound,
}

/// A parameter that was held, not fitted.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Held {
    /// Parameter name, as in [`PARAMETER_NAMES`].
    pub parameter: &'static str,
    /// The value it was held at (in the unit its name says).
    pub value: f64,
    /// Why.
    pub reason: HeldReason,
}

/// A fitted value with its confidence interval.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimate {
    /// The fitted value.
    pub value: f64,
    /// Standard error (from the residual variance and (JᵀJ)⁻¹).
    pub std_error: f64,
    /// Lower end of the confidence interval.
    pub lower: f64,
    /// Upper end of the confidence interval.
    pub upper: f64,
}

/// The result of [`identify`].
#[derive(Debug, Clone, PartialEq)]
pub struct Identification {
    /// The start robot with the fitted E, tip-mass offset and μ.
    pub robot: Robot,
    /// Young's modulus, Pa.
    pub youngs_modulus_pa: Estimate,
    /// Tip-mass offset, kg (may come out slightly negative within noise; the written robot
    /// clamps it to 0).
    pub tip_mass_offset_kg: Estimate,
    /// Capstan friction coefficient.
    pub friction_mu: Estimate,
    /// Spring stiffness, N/m, when the data has heating groups.
    pub spring_stiffness_n_per_m: Option<Estimate>,
    /// Parameters held instead of fitted (fixed by the caller, or not identifiable).
    pub held: Vec<Held>,
    /// RMS of the tip error over all samples and coordinates at the starting parameters, m.
    pub rms_start_m: f64,
    /// RMS of the tip error over all samples and coordinates, m.
    pub rms_residual_m: f64,
    /// Largest tip error of a sample (Euclidean), m.
    pub max_residual_m: f64,
    /// Number of samples.
    pub samples: usize,
    /// Levenberg–Marquardt iterations.
    pub iterations: usize,
}

/// Why identification failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum IdentifyError {
    /// A line of the sample file is malformed.
    #[error("line {line}: {message}")]
    Csv {
        /// 1-based line number.
        line: usize,
        /// What is wrong.
        message: String,
    },
    /// A run log has no usable samples.
    #[error("{0}")]
    Log(String),
    /// Fewer samples than fitted parameters.
    #[error(
        "{samples} samples (last on line {line}) are fewer than needed to fit {parameters} parameters: need at least {parameters}"
    )]
    TooFewSamples {
        /// Samples given.
        samples: usize,
        /// Parameters fitted.
        parameters: usize,
        /// Line of the last sample.
        line: usize,
    },
    /// The model rejected a sample (tension or load out of range, solver failure).
    #[error("line {line}: {source}")]
    Model {
        /// Line of the sample.
        line: usize,
        /// The model's error.
        source: smarod_cosserat::Error,
    },
    /// No parameter is left to fit: every one is fixed or not identifiable.
    #[error(
        "none of the parameters is identifiable from these samples ({parameter} was the last): vary loads, bend directions and bend angles"
    )]
    NotIdentifiable {
        /// Parameter name.
        parameter: &'static str,
    },
}

/// Below this a tendon counts as slack in the spring rows.
const SLACK_N: f64 = 0.05;

/// The fitted parameters, in the order of [`Fixed`]'s fields.
pub const PARAMETER_NAMES: [&str; 4] = [
    "youngs_modulus_pa",
    "tip_mass_offset_g",
    "friction_mu",
    "spring_stiffness_n_per_m",
];

/// Tip position and tendon path lengths of one solved sample.
type TipAndPaths = ([f64; 3], [f64; 3]);

/// Full parameter vector: [E / E_start, tip offset in g, μ, (k / 100 N/m)]; the fit moves
/// the entries listed in `free`, the others stay at `base`.
struct Model<'a> {
    base: Vec<f64>,
    free: Vec<usize>,
    start: Robot,
    samples: &'a [Sample],
    guesses: Vec<Guess>,
    /// (reference index, sample index) pairs at the same heating.
    pairs: Vec<(usize, usize)>,
    options: IdentifyOptions,
}

impl Model<'_> {
    /// The full parameter vector with the free entries set to `free_values`.
    fn full(&self, free_values: &[f64]) -> Vec<f64> {
        let mut p = self.base.clone();
        for (&j, &v) in self.free.iter().zip(free_values) {
            p[j] = v;
        }
        p
    }

    fn robot(&self, p: &[f64]) -> Robot {
        let mut r = self.start;
        r.rod.youngs_modulus_pa = self.start.rod.youngs_modulus_pa * p[0];
        r.friction = if p[2] > 0.0 {
            Friction::Capstan { mu: p[2] }
        } else {
            Friction::None
        };
        r.tip_mass_offset_kg = 0.0;
        r
    }

    /// The model's input for sample `s`: its tensions and motion, its load plus the offset.
    fn input(&self, s: &Sample, p: &[f64]) -> FkInput {
        FkInput {
            load_kg: (s.load_kg + p[1] * 1e-3).clamp(0.0, MAX_LOAD_KG),
            gravity: s.gravity,
            motion: s.motion,
            ..FkInput::new(s.tensions_n)
        }
    }

    /// Tip and tendon lengths of every sample.
    fn solve(&self, p: &[f64]) -> Result<Vec<TipAndPaths>, IdentifyError> {
        let robot = self.robot(p);
        if p[0].is_nan() || p[0] <= 0.0 {
            return Err(IdentifyError::Model {
                line: 0,
                source: smarod_cosserat::Error::InvalidParameter {
                    name: "youngs_modulus_pa",
                    value: p[0],
                },
            });
        }
        let mut out = Vec::with_capacity(self.samples.len());
        for (s, g) in self.samples.iter().zip(&self.guesses) {
            let mut guess = *g;
            let fk = robot
                .forward(&self.input(s, p), &mut guess)
                .map_err(|source| IdentifyError::Model {
                    line: s.line,
                    source,
                })?;
            out.push((fk.tip_position_m, fk.tendon_lengths_m));
        }
        Ok(out)
    }

    fn residuals(&self, p: &[f64]) -> Result<Vec<f64>, IdentifyError> {
        let solved = self.solve(p)?;
        let mut r = Vec::with_capacity(3 * (self.samples.len() + self.pairs.len()));
        for (s, (tip, _)) in self.samples.iter().zip(&solved) {
            for k in 0..3 {
                r.push((tip[k] - s.tip_m[k]) / self.options.tip_noise_m);
            }
        }
        if p.len() > 3 {
            let k = p[3] * 100.0;
            let sigma = self.options.tension_noise_n * core::f64::consts::SQRT_2;
            for &(a, b) in &self.pairs {
                let (sa, sb) = (&self.samples[a], &self.samples[b]);
                let (la, lb) = (solved[a].1, solved[b].1);
                // A slack tendon (below 0.05 N in either sample) does not follow the spring law.
                for i in (0..3).filter(|&i| sa.tensions_n[i].min(sb.tensions_n[i]) >= SLACK_N) {
                    let df = sb.tensions_n[i] - sa.tensions_n[i];
                    r.push((df - k * (lb[i] - la[i])) / sigma);
                }
            }
        }
        Ok(r)
    }
}

/// Fits E, the tip-mass offset, μ (and k when `samples` has heating groups) starting from
/// `start` (its E and tip mass are the starting values; its other parameters stay fixed).
/// Parameters in [`IdentifyOptions::fixed`] are held at their values; a parameter the samples
/// do not determine is held at its starting value and listed in [`Identification::held`]. A
/// free fit whose tip-mass offset comes out negative (no robot's tip weighs less than nothing)
/// is done again with it held at 0 ([`HeldReason::AtBound`]), so that E and μ are the ones
/// that fit with the tip mass the robot is given.
pub fn identify(
    start: &Robot,
    samples: &[Sample],
    options: IdentifyOptions,
) -> Result<Identification, IdentifyError> {
    let free = fit(start, samples, options)?;
    if options.fixed.tip_mass_offset_kg.is_some() || free.tip_mass_offset_kg.value >= 0.0 {
        return Ok(free);
    }
    let bounded = IdentifyOptions {
        fixed: Fixed {
            tip_mass_offset_kg: Some(0.0),
            ..options.fixed
        },
        ..options
    };
    let mut again = fit(start, samples, bounded)?;
    for h in &mut again.held {
        if h.parameter == PARAMETER_NAMES[1] {
            h.reason = HeldReason::AtBound;
        }
    }
    Ok(again)
}

/// [`identify`] without the tip mass's bound.
fn fit(
    start: &Robot,
    samples: &[Sample],
    options: IdentifyOptions,
) -> Result<Identification, IdentifyError> {
    let mut pairs = Vec::new();
    for (b, sb) in samples.iter().enumerate() {
        if let Some(id) = sb.heat_id {
            if let Some(a) = samples[..b].iter().position(|s| s.heat_id == Some(id)) {
                pairs.push((a, b));
            }
        }
    }
    let fixed = options.fixed;
    let e0 = start.rod.youngs_modulus_pa;
    // Starting (or held) values in the fit's units.
    let mut base = vec![
        fixed.youngs_modulus_pa.map_or(1.0, |e| e / e0),
        fixed.tip_mass_offset_kg.unwrap_or(start.tip_mass_offset_kg) * 1e3,
        fixed.friction_mu.unwrap_or(options.initial_mu),
    ];
    let with_k = !pairs.is_empty() || fixed.spring_stiffness_n_per_m.is_some();
    if with_k {
        base.push(
            fixed
                .spring_stiffness_n_per_m
                .unwrap_or(options.initial_stiffness_n_per_m)
                / 100.0,
        );
    }
    let is_fixed = [
        fixed.youngs_modulus_pa.is_some(),
        fixed.tip_mass_offset_kg.is_some(),
        fixed.friction_mu.is_some(),
        fixed.spring_stiffness_n_per_m.is_some() || pairs.is_empty(),
    ];
    let free: Vec<usize> = (0..base.len()).filter(|&j| !is_fixed[j]).collect();
    let mut held: Vec<Held> = (0..base.len())
        .filter(|&j| is_fixed[j] && (j < 3 || fixed.spring_stiffness_n_per_m.is_some()))
        .map(|j| Held {
            parameter: PARAMETER_NAMES[j],
            value: base[j],
            reason: HeldReason::Fixed,
        })
        .collect();
    let mut model = Model {
        base,
        free,
        start: *start,
        samples,
        guesses: vec![Guess::default(); samples.len()],
        pairs,
        options,
    };
    // Warm starts for every sample at the starting parameters.
    {
        let p0 = model.base.clone();
        let robot = model.robot(&p0);
        let inputs: Vec<FkInput> = samples.iter().map(|s| model.input(s, &p0)).collect();
        for ((s, g), input) in samples.iter().zip(model.guesses.iter_mut()).zip(inputs) {
            robot
                .forward(&input, g)
                .map_err(|source| IdentifyError::Model {
                    line: s.line,
                    source,
                })?;
        }
    }
    let n = samples.len();
    let at_start = model.residuals(&model.base)?;
    let rows = at_start.len();
    let rms_start_m = tip_rms(&at_start[..3 * n], options.tip_noise_m);
    let steps = [1e-5, 1e-3, 1e-5, 1e-5];
    // Fit what is free; a parameter the samples do not determine is held at its start and
    // the rest fitted again.
    let fit = loop {
        let parameters = model.free.len();
        if n < parameters || rows <= parameters {
            return Err(IdentifyError::TooFewSamples {
                samples: n,
                parameters,
                line: samples.last().map_or(0, |s| s.line),
            });
        }
        let p0: Vec<f64> = model.free.iter().map(|&j| model.base[j]).collect();
        let h: Vec<f64> = model.free.iter().map(|&j| steps[j]).collect();
        if parameters == 0 {
            break None;
        }
        match levenberg_marquardt(&p0, &h, LmOptions::default(), |p| {
            model.residuals(&model.full(p))
        }) {
            Ok(fit) => break Some(fit),
            Err(LmError::Residual(e)) => return Err(e),
            Err(LmError::Singular { parameter }) => {
                let j = model.free.remove(parameter);
                if model.free.is_empty() {
                    return Err(IdentifyError::NotIdentifiable {
                        parameter: PARAMETER_NAMES[j],
                    });
                }
                held.push(Held {
                    parameter: PARAMETER_NAMES[j],
                    value: model.base[j],
                    reason: HeldReason::NotIdentifiable,
                });
            }
        }
    };
    let (params, residuals, iterations) = match &fit {
        Some(f) => (model.full(&f.params), f.residuals.clone(), f.iterations),
        None => (model.base.clone(), at_start, 0),
    };
    let variance = fit
        .as_ref()
        .map_or(0.0, |f| f.cost / (rows - model.free.len()) as f64);
    let z = options.confidence_z;
    let est = |j: usize, scale: f64| {
        let value = params[j] * scale;
        let std_error = match (&fit, model.free.iter().position(|&f| f == j)) {
            (Some(f), Some(k)) => (variance * f.jtj_inverse[k][k]).sqrt() * scale.abs(),
            _ => 0.0,
        };
        Estimate {
            value,
            std_error,
            lower: value - z * std_error,
            upper: value + z * std_error,
        }
    };
    // Held values in the units their names say.
    for h in &mut held {
        h.value = match h.parameter {
            "youngs_modulus_pa" => h.value * e0,
            "spring_stiffness_n_per_m" => h.value * 100.0,
            _ => h.value,
        };
    }
    let youngs = est(0, e0);
    let offset = est(1, 1e-3);
    let mu = est(2, 1.0);
    let stiffness = with_k.then(|| est(3, 100.0));
    let tip_rows = &residuals[..3 * n];
    let rms_residual_m = tip_rms(tip_rows, options.tip_noise_m);
    let max_residual_m = tip_rows
        .chunks(3)
        .map(|c| (c[0] * c[0] + c[1] * c[1] + c[2] * c[2]).sqrt() * options.tip_noise_m)
        .fold(0.0, f64::max);
    let mut robot = model.robot(&params);
    robot.tip_mass_offset_kg = offset.value.max(0.0);
    model.guesses.clear();
    Ok(Identification {
        robot,
        youngs_modulus_pa: youngs,
        tip_mass_offset_kg: offset,
        friction_mu: mu,
        spring_stiffness_n_per_m: stiffness,
        held,
        rms_start_m,
        rms_residual_m,
        max_residual_m,
        samples: n,
        iterations,
    })
}

/// RMS over the coordinates of weighted tip rows, back in metres.
fn tip_rms(tip_rows: &[f64], tip_noise_m: f64) -> f64 {
    if tip_rows.is_empty() {
        return 0.0;
    }
    (tip_rows.iter().map(|v| v * v).sum::<f64>() / tip_rows.len() as f64).sqrt() * tip_noise_m
}
