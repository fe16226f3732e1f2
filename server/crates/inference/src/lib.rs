//! Inference: the model directory, the denoiser behind a small synchronous trait, and the DDIM
//! sampler that turns a song's audio features into one long pair motion.
//!
//! # Layout
//! - [`manifest`]: `manifest.json` (docs/contracts.md §4), checked at load;
//! - [`model`]: a model directory opened for sampling (manifest + skeleton + normaliser);
//! - [`denoiser`]: the [`Denoiser`] trait (the music's context once per request, then one step
//!   per DDIM step) and a deterministic fake for tests without a model;
//! - [`onnx`]: the ONNX Runtime backend — the only module that uses `ort`;
//! - [`schedule`]: DDIM step times and the update rule;
//! - [`noise`]: seeded Gaussian noise (production) behind a trait (fixtures in tests);
//! - [`windows`]: 5 s windows of a song and their audio;
//! - [`constraints`]: inpainting (prefix continuation, reactive follow) and EDGE stitching;
//! - [`sampler`]: the loop over steps, guidance, chunked batches, progress and cancellation;
//! - [`assemble`]: windows → one world motion with cross-faded overlaps;
//! - [`pool`]: dedicated worker threads with a bounded queue.

pub mod assemble;
pub mod constraints;
pub mod denoiser;
pub mod manifest;
pub mod model;
pub mod noise;
pub mod onnx;
pub mod pool;
pub mod sampler;
pub mod schedule;
pub mod windows;

pub use constraints::Constraints;
pub use denoiser::{AudioContext, ContextInput, ContextRows, DenoiseError, Denoiser, DenoiserInput, FakeDenoiser};
pub use manifest::{Manifest, ManifestError};
pub use model::{Model, ModelError, Normalizer};
pub use noise::{NoiseSource, SeededNoise};
pub use sampler::{sample_song, EarlyGuidance, SampleError, SampleOutput, SamplerSettings, StepHooks};
