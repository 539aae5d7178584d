//! The keyed pseudo-random generator behind the invisible mark's chips and cell layout
//! (SplitMix64): deterministic, identical on every platform, fast.
//!
//! Must not be used for anything security-critical: the mark's key is a constant in this
//! module's parent, the generator only has to look random to natural images.

/// SplitMix64 (Steele, Lea, Flood 2014).
#[derive(Debug, Clone)]
pub(crate) struct SplitMix64(u64);

impl SplitMix64 {
    pub(crate) fn new(seed: u64) -> Self {
        Self(seed)
    }

    pub(crate) fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in `0..n` (n > 0; Lemire's multiply-shift, bias below 2^-32 for our n).
    pub(crate) fn below(&mut self, n: usize) -> usize {
        ((u128::from(self.next_u64()) * n as u128) >> 64) as usize
    }

    /// A chip: +1 or -1 with equal probability.
    pub(crate) fn chip(&mut self) -> i8 {
        if self.next_u64() >> 63 == 1 {
            1
        } else {
            -1
        }
    }

    /// Uniform in [0, 1).
    pub(crate) fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Standard normal (Box-Muller), for tests and experiments.
    #[allow(dead_code)]
    pub(crate) fn gaussian(&mut self) -> f64 {
        let u1 = 1.0 - self.unit();
        let u2 = self.unit();
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn deterministic_and_balanced() {
        let mut a = SplitMix64::new(1);
        let mut b = SplitMix64::new(1);
        let mut sum = 0i64;
        for _ in 0..10_000 {
            let c = a.chip();
            assert_eq!(c, b.chip());
            sum += i64::from(c);
        }
        assert!(sum.abs() < 400, "chip sum {sum}");
        let mut r = SplitMix64::new(2);
        assert!((0..1000).all(|_| r.below(7) < 7));
    }
}
