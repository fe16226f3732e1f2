//! Where finished results and job records live, behind a small async key–value trait so replicas
//! can share a bucket (S3, `s3.rs`) as easily as one machine uses a directory (`local.rs`).
//!
//! Keys are `/`-separated relative paths of safe characters (see [`StoreKey`]); values are opaque
//! bytes. Writes are atomic and durable: a reader sees the old value, the new one, or none, never
//! half, and a value `put` reported written survives a crash or power loss.

pub mod local;
pub mod s3;

use std::io::ErrorKind;

use async_trait::async_trait;
use bytes::Bytes;

pub use local::LocalDirStore;
pub use s3::S3Store;

/// A validated store key: 1–255 characters of `[A-Za-z0-9._-]` in `/`-separated segments, no
/// empty, `.` or `..` segment. So a key can never escape a directory or a bucket prefix.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct StoreKey(String);

impl StoreKey {
    pub fn new(key: impl Into<String>) -> Result<Self, StoreError> {
        let key = key.into();
        let segment_ok = |s: &str| {
            !s.is_empty()
                && s != "."
                && s != ".."
                && s.bytes().all(|b| b.is_ascii_alphanumeric() || b"._-".contains(&b))
        };
        if key.len() <= 255 && key.split('/').all(segment_ok) {
            Ok(Self(key))
        } else {
            Err(StoreError::InvalidKey(key))
        }
    }

    pub fn as_str(&self) -> &str {
        &self.0
    }
}

impl std::fmt::Display for StoreKey {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

#[derive(Debug, thiserror::Error)]
pub enum StoreError {
    #[error("invalid store key `{0}`")]
    InvalidKey(String),
    #[error("store I/O on `{key}`: {source}")]
    Io {
        key: String,
        #[source]
        source: std::io::Error,
    },
    /// A backend-specific failure (network, permissions, …), described for the logs.
    #[error("store backend: {0}")]
    Backend(String),
    /// A value larger than its reader accepts ([`Store::get_capped`]): not read.
    #[error("store value `{key}` is larger than the {limit_bytes} bytes its reader accepts")]
    TooLarge { key: String, limit_bytes: u64 },
}

impl StoreError {
    /// Whether the store cannot take the operation for now, for a reason an operator or the
    /// network fixes without a restart of this service: a full disk, a quota, a read-only mount,
    /// a permission, an unreachable or failing backend. Answered 503 `storage_unavailable`.
    pub fn is_unavailable(&self) -> bool {
        match self {
            StoreError::Io { source, .. } => matches!(
                source.kind(),
                ErrorKind::StorageFull
                    | ErrorKind::QuotaExceeded
                    | ErrorKind::ReadOnlyFilesystem
                    | ErrorKind::PermissionDenied
            ),
            StoreError::Backend(_) => true,
            StoreError::InvalidKey(_) | StoreError::TooLarge { .. } => false,
        }
    }
}

/// A result and job store shared by every replica of the service.
#[async_trait]
pub trait Store: Send + Sync + 'static {
    /// The value at `key`, or `None` when there is none (a folder is not a value).
    async fn get(&self, key: &StoreKey) -> Result<Option<Bytes>, StoreError> {
        self.get_capped(key, u64::MAX).await
    }
    /// Like [`Store::get`], but a value over `limit_bytes` is not read: [`StoreError::TooLarge`].
    async fn get_capped(&self, key: &StoreKey, limit_bytes: u64) -> Result<Option<Bytes>, StoreError>;
    /// Atomically and durably creates or replaces the value at `key`: when it returns `Ok`, the
    /// value is on stable storage.
    async fn put(&self, key: &StoreKey, value: Bytes) -> Result<(), StoreError>;
    /// Every key directly under the folder `prefix` (e.g. `jobs`), in no particular order.
    async fn list(&self, prefix: &StoreKey) -> Result<Vec<StoreKey>, StoreError>;
    /// Whether the store takes a write now (readiness): writes and removes a small probe value.
    async fn probe(&self) -> Result<(), StoreError>;
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_cannot_escape_the_store() {
        for bad in ["", "/abs", "a//b", "../x", "a/../b", "a/./b", "sp ace", "a\\b", "ü"] {
            assert!(StoreKey::new(bad).is_err(), "{bad:?} accepted");
        }
        assert!(StoreKey::new("a".repeat(256)).is_err());
        assert!(StoreKey::new("../../etc/passwd").is_err());
        for good in ["jobs", "jobs/0f3a.json", "results/ab-12_x.dance.json"] {
            assert_eq!(StoreKey::new(good).unwrap().as_str(), good);
        }
    }

    #[test]
    fn a_full_read_only_or_forbidden_store_is_unavailable_not_broken() {
        let io = |kind: ErrorKind| StoreError::Io { key: "k".into(), source: kind.into() };
        for kind in [
            ErrorKind::StorageFull,
            ErrorKind::QuotaExceeded,
            ErrorKind::ReadOnlyFilesystem,
            ErrorKind::PermissionDenied,
        ] {
            assert!(io(kind).is_unavailable(), "{kind:?}");
        }
        // ENOSPC, EROFS, EDQUOT as the OS reports them (Linux numbers).
        for errno in [28, 30, 122] {
            let error = StoreError::Io { key: "k".into(), source: std::io::Error::from_raw_os_error(errno) };
            assert!(error.is_unavailable(), "errno {errno}");
        }
        assert!(!io(ErrorKind::InvalidData).is_unavailable());
        assert!(!StoreError::InvalidKey("..".into()).is_unavailable());
        assert!(!StoreError::TooLarge { key: "k".into(), limit_bytes: 1 }.is_unavailable());
    }
}
