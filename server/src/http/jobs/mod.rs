//! Asynchronous jobs: a generation that outlives its request, observed by polling or SSE.
//!
//! Live jobs are in memory (a `watch` channel each, so SSE streams on the owning replica see
//! every change without polling). Every job's record is also written to the store when it is
//! created, while it is pending (state and progress at most once per [`SYNC_INTERVAL`], and a
//! heartbeat every [`HEARTBEAT_INTERVAL`] even without change) and when it ends, so finished jobs
//! survive a restart and any replica sharing the store can answer for it, progress included.
//!
//! Each stored record names its owner (replica instance id + a per-process incarnation id) and
//! the owner's last heartbeat. A pending record whose heartbeat is older than [`STALE_AFTER`], or
//! that this very replica wrote but is not running (an earlier incarnation's, or one whose end
//! could not be written), has no live owner: it is answered, and at start recorded, as failed
//! with the retryable code `interrupted`, never left "running" forever. Jobs other replicas are
//! running keep fresh heartbeats and are left alone. Replica clocks must agree to well within
//! [`STALE_AFTER`].
//!
//! Access: a job belongs to the API key that created it ([`JobMeta::tenant`]); with `--api-keys`
//! set, another key finds no such job. Records are read at most [`MAX_RECORD_BYTES`]; one that
//! cannot be read is answered `job_record_damaged` and skipped at start.

mod ownership;
mod record;
mod registry;
pub mod routes;

pub use ownership::{HEARTBEAT_INTERVAL, STALE_AFTER, SYNC_INTERVAL};
pub use record::{is_job_id, Job, JobError, JobMeta, JobRecord, JobState, ResultFormat};
pub use registry::{JobRegistry, MAX_RECORD_BYTES};
