//! The constant-Q transform behind the chroma features (librosa 0.11 `cqt` with the arguments of
//! `feature.chroma_cens`): [`CQT_OCTAVES`] octaves of [`CQT_BINS_PER_OCTAVE`] log-spaced bins from
//! C1 ([`CQT_FMIN_HZ`]), one frame per [`HOP_LENGTH`] samples at [`SAMPLE_RATE`].
//!
//! It lives apart from [`crate::chroma`] because it is a generic spectral transform (the same
//! `|CQT|` a pitch or key feature would read), with its own numerics to keep right: the
//! filter-kernel construction, the multirate octave ladder and the batched FFT. Chroma only folds
//! its output into pitch classes and normalises it.
//!
//! It follows librosa's multirate `cqt`: the top octave is computed at 15,360 Hz, then the signal
//! is halved in rate (and the hop with it) for each lower octave, so every octave uses the same
//! short (512-point) filters. Each octave is an STFT with a rectangular window whose bins are
//! projected onto the Fourier transforms of Hann-windowed complex exponentials ("wavelets"),
//! sparsified to 99% of their energy. Tuning is assumed to be 0 (A440); librosa estimates it per
//! song, which shifts its bins by a fraction of a bin at most.
//!
//! Shapes and units: [`constant_q_magnitude`] maps `n` mono samples at [`SAMPLE_RATE`] (full scale
//! ±1) to `[frames, N_CQT_BINS]` magnitudes, `frames = 1 + n / HOP_LENGTH` (the STFT's framing,
//! [`crate::spectrum::frame_count`]: frame `t` is centred on sample `t · HOP_LENGTH`), column `b`
//! being the bin centred on [`cqt_bin_hz`]`(b)` Hz. Magnitudes have librosa's `scale=True`: a sine
//! of amplitude `A` on a bin's centre reads `A · √L / 2`, `L = Q · 15360 / f` the bin's filter
//! length in samples at 15,360 Hz (Q ≈ 51.9), so √2 less per octave up.

use std::borrow::Cow;
use std::f64::consts::{PI, TAU};
use std::ops::Range;
use std::sync::{Arc, OnceLock};

use rustfft::num_complex::Complex;
use rustfft::{Fft, FftPlanner};

use crate::constants::{CQT_BINS_PER_OCTAVE, CQT_FMIN_HZ, CQT_OCTAVES, CQT_SPARSITY, HOP_LENGTH, SAMPLE_RATE};
use crate::features::Features;
use crate::parallel::for_two_halves;
use crate::spectrum::{frame_count, frame_overlap, periodic_hann};

/// Constant-Q bins of a frame: [`CQT_BINS_PER_OCTAVE`] × [`CQT_OCTAVES`] = 252, bin 0 = C1.
pub const N_CQT_BINS: usize = CQT_BINS_PER_OCTAVE * CQT_OCTAVES;

/// Centre frequency of constant-Q bin `bin`, Hz.
pub fn cqt_bin_hz(bin: usize) -> f64 {
    CQT_FMIN_HZ * 2f64.powf(bin as f64 / CQT_BINS_PER_OCTAVE as f64)
}

/// Relative bandwidth of the filters (librosa `_relative_bandwidth` for log-spaced bins); Q = 1/α.
fn relative_bandwidth() -> f64 {
    let r = 2f64.powf(2.0 / CQT_BINS_PER_OCTAVE as f64);
    (r - 1.0) / (r + 1.0)
}

/// `|CQT|` `[frames, 252]`, bin 0 = C1, librosa's scaling (`scale=True`: divided by √(filter length)).
///
/// Octave `k` (0 = the top one) reads the signal decimated `k` times with hop `512 / 2^k`, so all
/// octaves have the same frames. The frames are split in two halves computed on two threads.
pub fn constant_q_magnitude(samples: &[f32]) -> Features {
    let frames = frame_count(samples.len());
    let kernel = OctaveKernel::shared();
    let mut octaves: Vec<Cow<[f32]>> = vec![Cow::Borrowed(samples)];
    for _ in 1..CQT_OCTAVES {
        let next = decimate_by_two(octaves.last().expect("starts with the signal"));
        octaves.push(Cow::Owned(next));
    }
    let mut out = Features::zeros(frames, N_CQT_BINS);
    for_two_halves(&mut out.data, N_CQT_BINS, |first_frame, rows| {
        let frames = first_frame..first_frame + rows.len() / N_CQT_BINS;
        let mut scratch = kernel.scratch();
        for (octave, signal) in octaves.iter().enumerate() {
            let first_column = N_CQT_BINS - CQT_BINS_PER_OCTAVE * (octave + 1);
            let hop = HOP_LENGTH >> octave;
            kernel.respond(signal, hop, frames.clone(), rows, first_column, &mut scratch);
        }
    });
    out
}

// Every octave halves the hop (librosa stops decimating at an odd hop; ours never gets there).
const _: () = assert!(HOP_LENGTH.is_multiple_of(1 << (CQT_OCTAVES - 1)));

/// Frames per batch: each FFT carries two frames (one as the real part, the next as the imaginary
/// part of a complex input), and the filters run across a batch's frames as SIMD lanes.
const FRAMES_PER_BATCH: usize = 16;

/// The 36 filters of one octave as weights on the DFT of a rectangular `n_fft`-sample frame.
///
/// One set serves every octave: octave `k` has the top octave's frequencies and sample rate both
/// divided by `2^k`, hence the same filters; librosa's gains (√(15360 / rate) on the filters,
/// 1 / √(length at 15,360 Hz) on the result) multiply to 1 / √(top-octave length) for all `k`.
struct OctaveKernel {
    n_fft: usize,
    fft: Arc<dyn Fft<f32>>,
    /// DFT bins that some filter reads (never 0: the two-frame split pairs bin `k` with `n − k`).
    band: Range<usize>,
    /// In CQT bin order within the octave.
    filters: Vec<BandFilter>,
}

/// One constant-Q bin: complex weights (split into real and imaginary parts) on the DFT bins
/// `band.start + offset ..`, zero where librosa's sparsification dropped a coefficient.
struct BandFilter {
    offset: usize,
    re: Vec<f32>,
    im: Vec<f32>,
}

/// Per-thread buffers of [`OctaveKernel::respond`].
struct Scratch {
    /// `FRAMES_PER_BATCH / 2` complex FFT inputs/outputs of `n_fft` each.
    pairs: Vec<Complex<f32>>,
    fft: Vec<Complex<f32>>,
    /// The band's DFT of each frame of the batch, `[bin][frame]`.
    re: Vec<f32>,
    im: Vec<f32>,
}

impl OctaveKernel {
    /// Built once per process (every song uses the same filters).
    fn shared() -> &'static Self {
        static KERNEL: OnceLock<OctaveKernel> = OnceLock::new();
        KERNEL.get_or_init(Self::new)
    }

    /// librosa's `__vqt_filter_fft` for the top octave at [`SAMPLE_RATE`]: Hann-windowed complex
    /// exponentials of length `Q · rate / f`, unit L1 norm, centred in the next power of two,
    /// Fourier transformed, scaled by `length / n_fft` and sparsified.
    fn new() -> Self {
        let rate = SAMPLE_RATE as f64;
        let q = 1.0 / relative_bandwidth();
        let bins: Vec<usize> = (N_CQT_BINS - CQT_BINS_PER_OCTAVE..N_CQT_BINS).collect();
        let lengths: Vec<f64> = bins.iter().map(|&b| q * rate / cqt_bin_hz(b)).collect();
        let longest = lengths.iter().copied().fold(0.0, f64::max);
        let n_fft = 2usize.pow(longest.log2().ceil() as u32);
        let transform = FftPlanner::<f64>::new().plan_fft_forward(n_fft);
        let sparse: Vec<Vec<(usize, Complex<f64>)>> = bins
            .iter()
            .zip(&lengths)
            .map(|(&bin, &length)| {
                // Support [floor(−l/2), floor(l/2)), a Hann window of that many taps.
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
                transform.process(&mut buffer);
                // Real input: bins above n/2 mirror those below. The ½ undoes the two-frame
                // split's doubling (see `respond`).
                let gain = 0.5 / length.sqrt();
                sparsify(&buffer[..n_fft / 2 + 1]).into_iter().map(|(k, c)| (k, c * gain)).collect()
            })
            .collect();
        let first = sparse.iter().flat_map(|f| f.first()).map(|&(k, _)| k).min();
        let last = sparse.iter().flat_map(|f| f.last()).map(|&(k, _)| k).max();
        let band = first.expect("filters are not empty")..last.expect("idem") + 1;
        assert!(band.start > 0 && band.end <= n_fft / 2 + 1);
        let filters = sparse
            .iter()
            .map(|weights| {
                let offset = weights[0].0 - band.start;
                let width = weights[weights.len() - 1].0 + 1 - weights[0].0;
                let (mut re, mut im) = (vec![0.0f32; width], vec![0.0f32; width]);
                for &(k, c) in weights {
                    re[k - band.start - offset] = c.re as f32;
                    im[k - band.start - offset] = c.im as f32;
                }
                BandFilter { offset, re, im }
            })
            .collect();
        Self { n_fft, fft: FftPlanner::new().plan_fft_forward(n_fft), band, filters }
    }

    fn scratch(&self) -> Scratch {
        let band_values = self.band.len() * FRAMES_PER_BATCH;
        Scratch {
            pairs: vec![Complex::new(0.0, 0.0); self.n_fft * FRAMES_PER_BATCH / 2],
            fft: vec![Complex::new(0.0, 0.0); self.fft.get_inplace_scratch_len()],
            re: vec![0.0; band_values],
            im: vec![0.0; band_values],
        }
    }

    /// Writes `|response|` of the octave's bins for `frames` (frame `t` centred on sample
    /// `t · hop` of `signal`) into columns `first_column ..` of `rows` (`[frames, 252]`, from
    /// `frames.start`).
    fn respond(
        &self,
        signal: &[f32],
        hop: usize,
        frames: Range<usize>,
        rows: &mut [f32],
        first_column: usize,
        scratch: &mut Scratch,
    ) {
        let n = self.n_fft;
        for batch_start in frames.clone().step_by(FRAMES_PER_BATCH) {
            let count = FRAMES_PER_BATCH.min(frames.end - batch_start);
            let pairs = count.div_ceil(2);
            for (p, pair) in scratch.pairs.chunks_exact_mut(n).take(pairs).enumerate() {
                let t = batch_start + 2 * p;
                let (re_offset, re) = frame_overlap(signal, t * hop, n);
                let (im_offset, im) =
                    if 2 * p + 1 < count { frame_overlap(signal, (t + 1) * hop, n) } else { (0, &[][..]) };
                if re.len() == n && im.len() == n {
                    for ((z, &a), &b) in pair.iter_mut().zip(re).zip(im) {
                        *z = Complex::new(a, b);
                    }
                    continue;
                }
                // A frame reaching past either end of the signal (or a missing second frame).
                pair.fill(Complex::new(0.0, 0.0));
                for (z, &x) in pair[re_offset..].iter_mut().zip(re) {
                    z.re = x;
                }
                for (z, &x) in pair[im_offset..].iter_mut().zip(im) {
                    z.im = x;
                }
            }
            self.fft.process_with_scratch(&mut scratch.pairs[..pairs * n], &mut scratch.fft);
            // With z = a + i·b for real frames a, b: A[k] = Z[k] + conj Z[n−k] and
            // B[k] = −i·(Z[k] − conj Z[n−k]), both twice the true DFTs (the filters hold the ½).
            for (p, spectrum) in scratch.pairs.chunks_exact(n).take(pairs).enumerate() {
                for (j, k) in self.band.clone().enumerate() {
                    let (z, mirror) = (spectrum[k], spectrum[n - k].conj());
                    let (sum, difference) = (z + mirror, z - mirror);
                    let slot = j * FRAMES_PER_BATCH + 2 * p;
                    scratch.re[slot] = sum.re;
                    scratch.im[slot] = sum.im;
                    scratch.re[slot + 1] = difference.im;
                    scratch.im[slot + 1] = -difference.re;
                }
            }
            for (column, filter) in (first_column..).zip(&self.filters) {
                let mut acc_re = [0.0f32; FRAMES_PER_BATCH];
                let mut acc_im = [0.0f32; FRAMES_PER_BATCH];
                for (i, (&w_re, &w_im)) in filter.re.iter().zip(&filter.im).enumerate() {
                    let at = (filter.offset + i) * FRAMES_PER_BATCH;
                    let x_re = &scratch.re[at..at + FRAMES_PER_BATCH];
                    let x_im = &scratch.im[at..at + FRAMES_PER_BATCH];
                    for f in 0..FRAMES_PER_BATCH {
                        acc_re[f] += w_re * x_re[f] - w_im * x_im[f];
                        acc_im[f] += w_re * x_im[f] + w_im * x_re[f];
                    }
                }
                let first_row = batch_start - frames.start;
                for f in 0..count {
                    rows[(first_row + f) * N_CQT_BINS + column] =
                        (acc_re[f] * acc_re[f] + acc_im[f] * acc_im[f]).sqrt();
                }
            }
        }
    }
}

/// Keeps the largest coefficients holding all but [`CQT_SPARSITY`] of the L1 mass (librosa
/// `sparsify_rows`): `(bin, coefficient)`, ascending bins.
fn sparsify(spectrum: &[Complex<f64>]) -> Vec<(usize, Complex<f64>)> {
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
        .map(|(k, (&c, _))| (k, c))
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
        let sinc = if k == 0 { 0.5 } else { (PI * j / 2.0).sin() / (PI * j) };
        let ratio = j / HALF_TAPS as f64;
        let window = bessel_i0(KAISER_BETA * (1.0 - ratio * ratio).sqrt()) / bessel_i0(KAISER_BETA);
        (sinc * window * 2f64.sqrt()) as f32
    };
    let centre_tap = tap(0);
    let odd_taps: Vec<(usize, f32)> = (1..=HALF_TAPS).step_by(2).map(|k| (k, tap(k))).collect();
    // Polyphase form: with the odd samples o[i] = x[2i + 1], output m is
    // h(0)·x[2m] + Σ_k h(k)·(o[m − (k+1)/2] + o[m + (k−1)/2]) over odd k, contiguous in m for each
    // tap, so the loops over outputs vectorise. Blocks of outputs stay in cache across taps.
    const BLOCK: usize = 4096;
    let pad = HALF_TAPS / 2;
    let mut odd = vec![0.0f32; signal.len() / 2 + 2 * pad + 1];
    for (slot, pair) in odd[pad..].iter_mut().zip(signal.chunks_exact(2)) {
        *slot = pair[1];
    }
    let mut out: Vec<f32> = signal.chunks(2).map(|pair| centre_tap * pair[0]).collect();
    for (first, block) in (0..).step_by(BLOCK).zip(out.chunks_mut(BLOCK)) {
        for &(k, h) in &odd_taps {
            let before = &odd[first + pad - (k + 1) / 2..];
            let after = &odd[first + pad + (k - 1) / 2..];
            for ((y, &a), &b) in block.iter_mut().zip(before).zip(after) {
                *y += h * (a + b);
            }
        }
    }
    out
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// `seconds` of a sine at `freq` Hz, amplitude 0.5, at the feature rate.
    pub(crate) fn sine(freq: f64, seconds: f64) -> Vec<f32> {
        let n = (SAMPLE_RATE as f64 * seconds) as usize;
        (0..n).map(|i| (TAU * freq * i as f64 / SAMPLE_RATE as f64).sin() as f32 * 0.5).collect()
    }

    #[test]
    fn a_sine_peaks_in_its_constant_q_bin_in_every_octave() {
        for (bin, label) in [(3 * 36 + 27, "A4"), (5 * 36 + 12, "E6"), (36 + 7, "~C#2")] {
            let cqt = constant_q_magnitude(&sine(cqt_bin_hz(bin), 3.0));
            let frame = cqt.frame(cqt.frames / 2);
            let peak = (0..N_CQT_BINS).max_by(|&a, &b| frame[a].total_cmp(&frame[b])).unwrap();
            assert_eq!(peak, bin, "{label}");
        }
    }

    #[test]
    fn constant_q_magnitudes_match_librosa_across_octaves() {
        // librosa 0.11 `abs(cqt(0.5·sin(2π f t), sr=15360, n_bins=252, bins_per_octave=36,
        // tuning=0))` at the centre frame, f = the bin's frequency (computed once with librosa):
        // √2 less per octave up, as its `scale=True` divides by √(filter length).
        for (bin, librosa) in [(45, 25.318_607f32), (81, 17.902_958), (153, 8.951_484), (225, 4.475_741_4)] {
            let cqt = constant_q_magnitude(&sine(cqt_bin_hz(bin), 4.0));
            let ours = cqt.frame(cqt.frames / 2)[bin];
            assert!((ours / librosa - 1.0).abs() < 0.02, "bin {bin}: {ours} vs librosa {librosa}");
        }
    }

    #[test]
    fn every_frame_of_a_steady_sine_has_the_same_magnitude() {
        // Frames are computed in pairs, batches and two halves on two threads: any misplaced
        // frame would break the steadiness (away from the edges, where the filters see zeros).
        let bin = 3 * 36 + 27;
        let cqt = constant_q_magnitude(&sine(cqt_bin_hz(bin), 6.0));
        let reference = cqt.frame(cqt.frames / 2)[bin];
        for t in 45..cqt.frames - 45 {
            let value = cqt.frame(t)[bin];
            assert!((value / reference - 1.0).abs() < 1e-3, "frame {t}: {value} vs {reference}");
        }
    }

    #[test]
    fn a_click_peaks_at_its_own_frame_in_every_octave() {
        for click_frame in [36, 37] {
            let mut samples = vec![0.0f32; 120 * HOP_LENGTH];
            samples[click_frame * HOP_LENGTH] = 1.0;
            let cqt = constant_q_magnitude(&samples);
            for octave in 0..CQT_OCTAVES {
                let bin = N_CQT_BINS - CQT_BINS_PER_OCTAVE * octave - 1;
                let peak = (0..cqt.frames).max_by(|&a, &b| cqt.frame(a)[bin].total_cmp(&cqt.frame(b)[bin])).unwrap();
                assert_eq!(peak, click_frame, "octave {octave}, bin {bin}");
            }
        }
    }
}
