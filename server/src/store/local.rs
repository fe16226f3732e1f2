//! The default store: one file per key under a local directory (`--data-dir`).
//!
//! Atomic, durable replace: write a temporary file in the key's directory, fsync it, rename it
//! over the key, fsync the directory. A crash at any point leaves the previous value or the new
//! one; a temporary file left by a crash is removed when the store next opens, and one of a
//! failed write at once, so a full disk frees up as soon as its cause does.
//!
//! One server process per directory: opening removes every temporary file not written by this
//! process. Not safe for several machines sharing an NFS mount (use S3).

use std::fs::{File, OpenOptions};
use std::io::{ErrorKind, Read, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::OnceLock;

use async_trait::async_trait;
use bytes::Bytes;

use super::{Store, StoreError, StoreKey};

/// Name prefix of temporary files. A leading dot keeps them out of `list`.
const TEMP_PREFIX: &str = ".tmp-";
/// Size of the readiness probe file, bytes: one page, so a disk that cannot take one more
/// page of data reads as full.
const PROBE_BYTES: usize = 4096;

/// Random per process: the middle part of this process's temporary file names, so opening a
/// store never removes a file another store of this process is writing (pids repeat, e.g. 1
/// in every container).
fn process_token() -> &'static str {
    static TOKEN: OnceLock<String> = OnceLock::new();
    TOKEN.get_or_init(|| uuid::Uuid::new_v4().simple().to_string())
}

/// Files under `root`, one per key (the key is the relative path).
#[derive(Debug)]
pub struct LocalDirStore {
    root: PathBuf,
    /// Makes temporary names unique among concurrent writers of this process.
    temp_counter: AtomicU64,
}

impl LocalDirStore {
    /// Creates `root` if missing and removes temporary files left by earlier processes. A
    /// directory that does not take writes now (full, read-only) is only logged: the server
    /// starts, `/readyz` reports it ([`Store::probe`]) until it does, and reads work meanwhile.
    pub async fn open(root: impl Into<PathBuf>) -> Result<Self, StoreError> {
        let root = root.into();
        let io = |source| StoreError::Io { key: root.display().to_string(), source };
        let prepared = root.clone();
        blocking(move || {
            std::fs::create_dir_all(&prepared)?;
            remove_stale_temps(&prepared);
            Ok(())
        })
        .await
        .map_err(io)?;
        let store = Self { root, temp_counter: AtomicU64::new(0) };
        if let Err(e) = store.probe().await {
            tracing::warn!(error = %e, "the data directory takes no writes now; /readyz answers 503 until it does");
        }
        Ok(store)
    }

    pub fn root(&self) -> &Path {
        &self.root
    }

    fn path(&self, key: &StoreKey) -> PathBuf {
        self.root.join(key.as_str())
    }

    /// A fresh temporary path in `dir`, named by this process.
    fn temp_path(&self, dir: &Path) -> PathBuf {
        let n = self.temp_counter.fetch_add(1, Ordering::Relaxed);
        dir.join(format!("{TEMP_PREFIX}{}-{n}", process_token()))
    }
}

fn io_error(key: &StoreKey) -> impl FnOnce(std::io::Error) -> StoreError + '_ {
    move |source| StoreError::Io { key: key.to_string(), source }
}

/// Runs file-system work off the async threads (fsync may take tens of milliseconds).
async fn blocking<T: Send + 'static>(work: impl FnOnce() -> std::io::Result<T> + Send + 'static) -> std::io::Result<T> {
    tokio::task::spawn_blocking(work).await.unwrap_or_else(|e| Err(std::io::Error::other(e)))
}

/// Removes, under `dir` and its sub-directories, every temporary file another process left.
/// Failures are logged: a leftover costs space, not correctness.
fn remove_stale_temps(dir: &Path) {
    let entries = match std::fs::read_dir(dir) {
        Ok(entries) => entries,
        Err(e) => {
            tracing::warn!(dir = %dir.display(), error = %e, "cannot list the data directory for leftover temporary files");
            return;
        }
    };
    let mine = format!("{TEMP_PREFIX}{}-", process_token());
    for entry in entries.flatten() {
        let path = entry.path();
        let Ok(kind) = entry.file_type() else { continue };
        let name = entry.file_name();
        let name = name.to_string_lossy();
        if kind.is_dir() {
            remove_stale_temps(&path);
        } else if name.starts_with(TEMP_PREFIX) && !name.starts_with(&mine) {
            match std::fs::remove_file(&path) {
                Ok(()) => tracing::info!(file = %path.display(), "removed a temporary file an earlier run left"),
                Err(e) => tracing::warn!(file = %path.display(), error = %e, "cannot remove a leftover temporary file"),
            }
        }
    }
}

/// fsync of a directory: makes the names created or renamed in it durable.
fn sync_dir(dir: &Path) -> std::io::Result<()> {
    File::open(dir)?.sync_all()
}

/// Creates the missing directories from `root` down to `dir`, each one's name made durable in
/// its parent. `root` exists.
fn create_dirs(root: &Path, dir: &Path) -> std::io::Result<()> {
    if dir == root || dir.is_dir() {
        return Ok(());
    }
    let parent = dir.parent().unwrap_or(root);
    create_dirs(root, parent)?;
    match std::fs::create_dir(dir) {
        Ok(()) => sync_dir(parent),
        Err(e) if e.kind() == ErrorKind::AlreadyExists => Ok(()),
        Err(e) => Err(e),
    }
}

/// Writes `value` to the new file `temp` and makes it durable; the file is removed again when
/// any step fails, so a failed write leaves nothing behind.
fn write_temp(temp: &Path, value: &[u8]) -> std::io::Result<()> {
    let written = OpenOptions::new().write(true).create_new(true).open(temp).and_then(|mut file| {
        file.write_all(value)?;
        file.sync_all()
    });
    if written.is_err() {
        let _ = std::fs::remove_file(temp);
    }
    written
}

/// What [`read_capped`] found at a path.
enum Found {
    Value(Vec<u8>),
    /// No file, or a directory (not a value, as in a bucket).
    Nothing,
    /// A file over the reader's limit, left unread.
    TooLarge,
}

fn read_capped(path: &Path, limit_bytes: u64) -> std::io::Result<Found> {
    let file = match File::open(path) {
        Ok(file) => file,
        Err(e) if e.kind() == ErrorKind::NotFound => return Ok(Found::Nothing),
        Err(e) => return Err(e),
    };
    let meta = file.metadata()?;
    if meta.is_dir() {
        return Ok(Found::Nothing);
    }
    if meta.len() > limit_bytes {
        return Ok(Found::TooLarge);
    }
    let mut bytes = Vec::with_capacity(meta.len() as usize);
    // One byte past the limit tells a file that grew since `metadata` from one that fits.
    file.take(limit_bytes.saturating_add(1)).read_to_end(&mut bytes)?;
    if bytes.len() as u64 > limit_bytes {
        return Ok(Found::TooLarge);
    }
    Ok(Found::Value(bytes))
}

#[async_trait]
impl Store for LocalDirStore {
    async fn get_capped(&self, key: &StoreKey, limit_bytes: u64) -> Result<Option<Bytes>, StoreError> {
        let path = self.path(key);
        match blocking(move || read_capped(&path, limit_bytes)).await.map_err(io_error(key))? {
            Found::Value(bytes) => Ok(Some(Bytes::from(bytes))),
            Found::Nothing => Ok(None),
            Found::TooLarge => Err(StoreError::TooLarge { key: key.to_string(), limit_bytes }),
        }
    }

    async fn put(&self, key: &StoreKey, value: Bytes) -> Result<(), StoreError> {
        let path = self.path(key);
        let dir = path.parent().unwrap_or(&self.root).to_path_buf();
        let temp = self.temp_path(&dir);
        let root = self.root.clone();
        blocking(move || {
            create_dirs(&root, &dir)?;
            write_temp(&temp, &value)?;
            if let Err(e) = std::fs::rename(&temp, &path) {
                let _ = std::fs::remove_file(&temp);
                return Err(e);
            }
            sync_dir(&dir)
        })
        .await
        .map_err(io_error(key))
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

    async fn probe(&self) -> Result<(), StoreError> {
        let temp = self.temp_path(&self.root);
        blocking(move || {
            write_temp(&temp, &[0; PROBE_BYTES])?;
            std::fs::remove_file(&temp)
        })
        .await
        .map_err(|source| StoreError::Io { key: self.root.display().to_string(), source })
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

    /// Every file under `dir` whose name starts with the temporary prefix.
    fn temps_under(dir: &Path) -> Vec<PathBuf> {
        let mut found = Vec::new();
        for entry in std::fs::read_dir(dir).unwrap().flatten() {
            let path = entry.path();
            if path.is_dir() {
                found.extend(temps_under(&path));
            } else if entry.file_name().to_string_lossy().starts_with(TEMP_PREFIX) {
                found.push(path);
            }
        }
        found
    }

    #[tokio::test]
    async fn a_failed_write_leaves_no_temporary_file_and_the_old_value() {
        let dir = tempfile_dir();
        let store = LocalDirStore::open(&dir).await.unwrap();
        store.put(&key("results/a"), Bytes::from_static(b"old")).await.unwrap();
        // A non-empty directory where the value should go: the rename fails after the write.
        std::fs::create_dir_all(dir.join("results/b/inside")).unwrap();
        assert!(store.put(&key("results/b"), Bytes::from_static(b"new")).await.is_err());
        assert_eq!(temps_under(&dir), Vec::<PathBuf>::new());
        assert_eq!(store.get(&key("results/a")).await.unwrap().unwrap(), "old");
        std::fs::remove_dir_all(dir).unwrap();
    }

    #[tokio::test]
    async fn opening_removes_temporary_files_of_earlier_processes_only() {
        let dir = tempfile_dir();
        std::fs::create_dir_all(dir.join("results")).unwrap();
        std::fs::write(dir.join("results/.tmp-1-0"), b"half a result").unwrap();
        std::fs::write(dir.join(".tmp-0123-7"), b"x").unwrap();
        let store = LocalDirStore::open(&dir).await.unwrap();
        assert_eq!(temps_under(&dir), Vec::<PathBuf>::new());
        // A temporary file of this process (another store on the directory is writing it).
        let writing = store.temp_path(&dir.join("results"));
        std::fs::write(&writing, b"in progress").unwrap();
        LocalDirStore::open(&dir).await.unwrap();
        assert_eq!(temps_under(&dir), [writing]);
        std::fs::remove_dir_all(dir).unwrap();
    }

    #[tokio::test]
    async fn capped_reads_refuse_large_values_and_folders_are_not_values() {
        let dir = tempfile_dir();
        let store = LocalDirStore::open(&dir).await.unwrap();
        store.put(&key("jobs/big.json"), Bytes::from(vec![b'x'; 1000])).await.unwrap();
        assert_eq!(store.get_capped(&key("jobs/big.json"), 1000).await.unwrap().unwrap().len(), 1000);
        let error = store.get_capped(&key("jobs/big.json"), 999).await.unwrap_err();
        assert!(matches!(error, StoreError::TooLarge { limit_bytes: 999, .. }), "{error}");
        std::fs::create_dir_all(dir.join("jobs/dir.json")).unwrap();
        assert_eq!(store.get(&key("jobs/dir.json")).await.unwrap(), None);
        store.probe().await.unwrap();
        assert_eq!(temps_under(&dir), Vec::<PathBuf>::new());
        std::fs::remove_dir_all(dir).unwrap();
    }

    /// A fresh directory under the system temp dir (no extra dependency for two tests).
    fn tempfile_dir() -> PathBuf {
        std::env::temp_dir().join(format!("duodance-store-test-{}", uuid::Uuid::new_v4().simple()))
    }
}
