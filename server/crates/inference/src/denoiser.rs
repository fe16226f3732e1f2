//! The one thing the sampler needs from a model: one denoising step on a batch of windows.

use duodance_motion::representation::PAIR_DIMS;

use crate::manifest::WINDOW_FRAMES;

/// Values of one window's motion: `[150, 524]`.
pub const WINDOW_VALUES: usize = WINDOW_FRAMES * PAIR_DIMS;

/// One batch of `rows` windows, flat row-major buffers (the ONNX graph's inputs, §4).
#[derive(Debug, Clone, Copy)]
pub struct DenoiserInput<'a> {
    /// x_t: `[rows, 150, 524]`, normalised noisy motion.
    pub x_t: &'a [f32],
    /// `[rows]`, diffusion step 0…999.
    pub timesteps: &'a [i64],
    /// `[rows, 150, A]`, normalised audio features.
    pub audio: &'a [f32],
    /// `[rows]`: 1 = use the audio, 0 = unconditional (the model's learned null).
    pub audio_mask: &'a [f32],
}

impl DenoiserInput<'_> {
    pub fn rows(&self) -> usize {
        self.timesteps.len()
    }
}

#[derive(Debug, thiserror::Error)]
pub enum DenoiseError {
    #[error("denoiser input has inconsistent shapes: {0}")]
    Shape(String),
    #[error("the model failed: {0}")]
    Backend(String),
}

/// A synchronous per-step denoiser. `&mut self`: ONNX Runtime sessions run one call at a time, so
/// each worker owns its own.
pub trait Denoiser: Send {
    /// Audio feature dims `A` the model expects.
    fn audio_dims(&self) -> usize;

    /// Writes the predicted clean motion x0 `[rows, 150, 524]` (normalised) into `x0`.
    fn denoise(&mut self, input: &DenoiserInput<'_>, x0: &mut [f32]) -> Result<(), DenoiseError>;
}

/// Checks buffer lengths against `rows` and `audio_dims`; every backend calls it first.
pub fn check_input(input: &DenoiserInput<'_>, audio_dims: usize, x0_len: usize) -> Result<(), DenoiseError> {
    let rows = input.rows();
    let checks = [
        ("x_t", input.x_t.len(), rows * WINDOW_VALUES),
        ("audio", input.audio.len(), rows * WINDOW_FRAMES * audio_dims),
        ("audio_mask", input.audio_mask.len(), rows),
        ("x0", x0_len, rows * WINDOW_VALUES),
    ];
    for (name, got, want) in checks {
        if got != want {
            return Err(DenoiseError::Shape(format!("{name} has {got} values, expected {want} for {rows} rows")));
        }
    }
    Ok(())
}

/// A deterministic stand-in for a model, for tests that need none: each row's x0 is
/// `shrink · x_t + mask · mean(audio of that frame) + t / 1000`, so results depend on the noise,
/// the audio, the guidance mask and the step, and rows are independent of their batch.
#[derive(Debug, Clone)]
pub struct FakeDenoiser {
    pub audio_dims: usize,
    pub shrink: f32,
}

impl FakeDenoiser {
    pub fn new(audio_dims: usize) -> Self {
        Self { audio_dims, shrink: 0.5 }
    }
}

impl Denoiser for FakeDenoiser {
    fn audio_dims(&self) -> usize {
        self.audio_dims
    }

    fn denoise(&mut self, input: &DenoiserInput<'_>, x0: &mut [f32]) -> Result<(), DenoiseError> {
        check_input(input, self.audio_dims, x0.len())?;
        let a = self.audio_dims;
        for row in 0..input.rows() {
            let step_term = input.timesteps[row] as f32 / 1000.0;
            for frame in 0..WINDOW_FRAMES {
                let audio = &input.audio[(row * WINDOW_FRAMES + frame) * a..][..a];
                let audio_term = input.audio_mask[row] * audio.iter().sum::<f32>() / a.max(1) as f32;
                let start = (row * WINDOW_FRAMES + frame) * PAIR_DIMS;
                for (out, x) in x0[start..start + PAIR_DIMS].iter_mut().zip(&input.x_t[start..start + PAIR_DIMS]) {
                    *out = self.shrink * x + audio_term + step_term;
                }
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fake_denoiser_rejects_wrong_shapes() {
        let mut fake = FakeDenoiser::new(4);
        let x_t = vec![0.0; WINDOW_VALUES];
        let input = DenoiserInput { x_t: &x_t, timesteps: &[1], audio: &[0.0; 3], audio_mask: &[1.0] };
        let mut x0 = vec![0.0; WINDOW_VALUES];
        assert!(matches!(fake.denoise(&input, &mut x0), Err(DenoiseError::Shape(_))));
    }
}
