//! The result key's pipeline revision follows the golden outputs: when the fixtures that pin
//! the pipeline's output change, `PIPELINE_REVISION` must be bumped with them, or results stored
//! by the old code would be served for requests the new code answers differently.

use std::path::{Path, PathBuf};

use duodance_engine::{PIPELINE_GOLDENS_SHA256, PIPELINE_REVISION};
use sha2::{Digest, Sha256};

fn files_under(dir: &Path, root: &Path, out: &mut Vec<(String, PathBuf)>) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() {
            files_under(&path, root, out);
        } else if path.extension().is_some_and(|extension| extension == "md") {
            // Documentation of the fixtures, not an output.
        } else {
            let relative = path.strip_prefix(root).unwrap().to_str().expect("UTF-8 fixture names").replace('\\', "/");
            out.push((relative, path));
        }
    }
}

/// sha256 over every file under `root` but the Markdown notes, in byte order of their relative paths: per file its
/// path, a NUL, its length as 8 little-endian bytes, its bytes.
fn goldens_sha256(root: &Path) -> String {
    let mut files = Vec::new();
    files_under(root, root, &mut files);
    files.sort();
    let mut hasher = Sha256::new();
    for (relative, path) in files {
        let bytes = std::fs::read(path).unwrap();
        hasher.update(relative.as_bytes());
        hasher.update([0]);
        hasher.update((bytes.len() as u64).to_le_bytes());
        hasher.update(&bytes);
    }
    hex::encode(hasher.finalize())
}

#[test]
fn the_pipeline_revision_is_bumped_with_the_golden_outputs() {
    let root = duodance_test_support::fixtures();
    let actual = goldens_sha256(&root);
    assert_eq!(
        actual,
        PIPELINE_GOLDENS_SHA256,
        "the golden fixtures under tests/fixtures changed: set PIPELINE_REVISION to {} and \
         PIPELINE_GOLDENS_SHA256 to \"{actual}\" in server/crates/engine/src/revision.rs",
        PIPELINE_REVISION + 1
    );
}
