//! The default store: one file per key under a local directory (`--data-dir`).
//!
//! Atomic replace by write-to-temporary + rename in the same directory, so a crash mid-write
//! leaves the previous value. Not safe for several machines sharing an NFS mount (use S3).

use std::io::ErrorKind;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use async_trait::async_trait;
use bytes::Bytes;

use super::{Store, StoreError, StoreKey};

/// Files under `root`, one per key (the key is the relative path).
#[derive(Debug)]
pub struct LocalDirStore {
    root: PathBuf,
    /// Makes temporary names unique among concurrent writers of this process.
    temp_counter: AtomicU64,
}

impl LocalDirStore {
    /// Creates `root` if missing and checks it is writable, so a misconfigured directory fails
    /// the start instead of the first job.
    pub async fn open(root: impl Into<PathBuf>) -> Result<Self, StoreError> {
        let root = root.into();
        let io = |source| StoreError::Io { key: root.display().to_string(), source };
        tokio::fs::create_dir_all(&root).await.map_err(io)?;
        let probe = root.join(".write-probe");
        tokio::fs::write(&probe, b"ok").await.map_err(io)?;
        tokio::fs::remove_file(&probe).await.map_err(io)?;
        Ok(Self { root, temp_counter: AtomicU64::new(0) })
    }

    pub fn root(&self) -> &Path {
        &self.root
    }

    fn path(&self, key: &StoreKey) -> PathBuf {
        self.root.join(key.as_str())
    }
}

fn io_error(key: &StoreKey) -> impl FnOnce(std::io::Error) -> StoreError + '_ {
    move |source| StoreError::Io { key: key.to_string(), source }
}

#[async_trait]
impl Store for LocalDirStore {
    async fn get(&self, key: &StoreKey) -> Result<Option<Bytes>, StoreError> {
        match tokio::fs::read(self.path(key)).await {
            Ok(bytes) => Ok(Some(Bytes::from(bytes))),
            Err(e) if e.kind() == ErrorKind::NotFound => Ok(None),
            Err(e) => Err(io_error(key)(e)),
        }
    }

    async fn put(&self, key: &StoreKey, value: Bytes) -> Result<(), StoreError> {
        let path = self.path(key);
        let dir = path.parent().unwrap_or(&self.root);
        tokio::fs::create_dir_all(dir).await.map_err(io_error(key))?;
        let n = self.temp_counter.fetch_add(1, Ordering::Relaxed);
        // A leading dot keeps half-written files out of `list`.
        let temp = dir.join(format!(".tmp-{}-{n}", std::process::id()));
        tokio::fs::write(&temp, &value).await.map_err(io_error(key))?;
        tokio::fs::rename(&temp, &path).await.map_err(io_error(key))
    }

    async fn list(&self, prefix: &StoreKey) -> Result<Vec<StoreKey>, StoreError> {
        let mut entries = match tokio::fs::read_dir(self.path(prefix)).await {
            Ok(entries) => entries,
            Err(e) if e.kind() == ErrorKind::NotFound => return Ok(Vec::new()),
            Err(e) => return Err(io_error(prefix)(e)),
        };
        let mut keys = Vec::new();
        while let Some(entry) = entries.next_entry().await.map_err(io_error(prefix))? {
            let name = entry.file_name();
            let Some(name) = name.to_str() else { continue };
            if name.starts_with('.') {
                continue;
            }
            // Names that are not valid keys were not written by this store: skip them.
            if let Ok(key) = StoreKey::new(format!("{prefix}/{name}")) {
                keys.push(key);
            }
        }
        Ok(keys)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn key(s: &str) -> StoreKey {
        StoreKey::new(s).unwrap()
    }

    #[tokio::test]
    async fn values_round_trip_and_missing_keys_are_none() {
        let dir = tempfile_dir();
        let store = LocalDirStore::open(&dir).await.unwrap();
        assert_eq!(store.get(&key("jobs/a.json")).await.unwrap(), None);
        store.put(&key("jobs/a.json"), Bytes::from_static(b"one")).await.unwrap();
        store.put(&key("jobs/a.json"), Bytes::from_static(b"two")).await.unwrap();
        store.put(&key("jobs/b.json"), Bytes::from_static(b"x")).await.unwrap();
        assert_eq!(store.get(&key("jobs/a.json")).await.unwrap().unwrap(), "two");
        let mut listed: Vec<String> = store.list(&key("jobs")).await.unwrap().iter().map(|k| k.to_string()).collect();
        listed.sort();
        assert_eq!(listed, ["jobs/a.json", "jobs/b.json"]);
        assert!(store.list(&key("nothing")).await.unwrap().is_empty());
        std::fs::remove_dir_all(dir).unwrap();
    }

    #[tokio::test]
    async fn a_second_store_on_the_same_directory_sees_the_values() {
        let dir = tempfile_dir();
        LocalDirStore::open(&dir).await.unwrap().put(&key("r/k"), Bytes::from_static(b"v")).await.unwrap();
        let reopened = LocalDirStore::open(&dir).await.unwrap();
        assert_eq!(reopened.get(&key("r/k")).await.unwrap().unwrap(), "v");
        std::fs::remove_dir_all(dir).unwrap();
    }

    /// A fresh directory under the system temp dir (no extra dependency for two tests).
    fn tempfile_dir() -> PathBuf {
        std::env::temp_dir().join(format!("duodance-store-test-{}", uuid::Uuid::new_v4().simple()))
    }
}
