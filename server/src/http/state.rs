//! What every handler shares. Cloned per request: every field is an `Arc` or a handle.

use std::sync::Arc;
use std::time::{Duration, Instant};

use axum::http::{header, HeaderMap};
use sha2::{Digest, Sha256};
use tokio_util::sync::CancellationToken;

use super::admission::UploadGate;
use super::jobs::JobRegistry;
use super::metrics::Metrics;
use super::problem::ApiError;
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
    /// Longest a request's headers may take to arrive (and a keep-alive connection may idle).
    pub header_read_timeout: Duration,
    /// Open connections per client address; 0 = no cap.
    pub max_connections_per_ip: usize,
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
    pub upload_slots: Arc<UploadGate>,
    /// Cancelled when shutdown begins: `/readyz` turns 503 and SSE streams end.
    pub shutdown: CancellationToken,
    /// Whether the store takes writes, as `/readyz` last probed it.
    pub store_health: Arc<StoreHealth>,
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
            header_read_timeout: config.header_read_timeout(),
            max_connections_per_ip: config.max_connections_per_ip,
            api_key_digests: config.api_keys.iter().filter(|k| !k.is_empty()).map(|k| digest(k)).collect(),
        };
        Self {
            service,
            jobs: Arc::new(JobRegistry::new(store.clone(), config.instance_id())),
            store,
            metrics: Arc::new(Metrics::new()),
            limits: Arc::new(limits),
            upload_slots: Arc::new(UploadGate::new(
                config.max_concurrent_uploads,
                config.max_uploads_per_ip,
                config.min_upload_bytes_per_s,
                config.upload_rate_grace(),
            )),
            shutdown: CancellationToken::new(),
            store_health: Arc::new(StoreHealth::default()),
        }
    }
}

impl AppState {
    /// The tenant of a request: an opaque id of the API key it authenticated with (a digest
    /// of the key's digest, so records never hold what the key check compares); `None` when
    /// the service runs without keys, as one tenant. Routes run after the bearer check, so a
    /// missing token here is a routing mistake, refused rather than seeing every job.
    pub fn tenant(&self, headers: &HeaderMap) -> Result<Option<String>, ApiError> {
        if self.limits.api_key_digests.is_empty() {
            return Ok(None);
        }
        let token = bearer_token(headers).ok_or(ApiError::Unauthorized)?;
        let id = Sha256::new().chain_update(b"duodance-tenant\n").chain_update(digest(token)).finalize();
        Ok(Some(hex::encode(&id[..16])))
    }
}

/// The token of an `Authorization: Bearer …` header.
pub fn bearer_token(headers: &HeaderMap) -> Option<&str> {
    headers
        .get(header::AUTHORIZATION)
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.split_once(' '))
        .filter(|(scheme, _)| scheme.eq_ignore_ascii_case("bearer"))
        .map(|(_, token)| token.trim())
}

/// Shortest time between two store probes of `/readyz`: bounds the probe writes to one per
/// second per replica however often it is asked, and a freed disk is seen within a second.
pub const STORE_PROBE_INTERVAL: Duration = Duration::from_secs(1);

/// The outcome of the last store probe, so `/readyz` reports a store that takes no writes.
#[derive(Debug, Default)]
pub struct StoreHealth {
    /// When the store was last probed and what that said; an async mutex, so concurrent
    /// readiness checks wait for one probe instead of each making their own.
    last: tokio::sync::Mutex<Option<(Instant, Result<(), String>)>>,
}

impl StoreHealth {
    /// `Ok` when `store` took a probe write within [`STORE_PROBE_INTERVAL`], probing again once
    /// that has passed; else why not, for the logs.
    pub async fn check(&self, store: &dyn Store) -> Result<(), String> {
        Self::fresh(&mut *self.last.lock().await, store).await
    }

    /// [`check`](Self::check) for the request path: while another request's probe is under way
    /// the store counts as writable, so requests never line up behind a probe (and reach the
    /// queue as they arrive).
    pub async fn check_without_waiting(&self, store: &dyn Store) -> Result<(), String> {
        match self.last.try_lock() {
            Ok(mut last) => Self::fresh(&mut last, store).await,
            Err(_probing) => Ok(()),
        }
    }

    /// The last outcome if it is recent, else a new probe's.
    async fn fresh(last: &mut Option<(Instant, Result<(), String>)>, store: &dyn Store) -> Result<(), String> {
        if let Some((at, outcome)) = &*last {
            if at.elapsed() < STORE_PROBE_INTERVAL {
                return outcome.clone();
            }
        }
        let outcome = store.probe().await.map_err(|e| e.to_string());
        *last = Some((Instant::now(), outcome.clone()));
        outcome
    }
}

pub fn digest(key: &str) -> [u8; 32] {
    Sha256::digest(key.as_bytes()).into()
}
