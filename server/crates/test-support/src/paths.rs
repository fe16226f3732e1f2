//! Where the repository, its fixtures and the shared music are, from this crate's manifest
//! directory (`server/crates/test-support`), not the calling crate's.

use std::path::{Path, PathBuf};

/// The repository root: the directory of the workspace's `Cargo.toml`.
pub fn repo_root() -> PathBuf {
    // `server/crates/test-support` → `server/crates` → `server` → the root.
    Path::new(env!("CARGO_MANIFEST_DIR")).ancestors().nth(3).expect("the crate sits three levels down").to_path_buf()
}

/// `tests/fixtures/` of the repository: `audio/` (librosa references), `golden/` (sampler
/// parity), `models/` (the tiny test model), `motion/` (CMU take 12).
pub fn fixtures() -> PathBuf {
    repo_root().join("tests/fixtures")
}

/// `../shared/music` beside the repository: real recordings and bad inputs (read-only; tests may
/// read it, the product never does).
///
/// # Panics
/// If the directory is missing, naming where it was looked for.
pub fn shared_music() -> PathBuf {
    let dir = repo_root().join("../shared/music");
    assert!(dir.is_dir(), "the shared music set is missing at {}", dir.display());
    dir
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_root_is_the_workspace_and_holds_the_fixtures() {
        let manifest = std::fs::read_to_string(repo_root().join("Cargo.toml")).unwrap();
        assert!(manifest.contains("[workspace]"), "{}", repo_root().display());
        for dir in ["audio", "golden", "models", "motion"] {
            assert!(fixtures().join(dir).is_dir(), "{}", fixtures().join(dir).display());
        }
        assert!(shared_music().join("tracks").is_dir());
    }
}
