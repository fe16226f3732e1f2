//! Centred short-time power spectrum, librosa 0.11's `stft` + `|·|²` (`melspectrogram`'s `S`).
//!
//! Frame `t` is the [`N_FFT`]-sample window centred on sample `t · HOP_LENGTH`: the signal is padded
//! with `N_FFT / 2` zeros on both sides (librosa's `center=True, pad_mode="constant"`) and windowed
//! with a periodic Hann window. A clip of `n` samples gives `1 + n / HOP_LENGTH` frames.

use std::ops::Range;

use realfft::RealFftPlanner;

use crate::constants::{HOP_LENGTH, N_FFT};

/// Frequency bins of one spectrum frame (`N_FFT / 2 + 1`, 0 … Nyquist).
pub const N_BINS: usize = N_FFT / 2 + 1;

/// Frames of a clip of `n_samples` (docs/contracts.md §1).
pub fn frame_count(n_samples: usize) -> usize {
    1 + n_samples / HOP_LENGTH
}

/// Periodic Hann window of `len` samples (scipy `get_window("hann", len, fftbins=True)`).
pub fn periodic_hann(len: usize) -> Vec<f32> {
    (0..len).map(|i| (0.5 - 0.5 * (std::f64::consts::TAU * i as f64 / len as f64).cos()) as f32).collect()
}

/// The part of the `len`-sample frame centred on `centre` (its sample `len / 2`) that lies inside
/// `samples`: `(offset of that part in the frame, those samples)`; the rest of the frame is beyond
/// the signal's ends.
pub fn frame_overlap(samples: &[f32], centre: usize, len: usize) -> (usize, &[f32]) {
    let half = len / 2;
    let first = centre.saturating_sub(half);
    let last = (centre + len - half).min(samples.len());
    if first >= last {
        return (0, &[]);
    }
    (first + half - centre, &samples[first..last])
}

/// Fills `frame` with `samples` around `centre` (zeros beyond the signal's ends), times `window`
/// (`window.len() == frame.len()`, even).
pub fn centred_frame(samples: &[f32], centre: usize, window: &[f32], frame: &mut [f32]) {
    frame.fill(0.0);
    let (offset, inside) = frame_overlap(samples, centre, frame.len());
    for ((slot, &sample), &w) in frame[offset..].iter_mut().zip(inside).zip(&window[offset..]) {
        *slot = sample * w;
    }
}

/// Frames per [`PowerBatch`]: consumers sum over bins with one frame per SIMD lane.
pub const POWER_BATCH: usize = 8;

/// `|STFT|²` of up to [`POWER_BATCH`] consecutive frames, bin-major: `power[bin * POWER_BATCH +
/// lane]` is bin `bin` (0 … [`N_BINS`] − 1) of frame `first_frame + lane`, for `lane < frames`.
pub struct PowerBatch {
    pub first_frame: usize,
    pub frames: usize,
    pub power: Vec<f32>,
}

/// The power spectra `|STFT|²` of frames `frames` (indices as in [`frame_count`]), handed to
/// `sink` batch by batch in frame order. Each value is `re² + im²` of the frame's FFT, the same
/// bits whatever the batching.
pub fn for_each_power_batch(samples: &[f32], frames: Range<usize>, mut sink: impl FnMut(&PowerBatch)) {
    let window = periodic_hann(N_FFT);
    let fft = RealFftPlanner::<f32>::new().plan_fft_forward(N_FFT);
    let mut input = fft.make_input_vec();
    let mut spectrum = fft.make_output_vec();
    let mut scratch = fft.make_scratch_vec();
    let mut batch = PowerBatch { first_frame: frames.start, frames: 0, power: vec![0.0; N_BINS * POWER_BATCH] };
    for first_frame in frames.clone().step_by(POWER_BATCH) {
        batch.first_frame = first_frame;
        batch.frames = POWER_BATCH.min(frames.end - first_frame);
        for lane in 0..batch.frames {
            let t = first_frame + lane;
            centred_frame(samples, t * HOP_LENGTH, &window, &mut input);
            fft.process_with_scratch(&mut input, &mut spectrum, &mut scratch).expect("buffers come from the same plan");
            for (bin, value) in spectrum.iter().enumerate() {
                batch.power[bin * POWER_BATCH + lane] = value.norm_sqr();
            }
        }
        sink(&batch);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::constants::SAMPLE_RATE;

    /// `[frames][N_BINS]` from the batches.
    fn power_spectrogram(samples: &[f32]) -> Vec<Vec<f32>> {
        let mut rows = Vec::new();
        for_each_power_batch(samples, 0..frame_count(samples.len()), |batch| {
            for lane in 0..batch.frames {
                rows.push((0..N_BINS).map(|bin| batch.power[bin * POWER_BATCH + lane]).collect());
            }
        });
        rows
    }

    #[test]
    fn frame_count_follows_the_contract() {
        assert_eq!(frame_count(0), 1);
        assert_eq!(frame_count(511), 1);
        assert_eq!(frame_count(512), 2);
        assert_eq!(frame_count(15_360), 31);
    }

    #[test]
    fn a_sine_peaks_in_its_bin_with_parseval_energy() {
        // 750 Hz sits exactly on bin 750 · 2048 / 15360 = 100.
        let n = SAMPLE_RATE as usize;
        let samples: Vec<f32> =
            (0..n).map(|i| (std::f32::consts::TAU * 750.0 * i as f32 / SAMPLE_RATE as f32).sin()).collect();
        let power = power_spectrogram(&samples);
        let frame = &power[15];
        let peak = (0..N_BINS).max_by(|&a, &b| frame[a].total_cmp(&frame[b])).unwrap();
        assert_eq!(peak, 100);
        // Amplitude 1 sine, Hann window: |X[k]| = sum(w) / 2 = N/4 → power N²/16.
        let expected = (N_FFT * N_FFT) as f32 / 16.0;
        assert!((frame[100] / expected - 1.0).abs() < 1e-3, "{} vs {expected}", frame[100]);
    }

    #[test]
    fn frame_zero_is_centred_on_sample_zero() {
        // An impulse at sample 0 lands in the window centre of frame 0 (weight 1) and outside frame 4.
        let mut samples = vec![0.0f32; 4 * HOP_LENGTH + 1];
        samples[0] = 1.0;
        let power = power_spectrogram(&samples);
        assert_eq!(power.len(), 5);
        assert!((power[0][0] - 1.0).abs() < 1e-6);
        assert_eq!(power[4][0], 0.0);
    }
}
