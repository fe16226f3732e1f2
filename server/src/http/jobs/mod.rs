//! Asynchronous jobs: a generation that outlives its request, observed by polling or SSE.
//!
//! Live jobs are in memory (a `watch` channel each, so SSE streams see every change without
//! polling); every job's record is also written to the store when it is created and when it
//! ends, so finished jobs survive a restart and any replica sharing the store can answer for it.
//! A job found queued or running at start was interrupted by a restart: it is recorded as failed
//! with the retryable code `interrupted`, never left "running" forever.

pub mod routes;

use std::collections::HashMap;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Mutex;
use std::time::{Duration, SystemTime, UNIX_EPOCH};

use bytes::Bytes;
use serde::{Deserialize, Serialize};
use tokio::sync::watch;

use super::problem::is_retryable;
use super::results::ResultKey;
use crate::pipeline::{CancelToken, GenerateOptions, Progress};
use crate::store::{Store, StoreError, StoreKey};

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum JobState {
    Queued,
    Running,
    Succeeded,
    Failed,
    Canceled,
}

impl JobState {
    pub fn is_terminal(self) -> bool {
        matches!(self, JobState::Succeeded | JobState::Failed | JobState::Canceled)
    }

    pub fn name(self) -> &'static str {
        match self {
            JobState::Queued => "queued",
            JobState::Running => "running",
            JobState::Succeeded => "succeeded",
            JobState::Failed => "failed",
            JobState::Canceled => "canceled",
        }
    }
}

/// Why a job failed: the same stable codes as HTTP errors (docs/contracts.md §6).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct JobError {
    pub code: String,
    pub detail: String,
    /// Whether submitting the same request again may succeed.
    pub retryable: bool,
}

impl JobError {
    pub fn new(code: &str, detail: impl Into<String>) -> Self {
        Self { code: code.into(), detail: detail.into(), retryable: is_retryable(code) }
    }
}

/// A job's default result encoding, as the request named it (`format`, `dancer` query).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ResultFormat {
    pub format: String,
    pub dancer: Option<String>,
}

/// A job as stored and as answered by `GET /v1/jobs/{id}` (plus `queue_position` and links).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct JobRecord {
    pub id: String,
    pub state: JobState,
    /// 0…1: 0.05 once features are ready, then linear in denoising steps, 1 when succeeded.
    pub progress: f32,
    pub created_at_ms: u64,
    pub updated_at_ms: u64,
    /// Content address of the result (known from the request, before generation).
    pub result_key: ResultKey,
    /// The encoding `GET …/result` uses when the query names none.
    pub format: ResultFormat,
    pub model: String,
    pub model_version: String,
    /// The options as resolved against the model (what was hashed into `result_key`).
    pub options: GenerateOptions,
    pub error: Option<JobError>,
}

/// Share of the progress bar given to decoding and features (the rest is denoising).
const FEATURES_PROGRESS: f32 = 0.05;

fn now_ms() -> u64 {
    SystemTime::now().duration_since(UNIX_EPOCH).map_or(0, |d| d.as_millis() as u64)
}

impl JobRecord {
    /// Applies an engine progress event (the first one means a worker took the job).
    fn advance(&mut self, event: Progress) {
        if self.state.is_terminal() {
            return;
        }
        self.state = JobState::Running;
        self.progress = match event {
            Progress::FeaturesReady => FEATURES_PROGRESS,
            Progress::Denoising { step, of } => {
                FEATURES_PROGRESS + (1.0 - FEATURES_PROGRESS) * step as f32 / of.max(1) as f32
            }
            Progress::Done => 1.0,
        }
        .max(self.progress);
        self.updated_at_ms = now_ms();
    }

    pub(crate) fn end(&mut self, state: JobState, error: Option<JobError>) {
        self.state = state;
        if state == JobState::Succeeded {
            self.progress = 1.0;
        }
        self.error = error;
        self.updated_at_ms = now_ms();
    }
}

/// A job this replica is running.
struct LiveJob {
    status: watch::Sender<JobRecord>,
    cancel: CancelToken,
    /// Submission order, for queue positions.
    seq: u64,
}

/// The jobs of this replica, and the store every replica's finished jobs are in.
pub struct JobRegistry {
    store: std::sync::Arc<dyn Store>,
    /// A std `Mutex`: held only for map operations, never across an `.await`.
    live: Mutex<HashMap<String, LiveJob>>,
    next_seq: AtomicU64,
    /// Serialises the check-then-create of `Idempotency-Key` requests so two concurrent
    /// retries of one request cannot both create a job.
    pub(crate) idempotency_lock: tokio::sync::Mutex<()>,
}

fn job_key(id: &str) -> Result<StoreKey, StoreError> {
    StoreKey::new(format!("jobs/{id}.json"))
}

/// Job ids are UUIDv4 in simple form (32 lowercase hex digits).
pub fn is_job_id(id: &str) -> bool {
    id.len() == 32 && id.bytes().all(|b| b.is_ascii_digit() || (b'a'..=b'f').contains(&b))
}

impl JobRegistry {
    pub fn new(store: std::sync::Arc<dyn Store>) -> Self {
        Self {
            store,
            live: Mutex::new(HashMap::new()),
            next_seq: AtomicU64::new(0),
            idempotency_lock: tokio::sync::Mutex::new(()),
        }
    }

    fn live(&self) -> std::sync::MutexGuard<'_, HashMap<String, LiveJob>> {
        self.live.lock().unwrap_or_else(|poisoned| poisoned.into_inner())
    }

    pub fn active_count(&self) -> usize {
        self.live().len()
    }

    /// A new queued job record (not yet registered).
    pub fn new_record(
        result_key: ResultKey,
        format: ResultFormat,
        model: String,
        model_version: String,
        options: GenerateOptions,
    ) -> JobRecord {
        let now = now_ms();
        JobRecord {
            id: uuid::Uuid::new_v4().simple().to_string(),
            state: JobState::Queued,
            progress: 0.0,
            created_at_ms: now,
            updated_at_ms: now,
            result_key,
            format,
            model,
            model_version,
            options,
            error: None,
        }
    }

    /// Writes a record to the store.
    pub async fn persist(&self, record: &JobRecord) -> Result<(), StoreError> {
        let bytes = serde_json::to_vec(record).expect("a job record always serialises");
        self.store.put(&job_key(&record.id)?, Bytes::from(bytes)).await
    }

    /// Registers a job that is now running here; `cancel` stops its generation.
    pub fn track(&self, record: JobRecord, cancel: CancelToken) {
        let seq = self.next_seq.fetch_add(1, Ordering::Relaxed);
        let (status, _) = watch::channel(record.clone());
        self.live().insert(record.id.clone(), LiveJob { status, cancel, seq });
    }

    /// Drops a live job that never reached the engine (its submission was refused).
    pub fn forget(&self, id: &str) {
        self.live().remove(id);
    }

    /// A progress event of a live job.
    pub fn advance(&self, id: &str, event: Progress) {
        if let Some(job) = self.live().get(id) {
            job.status.send_modify(|record| record.advance(event));
        }
    }

    /// Ends a live job (unless it was already canceled), persists and forgets it.
    pub async fn end(&self, id: &str, state: JobState, error: Option<JobError>) -> Result<(), StoreError> {
        let ended = {
            let live = self.live();
            let Some(job) = live.get(id) else { return Ok(()) };
            job.status.send_if_modified(|record| {
                if record.state.is_terminal() {
                    return false;
                }
                record.end(state, error);
                true
            });
            let record = job.status.borrow().clone();
            record
        };
        let persisted = self.persist(&ended).await;
        self.live().remove(id);
        persisted
    }

    /// Cancels a live job: it is `canceled` at once, its worker stops at the next step.
    /// Returns the record, live or stored; `None` for an unknown id.
    pub async fn cancel(&self, id: &str) -> Result<Option<JobRecord>, StoreError> {
        let canceled = {
            let live = self.live();
            live.get(id).map(|job| {
                job.cancel.cancel();
                job.status.send_if_modified(|record| {
                    if record.state.is_terminal() {
                        return false;
                    }
                    record.end(JobState::Canceled, Some(JobError::new("canceled", "canceled by the client")));
                    true
                });
                let record = job.status.borrow().clone();
                record
            })
        };
        match canceled {
            Some(record) => {
                self.persist(&record).await?;
                Ok(Some(record))
            }
            None => self.get(id).await,
        }
    }

    /// The job's current record, from memory if live here, else from the store.
    pub async fn get(&self, id: &str) -> Result<Option<JobRecord>, StoreError> {
        if let Some(job) = self.live().get(id) {
            return Ok(Some(job.status.borrow().clone()));
        }
        if !is_job_id(id) {
            return Ok(None);
        }
        match self.store.get(&job_key(id)?).await? {
            Some(bytes) => serde_json::from_slice(&bytes)
                .map(Some)
                .map_err(|e| StoreError::Backend(format!("job record {id} is unreadable: {e}"))),
            None => Ok(None),
        }
    }

    /// A receiver of every change of a live job; `None` if it is not live here.
    pub fn subscribe(&self, id: &str) -> Option<watch::Receiver<JobRecord>> {
        self.live().get(id).map(|job| job.status.subscribe())
    }

    /// Jobs of this replica queued before `id` and not yet started (0 = next; `None` = not
    /// queued here).
    pub fn queue_position(&self, id: &str) -> Option<usize> {
        let live = self.live();
        let job = live.get(id)?;
        if job.status.borrow().state != JobState::Queued {
            return None;
        }
        Some(live.values().filter(|other| other.seq < job.seq && other.status.borrow().state == JobState::Queued).count())
    }

    /// At start: every stored job still queued or running was interrupted by a restart.
    /// Returns how many were marked failed.
    pub async fn recover_interrupted(&self) -> Result<usize, StoreError> {
        let mut recovered = 0;
        for key in self.store.list(&StoreKey::new("jobs")?).await? {
            let Some(bytes) = self.store.get(&key).await? else { continue };
            let Ok(mut record) = serde_json::from_slice::<JobRecord>(&bytes) else {
                tracing::warn!(%key, "skipping an unreadable job record");
                continue;
            };
            if !record.state.is_terminal() {
                record.end(JobState::Failed, Some(JobError::new("interrupted", "the server restarted while the job was pending; submit it again")));
                self.persist(&record).await?;
                recovered += 1;
            }
        }
        Ok(recovered)
    }

    /// At shutdown: waits up to `grace` for live jobs, then cancels the rest and records them
    /// as failed and retryable (`interrupted`).
    pub async fn drain(&self, grace: Duration) {
        let deadline = tokio::time::Instant::now() + grace;
        while self.active_count() > 0 && tokio::time::Instant::now() < deadline {
            tokio::time::sleep(Duration::from_millis(50)).await;
        }
        let remaining: Vec<String> = self.live().keys().cloned().collect();
        for id in remaining {
            if let Some(job) = self.live().get(&id) {
                job.cancel.cancel();
            }
            let error = JobError::new("interrupted", "the server shut down before the job finished; submit it again");
            if let Err(e) = self.end(&id, JobState::Failed, Some(error)).await {
                tracing::error!(job = %id, error = %e, "could not record an interrupted job");
            }
        }
    }
}
