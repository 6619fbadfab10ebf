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

use crate::lm::{LmError, LmOptions, levenberg_marquardt};
use crate::solve::forward_robust;
use smarod_cosserat::{FkInput, Friction, Gravity, Guess, MAX_LOAD_KG, Robot};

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
}

impl Default for IdentifyOptions {
    fn default() -> Self {
        IdentifyOptions {
            tip_noise_m: 0.2e-3,
            tension_noise_n: 0.005,
            confidence_z: 1.96,
            initial_mu: 0.05,
            initial_stiffness_n_per_m: 100.0,
        }
    }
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
    /// A parameter does not change the fit: the data cannot identify it.
    #[error(
        "{parameter} is not identifiable from these samples (vary loads, bend directions and bend angles)"
    )]
    NotIdentifiable {
        /// Parameter name.
        parameter: &'static str,
    },
}

/// Below this a tendon counts as slack in the spring rows.
const SLACK_N: f64 = 0.05;

const NAMES: [&str; 4] = [
    "youngs_modulus_pa",
    "tip_mass_offset_g",
    "friction_mu",
    "spring_stiffness_n_per_m",
];

/// Tip position and tendon path lengths of one solved sample.
type TipAndPaths = ([f64; 3], [f64; 3]);

/// Parameter vector: [E / E_start, tip offset in g, μ, (k / 100 N/m)].
struct Model<'a> {
    start: Robot,
    samples: &'a [Sample],
    guesses: Vec<Guess>,
    /// (reference index, sample index) pairs at the same heating.
    pairs: Vec<(usize, usize)>,
    options: IdentifyOptions,
}

impl Model<'_> {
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

    fn load(&self, s: &Sample, p: &[f64]) -> f64 {
        (s.load_kg + p[1] * 1e-3).clamp(0.0, MAX_LOAD_KG)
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
            let input = FkInput {
                load_kg: self.load(s, p),
                gravity: s.gravity,
                ..FkInput::new(s.tensions_n)
            };
            let fk = forward_robust(&robot, &input, &mut guess).map_err(|source| {
                IdentifyError::Model {
                    line: s.line,
                    source,
                }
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
/// `start` (its E is the starting modulus; its other parameters stay fixed).
pub fn identify(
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
    let fit_k = !pairs.is_empty();
    let parameters = if fit_k { 4 } else { 3 };
    if samples.len() < parameters || 3 * samples.len() <= parameters {
        return Err(IdentifyError::TooFewSamples {
            samples: samples.len(),
            parameters,
            line: samples.last().map_or(0, |s| s.line),
        });
    }
    let mut model = Model {
        start: *start,
        samples,
        guesses: vec![Guess::default(); samples.len()],
        pairs,
        options,
    };
    let mut p0 = vec![1.0, start.tip_mass_offset_kg * 1e3, options.initial_mu];
    if fit_k {
        p0.push(options.initial_stiffness_n_per_m / 100.0);
    }
    // Warm starts for every sample at the starting parameters.
    {
        let robot = model.robot(&p0);
        let loads: Vec<f64> = samples.iter().map(|s| model.load(s, &p0)).collect();
        for ((s, g), load_kg) in samples.iter().zip(model.guesses.iter_mut()).zip(loads) {
            let input = FkInput {
                load_kg,
                gravity: s.gravity,
                ..FkInput::new(s.tensions_n)
            };
            forward_robust(&robot, &input, g).map_err(|source| IdentifyError::Model {
                line: s.line,
                source,
            })?;
        }
    }
    let steps = [1e-5, 1e-3, 1e-5, 1e-5];
    let fit = levenberg_marquardt(&p0, &steps[..parameters], LmOptions::default(), |p| {
        model.residuals(p)
    })
    .map_err(|e| match e {
        LmError::Residual(e) => e,
        LmError::Singular { parameter } => IdentifyError::NotIdentifiable {
            parameter: NAMES[parameter],
        },
    })?;
    let rows = fit.residuals.len();
    let variance = fit.cost / (rows - parameters) as f64;
    let z = options.confidence_z;
    let est = |j: usize, scale: f64| {
        let value = fit.params[j] * scale;
        let std_error = (variance * fit.jtj_inverse[j][j]).sqrt() * scale.abs();
        Estimate {
            value,
            std_error,
            lower: value - z * std_error,
            upper: value + z * std_error,
        }
    };
    let e0 = start.rod.youngs_modulus_pa;
    let youngs = est(0, e0);
    let offset = est(1, 1e-3);
    let mu = est(2, 1.0);
    let stiffness = fit_k.then(|| est(3, 100.0));
    let n = samples.len();
    let tip_rows = &fit.residuals[..3 * n];
    let rms_residual_m =
        (tip_rows.iter().map(|v| v * v).sum::<f64>() / (3 * n) as f64).sqrt() * options.tip_noise_m;
    let max_residual_m = tip_rows
        .chunks(3)
        .map(|c| (c[0] * c[0] + c[1] * c[1] + c[2] * c[2]).sqrt() * options.tip_noise_m)
        .fold(0.0, f64::max);
    let mut robot = model.robot(&fit.params);
    robot.tip_mass_offset_kg = offset.value.max(0.0);
    model.guesses.clear();
    Ok(Identification {
        robot,
        youngs_modulus_pa: youngs,
        tip_mass_offset_kg: offset,
        friction_mu: mu,
        spring_stiffness_n_per_m: stiffness,
        rms_residual_m,
        max_residual_m,
        samples: n,
        iterations: fit.iterations,
    })
}

/// The columns every sample file must have.
pub const REQUIRED_COLUMNS: [&str; 7] = [
    "f1_n", "f2_n", "f3_n", "load_g", "tip_x_mm", "tip_y_mm", "tip_z_mm",
];

/// Parses a sample CSV: a header line with [`REQUIRED_COLUMNS`] (in any order; extra columns
/// are ignored), optional `gravity_x,gravity_y,gravity_z` (a per-row gravity direction that
/// overrides `gravity`) and `heat_id` (an integer; rows with the same id were taken at the
/// same heating). Blank lines and lines starting with `#` are skipped. Units: N, g, mm.
pub fn parse_samples_csv(text: &str, gravity: Gravity) -> Result<Vec<Sample>, IdentifyError> {
    let mut lines = text
        .lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l.trim()))
        .filter(|(_, l)| !l.is_empty() && !l.starts_with('#'));
    let Some((header_line, header)) = lines.next() else {
        return Err(IdentifyError::Csv {
            line: 1,
            message: format!(
                "the file is empty: expected a header with {}",
                REQUIRED_COLUMNS.join(",")
            ),
        });
    };
    let names: Vec<&str> = header.split(',').map(str::trim).collect();
    let find = |c: &str| names.iter().position(|n| *n == c);
    let missing: Vec<&str> = REQUIRED_COLUMNS
        .iter()
        .copied()
        .filter(|c| find(c).is_none())
        .collect();
    if !missing.is_empty() {
        return Err(IdentifyError::Csv {
            line: header_line,
            message: format!(
                "header lacks column(s) {}: required are {}",
                missing.join(","),
                REQUIRED_COLUMNS.join(",")
            ),
        });
    }
    let cols: Vec<usize> = REQUIRED_COLUMNS.iter().filter_map(|c| find(c)).collect();
    let gcols: Vec<usize> = ["gravity_x", "gravity_y", "gravity_z"]
        .iter()
        .filter_map(|c| find(c))
        .collect();
    if !gcols.is_empty() && gcols.len() != 3 {
        return Err(IdentifyError::Csv {
            line: header_line,
            message: "gravity columns must come as all of gravity_x,gravity_y,gravity_z or none"
                .into(),
        });
    }
    let heat_col = find("heat_id");
    let mut samples = Vec::new();
    for (line, text) in lines {
        let fields: Vec<&str> = text.split(',').map(str::trim).collect();
        let number = |col: usize| -> Result<f64, IdentifyError> {
            let name = names[col];
            let raw = fields.get(col).ok_or_else(|| IdentifyError::Csv {
                line,
                message: format!(
                    "{} fields, but column {name} is number {} of the header",
                    fields.len(),
                    col + 1
                ),
            })?;
            let v: f64 = raw.parse().map_err(|_| IdentifyError::Csv {
                line,
                message: format!("{name} = '{raw}' is not a number"),
            })?;
            if !v.is_finite() {
                return Err(IdentifyError::Csv {
                    line,
                    message: format!("{name} = {raw}: every value must be a finite number"),
                });
            }
            Ok(v)
        };
        let mut v = [0.0; 7];
        for (slot, &c) in v.iter_mut().zip(&cols) {
            *slot = number(c)?;
        }
        let tensions_n = [v[0], v[1], v[2]];
        for (i, t) in tensions_n.iter().enumerate() {
            if !(0.0..=smarod_cosserat::MAX_TENSION_N).contains(t) {
                return Err(IdentifyError::Csv {
                    line,
                    message: format!(
                        "f{}_n = {t} is out of range: must be within 0..={} N",
                        i + 1,
                        smarod_cosserat::MAX_TENSION_N
                    ),
                });
            }
        }
        let max_g = MAX_LOAD_KG * 1e3;
        if !(0.0..=max_g).contains(&v[3]) {
            return Err(IdentifyError::Csv {
                line,
                message: format!(
                    "load_g = {} is out of range: must be within 0..={max_g} g",
                    v[3]
                ),
            });
        }
        let g = if gcols.is_empty() {
            gravity
        } else {
            let d = [number(gcols[0])?, number(gcols[1])?, number(gcols[2])?];
            Gravity::new(d).map_err(|e| IdentifyError::Csv {
                line,
                message: format!("gravity {},{},{}: {e}", d[0], d[1], d[2]),
            })?
        };
        let heat_id = match heat_col {
            None => None,
            Some(c) => match fields.get(c).copied().unwrap_or("") {
                "" => None,
                raw => Some(raw.parse::<u64>().map_err(|_| IdentifyError::Csv {
                    line,
                    message: format!("heat_id = '{raw}' is not a non-negative integer"),
                })?),
            },
        };
        samples.push(Sample {
            line,
            tensions_n,
            load_kg: v[3] * 1e-3,
            tip_m: [v[4] * 1e-3, v[5] * 1e-3, v[6] * 1e-3],
            gravity: g,
            heat_id,
        });
    }
    Ok(samples)
}

/// Writes samples as CSV in the format [`parse_samples_csv`] reads (with gravity columns,
/// and `heat_id` when any sample has one).
pub fn samples_to_csv(samples: &[Sample]) -> String {
    let heat = samples.iter().any(|s| s.heat_id.is_some());
    let mut out = String::from(
        "f1_n,f2_n,f3_n,load_g,tip_x_mm,tip_y_mm,tip_z_mm,gravity_x,gravity_y,gravity_z",
    );
    if heat {
        out.push_str(",heat_id");
    }
    out.push('\n');
    for s in samples {
        let g = s.gravity.unit();
        out.push_str(&format!(
            "{},{},{},{},{},{},{},{},{},{}",
            s.tensions_n[0],
            s.tensions_n[1],
            s.tensions_n[2],
            s.load_kg * 1e3,
            s.tip_m[0] * 1e3,
            s.tip_m[1] * 1e3,
            s.tip_m[2] * 1e3,
            g[0],
            g[1],
            g[2]
        ));
        if heat {
            out.push(',');
            if let Some(id) = s.heat_id {
                out.push_str(&id.to_string());
            }
        }
        out.push('\n');
    }
    out
}
