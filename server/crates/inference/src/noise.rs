//! Gaussian noise for the sampler: `x_T` first, then one `z` per step when eta > 0, in that
//! order from one stream, so a seed fixes everything.

use rand_chacha::rand_core::{RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Fills buffers with independent N(0, 1) values, in call order.
pub trait NoiseSource {
    fn fill(&mut self, out: &mut [f32]) -> Result<(), NoiseExhausted>;
}

/// A recorded noise stream ended before the sampler was done.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("recorded noise ran out: {needed} values needed, {left} left")]
pub struct NoiseExhausted {
    pub needed: usize,
    pub left: usize,
}

/// Replays recorded noise (e.g. a golden fixture's `x_T` followed by its per-step `z`), so a run
/// can be compared value for value with another implementation.
pub struct RecordedNoise {
    values: Vec<f32>,
    position: usize,
}

impl RecordedNoise {
    pub fn new(values: Vec<f32>) -> Self {
        Self { values, position: 0 }
    }
}

impl NoiseSource for RecordedNoise {
    fn fill(&mut self, out: &mut [f32]) -> Result<(), NoiseExhausted> {
        let left = self.values.len() - self.position;
        if out.len() > left {
            return Err(NoiseExhausted { needed: out.len(), left });
        }
        out.copy_from_slice(&self.values[self.position..self.position + out.len()]);
        self.position += out.len();
        Ok(())
    }
}

/// Production noise: ChaCha8 (value-stable across `rand_chacha` versions) seeded with the
/// request's seed, turned Gaussian by Box–Muller in f64, so the same seed gives the same bits on
/// every machine.
pub struct SeededNoise {
    rng: ChaCha8Rng,
}

impl SeededNoise {
    pub fn new(seed: u64) -> Self {
        Self { rng: ChaCha8Rng::seed_from_u64(seed) }
    }

    /// Uniform in (0, 1]: 53 random bits, never 0 (Box–Muller takes its log).
    fn uniform(&mut self) -> f64 {
        ((self.rng.next_u64() >> 11) as f64 + 1.0) / (1u64 << 53) as f64
    }
}

impl NoiseSource for SeededNoise {
    fn fill(&mut self, out: &mut [f32]) -> Result<(), NoiseExhausted> {
        for pair in out.chunks_mut(2) {
            let radius = (-2.0 * self.uniform().ln()).sqrt();
            let angle = std::f64::consts::TAU * self.uniform();
            pair[0] = (radius * angle.cos()) as f32;
            if let Some(second) = pair.get_mut(1) {
                *second = (radius * angle.sin()) as f32;
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seeded_noise_is_reproducible_and_seed_dependent() {
        let draw = |seed| {
            let mut out = vec![0.0f32; 1001];
            SeededNoise::new(seed).fill(&mut out).unwrap();
            out
        };
        assert_eq!(draw(7), draw(7));
        assert_ne!(draw(7), draw(8));
    }

    #[test]
    fn recorded_noise_replays_in_order_then_reports_exhaustion() {
        let mut noise = RecordedNoise::new(vec![1.0, 2.0, 3.0]);
        let mut two = [0.0; 2];
        noise.fill(&mut two).unwrap();
        assert_eq!(two, [1.0, 2.0]);
        assert_eq!(noise.fill(&mut two), Err(NoiseExhausted { needed: 2, left: 1 }));
    }

    #[test]
    fn seeded_noise_is_standard_normal() {
        let mut out = vec![0.0f32; 200_000];
        SeededNoise::new(1).fill(&mut out).unwrap();
        let n = out.len() as f64;
        let mean = out.iter().map(|&v| f64::from(v)).sum::<f64>() / n;
        let var = out.iter().map(|&v| (f64::from(v) - mean).powi(2)).sum::<f64>() / n;
        let beyond_2_sigma = out.iter().filter(|v| v.abs() > 2.0).count() as f64 / n;
        assert!(mean.abs() < 0.01, "mean {mean}");
        assert!((var - 1.0).abs() < 0.01, "variance {var}");
        assert!((beyond_2_sigma - 0.0455).abs() < 0.003, "tail {beyond_2_sigma}");
    }
}
