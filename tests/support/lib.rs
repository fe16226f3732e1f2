//! Helpers shared by the end-to-end tests in `tests/`: a live server on `127.0.0.1:0` (in
//! process, with an injected shutdown), a fake engine that needs no model, and fixture paths.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;
use std::time::Duration;

use clap::Parser;
use duodance::config::ServeConfig;
use duodance::http::{AppState, DanceService, SubmittedDance};
use duodance::store::{LocalDirStore, Store};
use duodance_audio::{AudioError, Decoder};
use duodance_engine::{Engine, EngineConfig, GenerateError, Generation, ModelInfo, Progress};
use duodance_motion::GenerationInfo;
use tokio::sync::{oneshot, Semaphore};

pub use duodance_test_support::{repo_root, shared_music, UNREAL_BONE_NAMES};

/// The small model the model work exports for tests.
pub fn tiny_model_dir() -> PathBuf {
    duodance_test_support::fixtures().join("models")
}

/// The real engine on the tiny test model, `workers` worker threads, one ONNX thread each.
pub fn tiny_model_engine(workers: usize, queue_capacity: usize) -> Arc<dyn DanceService> {
    let config = EngineConfig {
        models_dir: tiny_model_dir(),
        default_model: None,
        workers,
        queue_capacity,
        intra_op_threads: 1,
        max_audio_s: 600.0,
        single_model: false,
        decoder: Decoder::InProcess,
    };
    Arc::new(Engine::start(config).expect("the tiny test model loads (run scripts/fetch-onnxruntime.sh)"))
}

/// A stand-in for the ONNX engine with the same admission behaviour: `workers` generations run
/// at once, `queue_capacity` wait, more are refused with `Overloaded` at once. A generation
/// takes `steps × step_delay`, honours cancellation between steps, reports progress like the
/// sampler and returns the export crate's synthetic duet (whatever motion it is given). Empty
/// uploads fail with `empty_file`.
pub struct FakeEngine {
    workers: Arc<Semaphore>,
    queue_capacity: usize,
    step_delay: Duration,
    waiting: Arc<AtomicUsize>,
    running: Arc<AtomicUsize>,
    /// Generations that actually ran (cache hits never reach the engine).
    pub generated: Arc<AtomicUsize>,
}

/// Frames of every fake dance (1 s at 30 fps: small responses).
const FAKE_FRAMES: usize = 30;

impl FakeEngine {
    pub fn new(workers: usize, queue_capacity: usize, step_delay: Duration) -> Arc<Self> {
        Arc::new(Self {
            workers: Arc::new(Semaphore::new(workers)),
            queue_capacity,
            step_delay,
            waiting: Arc::new(AtomicUsize::new(0)),
            running: Arc::new(AtomicUsize::new(0)),
            generated: Arc::new(AtomicUsize::new(0)),
        })
    }

    fn model_info() -> ModelInfo {
        ModelInfo {
            name: "fake".into(),
            version: "fake-1".into(),
            description: "test stand-in: a procedural duet, no model".into(),
            feature_set: "mel+rhythm".into(),
            default: true,
            steps: 4,
            eta: 0.0,
            guidance: 2.0,
            early_guidance: None,
            distillation: None,
            train_steps: 1000,
        }
    }
}

/// Decrements a counter when dropped, so every exit path of a fake generation is counted.
struct CountGuard(Arc<AtomicUsize>);

impl Drop for CountGuard {
    fn drop(&mut self) {
        self.0.fetch_sub(1, Ordering::SeqCst);
    }
}

impl DanceService for FakeEngine {
    fn models(&self) -> Vec<ModelInfo> {
        vec![Self::model_info()]
    }

    fn submit(&self, generation: Generation) -> Result<SubmittedDance, GenerateError> {
        let Generation { audio, request, progress, cancel, .. } = generation;
        let options = request.options().clone();
        let queued = self.waiting.fetch_add(1, Ordering::SeqCst);
        if queued >= self.queue_capacity {
            self.waiting.fetch_sub(1, Ordering::SeqCst);
            return Err(GenerateError::Overloaded);
        }
        let (workers, waiting, running, generated) =
            (self.workers.clone(), self.waiting.clone(), self.running.clone(), self.generated.clone());
        let step_delay = self.step_delay;
        let (done, result) = oneshot::channel();
        // Like the real engine, the work goes on whether or not anyone awaits the result.
        tokio::spawn(async move {
            let outcome = async {
                let waiting_guard = CountGuard(waiting);
                let _worker = workers.acquire_owned().await.map_err(|_| GenerateError::Internal("closed".into()))?;
                drop(waiting_guard);
                running.fetch_add(1, Ordering::SeqCst);
                let _running_guard = CountGuard(running);
                if cancel.is_cancelled() {
                    return Err(GenerateError::Canceled);
                }
                if audio.is_empty() {
                    return Err(GenerateError::Audio(AudioError::Empty));
                }
                generated.fetch_add(1, Ordering::SeqCst);
                progress(Progress::FeaturesReady);
                let steps = options.steps.unwrap_or(4);
                for step in 1..=steps {
                    tokio::time::sleep(step_delay).await;
                    if cancel.is_cancelled() {
                        return Err(GenerateError::Canceled);
                    }
                    progress(Progress::Denoising { step, of: steps });
                }
                progress(Progress::Done);
                let mut dance = duodance_export::synthetic::synthetic_duet(FAKE_FRAMES);
                dance.generation = GenerationInfo {
                    model: "fake".into(),
                    model_version: "fake-1".into(),
                    seed: options.seed,
                    steps,
                    eta: options.eta.unwrap_or(0.0),
                    guidance: options.guidance.unwrap_or(2.0),
                    early_guidance: None,
                    beat_sync: None,
                    cleanup: None,
                    looped: None,
                };
                Ok(dance)
            }
            .await;
            let _ = done.send(outcome);
        });
        Ok(SubmittedDance {
            dance: Box::pin(async move {
                result.await.unwrap_or(Err(GenerateError::Internal("fake worker vanished".into())))
            }),
        })
    }

    fn queue_depth(&self) -> usize {
        self.waiting.load(Ordering::SeqCst)
    }

    fn in_flight(&self) -> usize {
        self.running.load(Ordering::SeqCst)
    }
}

#[derive(Parser)]
struct ConfigArgs {
    #[command(flatten)]
    config: ServeConfig,
}

/// A `ServeConfig` as `duodance serve` would parse it from `args` (flags only).
pub fn serve_config(data_dir: &Path, args: &[&str]) -> ServeConfig {
    let data_dir = data_dir.to_str().expect("temp paths are UTF-8");
    let argv = ["duodance-serve", "--data-dir", data_dir, "--listen", "127.0.0.1:0", "--shutdown-grace-s", "2"];
    ConfigArgs::parse_from(argv.iter().chain(args)).config
}

/// A live server on `127.0.0.1:<free port>`, stopped by [`TestServer::stop`].
pub struct TestServer {
    /// `http://127.0.0.1:<port>`.
    pub base: String,
    pub client: reqwest::Client,
    shutdown: oneshot::Sender<()>,
    task: tokio::task::JoinHandle<anyhow::Result<()>>,
}

impl TestServer {
    /// Serves `service` with the flags `args`, its results in `data_dir`.
    pub async fn start(service: Arc<dyn DanceService>, data_dir: &Path, args: &[&str]) -> Self {
        let config = serve_config(data_dir, args);
        let store: Arc<dyn Store> = Arc::new(LocalDirStore::open(&config.data_dir).await.expect("test data dir"));
        let state = AppState::new(&config, service, store);
        let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.expect("bind 127.0.0.1:0");
        let base = format!("http://{}", listener.local_addr().expect("bound address"));
        let (shutdown, stop) = oneshot::channel::<()>();
        let task = tokio::spawn(duodance::http::serve(state, listener, config.shutdown_grace(), async move {
            let _ = stop.await;
        }));
        let client = reqwest::Client::builder().timeout(Duration::from_secs(60)).build().expect("client");
        Self { base, client, shutdown, task }
    }

    pub fn url(&self, path: &str) -> String {
        format!("{}{path}", self.base)
    }

    /// Requests a graceful shutdown and waits for `serve` to return.
    pub async fn stop(self) -> anyhow::Result<()> {
        let _ = self.shutdown.send(());
        self.task.await?
    }
}

/// The job `id` as `GET /v1/jobs/{id}` answers it.
pub async fn job(server: &TestServer, id: &str) -> serde_json::Value {
    server.client.get(server.url(&format!("/v1/jobs/{id}"))).send().await.unwrap().json().await.unwrap()
}

/// Polls a job until it leaves queued/running; 20 s without is a test failure.
pub async fn wait_for_end(server: &TestServer, id: &str) -> serde_json::Value {
    let deadline = std::time::Instant::now() + Duration::from_secs(20);
    loop {
        let job = job(server, id).await;
        if !matches!(job["state"].as_str(), Some("queued" | "running")) {
            return job;
        }
        assert!(std::time::Instant::now() < deadline, "the job never ended: {job}");
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
}

/// The `code` of a problem+json body (panics with the body when it is not one: a test failure).
pub async fn problem_code(response: reqwest::Response) -> (u16, String) {
    let status = response.status().as_u16();
    let content_type = response.headers().get("content-type").and_then(|v| v.to_str().ok()).unwrap_or("").to_owned();
    let body = response.text().await.expect("body");
    assert_eq!(content_type, "application/problem+json", "status {status}, body {body}");
    let problem: serde_json::Value = serde_json::from_str(&body).expect("problem JSON");
    (status, problem["code"].as_str().expect("code").to_owned())
}

/// The 7-s house clip most HTTP tests post (8-bit mono WAV at 11 kHz: small, and decoded through
/// the resampler).
pub fn short_clip() -> Vec<u8> {
    std::fs::read(shared_music().join("tracks/short_7s_u8_11k_mono_pygame_house-lo.wav")).expect("the shared clip")
}

/// `POST /v1/dances?{query}` with [`short_clip`] as the body: the answer's bytes (panics unless
/// it is a 200).
pub async fn post_dance(server: &TestServer, query: &str) -> Vec<u8> {
    let answer =
        server.client.post(server.url(&format!("/v1/dances?{query}"))).body(short_clip()).send().await.expect("answer");
    assert_eq!(answer.status(), 200);
    answer.bytes().await.expect("body").to_vec()
}
