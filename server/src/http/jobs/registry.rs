//! The jobs of this replica — live ones in memory, each behind a `watch` channel — and their
//! records in the store: created, synced while pending, ended, read back by any replica.

use std::collections::HashMap;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use bytes::Bytes;
use tokio::sync::watch;

use super::ownership::{has_live_owner, visible, JobOwner, StoredJob, HEARTBEAT_INTERVAL, SYNC_INTERVAL};
use super::record::{interrupted_error, is_job_id, now_ms, Job, JobError, JobMeta, JobRecord, JobState, ResultFormat};
use crate::http::problem::ApiError;
use crate::http::results::{ResultKey, ResultSum};
use crate::store::{Store, StoreError, StoreKey};
use duodance_engine::{CancellationToken, GenerateOptions, Progress};
use duodance_error_code::ErrorCode;

/// Largest job or idempotency record read, bytes. A record is about 1 KB (its options are a
/// handful of numbers); anything near this limit was not written by the service.
pub const MAX_RECORD_BYTES: u64 = 64 * 1024;

/// The last store write of a live job; its mutex serialises that job's writes, so a periodic
/// write can never land after (and hide) the final one.
#[derive(Debug)]
struct LastWrite {
    state: JobState,
    progress: f32,
    /// `None` until the job's first record is written (by the submitting request).
    at: Option<tokio::time::Instant>,
}

impl LastWrite {
    /// Whether a periodic write of `record` is due at `now`: never before the first write or
    /// after the end (those are written by their own calls), else when it changed and
    /// [`SYNC_INTERVAL`] has passed, or when [`HEARTBEAT_INTERVAL`] has.
    fn sync_due(&self, record: &JobRecord, now: tokio::time::Instant) -> bool {
        let Some(at) = self.at else { return false };
        let since = now.saturating_duration_since(at);
        let changed = record.state != self.state || record.progress != self.progress;
        !record.state.is_terminal() && ((changed && since >= SYNC_INTERVAL) || since >= HEARTBEAT_INTERVAL)
    }
}

/// A job this replica is running.
struct LiveJob {
    status: watch::Sender<JobRecord>,
    cancel: CancellationToken,
    /// Submission order, for queue positions.
    seq: u64,
    last_write: Arc<tokio::sync::Mutex<LastWrite>>,
    tenant: Option<String>,
}

impl LiveJob {
    fn writer(&self) -> LiveWriter {
        LiveWriter { status: self.status.subscribe(), last_write: self.last_write.clone(), tenant: self.tenant.clone() }
    }
}

/// What a store write of a live job needs, taken out of the live map (which no `.await` holds).
struct LiveWriter {
    status: watch::Receiver<JobRecord>,
    last_write: Arc<tokio::sync::Mutex<LastWrite>>,
    tenant: Option<String>,
}

/// Which writes of a live job [`JobRegistry::write_live`] makes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum WriteWhen {
    /// Now (a job's first record; its end goes through [`JobRegistry::persist_end`]).
    Always,
    /// Only a pending record that changed, or whose heartbeat is due ([`JobRegistry::sync_to_store`]).
    SyncDue,
}

/// The jobs of this replica, and the store every replica's finished jobs are in.
pub struct JobRegistry {
    store: Arc<dyn Store>,
    /// This replica's id and this process's incarnation, written as every record's owner.
    instance: String,
    incarnation: String,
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

impl JobRegistry {
    /// Jobs of the replica `instance` (unique among the replicas sharing `store`).
    pub fn new(store: Arc<dyn Store>, instance: String) -> Self {
        Self {
            store,
            instance,
            incarnation: uuid::Uuid::new_v4().simple().to_string(),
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

    /// Writes a record to the store, owned by this process, heartbeat now. A live job's
    /// record is written by `write_live` or `persist_end` instead, which order its writes.
    pub async fn persist(&self, record: &JobRecord, meta: &JobMeta) -> Result<(), StoreError> {
        let stored = StoredJob {
            record: record.clone(),
            owner: Some(JobOwner {
                instance: self.instance.clone(),
                incarnation: self.incarnation.clone(),
                heartbeat_at_ms: now_ms(),
            }),
            meta: meta.clone(),
        };
        let bytes = serde_json::to_vec(&stored).expect("a job record always serialises");
        self.store.put(&job_key(&record.id)?, Bytes::from(bytes)).await
    }

    /// Registers a job of `tenant` that is now running here; `cancel` stops its generation.
    /// Its record reaches the store with the first [`Self::write_created`].
    pub fn track(&self, record: JobRecord, tenant: Option<String>, cancel: CancellationToken) {
        let seq = self.next_seq.fetch_add(1, Ordering::Relaxed);
        let last_write = LastWrite { state: record.state, progress: record.progress, at: None };
        let (status, _) = watch::channel(record.clone());
        let last_write = Arc::new(tokio::sync::Mutex::new(last_write));
        self.live().insert(record.id.clone(), LiveJob { status, cancel, seq, last_write, tenant });
    }

    fn writer(&self, id: &str) -> Option<LiveWriter> {
        self.live().get(id).map(LiveJob::writer)
    }

    /// Writes a live job's pending record (`when` decides whether it is due), after every
    /// earlier write of the job has finished. Returns whether it wrote.
    async fn write_live(&self, writer: &LiveWriter, when: WriteWhen) -> Result<bool, StoreError> {
        let mut last = writer.last_write.lock().await;
        // Read under the lock: a record that ended meanwhile was written by `persist_end`.
        let record = writer.status.borrow().clone();
        if when == WriteWhen::SyncDue && !last.sync_due(&record, tokio::time::Instant::now()) {
            return Ok(false);
        }
        self.persist(&record, &JobMeta { tenant: writer.tenant.clone(), result: None }).await?;
        *last = LastWrite { state: record.state, progress: record.progress, at: Some(tokio::time::Instant::now()) };
        Ok(true)
    }

    /// Writes the first record of a job just [`Self::track`]ed (from then on it is synced).
    pub async fn write_created(&self, id: &str) -> Result<(), StoreError> {
        match self.writer(id) {
            Some(writer) => self.write_live(&writer, WriteWhen::Always).await.map(|_| ()),
            None => Ok(()),
        }
    }

    /// Until `shutdown` and the end of the last live job: writes each pending job's state and
    /// progress when changed (at most once per [`SYNC_INTERVAL`]) and its heartbeat every
    /// [`HEARTBEAT_INTERVAL`], so other replicas report it as it is and never recover it.
    pub async fn sync_to_store(self: Arc<Self>, shutdown: tokio_util::sync::CancellationToken) {
        let mut tick = tokio::time::interval(SYNC_INTERVAL);
        tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
        loop {
            tick.tick().await;
            let writers: Vec<(String, LiveWriter)> = {
                let live = self.live();
                if shutdown.is_cancelled() && live.is_empty() {
                    return;
                }
                live.iter().map(|(id, job)| (id.clone(), job.writer())).collect()
            };
            // Concurrently: one slow write must not delay the other jobs' heartbeats.
            let registry = &self;
            let writes = writers.iter().map(|(id, writer)| async move {
                if let Err(e) = registry.write_live(writer, WriteWhen::SyncDue).await {
                    tracing::warn!(job = %id, error = %e, "could not write a job's progress to the store");
                }
            });
            futures_util::future::join_all(writes).await;
        }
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

    /// Ends a live job (unless it was already canceled), persists and forgets it; `result` is
    /// the sum of the stored result of a job that succeeded.
    pub async fn end(
        &self,
        id: &str,
        state: JobState,
        error: Option<JobError>,
        result: Option<ResultSum>,
    ) -> Result<(), StoreError> {
        let Some(writer) = self.live().get(id).map(LiveJob::writer) else { return Ok(()) };
        let persisted = self.persist_end(id, &writer, |record| record.end(state, error), result).await;
        self.live().remove(id);
        persisted.map(|_| ())
    }

    /// Writes the end that `finish` makes of a live job's pending record, then publishes it,
    /// both under the job's write lock: a client never sees an end the store does not hold yet (a
    /// crash in between would turn an acknowledged `succeeded` back into `queued`), and no
    /// progress write lands after it. The end is published even when the store refuses it: the
    /// job did end, and its watchers wait for that. Returns the ended record, `None` if the job
    /// had already ended.
    async fn persist_end(
        &self,
        id: &str,
        writer: &LiveWriter,
        finish: impl FnOnce(&mut JobRecord),
        result: Option<ResultSum>,
    ) -> Result<Option<JobRecord>, StoreError> {
        let mut last = writer.last_write.lock().await;
        let mut record = writer.status.borrow().clone();
        if record.state.is_terminal() {
            return Ok(None);
        }
        finish(&mut record);
        let result = result.filter(|_| record.state == JobState::Succeeded);
        let persisted = self.persist(&record, &JobMeta { tenant: writer.tenant.clone(), result }).await;
        if persisted.is_ok() {
            *last = LastWrite { state: record.state, progress: record.progress, at: Some(tokio::time::Instant::now()) };
        }
        if let Some(job) = self.live().get(id) {
            job.status.send_if_modified(|current| {
                let pending = !current.state.is_terminal();
                if pending {
                    *current = record.clone();
                }
                pending
            });
        }
        persisted.map(|()| Some(record))
    }

    /// Cancels a live job of `caller`: it is `canceled` at once, its worker stops at the next
    /// step. Returns the record, live or stored; `None` for an id unknown to `caller`.
    pub async fn cancel(&self, id: &str, caller: Option<&str>) -> Result<Option<JobRecord>, ApiError> {
        let writer = {
            let live = self.live();
            live.get(id).filter(|job| visible(job.tenant.as_deref(), caller)).map(|job| {
                job.cancel.cancel();
                job.writer()
            })
        };
        let Some(writer) = writer else { return Ok(self.get(id, caller).await?.map(|job| job.record)) };
        let canceled = |record: &mut JobRecord| {
            record.end(JobState::Canceled, Some(JobError::new(ErrorCode::Canceled, "canceled by the client")))
        };
        match self.persist_end(id, &writer, canceled, None).await? {
            Some(record) => Ok(Some(record)),
            // It ended first (or its worker's cancel did): as it is now.
            None => Ok(Some(writer.status.borrow().clone())),
        }
    }

    /// The stored record at `key`; `Err(why)` when it cannot be read as one.
    async fn read_stored(&self, key: &StoreKey) -> Result<Option<Result<StoredJob, String>>, StoreError> {
        let bytes = match self.store.get_capped(key, MAX_RECORD_BYTES).await {
            Ok(Some(bytes)) => bytes,
            Ok(None) => return Ok(None),
            Err(StoreError::TooLarge { .. }) => return Ok(Some(Err(format!("over {MAX_RECORD_BYTES} bytes")))),
            Err(e) => return Err(e),
        };
        Ok(Some(serde_json::from_slice(&bytes).map_err(|e| e.to_string())))
    }

    /// The job as `caller` may see it, from memory if live here, else from the store (where a
    /// pending record without a live owner reads as failed, `interrupted`); `None` for an id
    /// unknown to `caller`.
    pub async fn get(&self, id: &str, caller: Option<&str>) -> Result<Option<Job>, ApiError> {
        if let Some(job) = self.live().get(id) {
            if !visible(job.tenant.as_deref(), caller) {
                return Ok(None);
            }
            let meta = JobMeta { tenant: job.tenant.clone(), result: None };
            return Ok(Some(Job { record: job.status.borrow().clone(), meta }));
        }
        if !is_job_id(id) {
            return Ok(None);
        }
        let mut stored = match self.read_stored(&job_key(id)?).await? {
            None => return Ok(None),
            Some(Ok(stored)) => stored,
            Some(Err(why)) => {
                tracing::warn!(job = id, damage = %why, "a job record cannot be read");
                return Err(ApiError::JobRecordDamaged(id.to_owned()));
            }
        };
        if !visible(stored.meta.tenant.as_deref(), caller) {
            return Ok(None);
        }
        if !stored.record.state.is_terminal() && !has_live_owner(&stored, &self.instance, now_ms()) {
            stored.record.end(JobState::Failed, Some(interrupted_error()));
        }
        Ok(Some(Job { record: stored.record, meta: stored.meta }))
    }

    /// Records a succeeded job whose stored result is `damage` (missing, truncated, altered)
    /// as failed with the retryable code `result_damaged`: the service keeps no inputs to make it
    /// again, but resubmitting the request does (its `Idempotency-Key` included).
    pub async fn fail_lost_result(&self, job: &Job, damage: &str) -> Result<JobRecord, StoreError> {
        let mut record = job.record.clone();
        let detail = format!("the stored result is {damage}; submit the request again");
        record.end(JobState::Failed, Some(JobError::new(ErrorCode::ResultDamaged, detail)));
        self.persist(&record, &JobMeta { tenant: job.meta.tenant.clone(), result: None }).await?;
        Ok(record)
    }

    /// A receiver of every change of a live job of `caller`; `None` if it is not live here.
    pub fn subscribe(&self, id: &str, caller: Option<&str>) -> Option<watch::Receiver<JobRecord>> {
        self.live().get(id).filter(|job| visible(job.tenant.as_deref(), caller)).map(|job| job.status.subscribe())
    }

    /// Jobs of this replica queued before `id` and not yet started (0 = next; `None` = not
    /// queued here).
    pub fn queue_position(&self, id: &str) -> Option<usize> {
        let live = self.live();
        let job = live.get(id)?;
        if job.status.borrow().state != JobState::Queued {
            return None;
        }
        Some(
            live.values()
                .filter(|other| other.seq < job.seq && other.status.borrow().state == JobState::Queued)
                .count(),
        )
    }

    /// At start: records as failed (`interrupted`, retryable) every stored pending job without
    /// a live owner — stale heartbeat, or left by this replica's previous run. Jobs that other
    /// replicas are running are left to them. A record that cannot be read or rewritten (a full
    /// store) is logged and skipped: reads answer it as it is ([`Self::get`]), so the server
    /// starts anyway. Returns how many were marked failed; fails only if `jobs` cannot be listed.
    pub async fn recover_interrupted(&self) -> Result<usize, StoreError> {
        let mut recovered = 0;
        for key in self.store.list(&StoreKey::new("jobs")?).await? {
            let mut stored = match self.read_stored(&key).await {
                Ok(Some(Ok(stored))) => stored,
                Ok(None) => continue,
                Ok(Some(Err(why))) => {
                    tracing::warn!(%key, damage = %why, "skipping an unreadable job record");
                    continue;
                }
                Err(e) => {
                    tracing::warn!(%key, error = %e, "skipping a job record the store cannot read now");
                    continue;
                }
            };
            if !stored.record.state.is_terminal() && !has_live_owner(&stored, &self.instance, now_ms()) {
                stored.record.end(JobState::Failed, Some(interrupted_error()));
                match self.persist(&stored.record, &stored.meta).await {
                    Ok(()) => recovered += 1,
                    Err(e) => tracing::warn!(%key, error = %e, "cannot record an interrupted job now; it reads as one"),
                }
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
            let error =
                JobError::new(ErrorCode::Interrupted, "the server shut down before the job finished; submit it again");
            if let Err(e) = self.end(&id, JobState::Failed, Some(error), None).await {
                tracing::error!(job = %id, error = %e, "could not record an interrupted job");
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::ownership::STALE_AFTER;
    use super::*;
    use crate::store::LocalDirStore;

    struct TempDir(std::path::PathBuf);

    impl Drop for TempDir {
        fn drop(&mut self) {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }

    async fn shared_store() -> (Arc<dyn Store>, TempDir) {
        let dir = std::env::temp_dir().join(format!("duodance-jobs-test-{}", uuid::Uuid::new_v4().simple()));
        let store: Arc<dyn Store> = Arc::new(LocalDirStore::open(&dir).await.unwrap());
        (store, TempDir(dir))
    }

    fn queued_record() -> JobRecord {
        let key = ResultKey::parse(&"ab".repeat(32)).expect("a 64-digit hex key");
        let format = ResultFormat::of(Default::default());
        JobRegistry::new_record(key, format, "tiny".into(), "1".into(), GenerateOptions::default())
    }

    /// Stores `record` as pending, owned by `owner`, with a heartbeat `age` ago.
    async fn store_pending(store: &Arc<dyn Store>, record: &JobRecord, owner: Option<(&str, &str)>, age: Duration) {
        let heartbeat_at_ms = now_ms() - age.as_millis() as u64;
        let mut record = record.clone();
        record.updated_at_ms = heartbeat_at_ms;
        let owner = owner.map(|(instance, incarnation)| JobOwner {
            instance: instance.into(),
            incarnation: incarnation.into(),
            heartbeat_at_ms,
        });
        let bytes = serde_json::to_vec(&StoredJob { record, owner, meta: JobMeta::default() }).unwrap();
        store.put(&job_key(&record_id(&bytes)).unwrap(), Bytes::from(bytes)).await.unwrap();
    }

    fn record_id(stored: &[u8]) -> String {
        serde_json::from_slice::<JobRecord>(stored).unwrap().id
    }

    async fn stored_state(store: &Arc<dyn Store>, id: &str) -> JobState {
        let bytes = store.get(&job_key(id).unwrap()).await.unwrap().unwrap();
        serde_json::from_slice::<JobRecord>(&bytes).unwrap().state
    }

    #[tokio::test]
    async fn recovery_fails_only_jobs_without_a_live_owner() {
        let (store, _dir) = shared_store().await;
        let fresh = Duration::from_secs(1);
        let stale = STALE_AFTER + Duration::from_secs(5);
        let other_replica_running = queued_record();
        store_pending(&store, &other_replica_running, Some(("b:8080", "run-1")), fresh).await;
        let other_replica_dead = queued_record();
        store_pending(&store, &other_replica_dead, Some(("c:8080", "run-1")), stale).await;
        let my_previous_run = queued_record();
        store_pending(&store, &my_previous_run, Some(("a:8080", "run-0")), fresh).await;
        let legacy_without_owner = queued_record();
        store_pending(&store, &legacy_without_owner, None, stale).await;

        let replica_a = JobRegistry::new(store.clone(), "a:8080".into());
        assert_eq!(replica_a.recover_interrupted().await.unwrap(), 3);
        assert_eq!(stored_state(&store, &other_replica_running.id).await, JobState::Queued);
        for id in [&other_replica_dead.id, &my_previous_run.id, &legacy_without_owner.id] {
            assert_eq!(stored_state(&store, id).await, JobState::Failed);
            let error = replica_a.get(id, None).await.unwrap().unwrap().record.error.unwrap();
            assert_eq!((error.code, error.retryable), (ErrorCode::Interrupted, true));
        }
    }

    #[tokio::test]
    async fn a_pending_job_whose_owner_went_silent_reads_as_interrupted_everywhere() {
        let (store, _dir) = shared_store().await;
        let record = queued_record();
        store_pending(&store, &record, Some(("b:8080", "run-1")), STALE_AFTER + Duration::from_secs(1)).await;
        let reader = JobRegistry::new(store.clone(), "a:8080".into());
        let seen = reader.get(&record.id, None).await.unwrap().unwrap().record;
        assert_eq!(seen.state, JobState::Failed);
        assert_eq!(seen.error.unwrap().code, ErrorCode::Interrupted);
    }

    #[test]
    fn periodic_writes_are_bounded_in_rate_and_heartbeat_while_idle() {
        let written_at = tokio::time::Instant::now();
        let last = LastWrite { state: JobState::Running, progress: 0.5, at: Some(written_at) };
        let mut same = queued_record();
        (same.state, same.progress) = (JobState::Running, 0.5);
        let mut moved = same.clone();
        moved.progress = 0.6;
        let after = |d: Duration| written_at + d;
        assert!(!last.sync_due(&moved, after(SYNC_INTERVAL - Duration::from_millis(1))));
        assert!(last.sync_due(&moved, after(SYNC_INTERVAL)));
        assert!(!last.sync_due(&same, after(HEARTBEAT_INTERVAL - Duration::from_millis(1))));
        assert!(last.sync_due(&same, after(HEARTBEAT_INTERVAL)));
        let mut ended = moved.clone();
        ended.end(JobState::Succeeded, None);
        assert!(!last.sync_due(&ended, after(HEARTBEAT_INTERVAL)));
        let never_written = LastWrite { at: None, ..last };
        assert!(!never_written.sync_due(&moved, after(HEARTBEAT_INTERVAL)));
    }

    #[tokio::test]
    async fn other_replicas_see_the_owners_progress_and_end() {
        let (store, _dir) = shared_store().await;
        let owner = JobRegistry::new(store.clone(), "a:8080".into());
        let other = JobRegistry::new(store.clone(), "b:8080".into());
        let record = queued_record();
        owner.track(record.clone(), None, CancellationToken::new());
        owner.write_created(&record.id).await.unwrap();
        assert_eq!(other.get(&record.id, None).await.unwrap().unwrap().record.state, JobState::Queued);
        let writer = owner.writer(&record.id).unwrap();
        owner.advance(&record.id, Progress::Denoising { step: 1, of: 2 });
        // Written just now: the periodic write waits for SYNC_INTERVAL.
        assert!(!owner.write_live(&writer, WriteWhen::SyncDue).await.unwrap());
        tokio::time::sleep(SYNC_INTERVAL).await;
        assert!(owner.write_live(&writer, WriteWhen::SyncDue).await.unwrap());
        let seen = other.get(&record.id, None).await.unwrap().unwrap().record;
        assert_eq!(seen.state, JobState::Running);
        assert!((seen.progress - 0.525).abs() < 1e-6, "{}", seen.progress);
        let sum = ResultSum { bytes: 3, sha256: "0".repeat(64) };
        owner.end(&record.id, JobState::Succeeded, None, Some(sum.clone())).await.unwrap();
        // A periodic write racing the end never puts the job back to running.
        assert!(!owner.write_live(&writer, WriteWhen::SyncDue).await.unwrap());
        let seen = other.get(&record.id, None).await.unwrap().unwrap();
        assert_eq!(seen.record.state, JobState::Succeeded);
        assert_eq!(seen.meta.result, Some(sum));
    }

    /// A store over a directory whose writes can be made to fail as a full disk's do.
    struct FillableStore {
        inner: LocalDirStore,
        full: std::sync::atomic::AtomicBool,
    }

    #[async_trait::async_trait]
    impl Store for FillableStore {
        async fn get_capped(&self, key: &StoreKey, limit_bytes: u64) -> Result<Option<Bytes>, StoreError> {
            self.inner.get_capped(key, limit_bytes).await
        }

        async fn put(&self, key: &StoreKey, value: Bytes) -> Result<(), StoreError> {
            if self.full.load(Ordering::SeqCst) {
                return Err(StoreError::Io { key: key.to_string(), source: std::io::ErrorKind::StorageFull.into() });
            }
            self.inner.put(key, value).await
        }

        async fn list(&self, prefix: &StoreKey) -> Result<Vec<StoreKey>, StoreError> {
            self.inner.list(prefix).await
        }

        async fn probe(&self) -> Result<(), StoreError> {
            self.put(&StoreKey::new("probe").unwrap(), Bytes::new()).await
        }
    }

    async fn fillable_store() -> (Arc<FillableStore>, TempDir) {
        let dir = std::env::temp_dir().join(format!("duodance-jobs-test-{}", uuid::Uuid::new_v4().simple()));
        let inner = LocalDirStore::open(&dir).await.unwrap();
        (Arc::new(FillableStore { inner, full: false.into() }), TempDir(dir))
    }

    #[tokio::test]
    async fn damaged_records_are_reported_as_such_and_do_not_stop_the_start() {
        let (store, dir) = shared_store().await;
        let id = |n: u8| format!("{n:032x}");
        let put = |n: u8, bytes: Vec<u8>| {
            let store = store.clone();
            async move { store.put(&job_key(&id(n)).unwrap(), Bytes::from(bytes)).await.unwrap() }
        };
        put(1, b"{ not json".to_vec()).await;
        put(2, vec![b' '; MAX_RECORD_BYTES as usize + 1]).await;
        let mut escaping = serde_json::to_value(queued_record()).unwrap();
        escaping["result_key"] = "../../etc/passwd".into();
        put(3, serde_json::to_vec(&escaping).unwrap()).await;
        std::fs::create_dir_all(dir.0.join(format!("jobs/{}.json", id(4)))).unwrap();
        let pending = queued_record();
        store_pending(&store, &pending, Some(("old:1", "run-0")), STALE_AFTER * 2).await;

        let registry = JobRegistry::new(store.clone(), "a:8080".into());
        assert_eq!(registry.recover_interrupted().await.unwrap(), 1);
        for n in [1, 2, 3] {
            let error = registry.get(&id(n), None).await.unwrap_err();
            assert_eq!(error.code(), ErrorCode::JobRecordDamaged, "record {n}");
            assert!(registry.cancel(&id(n), None).await.is_err());
        }
        assert!(registry.get(&id(4), None).await.unwrap().is_none());
        assert_eq!(stored_state(&store, &pending.id).await, JobState::Failed);
    }

    #[tokio::test]
    async fn a_full_store_neither_stops_the_start_nor_leaves_a_job_running_forever() {
        let (store, _dir) = fillable_store().await;
        let shared: Arc<dyn Store> = store.clone();
        let pending = queued_record();
        store_pending(&shared, &pending, Some(("a:8080", "run-0")), Duration::from_secs(1)).await;
        store.full.store(true, Ordering::SeqCst);
        let registry = JobRegistry::new(shared.clone(), "a:8080".into());
        // Cannot be rewritten now, but reads as what it is.
        assert_eq!(registry.recover_interrupted().await.unwrap(), 0);
        let seen = registry.get(&pending.id, None).await.unwrap().unwrap().record;
        assert_eq!(seen.error.unwrap().code, ErrorCode::Interrupted);

        // A job of this run whose end cannot be written.
        store.full.store(false, Ordering::SeqCst);
        let record = queued_record();
        registry.track(record.clone(), None, CancellationToken::new());
        registry.write_created(&record.id).await.unwrap();
        store.full.store(true, Ordering::SeqCst);
        assert!(registry.end(&record.id, JobState::Succeeded, None, None).await.is_err());
        let seen = registry.get(&record.id, None).await.unwrap().unwrap().record;
        assert_eq!((seen.state, seen.error.unwrap().code), (JobState::Failed, ErrorCode::Interrupted));
    }

    /// A store over a directory whose writes each wait for a permit of `gate`.
    struct GatedStore {
        inner: LocalDirStore,
        gate: tokio::sync::Semaphore,
    }

    #[async_trait::async_trait]
    impl Store for GatedStore {
        async fn get_capped(&self, key: &StoreKey, limit_bytes: u64) -> Result<Option<Bytes>, StoreError> {
            self.inner.get_capped(key, limit_bytes).await
        }

        async fn put(&self, key: &StoreKey, value: Bytes) -> Result<(), StoreError> {
            self.gate.acquire().await.expect("the gate stays open").forget();
            self.inner.put(key, value).await
        }

        async fn list(&self, prefix: &StoreKey) -> Result<Vec<StoreKey>, StoreError> {
            self.inner.list(prefix).await
        }

        async fn probe(&self) -> Result<(), StoreError> {
            Ok(())
        }
    }

    #[tokio::test]
    async fn an_end_is_seen_only_once_the_store_holds_it() {
        let dir = std::env::temp_dir().join(format!("duodance-jobs-test-{}", uuid::Uuid::new_v4().simple()));
        let _cleanup = TempDir(dir.clone());
        let store = Arc::new(GatedStore {
            inner: LocalDirStore::open(&dir).await.unwrap(),
            gate: tokio::sync::Semaphore::new(1),
        });
        let registry = Arc::new(JobRegistry::new(store.clone(), "a:8080".into()));
        for (end, error) in
            [(JobState::Succeeded, None), (JobState::Failed, Some(JobError::new(ErrorCode::Internal, "x")))]
        {
            let record = queued_record();
            registry.track(record.clone(), None, CancellationToken::new());
            registry.write_created(&record.id).await.unwrap();
            let ending = tokio::spawn({
                let (registry, id) = (registry.clone(), record.id.clone());
                async move { registry.end(&id, end, error, None).await }
            });
            tokio::time::sleep(Duration::from_millis(50)).await;
            // The end's write waits at the gate: a crash now would leave the job queued in the
            // store, so no reader may see it ended yet.
            assert_eq!(registry.get(&record.id, None).await.unwrap().unwrap().record.state, JobState::Queued);
            store.gate.add_permits(1);
            ending.await.unwrap().unwrap();
            assert_eq!(registry.get(&record.id, None).await.unwrap().unwrap().record.state, end);
            assert_eq!(stored_state(&(store.clone() as Arc<dyn Store>), &record.id).await, end);
            store.gate.add_permits(1); // the next job's first record
        }
    }

    #[tokio::test]
    async fn with_api_keys_a_job_is_seen_and_canceled_only_by_the_key_that_created_it() {
        let (store, _dir) = shared_store().await;
        let registry = JobRegistry::new(store.clone(), "a:8080".into());
        let (alice, bob) = (Some("alice"), Some("bob"));
        let live = queued_record();
        registry.track(live.clone(), alice.map(Into::into), CancellationToken::new());
        registry.write_created(&live.id).await.unwrap();
        assert!(registry.get(&live.id, bob).await.unwrap().is_none());
        assert!(registry.subscribe(&live.id, bob).is_none());
        assert!(registry.cancel(&live.id, bob).await.unwrap().is_none());
        assert_eq!(registry.get(&live.id, alice).await.unwrap().unwrap().record.state, JobState::Queued);
        // Stored: the same from another replica.
        let other = JobRegistry::new(store.clone(), "b:8080".into());
        assert!(other.get(&live.id, bob).await.unwrap().is_none());
        assert!(other.get(&live.id, alice).await.unwrap().is_some());
        // Without authentication on the server every job is visible; a job made without it is
        // visible to every key.
        assert!(other.get(&live.id, None).await.unwrap().is_some());
        let open = queued_record();
        registry.persist(&open, &JobMeta::default()).await.unwrap();
        assert!(other.get(&open.id, bob).await.unwrap().is_some());
        let canceled = registry.cancel(&live.id, alice).await.unwrap().unwrap();
        assert_eq!(canceled.state, JobState::Canceled);
    }
}
