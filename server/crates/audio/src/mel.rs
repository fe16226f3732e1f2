//! Mel filterbank (librosa 0.11 `filters.mel`: Slaney mel scale, `norm="slaney"`, 0 Hz … Nyquist),
//! the mel power spectrogram and its conversion to decibels (`power_to_db`).

use crate::constants::{N_FFT, POWER_DB_FLOOR, SAMPLE_RATE};
use crate::features::Features;
use crate::spectrum::N_BINS;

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

    /// Mel power spectrogram `[frames, n_mels]` of a power spectrogram `[frames, N_BINS]`.
    pub fn apply(&self, power: &Features) -> Features {
        assert_eq!(power.dims, N_BINS, "a power spectrogram has N_BINS columns");
        let mut mel = Features::zeros(power.frames, self.n_mels());
        for t in 0..power.frames {
            let spectrum = power.frame(t);
            for (out, band) in mel.frame_mut(t).iter_mut().zip(&self.bands) {
                let bins = &spectrum[band.first_bin..band.first_bin + band.weights.len()];
                *out = bins.iter().zip(&band.weights).map(|(p, w)| p * w).sum();
            }
        }
        mel
    }
}

/// `10·log10(max(S, 1e-10))` in place; with `top_db`, also raise everything to at least
/// `max − top_db` (librosa `power_to_db(S, ref=1.0, amin=1e-10, top_db)`; the maximum is taken
/// over the whole matrix, i.e. the whole song).
pub fn power_to_db(values: &mut [f32], top_db: Option<f32>) {
    for value in values.iter_mut() {
        *value = 10.0 * value.max(POWER_DB_FLOOR).log10();
    }
    if let Some(range) = top_db {
        let floor = values.iter().copied().fold(f32::NEG_INFINITY, f32::max) - range;
        for value in values.iter_mut() {
            *value = value.max(floor);
        }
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
    fn power_to_db_floors_and_clips() {
        let mut values = vec![1.0, 0.1, 0.0, 1e-12];
        power_to_db(&mut values, None);
        assert_eq!(values, vec![0.0, -10.0, -100.0, -100.0]);
        let mut clipped = vec![1.0, 0.1, 0.0];
        power_to_db(&mut clipped, Some(80.0));
        assert_eq!(clipped, vec![0.0, -10.0, -80.0]);
    }
}
