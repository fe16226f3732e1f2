//! A song as 5 s windows with 2.5 s overlaps (docs/contracts.md §5).

use crate::manifest::{OVERLAP_FRAMES, WINDOW_FRAMES};

/// `K = 1` if `F ≤ 150`, else `1 + ceil((F − 150) / 75)`; window `k` covers song frames
/// `[75k, 75k + 150)`. `frames` ≥ 1 (checked by the sampler).
pub fn window_count(frames: usize) -> usize {
    if frames <= WINDOW_FRAMES {
        1
    } else {
        1 + (frames - WINDOW_FRAMES).div_ceil(OVERLAP_FRAMES)
    }
}

/// Normalised audio `[F, A]` → `[K, 150, A]`, zero beyond the song's end (zero *after*
/// normalisation = the training mean, as the reference does).
pub fn audio_windows(audio_norm: &[f32], dims: usize) -> Vec<f32> {
    let frames = audio_norm.len() / dims;
    let k_windows = window_count(frames);
    let mut out = vec![0.0f32; k_windows * WINDOW_FRAMES * dims];
    for (k, window) in out.chunks_exact_mut(WINDOW_FRAMES * dims).enumerate() {
        let start = OVERLAP_FRAMES * k;
        let available = frames.saturating_sub(start).min(WINDOW_FRAMES);
        window[..available * dims].copy_from_slice(&audio_norm[start * dims..(start + available) * dims]);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn window_counts_cover_the_song() {
        assert_eq!(window_count(1), 1);
        assert_eq!(window_count(150), 1);
        assert_eq!(window_count(151), 2);
        assert_eq!(window_count(225), 2);
        assert_eq!(window_count(226), 3);
        assert_eq!(window_count(601), 8); // 20 s
        for frames in 1..2000 {
            let k = window_count(frames);
            assert!(OVERLAP_FRAMES * (k - 1) + WINDOW_FRAMES >= frames, "{frames} frames, {k} windows");
        }
    }

    #[test]
    fn audio_windows_overlap_and_pad_with_zeros() {
        let dims = 2;
        let frames = 160;
        let audio: Vec<f32> = (0..frames * dims).map(|i| i as f32 + 1.0).collect();
        let windows = audio_windows(&audio, dims);
        assert_eq!(windows.len(), 2 * WINDOW_FRAMES * dims);
        let second = &windows[WINDOW_FRAMES * dims..];
        assert_eq!(second[0], audio[OVERLAP_FRAMES * dims]);
        let last_real = frames - OVERLAP_FRAMES;
        assert_eq!(second[(last_real - 1) * dims + 1], audio[frames * dims - 1]);
        assert!(second[last_real * dims..].iter().all(|&v| v == 0.0));
    }
}
