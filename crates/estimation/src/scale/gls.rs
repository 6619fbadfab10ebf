//! Weighing one grasp against a [`ScaleCalibration`]: the weighted fit of the mass whose
//! calibrated response is nearest, its sandwich uncertainty and misfit, the joint fit of the
//! tip and the tensions with shrunk correlations, and which tracker estimator to trust.

use super::*;

/// Settings of [`ScaleCalibration::weigh`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScaleWeighConfig {
    /// Largest misfit (Mahalanobis distance per degree of freedom) of an explained response.
    pub max_misfit: f64,
    /// Largest uncertainty of a usable estimate, kg.
    pub max_uncertainty_kg: f64,
    /// Variance floor added to each row's repeatability: the sensor noise of one response
    /// (tension N, tip m), so that a calibration with identical repeats is not infinitely sure.
    pub noise_floor: [f64; 2],
}

impl Default for ScaleWeighConfig {
    fn default() -> Self {
        ScaleWeighConfig {
            // The misfit's spread comes from a covariance estimated from few repeats: with 7
            // degrees of freedom (7 masses × 2 passes) and 3 rows, Hotelling's T² puts the
            // 99.9 % quantile of an explained response at a misfit of 8.3.
            max_misfit: 10.0,
            max_uncertainty_kg: 0.010,
            noise_floor: [0.5e-3, 0.02e-3],
        }
    }
}

#[derive(Debug, Clone, Copy)]
pub(super) struct ScaleFit {
    w: f64,
    uncertainty_kg: f64,
    misfit: f64,
    iterations: u32,
}

impl ScaleCalibration {
    /// Weighs one grasp's `response` with the rows of `evidence`.
    ///
    /// Tensions: the three tension changes. Tracker: the estimator that
    /// [`ScaleCalibration::tracker_selection`] picks on the calibration's own grasps (the tip's
    /// motion alone, or the tip's motion and the tensions together); the joint one only when
    /// it is also the more certain and agrees with the tip alone (their difference within
    /// twice its standard deviation, √(σ_tip² − σ_joint²)), else the tip's. The 1σ is
    /// widened by the held-out scatter of the estimator reported when that exceeds its own.
    pub fn weigh(
        &self,
        response: &Response,
        evidence: Evidence,
        config: &ScaleWeighConfig,
    ) -> Result<WeighEstimate, WeighError> {
        if evidence == Evidence::Tensions {
            let fit = self.fit_evidence(response, evidence, None, config)?;
            return self.checked(fit, 1.0, evidence, config);
        }
        let selection = self.tracker_selection(config);
        let (tip_widen, joint_widen) = selection.map_or((1.0, 1.0), |s| {
            (s.tip_z_rms.max(1.0), s.joint_z_rms.max(1.0))
        });
        let tip = self.fit_evidence(response, evidence, Some(TrackerFit::TipAlone), config)?;
        if selection.map(|s| s.picked) == Some(TrackerFit::Joint) {
            if let Ok(joint) =
                self.fit_evidence(response, evidence, Some(TrackerFit::Joint), config)
            {
                // A tension reading that something other than the load moved since the
                // calibration (a state its grasps did not see) is not caught by the
                // held-out errors: the joint is kept only when it agrees with the tip alone
                // within twice the standard deviation of their difference.
                let gap_sd = (tip.uncertainty_kg.powi(2) - joint.uncertainty_kg.powi(2))
                    .max(0.0)
                    .sqrt();
                if joint.uncertainty_kg < tip.uncertainty_kg
                    && (joint.w - tip.w).abs() <= 2.0 * gap_sd
                {
                    let joint = ScaleFit {
                        iterations: tip.iterations + joint.iterations,
                        ..joint
                    };
                    return self.checked(joint, joint_widen, evidence, config);
                }
            }
        }
        self.checked(tip, tip_widen, evidence, config)
    }

    /// Weighs with the tracker's estimator `fit`, as it is (no selection, no widening).
    pub fn weigh_tracker_with(
        &self,
        response: &Response,
        fit: TrackerFit,
        config: &ScaleWeighConfig,
    ) -> Result<WeighEstimate, WeighError> {
        let f = self.fit_evidence(response, Evidence::Tracker, Some(fit), config)?;
        self.checked(f, 1.0, Evidence::Tracker, config)
    }

    /// Leave one grasp out: each calibration grasp is weighed by the tip alone and by the joint
    /// fit against the calibration made from all the other grasps; the estimator with the
    /// smaller rms error over the grasps both could weigh is picked. This is the tracker's
    /// estimator chosen on the calibration's own data (no constant set for a robot), and the
    /// held-out errors over the picked estimator's 1σ say whether its uncertainty is honest.
    /// `None` without a tracker or when no grasp could be weighed by both.
    pub fn tracker_selection(&self, config: &ScaleWeighConfig) -> Option<TrackerSelection> {
        if !self.has_tip {
            return None;
        }
        let (mut tip, mut joint, mut masses) = (Vec::new(), Vec::new(), Vec::new());
        for i in 0..self.points.len() {
            let rest: Vec<ScalePoint> = self
                .points
                .iter()
                .enumerate()
                .filter(|&(k, _)| k != i)
                .map(|(_, p)| *p)
                .collect();
            let Ok(cal) = Self::fit_with(&rest, 1) else {
                continue;
            };
            if cal.dof == 0 || !cal.has_tip {
                continue;
            }
            let p = &self.points[i];
            let a = cal.fit_evidence(
                &p.response,
                Evidence::Tracker,
                Some(TrackerFit::TipAlone),
                config,
            );
            let b = cal.fit_evidence(
                &p.response,
                Evidence::Tracker,
                Some(TrackerFit::Joint),
                config,
            );
            if let (Ok(a), Ok(b)) = (a, b) {
                tip.push((a.w - p.mass_kg, a.uncertainty_kg));
                joint.push((b.w - p.mass_kg, b.uncertainty_kg));
                masses.push(p.mass_kg);
            }
        }
        if tip.is_empty() {
            return None;
        }
        let n = tip.len() as f64;
        let rms = |v: &[(f64, f64)]| (v.iter().map(|e| e.0 * e.0).sum::<f64>() / n).sqrt();
        let z_rms =
            |v: &[(f64, f64)]| (v.iter().map(|e| (e.0 / e.1).powi(2)).sum::<f64>() / n).sqrt();
        let (tip_rms_kg, joint_rms_kg) = (rms(&tip), rms(&joint));
        // The gain of the joint fit per mass: the tip alone's squared held-out errors minus
        // the joint's, averaged over that mass's repeats (which share their scatter: a pair's
        // two held-out errors mirror each other), then Student's t over the masses.
        let mut gains: Vec<f64> = Vec::new();
        let mut seen: Vec<f64> = masses.clone();
        seen.sort_by(f64::total_cmp);
        seen.dedup();
        for &m in &seen {
            let d: Vec<f64> = (0..tip.len())
                .filter(|&k| masses[k] == m)
                .map(|k| tip[k].0 * tip[k].0 - joint[k].0 * joint[k].0)
                .collect();
            gains.push(d.iter().sum::<f64>() / d.len() as f64);
        }
        let k = gains.len() as f64;
        let mean = gains.iter().sum::<f64>() / k;
        let var = gains.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (k - 1.0).max(1.0);
        let paired_t = if var > 0.0 {
            mean / (var / k).sqrt()
        } else {
            0.0
        };
        let picked = if joint_rms_kg < tip_rms_kg {
            TrackerFit::Joint
        } else {
            TrackerFit::TipAlone
        };
        Some(TrackerSelection {
            picked,
            tip_rms_kg,
            joint_rms_kg,
            tip_z_rms: z_rms(&tip),
            joint_z_rms: z_rms(&joint),
            grasps: tip.len(),
            paired_t,
        })
    }

    /// The fit of `response` with `evidence` (for the tracker, with the estimator `fit`).
    fn fit_evidence(
        &self,
        response: &Response,
        evidence: Evidence,
        fit: Option<TrackerFit>,
        config: &ScaleWeighConfig,
    ) -> Result<ScaleFit, WeighError> {
        if evidence == Evidence::Tracker && !(self.has_tip && response.has_tip()) {
            return Err(WeighError::NoTrackedTip {
                which: if self.has_tip { "after" } else { "calibration" },
            });
        }
        let joint = evidence == Evidence::Tracker && fit == Some(TrackerFit::Joint);
        let rows: Vec<usize> = if joint {
            (0..ROWS).collect()
        } else {
            evidence.rows().collect()
        };
        if rows.iter().any(|&j| !response.rows[j].is_finite()) {
            return Err(WeighError::NonFinite { what: "response" });
        }
        self.fit_rows(response, &rows, joint, config)
    }

    /// The estimate of `fit`, its 1σ multiplied by `widen`, checked against the limits.
    fn checked(
        &self,
        fit: ScaleFit,
        widen: f64,
        evidence: Evidence,
        config: &ScaleWeighConfig,
    ) -> Result<WeighEstimate, WeighError> {
        let uncertainty_kg = fit.uncertainty_kg * widen;
        crate::weigh::check_estimate(
            fit.w,
            uncertainty_kg,
            fit.misfit,
            config.max_uncertainty_kg,
            config.max_misfit,
            self.max_mass_kg(),
        )?;
        Ok(WeighEstimate {
            estimated_load_kg: fit.w,
            uncertainty_kg,
            observation: evidence.observation(),
            misfit: fit.misfit,
            iterations: fit.iterations,
        })
    }

    /// The mass whose calibrated response is nearest `response` in the rows `idx`: weighted
    /// by 1/C'_jj (`correlated` false), or by the inverse of C' with its correlations shrunk
    /// by [`ScaleCalibration::shrinkage`] (`correlated` true).
    fn fit_rows(
        &self,
        response: &Response,
        idx: &[usize],
        correlated: bool,
        config: &ScaleWeighConfig,
    ) -> Result<ScaleFit, WeighError> {
        let floor_of = |j: usize| {
            if j < 3 {
                config.noise_floor[0]
            } else {
                config.noise_floor[1]
            }
        };
        let inflate = 1.0 + 1.0 / self.min_repeats.max(1) as f64;
        let m = idx.len();
        // C' over the rows used: one new grasp's scatter plus that of the calibration mean.
        let mut c = vec![vec![0.0; m]; m];
        for a in 0..m {
            for b in 0..m {
                c[a][b] = self.covariance[idx[a]][idx[b]] * inflate;
            }
            c[a][a] += floor_of(idx[a]).powi(2);
        }
        // The weights: C' with its correlations shrunk towards zero by the intensity the
        // calibration's own scatter supports (few repeats estimate a correlation poorly).
        let lambda = if correlated { self.shrinkage(idx) } else { 1.0 };
        let mut shrunk = c.clone();
        for (a, row) in shrunk.iter_mut().enumerate() {
            for (b, v) in row.iter_mut().enumerate() {
                if a != b {
                    *v *= 1.0 - lambda;
                }
            }
        }
        let Some(l) = crate::lm::cholesky(&shrunk) else {
            return Err(WeighError::NotObservable {
                uncertainty_kg: f64::INFINITY,
                limit_kg: config.max_uncertainty_kg,
            });
        };
        let mut weights = vec![vec![0.0; m]; m];
        for b in 0..m {
            let unit: Vec<f64> = (0..m).map(|a| if a == b { 1.0 } else { 0.0 }).collect();
            for (a, v) in crate::lm::cholesky_solve(&l, &unit).into_iter().enumerate() {
                weights[a][b] = v;
            }
        }
        let quad = |x: &[f64], y: &[f64]| -> f64 {
            (0..m)
                .map(|a| (0..m).map(|b| x[a] * weights[a][b] * y[b]).sum::<f64>())
                .sum()
        };
        let residual = |w: f64| -> Vec<f64> {
            let y = self.response_at(w);
            idx.iter().map(|&j| response.rows[j] - y[j]).collect()
        };
        let cost = |w: f64| {
            let r = residual(w);
            quad(&r, &r)
        };
        // Grid over −20 %…+150 % of the calibrated range, then golden-section refinement.
        let max = self.max_mass_kg();
        if max.is_nan() || max <= 0.0 {
            return Err(WeighError::NotObservable {
                uncertainty_kg: f64::INFINITY,
                limit_kg: config.max_uncertainty_kg,
            });
        }
        let (lo, hi) = (-0.2 * max, 1.5 * max);
        let steps = 2000;
        let mut best = (f64::INFINITY, 0.0);
        let mut iterations = 0u32;
        for i in 0..=steps {
            let w = lo + (hi - lo) * i as f64 / steps as f64;
            let v = cost(w);
            iterations += 1;
            if v < best.0 {
                best = (v, w);
            }
        }
        let step = (hi - lo) / steps as f64;
        let (mut a, mut b) = (best.1 - step, best.1 + step);
        let g = (5f64.sqrt() - 1.0) / 2.0;
        for _ in 0..60 {
            let x1 = b - g * (b - a);
            let x2 = a + g * (b - a);
            if cost(x1) < cost(x2) {
                b = x2;
            } else {
                a = x1;
            }
            iterations += 1;
        }
        let w = 0.5 * (a + b);
        let slope = self.slope(w);
        let j: Vec<f64> = idx.iter().map(|&r| slope[r]).collect();
        let jwj = quad(&j, &j);
        if !(jwj.is_finite() && jwj > 0.0) {
            return Err(WeighError::NotObservable {
                uncertainty_kg: f64::INFINITY,
                limit_kg: config.max_uncertainty_kg,
            });
        }
        // Sandwich: w is Σ g_a r_a near the optimum with g = W J / (JᵀWJ), its variance gᵀC'g
        // with the unshrunk C'.
        let gain: Vec<f64> = (0..m)
            .map(|a| (0..m).map(|b| weights[a][b] * j[b]).sum::<f64>() / jwj)
            .collect();
        let mut var = 0.0;
        for a in 0..m {
            for b in 0..m {
                var += gain[a] * gain[b] * c[a][b];
            }
        }
        // The covariance is estimated from few repeats: widen by Student's t over the normal
        // quantile so that ±2σ keeps its 95 % meaning.
        let uncertainty_kg = var.max(0.0).sqrt() * t_over_normal(self.dof);
        // Misfit: Mahalanobis distance of the residual over C' per degree of freedom, for the
        // tensions and for the tip apart (the worse of the two), so that one kind of evidence
        // that no load explains is not diluted by the other's rows.
        let resid = residual(w);
        let mut misfit: f64 = 0.0;
        for block in [0..3usize, 3..ROWS] {
            let pick: Vec<usize> = (0..m).filter(|&a| block.contains(&idx[a])).collect();
            if pick.is_empty() {
                continue;
            }
            let sub: Vec<Vec<f64>> = pick
                .iter()
                .map(|&a| pick.iter().map(|&b| c[a][b]).collect())
                .collect();
            let Some(l) = crate::lm::cholesky(&sub) else {
                misfit = f64::INFINITY;
                continue;
            };
            let n = pick.len();
            let mut z = vec![0.0; n];
            for i in 0..n {
                let mut s = resid[pick[i]];
                for k in 0..i {
                    s -= l[i][k] * z[k];
                }
                z[i] = s / l[i][i];
            }
            misfit =
                misfit.max((z.iter().map(|v| v * v).sum::<f64>() / (n - 1).max(1) as f64).sqrt());
        }
        Ok(ScaleFit {
            w,
            uncertainty_kg,
            misfit,
            iterations,
        })
    }
}
