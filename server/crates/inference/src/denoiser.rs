//! What the sampler needs from a model, in two halves (docs/contracts.md §4): the music's context
//! of a batch of windows (once per request), and one denoising step on a batch of windows given
//! their contexts (at every DDIM step).

use std::ops::Range;

use duodance_motion::representation::PAIR_DIMS;

use crate::manifest::WINDOW_FRAMES;

/// Values of one window's motion: `[150, 524]`.
pub const WINDOW_VALUES: usize = WINDOW_FRAMES * PAIR_DIMS;

/// The audio of `rows` windows, flat row-major buffers (the audio-context graph's inputs, §4).
#[derive(Debug, Clone, Copy)]
pub struct ContextInput<'a> {
    /// `[rows, 150, A]`, normalised audio features.
    pub audio: &'a [f32],
    /// `[rows]`: 1 = use the audio, 0 = unconditional (the model's learned null; the context is
    /// then the same whatever the audio).
    pub audio_mask: &'a [f32],
}

impl ContextInput<'_> {
    pub fn rows(&self) -> usize {
        self.audio_mask.len()
    }
}

/// The contexts of a run of windows: one buffer per context tensor of the model, each
/// `[rows, values]` row-major, f32 (for the default model, `audio_in` 150 × 128 and `audio_kv`
/// 4 blocks × 2 × 150 × 128 values: 675 KiB per window).
#[derive(Debug, Clone, PartialEq)]
pub struct AudioContext {
    /// Values per window of each tensor.
    values: Vec<usize>,
    tensors: Vec<Vec<f32>>,
}

impl AudioContext {
    /// No rows yet, tensors of `values` f32 per window each (at least one tensor, none empty).
    pub fn new(values: &[usize]) -> Self {
        Self::with_capacity(values, 0)
    }

    /// [`AudioContext::new`] with room for `rows` windows: a song's contexts are allocated once
    /// instead of growing (and being copied) chunk by chunk.
    pub fn with_capacity(values: &[usize], rows: usize) -> Self {
        assert!(!values.is_empty() && values.iter().all(|&v| v > 0), "context tensors must be non-empty: {values:?}");
        Self { values: values.to_vec(), tensors: values.iter().map(|v| Vec::with_capacity(rows * v)).collect() }
    }

    pub fn rows(&self) -> usize {
        self.tensors[0].len() / self.values[0]
    }

    /// Values per window of each tensor.
    pub fn values(&self) -> &[usize] {
        &self.values
    }

    /// Memory held, bytes.
    pub fn bytes(&self) -> usize {
        self.tensors.iter().map(|t| t.len() * std::mem::size_of::<f32>()).sum()
    }

    /// Appends whole rows: one slice per tensor, the same number of rows in each.
    pub fn extend(&mut self, tensors: &[&[f32]]) -> Result<(), DenoiseError> {
        let rows = tensors.first().map_or(0, |t| t.len() / self.values[0]);
        let fits =
            tensors.len() == self.values.len() && tensors.iter().zip(&self.values).all(|(t, &v)| t.len() == rows * v);
        if !fits {
            let got: Vec<usize> = tensors.iter().map(|t| t.len()).collect();
            return Err(DenoiseError::Shape(format!(
                "context tensors of {got:?} values are not whole rows of {:?}",
                self.values
            )));
        }
        for (buffer, values) in self.tensors.iter_mut().zip(tensors) {
            buffer.extend_from_slice(values);
        }
        Ok(())
    }

    /// Row 0 repeated `rows` times (the null context, shared by every window).
    pub fn repeat_first(&self, rows: usize) -> Self {
        let tensors = self.tensors.iter().zip(&self.values).map(|(t, &v)| t[..v].repeat(rows)).collect();
        Self { values: self.values.clone(), tensors }
    }

    /// The contexts of `rows`, borrowed (no copy).
    pub fn view(&self, rows: Range<usize>) -> ContextRows<'_> {
        let tensors = self.tensors.iter().zip(&self.values).map(|(t, &v)| &t[rows.start * v..rows.end * v]).collect();
        ContextRows { rows: rows.len(), tensors }
    }
}

/// The contexts of `rows` windows, one slice `[rows, values]` per context tensor.
#[derive(Debug, Clone)]
pub struct ContextRows<'a> {
    pub rows: usize,
    pub tensors: Vec<&'a [f32]>,
}

/// One denoising step on `rows` windows.
#[derive(Debug, Clone)]
pub struct DenoiserInput<'a> {
    /// x_t: `[rows, 150, 524]`, normalised noisy motion.
    pub x_t: &'a [f32],
    /// `[rows]`, diffusion step 0…999.
    pub timesteps: &'a [i64],
    /// Each row's context, from [`Denoiser::encode_audio`].
    pub context: ContextRows<'a>,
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

/// A synchronous denoiser. `&mut self`: ONNX Runtime sessions run one call at a time, so each
/// worker owns its own.
pub trait Denoiser: Send {
    /// Audio feature dims `A` the model expects.
    fn audio_dims(&self) -> usize;

    /// f32 values per window of each context tensor, in the order [`AudioContext`] holds them.
    fn context_values(&self) -> &[usize];

    /// Appends the contexts of `input.rows()` windows to `context` (made with
    /// [`Denoiser::context_values`]). Independent of x_t and the step: run once per request.
    fn encode_audio(&mut self, input: &ContextInput<'_>, context: &mut AudioContext) -> Result<(), DenoiseError>;

    /// Writes the predicted clean motion x0 `[rows, 150, 524]` (normalised) into `x0`.
    fn denoise(&mut self, input: &DenoiserInput<'_>, x0: &mut [f32]) -> Result<(), DenoiseError>;
}

/// Checks buffer lengths of a context call against its rows and `audio_dims`; every backend
/// calls it first.
pub fn check_context_input(input: &ContextInput<'_>, audio_dims: usize) -> Result<(), DenoiseError> {
    let (rows, want) = (input.rows(), input.rows() * WINDOW_FRAMES * audio_dims);
    if input.audio.len() != want {
        return Err(DenoiseError::Shape(format!(
            "audio has {} values, expected {want} for {rows} rows",
            input.audio.len()
        )));
    }
    Ok(())
}

/// Checks buffer lengths of a step against its rows and the model's `context_values`; every
/// backend calls it first.
pub fn check_input(input: &DenoiserInput<'_>, context_values: &[usize], x0_len: usize) -> Result<(), DenoiseError> {
    let rows = input.rows();
    let mut checks = vec![
        ("x_t".to_string(), input.x_t.len(), rows * WINDOW_VALUES),
        ("context rows".to_string(), input.context.rows, rows),
        ("context tensors".to_string(), input.context.tensors.len(), context_values.len()),
        ("x0".to_string(), x0_len, rows * WINDOW_VALUES),
    ];
    for (i, (tensor, values)) in input.context.tensors.iter().zip(context_values).enumerate() {
        checks.push((format!("context tensor {i}"), tensor.len(), rows * values));
    }
    for (name, got, want) in checks {
        if got != want {
            return Err(DenoiseError::Shape(format!("{name} has {got} values, expected {want} for {rows} rows")));
        }
    }
    Ok(())
}

/// A deterministic stand-in for a model, for tests that need none. Its context is one value per
/// frame, `mask · mean(audio of that frame)`, and each row's x0 is
/// `shrink · x_t + context of that frame + t / 1000`, so results depend on the noise, the audio,
/// the guidance mask and the step, and rows are independent of their batch.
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

    fn context_values(&self) -> &[usize] {
        &[WINDOW_FRAMES]
    }

    fn encode_audio(&mut self, input: &ContextInput<'_>, context: &mut AudioContext) -> Result<(), DenoiseError> {
        check_context_input(input, self.audio_dims)?;
        let a = self.audio_dims;
        let per_frame: Vec<f32> = (0..input.rows() * WINDOW_FRAMES)
            .map(|i| {
                input.audio_mask[i / WINDOW_FRAMES] * input.audio[i * a..][..a].iter().sum::<f32>() / a.max(1) as f32
            })
            .collect();
        context.extend(&[&per_frame])
    }

    fn denoise(&mut self, input: &DenoiserInput<'_>, x0: &mut [f32]) -> Result<(), DenoiseError> {
        check_input(input, self.context_values(), x0.len())?;
        for row in 0..input.rows() {
            let step_term = input.timesteps[row] as f32 / 1000.0;
            for frame in 0..WINDOW_FRAMES {
                let audio_term = input.context.tensors[0][row * WINDOW_FRAMES + frame];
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
        let mut context = AudioContext::new(fake.context_values());
        let bad_audio = ContextInput { audio: &[0.0; 3], audio_mask: &[1.0] };
        assert!(matches!(fake.encode_audio(&bad_audio, &mut context), Err(DenoiseError::Shape(_))));
        let audio = vec![1.0; WINDOW_FRAMES * 4];
        fake.encode_audio(&ContextInput { audio: &audio, audio_mask: &[1.0] }, &mut context).unwrap();
        let x_t = vec![0.0; WINDOW_VALUES];
        let mut x0 = vec![0.0; WINDOW_VALUES];
        let two_rows = DenoiserInput { x_t: &x_t, timesteps: &[1, 1], context: context.view(0..1) };
        assert!(matches!(fake.denoise(&two_rows, &mut x0), Err(DenoiseError::Shape(_))));
        let one_row = DenoiserInput { x_t: &x_t, timesteps: &[0], context: context.view(0..1) };
        fake.denoise(&one_row, &mut x0).unwrap();
        assert!(x0.iter().all(|&v| v == 1.0), "mask 1 × mean audio 1");
    }

    #[test]
    fn contexts_append_repeat_and_view_whole_rows() {
        let mut context = AudioContext::new(&[2, 3]);
        context.extend(&[&[1.0, 2.0, 3.0, 4.0], &[5.0, 6.0, 7.0, 8.0, 9.0, 10.0]]).unwrap();
        assert_eq!((context.rows(), context.bytes()), (2, 40));
        assert!(context.extend(&[&[1.0, 2.0], &[1.0]]).is_err(), "ragged rows");
        assert_eq!(context.view(1..2).tensors, [&[3.0, 4.0][..], &[8.0, 9.0, 10.0][..]]);
        let shared = context.repeat_first(3);
        assert_eq!(shared.rows(), 3);
        assert_eq!(shared.view(0..3).tensors[0], [1.0, 2.0, 1.0, 2.0, 1.0, 2.0]);
    }
}
