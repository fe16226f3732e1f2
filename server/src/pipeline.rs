//! The generation pipeline, shared by `duodance generate` and the HTTP service:
//! upload bytes → decode → features → sampler (worker pool) → motion decode → [`Dance`].
//!
//! INTERFACE FIRST (lead engineer): the types and signatures below are the contract between the
//! inference work (owner: inference) and the HTTP work (owner: http). The inference owner fills in
//! the bodies; changing a signature means telling the other side.

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use duodance_motion::Dance;

/// What a caller may choose per request. `None` = the model manifest's default.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct GenerateOptions {
    /// Model name (a directory under the models dir); `None` = the default model.
    pub model: Option<String>,
    /// RNG seed: same audio bytes + options + seed + model version ⇒ byte-identical output.
    pub seed: u64,
    /// DDIM steps (1…1000).
    pub steps: Option<u32>,
    /// Classifier-free guidance weight (0 = unconditional, 1 = conditional only).
    pub guidance: Option<f32>,
    /// DDIM eta (0 = deterministic given the initial noise).
    pub eta: Option<f32>,
    /// Use the audio from this second on (default 0).
    pub start_s: Option<f32>,
    /// Use at most this many seconds of audio (default: to the end, within the configured cap).
    pub duration_s: Option<f32>,
}

/// Progress of one generation, reported from the worker thread.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Progress {
    /// Audio decoded and features computed.
    FeaturesReady,
    /// Denoising step `step` of `of` finished (1-based).
    Denoising { step: u32, of: u32 },
    /// Motion decoded; the result is about to be returned.
    Done,
}

/// Called from a worker thread; must be cheap and must not block.
pub type ProgressFn = Arc<dyn Fn(Progress) + Send + Sync>;

/// Cooperative cancellation, checked by the sampler between steps.
#[derive(Debug, Clone, Default)]
pub struct CancelToken(Arc<AtomicBool>);

impl CancelToken {
    pub fn new() -> Self {
        Self::default()
    }
    pub fn cancel(&self) {
        self.0.store(true, Ordering::Relaxed);
    }
    pub fn is_canceled(&self) -> bool {
        self.0.load(Ordering::Relaxed)
    }
}

/// Engine configuration (a part of the server's clap config).
#[derive(Debug, Clone)]
pub struct EngineConfig {
    /// Directory holding one sub-directory per model (`manifest.json`, `denoiser.onnx`, …).
    pub models_dir: PathBuf,
    /// Name of the default model; `None` = the manifest marked default, else the only one.
    pub default_model: Option<String>,
    /// Dedicated worker threads running generations (never tokio workers).
    pub workers: usize,
    /// Generations waiting for a worker beyond which `submit` answers `Overloaded` at once.
    pub queue_capacity: usize,
    /// ONNX Runtime intra-op threads per session.
    pub intra_op_threads: usize,
    /// Longest audio accepted after decoding, seconds.
    pub max_audio_s: f32,
}

/// A model the engine serves, for `GET /v1/models` and cache keys.
#[derive(Debug, Clone, serde::Serialize)]
pub struct ModelInfo {
    pub name: String,
    pub version: String,
    pub description: String,
    pub feature_set: String,
    pub default: bool,
    pub steps: u32,
    pub eta: f32,
    pub guidance: f32,
}

/// Why a generation did not produce a dance. Every variant has a stable [`code`](Self::code)
/// that the HTTP layer maps to a status (in one place: `http/problem.rs`).
#[derive(Debug, thiserror::Error)]
pub enum GenerateError {
    /// The upload is not usable audio (empty, not audio, unsupported codec, too short, …).
    #[error(transparent)]
    Audio(#[from] duodance_audio::AudioError),
    #[error("invalid parameter `{name}`: {message}")]
    InvalidParameter { name: &'static str, message: String },
    #[error("unknown model `{0}`")]
    UnknownModel(String),
    /// The worker queue is full; retry later.
    #[error("all workers are busy and the queue is full")]
    Overloaded,
    #[error("the generation was canceled")]
    Canceled,
    /// A bug or a broken model; details are logged, not sent to clients.
    #[error("internal error: {0}")]
    Internal(String),
}

impl GenerateError {
    pub fn code(&self) -> &'static str {
        match self {
            GenerateError::Audio(e) => e.code(),
            GenerateError::InvalidParameter { .. } => "invalid_parameter",
            GenerateError::UnknownModel(_) => "model_not_found",
            GenerateError::Overloaded => "overloaded",
            GenerateError::Canceled => "canceled",
            GenerateError::Internal(_) => "internal",
        }
    }
}

// To be provided by the inference owner (signatures are the contract):
//
// pub struct Engine { .. }                       // cheap to share: wrap in Arc
// impl Engine {
//     /// Loads and validates every model under `models_dir`, starts the worker threads.
//     pub fn start(config: EngineConfig) -> anyhow::Result<Engine>;
//     pub fn models(&self) -> &[ModelInfo];
//     /// Resolves `None` to the default model.
//     pub fn model(&self, name: Option<&str>) -> Result<&ModelInfo, GenerateError>;
//     /// Queues a generation; `Err(Overloaded)` at once when the queue is full. Never blocks.
//     pub fn submit(&self, audio: Vec<u8>, options: GenerateOptions, progress: ProgressFn,
//                   cancel: CancelToken) -> Result<Pending, GenerateError>;
//     pub fn queue_depth(&self) -> usize;          // waiting, not running
//     pub fn in_flight(&self) -> usize;            // running now
// }
// pub struct Pending { .. }
// impl Pending {
//     pub fn queue_position(&self) -> usize;       // 0 = running or next
//     pub async fn wait(self) -> Result<Dance, GenerateError>;
//     pub fn wait_blocking(self) -> Result<Dance, GenerateError>;
// }
// Dropping a `Pending` does not cancel; cancel through the `CancelToken`.
