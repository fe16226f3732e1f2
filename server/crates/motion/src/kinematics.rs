//! Forward kinematics over the SMPL hierarchy.

use crate::dance::Skeleton;
use crate::rotation::{add, Mat3};

/// One frame's global joint rotations and positions (metres).
#[derive(Debug, Clone, PartialEq)]
pub struct Pose {
    /// `global[j] = global[parent] · local[j]`; `global[0]` is the root's rotation.
    pub global: Vec<Mat3>,
    /// `position[j] = position[parent] + global[parent] · offsets[j]`; `position[0]` = root translation.
    pub position: Vec<[f32; 3]>,
}

/// Positions and global rotations of one frame from the root translation and the local rotations
/// (`local[0]` is the root's global rotation). Parents must precede children, which the SMPL order
/// guarantees ([`crate::skeleton::DuetSkeleton`] checks it).
pub fn forward_kinematics(skeleton: &Skeleton, root_translation: [f32; 3], local: &[Mat3]) -> Pose {
    let joints = skeleton.joint_count();
    let mut global = Vec::with_capacity(joints);
    let mut position = Vec::with_capacity(joints);
    for (j, local_rotation) in local.iter().enumerate().take(joints) {
        match skeleton.parents[j] {
            None => {
                global.push(*local_rotation);
                position.push(root_translation);
            }
            Some(p) => {
                let parent_rotation: Mat3 = global[p];
                position.push(add(position[p], parent_rotation.apply(skeleton.offsets[j])));
                global.push(parent_rotation.mul(local_rotation));
            }
        }
    }
    Pose { global, position }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::skeleton::{smpl_skeleton, JOINT_COUNT};

    #[test]
    fn rest_pose_positions_are_summed_offsets() {
        let offsets: Vec<[f32; 3]> = (0..JOINT_COUNT).map(|j| [0.01 * j as f32, 0.1, 0.0]).collect();
        let skeleton = smpl_skeleton(offsets.clone());
        let pose = forward_kinematics(&skeleton, [1.0, 0.9, 2.0], &[Mat3::IDENTITY; JOINT_COUNT]);
        // left_wrist (20) ← left_elbow 18 ← left_shoulder 16 ← left_collar 13 ← spine3 9 ← spine2 6 ← spine1 3 ← pelvis.
        let chain = [20, 18, 16, 13, 9, 6, 3];
        let want_x = 1.0 + chain.iter().map(|&j| offsets[j][0]).sum::<f32>();
        let want_y = 0.9 + 0.1 * chain.len() as f32;
        assert!((pose.position[20][0] - want_x).abs() < 1e-5);
        assert!((pose.position[20][1] - want_y).abs() < 1e-5);
        assert!((pose.position[20][2] - 2.0).abs() < 1e-6);
    }

    #[test]
    fn a_rotation_turns_the_whole_subtree_about_its_joint() {
        let mut offsets = vec![[0.0, 0.0, 0.0]; JOINT_COUNT];
        offsets[16] = [0.2, 0.0, 0.0]; // shoulder
        offsets[18] = [0.3, 0.0, 0.0]; // elbow, along +X from the shoulder
        let skeleton = smpl_skeleton(offsets);
        let mut local = [Mat3::IDENTITY; JOINT_COUNT];
        local[16] = Mat3::rotation_y(-std::f32::consts::FRAC_PI_2); // +X → +Z... after a −90° yaw
        let pose = forward_kinematics(&skeleton, [0.0; 3], &local);
        let elbow = pose.position[18];
        assert!((elbow[0] - 0.2).abs() < 1e-6, "{elbow:?}");
        assert!((elbow[2] - 0.3).abs() < 1e-6, "{elbow:?}");
    }
}
