//! The one random generator the pipeline and simulator use: PCG seeded from
//! the run's seed, with draws built from `libm` so every machine draws the
//! same numbers.

use rand_core::{Rng, SeedableRng};

/// A seeded generator. Cloning it forks the stream exactly.
#[derive(Debug, Clone)]
pub struct SeededRng {
    inner: rand_pcg::Pcg64Mcg,
    spare_normal: Option<f64>,
}

impl SeededRng {
    /// A generator for `seed`; `stream` separates independent users of one seed.
    pub fn new(seed: u64, stream: u64) -> SeededRng {
        let mixed = seed ^ stream.wrapping_mul(0x9E37_79B9_7F4A_7C15).rotate_left(17);
        SeededRng { inner: rand_pcg::Pcg64Mcg::seed_from_u64(mixed), spare_normal: None }
    }

    /// A uniform 64-bit draw.
    pub fn next_u64(&mut self) -> u64 {
        self.inner.next_u64()
    }

    /// Uniform in [0, 1).
    pub fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Uniform in [lo, hi).
    pub fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.unit()
    }

    /// True with probability `p`.
    pub fn chance(&mut self, p: f64) -> bool {
        self.unit() < p
    }

    /// Standard normal (Box–Muller, both halves used).
    pub fn normal(&mut self) -> f64 {
        if let Some(z) = self.spare_normal.take() {
            return z;
        }
        let u1 = 1.0 - self.unit(); // (0, 1]
        let u2 = self.unit();
        let r = libm::sqrt(-2.0 * libm::log(u1));
        let (s, c) = libm::sincos(std::f64::consts::TAU * u2);
        self.spare_normal = Some(r * s);
        r * c
    }

    /// Roughly normal with standard deviation `sigma`, cheaply: the sum of four
    /// uniforms, scaled (tails end at ±3.5σ). For sensor and wheel noise drawn
    /// thousands of times a second, where the exact shape does not matter.
    pub fn gaussian_fast(&mut self, sigma: f64) -> f64 {
        let x = self.next_u64();
        let sum: u64 = (0..4).map(|k| (x >> (16 * k)) & 0xFFFF).sum();
        // Each 16-bit part is uniform with variance (2^32 - 1) / 12.
        let centred = sum as f64 - 2.0 * 65535.0;
        sigma * centred * (3.0f64.sqrt() / (2.0 * 65536.0)) * 2.0
    }

    /// Normal with the given standard deviation.
    pub fn gaussian(&mut self, sigma: f64) -> f64 {
        sigma * self.normal()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn same_seed_same_stream_and_streams_differ() {
        let mut a = SeededRng::new(7, 0);
        let mut b = SeededRng::new(7, 0);
        let mut c = SeededRng::new(7, 1);
        let xs: Vec<u64> = (0..8).map(|_| a.next_u64()).collect();
        assert_eq!(xs, (0..8).map(|_| b.next_u64()).collect::<Vec<_>>());
        assert_ne!(xs, (0..8).map(|_| c.next_u64()).collect::<Vec<_>>());
    }

    #[test]
    fn fast_gaussian_has_the_asked_sigma() {
        let mut r = SeededRng::new(3, 4);
        let n = 200_000;
        let draws: Vec<f64> = (0..n).map(|_| r.gaussian_fast(2.0)).collect();
        let mean = draws.iter().sum::<f64>() / n as f64;
        let var = draws.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n as f64;
        assert!(mean.abs() < 0.02 && (var.sqrt() - 2.0).abs() < 0.02, "mean {mean} sigma {}", var.sqrt());
    }

    #[test]
    fn normal_has_unit_variance() {
        let mut r = SeededRng::new(1, 2);
        let n = 200_000;
        let draws: Vec<f64> = (0..n).map(|_| r.normal()).collect();
        let mean = draws.iter().sum::<f64>() / n as f64;
        let var = draws.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n as f64;
        assert!(mean.abs() < 0.01 && (var - 1.0).abs() < 0.02, "mean {mean} var {var}");
        assert!((0..1000).map(|_| r.unit()).all(|u| (0.0..1.0).contains(&u)));
    }
}
