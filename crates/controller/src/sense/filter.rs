//! One tendon's tension filter, matched to an HX711-type converter.

/// Noise assumed before the first second difference, N rms (replaced after three readings).
const PRIOR_NOISE_N: f64 = 0.02;
/// Spread of the initial tension rate, N/s.
const PRIOR_RATE_N_PER_S: f64 = 1.0;

/// A constant-rate Kalman filter on one load cell's readings.
///
/// State: tension and its rate at the time of the latest conversion. A reading at time `t`
/// is the amplifier's latest conversion, made on average half a conversion period earlier, so
/// the measurement update happens at `t − 1/(2·rate)` and the output is predicted to `t`.
/// The spread of that age (a uniform wait up to one period) adds `(Ṫ/rate)²/12` to the
/// measurement variance. A reading equal bit for bit to the previous one is the same
/// conversion read twice and only predicts.
///
/// The reading noise σ is either given or estimated from the readings themselves:
/// `E[(z_k − 2z_{k−1} + z_{k−2})²] = 6σ²` for white noise on a smooth signal, averaged over
/// the first `window` fresh readings and then held.
#[derive(Debug, Clone)]
pub struct TensionFilter {
    half_period_s: f64,
    period_s: f64,
    accel_n_per_s2: f64,
    given_noise_n: Option<f64>,
    window: u32,
    x: [f64; 2],
    p: [[f64; 2]; 2],
    state_time_s: Option<f64>,
    last_raw: Option<f64>,
    prev_raw: Option<f64>,
    sum_d2_sq: f64,
    count_d2: u32,
    out_tension_n: f64,
    out_variance_n2: f64,
}

impl TensionFilter {
    /// A filter for a converter at `conversion_rate_hz`, expecting tension accelerations of
    /// about `accel_n_per_s2`; `noise_n` if known, else estimated over `window` readings.
    pub fn new(
        conversion_rate_hz: f64,
        accel_n_per_s2: f64,
        noise_n: Option<f64>,
        window: u32,
    ) -> Self {
        let period_s = 1.0 / conversion_rate_hz;
        Self {
            half_period_s: 0.5 * period_s,
            period_s,
            accel_n_per_s2,
            given_noise_n: noise_n,
            window,
            x: [0.0; 2],
            p: [[0.0; 2]; 2],
            state_time_s: None,
            last_raw: None,
            prev_raw: None,
            sum_d2_sq: 0.0,
            count_d2: 0,
            out_tension_n: 0.0,
            out_variance_n2: 0.0,
        }
    }

    /// The reading noise in use, N rms.
    pub fn noise_n(&self) -> f64 {
        if let Some(n) = self.given_noise_n {
            return n;
        }
        if self.count_d2 == 0 {
            PRIOR_NOISE_N
        } else {
            (self.sum_d2_sq / (6.0 * f64::from(self.count_d2))).sqrt()
        }
    }

    /// Filtered tension at the time of the last reading, N.
    pub fn tension_n(&self) -> f64 {
        self.out_tension_n
    }

    /// Its variance, N².
    pub fn variance_n2(&self) -> f64 {
        self.out_variance_n2
    }

    /// One reading `raw_n` at `time_s`; `rate_hz` is the reading rate (used for the step when
    /// the time does not advance).
    pub fn update(&mut self, time_s: f64, raw_n: f64, rate_hz: f64) {
        let conversion_s = time_s - self.half_period_s;
        let fresh = self.last_raw.is_none_or(|r| r.to_bits() != raw_n.to_bits());
        if fresh {
            if let (Some(z1), Some(z2)) = (self.last_raw, self.prev_raw)
                && self.given_noise_n.is_none()
                && self.count_d2 < self.window
            {
                let d2 = raw_n - 2.0 * z1 + z2;
                self.sum_d2_sq += d2 * d2;
                self.count_d2 += 1;
            }
            self.prev_raw = self.last_raw;
            self.last_raw = Some(raw_n);
        }
        let sigma = self.noise_n();
        match self.state_time_s {
            None => {
                self.x = [raw_n, 0.0];
                self.p = [
                    [sigma * sigma, 0.0],
                    [0.0, PRIOR_RATE_N_PER_S * PRIOR_RATE_N_PER_S],
                ];
                self.state_time_s = Some(conversion_s);
            }
            Some(t_state) => {
                let mut dt = conversion_s - t_state;
                if dt <= 0.0 {
                    dt = 1.0 / rate_hz;
                }
                self.predict(dt);
                self.state_time_s = Some(t_state + dt);
                if fresh {
                    let jitter = self.x[1] * self.period_s;
                    let r = sigma * sigma + jitter * jitter / 12.0;
                    self.correct(raw_n, r);
                }
            }
        }
        let h = self.half_period_s;
        self.out_tension_n = self.x[0] + h * self.x[1];
        self.out_variance_n2 =
            (self.p[0][0] + 2.0 * h * self.p[0][1] + h * h * self.p[1][1]).max(0.0);
    }

    fn predict(&mut self, dt: f64) {
        let [t, r] = self.x;
        self.x = [t + dt * r, r];
        let p = self.p;
        // F P Fᵀ with F = [[1, dt], [0, 1]].
        let p00 = p[0][0] + dt * (p[0][1] + p[1][0]) + dt * dt * p[1][1];
        let p01 = p[0][1] + dt * p[1][1];
        let p11 = p[1][1];
        // Discrete white acceleration.
        let a2 = self.accel_n_per_s2 * self.accel_n_per_s2;
        let q00 = a2 * dt.powi(4) / 4.0;
        let q01 = a2 * dt.powi(3) / 2.0;
        let q11 = a2 * dt * dt;
        self.p = [[p00 + q00, p01 + q01], [p01 + q01, p11 + q11]];
    }

    fn correct(&mut self, z: f64, r: f64) {
        let s = self.p[0][0] + r;
        if s.is_nan() || s <= 0.0 {
            return;
        }
        let k0 = self.p[0][0] / s;
        let k1 = self.p[1][0] / s;
        let innovation = z - self.x[0];
        self.x = [self.x[0] + k0 * innovation, self.x[1] + k1 * innovation];
        let p = self.p;
        self.p = [
            [(1.0 - k0) * p[0][0], (1.0 - k0) * p[0][1]],
            [p[1][0] - k1 * p[0][0], p[1][1] - k1 * p[0][1]],
        ];
    }
}
