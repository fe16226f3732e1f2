//! A procedural duet whose positions are `duodance_motion::kinematics::forward_kinematics` of its
//! rotations: lets the encoders, their round-trip tests, the CI sample files and the HTTP layer's
//! tests run without a model or motion-capture data.
//!
//! Two SMPL-ordered skeletons (docs/contracts.md §2; the follow 8 % smaller), swinging legs and
//! arms, a bobbing and twisting torso, and a couple that travels forward while it turns, the two
//! dancers facing each other 0.7 m apart.

use duodance_motion::kinematics::forward_kinematics;
use duodance_motion::rotation::Mat3;
use duodance_motion::rotation::{add, quat_from_axis_angle, quat_mul, scale, Quat, Vec3, QUAT_IDENTITY};
use duodance_motion::skeleton::smpl_skeleton;
use duodance_motion::{Dance, DancerMotion, GenerationInfo, MusicInfo, Skeleton};

use crate::Dancer;

/// Rest offsets of an adult of about 1.7 m in SMPL's T-pose, metres, Y-up, facing +Z, left = +X
/// (rounded from the SMPL neutral body; `[0]` puts the pelvis 0.93 m above the floor).
const ADULT_OFFSETS: [Vec3; 22] = [
    [0.0, 0.93, 0.0],
    [0.06, -0.09, 0.0],
    [-0.06, -0.09, 0.0],
    [0.0, 0.11, -0.02],
    [0.04, -0.38, 0.0],
    [-0.04, -0.38, 0.0],
    [0.0, 0.13, 0.01],
    [-0.01, -0.40, -0.04],
    [0.01, -0.40, -0.04],
    [0.0, 0.05, 0.0],
    [0.03, -0.06, 0.12],
    [-0.03, -0.06, 0.12],
    [0.0, 0.21, -0.03],
    [0.08, 0.12, -0.01],
    [-0.08, 0.12, -0.01],
    [0.0, 0.09, 0.05],
    [0.11, 0.03, -0.02],
    [-0.11, 0.03, -0.02],
    [0.26, 0.0, -0.02],
    [-0.26, 0.0, -0.02],
    [0.25, 0.01, 0.0],
    [-0.25, 0.01, 0.0],
];

/// Tempo of the imaginary music, beats per minute: the bob and the steps follow it.
const TEMPO_BPM: f32 = 120.0;
/// Distance between the two pelvises, metres.
const PARTNER_DISTANCE_M: f32 = 0.7;
/// An ankle or toe lower than this above the floor counts as in contact, metres.
const CONTACT_HEIGHT_M: f32 = 0.05;

/// A duet of `frames` frames at 30 fps. Deterministic: the same `frames` gives the same dance.
pub fn synthetic_duet(frames: usize) -> Dance {
    let fps = 30.0;
    let duration_s = frames as f32 / fps;
    let beat_s = 60.0 / TEMPO_BPM;
    let beats_s = (0..).map(|i| i as f32 * beat_s).take_while(|&b| b < duration_s).collect();
    Dance {
        fps,
        lead: dancer_motion(frames, fps, 1.0, Dancer::Lead),
        follow: dancer_motion(frames, fps, 0.92, Dancer::Follow),
        music: MusicInfo { tempo_bpm: TEMPO_BPM, beats_s, duration_s },
        generation: GenerationInfo {
            model: "synthetic".into(),
            model_version: env!("CARGO_PKG_VERSION").into(),
            seed: 0,
            steps: 0,
            eta: 0.0,
            guidance: 0.0,
            early_guidance: None,
            cleanup: None,
        },
        warnings: vec!["procedural test motion, not generated from music".into()],
    }
}

/// The SMPL skeleton of an adult of about 1.7 m, scaled uniformly by `factor`.
pub fn adult_skeleton(factor: f32) -> Skeleton {
    smpl_skeleton(ADULT_OFFSETS.iter().map(|&o| scale(o, factor)).collect())
}

fn dancer_motion(frames: usize, fps: f32, body_scale: f32, dancer: Dancer) -> DancerMotion {
    let skeleton = adult_skeleton(body_scale);
    let joints = skeleton.joint_count();
    let mut motion = DancerMotion {
        positions: Vec::with_capacity(frames * joints),
        local_rotations: Vec::with_capacity(frames * joints),
        root_translation: Vec::with_capacity(frames),
        foot_contacts: Vec::with_capacity(frames),
        skeleton,
    };
    for frame in 0..frames {
        let t = frame as f32 / fps;
        let (root, rotations) = pose(t, dancer, motion.skeleton.offsets[0][1]);
        let local: Vec<Mat3> = rotations.iter().map(|&q| Mat3::from_quat(q)).collect();
        let positions = forward_kinematics(&motion.skeleton, root, &local).position;
        let low = |joint: usize| positions[joint][1] < CONTACT_HEIGHT_M;
        motion.foot_contacts.push([low(7), low(10), low(8), low(11)]);
        motion.root_translation.push(root);
        motion.positions.extend_from_slice(&positions);
        motion.local_rotations.extend_from_slice(&rotations);
    }
    motion
}

/// Root translation and the 22 local rotations at time `t` seconds.
fn pose(t: f32, dancer: Dancer, pelvis_height: f32) -> (Vec3, Vec<Quat>) {
    use std::f32::consts::{FRAC_PI_2, PI};
    const X: Vec3 = [1.0, 0.0, 0.0];
    const Y: Vec3 = [0.0, 1.0, 0.0];
    const Z: Vec3 = [0.0, 0.0, 1.0];
    let beat = 2.0 * PI * t * TEMPO_BPM / 60.0; // one radian-cycle per beat
    let step = beat / 2.0; // a step every two beats
    let phase = if dancer == Dancer::Lead { 0.0 } else { PI };
    // The couple turns (yaw ψ) while its centre travels forward and sways sideways.
    let couple_yaw = 0.6 * t + 0.5 * (0.4 * t).sin();
    let centre = [0.4 * (0.3 * t).sin(), 0.0, 0.25 * t];
    let facing = if dancer == Dancer::Lead { couple_yaw } else { couple_yaw + PI };
    let forward = [facing.sin(), 0.0, facing.cos()];
    let bob = 0.03 * beat.cos() - 0.02;
    let root = add(add(centre, scale(forward, -0.5 * PARTNER_DISTANCE_M)), [0.0, pelvis_height + bob, 0.0]);
    let about = quat_from_axis_angle;
    let mut rotations = vec![QUAT_IDENTITY; 22];
    rotations[0] = quat_mul(about(Y, facing), about(Z, 0.08 * step.sin()));
    let swing = (step + phase).sin();
    rotations[1] = about(X, -0.45 * swing); // left hip
    rotations[2] = about(X, 0.45 * swing); // right hip
    rotations[4] = about(X, 0.5 * (1.0 + swing)); // left knee bends backwards
    rotations[5] = about(X, 0.5 * (1.0 - swing));
    rotations[7] = about(X, -0.2 * swing);
    rotations[8] = about(X, 0.2 * swing);
    rotations[3] = about(Y, 0.25 * (step + phase).cos());
    rotations[6] = about(X, 0.1 * beat.sin());
    rotations[9] = about(Y, -0.15 * (step + phase).cos());
    rotations[15] = quat_mul(about(Y, 0.3 * (0.7 * t).sin()), about(X, 0.1));
    // Arms come down from the T-pose (about ±Z) and swing forward and back.
    let arm_swing = 0.5 * (step + phase + FRAC_PI_2).sin();
    rotations[16] = quat_mul(about(Z, -1.1), about(Y, -arm_swing));
    rotations[17] = quat_mul(about(Z, 1.1), about(Y, -arm_swing));
    rotations[18] = about(Y, -0.6 - 0.3 * beat.sin());
    rotations[19] = about(Y, 0.6 + 0.3 * beat.sin());
    rotations[20] = about(X, 0.3 * beat.cos());
    rotations[21] = about(X, -0.3 * beat.cos());
    (root, rotations)
}

#[cfg(test)]
mod tests {
    use super::*;
    use duodance_motion::rotation::{dot, norm, sub};

    #[test]
    fn the_rest_pose_stands_on_the_floor_facing_plus_z() {
        let skeleton = adult_skeleton(1.0);
        let positions = forward_kinematics(&skeleton, skeleton.offsets[0], &[Mat3::IDENTITY; 22]).position;
        let lowest = positions.iter().map(|p| p[1]).fold(f32::INFINITY, f32::min);
        assert!(lowest.abs() < 0.01, "feet at {lowest} m");
        assert!(positions[1][0] > 0.0, "left hip must be at +X");
        assert!(positions[10][2] > positions[7][2], "toes point to +Z");
        assert!(positions[15][1] > 1.5 && positions[15][1] < 1.8, "head at {} m", positions[15][1]);
    }

    #[test]
    fn the_partners_face_each_other_and_travel() {
        let dance = synthetic_duet(90);
        let lead = dance.lead.frame_positions(0);
        let follow = dance.follow.frame_positions(0);
        let gap = norm(sub(lead[0], follow[0]));
        assert!((gap - PARTNER_DISTANCE_M).abs() < 0.05, "pelvises {gap} m apart");
        // The lead's toes (ankle → foot is +Z at rest) point at the follow.
        let lead_forward = sub(lead[10], lead[7]);
        assert!(dot(lead_forward, sub(follow[0], lead[0])) > 0.0);
        let travelled = norm(sub(dance.lead.root_translation[89], dance.lead.root_translation[0]));
        assert!(travelled > 0.3, "travelled {travelled} m in 3 s");
        assert!(dance.lead.foot_contacts.iter().any(|c| c.iter().any(|&x| x)));
    }
}
