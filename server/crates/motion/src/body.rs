//! The feet's soles: one geometry that the glTF body's foot boxes are built from, that the
//! clean-up keeps above the floor and that the floor measure checks, so a foot that the numbers
//! put on the floor also rests on it in Blender.
//!
//! Each foot is a flat-bottomed block from [`HEEL_M`] behind the ankle to the toe joint, bound to
//! the ankle, and a toe block from the toe joint to [`TOE_TIP_M`] past it, bound to the toe joint;
//! both have their bottom at the toe joint's rest height and are [`FOOT_WIDTH_M`] wide. So with
//! the foot in its rest orientation and the toe joint at y = 0 (what the clean-up makes of a
//! planted foot), the whole sole lies on the floor. Points are rigid on their joint: in a pose
//! with global rotation `G` of that joint at `p`, a rest offset `o` is at `p + G·o`.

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
    /// Bottom corners of the ankle block (heel left/right, then under the toe joint left/right),
    /// as rest offsets from the ankle, metres.
    pub ankle_corners: [[f32; 3]; 4],
    /// Bottom corners of the toe block's front (left, right), as rest offsets from the toe joint.
    pub toe_corners: [[f32; 3]; 2],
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
        ankle_corners: [add(heel, half), sub(heel, half), add(under_toe, half), sub(under_toe, half)]
            .map(|p| sub(p, a)),
        toe_corners: [add(tip, half), sub(tip, half)].map(|p| sub(p, t)),
        forward,
        ankle_block_height: (a[1] - floor).max(TOE_BLOCK_HEIGHT_M),
    }
}

/// Both soles of a skeleton (left, right).
pub fn soles(skeleton: &Skeleton) -> [Sole; 2] {
    let rest = rest_positions(skeleton);
    FEET.map(|(ankle, toe)| sole(&rest, ankle, toe))
}

/// The lowest height of a sole's corners, metres, for an ankle at `ankle` with global rotation
/// `ankle_rotation`, and a toe joint at `toe` with global rotation `toe_rotation`.
pub fn lowest_sole_point(
    sole: &Sole,
    ankle: [f32; 3],
    ankle_rotation: &Mat3,
    toe: [f32; 3],
    toe_rotation: &Mat3,
) -> f32 {
    let under_ankle = sole.ankle_corners.iter().map(|&o| ankle[1] + ankle_rotation.apply(o)[1]);
    let under_toe = sole.toe_corners.iter().map(|&o| toe[1] + toe_rotation.apply(o)[1]);
    under_ankle.chain(under_toe).fold(f32::INFINITY, f32::min)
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
        // Put the toe joint at y = 0, the foot in its rest orientation.
        let (ankle, toe) = ([0.1, 0.06, 0.0], [0.1, 0.0, 0.14]);
        let lowest = lowest_sole_point(&sole, ankle, &Mat3::IDENTITY, toe, &Mat3::IDENTITY);
        assert!(lowest.abs() < 1e-6, "{lowest}");
        for corner in
            sole.ankle_corners.iter().map(|&o| add(ankle, o)).chain(sole.toe_corners.iter().map(|&o| add(toe, o)))
        {
            assert!(corner[1].abs() < 1e-6, "{corner:?}");
        }
        // The heel is behind the ankle, the tip ahead of the toe joint.
        assert!(sole.ankle_corners[0][2] < -HEEL_M + 1e-6 && sole.toe_corners[0][2] > TOE_TIP_M - 1e-6);
        // Pitching the toe down 20° puts the tip under the floor.
        let pitch = Mat3::swing([0.0, 0.0, 1.0], [0.0, -0.34, 0.94]);
        assert!(lowest_sole_point(&sole, ankle, &pitch, toe, &pitch) < -0.01);
    }
}
