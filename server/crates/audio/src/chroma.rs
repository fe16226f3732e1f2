//! Chroma CENS (librosa 0.11 `feature.chroma_cens` defaults): the constant-Q magnitudes of
//! [`crate::constant_q`] (7 octaves × 36 bins from C1, `[frames, 252]`) folded to 12 pitch classes,
//! L1-normalised, quantised, smoothed over 41 frames and L2-normalised → `[frames, 12]`.

use std::f64::consts::TAU;

use crate::constant_q::constant_q_magnitude;
use crate::constants::{CENS_QUANT_STEPS, CENS_SMOOTHING_FRAMES, CQT_BINS_PER_OCTAVE, N_CHROMA};
use crate::features::Features;

/// Chroma CENS `[frames, 12]` (C, C#, …, B) of mono samples at
/// [`SAMPLE_RATE`](crate::constants::SAMPLE_RATE).
pub fn chroma_cens(samples: &[f32]) -> Features {
    let cqt = constant_q_magnitude(samples);
    let mut chroma = fold_to_pitch_classes(&cqt);
    for t in 0..chroma.frames {
        normalize(chroma.frame_mut(t), 1);
    }
    for value in chroma.data.iter_mut() {
        *value = 0.25 * CENS_QUANT_STEPS.iter().filter(|&&step| *value > step).count() as f32;
    }
    let mut cens = smooth_over_time(&chroma);
    for t in 0..cens.frames {
        normalize(cens.frame_mut(t), 2);
    }
    cens
}

/// Pitch class (0 = C) of constant-Q bin `bin`: three bins per semitone, the middle one on the note.
pub fn pitch_class_of_bin(bin: usize) -> usize {
    let per_class = CQT_BINS_PER_OCTAVE / N_CHROMA;
    ((bin % CQT_BINS_PER_OCTAVE + per_class / 2) % CQT_BINS_PER_OCTAVE) / per_class
}

/// Sums the magnitudes of the three bins of each pitch class over all octaves: `[frames, 252]`
/// constant-Q magnitudes → `[frames, 12]`.
fn fold_to_pitch_classes(cqt: &Features) -> Features {
    let mut chroma = Features::zeros(cqt.frames, N_CHROMA);
    for t in 0..cqt.frames {
        let bins = cqt.frame(t);
        let row = chroma.frame_mut(t);
        for (bin, &value) in bins.iter().enumerate() {
            row[pitch_class_of_bin(bin)] += value;
        }
    }
    chroma
}

/// Scales `values` to unit L`p` norm (p = 1 or 2); leaves an all-zero frame as it is.
fn normalize(values: &mut [f32], p: i32) {
    let norm = match p {
        1 => values.iter().map(|v| v.abs()).sum::<f32>(),
        _ => values.iter().map(|v| v * v).sum::<f32>().sqrt(),
    };
    if norm > f32::MIN_POSITIVE {
        values.iter_mut().for_each(|v| *v /= norm);
    }
}

/// Convolution over time with a normalised symmetric Hann window of
/// [`CENS_SMOOTHING_FRAMES`] non-zero taps, zero outside the song (scipy `ndimage.convolve`).
fn smooth_over_time(chroma: &Features) -> Features {
    let len = CENS_SMOOTHING_FRAMES + 2;
    let window: Vec<f64> = (0..len).map(|i| 0.5 - 0.5 * (TAU * i as f64 / (len - 1) as f64).cos()).collect();
    let total: f64 = window.iter().sum();
    let weights: Vec<f32> = window.iter().map(|&w| (w / total) as f32).collect();
    let half = (len / 2) as isize;
    let mut out = Features::zeros(chroma.frames, chroma.dims);
    for t in 0..chroma.frames as isize {
        let row = out.frame_mut(t as usize);
        for (j, &w) in weights.iter().enumerate() {
            let source = t + j as isize - half;
            if source < 0 || source >= chroma.frames as isize {
                continue;
            }
            for (value, &q) in row.iter_mut().zip(chroma.frame(source as usize)) {
                *value += w * q;
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::constant_q::tests::sine;

    #[test]
    fn pitch_classes_are_centred_on_their_notes() {
        assert_eq!(pitch_class_of_bin(0), 0); // C1
        assert_eq!(pitch_class_of_bin(1), 0);
        assert_eq!(pitch_class_of_bin(35), 0); // the bin just below C2 still counts as C
        assert_eq!(pitch_class_of_bin(2), 1);
        assert_eq!(pitch_class_of_bin(9 * 3 + 36 * 3), 9); // A4
    }

    #[test]
    fn a_sine_gives_its_chroma_bin() {
        // A4 = 440 Hz → class 9; G3 ≈ 196 Hz → class 7.
        for (freq, class) in [(440.0, 9), (195.998, 7)] {
            let cens = chroma_cens(&sine(freq, 3.0));
            assert_eq!(cens.dims, 12);
            let frame = cens.frame(cens.frames / 2);
            let peak = (0..12).max_by(|&a, &b| frame[a].total_cmp(&frame[b])).unwrap();
            assert_eq!(peak, class, "{freq} Hz");
            let norm: f32 = frame.iter().map(|v| v * v).sum();
            assert!((norm - 1.0).abs() < 1e-4);
        }
    }
}
