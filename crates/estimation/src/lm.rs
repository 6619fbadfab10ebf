//! A small Levenberg–Marquardt least-squares solver with finite-difference Jacobians, for a
//! handful of parameters (dense normal equations, Cholesky).

/// Settings of [`levenberg_marquardt`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LmOptions {
    /// Iteration limit.
    pub max_iterations: usize,
    /// Stop when every parameter step is below this fraction of its finite-difference step.
    pub step_tolerance: f64,
    /// Initial damping λ (relative to the diagonal of JᵀJ).
    pub initial_damping: f64,
}

impl Default for LmOptions {
    fn default() -> Self {
        LmOptions {
            max_iterations: 60,
            step_tolerance: 1e-3,
            initial_damping: 1e-3,
        }
    }
}

/// The result of a fit.
#[derive(Debug, Clone, PartialEq)]
pub struct LmFit {
    /// Fitted parameters.
    pub params: Vec<f64>,
    /// Residuals at the fit.
    pub residuals: Vec<f64>,
    /// Sum of squared residuals.
    pub cost: f64,
    /// (JᵀJ)⁻¹ at the fit (multiply by the residual variance for the covariance).
    pub jtj_inverse: Vec<Vec<f64>>,
    /// Iterations spent.
    pub iterations: usize,
}

/// Why a fit failed.
#[derive(Debug, Clone, PartialEq)]
pub enum LmError<E> {
    /// The residual function failed.
    Residual(E),
    /// JᵀJ is singular: some parameter (index) does not change the residuals.
    Singular {
        /// Index of the first parameter without influence (or with a dependent column).
        parameter: usize,
    },
}

/// Minimises |r(p)|² from `start`, with central-difference Jacobians of step `fd_steps[j]`
/// for parameter j (also the parameter's scale for the convergence test).
pub fn levenberg_marquardt<E>(
    start: &[f64],
    fd_steps: &[f64],
    options: LmOptions,
    mut residual: impl FnMut(&[f64]) -> Result<Vec<f64>, E>,
) -> Result<LmFit, LmError<E>> {
    let n = start.len();
    let mut p = start.to_vec();
    let mut r = residual(&p).map_err(LmError::Residual)?;
    let mut cost = sum_sq(&r);
    let mut lambda = options.initial_damping;
    let mut iterations = 0;
    let mut jac = jacobian(&p, fd_steps, &mut residual)?;
    loop {
        let (jtj, jtr) = normal_equations(&jac, &r, n);
        if iterations >= options.max_iterations {
            break;
        }
        iterations += 1;
        // Try increasing damping until the cost falls.
        let mut improved = false;
        let mut small_step = false;
        for _ in 0..12 {
            let mut a = jtj.clone();
            for j in 0..n {
                a[j][j] += lambda * jtj[j][j].max(1e-300);
            }
            let Some(l) = cholesky(&a) else {
                lambda *= 10.0;
                continue;
            };
            let neg: Vec<f64> = jtr.iter().map(|v| -v).collect();
            let step = cholesky_solve(&l, &neg);
            let trial: Vec<f64> = p.iter().zip(&step).map(|(a, b)| a + b).collect();
            small_step = step
                .iter()
                .zip(fd_steps)
                .all(|(s, h)| s.abs() <= options.step_tolerance * h.abs());
            // A trial outside the model's range (a solver failure) counts as no improvement.
            if let Ok(rt) = residual(&trial) {
                let ct = sum_sq(&rt);
                if ct.is_finite() && ct <= cost {
                    p = trial;
                    r = rt;
                    cost = ct;
                    lambda = (lambda * 0.3).max(1e-12);
                    improved = true;
                    break;
                }
            }
            lambda *= 10.0;
        }
        if !improved || small_step {
            break;
        }
        jac = jacobian(&p, fd_steps, &mut residual)?;
    }
    jac = jacobian(&p, fd_steps, &mut residual)?;
    let (jtj, _) = normal_equations(&jac, &r, n);
    let jtj_inverse = invert_spd(&jtj).ok_or_else(|| LmError::Singular {
        parameter: weakest_column(&jtj),
    })?;
    Ok(LmFit {
        params: p,
        residuals: r,
        cost,
        jtj_inverse,
        iterations,
    })
}

fn sum_sq(r: &[f64]) -> f64 {
    r.iter().map(|v| v * v).sum()
}

/// Columns of the Jacobian, one per parameter.
fn jacobian<E>(
    p: &[f64],
    steps: &[f64],
    residual: &mut impl FnMut(&[f64]) -> Result<Vec<f64>, E>,
) -> Result<Vec<Vec<f64>>, LmError<E>> {
    let mut cols = Vec::with_capacity(p.len());
    for j in 0..p.len() {
        let h = steps[j];
        let mut plus = p.to_vec();
        plus[j] += h;
        let mut minus = p.to_vec();
        minus[j] -= h;
        let rp = residual(&plus).map_err(LmError::Residual)?;
        let rm = residual(&minus).map_err(LmError::Residual)?;
        cols.push(
            rp.iter()
                .zip(&rm)
                .map(|(a, b)| (a - b) / (2.0 * h))
                .collect(),
        );
    }
    Ok(cols)
}

fn normal_equations(cols: &[Vec<f64>], r: &[f64], n: usize) -> (Vec<Vec<f64>>, Vec<f64>) {
    let mut jtj = vec![vec![0.0; n]; n];
    let mut jtr = vec![0.0; n];
    for a in 0..n {
        for b in 0..n {
            jtj[a][b] = cols[a].iter().zip(&cols[b]).map(|(x, y)| x * y).sum();
        }
        jtr[a] = cols[a].iter().zip(r).map(|(x, y)| x * y).sum();
    }
    (jtj, jtr)
}

/// Lower-triangular Cholesky factor, or None when `a` is not positive definite.
pub(crate) fn cholesky(a: &[Vec<f64>]) -> Option<Vec<Vec<f64>>> {
    let n = a.len();
    let mut l = vec![vec![0.0; n]; n];
    for i in 0..n {
        for j in 0..=i {
            let mut s = a[i][j];
            for k in 0..j {
                s -= l[i][k] * l[j][k];
            }
            if i == j {
                // Relative pivot test: a column that adds nothing new is singular.
                if s.is_nan() || s <= 1e-13 * a[i][i].abs() || !s.is_finite() {
                    return None;
                }
                l[i][i] = s.sqrt();
            } else {
                l[i][j] = s / l[j][j];
            }
        }
    }
    Some(l)
}

pub(crate) fn cholesky_solve(l: &[Vec<f64>], b: &[f64]) -> Vec<f64> {
    let n = l.len();
    let mut y = vec![0.0; n];
    for i in 0..n {
        let mut s = b[i];
        for k in 0..i {
            s -= l[i][k] * y[k];
        }
        y[i] = s / l[i][i];
    }
    let mut x = vec![0.0; n];
    for i in (0..n).rev() {
        let mut s = y[i];
        for k in i + 1..n {
            s -= l[k][i] * x[k];
        }
        x[i] = s / l[i][i];
    }
    x
}

pub(crate) fn invert_spd(a: &[Vec<f64>]) -> Option<Vec<Vec<f64>>> {
    let l = cholesky(a)?;
    let n = a.len();
    let mut inv = vec![vec![0.0; n]; n];
    for j in 0..n {
        let mut e = vec![0.0; n];
        e[j] = 1.0;
        let col = cholesky_solve(&l, &e);
        for i in 0..n {
            inv[i][j] = col[i];
        }
    }
    Some(inv)
}

/// The first column whose Cholesky pivot collapses (the unidentifiable parameter).
fn weakest_column(a: &[Vec<f64>]) -> usize {
    for k in 1..=a.len() {
        let sub: Vec<Vec<f64>> = a[..k].iter().map(|row| row[..k].to_vec()).collect();
        if cholesky(&sub).is_none() {
            return k - 1;
        }
    }
    0
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fits_an_exponential_decay() {
        // y = 2 exp(−0.7 t) sampled exactly: LM must find (2, 0.7) from (1, 0.1).
        let t: Vec<f64> = (0..20).map(|i| i as f64 * 0.25).collect();
        let fit = levenberg_marquardt(&[1.0, 0.1], &[1e-6, 1e-6], LmOptions::default(), |p| {
            Ok::<_, ()>(
                t.iter()
                    .map(|&t| p[0] * (-p[1] * t).exp() - 2.0 * (-0.7 * t).exp())
                    .collect(),
            )
        })
        .unwrap();
        assert!((fit.params[0] - 2.0).abs() < 1e-7, "{:?}", fit.params);
        assert!((fit.params[1] - 0.7).abs() < 1e-7, "{:?}", fit.params);
        assert!(fit.cost < 1e-20);
    }

    #[test]
    fn a_parameter_without_influence_is_reported_singular() {
        let err = levenberg_marquardt(&[1.0, 5.0], &[1e-6, 1e-6], LmOptions::default(), |p| {
            Ok::<_, ()>(vec![p[0] - 3.0, 2.0 * p[0] - 1.0])
        })
        .unwrap_err();
        assert_eq!(err, LmError::Singular { parameter: 1 });
    }
}
