//! Where finished results and job records live, behind a small async key–value trait so replicas
//! can share a bucket (S3, `s3.rs`) as easily as one machine uses a directory (`local.rs`).
//!
//! Keys are `/`-separated relative paths of safe characters (see [`StoreKey`]); values are opaque
//! bytes. Writes are atomic: a reader sees the old value, the new one, or none, never half.

pub mod local;
pub mod s3;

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
}

/// A result and job store shared by every replica of the service.
#[async_trait]
pub trait Store: Send + Sync + 'static {
    /// The value at `key`, or `None` when there is none.
    async fn get(&self, key: &StoreKey) -> Result<Option<Bytes>, StoreError>;
    /// Atomically creates or replaces the value at `key`.
    async fn put(&self, key: &StoreKey, value: Bytes) -> Result<(), StoreError>;
    /// Every key directly under the folder `prefix` (e.g. `jobs`), in no particular order.
    async fn list(&self, prefix: &StoreKey) -> Result<Vec<StoreKey>, StoreError>;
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
        for good in ["jobs", "jobs/0f3a.json", "results/ab-12_x.dance.json"] {
            assert_eq!(StoreKey::new(good).unwrap().as_str(), good);
        }
    }
}
