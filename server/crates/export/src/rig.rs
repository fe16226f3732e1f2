//! Named humanoid rigs: the bone names and the rest pose the animation formats (glTF/GLB, BVH)
//! write, so engines' humanoid mappings and retargeters pick the skeleton up by itself.
//!
//! - [`Rig::Smpl`]: our own skeleton as the model makes it: SMPL joint names, the rest pose of
//!   each dancer's retargeted mocap (all local rotations identity).
//! - [`Rig::Vrm`]: the VRM 1.0 humanoid bone names (`hips`, `leftUpperArm`, …).
//! - [`Rig::Mixamo`]: Mixamo's names (`mixamorig:Hips`, `mixamorig:LeftArm`, …), which Unity's
//!   Humanoid auto-mapping and most retargeters recognise.
//!
//! Both standard rigs rest in their T-pose: facing +Z, arms straight along ±X (clavicle, upper arm,
//! forearm and hand in one line), legs straight down. Our mocap rest is close to that but not
//! exact (forearms about 17° forward, shins a few degrees back), and a retargeter that assumes the
//! standard T-pose would carry the difference into every frame. So the limb bones are re-posed:
//! for a node `j` whose one child bone should point along a T-pose direction `d`, `C_j` is the
//! smallest rotation turning `d` into the mocap bone; the rest offsets become `C_parent⁻¹ · offset`
//! and the animated rotations `C_parent⁻¹ · Q_j · C_j`. Every world position stays the same (the
//! rotations absorb the change), so the files still reproduce the JSON document's positions. The
//! branching joints (pelvis, upper chest) keep their rest: one rotation cannot straighten three
//! bones at once, and no standard pins their directions exactly.
//!
//! The bone maps are documented in docs/rigs.md, which a test keeps equal to these tables.

use std::borrow::Cow;
use std::str::FromStr;

use duodance_motion::rotation::{normalize_quat, quat_mul, Mat3, Quat, Vec3};
use duodance_motion::skeleton::{JOINT_COUNT, JOINT_NAMES};
use duodance_motion::DancerMotion;

use crate::error::ExportError;

/// A humanoid skeleton the animation formats can name and pose their bones on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Rig {
    /// Our skeleton as it is: SMPL joint names, the mocap rest pose.
    #[default]
    Smpl,
    /// VRM 1.0 humanoid bone names, T-pose rest.
    Vrm,
    /// Mixamo bone names (`mixamorig:` prefix), T-pose rest.
    Mixamo,
}

/// VRM 1.0 humanoid bone per SMPL joint (index order of `JOINT_NAMES`).
const VRM_BONES: [&str; JOINT_COUNT] = [
    "hips",
    "leftUpperLeg",
    "rightUpperLeg",
    "spine",
    "leftLowerLeg",
    "rightLowerLeg",
    "chest",
    "leftFoot",
    "rightFoot",
    "upperChest",
    "leftToes",
    "rightToes",
    "neck",
    "leftShoulder",
    "rightShoulder",
    "head",
    "leftUpperArm",
    "rightUpperArm",
    "leftLowerArm",
    "rightLowerArm",
    "leftHand",
    "rightHand",
];

/// Mixamo bone per SMPL joint (index order of `JOINT_NAMES`).
const MIXAMO_BONES: [&str; JOINT_COUNT] = [
    "mixamorig:Hips",
    "mixamorig:LeftUpLeg",
    "mixamorig:RightUpLeg",
    "mixamorig:Spine",
    "mixamorig:LeftLeg",
    "mixamorig:RightLeg",
    "mixamorig:Spine1",
    "mixamorig:LeftFoot",
    "mixamorig:RightFoot",
    "mixamorig:Spine2",
    "mixamorig:LeftToeBase",
    "mixamorig:RightToeBase",
    "mixamorig:Neck",
    "mixamorig:LeftShoulder",
    "mixamorig:RightShoulder",
    "mixamorig:Head",
    "mixamorig:LeftArm",
    "mixamorig:RightArm",
    "mixamorig:LeftForeArm",
    "mixamorig:RightForeArm",
    "mixamorig:LeftHand",
    "mixamorig:RightHand",
];

/// The T-pose: `(joint, its child, the direction the bone joint → child points at rest)`.
/// A character faces +Z with its left side at +X.
const T_POSE_BONES: [(usize, usize, Vec3); 10] = [
    (1, 4, [0.0, -1.0, 0.0]),   // left thigh
    (2, 5, [0.0, -1.0, 0.0]),   // right thigh
    (4, 7, [0.0, -1.0, 0.0]),   // left shin
    (5, 8, [0.0, -1.0, 0.0]),   // right shin
    (13, 16, [1.0, 0.0, 0.0]),  // left clavicle
    (14, 17, [-1.0, 0.0, 0.0]), // right clavicle
    (16, 18, [1.0, 0.0, 0.0]),  // left upper arm
    (17, 19, [-1.0, 0.0, 0.0]), // right upper arm
    (18, 20, [1.0, 0.0, 0.0]),  // left forearm
    (19, 21, [-1.0, 0.0, 0.0]), // right forearm
];

/// Leaf joints that rest in line with their parent's bone: the hands continue the forearms.
const ALIGNED_LEAVES: [(usize, usize); 2] = [(20, 18), (21, 19)];

impl Rig {
    /// The names [`FromStr`] accepts.
    pub const NAMES: [&'static str; 3] = ["smpl", "vrm", "mixamo"];

    pub fn name(self) -> &'static str {
        match self {
            Rig::Smpl => "smpl",
            Rig::Vrm => "vrm",
            Rig::Mixamo => "mixamo",
        }
    }

    /// The bone name of each joint, in SMPL joint order.
    pub fn bone_names(self) -> &'static [&'static str; JOINT_COUNT] {
        match self {
            Rig::Smpl => &JOINT_NAMES,
            Rig::Vrm => &VRM_BONES,
            Rig::Mixamo => &MIXAMO_BONES,
        }
    }
}

impl FromStr for Rig {
    type Err = ExportError;
    fn from_str(name: &str) -> Result<Self, ExportError> {
        match name {
            "smpl" => Ok(Rig::Smpl),
            "vrm" => Ok(Rig::Vrm),
            "mixamo" => Ok(Rig::Mixamo),
            other => Err(ExportError::UnknownRig(other.to_string())),
        }
    }
}

/// `motion` on `rig`: bones renamed, and for a standard rig the T-pose rest (see the module
/// documentation). `Rig::Smpl` borrows the motion unchanged. The standard rigs need the 22-joint
/// SMPL skeleton, the only one the model makes.
pub(crate) fn on_rig(motion: &DancerMotion, rig: Rig) -> Result<Cow<'_, DancerMotion>, ExportError> {
    if rig == Rig::Smpl {
        return Ok(Cow::Borrowed(motion));
    }
    let skeleton = &motion.skeleton;
    if skeleton.joint_names != JOINT_NAMES {
        return Err(ExportError::InvalidDance(format!(
            "the {} rig maps the 22 SMPL joints; this skeleton has {} joints named otherwise",
            rig.name(),
            skeleton.joint_count()
        )));
    }
    let corrections = t_pose_corrections(&skeleton.offsets);
    let mut result = motion.clone();
    result.skeleton.joint_names = rig.bone_names().iter().map(|name| name.to_string()).collect();
    for (joint, offset) in result.skeleton.offsets.iter_mut().enumerate() {
        if let Some(parent) = skeleton.parents[joint] {
            *offset = corrections[parent].transpose().apply(*offset);
        }
    }
    let corrections: Vec<Quat> = corrections.iter().map(Mat3::to_quat).collect();
    let inverse = |q: Quat| [-q[0], -q[1], -q[2], q[3]];
    for frame in result.local_rotations.chunks_mut(JOINT_COUNT) {
        for (joint, rotation) in frame.iter_mut().enumerate() {
            let before = skeleton.parents[joint].map_or([0.0, 0.0, 0.0, 1.0], |parent| inverse(corrections[parent]));
            *rotation = normalize_quat(quat_mul(quat_mul(before, *rotation), corrections[joint]));
        }
    }
    Ok(Cow::Owned(result))
}

/// `C_j` per joint: the rotation from the T-pose bone direction to the mocap rest bone (identity
/// for the joints the T-pose leaves as they are).
fn t_pose_corrections(offsets: &[Vec3]) -> Vec<Mat3> {
    let mut corrections = vec![Mat3::IDENTITY; offsets.len()];
    for (joint, child, direction) in T_POSE_BONES {
        corrections[joint] = Mat3::swing(direction, offsets[child]);
    }
    for (leaf, parent) in ALIGNED_LEAVES {
        corrections[leaf] = corrections[parent];
    }
    corrections
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synthetic::synthetic_duet;
    use duodance_motion::body::rest_positions;
    use duodance_motion::kinematics::forward_kinematics;
    use duodance_motion::rotation::{norm, normalized, sub};

    #[test]
    fn the_standard_rigs_rest_in_the_t_pose_with_the_same_bone_lengths() {
        let dance = synthetic_duet(10);
        for rig in [Rig::Vrm, Rig::Mixamo] {
            let posed = on_rig(&dance.lead, rig).unwrap();
            let rest = rest_positions(&posed.skeleton);
            for (joint, child, direction) in T_POSE_BONES {
                let bone = normalized(sub(rest[child], rest[joint])).unwrap();
                assert!(norm(sub(bone, direction)) < 1e-5, "{rig:?} bone {joint}→{child} points {bone:?}");
            }
            for (before, after) in dance.lead.skeleton.offsets.iter().zip(&posed.skeleton.offsets) {
                assert!((norm(*before) - norm(*after)).abs() < 1e-6);
            }
            assert_eq!(posed.skeleton.joint_names[16], rig.bone_names()[16]);
        }
    }

    #[test]
    fn re_posing_the_rest_keeps_every_world_position() {
        let dance = synthetic_duet(40);
        let motion = &dance.follow;
        let posed = on_rig(motion, Rig::Vrm).unwrap();
        let mut largest = 0.0f32;
        for frame in 0..motion.frame_count() {
            let local: Vec<Mat3> = posed.frame_rotations(frame).iter().map(|&q| Mat3::from_quat(q)).collect();
            let pose = forward_kinematics(&posed.skeleton, posed.root_translation[frame], &local);
            for (a, b) in pose.position.iter().zip(motion.frame_positions(frame)) {
                largest = largest.max(norm(sub(*a, *b)));
            }
        }
        assert!(largest < 1e-5, "largest position change {largest} m");
    }

    #[test]
    fn names_parse_and_smpl_is_the_motion_itself() {
        for name in Rig::NAMES {
            assert_eq!(name.parse::<Rig>().unwrap().name(), name);
        }
        assert!("unreal".parse::<Rig>().is_err());
        let dance = synthetic_duet(5);
        assert!(matches!(on_rig(&dance.lead, Rig::Smpl).unwrap(), Cow::Borrowed(_)));
    }

    #[test]
    fn docs_rigs_md_lists_these_bone_maps() {
        let doc = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../../../docs/rigs.md")).unwrap();
        for joint in 0..JOINT_COUNT {
            let row =
                format!("| {joint} | `{}` | `{}` | `{}` |", JOINT_NAMES[joint], VRM_BONES[joint], MIXAMO_BONES[joint]);
            assert!(doc.contains(&row), "docs/rigs.md lacks the row {row}");
        }
    }
}
