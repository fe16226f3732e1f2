//! Tempo and beats: librosa 0.11's `beat.beat_track` (Ellis 2007 dynamic programming) on its
//! median-aggregated onset envelope, plus a tempo per 5-second window for drifting tracks.
//!
//! 1. Tempo: the autocorrelation tempogram (8 s Hann windows of the onset envelope, one per frame,
//!    each normalised to its lag-0 maximum) averaged over the song, weighted by a log-normal prior
//!    around 120 BPM. **Deliberate deviations from librosa**, which takes the single best whole
//!    lag `k` under a prior of σ = 1 octave and reports `1800 / k` BPM: a beat period `P` (a
//!    multiple of a quarter frame) is scored by the tempogram's weighted mean at `P/2`, `P`, `2P`
//!    and `4P` (eighth note at half weight, beat, half bar, bar; read between lags linearly,
//!    `metrical_strength`), under a prior of σ = 1.5 octaves. On latin and swing music
//!    librosa's choice reports 2/3 of the tempo (the tresillo's 1.5-beat lag), and its whole lags
//!    are 2–4% off at fast tempi (a 102-bpm song read as 100, 184 as 180). The DP below still
//!    uses the rounded period, as librosa does, so on songs that librosa tempos right the beats
//!    are its beats.
//! 2. Beat period along the song: one for a steady song, the global tempo's (rounded to whole
//!    frames, as librosa's). A song whose tempo drifts or ramps gets one per frame instead, from
//!    a tempo path through 1-second segments (`Tempogram::tempo_path`): a single period cannot
//!    follow a song from 90 to 160 BPM, and librosa's tracker then lands on a third of its beats
//!    off the beat.
//! 3. Beats: the envelope (scaled to unit standard deviation) is smoothed by a Gaussian of the beat
//!    period; a DP picks the beat sequence maximising smoothed onset minus
//!    `tightness · (log(interval / period))²` (librosa's time-varying form where the period
//!    varies); weak leading and trailing beats are trimmed.

use realfft::RealFftPlanner;

use crate::constants::{
    BEAT_LATENCY_FRAMES, BEAT_TIGHTNESS, FPS, HOP_LENGTH, MAX_TEMPO_BPM, SAMPLE_RATE, STEADY_TEMPO_RATIO,
    TEMPOGRAM_WINDOW_S, TEMPO_COMB, TEMPO_PATH_CHANGE_COST, TEMPO_PATH_MAX_CHANGE_OCTAVES, TEMPO_PATH_SEGMENT_S,
    TEMPO_PERIODS_PER_FRAME, TEMPO_PRIOR_BPM, TEMPO_PRIOR_STD_OCTAVES, TEMPO_WINDOW_S,
};
use crate::parallel::for_two_halves;
use crate::spectrum::periodic_hann;

/// The beat of a song.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct BeatInfo {
    /// Global tempo, BPM (the song's mean tempogram scored as the module doc says; 0 when the song
    /// has no onsets at all).
    pub tempo_bpm: f64,
    /// Beat positions, feature frames (30 fps), ascending: librosa's beat frames moved
    /// [`BEAT_LATENCY_FRAMES`] earlier, onto the attacks.
    pub beat_frames: Vec<usize>,
    /// Beat times, seconds (`frame / 30`).
    pub beats_s: Vec<f64>,
    /// Tempo of consecutive 5-second windows (the last one may be shorter).
    pub window_tempos: Vec<WindowTempo>,
}

/// Tempo estimated from one window of the song only.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct WindowTempo {
    pub start_s: f64,
    pub end_s: f64,
    pub tempo_bpm: f64,
}

/// Seconds of feature frame `frame`.
pub fn frame_to_seconds(frame: usize) -> f64 {
    (frame * HOP_LENGTH) as f64 / SAMPLE_RATE as f64
}

/// Tracks the beat given the (librosa-aligned) median-aggregated onset envelope (one value per feature frame).
pub fn track_beats_from_envelope(envelope: &[f32]) -> BeatInfo {
    let envelope: Vec<f64> = envelope.iter().map(|&v| v as f64).collect();
    if !envelope.iter().any(|&v| v != 0.0) {
        return BeatInfo { tempo_bpm: 0.0, beat_frames: Vec::new(), beats_s: Vec::new(), window_tempos: Vec::new() };
    }
    let tempogram = Tempogram::new(&envelope);
    let tempo_bpm = tempogram.tempo(0, envelope.len());
    let window_frames = (TEMPO_WINDOW_S * FPS as f64) as usize;
    let window_tempos = (0..envelope.len())
        .step_by(window_frames)
        .map(|start| {
            let end = (start + window_frames).min(envelope.len());
            WindowTempo {
                start_s: frame_to_seconds(start),
                end_s: frame_to_seconds(end),
                tempo_bpm: tempogram.tempo(start, end),
            }
        })
        .collect();
    let periods = beat_periods(&tempogram, tempo_bpm, envelope.len());
    let beat_frames: Vec<usize> =
        dp_beats(&envelope, &periods).into_iter().map(|frame| frame.saturating_sub(BEAT_LATENCY_FRAMES)).collect();
    BeatInfo {
        tempo_bpm,
        beats_s: beat_frames.iter().map(|&f| frame_to_seconds(f)).collect(),
        beat_frames,
        window_tempos,
    }
}

/// The beat period the tracker keeps at each of `frames` frames, whole frames (rounded as
/// librosa rounds its period). A steady song, whose [`Tempogram::tempo_path`] stays within
/// [`STEADY_TEMPO_RATIO`], keeps the global tempo's period throughout: its beats are librosa's.
/// A song whose tempo drifts or changes follows its path, moved by whole octaves to the global
/// tempo's metrical level (the path can pick another level than the whole song's score does),
/// and read between segment centres linearly.
fn beat_periods(tempogram: &Tempogram, tempo_bpm: f64, frames: usize) -> Vec<f64> {
    let steady = vec![round_half_even(period_of_bpm(tempo_bpm)); frames];
    let path = tempogram.tempo_path(frames);
    let (slowest, fastest) =
        path.iter().fold((f64::INFINITY, 0.0f64), |(low, high), &(_, bpm)| (low.min(bpm), high.max(bpm)));
    if path.len() < 2 || fastest <= STEADY_TEMPO_RATIO * slowest {
        return steady;
    }
    let mut tempi: Vec<f64> = path.iter().map(|&(_, bpm)| bpm).collect();
    tempi.sort_by(f64::total_cmp);
    let octaves = (tempo_bpm / tempi[tempi.len() / 2]).log2().round();
    let scale = 2f64.powf(octaves);
    (0..frames)
        .map(|frame| {
            let at = frame as f64;
            let after = path.partition_point(|&(centre, _)| centre <= at);
            let bpm = match after {
                0 => path[0].1,
                k if k == path.len() => path[k - 1].1,
                k => {
                    let ((c0, b0), (c1, b1)) = (path[k - 1], path[k]);
                    b0 + (b1 - b0) * (at - c0) / (c1 - c0)
                }
            };
            // Within the tempi the path chose from, whatever the octave move made of them.
            let bpm = (scale * bpm).clamp(bpm_of_period((tempogram.lags - 1) as f64), MAX_TEMPO_BPM);
            round_half_even(period_of_bpm(bpm))
        })
        .collect()
}

/// Autocorrelation tempogram `[frames, lags]` (librosa `feature.tempogram`, `win_length` = 8 s).
struct Tempogram {
    lags: usize,
    /// Row-major `[frames, lags]`, each row normalised to a maximum of 1.
    rows: Vec<f64>,
    /// The beat periods a tempo is chosen from, frames, ascending. The tempogram is read
    /// linearly between lags at the comb's multiples of the period, so the score is linear
    /// between periods that are multiples of a quarter frame (besides the slowly varying prior):
    /// the best period is one of those.
    periods: Vec<f64>,
    /// The log-normal tempo prior of each of `periods`.
    priors: Vec<f64>,
}

impl Tempogram {
    fn new(envelope: &[f64]) -> Self {
        let lags = (TEMPOGRAM_WINDOW_S * FPS as f64) as usize;
        let half = lags / 2;
        let n = envelope.len();
        // Linear ramps from 0 to the edge values (numpy `pad(mode="linear_ramp")`).
        let mut padded = Vec::with_capacity(n + 2 * half);
        padded.extend((0..half).map(|i| envelope[0] * i as f64 / half as f64));
        padded.extend_from_slice(envelope);
        padded.extend((0..half).map(|j| envelope[n - 1] * (half - 1 - j) as f64 / half as f64));
        let window = periodic_hann(lags);
        let fft_len = (2 * lags - 1).next_power_of_two();
        let mut planner = RealFftPlanner::<f64>::new();
        let forward = planner.plan_fft_forward(fft_len);
        let inverse = planner.plan_fft_inverse(fft_len);
        let mut rows = vec![0.0; n * lags];
        // Rows are independent: two threads, each with its own buffers.
        for_two_halves(&mut rows, lags, |first_frame, rows| {
            let mut buffer = forward.make_input_vec();
            let mut spectrum = forward.make_output_vec();
            for (row, t) in rows.chunks_exact_mut(lags).zip(first_frame..) {
                buffer.fill(0.0);
                for (k, slot) in buffer[..lags].iter_mut().enumerate() {
                    *slot = padded[t + k] * window[k] as f64;
                }
                forward.process(&mut buffer, &mut spectrum).expect("buffers come from the same plan");
                for bin in spectrum.iter_mut() {
                    *bin = bin.norm_sqr().into();
                }
                inverse.process(&mut spectrum, &mut buffer).expect("buffers come from the same plan");
                let max = buffer[..lags].iter().fold(0.0f64, |m, v| m.max(v.abs()));
                let scale = if max > f64::from(f32::MIN_POSITIVE) { max } else { fft_len as f64 };
                for (out, value) in row.iter_mut().zip(&buffer[..lags]) {
                    *out = value / scale;
                }
            }
        });
        let fastest_period = period_of_bpm(MAX_TEMPO_BPM);
        let periods: Vec<f64> = (1..(lags - 1) * TEMPO_PERIODS_PER_FRAME)
            .map(|steps| steps as f64 / TEMPO_PERIODS_PER_FRAME as f64)
            .filter(|&period| period > fastest_period)
            .collect();
        let priors = periods
            .iter()
            .map(|&period| {
                -0.5 * ((bpm_of_period(period).log2() - TEMPO_PRIOR_BPM.log2()) / TEMPO_PRIOR_STD_OCTAVES).powi(2)
            })
            .collect();
        Self { lags, rows, periods, priors }
    }

    /// Tempo (BPM) of the mean tempogram over frames `start..end` (librosa `feature.tempo`).
    fn tempo(&self, start: usize, end: usize) -> f64 {
        let scores = self.period_scores(start, end);
        let mut best = (f64::NEG_INFINITY, 0.0);
        for (&period, &score) in self.periods.iter().zip(&scores) {
            if score > best.0 {
                best = (score, bpm_of_period(period));
            }
        }
        best.1
    }

    /// The score of each of [`Self::periods`] for the mean tempogram over frames `start..end`:
    /// the logarithm of its [`metrical_strength`] plus its prior.
    fn period_scores(&self, start: usize, end: usize) -> Vec<f64> {
        let count = (end - start) as f64;
        let mut mean = vec![0.0; self.lags];
        for row in self.rows[start * self.lags..end * self.lags].chunks_exact(self.lags) {
            for (m, v) in mean.iter_mut().zip(row) {
                *m += v / count;
            }
        }
        self.periods
            .iter()
            .zip(&self.priors)
            .map(|(&period, &prior)| (1e6 * metrical_strength(&mean, period)).ln_1p() + prior)
            .collect()
    }

    /// The tempo along the song, BPM at the centre of each [`TEMPO_PATH_SEGMENT_S`] segment of
    /// frames `0..frames`: the Viterbi path through every segment's [`Self::period_scores`] that
    /// pays [`TEMPO_PATH_CHANGE_COST`] per squared octave of change between neighbouring
    /// segments and changes by at most [`TEMPO_PATH_MAX_CHANGE_OCTAVES`]. The cap keeps the
    /// path on one metrical level (it cannot jump an octave), so a song that speeds up is
    /// followed through its beats rather than switching from beats to half bars.
    fn tempo_path(&self, frames: usize) -> Vec<(f64, f64)> {
        let segment = ((TEMPO_PATH_SEGMENT_S * FPS as f64) as usize).max(1);
        let periods = &self.periods;
        let log_periods: Vec<f64> = periods.iter().map(|p| p.log2()).collect();
        // For each period, the contiguous range of periods it may come from.
        let reach: Vec<(usize, usize)> = log_periods
            .iter()
            .map(|&l| {
                let low = log_periods.partition_point(|&o| o < l - TEMPO_PATH_MAX_CHANGE_OCTAVES);
                let high = log_periods.partition_point(|&o| o <= l + TEMPO_PATH_MAX_CHANGE_OCTAVES);
                (low, high)
            })
            .collect();
        let starts: Vec<usize> = (0..frames).step_by(segment).collect();
        let mut total = self.period_scores(0, segment.min(frames));
        let mut came_from: Vec<Vec<usize>> = Vec::with_capacity(starts.len());
        came_from.push((0..periods.len()).collect());
        for &start in &starts[1..] {
            let scores = self.period_scores(start, (start + segment).min(frames));
            let mut next = vec![f64::NEG_INFINITY; periods.len()];
            let mut from = vec![0; periods.len()];
            for (i, &(low, high)) in reach.iter().enumerate() {
                for j in low..high {
                    let step = log_periods[i] - log_periods[j];
                    let value = total[j] - TEMPO_PATH_CHANGE_COST * step * step;
                    if value > next[i] {
                        next[i] = value;
                        from[i] = j;
                    }
                }
                next[i] += scores[i];
            }
            total = next;
            came_from.push(from);
        }
        let mut state = (0..periods.len()).fold(0, |best, i| if total[i] > total[best] { i } else { best });
        let mut path = vec![0.0; starts.len()];
        for k in (0..starts.len()).rev() {
            path[k] = periods[state];
            state = came_from[k][state];
        }
        starts
            .iter()
            .zip(path)
            .map(|(&start, period)| (0.5 * (start + (start + segment).min(frames)) as f64, bpm_of_period(period)))
            .collect()
    }
}

/// Tempo, BPM, of a beat period of `period` frames.
fn bpm_of_period(period: f64) -> f64 {
    60.0 * FPS as f64 / period
}

/// Beat period, frames, of a tempo of `bpm`.
fn period_of_bpm(bpm: f64) -> f64 {
    60.0 * FPS as f64 / bpm
}

/// How strongly the mean tempogram `mean[lag]` supports a beat period of `period` frames
/// (fractional: read between lags linearly): its weighted mean at 1/2, 1, 2 and 4 periods
/// ([`TEMPO_COMB`], those inside the window). A beat is also the half bar and the bar of 4/4
/// music and is divided into eighth notes, so a true period finds support at every lag. Latin
/// and swing music has a strong three-eighth-note grouping (tresillo, 3-3-2) whose lag of 1.5
/// beats alone can outweigh the beat's, and a single-lag choice (librosa's) then reports 2/3 of
/// the tempo (a 160-bpm song as 107); that lag finds little at 3 and 6 beats, and its half, 3/4
/// of a beat, falls between the eighth notes. Fractional periods because at fast tempi the
/// nearest whole lag misses the narrow autocorrelation peaks, more so at 2 and 4 periods.
fn metrical_strength(mean: &[f64], period: f64) -> f64 {
    let at = |lag: f64| {
        let low = lag.floor() as usize;
        let w = lag - low as f64;
        mean[low] * (1.0 - w) + mean.get(low + 1).copied().unwrap_or(0.0) * w
    };
    let (sum, weights) = TEMPO_COMB
        .iter()
        .map(|&(periods, weight)| (periods * period, weight))
        .filter(|&(lag, _)| lag <= (mean.len() - 1) as f64)
        .fold((0.0, 0.0), |(sum, weights), (lag, weight)| (sum + weight * at(lag), weights + weight));
    sum / weights
}

/// Round half to even (numpy `round`), for the beat-period arithmetic librosa does in floats.
fn round_half_even(x: f64) -> f64 {
    let rounded = x.round();
    if (x - x.trunc()).abs() == 0.5 && rounded % 2.0 != 0.0 {
        rounded - x.signum()
    } else {
        rounded
    }
}

/// librosa's `__beat_tracker` (with a time-varying tempo, as `beat_track` takes one): beat
/// frames, ascending. `periods[i]` is the beat period at frame `i`, whole frames.
fn dp_beats(envelope: &[f64], periods: &[f64]) -> Vec<usize> {
    let n = envelope.len();
    let local = local_score(envelope, periods);

    // Forward pass: best predecessor in [i − 2·period, i − period/2].
    let score_threshold = 0.01 * local.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let mut backlink = vec![-1i64; n];
    let mut cumulative = vec![0.0f64; n];
    let mut first_beat = true;
    for i in 0..n {
        let period = periods[i];
        let nearest = round_half_even(period / 2.0) as i64;
        let farthest = 2 * period as i64;
        let mut best = (f64::NEG_INFINITY, -1i64);
        let mut loc = i as i64 - nearest;
        while loc >= i as i64 - farthest && loc >= 0 {
            let interval = (i as i64 - loc) as f64;
            let score = cumulative[loc as usize] - BEAT_TIGHTNESS * (interval.ln() - period.ln()).powi(2);
            if score > best.0 {
                best = (score, loc);
            }
            loc -= 1;
        }
        cumulative[i] = if best.1 >= 0 { local[i] + best.0 } else { local[i] };
        if first_beat && local[i] < score_threshold {
            backlink[i] = -1;
        } else {
            backlink[i] = best.1;
            first_beat = false;
        }
    }

    // The last beat: the last local maximum of the cumulative score above half their median.
    let is_local_max = |i: usize| {
        let before = if i == 0 { cumulative[0] } else { cumulative[i - 1] };
        let after = if i + 1 == n { cumulative[n - 1] } else { cumulative[i + 1] };
        cumulative[i] > before && cumulative[i] >= after
    };
    let mut maxima: Vec<f64> = (0..n).filter(|&i| is_local_max(i)).map(|i| cumulative[i]).collect();
    maxima.sort_by(f64::total_cmp);
    let median = match maxima.len() {
        0 => f64::NAN,
        m if m % 2 == 1 => maxima[m / 2],
        m => 0.5 * (maxima[m / 2 - 1] + maxima[m / 2]),
    };
    let tail = (0..n).rev().find(|&i| is_local_max(i) && cumulative[i] >= 0.5 * median).unwrap_or(n - 1);
    let mut is_beat = vec![false; n];
    let mut at = tail as i64;
    while at >= 0 {
        is_beat[at as usize] = true;
        at = backlink[at as usize];
    }
    trim_weak_edges(&local, &mut is_beat);
    (0..n).filter(|&i| is_beat[i]).collect()
}

/// The onset envelope scaled to unit standard deviation (ddof 1), then smoothed at each frame
/// `i` by a Gaussian spanning ±1 beat period (`periods[i]` frames, σ = period / 32), as
/// librosa's same-mode convolution (which never reads the envelope's first frame).
fn local_score(envelope: &[f64], periods: &[f64]) -> Vec<f64> {
    let n = envelope.len();
    let mean = envelope.iter().sum::<f64>() / n as f64;
    let variance = envelope.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n as f64 - 1.0).max(1.0);
    let scale = variance.sqrt() + f64::from(f32::MIN_POSITIVE);
    let normalized: Vec<f64> = envelope.iter().map(|v| v / scale).collect();
    let window_of = |period: f64| -> Vec<f64> {
        let half = period as i64;
        (-half..=half).map(|j| (-0.5 * (j as f64 * 32.0 / period).powi(2)).exp()).collect()
    };
    let mut window = (f64::NAN, Vec::new());
    (0..n as i64)
        .map(|i| {
            let period = periods[i as usize];
            if period != window.0 {
                window = (period, window_of(period));
            }
            let window = &window.1;
            let centre = window.len() as i64 / 2;
            let first = (i + centre - n as i64 + 1).max(0);
            let last = (i + centre).min(window.len() as i64);
            (first..last).map(|k| window[k as usize] * normalized[(i + centre - k) as usize]).sum()
        })
        .collect()
}

/// Removes beats before the first and after the last frame whose smoothed onset exceeds half the
/// RMS of the (Hann-smoothed) onset strength at the beats (librosa `__trim_beats`, `trim=True`).
fn trim_weak_edges(local: &[f64], is_beat: &mut [bool]) {
    let at_beats: Vec<f64> = (0..local.len()).filter(|&i| is_beat[i]).map(|i| local[i]).collect();
    if at_beats.is_empty() {
        return;
    }
    // np.convolve(at_beats, hanning(5)) with its first two values dropped (len + 2 values).
    let hann5 = [0.0, 0.5, 1.0, 0.5, 0.0];
    let full_len = at_beats.len() + hann5.len() - 1;
    let smoothed: Vec<f64> = (2..full_len)
        .map(|m| {
            (0..hann5.len()).filter(|&j| m >= j && m - j < at_beats.len()).map(|j| hann5[j] * at_beats[m - j]).sum()
        })
        .collect();
    let threshold = 0.5 * (smoothed.iter().map(|v| v * v).sum::<f64>() / smoothed.len() as f64).sqrt();
    for i in 0..local.len() {
        if local[i] > threshold {
            break;
        }
        is_beat[i] = false;
    }
    for i in (0..local.len()).rev() {
        if local[i] > threshold {
            break;
        }
        is_beat[i] = false;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An onset envelope with a pulse every `period` frames starting at `phase`.
    fn pulses(frames: usize, period: usize, phase: usize) -> Vec<f32> {
        (0..frames).map(|i| if i >= phase && (i - phase).is_multiple_of(period) { 1.0 } else { 0.05 }).collect()
    }

    #[test]
    fn a_regular_pulse_train_gives_its_tempo_and_its_beats() {
        // 15 frames per beat at 30 fps = 120 BPM.
        let info = track_beats_from_envelope(&pulses(900, 15, 7));
        assert!((info.tempo_bpm - 120.0).abs() < 1e-9, "tempo {}", info.tempo_bpm);
        assert!(info.beat_frames.len() >= 55, "{} beats", info.beat_frames.len());
        // Pulses at 7 + 15k; librosa's tracker lands on them, reported one latency frame earlier.
        let on_pulse = |f: usize| f + BEAT_LATENCY_FRAMES >= 7 && (f + BEAT_LATENCY_FRAMES - 7).is_multiple_of(15);
        assert!(info.beat_frames.iter().all(|&f| on_pulse(f)), "{:?}", info.beat_frames);
        assert!(info.window_tempos.iter().all(|w| (w.tempo_bpm - 120.0).abs() < 1e-9));
        assert_eq!(info.window_tempos.len(), 6);
    }

    #[test]
    fn window_tempos_follow_a_tempo_change() {
        let mut envelope = pulses(600, 15, 0); // 120 BPM for 20 s
        envelope.extend(pulses(600, 20, 0)); // then 90 BPM
        let info = track_beats_from_envelope(&envelope);
        let first = &info.window_tempos[0];
        let last = info.window_tempos.last().unwrap();
        assert!((first.tempo_bpm - 120.0).abs() < 1e-9, "{first:?}");
        assert!((last.tempo_bpm - 90.0).abs() < 1e-9, "{last:?}");
    }

    /// Beat frames of a pulse train whose tempo ramps linearly from `from_bpm` to `to_bpm` over
    /// `seconds`, and its envelope.
    fn ramp(from_bpm: f64, to_bpm: f64, seconds: f64) -> (Vec<usize>, Vec<f32>) {
        let frames = (seconds * FPS as f64) as usize;
        let mut beats = Vec::new();
        let mut at = 3.0f64;
        while (at.round() as usize) < frames {
            beats.push(at.round() as usize);
            let bpm = from_bpm + (to_bpm - from_bpm) * at / frames as f64;
            at += period_of_bpm(bpm);
        }
        let mut envelope = vec![0.05f32; frames];
        beats.iter().for_each(|&b| envelope[b] = 1.0);
        (beats, envelope)
    }

    #[test]
    fn the_beats_of_a_song_that_speeds_up_follow_it() {
        // 90 → 160 BPM over 40 s: one period (librosa's) fits neither end.
        let (pulses, envelope) = ramp(90.0, 160.0, 40.0);
        let info = track_beats_from_envelope(&envelope);
        let on_a_pulse = info
            .beat_frames
            .iter()
            .filter(|&&f| pulses.iter().any(|&p| (p as i64 - (f + BEAT_LATENCY_FRAMES) as i64).abs() <= 1))
            .count();
        assert!(on_a_pulse as f64 >= 0.95 * pulses.len() as f64, "{on_a_pulse} of {} pulses", pulses.len());
        assert!(info.beat_frames.len() <= pulses.len() + 2, "{} beats", info.beat_frames.len());
    }

    #[test]
    fn a_steady_song_keeps_one_period() {
        let envelope: Vec<f32> = pulses(900, 15, 7);
        let tempogram = Tempogram::new(&envelope.iter().map(|&v| v as f64).collect::<Vec<_>>());
        let periods = beat_periods(&tempogram, 120.0, envelope.len());
        assert!(periods.iter().all(|&p| p == 15.0));
        let (_, ramping) = ramp(90.0, 160.0, 40.0);
        let tempogram = Tempogram::new(&ramping.iter().map(|&v| v as f64).collect::<Vec<_>>());
        let periods = beat_periods(&tempogram, track_beats_from_envelope(&ramping).tempo_bpm, ramping.len());
        assert!(
            periods[0] >= 18.0 && periods[periods.len() - 1] <= 12.0,
            "{} → {}",
            periods[0],
            periods[periods.len() - 1]
        );
    }

    #[test]
    fn a_tresillo_rhythm_is_heard_at_its_beat_not_at_two_thirds_of_it() {
        // 160 BPM (11.25 frames a beat), eighth notes 5.625 frames apart: soft on every beat,
        // strong on eighths 0, 3 and 6 of each 8-eighth bar (3-3-2). The 1.5-beat lag between
        // the accents is the envelope's strongest single lag, at 107 BPM.
        let eighth = 60.0 * FPS as f64 / 160.0 / 2.0;
        let mut envelope = vec![0.02f32; 1200];
        for k in 0..(1200.0 / eighth) as usize {
            let frame = (k as f64 * eighth).round() as usize;
            if frame < envelope.len() {
                envelope[frame] = match k % 8 {
                    0 | 3 | 6 => 1.0,
                    2 | 4 => 0.35,
                    _ => 0.02,
                };
            }
        }
        let tempo = track_beats_from_envelope(&envelope).tempo_bpm;
        assert!((tempo / 160.0 - 1.0).abs() < 0.02, "tempo {tempo}");
    }

    #[test]
    fn a_fast_tresillo_with_its_eighth_notes_is_heard_at_its_beat() {
        // 180 BPM (10 frames a beat): accents on eighths 0, 3 and 6 of each bar as above, the
        // other beats at half of them and the off-beat eighths at a fifth. Against the 1.5-beat
        // lag (120 BPM) the beat needs the eighth-note lag and the wider prior to win.
        let eighth = 60.0 * FPS as f64 / 180.0 / 2.0;
        let mut envelope = vec![0.02f32; 1200];
        for k in 0..(1200.0 / eighth) as usize {
            envelope[(k as f64 * eighth).round() as usize] = match k % 8 {
                0 | 3 | 6 => 1.0,
                2 | 4 => 0.5,
                _ => 0.2,
            };
        }
        let tempo = track_beats_from_envelope(&envelope).tempo_bpm;
        assert!((tempo / 180.0 - 1.0).abs() < 0.02, "tempo {tempo}");
    }

    #[test]
    fn no_onsets_means_no_beats() {
        let info = track_beats_from_envelope(&[0.0; 100]);
        assert_eq!(info.tempo_bpm, 0.0);
        assert!(info.beat_frames.is_empty());
    }

    #[test]
    fn rounding_matches_numpy() {
        assert_eq!(round_half_even(7.5), 8.0);
        assert_eq!(round_half_even(6.5), 6.0);
        assert_eq!(round_half_even(7.4), 7.0);
    }
}
