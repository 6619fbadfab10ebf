//! HX711-like load cells: 24-bit signed counts with a zero offset, a scale, noise and
//! saturation, sampled at a fixed rate; the host converts with its own calibration, and a tare
//! averages readings into a new zero exactly as the HX711 library does.
//!
//! Injected faults (see [`crate::config::FaultSpec`]): from its onset a stalled converter hands
//! out its last counts again and again (no noise, no change, nothing flagged); an unplugged
//! cell takes no more samples, so its reading holds its last value and its channel turns stale
//! [`SENSOR_TIMEOUT_S`] after its last sample, as the firmware's `read_sensors` decides.
//!
//! The cells are not ideal: a cheap 500 g bar cell creeps under a sustained load and its zero
//! follows the room's temperature. Figures from the Seeed Studio "Weight Sensor (Load Cell)
//! 0-500g" specification (wiki.seeedstudio.com/Weight_Sensor_Load_Cell_0-500g): creep
//! (30 min) 0.05 % of full scale, temperature effect on zero 0.05 % of full scale per 10 °C.
//!
//! - **Creep**: each cell carries a creep term c (N, added to the force it reads) that follows
//!   the applied force F first-order, dc/dt = (k·F − c)/τ, with k chosen so that a step of
//!   full scale creeps by the datasheet's figure within its period:
//!   k·(1 − exp(−T/τ)) = creep_pct_fs / 100. At the first sample c = k·F (the cell has
//!   carried its starting load for long); afterwards a load change ΔF creeps towards k·ΔF.
//! - **Zero drift**: the room's temperature deviation θ (K) is an Ornstein-Uhlenbeck process
//!   (rms σ, correlation time τ_θ, discretised exactly per sample, started in its stationary
//!   distribution); cell i's zero moves by α_i·θ·full_scale, α_i drawn once uniformly within
//!   ± the datasheet's bound per kelvin.
//!
//! Both draw from their own random stream, so the noise stream's numbers are those of ideal
//! cells; with `creep_pct_fs`, `zero_tempco_pct_fs_per_10k` (or `room_temperature_rms_k`) zero,
//! the readings are exactly those of ideal cells.

use crate::config::LoadCell;
use crate::rng::Rng;

/// Largest positive reading of a 24-bit two's-complement converter.
pub const COUNTS_MAX: i32 = (1 << 23) - 1;
/// Most negative reading.
pub const COUNTS_MIN: i32 = -(1 << 23);

/// A channel whose last sample is older than this is stale (the firmware's
/// `kSensorTimeoutMs`, firmware/smarod/src/app.h), s.
pub const SENSOR_TIMEOUT_S: f64 = 0.2;

/// Counts rounded into the converter's 24-bit range, and whether they hit it.
fn in_range(raw: f64) -> (i32, bool) {
    let rounded = raw.round();
    if rounded > f64::from(COUNTS_MAX) {
        (COUNTS_MAX, true)
    } else if rounded < f64::from(COUNTS_MIN) {
        (COUNTS_MIN, true)
    } else {
        (rounded as i32, false)
    }
}

/// Three amplifiers with their host-side calibration.
#[derive(Debug, Clone)]
pub struct LoadCells {
    config: LoadCell,
    rng: Rng,
    drift_rng: Rng,
    latest_counts: [i32; 3],
    /// The latest counts without their white noise (drift, creep and the range included).
    latest_noiseless_counts: [i32; 3],
    host_offset_counts: [f64; 3],
    saturated: [bool; 3],
    next_sample_s: f64,
    /// Time of each cell's latest sample (none before the first).
    last_sample_s: [Option<f64>; 3],
    /// Onset of a stalled converter per cell (infinite: never).
    stall_from_s: [f64; 3],
    /// Onset of an unplugged cell (infinite: never).
    unplug_from_s: [f64; 3],
    /// Creep target per newton of applied force (k above).
    creep_fraction: f64,
    /// Creep term per cell, N (c above); `None` until the first sample sets it in equilibrium.
    creep_n: Option<[f64; 3]>,
    /// Each cell's temperature effect on zero, N per kelvin (α_i × full scale).
    zero_tempco_n_per_k: [f64; 3],
    /// The room temperature's deviation from its mean, K (θ above).
    room_offset_k: f64,
}

impl LoadCells {
    /// Amplifiers for `config`, noise from `rng`, creep and zero drift from `drift_rng` (a
    /// stream of its own, so `rng` gives the numbers it gave ideal cells).
    pub fn new(config: &LoadCell, rng: Rng, mut drift_rng: Rng) -> Self {
        let tempco_bound_per_k = config.zero_tempco_pct_fs_per_10k / 100.0 / 10.0;
        let zero_tempco_n_per_k = [0; 3]
            .map(|_| (2.0 * drift_rng.uniform() - 1.0) * tempco_bound_per_k * config.full_scale_n);
        let room_offset_k = config.room_temperature_rms_k * drift_rng.normal();
        let creep_fraction = config.creep_pct_fs
            / 100.0
            / (1.0 - (-config.creep_period_s / config.creep_tau_s).exp());
        Self {
            config: config.clone(),
            rng,
            drift_rng,
            latest_counts: config.offset_counts,
            latest_noiseless_counts: config.offset_counts,
            host_offset_counts: config.host_offset_counts.map(f64::from),
            saturated: [false; 3],
            next_sample_s: 0.0,
            last_sample_s: [None; 3],
            stall_from_s: [f64::INFINITY; 3],
            unplug_from_s: [f64::INFINITY; 3],
            creep_fraction,
            creep_n: None,
            zero_tempco_n_per_k,
            room_offset_k,
        }
    }

    /// Sets the onsets of the injected cell faults, s (infinite: none): from `stall_from_s[i]`
    /// on cell i repeats its last counts, from `unplug_from_s[i]` on it takes no samples.
    pub fn set_fault_onsets(&mut self, stall_from_s: [f64; 3], unplug_from_s: [f64; 3]) {
        self.stall_from_s = stall_from_s;
        self.unplug_from_s = unplug_from_s;
    }

    /// True for a cell that still answers at `time_s` (not unplugged by then).
    pub fn answering(&self, time_s: f64) -> [bool; 3] {
        self.unplug_from_s.map(|t| time_s < t)
    }

    /// True for a cell whose latest sample is older than [`SENSOR_TIMEOUT_S`] at `time_s`, or
    /// that never delivered one: the firmware's stale channel.
    pub fn stale(&self, time_s: f64) -> [bool; 3] {
        self.last_sample_s.map(|last| match last {
            Some(t) => time_s - t > SENSOR_TIMEOUT_S + 1e-9,
            None => true,
        })
    }

    /// True for a cell whose converter is stalled at `time_s`.
    pub fn stalled(&self, time_s: f64) -> [bool; 3] {
        self.stall_from_s.map(|t| time_s >= t)
    }

    /// What cell `cell` reads besides the applied force: its creep and its zero's shift, N.
    fn drift_n(&self, cell: usize) -> f64 {
        let creep = self.creep_n.map_or(0.0, |c| c[cell]);
        creep + self.zero_tempco_n_per_k[cell] * self.room_offset_k
    }

    /// One conversion of `force_n` on `cell`: (counts, counts without the white noise,
    /// saturated).
    fn convert(&mut self, force_n: f64, cell: usize) -> (i32, i32, bool) {
        let clean = f64::from(self.config.offset_counts[cell])
            + self.config.counts_per_n * (force_n + self.drift_n(cell));
        let (counts, saturated) =
            in_range(clean + self.config.noise_counts_rms * self.rng.normal());
        (counts, in_range(clean).0, saturated)
    }

    /// Advances creep and the room's temperature by one sample period at `forces_n`.
    fn advance_drift(&mut self, period_s: f64, forces_n: [f64; 3]) {
        let k = self.creep_fraction;
        match self.creep_n.as_mut() {
            None => self.creep_n = Some(forces_n.map(|f| k * f)),
            Some(creep) => {
                let step = 1.0 - (-period_s / self.config.creep_tau_s).exp();
                for (c, &f) in creep.iter_mut().zip(forces_n.iter()) {
                    *c += (k * f - *c) * step;
                }
                let a = (-period_s / self.config.room_temperature_correlation_s).exp();
                let kick = self.config.room_temperature_rms_k * (1.0 - a * a).sqrt();
                self.room_offset_k = a * self.room_offset_k + kick * self.drift_rng.normal();
            }
        }
    }

    /// Takes every sample that falls due up to `time_s` (the amplifiers free-run at their
    /// rate; a reading always returns the latest sample).
    pub fn sample_until(&mut self, time_s: f64, forces_n: [f64; 3]) {
        let period = 1.0 / self.config.sample_rate_hz;
        while self.next_sample_s <= time_s + 1e-12 {
            let at_s = self.next_sample_s;
            self.advance_drift(period, forces_n);
            for (cell, &force) in forces_n.iter().enumerate() {
                // The noise is drawn for a faulty cell too, so the others' noise stays the same.
                let (c, clean, sat) = self.convert(force, cell);
                if at_s >= self.unplug_from_s[cell] {
                    continue;
                }
                self.last_sample_s[cell] = Some(at_s);
                if at_s >= self.stall_from_s[cell] {
                    continue;
                }
                self.latest_counts[cell] = c;
                self.latest_noiseless_counts[cell] = clean;
                self.saturated[cell] = sat;
            }
            self.next_sample_s += period;
        }
    }

    /// The latest raw counts.
    pub fn counts(&self) -> [i32; 3] {
        self.latest_counts
    }

    /// The latest counts without their white noise, for a converter that adds its own to
    /// each conversion (the twin's emulated HX711s).
    pub fn noiseless_counts(&self) -> [i32; 3] {
        self.latest_noiseless_counts
    }

    /// True for a cell whose latest reading hit the converter's range.
    pub fn saturated(&self) -> [bool; 3] {
        self.saturated
    }

    /// The latest readings in newtons, through the host calibration.
    pub fn tensions_n(&self) -> [f64; 3] {
        let mut out = [0.0; 3];
        for (i, o) in out.iter_mut().enumerate() {
            *o = (f64::from(self.latest_counts[i]) - self.host_offset_counts[i])
                / self.config.host_counts_per_n;
        }
        out
    }

    /// Tares: averages `tare_samples` fresh readings per cell at the present forces and makes
    /// that the host's zero. A converter stalled at `time_s` hands out its last counts each
    /// time, so they become its zero.
    pub fn tare(&mut self, forces_n: [f64; 3], time_s: f64) {
        let n = self.config.tare_samples;
        let stalled = self.stalled(time_s);
        for (cell, &force) in forces_n.iter().enumerate() {
            let mut sum = 0.0;
            for _ in 0..n {
                let fresh = self.convert(force, cell).0;
                sum += f64::from(if stalled[cell] {
                    self.latest_counts[cell]
                } else {
                    fresh
                });
            }
            self.host_offset_counts[cell] = sum / f64::from(n);
        }
    }

    /// The host's zero offsets, counts.
    pub fn host_offset_counts(&self) -> [f64; 3] {
        self.host_offset_counts
    }

    /// Each cell's temperature effect on zero as drawn for this plant, N per kelvin (the
    /// plant's truth, for tests and studies; the host never sees it).
    pub fn zero_tempco_n_per_k(&self) -> [f64; 3] {
        self.zero_tempco_n_per_k
    }

    /// The room temperature's present deviation from its mean, K (the plant's truth).
    pub fn room_offset_k(&self) -> f64 {
        self.room_offset_k
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tare_makes_the_present_load_read_zero() {
        let mut cells = LoadCells::new(&LoadCell::default(), Rng::new(3, 9), Rng::new(3, 10));
        let forces = [1.0, 0.3, 2.0];
        cells.sample_until(0.0, forces);
        let before = cells.tensions_n();
        assert!((before[0] - 1.0).abs() < 0.05, "{before:?}");
        cells.tare(forces, 0.0);
        let mut mean = [0.0; 3];
        for k in 1..=200 {
            cells.sample_until(f64::from(k) / 80.0, forces);
            for (m, t) in mean.iter_mut().zip(cells.tensions_n()) {
                *m += t / 200.0;
            }
        }
        for m in mean {
            assert!(m.abs() < 0.005, "after tare {mean:?}");
        }
    }

    /// Cells with only the drift under test: no noise, and the other drift off.
    fn quiet(creep_pct_fs: f64, zero_tempco: f64) -> LoadCell {
        LoadCell {
            noise_counts_rms: 0.0,
            sample_rate_hz: 10.0,
            creep_pct_fs,
            zero_tempco_pct_fs_per_10k: zero_tempco,
            ..LoadCell::default()
        }
    }

    fn force_read_n(cells: &LoadCells, config: &LoadCell, cell: usize) -> f64 {
        f64::from(cells.counts()[cell] - config.offset_counts[cell]) / config.counts_per_n
    }

    #[test]
    fn a_full_scale_step_creeps_by_the_datasheet_figure_in_its_period_and_recovers() {
        let config = quiet(0.05, 0.0);
        let fs = config.full_scale_n;
        let mut cells = LoadCells::new(&config, Rng::new(5, 1), Rng::new(5, 0x10AD));
        cells.sample_until(100.0, [0.0, 0.0, 0.0]);
        let zero = force_read_n(&cells, &config, 0);
        // Full scale on cell 1, half scale on cell 2, nothing on cell 3.
        let load = [fs, 0.5 * fs, 0.0];
        cells.sample_until(100.1, load);
        let start = [0, 1, 2].map(|i| force_read_n(&cells, &config, i));
        cells.sample_until(100.0 + config.creep_period_s, load);
        let end = [0, 1, 2].map(|i| force_read_n(&cells, &config, i));
        let creep_pct_fs = [0, 1, 2].map(|i| (end[i] - start[i]) / fs * 100.0);
        // The datasheet: 0.05 % F.S. in 30 min under full scale; half a step, half the creep.
        assert!(
            (creep_pct_fs[0] - 0.05).abs() < 0.05 * 0.02,
            "{creep_pct_fs:?}"
        );
        assert!(
            (creep_pct_fs[1] - 0.025).abs() < 0.025 * 0.03,
            "{creep_pct_fs:?}"
        );
        assert!(creep_pct_fs[2].abs() < 1e-6, "{creep_pct_fs:?}");
        // Unloaded for five time constants past the creep period, the zero comes back.
        cells.sample_until(100.0 + 2.0 * config.creep_period_s, load);
        cells.sample_until(
            100.0 + 2.0 * config.creep_period_s + 6.0 * config.creep_tau_s,
            [0.0; 3],
        );
        let back = force_read_n(&cells, &config, 0) - zero;
        assert!(
            back.abs() < 0.03 * 0.0005 * fs,
            "zero after recovery off by {back} N"
        );
    }

    #[test]
    fn zero_drift_over_an_hour_has_the_size_the_room_wander_gives() {
        // 1 K rms room wander with a 1 h correlation: the temperature changes by
        // sqrt(2 (1 - e^-1)) K = 1.124 K rms over an hour, and a cell's zero by its coefficient
        // times that; the coefficients spread uniformly within the datasheet's ±0.05 % F.S. per
        // 10 K, rms bound / sqrt(3). Over 400 plants: rms zero change 0.00325 % F.S. (0.016 g).
        let config = quiet(0.0, 0.05);
        let fs = config.full_scale_n;
        let mut sum_sq = 0.0;
        let mut n = 0.0;
        for seed in 0..400 {
            let mut cells = LoadCells::new(&config, Rng::new(seed, 1), Rng::new(seed, 0x10AD));
            cells.sample_until(0.0, [0.0; 3]);
            let before = [0, 1, 2].map(|i| force_read_n(&cells, &config, i));
            let room_before = cells.room_offset_k();
            cells.sample_until(3600.0, [0.0; 3]);
            let room_change = cells.room_offset_k() - room_before;
            for (i, &b) in before.iter().enumerate() {
                let change_n = force_read_n(&cells, &config, i) - b;
                // Exactly the cell's own coefficient times the room's change (to a count).
                let expected = cells.zero_tempco_n_per_k()[i] * room_change;
                assert!(
                    (change_n - expected).abs() <= 1.0 / config.counts_per_n,
                    "{seed} {i}"
                );
                let bound = 0.05 / 100.0 / 10.0 * fs;
                assert!(cells.zero_tempco_n_per_k()[i].abs() <= bound);
                sum_sq += (change_n / fs * 100.0).powi(2);
                n += 1.0;
            }
        }
        let rms_pct_fs = (sum_sq / n).sqrt();
        let stated = 0.005 / 3f64.sqrt() * (2.0 * (1.0 - (-1f64).exp())).sqrt();
        assert!(
            (rms_pct_fs - stated).abs() < 0.15 * stated,
            "rms zero change over 1 h {rms_pct_fs:.5} % F.S., stated {stated:.5}"
        );
    }

    #[test]
    fn with_the_drift_keys_zero_the_cells_are_ideal_to_the_count() {
        let config = LoadCell {
            creep_pct_fs: 0.0,
            zero_tempco_pct_fs_per_10k: 0.0,
            ..LoadCell::default()
        };
        let mut cells = LoadCells::new(&config, Rng::new(11, 1), Rng::new(11, 0x10AD));
        // The ideal cell, written out: offset + scale * force + noise from the same stream.
        let mut noise = Rng::new(11, 1);
        let mut ideal = |force: f64, cell: usize| -> i32 {
            (f64::from(config.offset_counts[cell])
                + config.counts_per_n * force
                + config.noise_counts_rms * noise.normal())
            .round() as i32
        };
        let mut t = 0.0;
        for k in 0..2000 {
            let forces = [0.5 + 0.001 * f64::from(k), 2.0, -0.1 * f64::from(k % 7)];
            cells.sample_until(t, forces);
            let expected = [0, 1, 2].map(|i| ideal(forces[i], i));
            assert_eq!(cells.counts(), expected, "sample {k}");
            t += 1.0 / config.sample_rate_hz;
        }
        cells.tare([1.0, 1.0, 1.0], t);
        for (cell, &offset) in cells.host_offset_counts().iter().enumerate() {
            let sum: f64 = (0..config.tare_samples)
                .map(|_| f64::from(ideal(1.0, cell)))
                .sum();
            assert_eq!(offset, sum / f64::from(config.tare_samples));
        }
    }

    #[test]
    fn readings_saturate_at_24_bits() {
        let mut cells = LoadCells::new(&LoadCell::default(), Rng::new(3, 9), Rng::new(3, 10));
        cells.sample_until(0.0, [100.0, 0.0, 0.0]);
        assert_eq!(cells.counts()[0], COUNTS_MAX);
        assert!(cells.saturated()[0] && !cells.saturated()[1]);
    }
}
