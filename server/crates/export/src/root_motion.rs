//! In-place root motion: the couple's travel removed, for game engines that move the character
//! themselves.
//!
//! A duet is one moving unit: removing each dancer's own XZ would put both pelvises on the same
//! spot. So the horizontal midpoint of the two pelvises is subtracted from both dancers on every
//! frame; the partners keep their spacing and turns, the couple stays at the origin. Heights are
//! untouched. Positions move with the roots, so the forward-kinematics invariant still holds.

use duodance_motion::rotation::{sub, Vec3};
use duodance_motion::{Dance, DancerMotion};

/// A copy of `dance` whose couple centre stays at x = z = 0.
pub fn in_place(dance: &Dance) -> Dance {
    let centres: Vec<Vec3> = dance
        .lead
        .root_translation
        .iter()
        .zip(&dance.follow.root_translation)
        .map(|(lead, follow)| [0.5 * (lead[0] + follow[0]), 0.0, 0.5 * (lead[2] + follow[2])])
        .collect();
    let mut result = dance.clone();
    shift(&mut result.lead, &centres);
    shift(&mut result.follow, &centres);
    result
}

/// Subtracts `centres[frame]` from the root translation and every joint position of that frame.
fn shift(motion: &mut DancerMotion, centres: &[Vec3]) {
    let joints = motion.skeleton.joint_count();
    for (frame, centre) in centres.iter().enumerate() {
        motion.root_translation[frame] = sub(motion.root_translation[frame], *centre);
        for position in &mut motion.positions[frame * joints..(frame + 1) * joints] {
            *position = sub(*position, *centre);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synthetic::synthetic_duet;
    use duodance_motion::rotation::norm;

    #[test]
    fn the_couple_stays_centred_and_keeps_its_spacing() {
        let dance = synthetic_duet(120);
        let still = in_place(&dance);
        for frame in [0, 60, 119] {
            let (lead, follow) = (still.lead.root_translation[frame], still.follow.root_translation[frame]);
            assert!((lead[0] + follow[0]).abs() < 1e-5 && (lead[2] + follow[2]).abs() < 1e-5);
            let before = norm(sub(dance.lead.root_translation[frame], dance.follow.root_translation[frame]));
            assert!((norm(sub(lead, follow)) - before).abs() < 1e-5);
            assert_eq!(lead[1], dance.lead.root_translation[frame][1]);
            // A hand keeps its place relative to the pelvis.
            let hand = |d: &Dance| sub(d.lead.frame_positions(frame)[20], d.lead.root_translation[frame]);
            assert!(norm(sub(hand(&still), hand(&dance))) < 1e-5);
        }
    }
}
