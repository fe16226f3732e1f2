//! Constraints applied to the guided x0 at every step (docs/contracts.md §5): the user's
//! (inpainting: continue a prefix, or a follow for a given lead) and EDGE's stitching (each
//! window's first half := the previous window's second half, in this window's frame).

use duodance_motion::representation::{DANCER_DIMS, PAIR_DIMS};
use duodance_motion::PlanarTransform;

use crate::denoiser::WINDOW_VALUES;
use crate::manifest::{OVERLAP_FRAMES, WINDOW_FRAMES};

/// User constraints, in world coordinates (= window 0's frame; a song starts canonical, so a
/// caller continuing a motion should canonicalise it at its frame 0 first).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Constraints {
    /// `[P, 524]`, 1 ≤ P ≤ 150: the song's first P frames are fixed (continue a motion).
    pub prefix: Option<Vec<f32>>,
    /// `[F', 262]`: the lead on song frames `0…F'−1` is fixed (reactive mode: generate a follow).
    pub lead: Option<Vec<f32>>,
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ConstraintError {
    #[error("the prefix must be 1…150 whole frames of 524 values, got {0} values")]
    Prefix(usize),
    #[error("the lead must be whole frames of 262 values, got {0} values")]
    Lead(usize),
    #[error("constraint motion contains non-finite values")]
    NonFinite,
}

impl Constraints {
    pub fn check(&self) -> Result<(), ConstraintError> {
        if let Some(prefix) = &self.prefix {
            let frames = prefix.len() / PAIR_DIMS;
            if prefix.len() % PAIR_DIMS != 0 || !(1..=WINDOW_FRAMES).contains(&frames) {
                return Err(ConstraintError::Prefix(prefix.len()));
            }
        }
        if let Some(lead) = &self.lead {
            if lead.is_empty() || lead.len() % DANCER_DIMS != 0 {
                return Err(ConstraintError::Lead(lead.len()));
            }
        }
        let all = self.prefix.iter().chain(&self.lead).flatten();
        if all.into_iter().any(|v| !v.is_finite()) {
            return Err(ConstraintError::NonFinite);
        }
        Ok(())
    }

    /// World → window-k transforms implied by a fixed lead. `C_k` depends only on the lead, so
    /// they are known before sampling: `to_window[k] = C_k ∘ to_window[k−1]`, with `C_k` the
    /// canonical transform of the lead at song frame 75k expressed in window k−1. Windows whose
    /// start lies beyond the given lead get none (they are not lead-constrained).
    pub fn lead_window_transforms(&self, k_windows: usize) -> Vec<PlanarTransform> {
        let Some(lead) = &self.lead else { return Vec::new() };
        let lead_frames = lead.len() / DANCER_DIMS;
        let mut to_window = vec![PlanarTransform::IDENTITY];
        for k in 1..k_windows {
            let frame = OVERLAP_FRAMES * k;
            if frame >= lead_frames {
                break;
            }
            let previous = to_window[k - 1];
            let mut lead_in_previous = lead[frame * DANCER_DIMS..(frame + 1) * DANCER_DIMS].to_vec();
            previous.apply_to_frames(&mut lead_in_previous);
            to_window.push(PlanarTransform::canonical_of_frame(&lead_in_previous).compose(&previous));
        }
        to_window
    }
}

/// Applies the constraints in place to denormalised windows `[K, 150, 524]`, each in its own
/// frame, in window order: window k's user constraints, then (if `stitch` and k ≥ 1) its first
/// 75 frames := the already-constrained window k−1's last 75, moved into window k's frame.
pub fn apply_constraints(
    windows: &mut [f32],
    constraints: &Constraints,
    lead_to_window: &[PlanarTransform],
    stitch: bool,
) {
    let k_windows = windows.len() / WINDOW_VALUES;
    let overlap_values = OVERLAP_FRAMES * PAIR_DIMS;
    for k in 0..k_windows {
        let (before, from_k) = windows.split_at_mut(k * WINDOW_VALUES);
        let window = &mut from_k[..WINDOW_VALUES];
        apply_user_constraints(window, k, constraints, lead_to_window);
        if stitch && k >= 1 {
            let previous = &before[(k - 1) * WINDOW_VALUES..];
            let to_k = PlanarTransform::canonical_of_frame(&previous[overlap_values..overlap_values + PAIR_DIMS]);
            window[..overlap_values].copy_from_slice(&previous[overlap_values..WINDOW_VALUES]);
            to_k.apply_to_frames(&mut window[..overlap_values]);
        }
    }
}

fn apply_user_constraints(window: &mut [f32], k: usize, constraints: &Constraints, lead_to_window: &[PlanarTransform]) {
    if let (Some(prefix), 0) = (&constraints.prefix, k) {
        window[..prefix.len()].copy_from_slice(prefix);
    }
    if let (Some(lead), Some(to_window)) = (&constraints.lead, lead_to_window.get(k)) {
        let lead_frames = lead.len() / DANCER_DIMS;
        let start = OVERLAP_FRAMES * k;
        for (j, frame) in window.chunks_exact_mut(PAIR_DIMS).enumerate().take(lead_frames.saturating_sub(start)) {
            let lead_values = &mut frame[..DANCER_DIMS];
            lead_values.copy_from_slice(&lead[(start + j) * DANCER_DIMS..(start + j + 1) * DANCER_DIMS]);
            to_window.apply_to_frames(lead_values);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn malformed_constraints_are_rejected() {
        let too_long = Constraints { prefix: Some(vec![0.0; 151 * PAIR_DIMS]), lead: None };
        assert_eq!(too_long.check(), Err(ConstraintError::Prefix(151 * PAIR_DIMS)));
        let ragged = Constraints { prefix: None, lead: Some(vec![0.0; 300]) };
        assert_eq!(ragged.check(), Err(ConstraintError::Lead(300)));
        let nan = Constraints { prefix: Some(vec![f32::NAN; PAIR_DIMS]), lead: None };
        assert_eq!(nan.check(), Err(ConstraintError::NonFinite));
        assert_eq!(Constraints::default().check(), Ok(()));
    }

    #[test]
    fn stitching_copies_the_previous_second_half_in_the_new_frame() {
        // Two windows; window 0's frame 75 has the lead's pelvis at (1, 0.9, 2), facing +Z
        // (hips along X), so C_1 is a pure translation by (−1, 0, −2).
        let mut windows = vec![0.0f32; 2 * WINDOW_VALUES];
        for frame in windows[..WINDOW_VALUES].chunks_exact_mut(PAIR_DIMS) {
            frame[..3].copy_from_slice(&[1.0, 0.9, 2.0]);
            frame[3..6].copy_from_slice(&[1.1, 0.8, 2.0]); // left hip at +X
            frame[6..9].copy_from_slice(&[0.9, 0.8, 2.0]); // right hip
        }
        apply_constraints(&mut windows, &Constraints::default(), &[], true);
        let first_of_window_1 = &windows[WINDOW_VALUES..WINDOW_VALUES + 9];
        let want = [0.0, 0.9, 0.0, 0.1, 0.8, 0.0, -0.1, 0.8, 0.0];
        for (got, want) in first_of_window_1.iter().zip(want) {
            assert!((got - want).abs() < 1e-6, "{first_of_window_1:?}");
        }
        // Frames 75… of window 1 are untouched.
        assert!(windows[WINDOW_VALUES + OVERLAP_FRAMES * PAIR_DIMS..].iter().all(|&v| v == 0.0));
    }
}
