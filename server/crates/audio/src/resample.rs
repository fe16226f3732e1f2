//! Streaming conversion of decoded mono audio to the feature rate ([`SAMPLE_RATE`]) with rubato.
//!
//! Alignment is the point: sample `k` of the output is the input at time `k / SAMPLE_RATE`
//! (the resampler's group delay is removed), and a clip of `n` input samples at rate `r` yields
//! exactly `round(n · SAMPLE_RATE / r)` output samples (docs/contracts.md §1).

use rubato::{FftFixedIn, Resampler};

use crate::constants::{RESAMPLER_CHUNK_FRAMES, SAMPLE_RATE};
use crate::AudioError;

/// Lowest and highest native sample rate accepted, Hz. Outside this range a header is lying (and a
/// huge rate would make the resampler allocate FFTs of that size).
pub const MIN_INPUT_RATE_HZ: u32 = 1_000;
pub const MAX_INPUT_RATE_HZ: u32 = 768_000;

/// Accepts mono chunks at the native rate, keeps only the output at [`SAMPLE_RATE`].
pub struct StreamResampler {
    input_rate: u32,
    /// `None` when the input is already at [`SAMPLE_RATE`] (samples are copied through).
    resampler: Option<FftFixedIn<f32>>,
    /// Input not yet handed to the resampler (less than one chunk).
    pending: Vec<f32>,
    /// Resampler output so far, including its leading group delay.
    output: Vec<f32>,
    /// Scratch output buffer of one resampler call.
    chunk_out: Vec<Vec<f32>>,
    input_frames: u64,
}

impl StreamResampler {
    pub fn new(input_rate: u32) -> Result<Self, AudioError> {
        if !(MIN_INPUT_RATE_HZ..=MAX_INPUT_RATE_HZ).contains(&input_rate) {
            return Err(AudioError::Corrupt {
                detail: format!("sample rate {input_rate} Hz outside {MIN_INPUT_RATE_HZ}–{MAX_INPUT_RATE_HZ} Hz"),
            });
        }
        let resampler = if input_rate == SAMPLE_RATE {
            None
        } else {
            let resampler = FftFixedIn::<f32>::new(
                input_rate as usize,
                SAMPLE_RATE as usize,
                chunk_frames_with_even_fft(input_rate),
                1,
                1,
            )
            .map_err(|error| AudioError::Corrupt {
                detail: format!("cannot resample from {input_rate} Hz: {error}"),
            })?;
            Some(resampler)
        };
        let chunk_out = resampler.as_ref().map_or_else(Vec::new, |r| r.output_buffer_allocate(true));
        Ok(Self { input_rate, resampler, pending: Vec::new(), output: Vec::new(), chunk_out, input_frames: 0 })
    }

    /// Input frames pushed so far (native rate).
    pub fn input_frames(&self) -> u64 {
        self.input_frames
    }

    /// Appends mono samples at the native rate.
    pub fn push(&mut self, mono: &[f32]) -> Result<(), AudioError> {
        self.input_frames += mono.len() as u64;
        let Some(resampler) = self.resampler.as_mut() else {
            self.output.extend_from_slice(mono);
            return Ok(());
        };
        self.pending.extend_from_slice(mono);
        let mut consumed = 0;
        while self.pending.len() - consumed >= resampler.input_frames_next() {
            let needed = resampler.input_frames_next();
            let chunk = &self.pending[consumed..consumed + needed];
            let (used, written) =
                resampler.process_into_buffer(&[chunk], &mut self.chunk_out, None).map_err(resample_failed)?;
            consumed += used;
            self.output.extend_from_slice(&self.chunk_out[0][..written]);
        }
        self.pending.drain(..consumed);
        Ok(())
    }

    /// Flushes the resampler and returns exactly `round(n · SAMPLE_RATE / input_rate)` samples.
    pub fn finish(mut self) -> Result<Vec<f32>, AudioError> {
        let wanted = expected_output_len(self.input_frames, self.input_rate);
        let Some(mut resampler) = self.resampler.take() else {
            return Ok(self.output);
        };
        let delay = resampler.output_delay();
        let mut tail = std::mem::take(&mut self.pending);
        // Zero-pad until the delayed output covers every input sample.
        while self.output.len() < delay + wanted {
            let input = if tail.is_empty() { None } else { Some(&[tail.as_slice()][..]) };
            let (_, written) =
                resampler.process_partial_into_buffer(input, &mut self.chunk_out, None).map_err(resample_failed)?;
            tail.clear();
            self.output.extend_from_slice(&self.chunk_out[0][..written]);
        }
        self.output.drain(..delay);
        self.output.truncate(wanted);
        Ok(self.output)
    }
}

/// Input chunk for rubato's FFT resampler such that its FFT length (a multiple of
/// `input_rate / gcd(input_rate, SAMPLE_RATE)`) is even: with an odd length the filter's centre
/// sits half an input sample off the delay rubato reports (up to 0.7 output samples at 11,025 Hz).
fn chunk_frames_with_even_fft(input_rate: u32) -> usize {
    let gcd = greatest_common_divisor(input_rate as usize, SAMPLE_RATE as usize);
    let period = input_rate as usize / gcd;
    let periods = RESAMPLER_CHUNK_FRAMES.div_ceil(period).max(1);
    let even_periods = if period % 2 == 1 { periods + periods % 2 } else { periods };
    even_periods * period
}

fn greatest_common_divisor(mut a: usize, mut b: usize) -> usize {
    while b != 0 {
        (a, b) = (b, a % b);
    }
    a
}

/// Output length for `input_frames` at `input_rate`: the duration rounded to the nearest sample.
pub fn expected_output_len(input_frames: u64, input_rate: u32) -> usize {
    let numerator = input_frames as u128 * SAMPLE_RATE as u128;
    let rate = input_rate as u128;
    ((numerator + rate / 2) / rate) as usize
}

fn resample_failed(error: rubato::ResampleError) -> AudioError {
    AudioError::Corrupt { detail: format!("resampling failed: {error}") }
}

/// Resamples a whole mono signal (tests, synthetic input).
pub fn resample_to_feature_rate(mono: &[f32], input_rate: u32) -> Result<Vec<f32>, AudioError> {
    let mut resampler = StreamResampler::new(input_rate)?;
    resampler.push(mono)?;
    resampler.finish()
}

#[cfg(test)]
mod tests {
    use super::*;
    use duodance_error_code::ErrorCode;

    fn sine(rate: u32, freq: f32, seconds: f32) -> Vec<f32> {
        let n = (rate as f32 * seconds) as usize;
        (0..n).map(|i| (std::f32::consts::TAU * freq * i as f32 / rate as f32).sin()).collect()
    }

    #[test]
    fn output_length_is_the_rounded_duration_for_common_rates() {
        for rate in [8_000, 11_025, 15_360, 16_000, 22_050, 32_000, 44_100, 48_000, 96_000] {
            for n in [0usize, 1, 999, 44_100, 100_003] {
                let out = resample_to_feature_rate(&vec![0.1; n], rate).unwrap();
                assert_eq!(out.len(), expected_output_len(n as u64, rate), "rate {rate}, n {n}");
            }
        }
    }

    #[test]
    fn a_sine_keeps_its_timing_after_resampling() {
        // Delay compensation: the output is the same sine sampled at 15,360 Hz, shifted by less
        // than half an output sample (33 µs; rubato's delay is whole samples, the true one
        // fractional for some ratios), with filter error below 1%.
        let freq = 440.0f32;
        for rate in [8_000, 11_025, 22_050, 32_000, 44_100, 48_000, 96_000] {
            let out = resample_to_feature_rate(&sine(rate, freq, 1.0), rate).unwrap();
            let error_at_shift = |shift: f32| {
                (1_000..out.len() - 1_000)
                    .map(|i| {
                        let t = (i as f32 - shift) / SAMPLE_RATE as f32;
                        (out[i] - (std::f32::consts::TAU * freq * t).sin()).abs()
                    })
                    .fold(0.0f32, f32::max)
            };
            let (best_error, best_shift) = (-20..=20)
                .map(|tenths| (error_at_shift(tenths as f32 / 10.0), tenths as f32 / 10.0))
                .min_by(|a, b| a.0.total_cmp(&b.0))
                .unwrap();
            assert!(best_shift.abs() <= 0.5, "rate {rate}: shifted by {best_shift} samples");
            assert!(best_error < 0.01, "rate {rate}: max error {best_error}");
        }
    }

    #[test]
    fn pushing_in_odd_chunks_gives_the_same_result_as_one_push() {
        let input = sine(44_100, 1_000.0, 0.7);
        let whole = resample_to_feature_rate(&input, 44_100).unwrap();
        let mut streaming = StreamResampler::new(44_100).unwrap();
        for chunk in input.chunks(777) {
            streaming.push(chunk).unwrap();
        }
        assert_eq!(streaming.finish().unwrap(), whole);
    }

    #[test]
    fn absurd_rates_are_rejected_not_allocated() {
        for rate in [0, 999, 768_001, u32::MAX] {
            assert_eq!(StreamResampler::new(rate).err().map(|e| e.code()), Some(ErrorCode::Corrupt));
        }
    }
}
