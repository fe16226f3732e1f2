//! What every handler shares. Cloned per request: every field is an `Arc` or a handle.

use std::sync::Arc;
use std::time::Duration;

use sha2::{Digest, Sha256};
use tokio::sync::Semaphore;
use tokio_util::sync::CancellationToken;

use super::jobs::JobRegistry;
use super::metrics::Metrics;
use super::service::DanceService;
use crate::config::ServeConfig;
use crate::store::Store;

/// Limits taken from the configuration once, at start.
#[derive(Debug)]
pub struct Limits {
    /// Largest audio upload.
    pub max_body_bytes: usize,
    /// Largest dance document of each multipart part `lead` and `prefix`.
    pub max_motion_bytes: usize,
    /// Longest song; a given dance may be as long (docs: `GivenDance::read`).
    pub max_audio_s: f32,
    pub max_sync_audio_s: f32,
    pub request_timeout: Duration,
    /// Longest the body of one upload may take to arrive.
    pub upload_timeout: Duration,
    /// sha256 of each accepted API key; empty = no authentication. Comparing digests keeps the
    /// comparison's timing independent of how much of a guessed key is right.
    pub api_key_digests: Vec<[u8; 32]>,
}

impl Limits {
    /// Largest multipart body's parts: the audio and one dance document (a request can use
    /// only one of `lead` and `prefix`); the form's own overhead comes on top.
    pub fn max_request_bytes(&self) -> usize {
        self.max_body_bytes + self.max_motion_bytes
    }
}

#[derive(Clone)]
pub struct AppState {
    pub service: Arc<dyn DanceService>,
    pub store: Arc<dyn Store>,
    pub jobs: Arc<JobRegistry>,
    pub metrics: Arc<Metrics>,
    pub limits: Arc<Limits>,
    /// Uploads being received or held before they reach the engine's queue. Bounds the memory
    /// that uploads take to about (slots + queue capacity + workers) × max body size.
    pub upload_slots: Arc<Semaphore>,
    /// Cancelled when shutdown begins: `/readyz` turns 503 and SSE streams end.
    pub shutdown: CancellationToken,
}

impl AppState {
    pub fn new(config: &ServeConfig, service: Arc<dyn DanceService>, store: Arc<dyn Store>) -> Self {
        let limits = Limits {
            max_body_bytes: config.max_body_bytes,
            max_motion_bytes: config.max_motion_bytes,
            max_audio_s: config.max_audio_s,
            max_sync_audio_s: config.max_sync_audio_s,
            request_timeout: config.request_timeout(),
            upload_timeout: config.upload_timeout(),
            api_key_digests: config.api_keys.iter().filter(|k| !k.is_empty()).map(|k| digest(k)).collect(),
        };
        Self {
            service,
            jobs: Arc::new(JobRegistry::new(store.clone(), config.instance_id())),
            store,
            metrics: Arc::new(Metrics::new()),
            limits: Arc::new(limits),
            upload_slots: Arc::new(Semaphore::new(config.max_concurrent_uploads.max(1))),
            shutdown: CancellationToken::new(),
        }
    }
}

pub fn digest(key: &str) -> [u8; 32] {
    Sha256::digest(key.as_bytes()).into()
}
