//! Dancers posed frame by frame, for the unit tests of the stages that change motion (the
//! clean-up, looping): the motion is consistent (positions = FK of the rotations) as the sampler's
//! decoding makes it.

use crate::dance::DancerMotion;
use crate::kinematics::forward_kinematics;
use crate::rotation::Mat3;
use crate::skeleton::{smpl_skeleton, JOINT_COUNT};
use crate::{Dance, GenerationInfo, MusicInfo};

/// One frame of a test dancer.
pub(crate) struct Pose {
    /// The pelvis, metres.
    pub root: [f32; 3],
    /// Radians about +Y.
    pub heading: f32,
    /// Local rotations that differ from the rest pose, by joint.
    pub rotations: Vec<(usize, Mat3)>,
    /// Foot contacts, in `DancerMotion::foot_contacts` order.
    pub contacts: [bool; 4],
}

/// A dancer on the SMPL skeleton with these bone `offsets` (metres, [`JOINT_COUNT`] of them),
/// `pose(f)` giving frame f.
pub(crate) fn posed_dancer(offsets: Vec<[f32; 3]>, frames: usize, pose: impl Fn(usize) -> Pose) -> DancerMotion {
    let mut motion = DancerMotion {
        skeleton: smpl_skeleton(offsets),
        positions: Vec::new(),
        local_rotations: Vec::new(),
        root_translation: Vec::new(),
        foot_contacts: Vec::new(),
    };
    for f in 0..frames {
        let Pose { root, heading, rotations, contacts } = pose(f);
        let mut local = vec![Mat3::IDENTITY; JOINT_COUNT];
        local[0] = Mat3::rotation_y(heading);
        for (joint, rotation) in rotations {
            local[joint] = rotation;
        }
        motion.positions.extend(forward_kinematics(&motion.skeleton, root, &local).position);
        motion.local_rotations.extend(local.iter().map(Mat3::to_quat));
        motion.root_translation.push(root);
        motion.foot_contacts.push(contacts);
    }
    motion
}

/// Two dancers at 30 fps with `music` and nothing generated.
pub(crate) fn duet(lead: DancerMotion, follow: DancerMotion, music: MusicInfo) -> Dance {
    Dance { fps: 30.0, lead, follow, music, generation: GenerationInfo::default(), warnings: Vec::new() }
}
