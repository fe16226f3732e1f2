//! Helpers shared by the integration tests: where the shared music and the goldens live, a tiny
//! WAV writer for synthetic signals, and a reader for the float16 `.npy` goldens.
#![allow(dead_code)] // each test binary uses a different subset

use std::path::PathBuf;

/// `../shared/music` seen from the repository root (tests may read it; the product never does).
pub fn shared_music() -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../../shared/music");
    assert!(dir.is_dir(), "the shared music set is missing at {}", dir.display());
    dir
}

/// `tests/fixtures/audio` of the repository.
pub fn fixtures() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../tests/fixtures/audio")
}

/// Sample encodings of [`wav_bytes`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum WavFormat {
    U8,
    S16,
    S24,
    S32,
    F32,
}

/// A RIFF/WAVE file of interleaved `frames` (each `channels` samples in −1…1).
pub fn wav_bytes(format: WavFormat, rate: u32, channels: u16, interleaved: &[f32]) -> Vec<u8> {
    let (bits, tag): (u16, u16) = match format {
        WavFormat::U8 => (8, 1),
        WavFormat::S16 => (16, 1),
        WavFormat::S24 => (24, 1),
        WavFormat::S32 => (32, 1),
        WavFormat::F32 => (32, 3),
    };
    let mut data = Vec::new();
    for &sample in interleaved {
        let s = sample.clamp(-1.0, 1.0);
        match format {
            WavFormat::U8 => data.push(((s * 127.0) + 128.0).round() as u8),
            WavFormat::S16 => data.extend_from_slice(&((s * 32767.0).round() as i16).to_le_bytes()),
            WavFormat::S24 => data.extend_from_slice(&((s * 8_388_607.0).round() as i32).to_le_bytes()[..3]),
            WavFormat::S32 => data.extend_from_slice(&((s as f64 * 2_147_483_647.0).round() as i32).to_le_bytes()),
            WavFormat::F32 => data.extend_from_slice(&s.to_le_bytes()),
        }
    }
    let block_align = channels * bits / 8;
    let mut out = Vec::new();
    out.extend_from_slice(b"RIFF");
    out.extend_from_slice(&(36 + data.len() as u32).to_le_bytes());
    out.extend_from_slice(b"WAVEfmt ");
    out.extend_from_slice(&16u32.to_le_bytes());
    out.extend_from_slice(&tag.to_le_bytes());
    out.extend_from_slice(&channels.to_le_bytes());
    out.extend_from_slice(&rate.to_le_bytes());
    out.extend_from_slice(&(rate * block_align as u32).to_le_bytes());
    out.extend_from_slice(&block_align.to_le_bytes());
    out.extend_from_slice(&bits.to_le_bytes());
    out.extend_from_slice(b"data");
    out.extend_from_slice(&(data.len() as u32).to_le_bytes());
    out.extend_from_slice(&data);
    out
}

/// Mono float16 or float32 `.npy` → (shape, values as f32).
pub fn read_npy(path: &std::path::Path) -> (Vec<usize>, Vec<f32>) {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert_eq!(&bytes[..6], b"\x93NUMPY", "{} is not .npy", path.display());
    let header_len = u16::from_le_bytes([bytes[8], bytes[9]]) as usize;
    let header = std::str::from_utf8(&bytes[10..10 + header_len]).unwrap();
    assert!(header.contains("'fortran_order': False"), "{}: not C order", path.display());
    let shape_text = header.split("'shape': (").nth(1).unwrap().split(')').next().unwrap();
    let shape: Vec<usize> = shape_text.split(',').filter_map(|s| s.trim().parse().ok()).collect();
    let body = &bytes[10 + header_len..];
    let values = if header.contains("'<f2'") {
        body.chunks_exact(2).map(|b| half::f16::from_le_bytes([b[0], b[1]]).to_f32()).collect()
    } else if header.contains("'<f4'") {
        body.chunks_exact(4).map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]])).collect()
    } else {
        panic!("{}: unsupported dtype in {header}", path.display())
    };
    (shape, values)
}

/// Pearson correlation of two equally long series (NaN-free).
pub fn pearson(a: &[f32], b: &[f32]) -> f64 {
    assert_eq!(a.len(), b.len());
    let n = a.len() as f64;
    let mean_a = a.iter().map(|&v| v as f64).sum::<f64>() / n;
    let mean_b = b.iter().map(|&v| v as f64).sum::<f64>() / n;
    let (mut cov, mut var_a, mut var_b) = (0.0, 0.0, 0.0);
    for (&x, &y) in a.iter().zip(b) {
        let (dx, dy) = (x as f64 - mean_a, y as f64 - mean_b);
        cov += dx * dy;
        var_a += dx * dx;
        var_b += dy * dy;
    }
    cov / (var_a * var_b).sqrt()
}

/// Beat F-measure: a reference beat is hit by at most one estimate within `tolerance_s`.
pub fn beat_f_measure(reference: &[f64], estimate: &[f64], tolerance_s: f64) -> f64 {
    if reference.is_empty() || estimate.is_empty() {
        return if reference.is_empty() && estimate.is_empty() { 1.0 } else { 0.0 };
    }
    let mut used = vec![false; estimate.len()];
    let mut hits = 0usize;
    for &r in reference {
        if let Some(j) = (0..estimate.len()).find(|&j| !used[j] && (estimate[j] - r).abs() <= tolerance_s) {
            used[j] = true;
            hits += 1;
        }
    }
    let precision = hits as f64 / estimate.len() as f64;
    let recall = hits as f64 / reference.len() as f64;
    if hits == 0 {
        0.0
    } else {
        2.0 * precision * recall / (precision + recall)
    }
}
