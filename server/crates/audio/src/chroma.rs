//! Chroma CENS (librosa 0.11 `feature.chroma_cens` defaults): a constant-Q transform of 7 octaves ×
//! 36 bins from C1, folded to 12 pitch classes, L1-normalised, quantised, smoothed over 41 frames
//! and L2-normalised.
//!
//! The constant-Q transform follows librosa's multirate `cqt`: the top octave is computed at
//! 15,360 Hz, then the signal is halved in rate (and the hop with it) for each lower octave, so
//! every octave uses the same short (512-point) filters. Each octave is an STFT with a rectangular
//! window whose bins are projected onto the Fourier transforms of Hann-windowed complex
//! exponentials ("wavelets"), sparsified to 99% of their energy. Tuning is assumed to be 0 (A440);
//! librosa estimates it per song, which shifts its bins by a fraction of a bin at most.

use std::f64::consts::{PI, TAU};

use realfft::num_complex::Complex;
use realfft::RealFftPlanner;
use rustfft::FftPlanner;

use crate::constants::{
    CENS_QUANT_STEPS, CENS_SMOOTHING_FRAMES, CQT_BINS_PER_OCTAVE, CQT_FMIN_HZ, CQT_OCTAVES,
    CQT_SPARSITY, HOP_LENGTH, N_CHROMA, SAMPLE_RATE,
};
use crate::features::Features;
use crate::spectrum::{centred_frame, frame_count, periodic_hann};

const N_CQT_BINS: usize = CQT_BINS_PER_OCTAVE * CQT_OCTAVES;

/// Chroma CENS `[frames, 12]` (C, C#, …, B) of mono samples at [`SAMPLE_RATE`].
pub fn chroma_cens(samples: &[f32]) -> Features {
    let cqt = constant_q_magnitude(samples);
    let mut chroma = fold_to_pitch_classes(&cqt);
    for t in 0..chroma.frames {
        normalize(chroma.frame_mut(t), 1);
    }
    for value in chroma.data.iter_mut() {
        *value = 0.25
            * CENS_QUANT_STEPS
                .iter()
                .filter(|&&step| *value > step)
                .count() as f32;
    }
    let mut cens = smooth_over_time(&chroma);
    for t in 0..cens.frames {
        normalize(cens.frame_mut(t), 2);
    }
    cens
}

/// Centre frequency of constant-Q bin `bin`, Hz.
pub fn cqt_bin_hz(bin: usize) -> f64 {
    CQT_FMIN_HZ * 2f64.powf(bin as f64 / CQT_BINS_PER_OCTAVE as f64)
}

/// Pitch class (0 = C) of constant-Q bin `bin`: three bins per semitone, the middle one on the note.
pub fn pitch_class_of_bin(bin: usize) -> usize {
    let per_class = CQT_BINS_PER_OCTAVE / N_CHROMA;
    ((bin % CQT_BINS_PER_OCTAVE + per_class / 2) % CQT_BINS_PER_OCTAVE) / per_class
}

/// Relative bandwidth of the filters (librosa `_relative_bandwidth` for log-spaced bins); Q = 1/α.
fn relative_bandwidth() -> f64 {
    let r = 2f64.powf(2.0 / CQT_BINS_PER_OCTAVE as f64);
    (r - 1.0) / (r + 1.0)
}

/// `|CQT|` `[frames, 252]`, bin 0 = C1, librosa's scaling (`scale=True`: divided by √(filter length)).
pub fn constant_q_magnitude(samples: &[f32]) -> Features {
    let frames = frame_count(samples.len());
    let q = 1.0 / relative_bandwidth();
    let mut out = Features::zeros(frames, N_CQT_BINS);
    let mut signal = samples.to_vec();
    let mut rate = SAMPLE_RATE as f64;
    let mut hop = HOP_LENGTH;
    for octave in 0..CQT_OCTAVES {
        let first_bin = N_CQT_BINS - CQT_BINS_PER_OCTAVE * (octave + 1);
        let bins: Vec<usize> = (first_bin..first_bin + CQT_BINS_PER_OCTAVE).collect();
        let kernels = OctaveKernels::new(&bins, rate, q, (SAMPLE_RATE as f64 / rate).sqrt());
        kernels.respond(&signal, hop, &mut out);
        if octave + 1 < CQT_OCTAVES {
            signal = decimate_by_two(&signal);
            rate /= 2.0;
            hop /= 2;
        }
    }
    for t in 0..frames {
        for (bin, value) in out.frame_mut(t).iter_mut().enumerate() {
            let length_at_full_rate = q * SAMPLE_RATE as f64 / cqt_bin_hz(bin);
            *value /= length_at_full_rate.sqrt() as f32;
        }
    }
    out
}

/// One constant-Q bin as sparse Fourier weights: `(column in the CQT, [(fft_bin, weight)])`.
type SparseFilter = (usize, Vec<(usize, Complex<f32>)>);

/// Sparse Fourier-domain filters of one octave at one sample rate.
struct OctaveKernels {
    n_fft: usize,
    filters: Vec<SparseFilter>,
}

impl OctaveKernels {
    fn new(bins: &[usize], rate: f64, q: f64, gain: f64) -> Self {
        let lengths: Vec<f64> = bins.iter().map(|&b| q * rate / cqt_bin_hz(b)).collect();
        let longest = lengths.iter().copied().fold(0.0, f64::max);
        let n_fft = 2usize.pow(longest.log2().ceil() as u32);
        let fft = FftPlanner::<f64>::new().plan_fft_forward(n_fft);
        let filters: Vec<SparseFilter> = bins
            .iter()
            .zip(&lengths)
            .map(|(&bin, &length)| {
                // Support [floor(−l/2), floor(l/2)), a Hann window of that many taps, unit L1 norm.
                let start = (-length / 2.0).floor() as i64;
                let taps = ((length / 2.0).floor() as i64 - start) as usize;
                let window = periodic_hann(taps);
                let l1: f64 = window.iter().map(|&w| w as f64).sum();
                let offset = (n_fft - taps) / 2;
                let scale = length / n_fft as f64 / l1;
                let mut buffer = vec![Complex::new(0.0f64, 0.0); n_fft];
                let freq = cqt_bin_hz(bin);
                for (k, &w) in window.iter().enumerate() {
                    let phase = TAU * freq * (start + k as i64) as f64 / rate;
                    buffer[offset + k] = Complex::from_polar(w as f64 * scale, phase);
                }
                fft.process(&mut buffer);
                let spectrum = &buffer[..n_fft / 2 + 1];
                (bin, sparsify(spectrum, gain))
            })
            .collect();
        Self { n_fft, filters }
    }

    /// Adds `|response|` of this octave's bins to `out` (frame `t` centred on sample `t · hop`).
    fn respond(&self, signal: &[f32], hop: usize, out: &mut Features) {
        let fft = RealFftPlanner::<f32>::new().plan_fft_forward(self.n_fft);
        let mut frame = fft.make_input_vec();
        let mut spectrum = fft.make_output_vec();
        let mut scratch = fft.make_scratch_vec();
        let rectangular = vec![1.0f32; self.n_fft];
        for t in 0..out.frames {
            centred_frame(signal, t * hop, &rectangular, &mut frame);
            fft.process_with_scratch(&mut frame, &mut spectrum, &mut scratch)
                .expect("buffers come from the same plan");
            let row = out.frame_mut(t);
            for (bin, weights) in &self.filters {
                let response: Complex<f32> = weights.iter().map(|&(k, w)| w * spectrum[k]).sum();
                row[*bin] = response.norm();
            }
        }
    }
}

/// Keeps the largest coefficients holding all but [`CQT_SPARSITY`] of the L1 mass (librosa
/// `sparsify_rows`), scaled by `gain`.
fn sparsify(spectrum: &[Complex<f64>], gain: f64) -> Vec<(usize, Complex<f32>)> {
    let magnitudes: Vec<f64> = spectrum.iter().map(|c| c.norm()).collect();
    let total: f64 = magnitudes.iter().sum();
    let mut sorted = magnitudes.clone();
    sorted.sort_by(f64::total_cmp);
    let mut cumulative = 0.0;
    let threshold = sorted
        .iter()
        .find(|&&m| {
            cumulative += m / total;
            cumulative >= CQT_SPARSITY
        })
        .copied()
        .unwrap_or(0.0);
    spectrum
        .iter()
        .zip(&magnitudes)
        .enumerate()
        .filter(|(_, (_, &m))| m >= threshold)
        .map(|(k, (c, _))| (k, Complex::new((c.re * gain) as f32, (c.im * gain) as f32)))
        .collect()
}

/// Half-rate signal: a zero-phase 33-tap Kaiser-windowed half-band low-pass (≈80 dB stop band
/// from 0.33 of the input rate), every other sample, `ceil(n / 2)` samples, scaled by √2 to keep
/// the energy (librosa `resample(scale=True)`). Only the band below ~0.55 × the new Nyquist feeds
/// the next octave's filters, which the half-band passes flat (to 0.17 of the input rate) while
/// rejecting its aliases.
fn decimate_by_two(signal: &[f32]) -> Vec<f32> {
    const HALF_TAPS: usize = 16;
    const KAISER_BETA: f64 = 8.0;
    let bessel_i0 = |x: f64| {
        let (mut sum, mut term, mut k) = (1.0, 1.0, 1.0);
        while term > 1e-12 * sum {
            term *= (x / (2.0 * k)).powi(2);
            sum += term;
            k += 1.0;
        }
        sum
    };
    // A half-band filter is symmetric and zero at even offsets other than 0: keep h(0) and
    // h(k) = h(−k) for odd k, and fold the two sides of each pair into one multiply.
    let tap = |k: usize| {
        let j = k as f64;
        let sinc = if k == 0 {
            0.5
        } else {
            (PI * j / 2.0).sin() / (PI * j)
        };
        let ratio = j / HALF_TAPS as f64;
        let window = bessel_i0(KAISER_BETA * (1.0 - ratio * ratio).sqrt()) / bessel_i0(KAISER_BETA);
        (sinc * window * 2f64.sqrt()) as f32
    };
    let centre_tap = tap(0);
    let odd_taps: Vec<(usize, f32)> = (1..=HALF_TAPS).step_by(2).map(|k| (k, tap(k))).collect();
    let mut padded = vec![0.0f32; signal.len() + 2 * HALF_TAPS + 1];
    padded[HALF_TAPS..HALF_TAPS + signal.len()].copy_from_slice(signal);
    (0..signal.len().div_ceil(2))
        .map(|m| {
            let centre = 2 * m + HALF_TAPS;
            let sides: f32 = odd_taps
                .iter()
                .map(|&(k, h)| h * (padded[centre - k] + padded[centre + k]))
                .sum();
            centre_tap * padded[centre] + sides
        })
        .collect()
}

/// Sums the magnitudes of the three bins of each pitch class over all octaves → `[frames, 12]`.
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
    let window: Vec<f64> = (0..len)
        .map(|i| 0.5 - 0.5 * (TAU * i as f64 / (len - 1) as f64).cos())
        .collect();
    let total: f64 = window.iter().sum();
    let half = (len / 2) as isize;
    let mut out = Features::zeros(chroma.frames, chroma.dims);
    for t in 0..chroma.frames as isize {
        let row = out.frame_mut(t as usize);
        for (j, &w) in window.iter().enumerate() {
            let source = t + j as isize - half;
            if source < 0 || source >= chroma.frames as isize {
                continue;
            }
            for (value, &q) in row.iter_mut().zip(chroma.frame(source as usize)) {
                *value += (w / total) as f32 * q;
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sine(freq: f64, seconds: f64) -> Vec<f32> {
        let n = (SAMPLE_RATE as f64 * seconds) as usize;
        (0..n)
            .map(|i| (TAU * freq * i as f64 / SAMPLE_RATE as f64).sin() as f32 * 0.5)
            .collect()
    }

    #[test]
    fn pitch_classes_are_centred_on_their_notes() {
        assert_eq!(pitch_class_of_bin(0), 0); // C1
        assert_eq!(pitch_class_of_bin(1), 0);
        assert_eq!(pitch_class_of_bin(35), 0); // the bin just below C2 still counts as C
        assert_eq!(pitch_class_of_bin(2), 1);
        assert_eq!(pitch_class_of_bin(9 * 3 + 36 * 3), 9); // A4
    }

    #[test]
    fn a_sine_peaks_in_its_constant_q_bin_in_every_octave() {
        for (bin, label) in [(3 * 36 + 27, "A4"), (5 * 36 + 12, "E6"), (36 + 7, "~C#2")] {
            let cqt = constant_q_magnitude(&sine(cqt_bin_hz(bin), 3.0));
            let frame = cqt.frame(cqt.frames / 2);
            let peak = (0..N_CQT_BINS)
                .max_by(|&a, &b| frame[a].total_cmp(&frame[b]))
                .unwrap();
            assert_eq!(peak, bin, "{label}");
        }
    }

    #[test]
    fn constant_q_magnitudes_match_librosa_across_octaves() {
        // librosa 0.11 `abs(cqt(0.5·sin(2π f t), sr=15360, n_bins=252, bins_per_octave=36,
        // tuning=0))` at the centre frame, f = the bin's frequency (computed once with librosa):
        // √2 less per octave up, as its `scale=True` divides by √(filter length).
        for (bin, librosa) in [
            (45, 25.318_607f32),
            (81, 17.902_958),
            (153, 8.951_484),
            (225, 4.475_741_4),
        ] {
            let cqt = constant_q_magnitude(&sine(cqt_bin_hz(bin), 4.0));
            let ours = cqt.frame(cqt.frames / 2)[bin];
            assert!(
                (ours / librosa - 1.0).abs() < 0.02,
                "bin {bin}: {ours} vs librosa {librosa}"
            );
        }
    }

    #[test]
    fn a_sine_gives_its_chroma_bin() {
        // A4 = 440 Hz → class 9; G3 ≈ 196 Hz → class 7.
        for (freq, class) in [(440.0, 9), (195.998, 7)] {
            let cens = chroma_cens(&sine(freq, 3.0));
            assert_eq!(cens.dims, 12);
            let frame = cens.frame(cens.frames / 2);
            let peak = (0..12)
                .max_by(|&a, &b| frame[a].total_cmp(&frame[b]))
                .unwrap();
            assert_eq!(peak, class, "{freq} Hz");
            let norm: f32 = frame.iter().map(|v| v * v).sum();
            assert!((norm - 1.0).abs() < 1e-4);
        }
    }
}
