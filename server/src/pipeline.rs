//! The generation pipeline, shared by `duodance generate` and the HTTP service:
//! upload bytes → decode → features → sampler (worker pool) → motion decode → [`Dance`].
//! A request may give motion to keep ([`GivenMotion`]: a lead to dance with, or a dance to
//! continue), read from dance documents and turned into the sampler's constraints.
//!
//! [`Engine`] owns the loaded models and the worker pool; the HTTP layer reaches it through the
//! small `http::service::DanceService` seam, the CLI calls it directly.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use anyhow::Context as _;
use duodance_audio::{constants::SAMPLE_RATE, Analysis, DecodeLimits, Decoder};
use duodance_error_code::ErrorCode;
use duodance_inference::manifest::Distillation;
use duodance_inference::onnx::{init_runtime, resolve_library, SessionThreads};
use duodance_inference::pool::{PoolError, Ticket, WorkerPool};
use duodance_inference::{
    sample_song, Constraints, Denoiser, Model, SampleError, SamplerSettings, SeededNoise, StepHooks,
};
use duodance_motion::representation::{decode_dancer, encode_dancer, RotationSource, DANCER_DIMS, PAIR_DIMS};
use duodance_motion::skeleton::FPS;
use duodance_motion::{Dance, EarlyGuidance, GenerationInfo, MusicInfo, PlanarTransform};
use sha2::{Digest, Sha256};
use tokio::sync::oneshot;

/// What a caller may choose per request. `None` = the model manifest's default.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct GenerateOptions {
    /// Model name (a directory under the models dir); `None` = the default model.
    pub model: Option<String>,
    /// RNG seed: same audio bytes + options + seed + model version ⇒ byte-identical output.
    pub seed: u64,
    /// DDIM steps (1…1000).
    pub steps: Option<u32>,
    /// Classifier-free guidance weight (0 = unconditional, 1 = conditional only), one weight for
    /// every step; `None` = the model's schedule (its guidance, and its early guidance if any).
    pub guidance: Option<f32>,
    /// DDIM eta (0 = deterministic given the initial noise).
    pub eta: Option<f32>,
    /// Use the audio from this second on (default 0).
    pub start_s: Option<f32>,
    /// Use at most this many seconds of audio (default: to the end, within the configured cap).
    pub duration_s: Option<f32>,
    /// Seconds at the end of the given prefix dance that become the new dance's first frames
    /// (default [`DEFAULT_PREFIX_S`], at most [`MAX_PREFIX_S`]); only with a prefix.
    pub prefix_s: Option<f32>,
    /// Contact clean-up of the generated dancers (`duodance_motion::cleanup`): partners pushed
    /// apart, feet on the floor and locked while planted. `None` = on; `Some(false)` gives the
    /// sampler's raw motion.
    #[serde(default)]
    pub cleanup: Option<bool>,
}

/// Revision of what the pipeline makes of a request: decoding, features, sampler, clean-up and
/// encoders. Hashed into every result key, so a change that alters the dance for the same
/// request is never answered from results the old code stored.
///
/// The golden fixtures (`tests/fixtures/`: the Python reference's features and sampler outputs,
/// the tiny test model, the motion fixtures) are the outputs both sides are pinned to; they change
/// whenever the pipeline's output does. `server/tests/pipeline_revision.rs` fails while their
/// sha256 differs from [`PIPELINE_GOLDENS_SHA256`]: bump the revision and record the new sum.
/// A Rust-only change to the output (the clean-up, an encoder) bumps it by hand.
pub const PIPELINE_REVISION: u32 = 3;
/// sha256 of the golden fixtures at [`PIPELINE_REVISION`] (how it is computed:
/// `server/tests/pipeline_revision.rs`).
pub const PIPELINE_GOLDENS_SHA256: &str = "ea1c4d6d042fd53967e6465b01919de8cc75d0093a25a28d725a4859550fb3f4";

/// Seconds of a prefix dance kept when the request names none.
pub const DEFAULT_PREFIX_S: f32 = 1.0;
/// Longest prefix: one sampler window (150 frames, docs/contracts.md §5).
pub const MAX_PREFIX_S: f32 = 5.0;

/// Which part of a request a dance document came in; names it in errors.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MotionPart {
    Lead,
    Prefix,
}

impl MotionPart {
    pub fn name(self) -> &'static str {
        match self {
            MotionPart::Lead => "lead",
            MotionPart::Prefix => "prefix",
        }
    }
}

impl std::fmt::Display for MotionPart {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// A dance document given with a request, read and checked.
#[derive(Debug, Clone)]
pub struct GivenDance {
    pub dance: Dance,
    /// sha256 (hex) of the document's bytes: what result keys hash, as they hash the audio's.
    pub sha256: String,
}

impl GivenDance {
    /// Reads the JSON dance document sent as `part`. It may be at most as long as the longest
    /// song (`max_audio_s`): a longer lead could never be used. Parsing a long dance takes a
    /// while (about 40 MB for 10 minutes): call this off the async threads.
    pub fn read(part: MotionPart, bytes: &[u8], max_audio_s: f32) -> Result<Self, GenerateError> {
        let dance = duodance_export::read_json(bytes, max_motion_frames(max_audio_s))
            .map_err(|error| GenerateError::InvalidMotion { part, error })?;
        Ok(GivenDance { dance, sha256: hex::encode(Sha256::digest(bytes)) })
    }
}

/// Frames of the longest accepted song, `1 + floor(30 · max_audio_s)` (docs/contracts.md §1).
fn max_motion_frames(max_audio_s: f32) -> usize {
    (f64::from(max_audio_s) * f64::from(FPS)).floor() as usize + 1
}

/// Motion the new dance must keep (inpainting, docs/contracts.md §5). At most one of the two:
/// a prefix already fixes its frames' lead.
#[derive(Debug, Clone, Default)]
pub struct GivenMotion {
    /// Reactive mode: this dance's lead is kept from the new dance's first frame on (as far as
    /// it lasts); only the follow is generated.
    pub lead: Option<GivenDance>,
    /// Continuation: this dance's last `prefix_s` seconds (both dancers) become the new
    /// dance's first frames.
    pub prefix: Option<GivenDance>,
}

impl GivenMotion {
    /// The `prefix_s` a request means: the default with a prefix, refused without one or with
    /// a lead as well. Requests are resolved with this before hashing, so equal requests that
    /// are written differently share one result.
    pub fn resolve_prefix_s(&self, prefix_s: Option<f32>) -> Result<Option<f32>, GenerateError> {
        let invalid = |name: &'static str, message: String| GenerateError::InvalidParameter { name, message };
        if self.lead.is_some() && self.prefix.is_some() {
            return Err(invalid(
                "prefix",
                "cannot be combined with `lead` (a prefix already fixes its frames' lead)".into(),
            ));
        }
        match (&self.prefix, prefix_s) {
            (None, None) => Ok(None),
            (None, Some(_)) => Err(invalid("prefix_s", "applies only with a `prefix` dance".into())),
            (Some(_), requested) => {
                let seconds = requested.unwrap_or(DEFAULT_PREFIX_S);
                if !(seconds.is_finite() && seconds > 0.0 && seconds <= MAX_PREFIX_S) {
                    return Err(invalid(
                        "prefix_s",
                        format!("{seconds} is not a duration in (0, {MAX_PREFIX_S}] seconds"),
                    ));
                }
                Ok(Some(seconds))
            }
        }
    }

    /// The sampler's constraints, each canonical at its first frame: the song starts canonical
    /// (window 0 is the world frame, docs/contracts.md §5), so a given motion is moved to start
    /// there, its lead at x = z = 0 facing +Z. `prefix_frames` ≤ the prefix dance's frames.
    fn constraints(&self, prefix_frames: usize) -> Constraints {
        let lead = self.lead.as_ref().map(|given| canonical_at_first_frame(encode_dancer(&given.dance.lead)));
        let prefix = self.prefix.as_ref().map(|given| {
            let dance = &given.dance;
            let (lead, follow) = (encode_dancer(&dance.lead), encode_dancer(&dance.follow));
            let mut pair = Vec::with_capacity(prefix_frames * PAIR_DIMS);
            for frame in dance.frame_count() - prefix_frames..dance.frame_count() {
                let values = frame * DANCER_DIMS..(frame + 1) * DANCER_DIMS;
                pair.extend_from_slice(&lead[values.clone()]);
                pair.extend_from_slice(&follow[values]);
            }
            canonical_at_first_frame(pair)
        });
        Constraints { prefix, lead }
    }
}

/// `frames` (whole 262-value dancer frames, lead first) moved by the canonical transform of
/// their first frame (docs/contracts.md §3).
fn canonical_at_first_frame(mut frames: Vec<f32>) -> Vec<f32> {
    PlanarTransform::canonical_of_frame(&frames[..DANCER_DIMS]).apply_to_frames(&mut frames);
    frames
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

/// Cooperative cancellation of a generation, checked by the sampler between steps (and awaited
/// by the HTTP layer, whose client disconnects and job cancels trigger it).
pub use tokio_util::sync::CancellationToken;

/// Engine configuration (a part of the server's clap config).
#[derive(Debug, Clone)]
pub struct EngineConfig {
    /// Directory holding one sub-directory per model (`manifest.json`, `audio_context.onnx`, `denoiser.onnx`, …).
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
    /// Serve only the default model (`default_model`, else the one its manifest marks): a one-shot
    /// `duodance generate` then opens one model's sessions instead of every model's (each ONNX
    /// Runtime session costs a fixed start-up time).
    pub single_model: bool,
    /// Where uploads are decoded: in a bounded child process for the service (a hostile file can
    /// then cost only its own request), in process for tests and the command line.
    pub decoder: Decoder,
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
    /// The default schedule's weight for the first steps (manifest `sampler.early_guidance`).
    pub early_guidance: Option<EarlyGuidance>,
    /// A guidance-distilled model's teacher schedule (manifest `training.distillation`): what its
    /// guidance 1 reproduces, in one row per window and step instead of two.
    pub distillation: Option<Distillation>,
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
    /// A given dance document (`lead` or `prefix`) that cannot be used.
    #[error("invalid motion `{part}`: {error}")]
    InvalidMotion { part: MotionPart, error: duodance_export::ReadError },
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
    pub fn code(&self) -> ErrorCode {
        match self {
            GenerateError::Audio(e) => e.code(),
            GenerateError::InvalidParameter { .. } => ErrorCode::InvalidParameter,
            GenerateError::InvalidMotion { error, .. } => error.code(),
            GenerateError::UnknownModel(_) => ErrorCode::ModelNotFound,
            GenerateError::Overloaded => ErrorCode::Overloaded,
            GenerateError::Canceled => ErrorCode::Canceled,
            GenerateError::Internal(_) => ErrorCode::Internal,
        }
    }
}

/// Most windows per denoiser call: bounds the batch buffers (`rows × 150 × 524` f32, 0.3 MB per
/// row, and as many copies of the null audio context: 675 KiB per row for the default model)
/// while keeping calls large enough to use the cores well.
pub const MAX_BATCH_ROWS: usize = 16;
/// Largest accepted guidance weight: beyond this, x0 extrapolates far outside the data.
pub const MAX_GUIDANCE: f32 = 20.0;

/// The generation engine: every model loaded and validated at start, and worker threads that
/// each own one ONNX Runtime session per model (`Session::run` takes `&mut self`). Cheap to
/// share behind an `Arc`; dropping it finishes accepted work and joins the workers.
pub struct Engine {
    models: Vec<ModelInfo>,
    loaded: BTreeMap<String, Arc<Model>>,
    default_model: String,
    pool: WorkerPool<WorkerState>,
    max_audio_s: f32,
}

/// What one worker thread owns: a denoiser per model name, and how it decodes uploads.
struct WorkerState {
    denoisers: BTreeMap<String, Box<dyn Denoiser>>,
    decoder: Decoder,
}

impl Engine {
    /// Loads and validates every model under `models_dir`, starts the worker threads. ONNX
    /// Runtime comes from `$ORT_DYLIB_PATH`, else `.ort/libonnxruntime.so`.
    pub fn start(config: EngineConfig) -> anyhow::Result<Engine> {
        Self::start_with_onnxruntime(config, None)
    }

    /// [`Engine::start`] with an explicit ONNX Runtime library path.
    pub fn start_with_onnxruntime(config: EngineConfig, onnxruntime: Option<&Path>) -> anyhow::Result<Engine> {
        anyhow::ensure!(config.workers >= 1, "at least one worker is needed (got {})", config.workers);
        let mut loaded = load_models(&config.models_dir)?;
        let default_model = choose_default(&loaded, config.default_model.as_deref())?;
        if config.single_model {
            loaded.retain(|name, _| *name == default_model);
        }
        let environment = init_runtime(&resolve_library(onnxruntime))?;
        let mut states = Vec::with_capacity(config.workers);
        for _ in 0..config.workers {
            let mut denoisers: BTreeMap<String, Box<dyn Denoiser>> = BTreeMap::new();
            for (name, model) in &loaded {
                let denoiser = model
                    .open_denoiser(environment, SessionThreads::for_pool(config.workers, config.intra_op_threads))?;
                denoisers.insert(name.clone(), Box::new(denoiser));
            }
            states.push(WorkerState { denoisers, decoder: config.decoder.clone() });
        }
        let pool = WorkerPool::start(states, config.queue_capacity, "generate").context("starting worker threads")?;
        let models = loaded.iter().map(|(name, model)| model_info(name, model, *name == default_model)).collect();
        tracing::info!(models = ?loaded.keys().collect::<Vec<_>>(), default = %default_model, workers = config.workers, "engine started");
        Ok(Engine { models, loaded, default_model, pool, max_audio_s: config.max_audio_s })
    }

    pub fn models(&self) -> &[ModelInfo] {
        &self.models
    }

    /// Resolves `None` to the default model.
    pub fn model(&self, name: Option<&str>) -> Result<&ModelInfo, GenerateError> {
        let name = name.unwrap_or(&self.default_model);
        self.models.iter().find(|m| m.name == name).ok_or_else(|| GenerateError::UnknownModel(name.to_string()))
    }

    /// Queues a generation of `audio` that keeps `motion`; `Err(Overloaded)` at once when the
    /// queue is full. Never blocks.
    pub fn submit(
        &self,
        audio: Vec<u8>,
        options: GenerateOptions,
        motion: GivenMotion,
        progress: ProgressFn,
        cancel: CancellationToken,
    ) -> Result<Pending, GenerateError> {
        let info = self.model(options.model.as_deref())?;
        let model = self.loaded[&info.name].clone();
        let request = Request::resolve(info, &model, options, &motion, self.max_audio_s)?;
        let (reply, receiver) = oneshot::channel();
        let job = Box::new(move |state: &mut WorkerState| {
            let result = if cancel.is_cancelled() {
                Err(GenerateError::Canceled)
            } else {
                generate(state, &model, &audio, &request, &motion, &progress, &cancel)
            };
            // The caller may have stopped waiting; nothing to do then.
            let _ = reply.send(result);
        });
        match self.pool.try_submit(job) {
            Ok(ticket) => Ok(Pending { receiver, ticket }),
            Err(PoolError::Full) => Err(GenerateError::Overloaded),
            Err(PoolError::ShutDown) => Err(GenerateError::Internal("the engine is shutting down".into())),
        }
    }

    /// Generations waiting for a worker, not running.
    pub fn queue_depth(&self) -> usize {
        self.pool.queue_depth()
    }

    /// Generations running now.
    pub fn in_flight(&self) -> usize {
        self.pool.in_flight()
    }
}

/// A queued or running generation. Dropping a `Pending` does not cancel; cancel through the
/// [`CancellationToken`].
pub struct Pending {
    receiver: oneshot::Receiver<Result<Dance, GenerateError>>,
    ticket: Ticket,
}

impl Pending {
    /// Generations ahead of this one that have not started; 0 = running or next.
    pub fn queue_position(&self) -> usize {
        self.ticket.queue_position()
    }

    pub async fn wait(self) -> Result<Dance, GenerateError> {
        self.receiver.await.unwrap_or_else(|_| Err(worker_lost()))
    }

    /// Blocks the calling thread (not for use on an async runtime thread).
    pub fn wait_blocking(self) -> Result<Dance, GenerateError> {
        self.receiver.blocking_recv().unwrap_or_else(|_| Err(worker_lost()))
    }
}

fn worker_lost() -> GenerateError {
    GenerateError::Internal("the worker stopped before finishing (see the server log)".into())
}

/// Every sub-directory of `models_dir` with a `manifest.json`, opened and validated, by
/// directory name (the name clients use).
fn load_models(models_dir: &Path) -> anyhow::Result<BTreeMap<String, Arc<Model>>> {
    let entries = std::fs::read_dir(models_dir)
        .with_context(|| format!("cannot read the models directory {}", models_dir.display()))?;
    let mut loaded = BTreeMap::new();
    for entry in entries {
        let dir = entry?.path();
        if !dir.join(duodance_inference::model::MANIFEST_FILE).is_file() {
            continue;
        }
        let name = dir.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        let model = Model::open(&dir)?;
        loaded.insert(name, Arc::new(model));
    }
    anyhow::ensure!(!loaded.is_empty(), "no model (a directory with manifest.json) under {}", models_dir.display());
    Ok(loaded)
}

/// The configured default, else the one model whose manifest says `"default": true`, else the
/// only model.
fn choose_default(loaded: &BTreeMap<String, Arc<Model>>, configured: Option<&str>) -> anyhow::Result<String> {
    if let Some(name) = configured {
        anyhow::ensure!(
            loaded.contains_key(name),
            "the default model `{name}` is not among {:?}",
            loaded.keys().collect::<Vec<_>>()
        );
        return Ok(name.to_string());
    }
    let marked: Vec<&String> = loaded.iter().filter(|(_, m)| m.manifest.default).map(|(n, _)| n).collect();
    match (marked.as_slice(), loaded.len()) {
        ([one], _) => Ok((*one).clone()),
        ([], 1) => Ok(loaded.keys().next().cloned().unwrap_or_default()),
        _ => anyhow::bail!(
            "cannot choose a default among {:?}: configure one, or mark exactly one manifest `\"default\": true`",
            loaded.keys().collect::<Vec<_>>()
        ),
    }
}

fn model_info(name: &str, model: &Model, default: bool) -> ModelInfo {
    let m = &model.manifest;
    ModelInfo {
        name: name.to_string(),
        version: m.version.clone(),
        description: m.description.clone(),
        feature_set: m.features.set.clone(),
        default,
        steps: m.sampler.steps,
        eta: m.sampler.eta,
        guidance: m.sampler.guidance,
        early_guidance: m.sampler.early_guidance,
        distillation: m.training.distillation,
    }
}

/// A request with every option resolved and checked, so the worker only fails on the audio.
struct Request {
    model_name: String,
    seed: u64,
    settings: SamplerSettings,
    start_s: f32,
    duration_s: Option<f32>,
    max_audio_s: f32,
    /// Frames of the prefix dance kept (0 without one): `round(30 · prefix_s)`, at least 1, at
    /// most the prefix dance's length.
    prefix_frames: usize,
    cleanup: bool,
}

impl Request {
    fn resolve(
        info: &ModelInfo,
        model: &Model,
        options: GenerateOptions,
        motion: &GivenMotion,
        max_audio_s: f32,
    ) -> Result<Self, GenerateError> {
        let invalid = |name: &'static str, message: String| GenerateError::InvalidParameter { name, message };
        let train_steps = model.manifest.diffusion.train_steps as u32;
        let steps = options.steps.unwrap_or(info.steps);
        if !(1..=train_steps).contains(&steps) {
            return Err(invalid("steps", format!("{steps} is not in 1…{train_steps}")));
        }
        // A request's guidance is one weight for every step; without one, the model's schedule.
        let (guidance, early_guidance) = match options.guidance {
            Some(guidance) => (guidance, None),
            None => (info.guidance, info.early_guidance),
        };
        if !(guidance.is_finite() && (0.0..=MAX_GUIDANCE).contains(&guidance)) {
            return Err(invalid("guidance", format!("{guidance} is not in 0…{MAX_GUIDANCE}")));
        }
        let eta = options.eta.unwrap_or(info.eta);
        if !(0.0..=1.0).contains(&eta) {
            return Err(invalid("eta", format!("{eta} is not in 0…1")));
        }
        let start_s = options.start_s.unwrap_or(0.0);
        if !(start_s.is_finite() && start_s >= 0.0) {
            return Err(invalid("start_s", format!("{start_s} is not a time ≥ 0")));
        }
        if let Some(d) = options.duration_s {
            if !(d.is_finite() && d > 0.0) {
                return Err(invalid("duration_s", format!("{d} is not a duration > 0")));
            }
        }
        let prefix_s = motion.resolve_prefix_s(options.prefix_s)?;
        let prefix_frames = match (prefix_s, &motion.prefix) {
            (Some(seconds), Some(prefix)) => {
                ((seconds * FPS as f32).round() as usize).max(1).min(prefix.dance.frame_count())
            }
            _ => 0,
        };
        Ok(Request {
            model_name: info.name.clone(),
            seed: options.seed,
            settings: SamplerSettings { steps, guidance, early_guidance, eta, max_batch: MAX_BATCH_ROWS },
            start_s,
            duration_s: options.duration_s,
            max_audio_s,
            prefix_frames,
            cleanup: options.cleanup.unwrap_or(true),
        })
    }
}

/// One generation, on a worker thread: decode → crop → features → [`sample_dance`].
#[allow(clippy::too_many_arguments)]
fn generate(
    state: &mut WorkerState,
    model: &Model,
    audio: &[u8],
    request: &Request,
    motion: &GivenMotion,
    progress: &ProgressFn,
    cancel: &CancellationToken,
) -> Result<Dance, GenerateError> {
    let limits = DecodeLimits { max_duration_s: request.max_audio_s, ..DecodeLimits::default() };
    let decoded = state.decoder.decode(audio, &limits)?;
    let samples = crop(&decoded.samples_15360, request)?;
    let analysis = Analysis::new(samples);
    let features = analysis.features(&model.feature_set);
    let beats = analysis.beats();
    progress(Progress::FeaturesReady);
    let music = MusicInfo {
        tempo_bpm: beats.tempo_bpm as f32,
        beats_s: beats.beats_s.iter().map(|&b| b as f32).collect(),
        duration_s: samples.len() as f32 / SAMPLE_RATE as f32,
    };

    let denoiser = state
        .denoisers
        .get_mut(&request.model_name)
        .ok_or_else(|| GenerateError::Internal(format!("worker has no session for `{}`", request.model_name)))?;
    let mut dance = Dance {
        warnings: decoded.warnings,
        ..sample_dance(denoiser.as_mut(), model, &features.data, music, request, motion, progress, cancel)?
    };
    if request.cleanup {
        duodance_motion::cleanup::clean(&mut dance, motion.lead.is_some(), request.prefix_frames);
    }
    progress(Progress::Done);
    Ok(dance)
}

/// Audio features (raw `[F, A]`) → the dance: the sampler with the given motion kept, then
/// both dancers decoded. Everything of a generation after the audio front end, on any
/// [`Denoiser`].
#[allow(clippy::too_many_arguments)]
fn sample_dance(
    denoiser: &mut dyn Denoiser,
    model: &Model,
    features: &[f32],
    music: MusicInfo,
    request: &Request,
    motion: &GivenMotion,
    progress: &ProgressFn,
    cancel: &CancellationToken,
) -> Result<Dance, GenerateError> {
    let on_step = |step, of| progress(Progress::Denoising { step, of });
    let is_canceled = || cancel.is_cancelled();
    let output = sample_song(
        denoiser,
        features,
        &model.normalizer,
        &model.manifest.diffusion.alphas_cumprod,
        &request.settings,
        &motion.constraints(request.prefix_frames),
        &mut SeededNoise::new(request.seed),
        &StepHooks { on_step: &on_step, is_canceled: &is_canceled },
    )
    .map_err(|e| match e {
        SampleError::Canceled => GenerateError::Canceled,
        other => GenerateError::Internal(other.to_string()),
    })?;

    let decode = |offset: usize, skeleton| {
        decode_dancer(&output.motion, PAIR_DIMS, offset, skeleton, RotationSource::default())
            .map_err(|e| GenerateError::Internal(format!("decoding the motion: {e}")))
    };
    Ok(Dance {
        fps: model.manifest.motion.fps as f32,
        lead: decode(0, &model.skeleton.lead)?,
        follow: decode(DANCER_DIMS, &model.skeleton.follow)?,
        music,
        generation: GenerationInfo {
            model: request.model_name.clone(),
            model_version: model.manifest.version.clone(),
            seed: request.seed,
            steps: request.settings.steps,
            eta: request.settings.eta,
            guidance: request.settings.guidance,
            early_guidance: request.settings.early_guidance,
            cleanup: None,
        },
        warnings: Vec::new(),
    })
}

/// The samples of `[start_s, start_s + duration_s)`; at least one second must remain.
fn crop<'a>(samples: &'a [f32], request: &Request) -> Result<&'a [f32], GenerateError> {
    let rate = SAMPLE_RATE as f64;
    // In f64 and compared before converting, so any finite time (1e15 s included) is a clean
    // error rather than an index past the song.
    let start_sample = (f64::from(request.start_s) * rate).round();
    let start = if start_sample < samples.len() as f64 { start_sample as usize } else { samples.len() };
    let end = request
        .duration_s
        .map_or(samples.len() as f64, |d| start as f64 + (f64::from(d) * rate).round())
        .min(samples.len() as f64) as usize;
    if end.saturating_sub(start) < SAMPLE_RATE as usize {
        return Err(GenerateError::InvalidParameter {
            name: if start >= samples.len() { "start_s" } else { "duration_s" },
            message: format!(
                "less than 1 s of audio from {:.2} s (the song lasts {:.2} s)",
                request.start_s,
                samples.len() as f64 / rate
            ),
        });
    }
    Ok(&samples[start..end])
}

#[cfg(test)]
mod tests {
    use super::*;
    use duodance_inference::FakeDenoiser;
    use duodance_motion::DancerMotion;

    fn tiny_models_dir() -> PathBuf {
        // The fixtures folder holds one model directory, tiny-test.
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/fixtures/models")
    }

    fn config(workers: usize, queue_capacity: usize) -> EngineConfig {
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
    fn wav(seconds: f32) -> Vec<u8> {
        let n = (seconds * SAMPLE_RATE as f32) as usize;
        let samples: Vec<i16> = (0..n)
            .map(|i| {
                let t = i as f32 / SAMPLE_RATE as f32;
                let click = if i % (SAMPLE_RATE as usize / 2) < 200 { 0.5 } else { 0.0 };
                (((t * 440.0 * std::f32::consts::TAU).sin() * 0.3 + click) * 20000.0) as i16
            })
            .collect();
        let data_len = (samples.len() * 2) as u32;
        let mut out = Vec::new();
        out.extend_from_slice(b"RIFF");
        out.extend_from_slice(&(36 + data_len).to_le_bytes());
        out.extend_from_slice(b"WAVEfmt ");
        out.extend_from_slice(&16u32.to_le_bytes());
        out.extend_from_slice(&1u16.to_le_bytes());
        out.extend_from_slice(&1u16.to_le_bytes());
        out.extend_from_slice(&SAMPLE_RATE.to_le_bytes());
        out.extend_from_slice(&(SAMPLE_RATE * 2).to_le_bytes());
        out.extend_from_slice(&2u16.to_le_bytes());
        out.extend_from_slice(&16u16.to_le_bytes());
        out.extend_from_slice(b"data");
        out.extend_from_slice(&data_len.to_le_bytes());
        samples.iter().for_each(|s| out.extend_from_slice(&s.to_le_bytes()));
        out
    }

    fn no_progress() -> ProgressFn {
        Arc::new(|_| {})
    }

    #[test]
    fn generates_a_deterministic_dance_of_the_song_length() {
        let engine = Engine::start(config(1, 2)).unwrap();
        assert_eq!(engine.model(None).unwrap().name, "tiny-test");
        let options = GenerateOptions { seed: 5, steps: Some(3), ..Default::default() };
        let steps_seen = Arc::new(std::sync::Mutex::new(Vec::new()));
        let seen = steps_seen.clone();
        let progress: ProgressFn = Arc::new(move |p| seen.lock().unwrap().push(p));
        let audio = wav(6.0);
        let a = engine
            .submit(audio.clone(), options.clone(), GivenMotion::default(), progress, CancellationToken::new())
            .unwrap()
            .wait_blocking()
            .unwrap();
        let b = engine
            .submit(audio.clone(), options.clone(), GivenMotion::default(), no_progress(), CancellationToken::new())
            .unwrap()
            .wait_blocking()
            .unwrap();
        let other_seed = GenerateOptions { seed: 6, ..options };
        let c = engine
            .submit(audio, other_seed, GivenMotion::default(), no_progress(), CancellationToken::new())
            .unwrap()
            .wait_blocking()
            .unwrap();
        // 6 s at 15,360 Hz = 92,160 samples → 1 + 92160 / 512 = 181 frames.
        assert_eq!(a.frame_count(), 181);
        assert_eq!(a.lead.positions.len(), 181 * 22);
        assert_eq!(serde_json::to_vec(&a).unwrap(), serde_json::to_vec(&b).unwrap());
        assert_ne!(a.lead.positions, c.lead.positions);
        assert_eq!(a.generation.steps, 3);
        let seen = steps_seen.lock().unwrap();
        assert_eq!(seen.first(), Some(&Progress::FeaturesReady));
        assert!(seen.contains(&Progress::Denoising { step: 3, of: 3 }));
        assert_eq!(seen.last(), Some(&Progress::Done));
    }

    #[test]
    fn bad_requests_fail_before_queueing_and_cancellation_is_reported() {
        let engine = Engine::start(config(1, 1)).unwrap();
        let submit = |options: GenerateOptions, cancel: CancellationToken| {
            engine.submit(wav(2.0), options, GivenMotion::default(), no_progress(), cancel)
        };
        let unknown = GenerateOptions { model: Some("nope".into()), ..Default::default() };
        assert!(matches!(submit(unknown, CancellationToken::new()), Err(GenerateError::UnknownModel(_))));
        for bad in [
            GenerateOptions { steps: Some(0), ..Default::default() },
            GenerateOptions { guidance: Some(f32::NAN), ..Default::default() },
            GenerateOptions { eta: Some(2.0), ..Default::default() },
            GenerateOptions { start_s: Some(-1.0), ..Default::default() },
        ] {
            assert_eq!(
                submit(bad, CancellationToken::new()).err().map(|e| e.code()),
                Some(ErrorCode::InvalidParameter)
            );
        }
        // Finite times far past the song (1.3e15 s once indexed past the samples and panicked).
        for (start_s, duration_s) in
            [(1.5, None), (1.3e15, None), (f32::MAX, None), (0.0, Some(0.5)), (0.5, Some(f32::MAX))]
        {
            let options = GenerateOptions { start_s: Some(start_s), duration_s, ..Default::default() };
            let result = submit(options, CancellationToken::new()).unwrap().wait_blocking();
            if duration_s == Some(f32::MAX) {
                assert!(result.is_ok(), "start {start_s}, duration {duration_s:?}: {result:?}");
            } else {
                assert!(
                    matches!(result, Err(GenerateError::InvalidParameter { name: "start_s" | "duration_s", .. })),
                    "start {start_s}, duration {duration_s:?}: {result:?}"
                );
            }
        }
        let canceled = CancellationToken::new();
        canceled.cancel();
        assert!(matches!(
            submit(GenerateOptions::default(), canceled).unwrap().wait_blocking(),
            Err(GenerateError::Canceled)
        ));
        let garbage = engine.submit(
            b"not audio at all".to_vec(),
            GenerateOptions::default(),
            GivenMotion::default(),
            no_progress(),
            CancellationToken::new(),
        );
        assert_eq!(garbage.unwrap().wait_blocking().err().map(|e| e.code()), Some(ErrorCode::NotAudio));
    }

    /// The tiny test model's manifest, normaliser and skeleton, sampled with the fake denoiser.
    struct FakeRun {
        model: Model,
        info: ModelInfo,
        /// Raw audio features of a 7 s song: 211 frames, three stitched windows.
        features: Vec<f32>,
    }

    impl FakeRun {
        fn new() -> Self {
            let model = Model::open(&tiny_models_dir().join("tiny-test")).unwrap();
            let info = model_info("tiny-test", &model, true);
            let dims = model.manifest.features.dims;
            let features = (0..211 * dims).map(|i| (i as f32 * 0.37).sin()).collect();
            FakeRun { model, info, features }
        }

        fn dance(&self, seed: u64, motion: &GivenMotion, prefix_s: Option<f32>) -> Dance {
            let options = GenerateOptions { seed, steps: Some(4), prefix_s, ..Default::default() };
            let request = Request::resolve(&self.info, &self.model, options, motion, 600.0).unwrap();
            let mut denoiser = FakeDenoiser::new(self.model.manifest.features.dims);
            let music = MusicInfo::default();
            sample_dance(
                &mut denoiser,
                &self.model,
                &self.features,
                music,
                &request,
                motion,
                &no_progress(),
                &CancellationToken::new(),
            )
            .unwrap()
        }
    }

    /// `dance` as a client would send it back: its JSON document, read.
    fn given(dance: &Dance) -> GivenDance {
        let document = duodance_export::encode(dance, duodance_export::Format::Json, &Default::default()).unwrap();
        GivenDance::read(MotionPart::Lead, &document, 600.0).unwrap()
    }

    /// Joint positions of frames `frames` of a dancer, moved so that `reference` (a frame of
    /// the lead) is canonical (docs/contracts.md §3): `[frames][22]`.
    fn canonical_positions(
        motion: &DancerMotion,
        frames: std::ops::Range<usize>,
        reference: &DancerMotion,
        at: usize,
    ) -> Vec<[f32; 3]> {
        let pose: Vec<f32> = reference.frame_positions(at).iter().flatten().copied().collect();
        let canonical = PlanarTransform::canonical_of_frame(&pose);
        frames
            .flat_map(|f| motion.frame_positions(f).iter().map(|&p| canonical.apply_point(p)).collect::<Vec<_>>())
            .collect()
    }

    fn farthest(a: &[[f32; 3]], b: &[[f32; 3]]) -> f32 {
        assert_eq!(a.len(), b.len());
        a.iter().zip(b).map(|(p, q)| (0..3).map(|k| (p[k] - q[k]).powi(2)).sum::<f32>().sqrt()).fold(0.0, f32::max)
    }

    #[test]
    fn the_model_schedule_applies_unless_the_request_names_a_guidance() {
        let mut run = FakeRun::new();
        let early = EarlyGuidance { min_t: 832, weight: 5.75 };
        run.info.early_guidance = Some(early);
        let resolve = |guidance| {
            let options = GenerateOptions { guidance, ..Default::default() };
            Request::resolve(&run.info, &run.model, options, &GivenMotion::default(), 600.0).unwrap().settings
        };
        let default = resolve(None);
        assert_eq!((default.guidance, default.early_guidance), (run.info.guidance, Some(early)));
        let explicit = resolve(Some(3.0));
        assert_eq!((explicit.guidance, explicit.early_guidance), (3.0, None));
        let dance = run.dance(1, &GivenMotion::default(), None);
        assert_eq!(
            dance.generation.early_guidance,
            Some(early),
            "the document records the schedule it was sampled with"
        );
    }

    #[test]
    fn a_given_lead_is_danced_from_the_first_frame_and_only_the_follow_is_generated() {
        let run = FakeRun::new();
        let free = run.dance(1, &GivenMotion::default(), None);
        let lead = given(&free);
        let motion = GivenMotion { lead: Some(lead.clone()), prefix: None };
        let (a, b) = (run.dance(2, &motion, None), run.dance(3, &motion, None));
        let want = canonical_positions(&lead.dance.lead, 0..211, &lead.dance.lead, 0);
        for reactive in [&a, &b] {
            let worst = farthest(&reactive.lead.positions, &want);
            assert!(worst < 1e-3, "the lead moved by {worst} m");
        }
        assert!(farthest(&a.follow.positions, &b.follow.positions) > 0.05, "the follow must depend on the seed");
        let again = run.dance(2, &motion, None);
        assert_eq!(serde_json::to_vec(&again).unwrap(), serde_json::to_vec(&a).unwrap());
    }

    #[test]
    fn a_prefix_reappears_canonical_at_the_start_of_the_continuation() {
        let run = FakeRun::new();
        let before = run.dance(1, &GivenMotion::default(), None);
        let motion = GivenMotion { lead: None, prefix: Some(given(&before)) };
        let after = run.dance(4, &motion, Some(2.0));
        // The last 2 s = 60 frames of the 211, canonical at their first frame (150).
        for (kept, continued) in [(&before.lead, &after.lead), (&before.follow, &after.follow)] {
            let want = canonical_positions(kept, 151..211, &before.lead, 151);
            let worst = farthest(&continued.positions[..60 * 22], &want);
            assert!(worst < 1e-3, "the prefix moved by {worst} m");
        }
        let after_default = run.dance(4, &motion, None);
        let want = canonical_positions(&before.lead, 181..211, &before.lead, 181);
        assert!(farthest(&after_default.lead.positions[..30 * 22], &want) < 1e-3, "the default keeps the last second");
        assert!(
            farthest(&after_default.lead.positions[30 * 22..60 * 22], &after.lead.positions[30 * 22..60 * 22]) > 0.01
        );
    }

    #[test]
    fn prefix_seconds_are_resolved_and_checked() {
        let dance = given(&duodance_export::synthetic::synthetic_duet(40));
        let none = GivenMotion::default();
        let prefix = GivenMotion { lead: None, prefix: Some(dance.clone()) };
        assert_eq!(none.resolve_prefix_s(None).unwrap(), None);
        assert_eq!(prefix.resolve_prefix_s(None).unwrap(), Some(DEFAULT_PREFIX_S));
        assert_eq!(prefix.resolve_prefix_s(Some(5.0)).unwrap(), Some(5.0));
        let name = |result: Result<Option<f32>, GenerateError>| match result {
            Err(GenerateError::InvalidParameter { name, .. }) => name,
            other => panic!("{other:?}"),
        };
        assert_eq!(name(none.resolve_prefix_s(Some(1.0))), "prefix_s");
        for bad in [0.0, -1.0, 5.01, f32::NAN] {
            assert_eq!(name(prefix.resolve_prefix_s(Some(bad))), "prefix_s", "{bad}");
        }
        let both = GivenMotion { lead: Some(dance.clone()), prefix: Some(dance) };
        assert_eq!(name(both.resolve_prefix_s(None)), "prefix");
        // 5 s of a 40-frame dance: the whole dance.
        let run = FakeRun::new();
        let options = GenerateOptions { prefix_s: Some(5.0), ..Default::default() };
        assert_eq!(Request::resolve(&run.info, &run.model, options, &prefix, 600.0).unwrap().prefix_frames, 40);
    }

    #[test]
    fn a_given_dance_longer_than_the_longest_song_is_refused() {
        let document = duodance_export::encode(
            &duodance_export::synthetic::synthetic_duet(62),
            duodance_export::Format::Json,
            &Default::default(),
        )
        .unwrap();
        // 2 s of audio have 61 frames.
        let error = GivenDance::read(MotionPart::Prefix, &document, 2.0).unwrap_err();
        assert_eq!(error.code(), ErrorCode::InvalidMotion);
        assert!(error.to_string().contains("`prefix`") && error.to_string().contains("62 frames"), "{error}");
        assert!(GivenDance::read(MotionPart::Prefix, &document, 2.04).is_ok());
    }

    #[test]
    fn the_engine_keeps_a_given_lead_deterministically() {
        let engine = Engine::start(config(1, 2)).unwrap();
        let free = engine
            .submit(
                wav(3.0),
                GenerateOptions { seed: 1, steps: Some(2), ..Default::default() },
                GivenMotion::default(),
                no_progress(),
                CancellationToken::new(),
            )
            .unwrap()
            .wait_blocking()
            .unwrap();
        let motion = GivenMotion { lead: Some(given(&free)), prefix: None };
        let options = GenerateOptions { seed: 9, steps: Some(2), ..Default::default() };
        let reactive = || {
            engine
                .submit(wav(3.0), options.clone(), motion.clone(), no_progress(), CancellationToken::new())
                .unwrap()
                .wait_blocking()
                .unwrap()
        };
        let (a, b) = (reactive(), reactive());
        assert_eq!(serde_json::to_vec(&a).unwrap(), serde_json::to_vec(&b).unwrap());
        let given_lead = &motion.lead.as_ref().unwrap().dance.lead;
        let want = canonical_positions(given_lead, 0..free.frame_count(), given_lead, 0);
        assert!(farthest(&a.lead.positions, &want) < 1e-3);
        let both = GivenMotion { prefix: motion.lead.clone(), ..motion };
        let refused = engine.submit(wav(3.0), options, both, no_progress(), CancellationToken::new());
        assert!(matches!(refused, Err(GenerateError::InvalidParameter { name: "prefix", .. })));
    }

    #[test]
    fn the_engine_can_be_shared_across_async_tasks() {
        fn shareable<T: Send + Sync + 'static>() {}
        shareable::<Engine>();
        fn sendable<T: Send + 'static>() {}
        sendable::<Pending>();
    }

    #[test]
    fn start_fails_clearly_without_models_or_runtime() {
        let empty = EngineConfig { models_dir: PathBuf::from("/nonexistent/models"), ..config(1, 1) };
        let message = Engine::start(empty).err().unwrap().to_string();
        assert!(message.contains("/nonexistent/models"), "{message}");
        let wrong_default = EngineConfig { default_model: Some("salsa".into()), ..config(1, 1) };
        assert!(Engine::start(wrong_default).err().unwrap().to_string().contains("salsa"));
    }

    #[test]
    fn a_single_model_engine_serves_only_the_default_or_the_named_model() {
        // The shipped models: several, one marked default.
        let shipped = EngineConfig { models_dir: Path::new(env!("CARGO_MANIFEST_DIR")).join("models"), ..config(1, 1) };
        let all = Engine::start(shipped.clone()).unwrap();
        assert!(all.models().len() > 1);
        let default = all.models().iter().find(|m| m.default).unwrap().name.clone();
        let single = Engine::start(EngineConfig { single_model: true, ..shipped.clone() }).unwrap();
        assert_eq!(
            single.models().iter().map(|m| (m.name.as_str(), m.default)).collect::<Vec<_>>(),
            [(default.as_str(), true)]
        );
        let other = all.models().iter().find(|m| !m.default).unwrap().name.clone();
        let named =
            Engine::start(EngineConfig { single_model: true, default_model: Some(other.clone()), ..shipped }).unwrap();
        assert_eq!(named.models().iter().map(|m| m.name.as_str()).collect::<Vec<_>>(), [other.as_str()]);
        assert!(named.model(Some(&default)).is_err());
    }
}
