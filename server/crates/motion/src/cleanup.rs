//! Contact clean-up of a generated dancer: feet on the floor and locked while planted, the legs
//! solved by two-bone IK so the pelvis and the upper body keep their motion (after Kovar,
//! Schreiner and Gleicher, "Footskate cleanup for motion capture editing", SCA 2002, without
//! moving the root).
//!
//! Per leg (hip → knee → ankle → toe joint):
//! 1. **Footplants** are runs of frames where the model marks the ankle or toe in contact, or
//!    either is lower than InterGen's contact heights ([`CONTACT_HEIGHT_M`]), and the toe moves
//!    slower than [`PLANT_MAX_SPEED_M_S`] horizontally (a flagged foot that moves fast is a
//!    misprediction, not a plant), at least [`MIN_PLANT_FRAMES`] long.
//! 2. Each plant gets **one ankle target**: the mean horizontal position of the ankle over the
//!    plant, at no less than the ankle's flat-foot height (its rest height above the toe joint).
//! 3. Outside plants the target is the ankle itself, raised to that height where it sinks, and
//!    smoothed over ±[`SMOOTHING_RADIUS`] frames (the sampler's jitter out, landings kept in time);
//!    [`BLEND_FRAMES`] frames either side of a plant blend from it to the plant's target
//!    (smoothstep), so constraints switching on and off do not pop.
//! 4. **Two-bone IK** places the knee in the plane of hip, target and the model's own knee (no
//!    knee flips: the bend keeps its side); a target out of reach is met as nearly as the leg
//!    allows. The foot keeps its orientation, turned only as far as lifts the toe to the floor.
//!
//! Units: metres, Y up, floor y = 0; `DancerMotion`'s rotations rotate their children (glTF).

use crate::contact_metrics::CONTACT_HEIGHT_M;
use crate::dance::DancerMotion;
use crate::kinematics::forward_kinematics;
use crate::rotation::{add, norm, normalized, scale, sub, Mat3};

/// A planted toe moves slower than this horizontally, m/s. Real plants slide at a median of
/// 0.14–0.20 m/s under the InterGen contact rule, whose own bound is 0.95 m/s; a little above that
/// also catches the hurried plants of a sampled dance, while a swinging foot is faster still.
pub const PLANT_MAX_SPEED_M_S: f32 = 1.2;
/// Shortest footplant, frames (0.1 s at 30 fps): a single flagged frame is noise.
pub const MIN_PLANT_FRAMES: usize = 3;
/// Frames either side of a plant over which the leg blends between free and locked.
pub const BLEND_FRAMES: usize = 5;
/// Half-width of the smoothing of the free ankle targets, frames. Without it the locks' starts
/// and ends add acceleration (+4% over the raw demo dance); at 2 the cleaned dance is smoother
/// than the raw one (−1%), at the price of rounding the turns of fast swings by up to 3 cm.
pub const SMOOTHING_RADIUS: usize = 2;
/// A knee nearer than this to the hip–ankle line is straight: its side is float noise, so the
/// bend goes towards the toes, metres.
const STRAIGHT_KNEE_M: f32 = 1e-3;
/// The IK never straightens a leg beyond this share of its length: a fully straight knee has no
/// bend direction and pops.
const MAX_REACH: f32 = 0.999;

/// The joints of one leg in SMPL order, and the contact flags (`DancerMotion::foot_contacts`
/// columns) of its ankle and toe.
#[derive(Debug, Clone, Copy)]
struct Leg {
    hip: usize,
    knee: usize,
    ankle: usize,
    toe: usize,
    ankle_flag: usize,
    toe_flag: usize,
}

const LEGS: [Leg; 2] = [
    Leg { hip: 1, knee: 4, ankle: 7, toe: 10, ankle_flag: 0, toe_flag: 1 },
    Leg { hip: 2, knee: 5, ankle: 8, toe: 11, ankle_flag: 2, toe_flag: 3 },
];

/// What the clean-up did to one dancer.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct CleanupReport {
    /// Leg-frames held by a footplant (both legs counted).
    pub locked_leg_frames: usize,
    /// Footplants found (both legs).
    pub plants: usize,
    /// Leg-frames whose raw ankle or toe joint was under the floor.
    pub floor_lifts: usize,
}

/// The clean-up of a duet, as the dance documents record it.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Cleanup {
    /// `None` when the lead was given with the request: it comes back exactly as it was sent.
    pub lead: Option<CleanupReport>,
    pub follow: CleanupReport,
}

/// Cleans the generated dancers of `dance` (the lead too unless it was given) and records it in
/// `dance.generation.cleanup`. The first `kept_frames` frames stay as they are (a continued
/// dance's prefix, given with the request).
pub fn clean(dance: &mut crate::Dance, lead_given: bool, kept_frames: usize) {
    let fps = dance.fps;
    let lead = (!lead_given).then(|| clean_dancer(&mut dance.lead, fps, kept_frames));
    let follow = clean_dancer(&mut dance.follow, fps, kept_frames);
    dance.generation.cleanup = Some(Cleanup { lead, follow });
}

/// Cleans `motion` in place (rotations of hips, knees and ankles, then every position by forward
/// kinematics) and reports what changed. `fps`: frames per second of the motion; frames before
/// `kept_frames` are left as they are, and a plant they end in stays where they leave the foot.
pub fn clean_dancer(motion: &mut DancerMotion, fps: f32, kept_frames: usize) -> CleanupReport {
    let frames = motion.frame_count();
    let joints = motion.skeleton.joint_count();
    let mut report = CleanupReport::default();
    if frames == 0 || joints <= LEGS[1].toe {
        return report;
    }
    let rest = rest_positions(motion);
    let mut globals: Vec<Vec<Mat3>> = (0..frames)
        .map(|f| {
            let local: Vec<Mat3> = motion.frame_rotations(f).iter().map(|&q| Mat3::from_quat(q)).collect();
            forward_kinematics(&motion.skeleton, motion.root_translation[f], &local).global
        })
        .collect();
    for leg in LEGS {
        let flat_ankle_height = (rest[leg.ankle][1] - rest[leg.toe][1]).max(0.0);
        let planted: Vec<_> = footplants(motion, leg, fps)
            .into_iter()
            .filter(|plant| plant.end > kept_frames)
            .map(|plant| plant.start.max(kept_frames)..plant.end)
            .collect();
        let targets = ankle_targets(motion, leg, &planted, flat_ankle_height, kept_frames);
        report.plants += planted.len();
        report.locked_leg_frames += planted.iter().map(|run| run.len()).sum::<usize>();
        for (f, target) in targets.into_iter().enumerate().skip(kept_frames) {
            let positions = motion.frame_positions(f).to_vec();
            if solve_leg(&motion.skeleton.offsets, leg, &positions, &mut globals[f], target) {
                report.floor_lifts += 1;
            }
        }
    }
    // Local rotations back from the globals, then positions by forward kinematics.
    for (f, global) in globals.iter().enumerate() {
        for j in 1..joints {
            let parent = motion.skeleton.parents[j].unwrap_or(0);
            let local = global[parent].transpose().mul(&global[j]);
            motion.local_rotations[f * joints + j] = local.to_quat();
        }
        let local: Vec<Mat3> = motion.frame_rotations(f).iter().map(|&q| Mat3::from_quat(q)).collect();
        let pose = forward_kinematics(&motion.skeleton, motion.root_translation[f], &local);
        motion.positions[f * joints..(f + 1) * joints].copy_from_slice(&pose.position);
    }
    report
}

/// Joint positions of the rest pose (identity rotations, the root at its rest offset).
fn rest_positions(motion: &DancerMotion) -> Vec<[f32; 3]> {
    let joints = motion.skeleton.joint_count();
    forward_kinematics(&motion.skeleton, motion.skeleton.offsets[0], &vec![Mat3::IDENTITY; joints]).position
}

/// The leg's footplants: frame ranges, each at least [`MIN_PLANT_FRAMES`] long.
fn footplants(motion: &DancerMotion, leg: Leg, fps: f32) -> Vec<std::ops::Range<usize>> {
    let frames = motion.frame_count();
    let joints = motion.skeleton.joint_count();
    let toe = |f: usize| motion.positions[f * joints + leg.toe];
    let horizontal_speed = |f: usize| {
        let (a, b) = if f + 1 < frames { (toe(f), toe(f + 1)) } else { (toe(f.saturating_sub(1)), toe(f)) };
        ((b[0] - a[0]).powi(2) + (b[2] - a[2]).powi(2)).sqrt() * fps
    };
    let low = |f: usize| {
        let at = |j: usize| motion.positions[f * joints + j][1];
        at(leg.ankle) < CONTACT_HEIGHT_M[0] || at(leg.toe) < CONTACT_HEIGHT_M[1]
    };
    let planted: Vec<bool> = (0..frames)
        .map(|f| {
            let flags = motion.foot_contacts[f];
            (flags[leg.ankle_flag] || flags[leg.toe_flag] || low(f)) && horizontal_speed(f) < PLANT_MAX_SPEED_M_S
        })
        .collect();
    let mut runs = Vec::new();
    let mut start = None;
    for f in 0..=frames {
        match (start, planted.get(f).copied().unwrap_or(false)) {
            (None, true) => start = Some(f),
            (Some(s), false) => {
                if f - s >= MIN_PLANT_FRAMES {
                    runs.push(s..f);
                }
                start = None;
            }
            _ => {}
        }
    }
    runs
}

/// The ankle's target in every frame: locked during plants, raised to the floor elsewhere,
/// blended between the two near each plant.
fn ankle_targets(
    motion: &DancerMotion,
    leg: Leg,
    plants: &[std::ops::Range<usize>],
    flat_ankle_height: f32,
    kept_frames: usize,
) -> Vec<[f32; 3]> {
    let joints = motion.skeleton.joint_count();
    let ankle = |f: usize| motion.positions[f * joints + leg.ankle];
    let free = |f: usize| {
        let mut p = ankle(f);
        p[1] = p[1].max(flat_ankle_height);
        p
    };
    let free_path: Vec<[f32; 3]> = (0..motion.frame_count()).map(free).collect();
    let mut targets = smoothed(&free_path);
    // (distance to the nearest plant, its anchor) per frame.
    let mut nearest: Vec<Option<(usize, [f32; 3])>> = vec![None; targets.len()];
    for plant in plants {
        let n = plant.len() as f32;
        let mean = plant.clone().map(ankle).fold([0.0; 3], add);
        let anchor = if plant.start == kept_frames && kept_frames > 0 {
            ankle(kept_frames - 1) // a plant at the first cleaned frame: the foot stays where the kept frames leave it
        } else {
            [mean[0] / n, (mean[1] / n).max(flat_ankle_height), mean[2] / n]
        };
        let from = plant.start.saturating_sub(BLEND_FRAMES);
        let to = (plant.end + BLEND_FRAMES).min(targets.len());
        for f in from..to {
            let distance = if f < plant.start {
                plant.start - f
            } else if f >= plant.end {
                f + 1 - plant.end
            } else {
                0
            };
            if nearest[f].is_none_or(|(d, _)| distance < d) {
                nearest[f] = Some((distance, anchor));
            }
        }
    }
    for (f, near) in nearest.into_iter().enumerate() {
        if let Some((distance, anchor)) = near {
            let x = 1.0 - distance as f32 / (BLEND_FRAMES + 1) as f32;
            let w = x * x * (3.0 - 2.0 * x);
            let free = targets[f];
            targets[f] = add(scale(anchor, w), scale(free, 1.0 - w));
        }
    }
    targets
}

/// `path` filtered by a centred triangle of [`SMOOTHING_RADIUS`] frames (weights 1, 2, 3, 2, 1 at
/// radius 2), narrowed near the ends so it stays centred (the first and last frames are kept):
/// takes the sampler's frame-to-frame jitter out of the feet without shifting when they land,
/// and leaves a held anchor as it is.
fn smoothed(path: &[[f32; 3]]) -> Vec<[f32; 3]> {
    let n = path.len();
    (0..n)
        .map(|f| {
            let radius = SMOOTHING_RADIUS.min(f).min(n - 1 - f);
            let (mut sum, mut weight) = ([0.0f32; 3], 0.0f32);
            for i in f - radius..=f + radius {
                let w = (radius + 1 - i.abs_diff(f)) as f32;
                sum = add(sum, scale(path[i], w));
                weight += w;
            }
            scale(sum, 1.0 / weight)
        })
        .collect()
}

/// Two-bone IK of one leg in one frame: turns the hip and knee so the ankle reaches `target` (as
/// nearly as the leg allows), keeps the foot's orientation unless its toe would be under the
/// floor. Updates `global` (this frame's global rotations); `positions` are the frame's
/// positions before. Returns whether the toe had to be lifted.
fn solve_leg(offsets: &[[f32; 3]], leg: Leg, positions: &[[f32; 3]], global: &mut [Mat3], target: [f32; 3]) -> bool {
    let hip = positions[leg.hip];
    let knee = positions[leg.knee];
    let toe_now = sub(positions[leg.toe], positions[leg.ankle]);
    let ankle_moves = norm(sub(target, positions[leg.ankle])) >= 1e-5;
    if !ankle_moves && positions[leg.toe][1] >= 0.0 {
        return false; // already there: a free leg above the floor keeps its exact pose
    }
    let thigh = norm(offsets[leg.knee]);
    let shin = norm(offsets[leg.ankle]);
    let foot_rotation = global[leg.ankle];

    if ankle_moves {
        let to_target = sub(target, hip);
        let reach = norm(to_target).clamp((thigh - shin).abs() * 1.001 + 1e-4, (thigh + shin) * MAX_REACH);
        let Some(direction) = normalized(to_target) else { return false };
        let ankle_goal = add(hip, scale(direction, reach));
        // The knee in the plane of hip, goal and the current knee, on the current knee's side.
        let along = (thigh * thigh - shin * shin + reach * reach) / (2.0 * reach);
        let height = (thigh * thigh - along * along).max(0.0).sqrt();
        let current = sub(knee, hip);
        let across = |v: [f32; 3], axis: [f32; 3]| sub(v, scale(axis, crate::rotation::dot(v, axis)));
        // The side the leg bends to now (off its own hip–ankle line), else, for a straight leg,
        // towards the toes; then square to the new hip–target line.
        let own_axis = normalized(sub(positions[leg.ankle], hip)).unwrap_or(direction);
        let own_bend = across(current, own_axis);
        let pole = if norm(own_bend) > STRAIGHT_KNEE_M { own_bend } else { toe_now };
        let side = normalized(across(pole, direction)).unwrap_or([0.0, 0.0, 1.0]);
        let knee_goal = add(add(hip, scale(direction, along)), scale(side, height));

        let hip_rotation = Mat3::swing(current, sub(knee_goal, hip)).mul(&global[leg.hip]);
        let knee_local = global[leg.hip].transpose().mul(&global[leg.knee]);
        let knee_rotation = hip_rotation.mul(&knee_local);
        let shin_now = knee_rotation.apply(offsets[leg.ankle]);
        let knee_rotation = Mat3::swing(shin_now, sub(ankle_goal, knee_goal)).mul(&knee_rotation);
        global[leg.hip] = hip_rotation;
        global[leg.knee] = knee_rotation;
    }
    // The foot as it was, unless that puts the toe under the floor: then the smallest turn about
    // the ankle that brings it up to y = 0.
    let ankle = add(add(hip, global[leg.hip].apply(offsets[leg.knee])), global[leg.knee].apply(offsets[leg.ankle]));
    let toe_vector = foot_rotation.apply(offsets[leg.toe]);
    let mut lifted = false;
    global[leg.ankle] = foot_rotation;
    if ankle[1] + toe_vector[1] < 0.0 {
        let length = norm(toe_vector);
        let rise = (-ankle[1]).clamp(-length, length);
        let flat = (toe_vector[0].powi(2) + toe_vector[2].powi(2)).sqrt();
        let spread = (length * length - rise * rise).max(0.0).sqrt();
        let lifted_vector = if flat > 1e-6 {
            [toe_vector[0] * spread / flat, rise, toe_vector[2] * spread / flat]
        } else {
            [spread, rise, 0.0]
        };
        global[leg.ankle] = Mat3::swing(toe_vector, lifted_vector).mul(&foot_rotation);
        lifted = true;
    }
    // Joints below the toe (none in SMPL) and the toe's own rotation follow the ankle's change.
    let turn = global[leg.ankle].mul(&foot_rotation.transpose());
    global[leg.toe] = turn.mul(&global[leg.toe]);
    lifted || positions[leg.ankle][1] < 0.0
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::skeleton::{smpl_skeleton, JOINT_COUNT};

    /// A dancer standing in the rest pose of a 1 m-leg skeleton, its pelvis on a path `root(f)`,
    /// its left leg turned by `left_hip(f)` about the hip; contacts from `contact(f)`.
    fn dancer(
        frames: usize,
        root: impl Fn(usize) -> [f32; 3],
        left_hip: impl Fn(usize) -> Mat3,
        contact: impl Fn(usize) -> bool,
    ) -> DancerMotion {
        let mut offsets = vec![[0.0; 3]; JOINT_COUNT];
        offsets[0] = [0.0, 0.95, 0.0];
        offsets[1] = [0.08, -0.05, 0.0];
        offsets[2] = [-0.08, -0.05, 0.0];
        offsets[4] = [0.0, -0.42, 0.0];
        offsets[5] = [0.0, -0.42, 0.0];
        offsets[7] = [0.0, -0.42, 0.0];
        offsets[8] = [0.0, -0.42, 0.0];
        offsets[10] = [0.0, -0.06, 0.12];
        offsets[11] = [0.0, -0.06, 0.12];
        let skeleton = smpl_skeleton(offsets);
        let mut motion = DancerMotion {
            skeleton,
            positions: Vec::new(),
            local_rotations: Vec::new(),
            root_translation: Vec::new(),
            foot_contacts: Vec::new(),
        };
        for f in 0..frames {
            let mut local = vec![Mat3::IDENTITY; JOINT_COUNT];
            local[1] = left_hip(f);
            let pose = forward_kinematics(&motion.skeleton, root(f), &local);
            motion.positions.extend(pose.position);
            motion.local_rotations.extend(local.iter().map(Mat3::to_quat));
            motion.root_translation.push(root(f));
            motion.foot_contacts.push([contact(f); 4]);
        }
        motion
    }

    fn joint(motion: &DancerMotion, f: usize, j: usize) -> [f32; 3] {
        motion.positions[f * JOINT_COUNT + j]
    }

    #[test]
    fn a_sinking_planted_foot_is_lifted_to_the_floor_and_held_still() {
        // The pelvis sinks 8 cm and drifts 6 cm forward over a plant: the raw feet go under the
        // floor and slide with it.
        let frames = 20;
        let mut motion =
            dancer(frames, |f| [0.0, 0.95 - 0.004 * f as f32, 0.003 * f as f32], |_| Mat3::IDENTITY, |_| true);
        let raw = motion.clone();
        assert!(joint(&raw, 19, 10)[1] < -0.05, "the raw toe sinks");
        let report = clean_dancer(&mut motion, 30.0, 0);
        assert_eq!(report.plants, 2);
        for f in 0..frames {
            for toe in [10, 11] {
                assert!(joint(&motion, f, toe)[1] >= -1e-4, "frame {f}: toe {:?}", joint(&motion, f, toe));
            }
            // The upper body keeps its motion.
            assert_eq!(joint(&motion, f, 0), joint(&raw, f, 0));
        }
        // Locked: the ankle does not move over the plant (beyond what reach allows).
        let first = joint(&motion, 0, 7);
        let last = joint(&motion, frames - 1, 7);
        let slide = ((last[0] - first[0]).powi(2) + (last[2] - first[2]).powi(2)).sqrt();
        assert!(slide < 0.01, "the locked ankle slid {slide} m");
    }

    #[test]
    fn a_swinging_foot_follows_its_path_and_the_bend_keeps_its_side() {
        // The left leg swings in front, its foot off the floor, no contact: nothing to lock. Its
        // ankle follows its own (smoothed) path; its knee bends towards the toes, never back.
        let swing = |f: usize| Mat3::swing([0.0, -1.0, 0.0], [0.0, -1.0, 0.5 + 0.4 * (f as f32 * 0.3).sin().powi(2)]);
        let mut motion = dancer(30, |_| [0.0, 0.95, 0.0], swing, |_| false);
        let raw = motion.clone();
        let report = clean_dancer(&mut motion, 30.0, 0);
        // The standing right foot is one plant (low and still), the swinging left foot none.
        assert_eq!(report.plants, 1);
        for f in 0..30 {
            let ankle_moved = norm(sub(joint(&motion, f, 7), joint(&raw, f, 7)));
            // The smoothing rounds a swing this fast (a 0.35 s period) by up to 3 cm at its turns.
            assert!(ankle_moved < 0.03, "frame {f}: the swinging ankle moved {ankle_moved} m");
            let (hip, knee, ankle) = (joint(&motion, f, 1), joint(&motion, f, 4), joint(&motion, f, 7));
            let toes = sub(joint(&motion, f, 10), ankle);
            let bend = sub(knee, add(hip, scale(sub(ankle, hip), 0.5)));
            assert!(crate::rotation::dot(bend, toes) >= 0.0, "frame {f}: the knee bends backwards");
            for j in [5, 8, 11] {
                let moved = norm(sub(joint(&motion, f, j), joint(&raw, f, j)));
                assert!(moved < 1e-4, "frame {f}: the standing leg's joint {j} moved {moved} m");
            }
        }
    }

    #[test]
    fn a_flagged_foot_that_moves_fast_is_not_locked() {
        // Flagged in contact but sliding at 1.5 m/s: a misprediction, not a plant.
        let mut motion = dancer(20, |f| [0.05 * f as f32, 0.95, 0.0], |_| Mat3::IDENTITY, |_| true);
        assert_eq!(clean_dancer(&mut motion, 30.0, 0).plants, 0);
    }
}
