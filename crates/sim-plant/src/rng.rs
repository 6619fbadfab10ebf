//! A small, seedable pseudo-random generator (xoshiro256** seeded by splitmix64) with a
//! normal deviate. Own code, and its normal deviate uses `libm` (a fixed implementation of
//! `log`, `sin`, `cos`; `sqrt` is exact in IEEE 754) rather than std's, whose precision Rust
//! leaves to the platform, so a seed gives the same numbers on every platform and version.

/// Deterministic random numbers for the plant's noise.
#[derive(Debug, Clone)]
pub struct Rng {
    s: [u64; 4],
    spare_normal: Option<f64>,
}

fn splitmix64(state: &mut u64) -> u64 {
    *state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

impl Rng {
    /// A generator for `seed`; `stream` separates independent noise sources.
    pub fn new(seed: u64, stream: u64) -> Self {
        let mut st = seed ^ stream.wrapping_mul(0xD1B5_4A32_D192_ED03);
        let s = [
            splitmix64(&mut st),
            splitmix64(&mut st),
            splitmix64(&mut st),
            splitmix64(&mut st),
        ];
        Self {
            s,
            spare_normal: None,
        }
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        let result = self.s[1].wrapping_mul(5).rotate_left(7).wrapping_mul(9);
        let t = self.s[1] << 17;
        self.s[2] ^= self.s[0];
        self.s[3] ^= self.s[1];
        self.s[1] ^= self.s[2];
        self.s[0] ^= self.s[3];
        self.s[2] ^= t;
        self.s[3] = self.s[3].rotate_left(45);
        result
    }

    /// Uniform in (0, 1).
    pub fn uniform(&mut self) -> f64 {
        ((self.next_u64() >> 11) as f64 + 0.5) * (1.0 / (1u64 << 53) as f64)
    }

    /// Standard normal deviate (Box-Muller).
    pub fn normal(&mut self) -> f64 {
        if let Some(z) = self.spare_normal.take() {
            return z;
        }
        let u1 = self.uniform();
        let u2 = self.uniform();
        let r = (-2.0 * libm::log(u1)).sqrt();
        let a = core::f64::consts::TAU * u2;
        self.spare_normal = Some(r * libm::sin(a));
        r * libm::cos(a)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn same_seed_same_numbers_other_seed_other_numbers() {
        let mut a = Rng::new(7, 1);
        let mut b = Rng::new(7, 1);
        let mut c = Rng::new(8, 1);
        let xa: Vec<u64> = (0..8).map(|_| a.next_u64()).collect();
        let xb: Vec<u64> = (0..8).map(|_| b.next_u64()).collect();
        let xc: Vec<u64> = (0..8).map(|_| c.next_u64()).collect();
        assert_eq!(xa, xb);
        assert_ne!(xa, xc);
    }

    /// Known answers for seed 3, stream 2, from an independent implementation (Python's
    /// xoshiro256** and Box-Muller, on glibc's correctly rounded `log`/`sin`/`cos`): the
    /// generator's bits, so any platform whose maths differs in a last bit fails here.
    #[test]
    fn normal_deviates_are_the_known_bits() {
        let mut r = Rng::new(3, 2);
        let got: Vec<u64> = (0..6).map(|_| r.normal().to_bits()).collect();
        assert_eq!(
            got,
            [
                0x3fef_13ef_9edf_61a7,
                0xbf71_3c74_8161_73d6,
                0x3ffc_4dd7_40db_7652,
                0xbfc6_2828_33fb_6021,
                0x3fc3_f411_ec4b_28a7,
                0x3fe7_135e_8bd0_7f35,
            ]
        );
    }

    #[test]
    fn normal_deviates_have_unit_variance() {
        let mut r = Rng::new(1, 0);
        let n = 20_000;
        let xs: Vec<f64> = (0..n).map(|_| r.normal()).collect();
        let mean = xs.iter().sum::<f64>() / n as f64;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n as f64;
        assert!(mean.abs() < 0.03, "mean {mean}");
        assert!((var - 1.0).abs() < 0.05, "variance {var}");
    }
}
