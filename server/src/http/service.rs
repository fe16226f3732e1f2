//! The one seam between the HTTP layer and the generation engine.
//!
//! Handlers see only [`DanceService`], never the ONNX-backed engine, so every route can be tested
//! with a fake service that needs no model, and the engine stays free of HTTP concerns.

use futures_util::future::BoxFuture;

use duodance_engine::{Engine, GenerateError, Generation, ModelInfo};
use duodance_motion::Dance;

/// A generation that has been admitted to the engine's queue.
pub struct SubmittedDance {
    /// Resolves when the generation ends; dropping it does not cancel (use the `CancellationToken`).
    pub dance: BoxFuture<'static, Result<Dance, GenerateError>>,
}

/// What the HTTP layer needs from a generation engine. Implementations must never block the
/// caller: `submit` queues and returns at once, refusing with `Overloaded` when the queue is full.
pub trait DanceService: Send + Sync + 'static {
    /// Every model served, for `GET /v1/models` and request resolution.
    fn models(&self) -> Vec<ModelInfo>;
    /// Queues `generation` (its request resolved against [`models`](Self::models)).
    fn submit(&self, generation: Generation) -> Result<SubmittedDance, GenerateError>;
    /// Generations waiting for a worker (not running).
    fn queue_depth(&self) -> usize;
    /// Generations running now.
    fn in_flight(&self) -> usize;
}

impl DanceService for Engine {
    fn models(&self) -> Vec<ModelInfo> {
        Engine::models(self).to_vec()
    }

    fn submit(&self, generation: Generation) -> Result<SubmittedDance, GenerateError> {
        let pending = Engine::submit(self, generation)?;
        Ok(SubmittedDance { dance: Box::pin(pending.wait()) })
    }

    fn queue_depth(&self) -> usize {
        Engine::queue_depth(self)
    }

    fn in_flight(&self) -> usize {
        Engine::in_flight(self)
    }
}

/// Starts the ONNX-backed engine `duodance serve` runs (loads and validates every model; off
/// the async threads, since loading reads and checks files).
pub async fn start_engine(config: &crate::config::ServeConfig) -> anyhow::Result<std::sync::Arc<dyn DanceService>> {
    let engine_config = config.engine_config()?;
    let engine = tokio::task::spawn_blocking(move || Engine::start(engine_config)).await??;
    Ok(std::sync::Arc::new(engine))
}
