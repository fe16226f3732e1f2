//! The one seam between the HTTP layer and the generation engine.
//!
//! Handlers see only [`DanceService`], never the ONNX-backed engine, so every route can be tested
//! with a fake service that needs no model, and the engine stays free of HTTP concerns.

use futures_util::future::BoxFuture;

use crate::pipeline::{CancelToken, GenerateError, GenerateOptions, ModelInfo, ProgressFn};
use duodance_motion::Dance;

/// A generation that has been admitted to the engine's queue.
pub struct SubmittedDance {
    /// Generations ahead of this one when it was admitted (0 = running or next).
    pub queue_position: usize,
    /// Resolves when the generation ends; dropping it does not cancel (use the `CancelToken`).
    pub dance: BoxFuture<'static, Result<Dance, GenerateError>>,
}

/// What the HTTP layer needs from a generation engine. Implementations must never block the
/// caller: `submit` queues and returns at once, refusing with `Overloaded` when the queue is full.
pub trait DanceService: Send + Sync + 'static {
    /// Every model served, for `GET /v1/models`.
    fn models(&self) -> Vec<ModelInfo>;
    /// Resolves `None` to the default model; `UnknownModel` for a name not served.
    fn model(&self, name: Option<&str>) -> Result<ModelInfo, GenerateError>;
    /// Queues a generation of `audio` (the uploaded file's bytes, any container).
    fn submit(
        &self,
        audio: Vec<u8>,
        options: GenerateOptions,
        progress: ProgressFn,
        cancel: CancelToken,
    ) -> Result<SubmittedDance, GenerateError>;
    /// Generations waiting for a worker (not running).
    fn queue_depth(&self) -> usize;
    /// Generations running now.
    fn in_flight(&self) -> usize;
}

/// The engine `duodance serve` runs, as a [`DanceService`].
///
/// The ONNX-backed `pipeline::Engine` is being written (see the signatures at the end of
/// `pipeline.rs`); until it exists the service cannot generate, and says so at start instead of
/// answering every request with an error.
pub fn start_engine(config: &crate::config::ServeConfig) -> anyhow::Result<std::sync::Arc<dyn DanceService>> {
    anyhow::bail!(
        "the generation engine (pipeline::Engine) is not part of this build yet; models dir {}",
        config.models_dir.display()
    )
}
