//! The feet's soles: one geometry that the glTF body's foot boxes are built from, that the
//! clean-up keeps above the floor and that the floor measure checks, so a foot that the numbers
//! put on the floor also rests on it in Blender.
//!
//! Each foot is a flat-bottomed block from [`HEEL_M`] behind the ankle to the toe joint and a
//! lower toe block from there to [`TOE_TIP_M`] past it, both bound rigidly to the ankle (the
//! model's toe joint rotations are too noisy to bend a mesh by), both with their bottom at the toe
//! joint's rest height, [`FOOT_WIDTH_M`] wide. So with the foot in its rest orientation and the toe
//! joint at y = 0 (what the clean-up makes of a planted foot), the whole sole lies on the floor,
//! and its lowest point in any pose is a heel or a tip corner. A rest offset `o` from the ankle,
//! whose global rotation is `G` at position `p`, is at `p + G·o`.

use crate::rotation::{add, normalized, scale, sub, Mat3};
use crate::Skeleton;

/// How far the heel reaches behind the ankle, metres (horizontal, along the foot).
pub const HEEL_M: f32 = 0.05;
/// How far the sole reaches past the toe joint, metres.
pub const TOE_TIP_M: f32 = 0.05;
/// Width of the sole, metres.
pub const FOOT_WIDTH_M: f32 = 0.09;
/// Height of the toe block above the sole, metres.
pub const TOE_BLOCK_HEIGHT_M: f32 = 0.04;

/// Ankle and toe joint of each foot, left then right (SMPL).
pub const FEET: [(usize, usize); 2] = [(7, 10), (8, 11)];

/// One foot's sole in the rest pose.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sole {
    /// Bottom corners of the sole (heel left, heel right, tip left, tip right), as rest offsets
    /// from the ankle, metres.
    pub corners: [[f32; 3]; 4],
    /// Length of the sole from the heel to the toe joint, metres.
    pub heel_to_toe: f32,
    /// The foot's horizontal forward direction at rest (unit).
    pub forward: [f32; 3],
    /// Height of the ankle block's top above its bottom, metres.
    pub ankle_block_height: f32,
}

/// The sole of the foot with joints `ankle` and `toe`, given the skeleton's rest positions.
pub fn sole(rest: &[[f32; 3]], ankle: usize, toe: usize) -> Sole {
    let (a, t) = (rest[ankle], rest[toe]);
    let forward = normalized([t[0] - a[0], 0.0, t[2] - a[2]]).unwrap_or([0.0, 0.0, 1.0]);
    let side = [forward[2], 0.0, -forward[0]]; // the foot's left (+X for a foot facing +Z)
    let half = scale(side, 0.5 * FOOT_WIDTH_M);
    let floor = t[1];
    let heel = add([a[0], floor, a[2]], scale(forward, -HEEL_M));
    let under_toe = [t[0], floor, t[2]];
    let tip = add(under_toe, scale(forward, TOE_TIP_M));
    Sole {
        corners: [add(heel, half), sub(heel, half), add(tip, half), sub(tip, half)].map(|p| sub(p, a)),
        heel_to_toe: crate::rotation::norm(sub(under_toe, heel)),
        forward,
        ankle_block_height: (a[1] - floor).max(TOE_BLOCK_HEIGHT_M),
    }
}

/// Both soles of a skeleton (left, right).
pub fn soles(skeleton: &Skeleton) -> [Sole; 2] {
    let rest = rest_positions(skeleton);
    FEET.map(|(ankle, toe)| sole(&rest, ankle, toe))
}

/// The lowest heel corner and the lowest tip corner of `sole` for the ankle at `ankle` with
/// global rotation `rotation`, metres above the floor.
pub fn lowest_corners(sole: &Sole, ankle: [f32; 3], rotation: &Mat3) -> (f32, f32) {
    let height = |o: [f32; 3]| ankle[1] + rotation.apply(o)[1];
    let [heel_left, heel_right, tip_left, tip_right] = sole.corners.map(height);
    (heel_left.min(heel_right), tip_left.min(tip_right))
}

/// Rest-pose global positions of the joints: offsets accumulated down the hierarchy.
pub fn rest_positions(skeleton: &Skeleton) -> Vec<[f32; 3]> {
    let mut positions: Vec<[f32; 3]> = Vec::with_capacity(skeleton.joint_count());
    for (joint, offset) in skeleton.offsets.iter().enumerate() {
        let parent = skeleton.parents[joint].map_or([0.0; 3], |p| positions[p]);
        positions.push(add(parent, *offset));
    }
    positions
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_rest_foot_with_its_toe_joint_on_the_floor_has_its_whole_sole_on_it() {
        let rest = vec![[0.1, 0.08, 0.0], [0.1, 0.02, 0.14]];
        let sole = sole(&rest, 0, 1);
        // The toe joint at y = 0, the foot in its rest orientation: every corner on the floor.
        let ankle = [0.1, 0.06, 0.0];
        let (heel, tip) = lowest_corners(&sole, ankle, &Mat3::IDENTITY);
        assert!(heel.abs() < 1e-6 && tip.abs() < 1e-6, "{heel} {tip}");
        // The heel is behind the ankle, the tip ahead of the toe joint.
        assert!(sole.corners[0][2] < -HEEL_M + 1e-6 && sole.corners[2][2] > 0.14 + TOE_TIP_M - 1e-6);
        // Pitching the toe down 20° puts the tip under the floor and lifts the heel.
        let pitch = Mat3::swing([0.0, 0.0, 1.0], [0.0, -0.34, 0.94]);
        let (heel, tip) = lowest_corners(&sole, ankle, &pitch);
        assert!(tip < -0.01 && heel > 0.0, "{heel} {tip}");
    }
}
