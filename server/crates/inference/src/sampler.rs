//! The DDIM sampler over a whole song (docs/contracts.md §5): a pure function of the denoiser,
//! the audio, the settings, the constraints and the noise.
//!
//! The music's context (the model's audio-context graph) is computed once per request: every
//! window's for the conditional rows, and one null context (the same for every window) for the
//! unconditional rows. All K windows are then denoised together at every step, as conditional and
//! unconditional rows for classifier-free guidance, in chunks of at most `max_batch` rows. The
//! guided prediction `x0 = x0_u + g·(x0_c − x0_u)` is accumulated as `g·x0_c + (1 − g)·x0_u`, so
//! a row whose weight is zero (g = 1: unconditional; g = 0: conditional) is never run, nor is its
//! context computed.
//!
//! Memory of the contexts: K windows' (675 KiB each for the default model: 158 MiB for a
//! 10-minute song's 240 windows) plus `min(K, max_batch)` copies of the null context, so that a
//! chunk of either kind is a borrowed slice, never copied per step.

pub use duodance_motion::EarlyGuidance;
use duodance_motion::PlanarTransform;

use crate::assemble::assemble;
use crate::constraints::{apply_constraints, ConstraintError, Constraints};
use crate::denoiser::{AudioContext, ContextInput, ContextRows, DenoiseError, Denoiser, DenoiserInput, WINDOW_VALUES};
use crate::model::Normalizer;
use crate::noise::{NoiseExhausted, NoiseSource};
use crate::schedule::{alpha_at, step_times, DdimStep};
use crate::windows::{audio_windows, window_count};

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SamplerSettings {
    /// DDIM steps, 1…train_steps.
    pub steps: u32,
    /// Classifier-free guidance weight g (0 = unconditional, 1 = conditional only).
    pub guidance: f32,
    /// The weight of the steps with `t ≥ min_t` instead of `guidance`; `None`: `guidance` at
    /// every step. The first, noisiest steps settle how much the couple moves, and a larger
    /// weight there buys amplitude that the later steps keep (benchmarks/inference.md).
    pub early_guidance: Option<EarlyGuidance>,
    /// DDIM eta in [0, 1] (0 = deterministic given x_T).
    pub eta: f32,
    /// Most rows per denoiser call: bounds memory (`max_batch × 150 × 524` floats per buffer).
    pub max_batch: usize,
}

impl SamplerSettings {
    /// The guidance weight of the step from diffusion time `t`.
    pub fn guidance_at(&self, t: i64) -> f32 {
        match self.early_guidance {
            Some(early) if t >= early.min_t => early.weight,
            _ => self.guidance,
        }
    }
}

/// Called by the sampler between steps, on the sampling thread.
pub struct StepHooks<'a> {
    /// After each step: (steps done, total), 1-based.
    pub on_step: &'a dyn Fn(u32, u32),
    /// Checked before each step; `true` stops the run with [`SampleError::Canceled`].
    pub is_canceled: &'a dyn Fn() -> bool,
}

impl StepHooks<'_> {
    /// No progress reports, never canceled.
    pub fn none() -> StepHooks<'static> {
        StepHooks { on_step: &|_, _| {}, is_canceled: &|| false }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum SampleError {
    #[error("invalid sampler setting: {0}")]
    Settings(String),
    #[error("audio features have {got} values, not whole frames of {dims}")]
    Audio { got: usize, dims: usize },
    #[error(transparent)]
    Constraint(#[from] ConstraintError),
    #[error(transparent)]
    Noise(#[from] NoiseExhausted),
    #[error(transparent)]
    Denoise(#[from] DenoiseError),
    #[error("canceled")]
    Canceled,
}

/// What the sampler produced.
#[derive(Debug, Clone)]
pub struct SampleOutput {
    /// `[F, 524]`: the song's world motion, metres, overlaps cross-faded.
    pub motion: Vec<f32>,
    /// `[K, 150, 524]`: each window's final x0, denormalised, in its own frame.
    pub window_x0: Vec<f32>,
    /// `W_k`, window k → world.
    pub window_to_world: Vec<PlanarTransform>,
}

/// Generates the pair motion for a song. `audio_features`: raw `[F, A]` as the audio crate
/// computes them (normalised here). Noise: `x_T` `[K, 150, 524]` first, then one `z` of the same
/// shape per step when eta > 0.
#[allow(clippy::too_many_arguments)]
pub fn sample_song(
    denoiser: &mut dyn Denoiser,
    audio_features: &[f32],
    normalizer: &Normalizer,
    alphas_cumprod: &[f64],
    settings: &SamplerSettings,
    constraints: &Constraints,
    noise: &mut dyn NoiseSource,
    hooks: &StepHooks<'_>,
) -> Result<SampleOutput, SampleError> {
    check_settings(settings, alphas_cumprod.len())?;
    constraints.check()?;
    let dims = denoiser.audio_dims();
    if dims == 0
        || audio_features.is_empty()
        || !audio_features.len().is_multiple_of(dims)
        || normalizer.audio_mean.len() != dims
    {
        return Err(SampleError::Audio { got: audio_features.len(), dims });
    }
    let frames = audio_features.len() / dims;
    let k_windows = window_count(frames);
    let audio = audio_windows(&normalizer.normalize_audio(audio_features), dims);
    let lead_to_window = constraints.lead_window_transforms(k_windows);
    let has_constraints = k_windows > 1 || constraints.prefix.is_some() || constraints.lead.is_some();

    let times = step_times(settings.steps, alphas_cumprod.len());
    // x0 = g·x0_c + (1 − g)·x0_u at each step's weight g; a half whose weight is 0 at every step
    // is never built nor run.
    let weights: Vec<f64> =
        (1..=settings.steps as usize).rev().map(|j| f64::from(settings.guidance_at(times[j]))).collect();
    let conditional = if weights.iter().any(|&g| g != 0.0) {
        Some(Contexts::conditional(denoiser, &audio, k_windows, settings.max_batch)?)
    } else {
        None
    };
    let null = if weights.iter().any(|&g| 1.0 - g != 0.0) {
        Some(Contexts::null(denoiser, audio.len() / k_windows, settings.max_batch.min(k_windows))?)
    } else {
        None
    };
    drop(audio);

    let mut x_t = vec![0.0f32; k_windows * WINDOW_VALUES];
    noise.fill(&mut x_t)?;
    let mut z = vec![0.0f32; if settings.eta > 0.0 { x_t.len() } else { 0 }];
    let mut x0 = vec![0.0f32; x_t.len()];
    let mut batch = RowBatch::new(settings.max_batch);

    for (done, j) in (1..=settings.steps as usize).rev().enumerate() {
        if (hooks.is_canceled)() {
            return Err(SampleError::Canceled);
        }
        let (t, t_next) = (times[j], times[j - 1]);
        let guidance = weights[done];
        x0.fill(0.0);
        for (context, weight) in [(&conditional, guidance), (&null, 1.0 - guidance)] {
            if let Some(context) = context.as_ref().filter(|_| weight != 0.0) {
                batch.predict_weighted(denoiser, &x_t, context, t, weight, &mut x0)?;
            }
        }
        if has_constraints {
            normalizer.denormalize_motion(&mut x0);
            apply_constraints(&mut x0, constraints, &lead_to_window, t_next >= 0);
            normalizer.normalize_motion(&mut x0);
        }
        if settings.eta > 0.0 {
            noise.fill(&mut z)?;
        }
        let step =
            DdimStep::new(alpha_at(alphas_cumprod, t), alpha_at(alphas_cumprod, t_next), f64::from(settings.eta));
        step.apply(&mut x_t, &x0, (settings.eta > 0.0).then_some(z.as_slice()));
        (hooks.on_step)(done as u32 + 1, settings.steps);
    }
    drop(x0);
    normalizer.denormalize_motion(&mut x_t);
    let (motion, window_to_world) = assemble(&x_t, frames);
    Ok(SampleOutput { motion, window_x0: x_t, window_to_world })
}

fn check_settings(settings: &SamplerSettings, train_steps: usize) -> Result<(), SampleError> {
    let invalid = |m: String| Err(SampleError::Settings(m));
    if settings.steps == 0 || settings.steps as usize > train_steps {
        return invalid(format!("steps {} not in 1…{train_steps}", settings.steps));
    }
    if !(0.0..=1.0).contains(&settings.eta) {
        return invalid(format!("eta {} not in [0, 1]", settings.eta));
    }
    if !settings.guidance.is_finite() {
        return invalid("guidance must be finite".into());
    }
    if settings.early_guidance.is_some_and(|early| !early.weight.is_finite()) {
        return invalid("early guidance must be finite".into());
    }
    if settings.max_batch == 0 {
        return invalid("max_batch must be ≥ 1".into());
    }
    Ok(())
}

/// The contexts of one guidance half for the whole song.
enum Contexts {
    /// Conditional rows: window k's context is row k.
    PerWindow(AudioContext),
    /// Unconditional rows: one null context for every window, repeated for as many rows as one
    /// call takes.
    Shared(AudioContext),
}

impl Contexts {
    /// Every window's context, in chunks of at most `max_batch` windows. audio: `[K, 150, A]`.
    fn conditional(
        denoiser: &mut dyn Denoiser,
        audio: &[f32],
        k_windows: usize,
        max_batch: usize,
    ) -> Result<Self, DenoiseError> {
        let mut context = AudioContext::with_capacity(denoiser.context_values(), k_windows);
        let audio_values = audio.len() / k_windows;
        let ones = vec![1.0f32; max_batch.min(k_windows)];
        for first in (0..k_windows).step_by(max_batch) {
            let rows = max_batch.min(k_windows - first);
            let chunk = &audio[first * audio_values..(first + rows) * audio_values];
            denoiser.encode_audio(&ContextInput { audio: chunk, audio_mask: &ones[..rows] }, &mut context)?;
        }
        Ok(Contexts::PerWindow(context))
    }

    /// The null context, from one window of zeros (`audio_values` = 150 × A) with mask 0, held
    /// `rows` times.
    fn null(denoiser: &mut dyn Denoiser, audio_values: usize, rows: usize) -> Result<Self, DenoiseError> {
        let mut context = AudioContext::new(denoiser.context_values());
        let zeros = vec![0.0f32; audio_values];
        denoiser.encode_audio(&ContextInput { audio: &zeros, audio_mask: &[0.0] }, &mut context)?;
        Ok(Contexts::Shared(context.repeat_first(rows)))
    }

    fn rows(&self, windows: std::ops::Range<usize>) -> ContextRows<'_> {
        match self {
            Contexts::PerWindow(context) => context.view(windows),
            Contexts::Shared(context) => context.view(0..windows.len()),
        }
    }
}

/// Reusable buffers for one denoiser call of at most `max_batch` rows.
struct RowBatch {
    max_batch: usize,
    timesteps: Vec<i64>,
    x0: Vec<f32>,
}

impl RowBatch {
    fn new(max_batch: usize) -> Self {
        Self { max_batch, timesteps: vec![], x0: vec![] }
    }

    /// Runs every window once with `contexts` at step `t` and adds `weight · x0` into `guided`.
    fn predict_weighted(
        &mut self,
        denoiser: &mut dyn Denoiser,
        x_t: &[f32],
        contexts: &Contexts,
        t: i64,
        weight: f64,
        guided: &mut [f32],
    ) -> Result<(), DenoiseError> {
        let k_windows = x_t.len() / WINDOW_VALUES;
        for first in (0..k_windows).step_by(self.max_batch) {
            let rows = self.max_batch.min(k_windows - first);
            let windows = first..first + rows;
            let values = windows.start * WINDOW_VALUES..windows.end * WINDOW_VALUES;
            self.timesteps.clear();
            self.timesteps.resize(rows, t);
            self.x0.resize(rows * WINDOW_VALUES, 0.0);
            let input = DenoiserInput {
                x_t: &x_t[values.clone()],
                timesteps: &self.timesteps,
                context: contexts.rows(windows),
            };
            denoiser.denoise(&input, &mut self.x0)?;
            for (g, &p) in guided[values].iter_mut().zip(&self.x0) {
                *g = (f64::from(*g) + weight * f64::from(p)) as f32;
            }
        }
        Ok(())
    }
}
