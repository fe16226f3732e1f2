//! Mel filterbank (librosa 0.11 `filters.mel`: Slaney mel scale, `norm="slaney"`, 0 Hz … Nyquist),
//! the log-mel spectrogram (`power_to_db(melspectrogram(…))`).

use std::ops::Range;

use crate::constants::{N_FFT, POWER_DB_FLOOR, SAMPLE_RATE};
use crate::features::Features;
use crate::parallel::join;
use crate::spectrum::{for_each_power_batch, frame_count, PowerBatch, N_BINS, POWER_BATCH};

/// One triangular filter: weights over the spectrum bins `first_bin .. first_bin + weights.len()`.
#[derive(Debug, Clone)]
struct MelBand {
    first_bin: usize,
    weights: Vec<f32>,
}

/// `n_mels` Slaney-normalised triangular filters over the [`N_BINS`] bins of a power spectrum.
#[derive(Debug, Clone)]
pub struct MelFilterbank {
    bands: Vec<MelBand>,
}

/// Slaney's mel scale: linear (3 mel per 200 Hz) below 1 kHz, logarithmic above.
const SLANEY_HZ_PER_MEL: f64 = 200.0 / 3.0;
const SLANEY_LOG_START_HZ: f64 = 1000.0;
const SLANEY_LOG_START_MEL: f64 = SLANEY_LOG_START_HZ / SLANEY_HZ_PER_MEL;

fn slaney_log_step() -> f64 {
    6.4f64.ln() / 27.0
}

pub fn hz_to_mel(hz: f64) -> f64 {
    if hz >= SLANEY_LOG_START_HZ {
        SLANEY_LOG_START_MEL + (hz / SLANEY_LOG_START_HZ).ln() / slaney_log_step()
    } else {
        hz / SLANEY_HZ_PER_MEL
    }
}

pub fn mel_to_hz(mel: f64) -> f64 {
    if mel >= SLANEY_LOG_START_MEL {
        SLANEY_LOG_START_HZ * (slaney_log_step() * (mel - SLANEY_LOG_START_MEL)).exp()
    } else {
        mel * SLANEY_HZ_PER_MEL
    }
}

impl MelFilterbank {
    /// The filterbank librosa builds for `melspectrogram(sr=SAMPLE_RATE, n_fft=N_FFT, n_mels)`.
    pub fn new(n_mels: usize) -> Self {
        let nyquist = SAMPLE_RATE as f64 / 2.0;
        let (mel_min, mel_max) = (hz_to_mel(0.0), hz_to_mel(nyquist));
        // n_mels + 2 edges equally spaced on the mel scale.
        let edges_hz: Vec<f64> = (0..n_mels + 2)
            .map(|i| mel_to_hz(mel_min + (mel_max - mel_min) * i as f64 / (n_mels + 1) as f64))
            .collect();
        let bin_hz = |bin: usize| bin as f64 * SAMPLE_RATE as f64 / N_FFT as f64;
        let bands = (0..n_mels)
            .map(|m| {
                let (lower, centre, upper) = (edges_hz[m], edges_hz[m + 1], edges_hz[m + 2]);
                let area_norm = 2.0 / (upper - lower);
                let weights: Vec<(usize, f32)> = (0..N_BINS)
                    .filter_map(|bin| {
                        let f = bin_hz(bin);
                        let rising = (f - lower) / (centre - lower);
                        let falling = (upper - f) / (upper - centre);
                        let weight = rising.min(falling).max(0.0) * area_norm;
                        (weight > 0.0).then_some((bin, weight as f32))
                    })
                    .collect();
                MelBand {
                    first_bin: weights.first().map_or(0, |&(bin, _)| bin),
                    weights: weights.iter().map(|&(_, w)| w).collect(),
                }
            })
            .collect();
        Self { bands }
    }

    pub fn n_mels(&self) -> usize {
        self.bands.len()
    }

    /// Writes the mel power of a batch's frames into `rows` (`[batch.frames, n_mels]`). Each
    /// band is `Σ power[bin] · weight` over its bins in ascending order, one frame per lane.
    pub fn apply_batch(&self, batch: &PowerBatch, rows: &mut [f32]) {
        let n_mels = self.n_mels();
        for (m, band) in self.bands.iter().enumerate() {
            let mut sums = [0.0f32; POWER_BATCH];
            for (i, &weight) in band.weights.iter().enumerate() {
                let at = (band.first_bin + i) * POWER_BATCH;
                for (sum, &power) in sums.iter_mut().zip(&batch.power[at..at + POWER_BATCH]) {
                    *sum += power * weight;
                }
            }
            for (lane, &sum) in sums[..batch.frames].iter().enumerate() {
                rows[lane * n_mels + m] = sum;
            }
        }
    }
}

/// Log-mel spectrograms `10·log10(max(S, 1e-10))` `[frames, n_mels]` of `samples`, one per bank,
/// from a single STFT pass (the power spectrogram itself is never stored). The frames are split
/// over two threads; every value is what a sequential computation gives, bit for bit.
pub fn log_mel_spectrograms(samples: &[f32], banks: &[&MelFilterbank]) -> Vec<Features> {
    let frames = frame_count(samples.len());
    let middle = frames / 2;
    let mut spectrograms: Vec<Features> = banks.iter().map(|bank| Features::zeros(frames, bank.n_mels())).collect();
    let (mut first, mut second): (Vec<&mut [f32]>, Vec<&mut [f32]>) = spectrograms
        .iter_mut()
        .map(|spectrogram| {
            let dims = spectrogram.dims;
            spectrogram.data.split_at_mut(middle * dims)
        })
        .unzip();
    let fill = |frames: Range<usize>, outputs: &mut [&mut [f32]]| {
        for_each_power_batch(samples, frames.clone(), |batch| {
            for (bank, rows) in banks.iter().zip(outputs.iter_mut()) {
                let n_mels = bank.n_mels();
                let start = (batch.first_frame - frames.start) * n_mels;
                let batch_rows = &mut rows[start..start + batch.frames * n_mels];
                bank.apply_batch(batch, batch_rows);
                to_db(batch_rows);
            }
        });
    };
    join(|| fill(0..middle, &mut first), || fill(middle..frames, &mut second));
    spectrograms
}

/// `10·log10(max(S, 1e-10))` in place (librosa `power_to_db(S, ref=1.0, amin=1e-10, top_db=None)`).
pub fn to_db(values: &mut [f32]) {
    for value in values.iter_mut() {
        *value = 10.0 * value.max(POWER_DB_FLOOR).log10();
    }
}

/// Raises every dB value to at least `max − top_db`, the maximum taken over all of `values`, i.e.
/// the whole song (what librosa's `power_to_db(top_db=…)` adds to [`to_db`]).
pub fn clip_below_peak(values: &mut [f32], top_db: f32) {
    let floor = values.iter().copied().fold(f32::NEG_INFINITY, f32::max) - top_db;
    for value in values.iter_mut() {
        *value = value.max(floor);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn slaney_scale_round_trips_and_is_linear_below_1khz() {
        assert!((hz_to_mel(1000.0) - 15.0).abs() < 1e-12);
        assert!((hz_to_mel(200.0) - 3.0).abs() < 1e-12);
        for hz in [0.0, 55.0, 999.0, 1000.0, 4321.0, 7680.0] {
            assert!((mel_to_hz(hz_to_mel(hz)) - hz).abs() < 1e-9);
        }
    }

    #[test]
    fn bands_are_ordered_cover_the_spectrum_and_have_unit_area_in_hz() {
        let bank = MelFilterbank::new(80);
        assert_eq!(bank.n_mels(), 80);
        let bin_hz = SAMPLE_RATE as f64 / N_FFT as f64;
        for pair in bank.bands.windows(2) {
            assert!(pair[0].first_bin <= pair[1].first_bin);
        }
        // Slaney normalisation: each triangle integrates to ~1 over Hz (wide bands, coarse bins).
        for band in &bank.bands[40..] {
            let area: f64 = band.weights.iter().map(|&w| w as f64 * bin_hz).sum();
            assert!((area - 1.0).abs() < 0.05, "area {area}");
        }
    }

    #[test]
    fn the_one_pass_spectrograms_are_the_per_frame_definition_bit_for_bit() {
        // The `mel` set feeds a model: batching, threads and the fused pass must not change a bit.
        // Reference: one frame at a time, |FFT|², then each band's sum over its bins in order.
        let samples: Vec<f32> =
            (0..40 * 512 + 77).map(|i| ((i as f32 * 0.013).sin() + (i as f32 * 0.37).cos() * 0.3) * 0.5).collect();
        let banks = [MelFilterbank::new(80), MelFilterbank::new(128)];
        let ours = log_mel_spectrograms(&samples, &[&banks[0], &banks[1]]);
        let window = crate::spectrum::periodic_hann(N_FFT);
        let fft = realfft::RealFftPlanner::<f32>::new().plan_fft_forward(N_FFT);
        let (mut frame, mut spectrum) = (fft.make_input_vec(), fft.make_output_vec());
        for t in 0..frame_count(samples.len()) {
            crate::spectrum::centred_frame(&samples, t * 512, &window, &mut frame);
            fft.process(&mut frame, &mut spectrum).unwrap();
            let power: Vec<f32> = spectrum.iter().map(|c| c.norm_sqr()).collect();
            for (bank, mel) in banks.iter().zip(&ours) {
                for (band, &value) in bank.bands.iter().zip(mel.frame(t)) {
                    let bins = &power[band.first_bin..band.first_bin + band.weights.len()];
                    let mut expected = [bins.iter().zip(&band.weights).map(|(p, w)| p * w).sum()];
                    to_db(&mut expected);
                    assert_eq!(value.to_bits(), expected[0].to_bits(), "frame {t}");
                }
            }
        }
    }

    #[test]
    fn decibels_floor_and_clip() {
        let mut values = vec![1.0, 0.1, 0.0, 1e-12];
        to_db(&mut values);
        assert_eq!(values, vec![0.0, -10.0, -100.0, -100.0]);
        let mut clipped = vec![1.0, 0.1, 0.0];
        to_db(&mut clipped);
        clip_below_peak(&mut clipped, 80.0);
        assert_eq!(clipped, vec![0.0, -10.0, -80.0]);
    }
}
