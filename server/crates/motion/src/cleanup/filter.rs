//! Temporal filters of per-frame tracks (one value or vector per frame, 30 fps in the service).

use crate::rotation::{add, norm, scale};

/// `track` filtered by a centred triangle of half-width `radius` frames (weights 1, 2, 3, 2, 1 at
/// radius 2), narrowed near the ends so it stays centred (the first and last frames are kept):
/// takes frame-to-frame jitter out without shifting events in time, and leaves a constant
/// stretch as it is.
pub(super) fn triangle(track: &[[f32; 3]], radius: usize) -> Vec<[f32; 3]> {
    let n = track.len();
    (0..n)
        .map(|f| {
            let radius = radius.min(f).min(n - 1 - f);
            let (mut sum, mut weight) = ([0.0f32; 3], 0.0f32);
            for i in f - radius..=f + radius {
                let w = (radius + 1 - i.abs_diff(f)) as f32;
                sum = add(sum, scale(track[i], w));
                weight += w;
            }
            scale(sum, 1.0 / weight)
        })
        .collect()
}

/// A smooth track that is nowhere smaller than `need` (≥ 0 per frame): the running maximum over
/// ±`radius` frames, then a weighted average over the same ±`radius` (a triangle). Every frame
/// within `radius` of frame f holds at least `need[f]` after the maximum, so their average does
/// too: a requirement met everywhere, eased in and out over 2 × `radius` frames instead of
/// switched (the triangle makes the ease's velocity continuous).
pub(super) fn smooth_envelope(need: &[f32], radius: usize) -> Vec<f32> {
    let as_vectors: Vec<[f32; 3]> = need.iter().map(|&x| [x.max(0.0), 0.0, 0.0]).collect();
    smooth_vector_envelope(&as_vectors, radius).into_iter().map(|v| v[0]).collect()
}

/// [`smooth_envelope`] of vectors: within ±`radius` frames each frame takes the longest vector,
/// then the triangle average. Near one event the result points the event's way and is as long as
/// it requires; used where pushes of nearby frames share a direction.
pub(super) fn smooth_vector_envelope(need: &[[f32; 3]], radius: usize) -> Vec<[f32; 3]> {
    let n = need.len();
    let window = |f: usize| f.saturating_sub(radius)..(f + radius + 1).min(n);
    let peak: Vec<[f32; 3]> = (0..n)
        .map(|f| need[window(f)].iter().copied().fold([0.0; 3], |best, v| if norm(v) > norm(best) { v } else { best }))
        .collect();
    (0..n)
        .map(|f| {
            let (mut sum, mut weight) = ([0.0f32; 3], 0.0f32);
            for i in window(f) {
                let w = (radius + 1 - i.abs_diff(f)) as f32;
                sum = add(sum, scale(peak[i], w));
                weight += w;
            }
            scale(sum, 1.0 / weight)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_envelope_covers_every_requirement_and_ramps() {
        let mut need = vec![0.0f32; 21];
        need[10] = 1.0;
        need[13] = 0.4;
        let envelope = smooth_envelope(&need, 3);
        for (f, (&e, &n)) in envelope.iter().zip(&need).enumerate() {
            assert!(e >= n - 1e-6, "frame {f}: {e} < {n}");
        }
        assert_eq!(envelope[0], 0.0);
        assert!(envelope[5] > 0.0 && envelope[5] < envelope[8], "ramps up: {envelope:?}");
    }

    #[test]
    fn the_triangle_keeps_a_line_and_its_ends() {
        let line: Vec<[f32; 3]> = (0..9).map(|f| [f as f32, 1.0, -2.0 * f as f32]).collect();
        let smoothed = triangle(&line, 2);
        for (a, b) in smoothed.iter().zip(&line) {
            assert!(norm(crate::rotation::sub(*a, *b)) < 1e-5);
        }
    }
}
