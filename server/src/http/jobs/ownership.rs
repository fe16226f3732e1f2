//! Who may see a job and who is running it: the tenant (API key) that created it, and the
//! replica that owns a pending job, whose heartbeat tells the others it is alive.

use std::time::Duration;

use serde::{Deserialize, Serialize};

use super::record::{JobMeta, JobRecord};

/// Shortest time between two store writes of one pending job's state and progress: bounds the
/// store traffic to one small PUT per second per job, however fast the denoiser steps.
pub const SYNC_INTERVAL: Duration = Duration::from_secs(1);
/// Longest time between two store writes of a pending job even when nothing changed (a queued
/// job, a slow denoising step): the heartbeat that tells other replicas its owner is alive.
pub const HEARTBEAT_INTERVAL: Duration = Duration::from_secs(5);
/// A pending job whose heartbeat is older than this has no live owner. 12 heartbeats: far more
/// than one slow store write may take (10 s request timeout, 15 s of retries, see
/// `store/s3.rs`), so a live owner is never declared dead by a hiccup of the store.
pub const STALE_AFTER: Duration = Duration::from_secs(60);

/// The replica running a job, as stored beside its record (not part of the API answer).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub(super) struct JobOwner {
    /// The replica's `--instance-id`: stable across its restarts, unique among replicas.
    pub instance: String,
    /// Random per process, so a restarted replica recognises its previous run's jobs.
    pub incarnation: String,
    /// When the owner last wrote the record, ms since the Unix epoch.
    pub heartbeat_at_ms: u64,
}

/// A job record as stored: the record plus its owner and [`JobMeta`]. Records written before
/// owners were stored have none; their `updated_at_ms` then serves as the heartbeat.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub(super) struct StoredJob {
    #[serde(flatten)]
    pub record: JobRecord,
    #[serde(default)]
    pub owner: Option<JobOwner>,
    #[serde(flatten)]
    pub meta: JobMeta,
}

/// Whether a job of `owner` (its tenant) is visible to `caller`: always without authentication
/// on either side, else only to the key that created it.
pub(super) fn visible(owner: Option<&str>, caller: Option<&str>) -> bool {
    match (owner, caller) {
        (Some(owner), Some(caller)) => owner == caller,
        _ => true,
    }
}

/// Whether a pending record read from the store, of a job not live in this process, has a live
/// owner: another replica with a fresh heartbeat. A record of this replica (this run's, whose end
/// could not be written, or an earlier run's) has none.
pub(super) fn has_live_owner(stored: &StoredJob, instance: &str, now_ms: u64) -> bool {
    let heartbeat = stored.owner.as_ref().map_or(stored.record.updated_at_ms, |o| o.heartbeat_at_ms);
    let fresh = now_ms.saturating_sub(heartbeat) <= STALE_AFTER.as_millis() as u64;
    let this_replica = stored.owner.as_ref().is_some_and(|o| o.instance == instance);
    fresh && !this_replica
}
