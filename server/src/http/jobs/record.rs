//! A job's public record: its state, progress, error and what it was asked, as stored and as
//! answered by `GET /v1/jobs/{id}`.

use std::time::{SystemTime, UNIX_EPOCH};

use serde::{Deserialize, Serialize};

use crate::http::extract::ResultQuery;
use crate::http::problem::is_retryable;
use crate::http::results::{ResultKey, ResultSum};
use duodance_engine::{GenerateOptions, Progress};
use duodance_error_code::ErrorCode;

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
    pub code: ErrorCode,
    pub detail: String,
    /// Whether submitting the same request again may succeed.
    pub retryable: bool,
}

impl JobError {
    pub fn new(code: ErrorCode, detail: impl Into<String>) -> Self {
        Self { code, detail: detail.into(), retryable: is_retryable(code) }
    }
}

/// A job's default result encoding, as the request named it (the `format`, `dancer`,
/// `in_place`, `rig`, `root_bone` and `skeleton_only` query). The options the request left out are not written,
/// so records of jobs that had none read the same.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ResultFormat {
    pub format: String,
    pub dancer: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub in_place: Option<bool>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rig: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub root_bone: Option<bool>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub skeleton_only: Option<bool>,
}

impl ResultFormat {
    /// The encoding a job's creating query names (`json` when it names no format).
    pub fn of(query: ResultQuery) -> Self {
        let ResultQuery { format, dancer, in_place, rig, root_bone, skeleton_only } = query;
        Self { format: format.unwrap_or_else(|| "json".into()), dancer, in_place, rig, root_bone, skeleton_only }
    }

    /// The encoding of a result fetch: the fetch's own query when it names a format, else this
    /// job's encoding with whatever options the fetch adds or changes.
    pub fn fetched_with(&self, query: ResultQuery) -> ResultQuery {
        if query.format.is_some() {
            return query;
        }
        ResultQuery {
            format: Some(self.format.clone()),
            dancer: query.dancer.or_else(|| self.dancer.clone()),
            in_place: query.in_place.or(self.in_place),
            rig: query.rig.or_else(|| self.rig.clone()),
            root_bone: query.root_bone.or(self.root_bone),
            skeleton_only: query.skeleton_only.or(self.skeleton_only),
        }
    }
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

/// What the store keeps of a job beside its public record.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct JobMeta {
    /// Opaque id of the API key that created the job (`AppState::tenant`); `None` when it was
    /// created without authentication, and then every caller may see it.
    #[serde(default)]
    pub tenant: Option<String>,
    /// Length and digest of the stored result, from the moment the job succeeded.
    #[serde(default)]
    pub result: Option<ResultSum>,
}

/// A job as found: the record answered and what the store keeps beside it.
#[derive(Debug, Clone)]
pub struct Job {
    pub record: JobRecord,
    pub meta: JobMeta,
}

pub(super) fn now_ms() -> u64 {
    SystemTime::now().duration_since(UNIX_EPOCH).map_or(0, |d| d.as_millis() as u64)
}

impl JobRecord {
    /// Applies an engine progress event (the first one means a worker took the job).
    pub(super) fn advance(&mut self, event: Progress) {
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

/// The error of a pending job whose owner stopped without recording its end.
pub(super) fn interrupted_error() -> JobError {
    JobError::new(
        ErrorCode::Interrupted,
        "the server running the job stopped, restarted or could not record its end while it was pending; submit it \
         again",
    )
}

/// Job ids are UUIDv4 in simple form (32 lowercase hex digits).
pub fn is_job_id(id: &str) -> bool {
    id.len() == 32 && id.bytes().all(|b| b.is_ascii_digit() || (b'a'..=b'f').contains(&b))
}
