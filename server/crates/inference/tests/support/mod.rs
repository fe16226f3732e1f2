//! Helpers shared by this crate's integration tests.

use std::path::{Path, PathBuf};

/// The repository root (fixtures live under `tests/fixtures/`).
pub fn repo_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../..")
}

/// An `.npy` array (version 1.0, little endian, C order) as f32, with its shape. Reads `<f4`
/// and `|i1` (the goldens store noise as int8).
pub fn read_npy(path: &Path) -> (Vec<usize>, Vec<f32>) {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert_eq!(&bytes[..6], b"\x93NUMPY", "{} is not .npy", path.display());
    let header_len = u16::from_le_bytes([bytes[8], bytes[9]]) as usize;
    let header = std::str::from_utf8(&bytes[10..10 + header_len]).unwrap();
    assert!(header.contains("'fortran_order': False"), "{header}");
    let shape_text = header.split("'shape': (").nth(1).unwrap().split(')').next().unwrap();
    let shape: Vec<usize> =
        shape_text.split(',').filter(|s| !s.trim().is_empty()).map(|s| s.trim().parse().unwrap()).collect();
    let data = &bytes[10 + header_len..];
    let values = if header.contains("'<f4'") {
        data.chunks_exact(4).map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]])).collect()
    } else if header.contains("'|i1'") {
        data.iter().map(|&b| b as i8 as f32).collect()
    } else {
        panic!("unsupported dtype in {header}");
    };
    (shape, values)
}

/// `max |got − want| / max |want|`, the parity metric of tests/fixtures/golden/README.md.
pub fn relative_error(got: &[f32], want: &[f32]) -> f64 {
    assert_eq!(got.len(), want.len(), "length mismatch");
    let max_diff = got.iter().zip(want).map(|(a, b)| (f64::from(*a) - f64::from(*b)).abs()).fold(0.0, f64::max);
    let max_want = want.iter().map(|v| f64::from(*v).abs()).fold(0.0, f64::max);
    max_diff / max_want
}
