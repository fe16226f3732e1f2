//! Beat sync: the generated duet's steps moved onto the music's dance beats by a gentle time warp,
//! after decoding and before the contact clean-up.
//!
//! The sampler hears the beat (the `rhythm` features) and steps close to it, but a generated step
//! often lands a fraction of a beat early or late, and the error wanders from window to window.
//! Real dancers land on the beat. So the duet is replayed along a smooth warp `s(t)` of its own
//! time that brings its landings onto the dance beats, never playing it slower than
//! [`SPEED_RANGE`]`.0` or faster than `.1` of its own speed:
//! 1. **Dance beats**: the music's beats under the music → dance tempo rule
//!    ([`dance_beats`]; docs/contracts.md §2b, owned by `model-export/.../pairing.py`: on the beat
//!    from 100 up to 200 BPM, double time below, half time from 200).
//! 2. **The duet's own beats**: the summed speed of both dancers' ankles and toes, its beat
//!    period near the dance period (a comb over its autocorrelation), and the landings tracked
//!    by dynamic programming on where the foot speed drops: the method the data pipeline uses
//!    to find the beats of a mocap take (`kinematic_beats.py`), which real salsa passes. For
//!    music whose tempo changes both are sought on a clock that ticks one median beat period per
//!    dance beat (`BeatClock`), where a duet following the music steps at one period.
//! 3. **Anchors**: each of the duet's beats goes to the nearest dance beat, kept when the warp
//!    from the previous anchor stays within [`SPEED_RANGE`]; the first frame (or the first frame
//!    after the frames to keep) and the last frame stay where they are.
//! 4. **Warp**: piecewise linear through the anchors, averaged over a triangle of half a beat
//!    each side, so the playback speed changes gradually and stays within the range; each frame
//!    is resampled at `s(t)`: root translations interpolated
//!    linearly, local rotations by normalised quaternion interpolation, positions by forward
//!    kinematics (so `DancerMotion`'s invariant holds), foot contacts those of the nearer frame.
//!
//! Both dancers share one warp, so their relation (holds, distance) is kept frame by frame.
//! Units: frames at the dance's fps (30), BPM, seconds in the report.

use serde::{Deserialize, Serialize};

use crate::dance::{Dance, DancerMotion};
use crate::kinematics::forward_kinematics;
use crate::rotation::{normalize_quat, quat_lerp_shortest, Mat3, Quat};
use crate::skeleton::CONTACT_JOINTS;

/// Dance tempi a couple steps at, BPM, a half-open range: music from the first up to the second
/// is stepped on the beat, slower music at double time, music from the second at half time
/// (docs/contracts.md §2b). Half open, a tempo and its octaves get one dance tempo.
pub const DANCE_TEMPO_BPM: (f64, f64) = (100.0, 200.0);
/// Beats on the 30-fps frame grid 18 or 9 frames apart sit on an end of [`DANCE_TEMPO_BPM`]; the
/// float error of their times would put them a hair either side. The ends are taken this much
/// lower, so such a tempo counts as the end it is.
pub const RANGE_END_TOLERANCE_BPM: f64 = 1e-6;
/// The music's tempo is read from spans of this many beat intervals: tracked beats are whole
/// frames apart, so single intervals put all music at 190–210 BPM at exactly 200 (9 frames) and
/// at 95–105 at exactly 100, an end of the range; 8 intervals are an eighth of a frame fine.
pub const TEMPO_SPAN_BEATS: usize = 8;
/// The slowest and the fastest the warp plays the generated duet, relative to its own speed:
/// ±25% of a beat is moved within a beat, and a step stays the step it was.
pub const SPEED_RANGE: (f64, f64) = (0.8, 1.25);
/// The duet's own beat period is sought between these tempi relative to the dance tempo: a
/// duet stepping further off the beat than this is left as it is (the warp could not reach it).
const TEMPO_SEARCH: (f64, f64) = (0.8, 1.25);
/// Period comb of the duet's beat period, in beats, and its weights (`kinematic_beats.py`: the
/// 4- and 8-beat terms carry salsa's half-basic and basic).
const COMB: [(f64, f64); 4] = [(1.0, 0.5), (2.0, 0.5), (4.0, 1.0), (8.0, 1.0)];
/// Spacing of the candidate periods, frames.
const PERIOD_STEP_FRAMES: f64 = 0.02;
/// Cost of a beat interval deviating from the period in the landing tracker (Ellis' α, as the
/// data pipeline's).
const TRACK_TIGHTNESS: f64 = 30.0;
/// Beat intervals whose mean is the music's local beat period, for telling steady music from
/// music whose tempo changes ([`BeatClock`]). Tracked beats are whole frames apart, so a steady
/// song's single intervals differ by a frame (11% at 190 BPM); their mean over 8 by an eighth of one.
const LOCAL_TEMPO_BEATS: usize = 8;
/// Music whose local beat periods stay within this ratio of each other is steady; a beat the
/// tracker missed in a steady song lengthens 8 intervals by 12.5%.
const STEADY_TEMPO_RATIO: f64 = 1.15;
/// Ticks per frame of a [`BeatClock`] before the song's first and after its last dance beat.
const END_SLOPE_RANGE: (f64, f64) = (0.25, 4.0);
/// Fewest dance beats a song needs before its steps are moved.
const MIN_DANCE_BEATS: usize = 8;
/// Gaussian smoothing of the foot speed, frames.
const SPEED_SMOOTHING_SIGMA: f64 = 1.0;

/// What beat sync did, as the dance documents record it (`generation.beat_sync`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BeatSync {
    /// The tempo the steps were moved onto: dance beats per minute.
    pub dance_bpm: f32,
    /// The generated duet's own beat tempo, BPM.
    pub steps_bpm: f32,
    /// Dance beats in the song.
    pub dance_beats: usize,
    /// Dance beats a generated step was moved onto.
    pub aligned_beats: usize,
    /// The slowest and the fastest local playback speed of the warp (1 = as generated).
    pub slowest: f32,
    pub fastest: f32,
    /// The largest time shift of any frame, seconds.
    pub largest_shift_s: f32,
}

/// The beats a couple steps on (seconds) for music beats `music_beats_s`: the music's beats, with
/// their midpoints added (music slower than [`DANCE_TEMPO_BPM`]) or every second one kept
/// (faster), by the tempo of the median span of [`TEMPO_SPAN_BEATS`] beat intervals (of all, for
/// fewer beats). `None` for fewer than two beats or music outside [50, 400) BPM. The arithmetic
/// is `pairing.py`'s step for step in f64, ends shifted by [`RANGE_END_TOLERANCE_BPM`] included,
/// so the two agree at the ends too (`tests/fixtures/contracts/dance-beats.json` pins it).
pub fn dance_beats(music_beats_s: &[f64]) -> Option<Vec<f64>> {
    if music_beats_s.len() < 2 {
        return None;
    }
    let beats = music_beats_s.to_vec();
    let span = TEMPO_SPAN_BEATS.min(beats.len() - 1);
    let spans: Vec<f64> = beats.iter().zip(&beats[span..]).map(|(first, last)| last - first).collect();
    let tempo = 60.0 * span as f64 / median(&spans);
    let (low, high) = DANCE_TEMPO_BPM;
    let tolerance = RANGE_END_TOLERANCE_BPM;
    let multiplier =
        [1.0, 2.0, 0.5].into_iter().find(|m| (low - tolerance..high - tolerance).contains(&(tempo * m)))?;
    Some(if multiplier == 1.0 {
        beats
    } else if multiplier == 2.0 {
        let mut both = Vec::with_capacity(2 * beats.len() - 1);
        for pair in beats.windows(2) {
            both.extend([pair[0], 0.5 * (pair[0] + pair[1])]);
        }
        both.push(beats[beats.len() - 1]);
        both
    } else {
        beats.iter().step_by(2).copied().collect()
    })
}

/// Moves the duet's steps onto the dance beats of the music whose beats are `music_beats_s`
/// (seconds, the beat tracker's, as `dance.music.beats_s` has them in f32; see the module docs)
/// and records it in `dance.generation.beat_sync`. The first `kept_frames` frames stay exactly
/// as they are (a continued dance's prefix). Nothing changes, and `None` is recorded, for music
/// without a dance tempo or with fewer than `MIN_DANCE_BEATS` beats, or a duet whose feet do
/// not move.
pub fn sync_to_beats(dance: &mut Dance, music_beats_s: &[f64], kept_frames: usize) -> Option<BeatSync> {
    let report = plan(dance, music_beats_s, kept_frames).map(|(warp, report)| {
        dance.lead = resample(&dance.lead, &warp, kept_frames);
        dance.follow = resample(&dance.follow, &warp, kept_frames);
        report
    });
    dance.generation.beat_sync = report;
    report
}

/// The warp `s(t)` (source frame of each output frame) and its report.
fn plan(dance: &Dance, music_beats_s: &[f64], kept_frames: usize) -> Option<(Vec<f64>, BeatSync)> {
    let frames = dance.frame_count();
    let fps = f64::from(dance.fps);
    if dance.follow.frame_count() != frames || frames < 2 || !fps.is_finite() || fps <= 0.0 {
        return None;
    }
    let beats: Vec<f64> = dance_beats(music_beats_s)?.into_iter().map(|b| b * fps).collect();
    if beats.len() < MIN_DANCE_BEATS {
        return None;
    }
    let dance_period = median(&beats.windows(2).map(|w| w[1] - w[0]).collect::<Vec<_>>());
    let clock = BeatClock::new(&beats, dance_period, frames);
    let speed = clock.resample(&foot_speed(dance, fps));
    let period = duet_period(&speed, dance_period)?;
    let steps: Vec<f64> = track_landings(&speed, period).into_iter().map(|tick| clock.frame(tick)).collect();

    let start = kept_frames.min(frames - 1) as f64;
    let end = (frames - 1) as f64;
    let within = |from: (f64, f64), to: (f64, f64)| {
        let slope = (to.1 - from.1) / (to.0 - from.0);
        to.0 > from.0 && (SPEED_RANGE.0..=SPEED_RANGE.1).contains(&slope)
    };
    let mut anchors = vec![(start, start)];
    for &step in steps.iter().filter(|&&s| s > start && s < end) {
        let nearest = beats[nearest_index(&beats, step)];
        let anchor = (nearest, step);
        if nearest > start && nearest < end && within(anchors[anchors.len() - 1], anchor) {
            anchors.push(anchor);
        }
    }
    while anchors.len() > 1 && !within(anchors[anchors.len() - 1], (end, end)) {
        anchors.pop();
    }
    anchors.push((end, end));
    let aligned_beats = anchors.len() - 2;

    let radius = (0.5 * dance_period).round() as usize;
    let warp: Vec<f64> = smooth_warp(&anchors, frames, radius).into_iter().map(|s| s.clamp(0.0, end)).collect();
    let speeds: Vec<f64> = warp.windows(2).map(|w| w[1] - w[0]).collect();
    let largest_shift = warp.iter().enumerate().map(|(t, &s)| (s - t as f64).abs()).fold(0.0, f64::max);
    let report = BeatSync {
        dance_bpm: (60.0 * fps / dance_period) as f32,
        steps_bpm: (60.0 * fps / period) as f32,
        dance_beats: beats.len(),
        aligned_beats,
        slowest: speeds.iter().copied().fold(f64::INFINITY, f64::min) as f32,
        fastest: speeds.iter().copied().fold(f64::NEG_INFINITY, f64::max) as f32,
        largest_shift_s: (largest_shift / fps) as f32,
    };
    Some((warp, report))
}

/// The clock the duet's beat period and landings are sought on, in ticks of a frame at the
/// median dance period. For steady music it is the dance's own frame clock. For music whose
/// tempo changes (the running mean of [`LOCAL_TEMPO_BEATS`] beat intervals spans more than
/// [`STEADY_TEMPO_RATIO`]) it runs piecewise linearly through the dance beats, one median period
/// per beat: on it a duet that follows the music's tempo steps at one period, which
/// [`duet_period`] and [`track_landings`] assume.
struct BeatClock {
    /// (frame, tick) knots, both increasing, from (0, 0) to the last frame; empty for the
    /// frame clock.
    knots: Vec<(f64, f64)>,
}

impl BeatClock {
    /// The clock of dance beats `beats` (frames, ascending, at least two) for a dance of
    /// `frames` frames.
    fn new(beats: &[f64], dance_period: f64, frames: usize) -> Self {
        let end = (frames - 1) as f64;
        let inside: Vec<f64> = beats.iter().copied().filter(|&b| b > 0.0 && b < end).collect();
        let intervals: Vec<f64> = inside.windows(2).map(|w| w[1] - w[0]).collect();
        if intervals.len() < LOCAL_TEMPO_BEATS {
            return Self { knots: Vec::new() };
        }
        let local: Vec<f64> = inside
            .windows(LOCAL_TEMPO_BEATS + 1)
            .map(|w| (w[LOCAL_TEMPO_BEATS] - w[0]) / LOCAL_TEMPO_BEATS as f64)
            .collect();
        let (shortest, longest) =
            local.iter().fold((f64::INFINITY, 0.0f64), |(low, high), &v| (low.min(v), high.max(v)));
        if longest <= STEADY_TEMPO_RATIO * shortest {
            return Self { knots: Vec::new() };
        }
        // Before the first and after the last beat the clock runs at the nearest 8 beats' mean
        // tempo, within END_SLOPE_RANGE of the frame clock: beats a hair apart at an end cannot
        // make it tick billions of times.
        let first_slope = (dance_period / local[0]).clamp(END_SLOPE_RANGE.0, END_SLOPE_RANGE.1);
        let last_slope = (dance_period / local[local.len() - 1]).clamp(END_SLOPE_RANGE.0, END_SLOPE_RANGE.1);
        let mut knots = vec![(0.0, 0.0), (inside[0], inside[0] * first_slope)];
        for (k, &beat) in inside.iter().enumerate().skip(1) {
            knots.push((beat, knots[1].1 + k as f64 * dance_period));
        }
        let (last_beat, last_tick) = knots[knots.len() - 1];
        knots.push((end, last_tick + (end - last_beat) * last_slope));
        Self { knots }
    }

    /// `signal` (one value per frame) read at every tick of the clock, linearly between frames.
    fn resample(&self, signal: &[f64]) -> Vec<f64> {
        let Some(&(_, last_tick)) = self.knots.last() else {
            return signal.to_vec();
        };
        let last = signal.len() - 1;
        (0..=last_tick.floor() as usize)
            .map(|tick| {
                let at = self.frame(tick as f64).clamp(0.0, last as f64);
                let low = (at.floor() as usize).min(last);
                let high = (low + 1).min(last);
                signal[low] + (signal[high] - signal[low]) * (at - low as f64)
            })
            .collect()
    }

    /// The frame at `tick`.
    fn frame(&self, tick: f64) -> f64 {
        if self.knots.is_empty() {
            return tick;
        }
        let after = self.knots.partition_point(|&(_, t)| t <= tick).clamp(1, self.knots.len() - 1);
        let ((f0, t0), (f1, t1)) = (self.knots[after - 1], self.knots[after]);
        f0 + (f1 - f0) * (tick - t0) / (t1 - t0)
    }
}

/// Summed 3-D speed of both dancers' ankles and toes, m/s per frame `[frames]`, lightly smoothed.
fn foot_speed(dance: &Dance, fps: f64) -> Vec<f64> {
    let frames = dance.frame_count();
    let mut speed = vec![0.0f64; frames];
    for (_, motion) in dance.dancers() {
        for f in 1..frames {
            let (now, before) = (motion.frame_positions(f), motion.frame_positions(f - 1));
            for &j in &CONTACT_JOINTS {
                let step: f64 = (0..3).map(|i| f64::from(now[j][i] - before[j][i]).powi(2)).sum();
                speed[f] += step.sqrt() * fps;
            }
        }
    }
    gaussian(&speed, SPEED_SMOOTHING_SIGMA)
}

/// The duet's beat period, frames, within [`TEMPO_SEARCH`] of the dance period: the period whose
/// comb of [`COMB`] lags over the speed's autocorrelation is highest. `None` for a still duet or
/// a song too short for two periods.
fn duet_period(speed: &[f64], dance_period: f64) -> Option<f64> {
    let shortest = dance_period / TEMPO_SEARCH.1;
    let longest = dance_period / TEMPO_SEARCH.0;
    if (speed.len() as f64) < 2.0 * longest {
        return None;
    }
    let correlation = autocorrelation(speed, (speed.len() - 1).min((8.0 * longest).ceil() as usize))?;
    let at = |lag: f64| {
        if lag > (correlation.len() - 1) as f64 {
            return 0.0;
        }
        let low = lag.floor() as usize;
        let w = lag - low as f64;
        correlation[low] * (1.0 - w) + correlation.get(low + 1).copied().unwrap_or(0.0) * w
    };
    let candidates = ((longest - shortest) / PERIOD_STEP_FRAMES) as usize;
    (0..=candidates)
        .map(|i| shortest + i as f64 * PERIOD_STEP_FRAMES)
        .map(|period| (period, COMB.iter().map(|&(beats, weight)| weight * at(beats * period)).sum::<f64>()))
        .fold(None, |best: Option<(f64, f64)>, candidate| match best {
            Some(b) if b.1 >= candidate.1 => Some(b),
            _ => Some(candidate),
        })
        .map(|(period, _)| period)
}

/// The mean-removed signal's autocorrelation up to `max_lag`, each lag averaged over its overlap
/// and scaled so lag 0 is 1; `None` for a constant signal.
fn autocorrelation(signal: &[f64], max_lag: usize) -> Option<Vec<f64>> {
    let n = signal.len();
    let mean = signal.iter().sum::<f64>() / n as f64;
    let x: Vec<f64> = signal.iter().map(|v| v - mean).collect();
    let mut correlation: Vec<f64> = (0..=max_lag.min(n - 1))
        .map(|lag| x[..n - lag].iter().zip(&x[lag..]).map(|(a, b)| a * b).sum::<f64>() / (n - lag) as f64)
        .collect();
    let zero = correlation[0];
    if zero.is_nan() || zero <= 1e-12 {
        return None;
    }
    correlation.iter_mut().for_each(|c| *c /= zero);
    Some(correlation)
}

/// The frames where steps land, by dynamic programming around `period` frames: each frame's
/// landing evidence is how much the foot speed dropped over the last third of a beat, less half
/// the speed itself (a still pause is not a landing; a step's end is), and a path of landings
/// pays [`TRACK_TIGHTNESS`] · ln(interval / period)² per interval.
fn track_landings(speed: &[f64], period: f64) -> Vec<f64> {
    let n = speed.len();
    let lag = ((period / 3.0).round() as usize).max(1);
    let std = {
        let mean = speed.iter().sum::<f64>() / n as f64;
        (speed.iter().map(|s| (s - mean).powi(2)).sum::<f64>() / n as f64).sqrt()
    };
    let evidence: Vec<f64> = (0..n)
        .map(|t| {
            let earlier = speed[t.saturating_sub(lag)];
            ((earlier - speed[t]).max(0.0) - 0.5 * speed[t]) / (std + 1e-9)
        })
        .collect();
    let (shortest, longest) = ((0.5 * period).floor() as usize, (1.6 * period).ceil() as usize);
    let mut score = evidence.clone();
    let mut previous = vec![usize::MAX; n];
    for t in shortest.max(1)..n {
        let mut best = (f64::NEG_INFINITY, usize::MAX);
        for candidate in t.saturating_sub(longest)..=t - shortest.max(1) {
            let penalty = TRACK_TIGHTNESS * (((t - candidate) as f64) / period).ln().powi(2);
            let total = score[candidate] - penalty;
            if total > best.0 {
                best = (total, candidate);
            }
        }
        score[t] = evidence[t] + best.0;
        previous[t] = best.1;
    }
    let tail = (period.ceil() as usize).min(n);
    let mut beat = (n - tail..n).fold(n - 1, |best, t| if score[t] > score[best] { t } else { best });
    let mut landings = vec![beat as f64];
    while previous[beat] != usize::MAX {
        beat = previous[beat];
        landings.push(beat as f64);
    }
    landings.reverse();
    landings
}

/// `signal` smoothed by a Gaussian of `sigma` frames (radius 4σ, the ends held).
fn gaussian(signal: &[f64], sigma: f64) -> Vec<f64> {
    let radius = (4.0 * sigma).ceil() as isize;
    let weights: Vec<f64> = (-radius..=radius).map(|i| (-0.5 * (i as f64 / sigma).powi(2)).exp()).collect();
    let total: f64 = weights.iter().sum();
    let last = signal.len() as isize - 1;
    (0..signal.len() as isize)
        .map(|t| {
            (-radius..=radius).zip(&weights).map(|(i, w)| w * signal[(t + i).clamp(0, last) as usize]).sum::<f64>()
                / total
        })
        .collect()
}

/// Index of the value in ascending `sorted` nearest to `x`.
fn nearest_index(sorted: &[f64], x: f64) -> usize {
    let after = sorted.partition_point(|&v| v < x);
    match after {
        0 => 0,
        i if i == sorted.len() => i - 1,
        i => {
            if x - sorted[i - 1] <= sorted[i] - x {
                i - 1
            } else {
                i
            }
        }
    }
}

/// The median (the mean of the two middle values for an even count, as numpy's); `values` is not
/// empty.
fn median(values: &[f64]) -> f64 {
    let mut sorted = values.to_vec();
    sorted.sort_by(f64::total_cmp);
    let n = sorted.len();
    if n % 2 == 1 {
        sorted[n / 2]
    } else {
        0.5 * (sorted[n / 2 - 1] + sorted[n / 2])
    }
}

/// The warp through `knots` (output frame, source frame; both increasing, the first at `start`,
/// the last at `frames` − 1) at every output frame: piecewise linear, then averaged over a
/// centred triangle of `radius` frames (narrowed near `start` and the end, which stay exact).
/// Each frame's speed is then a weighted mean of the linear pieces' speeds, so it never leaves
/// their range, and it changes gradually over about 2 × `radius` frames instead of at a knot.
/// Frames before `start` map to themselves.
fn smooth_warp(knots: &[(f64, f64)], frames: usize, radius: usize) -> Vec<f64> {
    let start = knots[0].0 as usize;
    let mut segment = 0;
    let linear: Vec<f64> = (0..frames)
        .map(|t| {
            let x = t as f64;
            if x <= knots[0].0 {
                return x;
            }
            while segment + 2 < knots.len() && x > knots[segment + 1].0 {
                segment += 1;
            }
            let ((x0, y0), (x1, y1)) = (knots[segment], knots[segment + 1]);
            y0 + (y1 - y0) * (x - x0) / (x1 - x0)
        })
        .collect();
    (0..frames)
        .map(|t| {
            if t <= start {
                return linear[t];
            }
            let radius = radius.min(t - start).min(frames - 1 - t);
            let (mut sum, mut weight) = (0.0, 0.0);
            for i in t - radius..=t + radius {
                let w = (radius + 1 - i.abs_diff(t)) as f64;
                sum += w * linear[i];
                weight += w;
            }
            sum / weight
        })
        .collect()
}

/// `motion` replayed at source frames `warp` (one per output frame); the first `kept_frames`
/// frames are copied as they are.
fn resample(motion: &DancerMotion, warp: &[f64], kept_frames: usize) -> DancerMotion {
    let joints = motion.skeleton.joint_count();
    let last = motion.frame_count() - 1;
    let mut out = DancerMotion {
        skeleton: motion.skeleton.clone(),
        positions: Vec::with_capacity(motion.positions.len()),
        local_rotations: Vec::with_capacity(motion.local_rotations.len()),
        root_translation: Vec::with_capacity(warp.len()),
        foot_contacts: Vec::with_capacity(warp.len()),
    };
    for (t, &s) in warp.iter().enumerate() {
        if t < kept_frames {
            out.positions.extend_from_slice(motion.frame_positions(t));
            out.local_rotations.extend_from_slice(motion.frame_rotations(t));
            out.root_translation.push(motion.root_translation[t]);
            out.foot_contacts.push(motion.foot_contacts[t]);
            continue;
        }
        let low = (s.floor() as usize).min(last);
        let high = (low + 1).min(last);
        let w = (s - low as f64) as f32;
        let (a, b) = (motion.root_translation[low], motion.root_translation[high]);
        let root = std::array::from_fn(|i| a[i] + (b[i] - a[i]) * w);
        let rotations: Vec<Quat> = motion
            .frame_rotations(low)
            .iter()
            .zip(motion.frame_rotations(high))
            .map(|(&qa, &qb)| if w <= 0.0 { qa } else { normalize_quat(quat_lerp_shortest(qa, qb, w)) })
            .collect();
        let local: Vec<Mat3> = rotations.iter().map(|&q| Mat3::from_quat(q)).collect();
        out.positions.extend(forward_kinematics(&motion.skeleton, root, &local).position);
        out.local_rotations.extend(rotations);
        out.root_translation.push(root);
        out.foot_contacts.push(motion.foot_contacts[if w < 0.5 { low } else { high }]);
    }
    debug_assert_eq!(out.positions.len(), warp.len() * joints);
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rotation::Mat3;
    use crate::test_dancers::{duet, posed_dancer, Pose};
    use crate::MusicInfo;

    /// A standing figure, legs straight down, feet forward.
    fn offsets() -> Vec<[f32; 3]> {
        let mut offsets = vec![[0.0, 0.1, 0.0]; 22];
        offsets[0] = [0.0, 0.95, 0.0];
        offsets[1] = [0.08, -0.05, 0.0];
        offsets[2] = [-0.08, -0.05, 0.0];
        for knee_or_ankle in [4, 5, 7, 8] {
            offsets[knee_or_ankle] = [0.0, -0.42, 0.0];
        }
        offsets[10] = [0.0, -0.05, 0.12];
        offsets[11] = [0.0, -0.05, 0.12];
        offsets
    }

    /// A duet that steps `step_m` forward per step, each step a raised-cosine glide of
    /// `period` × 0.6 frames ending on frame `first_landing + k · period`.
    fn stepping_duet(frames: usize, period: f64, first_landing: f64, music_beats_s: &[f64]) -> Dance {
        let first = first_landing - period * (first_landing / period).ceil();
        let landings: Vec<f64> =
            (0..).map(|k| first + k as f64 * period).take_while(|&l| l < (frames as f64) + period).collect();
        duet_landing_on(frames, landings, music_beats_s)
    }

    /// A duet that steps 0.2 m forward per step, each step a raised-cosine glide over the last
    /// 60% of the interval between `landings` (frames, ascending, the first at or before frame
    /// 0, the last after the last frame).
    fn duet_landing_on(frames: usize, landings: Vec<f64>, music_beats_s: &[f64]) -> Dance {
        let step_m = 0.2;
        let position = move |landings: &[f64], f: usize| {
            let t = f as f64;
            let completed = landings.partition_point(|&l| l <= t) - 1;
            let (from, to) = (landings[completed], landings[completed + 1]);
            let glide = 0.6 * (to - from);
            let progress = ((t - from - (to - from - glide)) / glide).clamp(0.0, 1.0);
            (step_m * (completed as f64 + 0.5 * (1.0 - (std::f64::consts::PI * progress).cos()))) as f32
        };
        let dancer = |side: f32| {
            let landings = landings.clone();
            posed_dancer(offsets(), frames, move |f| Pose {
                root: [side * 0.4, 0.95, position(&landings, f)],
                heading: 0.0,
                rotations: vec![(4, Mat3::rotation_y(0.0))],
                contacts: [false; 4],
            })
        };
        let music = MusicInfo {
            tempo_bpm: 0.0,
            beats_s: music_beats_s.iter().map(|&b| b as f32).collect(),
            duration_s: frames as f32 / 30.0,
        };
        duet(dancer(1.0), dancer(-1.0), music)
    }

    fn beats(period_frames: f64, frames: usize) -> Vec<f64> {
        (0..).map(|k| k as f64 * period_frames / 30.0).take_while(|&b| b * 30.0 < frames as f64).collect()
    }

    /// The root's forward position at frame `f`: whole steps where a step has landed.
    fn progress(dance: &Dance, f: usize) -> f32 {
        dance.lead.root_translation[f][2]
    }

    #[test]
    fn the_rule_is_the_data_pipelines() {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../../tests/fixtures/contracts/dance-beats.json");
        let golden: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
        let cases = golden["cases"].as_object().unwrap();
        assert!(cases.len() >= 8);
        for (name, case) in cases {
            let music: Vec<f64> = serde_json::from_value(case["music_beats_s"].clone()).unwrap();
            let want: Option<Vec<f64>> = serde_json::from_value(case["dance_beats_s"].clone()).unwrap();
            let got = dance_beats(&music);
            assert_eq!(got.as_ref().map(Vec::len), want.as_ref().map(Vec::len), "{name}");
            // serde_json's default float parsing may miss the written value by an ulp.
            for (got, want) in got.iter().flatten().zip(want.iter().flatten()) {
                assert!((got - want).abs() < 1e-12, "{name}: {got} against {want}");
            }
        }
    }

    #[test]
    fn steps_landing_late_are_moved_onto_the_beats() {
        // 112.5 bpm (16 frames a beat) for 20 s; every step lands 5 frames after its beat.
        let (frames, period) = (600, 16.0);
        let music = beats(period, frames);
        let mut dance = stepping_duet(frames, period, 5.0, &music);
        let before: Vec<f32> = (0..frames).map(|f| progress(&dance, f)).collect();
        let report = sync_to_beats(&mut dance, &music, 0).expect("synced");
        assert_eq!(dance.frame_count(), frames);
        assert_eq!(dance.generation.beat_sync, Some(report));
        assert!((report.dance_bpm - 112.5).abs() < 0.01 && (report.steps_bpm - 112.5).abs() < 2.0, "{report:?}");
        assert!(report.aligned_beats >= report.dance_beats * 3 / 4, "{report:?}");
        assert!(report.slowest >= 0.8 - 1e-3 && report.fastest <= 1.25 + 1e-3, "{report:?}");
        assert!(report.largest_shift_s < 0.5 * 16.0 / 30.0, "less than half a beat: {report:?}");
        // On a beat the couple is where a landing puts it (a whole number of steps), past the
        // first seconds; before the sync it was still gliding there.
        let off_landing = |f: usize, of: &dyn Fn(usize) -> f32| {
            let steps = of(f) / 0.2;
            (steps - steps.round()).abs()
        };
        let beat_frames: Vec<usize> = (8..35).map(|k| k * 16).collect();
        let after_error: f32 = beat_frames.iter().map(|&f| off_landing(f, &|g| progress(&dance, g))).sum();
        let before_error: f32 = beat_frames.iter().map(|&f| off_landing(f, &|g| before[g])).sum();
        assert!(after_error < 0.1 * before_error, "after {after_error}, before {before_error}");
        // The invariant: positions are forward kinematics of the rotations.
        let frame = 301;
        let local: Vec<Mat3> = dance.lead.frame_rotations(frame).iter().map(|&q| Mat3::from_quat(q)).collect();
        let fk = forward_kinematics(&dance.lead.skeleton, dance.lead.root_translation[frame], &local).position;
        for (a, b) in fk.iter().zip(dance.lead.frame_positions(frame)) {
            assert!((0..3).all(|i| (a[i] - b[i]).abs() < 1e-5));
        }
    }

    #[test]
    fn steps_on_music_that_speeds_up_are_moved_onto_its_beats() {
        // 100 → 190 bpm over 30 s; the duet follows the tempo, landing 4 frames late. On the
        // frame clock no one period fits the duet and a quarter of its steps stay off the beat.
        let frames = 900;
        let mut music_frames = vec![0.0f64];
        while *music_frames.last().unwrap() < frames as f64 + 20.0 {
            let at = *music_frames.last().unwrap();
            music_frames.push(at + 1800.0 / (100.0 + 90.0 * at / frames as f64));
        }
        let mut landings: Vec<f64> = music_frames.iter().map(|b| b + 4.0).collect();
        landings.insert(0, -10.0);
        let music: Vec<f64> = music_frames.iter().map(|b| b / 30.0).filter(|&b| b * 30.0 < frames as f64).collect();
        let mut dance = duet_landing_on(frames, landings, &music);
        let before: Vec<f32> = (0..frames).map(|f| progress(&dance, f)).collect();
        let report = sync_to_beats(&mut dance, &music, 0).expect("synced");
        assert!(report.aligned_beats >= report.dance_beats * 3 / 4, "{report:?}");
        let off_landing = |f: usize, of: &dyn Fn(usize) -> f32| {
            let steps = of(f) / 0.2;
            (steps - steps.round()).abs()
        };
        let beat_frames: Vec<usize> =
            music_frames[6..music_frames.len() - 6].iter().map(|&b| b.round() as usize).collect();
        let after_error: f32 = beat_frames.iter().map(|&f| off_landing(f, &|g| progress(&dance, g))).sum();
        let before_error: f32 = beat_frames.iter().map(|&f| off_landing(f, &|g| before[g])).sum();
        assert!(after_error < 0.1 * before_error, "after {after_error}, before {before_error}");
    }

    #[test]
    fn beats_a_hair_apart_at_the_start_do_not_stretch_the_clock() {
        // A ramp whose second beat follows its first by 1 µs, 10 s in: the clock's ticks before
        // the first beat are bounded by the frames there, not by that interval.
        let frames = 900;
        let mut music = vec![10.0, 10.000001];
        while *music.last().unwrap() < 29.5 {
            let at = *music.last().unwrap();
            music.push(at + 60.0 / (100.0 + 3.0 * (at - 10.0)));
        }
        let beats: Vec<f64> = music.iter().map(|b| b * 30.0).collect();
        let clock =
            BeatClock::new(&dance_beats(&music).unwrap().iter().map(|b| b * 30.0).collect::<Vec<_>>(), 18.0, frames);
        assert!(!clock.knots.is_empty(), "the ramp is not steady");
        assert!(clock.knots[1].1 <= END_SLOPE_RANGE.1 * beats[0], "{:?}", &clock.knots[..3]);
        let mut dance = stepping_duet(frames, 18.0, 3.0, &music);
        sync_to_beats(&mut dance, &music, 0);
        assert_eq!(dance.frame_count(), frames);
    }

    #[test]
    fn kept_frames_stay_exactly_and_the_warp_starts_after_them() {
        let (frames, period) = (450, 16.0);
        let music = beats(period, frames);
        let original = stepping_duet(frames, period, 5.0, &music);
        let mut dance = original.clone();
        sync_to_beats(&mut dance, &music, 40).expect("synced");
        assert_eq!(dance.lead.positions[..40 * 22], original.lead.positions[..40 * 22]);
        assert_eq!(dance.follow.local_rotations[..40 * 22], original.follow.local_rotations[..40 * 22]);
        assert_eq!(dance.lead.root_translation[frames - 1], original.lead.root_translation[frames - 1]);
    }

    #[test]
    fn music_without_a_dance_tempo_or_still_feet_change_nothing() {
        let (frames, period) = (450, 16.0);
        let slow = beats(60.0, frames); // 30 bpm: no dance tempo
        let original = stepping_duet(frames, period, 5.0, &slow);
        let mut dance = original.clone();
        assert_eq!(sync_to_beats(&mut dance, &slow, 0), None);
        assert_eq!(dance.lead, original.lead);
        let music = beats(period, frames);
        let still = stepping_duet(frames, 1e9, 0.0, &music);
        let mut dance = still.clone();
        assert_eq!(sync_to_beats(&mut dance, &music, 0), None);
        assert_eq!(dance.follow, still.follow);
        assert_eq!(dance.generation.beat_sync, None);
    }

    #[test]
    fn the_smoothed_warp_keeps_its_ends_and_the_speeds_of_its_pieces() {
        let knots = [(5.0, 5.0), (20.0, 23.0), (40.0, 42.0), (60.0, 66.0), (99.0, 99.0)];
        let warp = smooth_warp(&knots, 100, 6);
        assert_eq!(warp[..6], [0.0, 1.0, 2.0, 3.0, 4.0, 5.0]);
        assert_eq!(warp[99], 99.0);
        let pieces: Vec<f64> = knots.windows(2).map(|w| (w[1].1 - w[0].1) / (w[1].0 - w[0].0)).collect();
        let (slowest, fastest) = pieces.iter().fold((f64::MAX, f64::MIN), |(a, b), &p| (a.min(p), b.max(p)));
        for pair in warp[5..].windows(2) {
            let speed = pair[1] - pair[0];
            assert!(speed >= slowest - 1e-9 && speed <= fastest + 1e-9, "{speed}");
        }
        assert!((warp[40] - 42.0).abs() < 1.0, "near a knot between two pieces: {}", warp[40]);
    }
}
