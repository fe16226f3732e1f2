//! The `rhythm` feature set (8 dims, docs/contracts.md §1): where each frame sits in the beat, in a
//! 4-count and in an 8-count, how fast the beat is there, and how strong the onsets are.
//!
//! | dims | value |
//! |---|---|
//! | 0, 1 | `sin, cos(2π · beat phase)`; the phase is 0 on a tracked beat and rises linearly to 1 at the next |
//! | 2, 3 | `sin, cos(2π · ((beat index mod 4) + phase) / 4)` |
//! | 4, 5 | `sin, cos(2π · ((beat index mod 8) + phase) / 8)` |
//! | 6 | local tempo / 120 BPM, from the period of the beat interval the frame is in |
//! | 7 | onset envelope / its 95th percentile over the song |
//!
//! Beat index 0 is the first tracked beat: the counts are relative to it, not to a detected
//! downbeat (no downbeat or meter detection is attempted: with the beat tracker alone it would not
//! be reliable, see the crate README). Before the first and after the last beat the grid is
//! extrapolated with the edge interval; with a single beat (or none) the global tempo (or 120 BPM)
//! gives the period, anchored at that beat (or frame 0).
//!
//! Onset normalisation: the 95th percentile is a robust per-song scale (a few loud hits do not
//! squash the rest); a window's values depend on the rest of the song only through that number.

use std::f32::consts::TAU;

use crate::beats::BeatInfo;
use crate::constants::{FPS, RHYTHM_COUNTS, RHYTHM_DIMS, RHYTHM_TEMPO_REFERENCE_BPM};
use crate::features::Features;

/// Percentile of the onset envelope that dimension 7 divides by.
pub const ONSET_SCALE_PERCENTILE: f64 = 95.0;

/// Where a frame sits in the beat grid.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BeatPosition {
    /// Beats since the first tracked beat (negative before it).
    pub index: i64,
    /// 0 at the beat, → 1 just before the next, in `[0, 1)`.
    pub phase: f64,
    /// Length of the beat interval containing the frame, frames.
    pub period_frames: f64,
}

/// The beat position of every frame `0..frames`.
pub fn beat_positions(beats: &BeatInfo, frames: usize) -> Vec<BeatPosition> {
    let grid = &beats.beat_frames;
    let fallback_period = if beats.tempo_bpm > 0.0 {
        60.0 * FPS as f64 / beats.tempo_bpm
    } else {
        60.0 * FPS as f64 / RHYTHM_TEMPO_REFERENCE_BPM as f64
    };
    let on_regular_grid = |anchor: f64, anchor_index: i64, period: f64, frame: f64| {
        let beats_since = (frame - anchor) / period;
        let whole = beats_since.floor();
        BeatPosition { index: anchor_index + whole as i64, phase: beats_since - whole, period_frames: period }
    };
    let mut interval = 0; // grid[interval] <= frame < grid[interval + 1]
    (0..frames)
        .map(|frame| {
            let f = frame as f64;
            match grid.len() {
                0 => on_regular_grid(0.0, 0, fallback_period, f),
                1 => on_regular_grid(grid[0] as f64, 0, fallback_period, f),
                _ if frame < grid[0] => on_regular_grid(grid[0] as f64, 0, (grid[1] - grid[0]) as f64, f),
                m if frame >= grid[m - 1] => {
                    on_regular_grid(grid[m - 1] as f64, m as i64 - 1, (grid[m - 1] - grid[m - 2]) as f64, f)
                }
                _ => {
                    while grid[interval + 1] <= frame {
                        interval += 1;
                    }
                    let period = (grid[interval + 1] - grid[interval]) as f64;
                    BeatPosition {
                        index: interval as i64,
                        phase: (f - grid[interval] as f64) / period,
                        period_frames: period,
                    }
                }
            }
        })
        .collect()
}

/// The 8-dim `rhythm` features `[frames, 8]` from the beat grid and the (mean) onset envelope.
pub fn rhythm_features(beats: &BeatInfo, onset_envelope: &[f32]) -> Features {
    let frames = onset_envelope.len();
    let onset_scale = percentile(onset_envelope, ONSET_SCALE_PERCENTILE);
    let mut out = Features::zeros(frames, RHYTHM_DIMS);
    for (frame, position) in beat_positions(beats, frames).into_iter().enumerate() {
        let phase = position.phase as f32;
        let mut angles = vec![phase];
        for count in RHYTHM_COUNTS {
            angles.push((position.index.rem_euclid(count as i64) as f32 + phase) / count as f32);
        }
        let row = out.frame_mut(frame);
        for (pair, angle) in row.chunks_exact_mut(2).zip(&angles) {
            pair[0] = (TAU * angle).sin();
            pair[1] = (TAU * angle).cos();
        }
        let bpm = 60.0 * FPS as f64 / position.period_frames;
        row[6] = bpm as f32 / RHYTHM_TEMPO_REFERENCE_BPM;
        row[7] = if onset_scale > f32::MIN_POSITIVE { onset_envelope[frame] / onset_scale } else { 0.0 };
    }
    out
}

/// Linear-interpolation percentile (numpy's default), 0 for an empty slice.
fn percentile(values: &[f32], percent: f64) -> f32 {
    if values.is_empty() {
        return 0.0;
    }
    let mut sorted = values.to_vec();
    sorted.sort_by(f32::total_cmp);
    let position = percent / 100.0 * (sorted.len() - 1) as f64;
    let (low, high) = (position.floor() as usize, position.ceil() as usize);
    let weight = (position - low as f64) as f32;
    sorted[low] + (sorted[high] - sorted[low]) * weight
}

#[cfg(test)]
mod tests {
    use super::*;

    fn beats(frames: Vec<usize>, tempo_bpm: f64) -> BeatInfo {
        BeatInfo {
            tempo_bpm,
            beats_s: frames.iter().map(|&f| f as f64 / 30.0).collect(),
            beat_frames: frames,
            window_tempos: Vec::new(),
        }
    }

    #[test]
    fn phase_is_zero_on_beats_and_rises_linearly_between_them() {
        let info = beats(vec![10, 20, 40], 120.0);
        let positions = beat_positions(&info, 60);
        assert_eq!(positions[10].phase, 0.0);
        assert_eq!(positions[15].phase, 0.5);
        assert_eq!(positions[30].phase, 0.5); // halfway through the 20-frame interval
        assert_eq!(positions[30].index, 1);
        // Extrapolation with the edge intervals: 10 frames before, 20 frames after.
        assert_eq!(positions[5].phase, 0.5);
        assert_eq!(positions[5].index, -1);
        assert_eq!(positions[50].phase, 0.5);
        assert_eq!(positions[50].index, 2);
        assert_eq!(positions[0].period_frames, 10.0);
        assert_eq!(positions[59].period_frames, 20.0);
    }

    #[test]
    fn counts_wrap_every_four_and_eight_beats() {
        let info = beats((0..20).map(|k| 15 * k).collect(), 120.0);
        let features = rhythm_features(&info, &vec![1.0; 300]);
        // Beat 4 is count "1" again: the 4-count angle returns to 0 (sin 0, cos 1), the 8-count is at ½.
        let on_beat_4 = features.frame(60);
        assert!(on_beat_4[2].abs() < 1e-6 && (on_beat_4[3] - 1.0).abs() < 1e-6);
        assert!(on_beat_4[4].abs() < 1e-5 && (on_beat_4[5] + 1.0).abs() < 1e-6);
        // 15 frames per beat = 120 BPM → tempo dimension 1.0; a constant onset envelope → 1.0.
        assert!((on_beat_4[6] - 1.0).abs() < 1e-6);
        assert!((on_beat_4[7] - 1.0).abs() < 1e-6);
    }

    #[test]
    fn without_beats_the_global_tempo_gives_the_grid() {
        let info = beats(vec![], 90.0);
        let positions = beat_positions(&info, 41);
        assert_eq!(positions[20].index, 1); // 20 frames per beat at 90 BPM
        assert_eq!(positions[30].phase, 0.5);
    }

    #[test]
    fn percentile_interpolates_like_numpy() {
        let values: Vec<f32> = (0..=100).map(|v| v as f32).collect();
        assert_eq!(percentile(&values, 95.0), 95.0);
        assert_eq!(percentile(&[0.0, 10.0], 95.0), 9.5);
    }
}
