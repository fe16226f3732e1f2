//! Helpers of this crate's unit tests: the tiny test model, a song, and ways to compare dances.

use std::path::PathBuf;
use std::sync::Arc;

use duodance_audio::{constants::SAMPLE_RATE, Decoder};
use duodance_inference::{FakeDenoiser, Model};
use duodance_motion::{Dance, MusicInfo, PlanarTransform};
use tokio_util::sync::CancellationToken;

use duodance_test_support::{wav_bytes, WavFormat};

use crate::engine::EngineConfig;
use crate::given::{GivenDance, GivenMotion, MotionPart};
use crate::job::{sample_dance, JobInput, ProgressFn};
use crate::models::ModelInfo;
use crate::request::{GenerateOptions, ResolvedRequest};

pub use duodance_test_support::repo_root;

/// The fixtures folder holding one model directory, `tiny-test`.
pub fn tiny_models_dir() -> PathBuf {
    duodance_test_support::fixtures().join("models")
}

pub fn engine_config(workers: usize, queue_capacity: usize) -> EngineConfig {
    EngineConfig {
        models_dir: tiny_models_dir(),
        default_model: None,
        workers,
        queue_capacity,
        intra_op_threads: 1,
        max_audio_s: 60.0,
        single_model: false,
        decoder: Decoder::InProcess,
    }
}

/// A 16-bit mono WAV at 15,360 Hz: a tone with a click every half second.
pub fn wav(seconds: f32) -> Vec<u8> {
    let n = (seconds * SAMPLE_RATE as f32) as usize;
    let samples: Vec<f32> = (0..n)
        .map(|i| {
            let t = i as f32 / SAMPLE_RATE as f32;
            let click = if i % (SAMPLE_RATE as usize / 2) < 200 { 0.5 } else { 0.0 };
            ((t * 440.0 * std::f32::consts::TAU).sin() * 0.3 + click) * 0.6
        })
        .collect();
    wav_bytes(WavFormat::S16, SAMPLE_RATE, 1, &samples)
}

pub fn no_progress() -> ProgressFn {
    Arc::new(|_| {})
}

/// The tiny test model's manifest, normaliser and skeleton, sampled with the fake denoiser.
pub struct FakeRun {
    pub model: Model,
    pub info: ModelInfo,
    /// Raw audio features of a 7 s song: 211 frames, three stitched windows.
    features: Vec<f32>,
}

impl FakeRun {
    pub fn new() -> Self {
        let model = Model::open(&tiny_models_dir().join("tiny-test")).unwrap();
        let info = ModelInfo::of("tiny-test", &model, true);
        let dims = model.manifest.features.dims;
        let features = (0..211 * dims).map(|i| (i as f32 * 0.37).sin()).collect();
        FakeRun { model, info, features }
    }

    pub fn resolve(&self, options: GenerateOptions, motion: &GivenMotion) -> ResolvedRequest {
        ResolvedRequest::resolve(std::slice::from_ref(&self.info), options, motion).unwrap()
    }

    /// The dance of `request` keeping `motion`, from the fake denoiser.
    pub fn dance(&self, request: &ResolvedRequest, motion: &GivenMotion) -> Dance {
        let mut denoiser = FakeDenoiser::new(self.model.manifest.features.dims);
        let job = JobInput {
            model: &self.model,
            audio: &[],
            request,
            motion,
            progress: &no_progress(),
            cancel: &CancellationToken::new(),
        };
        sample_dance(&mut denoiser, &self.features, MusicInfo::default(), &job).unwrap()
    }

    /// [`dance`](Self::dance) at 4 steps with `seed` and `prefix_s`.
    pub fn dance_with(&self, seed: u64, motion: &GivenMotion, prefix_s: Option<f32>) -> Dance {
        let options = GenerateOptions { seed, steps: Some(4), prefix_s, ..Default::default() };
        self.dance(&self.resolve(options, motion), motion)
    }
}

/// `dance` as a client would send it back: its JSON document, read.
pub fn given(dance: &Dance) -> GivenDance {
    let document = duodance_export::encode(dance, duodance_export::Format::Json, &Default::default()).unwrap();
    GivenDance::read(MotionPart::Lead, &document, 600.0).unwrap()
}

/// `dance` moved off the origin and turned, as a caller's own scene would have it: a given
/// motion comes back in this frame, not the sampler's canonical one.
pub fn elsewhere(dance: &Dance) -> Dance {
    let mut moved = dance.clone();
    let transform = PlanarTransform { angle: 1.3, tx: 4.0, tz: -2.5 };
    transform.apply_to_motion(&mut moved.lead);
    transform.apply_to_motion(&mut moved.follow);
    moved
}

pub fn farthest(a: &[[f32; 3]], b: &[[f32; 3]]) -> f32 {
    assert_eq!(a.len(), b.len());
    a.iter().zip(b).map(|(p, q)| (0..3).map(|k| (p[k] - q[k]).powi(2)).sum::<f32>().sqrt()).fold(0.0, f32::max)
}
