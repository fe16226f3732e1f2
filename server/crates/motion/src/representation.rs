//! The 262-d per-dancer training representation (InterGen's, docs/contracts.md §2) and its
//! decoding into [`DancerMotion`]: joint positions, local rotations, root translation, contacts.
//!
//! Per dancer and frame: `[0:66]` global positions (m), `[66:132]` velocities (m/frame),
//! `[132:258]` 6D local rotations of joints 1…21, `[258:262]` contacts of joints 7, 10, 8, 11.
//! A pair frame is lead (262) | follow (262).
//!
//! Two rotation conventions meet here. The representation stores **bone** rotations (the
//! data engineer's `skeleton.py`): `B_0` = the facing `R_y(θ)`, `B_j = B_parent · L_j`, and
//! `p_j = p_parent + B_j · offset_j`, so each of a joint's children may turn on its own.
//! [`DancerMotion`] (glTF, BVH) uses **joint** rotations: `p_j = p_parent + G_parent · offset_j`,
//! one rotation per joint for all its children. Decoding turns bones into joints: a joint with one
//! child takes that child's bone rotation; the pelvis and spine3 (three children each) are fitted
//! to their children's positions.

use std::ops::Range;

use crate::canonical::heading;
use crate::dance::{DancerMotion, Skeleton};
use crate::kinematics::forward_kinematics;
use crate::rotation::{add, cross, normalized, sub, Mat3};
use crate::skeleton::{CONTACT_JOINTS, JOINT_COUNT};

pub const DANCER_DIMS: usize = 262;
pub const PAIR_DIMS: usize = 2 * DANCER_DIMS;
pub const POSITIONS: Range<usize> = 0..66;
pub const VELOCITIES: Range<usize> = 66..132;
pub const ROTATIONS_6D: Range<usize> = 132..258;
pub const CONTACTS: Range<usize> = 258..262;
/// A stored contact value above this counts as "foot on the floor" (targets are 0/1).
pub const CONTACT_THRESHOLD: f32 = 0.5;

/// Which positions the decoded joint rotations are made to reproduce. Positions in the result are
/// always forward kinematics of the rotations (the [`crate::Dance`] invariant), so the choice
/// decides whether they follow the model's 6D channel or its position channel where the two
/// disagree (they agree exactly on training data, not necessarily on model output).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum RotationSource {
    /// The bone FK of the 6D channel (root at the predicted pelvis, facing from hips and shoulders).
    SixD,
    /// The predicted positions `[0:66]`: each 6D rotation is swung so its bone points at the
    /// predicted child (twist kept from 6D).
    #[default]
    FitToPositions,
}

/// Why 262-d frames cannot be decoded.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum DecodeError {
    #[error("motion buffer of {len} values is not a whole number of {stride}-value frames")]
    Ragged { len: usize, stride: usize },
    #[error("the skeleton has {0} joints; the representation needs 22")]
    WrongSkeleton(usize),
    #[error("non-finite value in frame {frame}")]
    NonFinite { frame: usize },
}

/// Decodes one dancer from frames of `stride` values (262 for a single dancer, 524 for a pair)
/// starting at `offset` within each frame (0 = lead, 262 = follow in a pair).
pub fn decode_dancer(
    frames: &[f32],
    stride: usize,
    offset: usize,
    skeleton: &Skeleton,
    source: RotationSource,
) -> Result<DancerMotion, DecodeError> {
    if stride < offset + DANCER_DIMS || !frames.len().is_multiple_of(stride) {
        return Err(DecodeError::Ragged { len: frames.len(), stride });
    }
    if skeleton.joint_count() != JOINT_COUNT {
        return Err(DecodeError::WrongSkeleton(skeleton.joint_count()));
    }
    let frame_count = frames.len() / stride;
    let mut motion = DancerMotion {
        skeleton: skeleton.clone(),
        positions: Vec::with_capacity(frame_count * JOINT_COUNT),
        local_rotations: Vec::with_capacity(frame_count * JOINT_COUNT),
        root_translation: Vec::with_capacity(frame_count),
        foot_contacts: Vec::with_capacity(frame_count),
    };
    for (index, frame) in frames.chunks_exact(stride).enumerate() {
        let values = &frame[offset..offset + DANCER_DIMS];
        if values.iter().any(|v| !v.is_finite()) {
            return Err(DecodeError::NonFinite { frame: index });
        }
        let root = [values[0], values[1], values[2]];
        let local = joint_rotations(skeleton, values, source);
        let pose = forward_kinematics(skeleton, root, &local);
        motion.positions.extend_from_slice(&pose.position);
        motion.local_rotations.extend(local.iter().map(Mat3::to_quat));
        motion.root_translation.push(root);
        let contacts = &values[CONTACTS];
        motion.foot_contacts.push(std::array::from_fn(|k| contacts[k] > CONTACT_THRESHOLD));
    }
    Ok(motion)
}

/// Joint-convention local rotations of one frame (see the module doc). Walks the hierarchy
/// top-down: each joint's global rotation starts from its first child's bone rotation and is then
/// turned onto the target positions, and the local rotation is taken relative to the already
/// fitted parent.
fn joint_rotations(skeleton: &Skeleton, values: &[f32], source: RotationSource) -> [Mat3; JOINT_COUNT] {
    let predicted = &values[POSITIONS];
    let six_d = &values[ROTATIONS_6D];
    let offsets = &skeleton.offsets;
    let parent_of = |j: usize| skeleton.parents[j].unwrap_or(0);
    let mut bone = [Mat3::rotation_y(heading(predicted)); JOINT_COUNT];
    for j in 1..JOINT_COUNT {
        bone[j] = bone[parent_of(j)].mul(&Mat3::from_6d(&six_d[6 * (j - 1)..6 * j]));
    }
    let mut target = [[predicted[0], predicted[1], predicted[2]]; JOINT_COUNT];
    for j in 1..JOINT_COUNT {
        target[j] = match source {
            RotationSource::SixD => add(target[parent_of(j)], bone[j].apply(offsets[j])),
            RotationSource::FitToPositions => [predicted[3 * j], predicted[3 * j + 1], predicted[3 * j + 2]],
        };
    }
    let mut global = [Mat3::IDENTITY; JOINT_COUNT];
    let mut local = [Mat3::IDENTITY; JOINT_COUNT];
    // FK positions of the joints fitted so far: bones aim from where the chain really is, so
    // bone-length mismatches do not accumulate down the chain.
    let mut position = target;
    for j in 0..JOINT_COUNT {
        let parent_global = skeleton.parents[j].map_or(Mat3::IDENTITY, |p| global[p]);
        if let Some(p) = skeleton.parents[j] {
            position[j] = add(position[p], parent_global.apply(offsets[j]));
        }
        let children: Vec<usize> = (j + 1..JOINT_COUNT).filter(|&c| skeleton.parents[c] == Some(j)).collect();
        let candidate = children.first().map_or(bone[j], |&c| bone[c]);
        global[j] = match children.as_slice() {
            [] => candidate,
            [child] => {
                let (c, o) = (*child, offsets[*child]);
                Mat3::swing(candidate.apply(o), sub(target[c], position[j])).mul(&candidate)
            }
            // Pelvis (spine1 3 up; hips 1, 2 across) and spine3 (neck 12 up; collars 13, 14 across).
            [first, ..] => {
                let (up, left, right) = if j == 0 { (3, 1, 2) } else { (*first, children[1], children[2]) };
                let rest = (offsets[up], sub(offsets[right], offsets[left]));
                let posed = (sub(target[up], position[j]), sub(target[right], target[left]));
                triad(rest, posed).unwrap_or(candidate)
            }
        };
        local[j] = parent_global.transpose().mul(&global[j]);
    }
    local
}

/// The rotation taking the frame of `(primary, secondary)` in `rest` onto the one in `posed`
/// (primary matched exactly, secondary as well as the primary allows); `None` if degenerate.
fn triad(rest: ([f32; 3], [f32; 3]), posed: ([f32; 3], [f32; 3])) -> Option<Mat3> {
    let frame = |(a, b): ([f32; 3], [f32; 3])| -> Option<Mat3> {
        let e1 = normalized(a)?;
        let e2 = normalized(cross(a, b))?;
        let e3 = cross(e1, e2);
        // Columns e1, e2, e3.
        Some(Mat3([[e1[0], e2[0], e3[0]], [e1[1], e2[1], e3[1]], [e1[2], e2[2], e3[2]]]))
    };
    Some(frame(posed)?.mul(&frame(rest)?.transpose()))
}

/// Encodes a dancer into 262-d frames (the inverse of [`decode_dancer`] for FK-consistent motion),
/// e.g. to constrain generation with a given lead. Bone rotations are the parents' joint
/// rotations (`B_j = G_parent(j)`), the root bone is the facing, and `L_j = B_parent⁻¹ · B_j`.
pub fn encode_dancer(motion: &DancerMotion) -> Vec<f32> {
    let skeleton = &motion.skeleton;
    let joints = skeleton.joint_count();
    let frame_count = motion.frame_count();
    let mut out = vec![0.0f32; frame_count * DANCER_DIMS];
    for (f, values) in out.chunks_exact_mut(DANCER_DIMS).enumerate() {
        for (j, p) in motion.frame_positions(f).iter().enumerate() {
            values[3 * j..3 * j + 3].copy_from_slice(p);
        }
        // Velocities: next minus this; the last frame repeats the previous velocity.
        let (from, to) = match frame_count {
            1 => (0, 0),
            _ if f + 1 == frame_count => (f - 1, f),
            _ => (f, f + 1),
        };
        for j in 0..joints {
            let (a, b) = (motion.frame_positions(from)[j], motion.frame_positions(to)[j]);
            values[VELOCITIES.start + 3 * j..VELOCITIES.start + 3 * j + 3].copy_from_slice(&sub(b, a));
        }
        let local: Vec<Mat3> = motion.frame_rotations(f).iter().map(|&q| Mat3::from_quat(q)).collect();
        let global = forward_kinematics(skeleton, motion.root_translation[f], &local).global;
        let parent_of = |j: usize| skeleton.parents[j].unwrap_or(0);
        let facing = Mat3::rotation_y(heading(&values[POSITIONS]));
        let bone = |j: usize| if j == 0 { facing } else { global[parent_of(j)] };
        for j in 1..joints {
            let relative = bone(parent_of(j)).transpose().mul(&bone(j));
            let start = ROTATIONS_6D.start + 6 * (j - 1);
            values[start..start + 6].copy_from_slice(&relative.to_6d());
        }
        for (k, &contact) in motion.foot_contacts[f].iter().enumerate() {
            values[CONTACTS.start + k] = if contact { 1.0 } else { 0.0 };
        }
    }
    debug_assert_eq!(CONTACT_JOINTS.len(), CONTACTS.len());
    out
}

/// How far decoded (FK) positions are from the positions stored in the frames, metres.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PositionError {
    pub mean_m: f32,
    pub max_m: f32,
}

/// Compares `motion.positions` with the `[0:66]` positions of the frames it was decoded from.
pub fn position_error(motion: &DancerMotion, frames: &[f32], stride: usize, offset: usize) -> PositionError {
    let (mut sum, mut max, mut count) = (0.0f64, 0.0f32, 0usize);
    for (f, frame) in frames.chunks_exact(stride).enumerate() {
        let stored = &frame[offset..offset + 66];
        for (j, p) in motion.frame_positions(f).iter().enumerate() {
            let d = sub(*p, [stored[3 * j], stored[3 * j + 1], stored[3 * j + 2]]);
            let dist = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
            sum += f64::from(dist);
            max = max.max(dist);
            count += 1;
        }
    }
    PositionError { mean_m: (sum / count.max(1) as f64) as f32, max_m: max }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::skeleton::smpl_skeleton;

    /// A plausible skeleton: legs down, spine up, arms out to the sides (left at +X).
    pub(crate) fn test_skeleton() -> Skeleton {
        let offsets = vec![
            [0.0, 0.95, 0.0],
            [0.09, -0.08, 0.0],
            [-0.09, -0.08, 0.0],
            [0.0, 0.12, -0.01],
            [0.0, -0.4, 0.0],
            [0.0, -0.4, 0.0],
            [0.0, 0.13, 0.0],
            [0.0, -0.42, -0.03],
            [0.0, -0.42, -0.03],
            [0.0, 0.05, 0.02],
            [0.0, -0.05, 0.12],
            [0.0, -0.05, 0.12],
            [0.0, 0.2, -0.02],
            [0.08, 0.12, 0.0],
            [-0.08, 0.12, 0.0],
            [0.0, 0.1, 0.04],
            [0.11, 0.03, 0.0],
            [-0.11, 0.03, 0.0],
            [0.26, 0.0, 0.0],
            [-0.26, 0.0, 0.0],
            [0.25, 0.0, 0.0],
            [-0.25, 0.0, 0.0],
        ];
        smpl_skeleton(offsets)
    }

    fn axis_rotation(seed: f32, max_angle: f32) -> Mat3 {
        let axis = normalized([(seed * 1.7).sin(), (seed * 0.9).cos(), (seed * 2.3).sin()]).unwrap();
        let angle = max_angle * (seed * 3.1).sin();
        let q = [
            axis[0] * (angle / 2.0).sin(),
            axis[1] * (angle / 2.0).sin(),
            axis[2] * (angle / 2.0).sin(),
            (angle / 2.0).cos(),
        ];
        Mat3::from_quat(q)
    }

    /// FK-consistent motion with moderate limb rotations. With `free_torso` the pelvis tilts and
    /// the spine twists, so the facing seen from hips and shoulders is no longer the pelvis' own
    /// rotation, which the 6D representation (facing-only root) cannot store.
    fn synthetic_motion(frames: usize, free_torso: bool) -> DancerMotion {
        const TORSO: [usize; 5] = [3, 6, 9, 13, 14];
        let skeleton = test_skeleton();
        let mut motion = DancerMotion {
            skeleton: skeleton.clone(),
            positions: vec![],
            local_rotations: vec![],
            root_translation: vec![],
            foot_contacts: vec![],
        };
        for f in 0..frames {
            let t = f as f32;
            let mut local: Vec<Mat3> = (0..JOINT_COUNT).map(|j| axis_rotation(j as f32 + 0.1 * t, 0.8)).collect();
            let yaw = Mat3::rotation_y(0.05 * t - 1.0);
            local[0] = if free_torso { yaw.mul(&axis_rotation(0.3 * t + 5.0, 0.3)) } else { yaw };
            if !free_torso {
                TORSO.iter().for_each(|&j| local[j] = Mat3::IDENTITY);
            }
            let root = [0.02 * t, 0.95, -0.01 * t];
            let pose = forward_kinematics(&skeleton, root, &local);
            motion.positions.extend_from_slice(&pose.position);
            motion.local_rotations.extend(local.iter().map(Mat3::to_quat));
            motion.root_translation.push(root);
            motion.foot_contacts.push([f % 2 == 0, f % 3 == 0, false, true]);
        }
        motion
    }

    #[test]
    fn encode_then_decode_reproduces_positions_and_contacts() {
        let motion = synthetic_motion(12, false);
        let frames = encode_dancer(&motion);
        assert_eq!(frames.len(), 12 * DANCER_DIMS);
        for source in [RotationSource::SixD, RotationSource::FitToPositions] {
            let decoded = decode_dancer(&frames, DANCER_DIMS, 0, &motion.skeleton, source).unwrap();
            let error = position_error(&decoded, &frames, DANCER_DIMS, 0);
            assert!(error.max_m < 1e-4, "{source:?}: {error:?}");
            assert_eq!(decoded.foot_contacts, motion.foot_contacts);
            assert_eq!(decoded.root_translation, motion.root_translation);
        }
    }

    #[test]
    fn a_free_torso_round_trips_through_bone_rotations() {
        let motion = synthetic_motion(8, true);
        let frames = encode_dancer(&motion);
        for source in [RotationSource::SixD, RotationSource::FitToPositions] {
            let decoded = decode_dancer(&frames, DANCER_DIMS, 0, &motion.skeleton, source).unwrap();
            let error = position_error(&decoded, &frames, DANCER_DIMS, 0);
            assert!(error.max_m < 1e-4, "{source:?}: {error:?}");
        }
    }

    #[test]
    fn fitting_follows_noisy_positions_more_closely_than_six_d() {
        let motion = synthetic_motion(6, false);
        let mut frames = encode_dancer(&motion);
        // Perturb the positions only, as a model whose channels disagree a little would.
        for (i, v) in frames.iter_mut().enumerate() {
            if POSITIONS.contains(&(i % DANCER_DIMS)) && i % DANCER_DIMS >= 3 {
                *v += 0.02 * ((i as f32) * 0.77).sin();
            }
        }
        let skeleton = &motion.skeleton;
        let six_d = decode_dancer(&frames, DANCER_DIMS, 0, skeleton, RotationSource::SixD).unwrap();
        let fitted = decode_dancer(&frames, DANCER_DIMS, 0, skeleton, RotationSource::FitToPositions).unwrap();
        let (a, b) =
            (position_error(&six_d, &frames, DANCER_DIMS, 0), position_error(&fitted, &frames, DANCER_DIMS, 0));
        assert!(b.mean_m < a.mean_m, "fit {b:?} vs 6D {a:?}");
    }

    #[test]
    fn velocities_are_forward_differences_and_the_last_repeats() {
        let motion = synthetic_motion(3, false);
        let frames = encode_dancer(&motion);
        let vel = |f: usize| frames[f * DANCER_DIMS + VELOCITIES.start];
        let x = |f: usize| motion.frame_positions(f)[0][0];
        assert!((vel(0) - (x(1) - x(0))).abs() < 1e-6);
        assert_eq!(vel(2), vel(1));
    }

    #[test]
    fn bad_buffers_are_errors() {
        let skeleton = test_skeleton();
        assert!(matches!(
            decode_dancer(&[0.0; 300], DANCER_DIMS, 0, &skeleton, RotationSource::SixD),
            Err(DecodeError::Ragged { .. })
        ));
        let mut frames = encode_dancer(&synthetic_motion(2, false));
        frames[DANCER_DIMS + 140] = f32::NAN;
        assert_eq!(
            decode_dancer(&frames, DANCER_DIMS, 0, &skeleton, RotationSource::SixD),
            Err(DecodeError::NonFinite { frame: 1 })
        );
    }
}
