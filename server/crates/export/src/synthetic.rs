//! A procedural duet whose positions are `duodance_motion::kinematics::forward_kinematics` of its
//! rotations: lets the encoders, their round-trip tests, the CI sample files and the HTTP layer's
//! tests run without a model or motion-capture data.
//!
//! Two SMPL-ordered skeletons (docs/contracts.md §2; the follow 8 % smaller), swinging legs and
//! arms, a bobbing and twisting torso, and a couple that travels forward while it turns, the two
//! dancers facing each other 0.7 m apart. From 1.5 s on, every 4 s, the lead's left hand and the
//! follow's right hand reach for each other and hold for 1.5 s (wrists 6 cm apart, within the
//! hand-hold distance of `duodance_motion::contact_metrics`), so the exports have hand holds to
//! check; the first 1.5 s have none.

use duodance_motion::kinematics::forward_kinematics;
use duodance_motion::rotation::{
    add, cross, dot, nlerp, norm, normalize_or, quat_from_axis_angle, quat_mul, scale, sub, Mat3, Quat, Vec3,
    QUAT_IDENTITY,
};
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
/// The hand holds repeat with this period, seconds: reach, hold, let go, swing free.
const HOLD_PERIOD_S: f32 = 4.0;
/// Within a period: the reach starts, the hold starts, the hold ends, the hands are free again.
const HOLD_PHASES_S: [f32; 4] = [1.5, 2.0, 3.5, 4.0];
/// Where the held hands meet: this far to the lead's left of the couple's centre and this high
/// above the floor (moving with the couple's bob), metres.
const HOLD_SIDE_M: f32 = 0.2;
const HOLD_HEIGHT_M: f32 = 1.1;
/// Each held wrist stops this far short of the meeting point, towards its own dancer, metres.
const HOLD_GAP_M: f32 = 0.03;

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
            beat_sync: None,
            cleanup: None,
            looped: None,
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
        let (root, mut rotations) = pose(t, dancer, motion.skeleton.offsets[0][1]);
        let weight = hold_weight(t);
        if weight > 0.0 {
            reach_for_the_hold(&motion.skeleton, root, &mut rotations, t, dancer, weight);
        }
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

/// How far the holding arms have gone from their free swing to the hold at time `t` seconds:
/// 0 free, 1 holding, eased in and out between.
fn hold_weight(t: f32) -> f32 {
    let [reach, hold, release, free] = HOLD_PHASES_S;
    let p = t.rem_euclid(HOLD_PERIOD_S);
    let ease = |x: f32| {
        let x = x.clamp(0.0, 1.0);
        x * x * (3.0 - 2.0 * x)
    };
    if p < reach || p >= free {
        0.0
    } else if p < hold {
        ease((p - reach) / (hold - reach))
    } else if p < release {
        1.0
    } else {
        ease((free - p) / (free - release))
    }
}

/// The couple's frame at time `t`, as [`pose`] moves the couple: the centre between the pelvises
/// on the floor, the lead's forward and the lead's left (both horizontal, unit), and the common
/// bob, metres.
fn couple_frame(t: f32) -> (Vec3, Vec3, Vec3, f32) {
    let beat = 2.0 * std::f32::consts::PI * t * TEMPO_BPM / 60.0;
    let couple_yaw = 0.6 * t + 0.5 * (0.4 * t).sin();
    let centre = [0.4 * (0.3 * t).sin(), 0.0, 0.25 * t];
    let forward = [couple_yaw.sin(), 0.0, couple_yaw.cos()];
    let left = [couple_yaw.cos(), 0.0, -couple_yaw.sin()];
    (centre, forward, left, 0.03 * beat.cos() - 0.02)
}

/// Turns the holding arm (the lead's left, the follow's right) from its free swing towards the
/// arm that puts the wrist on the hold point, by `weight`: a two-bone solution with the elbow
/// bent down and out, the upper arm and forearm each turned by the smallest rotation from their
/// free direction, the hand as it was.
fn reach_for_the_hold(skeleton: &Skeleton, root: Vec3, rotations: &mut [Quat], t: f32, dancer: Dancer, weight: f32) {
    let (shoulder, elbow, wrist) = match dancer {
        Dancer::Lead => (16, 18, 20),
        Dancer::Follow => (17, 19, 21),
    };
    let (centre, forward, left, bob) = couple_frame(t);
    let towards_self = if dancer == Dancer::Lead { -HOLD_GAP_M } else { HOLD_GAP_M };
    let target = add(add(centre, scale(left, HOLD_SIDE_M)), [0.0, HOLD_HEIGHT_M + bob, 0.0]);
    let target = add(target, scale(forward, towards_self));

    let local: Vec<Mat3> = rotations.iter().map(|&q| Mat3::from_quat(q)).collect();
    let free = forward_kinematics(skeleton, root, &local);
    let start = free.position[shoulder];
    let (upper, fore) = (norm(skeleton.offsets[elbow]), norm(skeleton.offsets[wrist]));
    let reach = sub(target, start);
    let distance = norm(reach).clamp((upper - fore).abs() + 1e-4, upper + fore - 1e-4);
    let along = normalize_or(reach, forward);
    // The elbow bends towards the pole (down and out), in the plane of the pole and the reach.
    let pole = add([0.0, -1.0, 0.0], scale(left, 0.5));
    let side = normalize_or(sub(pole, scale(along, dot(pole, along))), cross(along, forward));
    let cos = ((upper * upper + distance * distance - fore * fore) / (2.0 * upper * distance)).clamp(-1.0, 1.0);
    let elbow_at = add(start, add(scale(along, upper * cos), scale(side, upper * (1.0 - cos * cos).sqrt())));
    let wrist_at = add(start, scale(along, distance));

    let parent = free.global[skeleton.parents[shoulder].expect("the shoulder has a parent")];
    let upper_global = Mat3::swing(free.global[shoulder].apply(skeleton.offsets[elbow]), sub(elbow_at, start))
        .mul(&free.global[shoulder]);
    let fore_free = upper_global.mul(&local[elbow]);
    let fore_global = Mat3::swing(fore_free.apply(skeleton.offsets[wrist]), sub(wrist_at, elbow_at)).mul(&fore_free);
    let upper_local = parent.transpose().mul(&upper_global);
    let fore_local = upper_global.transpose().mul(&fore_global);
    rotations[shoulder] = nlerp(&local[shoulder], &upper_local, weight).to_quat();
    rotations[elbow] = nlerp(&local[elbow], &fore_local, weight).to_quat();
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
    use duodance_motion::contact_metrics::held_wrists;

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

    #[test]
    fn the_partners_hold_hands_after_the_first_second_and_a_half() {
        let dance = synthetic_duet(300);
        let held: Vec<usize> = (0..300).filter(|&f| !held_wrists(&dance.lead, &dance.follow, f).is_empty()).collect();
        assert!(held.iter().all(|&f| f >= 45), "a hold before 1.5 s: frame {}", held[0]);
        // The lead's left wrist in the follow's right hand for every frame of each hold.
        for f in (60..105).chain(180..225) {
            let pairs = held_wrists(&dance.lead, &dance.follow, f);
            assert!(pairs.contains(&(20, 21)), "frame {f}: held {pairs:?}");
            let gap = norm(sub(dance.lead.frame_positions(f)[20], dance.follow.frame_positions(f)[21]));
            assert!((gap - 2.0 * HOLD_GAP_M).abs() < 0.005, "frame {f}: wrists {gap} m apart");
        }
    }
}
