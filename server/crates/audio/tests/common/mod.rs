//! Metrics of this crate's parity tests (the shared helpers — fixture paths, the `.npy` reader,
//! the WAV writer — are in `duodance-test-support`).
#![allow(dead_code)] // each test binary uses a different subset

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
