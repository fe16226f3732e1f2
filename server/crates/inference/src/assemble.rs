//! Final windows → one world motion (docs/contracts.md §5, "Assembly").

use duodance_motion::representation::PAIR_DIMS;
use duodance_motion::PlanarTransform;

use crate::denoiser::WINDOW_VALUES;
use crate::manifest::OVERLAP_FRAMES;

/// Window → world transforms: `W_0 = I`, `W_k = W_{k−1} · C_k⁻¹` with `C_k` the canonical
/// transform of window k−1 at its frame 75. windows: `[K, 150, 524]`, denormalised.
pub fn window_to_world(windows: &[f32]) -> Vec<PlanarTransform> {
    let k_windows = windows.len() / WINDOW_VALUES;
    let mut to_world = vec![PlanarTransform::IDENTITY];
    for k in 1..k_windows {
        let frame_75 = &windows[(k - 1) * WINDOW_VALUES + OVERLAP_FRAMES * PAIR_DIMS..][..PAIR_DIMS];
        let c_k = PlanarTransform::canonical_of_frame(frame_75);
        to_world.push(to_world[k - 1].compose(&c_k.inverse()));
    }
    to_world
}

/// The song's world motion `[frames, 524]`: window k's frames in world coordinates, each overlap
/// cross-faded linearly — song frame `75k + j` (`k ≥ 1`, `j < 75`) is `(1 − w)·prev + w·cur`,
/// `w = (j + 1) / 76` — and truncated to `frames`.
pub fn assemble(windows: &[f32], frames: usize) -> (Vec<f32>, Vec<PlanarTransform>) {
    let to_world = window_to_world(windows);
    let mut world = windows.to_vec();
    for (window, transform) in world.chunks_exact_mut(WINDOW_VALUES).zip(&to_world) {
        transform.apply_to_frames(window);
    }
    let k_windows = to_world.len();
    let half = OVERLAP_FRAMES * PAIR_DIMS;
    let mut out = vec![0.0f32; OVERLAP_FRAMES * (k_windows + 1) * PAIR_DIMS];
    out[..half].copy_from_slice(&world[..half]);
    for k in 1..k_windows {
        let previous = &world[(k - 1) * WINDOW_VALUES + half..k * WINDOW_VALUES];
        let current = &world[k * WINDOW_VALUES..k * WINDOW_VALUES + half];
        let target = &mut out[k * half..(k + 1) * half];
        for (j, ((out_frame, prev), cur)) in target
            .chunks_exact_mut(PAIR_DIMS)
            .zip(previous.chunks_exact(PAIR_DIMS))
            .zip(current.chunks_exact(PAIR_DIMS))
            .enumerate()
        {
            let w = (j + 1) as f64 / (OVERLAP_FRAMES + 1) as f64;
            for ((o, &p), &c) in out_frame.iter_mut().zip(prev).zip(cur) {
                *o = ((1.0 - w) * f64::from(p) + w * f64::from(c)) as f32;
            }
        }
    }
    let last = (k_windows - 1) * WINDOW_VALUES + half;
    out[k_windows * half..].copy_from_slice(&world[last..last + half]);
    out.truncate(frames * PAIR_DIMS);
    (out, to_world)
}
