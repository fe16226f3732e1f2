//! # DuoDance engine
//!
//! Everything of a generation between the upload's bytes and the [`Dance`](duodance_motion::Dance),
//! shared by `duodance generate` and the HTTP service:
//!
//! ```text
//! GenerateOptions ─▶ request::ResolvedRequest (model defaults, ranges, the model's schedule)
//!                           │            given::GivenMotion (a lead to keep, a dance to continue)
//!                           ▼                 │
//! upload bytes ─▶ Engine::submit ─▶ worker thread: job (decode → crop → features → sampler
//!                                   → motion decode → contact clean-up) ─▶ Pending ─▶ Dance
//! ```
//!
//! - [`request`]: what a caller may ask ([`GenerateOptions`]) and the one place that resolves it
//!   against a model ([`ResolvedRequest`]): every route, the CLI and the result cache key use it;
//! - [`given`]: dance documents given with a request, read and turned into sampler constraints;
//! - [`models`]: the model directories, the default, and what clients see of a model;
//! - [`engine`]: the loaded models and the worker pool ([`Engine`], [`Pending`]);
//! - [`job`]: one generation on a worker thread, and its progress events;
//! - [`error`]: [`GenerateError`], each variant with its stable error code;
//! - [`revision`]: the pipeline revision hashed into result keys.
//!
//! ONNX Runtime stays behind `duodance-inference`; this crate never names an `ort` type.

pub mod engine;
pub mod error;
pub mod given;
pub mod job;
pub mod models;
pub mod request;
pub mod revision;

#[cfg(test)]
mod testing;

pub use engine::{Engine, EngineConfig, Generation, Pending};
pub use error::GenerateError;
pub use given::{GivenDance, GivenMotion, MotionPart, DEFAULT_PREFIX_S, MAX_PREFIX_S};
pub use job::{Progress, ProgressFn, MAX_BATCH_ROWS};
pub use models::{find_model, ModelInfo};
pub use request::{GenerateOptions, ResolvedRequest, MAX_GUIDANCE, MAX_STEPS};
pub use revision::{PIPELINE_GOLDENS_SHA256, PIPELINE_REVISION};
/// Cooperative cancellation of a generation, checked by the sampler between steps (and
/// triggered by the HTTP layer on client disconnects and job cancels).
pub use tokio_util::sync::CancellationToken;
