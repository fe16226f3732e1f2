//! Onset-strength envelope and onset peaks (librosa 0.11 `onset.onset_strength` and
//! `onset.onset_detect` with their defaults at 30 fps).

use crate::constants::{
    HOP_LENGTH, N_FFT, ONSET_PEAK_DELTA, ONSET_PEAK_POST_AVG, ONSET_PEAK_POST_MAX, ONSET_PEAK_PRE_AVG,
    ONSET_PEAK_PRE_MAX, ONSET_PEAK_WAIT,
};
use crate::features::Features;

/// How the positive spectral differences of one frame are combined across mel bands.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BandAggregate {
    /// `onset_strength`'s default (the `baseline` feature).
    Mean,
    /// What `beat_track` uses for its own envelope.
    Median,
}

/// Spectral flux of a log-mel spectrogram `[frames, bands]` (dB): per frame, the aggregate over
/// bands of `max(0, S[t] − S[t−1])`, delayed by `1 + N_FFT / (2·HOP)` = 3 frames and zero-filled at
/// the start, exactly as librosa lines the envelope up with centred frames. Length = `frames`.
pub fn onset_strength(log_mel: &Features, aggregate: BandAggregate) -> Vec<f32> {
    const LAG: usize = 1;
    let pad = LAG + N_FFT / (2 * HOP_LENGTH);
    let mut envelope = vec![0.0f32; log_mel.frames];
    let mut differences = vec![0.0f32; log_mel.dims];
    for t in LAG..log_mel.frames {
        let Some(slot) = envelope.get_mut(t - LAG + pad) else {
            break;
        };
        let (now, before) = (log_mel.frame(t), log_mel.frame(t - LAG));
        for ((d, a), b) in differences.iter_mut().zip(now).zip(before) {
            *d = (a - b).max(0.0);
        }
        *slot = match aggregate {
            BandAggregate::Mean => {
                (differences.iter().map(|&d| d as f64).sum::<f64>() / differences.len() as f64) as f32
            }
            BandAggregate::Median => median(&mut differences),
        };
    }
    envelope
}

/// Median with numpy's convention (mean of the two middle values for an even count). Selects
/// rather than sorts (reorders `values`); the middle values are those of a sort.
fn median(values: &mut [f32]) -> f32 {
    if values.is_empty() {
        return 0.0;
    }
    let count = values.len();
    let (below, &mut upper, _) = values.select_nth_unstable_by(count / 2, f32::total_cmp);
    if count % 2 == 1 {
        return upper;
    }
    // The other middle value is the largest of those below.
    let lower = below.iter().copied().max_by(f32::total_cmp).expect("even count ≥ 2");
    0.5 * (lower + upper)
}

/// Onset frames: librosa's `peak_pick` on the envelope rescaled to 0…1, with `onset_detect`'s
/// default windows (frames): a peak is the maximum of `[n − PRE_MAX, n + POST_MAX)` and at least
/// `DELTA` above the mean of `[n − PRE_AVG, n + POST_AVG)`; after a peak, `WAIT` frames are skipped.
pub fn onset_peaks(envelope: &[f32]) -> Vec<usize> {
    if envelope.is_empty() {
        return Vec::new();
    }
    let min = envelope.iter().copied().fold(f32::INFINITY, f32::min);
    let max = envelope.iter().copied().fold(f32::NEG_INFINITY, f32::max);
    let x: Vec<f32> = envelope.iter().map(|&v| (v - min) / ((max - min) + f32::MIN_POSITIVE)).collect();
    if !x.iter().any(|&v| v != 0.0) || !x.iter().all(|v| v.is_finite()) {
        return Vec::new();
    }
    let n = x.len();
    let window_max = |from: usize, to: usize| x[from..to.min(n)].iter().copied().fold(f32::NEG_INFINITY, f32::max);
    let window_mean = |from: usize, to: usize| {
        let window = &x[from..to.min(n)];
        window.iter().map(|&v| v as f64).sum::<f64>() / window.len() as f64
    };
    let mut peaks = Vec::new();
    // Frame 0 is special-cased by librosa (only the forward windows).
    let mut i = if x[0] >= window_max(0, ONSET_PEAK_POST_MAX)
        && x[0] as f64 >= window_mean(0, ONSET_PEAK_POST_AVG) + ONSET_PEAK_DELTA as f64
    {
        peaks.push(0);
        ONSET_PEAK_WAIT + 1
    } else {
        1
    };
    while i < n {
        let is_peak = x[i] == window_max(i.saturating_sub(ONSET_PEAK_PRE_MAX), i + ONSET_PEAK_POST_MAX)
            && x[i] as f64
                >= window_mean(i.saturating_sub(ONSET_PEAK_PRE_AVG), i + ONSET_PEAK_POST_AVG) + ONSET_PEAK_DELTA as f64;
        if is_peak {
            peaks.push(i);
            i += ONSET_PEAK_WAIT + 1;
        } else {
            i += 1;
        }
    }
    peaks
}

#[cfg(test)]
mod tests {
    use super::*;

    fn step_spectrogram(frames: usize, step_at: usize) -> Features {
        let mut s = Features::zeros(frames, 4);
        for t in step_at..frames {
            s.frame_mut(t).fill(10.0);
        }
        s
    }

    #[test]
    fn a_loudness_step_gives_one_flux_value_three_frames_later() {
        let envelope = onset_strength(&step_spectrogram(20, 5), BandAggregate::Mean);
        assert_eq!(envelope.len(), 20);
        // The difference between frames 4 and 5 lands at index 5 − 1 + 3 = 7.
        for (t, &v) in envelope.iter().enumerate() {
            assert_eq!(v, if t == 7 { 10.0 } else { 0.0 }, "frame {t}");
        }
    }

    #[test]
    fn median_ignores_a_single_loud_band() {
        let mut s = Features::zeros(6, 5);
        s.frame_mut(2)[0] = 50.0; // the 2 − 1 difference lands at index 2 + 2
        assert_eq!(onset_strength(&s, BandAggregate::Median)[4], 0.0);
        assert_eq!(onset_strength(&s, BandAggregate::Mean)[4], 10.0);
    }

    #[test]
    fn median_is_the_middle_of_the_sorted_values() {
        for values in [vec![3.0f32], vec![2.0, 1.0], vec![5.0, 1.0, 4.0, 4.0, 0.0, 2.0], vec![0.5, 7.0, 7.0, 1.0, 3.0]]
        {
            let mut sorted = values.clone();
            sorted.sort_by(f32::total_cmp);
            let m = sorted.len() / 2;
            let expected = if sorted.len() % 2 == 1 { sorted[m] } else { 0.5 * (sorted[m - 1] + sorted[m]) };
            assert_eq!(median(&mut values.clone()), expected, "{values:?}");
        }
    }

    #[test]
    fn peaks_are_found_on_isolated_pulses_only() {
        let mut envelope = vec![0.0f32; 40];
        for &t in &[5, 15, 25] {
            envelope[t] = 1.0;
        }
        envelope[26] = 0.02; // below delta above the local mean: not a peak
        assert_eq!(onset_peaks(&envelope), vec![5, 15, 25]);
        assert!(onset_peaks(&[0.0; 10]).is_empty());
    }
}
