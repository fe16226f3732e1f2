//! MFCC: orthonormal DCT-II of the log-mel spectrogram (librosa 0.11 `feature.mfcc`, `dct_type=2`,
//! `norm="ortho"`, no liftering).

use crate::features::Features;

/// The first `n_coefficients` orthonormal DCT-II coefficients of every frame of `log_mel`
/// `[frames, n_mels]` → `[frames, n_coefficients]`.
pub fn mfcc(log_mel: &Features, n_coefficients: usize) -> Features {
    let n = log_mel.dims;
    assert!(n_coefficients <= n, "cannot take {n_coefficients} DCT coefficients of {n} bands");
    // Band-major basis: basis[j · n_coefficients + k] = s_k · cos(π k (2j + 1) / 2n), s_0 = √(1/n),
    // s_k = √(2/n), so a frame is accumulated band by band into all coefficients at once (SIMD
    // over k; each coefficient still sums its bands in ascending order).
    let basis: Vec<f32> = (0..n)
        .flat_map(|j| {
            (0..n_coefficients).map(move |k| {
                let scale = if k == 0 { (1.0 / n as f64).sqrt() } else { (2.0 / n as f64).sqrt() };
                let angle = std::f64::consts::PI * k as f64 * (2 * j + 1) as f64 / (2 * n) as f64;
                (scale * angle.cos()) as f32
            })
        })
        .collect();
    let mut out = Features::zeros(log_mel.frames, n_coefficients);
    for t in 0..log_mel.frames {
        let row = out.frame_mut(t);
        for (&x, band) in log_mel.frame(t).iter().zip(basis.chunks_exact(n_coefficients)) {
            for (value, &b) in row.iter_mut().zip(band) {
                *value += b * x;
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_constant_spectrum_has_only_a_dc_coefficient() {
        let log_mel = Features { frames: 1, dims: 128, data: vec![-20.0; 128] };
        let c = mfcc(&log_mel, 20);
        assert!((c.data[0] - (-20.0 * (128f32).sqrt())).abs() < 1e-3);
        assert!(c.data[1..].iter().all(|v| v.abs() < 1e-3));
    }

    #[test]
    fn the_transform_is_orthonormal() {
        // With all coefficients, energy is preserved (Parseval for an orthonormal basis).
        let data: Vec<f32> = (0..16).map(|i| ((i * 7919) % 13) as f32 - 6.0).collect();
        let energy: f32 = data.iter().map(|v| v * v).sum();
        let c = mfcc(&Features { frames: 1, dims: 16, data }, 16);
        let energy_out: f32 = c.data.iter().map(|v| v * v).sum();
        assert!((energy - energy_out).abs() < 1e-3 * energy);
    }
}
