//! The generation engine: the models loaded and validated at start, and the worker threads
//! that run generations.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use anyhow::Context as _;
use duodance_audio::Decoder;
use duodance_inference::onnx::{init_runtime, resolve_library, SessionThreads};
use duodance_inference::pool::{PoolError, Ticket, WorkerPool};
use duodance_inference::{Denoiser, Model};
use duodance_motion::Dance;
use tokio::sync::oneshot;
use tokio_util::sync::CancellationToken;

use crate::error::GenerateError;
use crate::given::GivenMotion;
use crate::job::{generate, JobInput, ProgressFn, Worker};
use crate::models::{choose_default, load_models, ModelInfo};
use crate::request::{GenerateOptions, ResolvedRequest};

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

/// One generation handed to [`Engine::submit`]: the upload (any container), the request
/// resolved for it with the same `motion`, and how it reports and is stopped.
pub struct Generation {
    pub audio: Vec<u8>,
    pub request: ResolvedRequest,
    pub motion: GivenMotion,
    pub progress: ProgressFn,
    pub cancel: CancellationToken,
}

/// The generation engine: every model loaded and validated at start, and worker threads that
/// each own one ONNX Runtime session per model (`Session::run` takes `&mut self`). Cheap to
/// share behind an `Arc`; dropping it finishes accepted work and joins the workers.
pub struct Engine {
    models: Vec<ModelInfo>,
    loaded: BTreeMap<String, Arc<Model>>,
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
        let runtime = init_runtime(&resolve_library(onnxruntime))?;
        let mut states = Vec::with_capacity(config.workers);
        for _ in 0..config.workers {
            let mut denoisers: BTreeMap<String, Box<dyn Denoiser>> = BTreeMap::new();
            for (name, model) in &loaded {
                let denoiser =
                    model.open_denoiser(runtime, SessionThreads::for_pool(config.workers, config.intra_op_threads))?;
                denoisers.insert(name.clone(), Box::new(denoiser));
            }
            states.push(WorkerState { denoisers, decoder: config.decoder.clone() });
        }
        let pool = WorkerPool::start(states, config.queue_capacity, "generate").context("starting worker threads")?;
        let models = loaded.iter().map(|(name, model)| ModelInfo::of(name, model, *name == default_model)).collect();
        tracing::info!(models = ?loaded.keys().collect::<Vec<_>>(), default = %default_model, workers = config.workers, "engine started");
        Ok(Engine { models, loaded, pool, max_audio_s: config.max_audio_s })
    }

    pub fn models(&self) -> &[ModelInfo] {
        &self.models
    }

    /// [`ResolvedRequest::resolve`] against this engine's models.
    pub fn resolve(&self, options: GenerateOptions, motion: &GivenMotion) -> Result<ResolvedRequest, GenerateError> {
        ResolvedRequest::resolve(&self.models, options, motion)
    }

    /// Queues `generation`; `Err(Overloaded)` at once when the queue is full. Never blocks.
    pub fn submit(&self, generation: Generation) -> Result<Pending, GenerateError> {
        let name = &generation.request.model().name;
        let model = self.loaded.get(name).cloned().ok_or_else(|| GenerateError::UnknownModel(name.clone()))?;
        let max_audio_s = self.max_audio_s;
        let (reply, receiver) = oneshot::channel();
        let job = Box::new(move |state: &mut WorkerState| {
            let Generation { audio, request, motion, progress, cancel } = &generation;
            let result = if cancel.is_cancelled() {
                Err(GenerateError::Canceled)
            } else {
                match state.denoisers.get_mut(&request.model().name) {
                    Some(denoiser) => generate(
                        Worker { denoiser: denoiser.as_mut(), decoder: &state.decoder, max_audio_s },
                        JobInput { model: &model, audio, request, motion, progress, cancel },
                    ),
                    None => {
                        Err(GenerateError::Internal(format!("worker has no session for `{}`", request.model().name)))
                    }
                }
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

#[cfg(test)]
mod tests {
    use std::sync::Arc;

    use duodance_error_code::ErrorCode;

    use super::*;
    use crate::job::Progress;
    use crate::testing::{elsewhere, engine_config, given, no_progress, wav};

    impl Engine {
        /// Resolves and submits in one, then waits.
        fn run(&self, audio: Vec<u8>, options: GenerateOptions, motion: GivenMotion) -> Result<Dance, GenerateError> {
            self.run_with(audio, options, motion, no_progress(), CancellationToken::new())
        }

        fn run_with(
            &self,
            audio: Vec<u8>,
            options: GenerateOptions,
            motion: GivenMotion,
            progress: ProgressFn,
            cancel: CancellationToken,
        ) -> Result<Dance, GenerateError> {
            let request = self.resolve(options, &motion)?;
            self.submit(Generation { audio, request, motion, progress, cancel })?.wait_blocking()
        }
    }

    #[test]
    fn generates_a_deterministic_dance_of_the_song_length() {
        let engine = Engine::start(engine_config(1, 2)).unwrap();
        assert_eq!(crate::find_model(engine.models(), None).unwrap().name, "tiny-test");
        let options = GenerateOptions { seed: 5, steps: Some(3), ..Default::default() };
        let steps_seen = Arc::new(std::sync::Mutex::new(Vec::new()));
        let seen = steps_seen.clone();
        let progress: ProgressFn = Arc::new(move |p| seen.lock().unwrap().push(p));
        let audio = wav(6.0);
        let none = GivenMotion::default;
        let a = engine.run_with(audio.clone(), options.clone(), none(), progress, CancellationToken::new()).unwrap();
        let b = engine.run(audio.clone(), options.clone(), none()).unwrap();
        let c = engine.run(audio, GenerateOptions { seed: 6, ..options }, none()).unwrap();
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
    fn bad_audio_times_and_cancellation_are_reported() {
        let engine = Engine::start(engine_config(1, 1)).unwrap();
        let run = |options: GenerateOptions| engine.run(wav(2.0), options, GivenMotion::default());
        let start_past_the_song = run(GenerateOptions { start_s: Some(1.3e15), ..Default::default() });
        assert!(
            matches!(start_past_the_song, Err(GenerateError::InvalidParameter { name: "start_s", .. })),
            "{start_past_the_song:?}"
        );
        assert!(run(GenerateOptions { start_s: Some(0.5), duration_s: Some(f32::MAX), ..Default::default() }).is_ok());
        let canceled = CancellationToken::new();
        canceled.cancel();
        let result =
            engine.run_with(wav(2.0), GenerateOptions::default(), GivenMotion::default(), no_progress(), canceled);
        assert!(matches!(result, Err(GenerateError::Canceled)));
        let garbage = engine.run(b"not audio at all".to_vec(), GenerateOptions::default(), GivenMotion::default());
        assert_eq!(garbage.err().map(|e| e.code()), Some(ErrorCode::NotAudio));
    }

    #[test]
    fn the_engine_keeps_a_given_lead_deterministically() {
        let engine = Engine::start(engine_config(1, 2)).unwrap();
        let free = engine
            .run(wav(3.0), GenerateOptions { seed: 1, steps: Some(2), ..Default::default() }, GivenMotion::default())
            .unwrap();
        let motion = GivenMotion { lead: Some(given(&elsewhere(&free))), prefix: None };
        let options = GenerateOptions { seed: 9, steps: Some(2), ..Default::default() };
        let reactive = || engine.run(wav(3.0), options.clone(), motion.clone()).unwrap();
        let (a, b) = (reactive(), reactive());
        assert_eq!(serde_json::to_vec(&a).unwrap(), serde_json::to_vec(&b).unwrap());
        assert!(a.lead == motion.lead.as_ref().unwrap().dance.lead, "the given lead comes back as it was sent");
        let both = GivenMotion { prefix: motion.lead.clone(), ..motion };
        let refused = engine.resolve(options, &both);
        assert!(matches!(refused, Err(GenerateError::InvalidParameter { name: "prefix", .. })));
    }

    #[test]
    fn a_looped_dance_ends_where_it_began_with_a_seam_no_larger_than_a_step() {
        let engine = Engine::start(engine_config(1, 2)).unwrap();
        let options = GenerateOptions { seed: 2, steps: Some(2), ..Default::default() };
        let none = GivenMotion::default;
        let free = engine.run(wav(4.0), options.clone(), none()).unwrap();
        let looped = engine.run(wav(4.0), GenerateOptions { loop_dance: Some(true), ..options }, none()).unwrap();
        assert!(free.generation.looped.is_none());
        // One frame shorter: the dropped last frame was the first one's pose.
        assert_eq!(looped.frame_count(), free.frame_count() - 1);
        let report = looped.generation.looped.expect("the loop is recorded");
        println!("{report:?}");
        assert_eq!((report.seam_m, report.largest_step_m), duodance_motion::looping::seam_and_largest_step(&looped));
        assert!(report.seam_m <= report.largest_step_m, "{report:?}");
        assert!(looped.generation.cleanup.is_some(), "the closed motion is cleaned");
        // The glTF animation spans the loop's period: every frame, then the closing key.
        let glb = duodance_export::encode(&looped, duodance_export::Format::Glb(None), &Default::default()).unwrap();
        let duration = looped.frame_count() as f32 / looped.fps;
        let json_len = u32::from_le_bytes(glb[12..16].try_into().unwrap()) as usize;
        let document: serde_json::Value = serde_json::from_slice(&glb[20..20 + json_len]).unwrap();
        assert_eq!(document["scenes"][0]["extras"]["frame_count"], looped.frame_count());
        let times =
            &document["accessors"][document["animations"][0]["samplers"][0]["input"].as_u64().unwrap() as usize];
        assert!((times["max"][0].as_f64().unwrap() as f32 - duration).abs() < 1e-5, "{times}");
        assert_eq!(times["count"], looped.frame_count() + 1);
    }

    #[test]
    fn the_engine_can_be_shared_across_async_tasks() {
        fn shareable<T: Send + Sync + 'static>() {}
        shareable::<Engine>();
        fn sendable<T: Send + 'static>() {}
        sendable::<Pending>();
        sendable::<Generation>();
    }

    #[test]
    fn start_fails_clearly_without_models_or_runtime() {
        let empty = EngineConfig { models_dir: PathBuf::from("/nonexistent/models"), ..engine_config(1, 1) };
        let message = Engine::start(empty).err().unwrap().to_string();
        assert!(message.contains("/nonexistent/models"), "{message}");
        let wrong_default = EngineConfig { default_model: Some("salsa".into()), ..engine_config(1, 1) };
        assert!(Engine::start(wrong_default).err().unwrap().to_string().contains("salsa"));
    }

    #[test]
    fn a_single_model_engine_serves_only_the_default_or_the_named_model() {
        // The shipped models: several, one marked default.
        let shipped =
            EngineConfig { models_dir: crate::testing::repo_root().join("server/models"), ..engine_config(1, 1) };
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
        assert!(crate::find_model(named.models(), Some(&default)).is_err());
    }
}
