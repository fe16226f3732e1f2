//! The duet on the characters' proportions, and its rotations on their bones.
//!
//! **Resizing.** Each dancer becomes a dancer of SMPL topology whose bones have the character's
//! lengths. A character's rest may differ from our mocap rest (an A-pose, bent knees): for each
//! chain joint `j` with one child, `S_j` is the smallest rotation turning the character's rest
//! bone (joint → child, in our frame) into the source's rest bone; leaves take their parent's,
//! the branching pelvis and upper chest none. The resized rest offsets are `S_parent · (character
//! bone)`, so the resized skeleton rests in the source's rest directions and every source
//! rotation means the same pose on it. A joint the character lacks follows its parent (its global
//! rotation is its parent's, its children keep theirs).
//!
//! Heights are scaled per dancer by the ratio of hip heights above the toe joints (character /
//! source); the couple's travel and spacing by the mean of the two ratios, so both move on one
//! floor plan. The floor of the resized duet is at the toe joints' rest height (y = 0), as the
//! clean-up and the measures model a sole ([`duodance_motion::body`]).
//!
//! **Holds.** Where the source's wrists hold (within [`HOLD_CARRIED_WITHIN`] of the measures'
//! hand-hold distance), the
//! resized arms reach (two-bone IK, wrists keeping their world rotation) so that the wrists are
//! as far apart, and in the same direction, as in the source, meeting half-way; ramped in and out
//! over [`HOLD_RAMP_FRAMES`]. Then [`duodance_motion::cleanup::clean`] pushes the bodies apart at
//! their new sizes, keeps those holds and plants the feet on the floor.
//!
//! **Bones.** A bone's rest rotation in the scene is `B` (its bind pose). In frame `t`, with `G`
//! the resized joint's global rotation, the bone's world rotation is `F · G · S · F⁻¹ · B`, and
//! its local rotation that over its parent node's world rotation at `t` (nodes that are no
//! humanoid bone keep their rest rotation under their parent). So the character's joints are
//! where the resized duet's are, in the scene's frame.

use duodance_motion::body::{lowest_corners, soles, Sole, FEET};
use duodance_motion::cleanup::clean;
use duodance_motion::contact_metrics::{wrists_within, HAND_HOLD_DISTANCE_M};
use duodance_motion::kinematics::forward_kinematics;
use duodance_motion::rotation::{add, dot, norm, normalized, scale, sub, Mat3, Quat, Vec3};
use duodance_motion::skeleton::{smpl_skeleton, JOINT_COUNT, PARENTS};
use duodance_motion::{Dance, DancerMotion};

use super::Character;
use crate::error::ExportError;

/// Frames over which a carried hold ramps in and out.
pub const HOLD_RAMP_FRAMES: usize = 6;

/// Wrists nearer than this many hand-hold distances in the source keep their distance and
/// direction: the clean-up keeps holds within the same reach, and a hand about to take or leave
/// its partner's keeps its approach.
pub const HOLD_CARRIED_WITHIN: f32 = 2.0;

/// Chain joints and their one child: the bones `S` aligns.
const CHAINS: [(usize, usize); 15] = [
    (1, 4),
    (2, 5),
    (4, 7),
    (5, 8),
    (7, 10),
    (8, 11),
    (3, 6),
    (6, 9),
    (12, 15),
    (13, 16),
    (14, 17),
    (16, 18),
    (17, 19),
    (18, 20),
    (19, 21),
];
/// Leaves: they keep their parent's alignment.
const LEAVES: [usize; 5] = [10, 11, 15, 20, 21];
/// Joints that may be missing and then follow their parent (toes are placed instead).
const FOLLOWERS: [usize; 6] = [3, 6, 9, 12, 13, 14];
/// The arms, shoulder → elbow → wrist.
const ARMS: [[usize; 3]; 2] = [[16, 18, 20], [17, 19, 21]];

/// The duet retargeted onto two characters.
#[derive(Debug, Clone)]
pub struct Retargeted {
    /// The duet on the characters' skeletons (SMPL topology, their bone lengths), cleaned; its
    /// floor (y = 0) is at the toe joints' rest height.
    pub dance: Dance,
    /// How high each character's toe joints rest above its floor (lead, follow), metres: the GLB
    /// shows `dance` raised by it, so that the characters' soles, not their toe joints, touch
    /// the floor.
    pub toe_heights_m: [f32; 2],
    /// `S_j` of each dancer (lead, follow).
    pub(super) swings: [[Mat3; JOINT_COUNT]; 2],
}

/// The nearest SMPL ancestor of `joint` that has a node.
pub(super) fn present_parent(nodes: &[Option<usize>; JOINT_COUNT], joint: usize) -> Option<usize> {
    let mut parent = usize::try_from(PARENTS[joint]).ok()?;
    while nodes[parent].is_none() {
        parent = usize::try_from(PARENTS[parent]).ok()?;
    }
    Some(parent)
}

/// The duet of `dance` on `lead` and `follow` (see the module documentation).
pub fn retarget(dance: &Dance, lead: &Character, follow: &Character) -> Result<Retargeted, ExportError> {
    let characters = [lead, follow];
    let sources = [&dance.lead, &dance.follow];
    for source in sources {
        if source.skeleton.joint_names.len() != JOINT_COUNT
            || source.skeleton.parents != smpl_skeleton(vec![[0.0; 3]; JOINT_COUNT]).parents
        {
            return Err(ExportError::InvalidDance("characters need the 22-joint SMPL skeleton".into()));
        }
    }
    let swings = [0, 1].map(|side| swings(characters[side], &sources[side].skeleton.offsets));
    let offsets = [0, 1].map(|side| resized_offsets(characters[side], &swings[side]));
    let ratios = [0, 1].map(|side| {
        let rest = duodance_motion::body::rest_positions(&sources[side].skeleton);
        let source_hips = rest[0][1] - 0.5 * (rest[10][1] + rest[11][1]);
        offsets[side][0][1] / source_hips.max(1e-3)
    });
    let travel = 0.5 * (ratios[0] + ratios[1]);
    let mut resized = dance.clone();
    for (side, motion) in [&mut resized.lead, &mut resized.follow].into_iter().enumerate() {
        let follows: Vec<usize> =
            FOLLOWERS.iter().copied().filter(|&j| characters[side].bones.nodes[j].is_none()).collect();
        *motion = resize(sources[side], offsets[side].clone(), ratios[side], travel, &follows);
        settle(sources[side], motion);
    }
    carry_holds(dance, &mut resized);
    clean(&mut resized, false, 0);
    let toe_heights_m = characters.map(|c| c.toe_level - c.floor);
    Ok(Retargeted { dance: resized, toe_heights_m, swings })
}

/// `S_j` per joint (see the module documentation).
fn swings(character: &Character, source_offsets: &[Vec3]) -> [Mat3; JOINT_COUNT] {
    let source_rest = {
        let mut rest = [[0.0f32; 3]; JOINT_COUNT];
        for j in 0..JOINT_COUNT {
            rest[j] = match usize::try_from(PARENTS[j]) {
                Ok(p) => add(rest[p], source_offsets[j]),
                Err(_) => source_offsets[j],
            };
        }
        rest
    };
    let nodes = &character.bones.nodes;
    let mut swings = [Mat3::IDENTITY; JOINT_COUNT];
    for (joint, child) in CHAINS {
        if nodes[joint].is_some() && nodes[child].is_some() {
            let own = sub(character.rest[child], character.rest[joint]);
            swings[joint] = Mat3::swing(own, sub(source_rest[child], source_rest[joint]));
        }
    }
    for leaf in LEAVES {
        swings[leaf] = swings[PARENTS[leaf] as usize];
    }
    swings
}

/// Rest offsets of the resized skeleton: `S_parent · (character bone)`, the root at the
/// character's hips with the toe joints at y = 0.
fn resized_offsets(character: &Character, swings: &[Mat3; JOINT_COUNT]) -> Vec<Vec3> {
    let rest = character.rest.map(|p| [p[0], p[1] - character.toe_level, p[2]]);
    (0..JOINT_COUNT)
        .map(|j| match usize::try_from(PARENTS[j]) {
            Ok(p) => swings[p].apply(sub(rest[j], rest[p])),
            Err(_) => rest[0],
        })
        .collect()
}

/// Per frame, the global rotation of every joint.
fn globals(motion: &DancerMotion, frame: usize) -> Vec<Mat3> {
    let local: Vec<Mat3> = motion.frame_rotations(frame).iter().map(|&q| Mat3::from_quat(q)).collect();
    forward_kinematics(&motion.skeleton, motion.root_translation[frame], &local).global
}

/// Sets frame `frame` of `motion` from global rotations: local rotations, then positions.
fn set_frame(motion: &mut DancerMotion, frame: usize, global: &[Mat3]) {
    let joints = motion.skeleton.joint_count();
    for j in 0..joints {
        let local = match motion.skeleton.parents[j] {
            Some(p) => global[p].transpose().mul(&global[j]),
            None => global[j],
        };
        motion.local_rotations[frame * joints + j] = local.to_quat();
    }
    let local: Vec<Mat3> = motion.frame_rotations(frame).iter().map(|&q| Mat3::from_quat(q)).collect();
    let pose = forward_kinematics(&motion.skeleton, motion.root_translation[frame], &local);
    motion.positions[frame * joints..(frame + 1) * joints].copy_from_slice(&pose.position);
}

/// `source` on a skeleton with `offsets`: heights × `ratio`, travel × `travel`, the joints
/// `follows` turned with their parents.
fn resize(source: &DancerMotion, offsets: Vec<Vec3>, ratio: f32, travel: f32, follows: &[usize]) -> DancerMotion {
    let frames = source.frame_count();
    let mut motion = DancerMotion {
        skeleton: smpl_skeleton(offsets),
        positions: vec![[0.0; 3]; frames * JOINT_COUNT],
        local_rotations: source.local_rotations.clone(),
        root_translation: source
            .root_translation
            .iter()
            .map(|r| [r[0] * travel, r[1] * ratio, r[2] * travel])
            .collect(),
        foot_contacts: source.foot_contacts.clone(),
    };
    for frame in 0..frames {
        let mut global = globals(source, frame);
        for &j in follows {
            global[j] = global[PARENTS[j] as usize];
        }
        set_frame(&mut motion, frame, &global);
    }
    motion
}

/// Frames over which the settling of planted soles is averaged, either side.
const SETTLE_RADIUS: usize = 5;
/// A source sole this near the floor, on a foot flagged in contact, is planted, metres.
const PLANTED_SOLE_M: f32 = 0.02;

/// The lowest sole corner of each foot of `motion` in `frame` (left, right), metres.
fn sole_heights(motion: &DancerMotion, soles: &[Sole; 2], frame: usize) -> [f32; 2] {
    let global = globals(motion, frame);
    [0, 1].map(|side| {
        let ankle = FEET[side].0;
        let (heel, tip) = lowest_corners(&soles[side], motion.frame_positions(frame)[ankle], &global[ankle]);
        heel.min(tip)
    })
}

/// Moves `resized` up or down so that where a foot of `source` is planted (flagged in contact,
/// its sole within [`PLANTED_SOLE_M`] of the floor) the resized sole is on the floor: a bone
/// proportion other than the source's puts a scaled pelvis height over feet a little higher or
/// lower. The shift is the planted soles' mean height, interpolated between plants and averaged
/// over ±[`SETTLE_RADIUS`] frames so the body never jumps.
fn settle(source: &DancerMotion, resized: &mut DancerMotion) {
    let frames = resized.frame_count();
    let (source_soles, resized_soles) = (soles(&source.skeleton), soles(&resized.skeleton));
    let wanted: Vec<Option<f32>> = (0..frames)
        .map(|f| {
            let before = sole_heights(source, &source_soles, f);
            let after = sole_heights(resized, &resized_soles, f);
            let contacts = source.foot_contacts[f];
            let planted: Vec<f32> = (0..2)
                .filter(|&side| (contacts[2 * side] || contacts[2 * side + 1]) && before[side] <= PLANTED_SOLE_M)
                .map(|side| -after[side])
                .collect();
            (!planted.is_empty()).then(|| planted.iter().sum::<f32>() / planted.len() as f32)
        })
        .collect();
    let known: Vec<usize> = (0..frames).filter(|&f| wanted[f].is_some()).collect();
    if known.is_empty() {
        return;
    }
    let filled: Vec<f32> = (0..frames)
        .map(|f| {
            let after = known.partition_point(|&k| k < f);
            match (after.checked_sub(1).map(|i| known[i]), known.get(after).copied()) {
                (_, Some(k)) if k == f => wanted[f].unwrap(),
                (Some(a), Some(b)) => {
                    let t = (f - a) as f32 / (b - a) as f32;
                    wanted[a].unwrap() * (1.0 - t) + wanted[b].unwrap() * t
                }
                (Some(a), None) => wanted[a].unwrap(),
                (None, Some(b)) => wanted[b].unwrap(),
                (None, None) => 0.0,
            }
        })
        .collect();
    let joints = resized.skeleton.joint_count();
    for f in 0..frames {
        let window = f.saturating_sub(SETTLE_RADIUS)..(f + SETTLE_RADIUS + 1).min(frames);
        let shift = filled[window.clone()].iter().sum::<f32>() / window.len() as f32;
        resized.root_translation[f][1] += shift;
        for p in &mut resized.positions[f * joints..(f + 1) * joints] {
            p[1] += shift;
        }
    }
}

/// One carried hold in one frame: lead wrist, follow wrist, the source's vector from the lead's
/// wrist to the follow's (metres), and how much of it to carry (0…1).
#[derive(Debug, Clone, Copy)]
struct Hold {
    lead: usize,
    follow: usize,
    between: Vec3,
    weight: f32,
}

/// The source's holds per frame, each wrist in one hold at most (the nearest pair first).
fn source_holds(source: &Dance) -> Vec<Vec<Hold>> {
    let frames = source.frame_count();
    let exact: Vec<Vec<Hold>> = (0..frames)
        .map(|f| {
            let wrist = |m: &DancerMotion, j: usize| m.frame_positions(f)[j];
            let mut pairs: Vec<Hold> =
                wrists_within(&source.lead, &source.follow, f, HOLD_CARRIED_WITHIN * HAND_HOLD_DISTANCE_M)
                    .into_iter()
                    .map(|(lead, follow)| Hold {
                        lead,
                        follow,
                        between: sub(wrist(&source.follow, follow), wrist(&source.lead, lead)),
                        weight: 1.0,
                    })
                    .collect();
            pairs.sort_by(|a, b| norm(a.between).total_cmp(&norm(b.between)));
            let mut kept: Vec<Hold> = Vec::new();
            for pair in pairs {
                if kept.iter().all(|k| k.lead != pair.lead && k.follow != pair.follow) {
                    kept.push(pair);
                }
            }
            kept
        })
        .collect();
    (0..frames)
        .map(|f| {
            if !exact[f].is_empty() {
                return exact[f].clone();
            }
            let near = (1..=HOLD_RAMP_FRAMES).find_map(|d| {
                let before = f.checked_sub(d).filter(|&g| !exact[g].is_empty());
                let after = Some(f + d).filter(|&g| g < frames && !exact[g].is_empty());
                before.or(after).map(|g| (g, d))
            });
            near.map_or_else(Vec::new, |(g, d)| {
                let weight = 1.0 - d as f32 / (HOLD_RAMP_FRAMES + 1) as f32;
                exact[g].iter().map(|h| Hold { weight, ..*h }).collect()
            })
        })
        .collect()
}

/// The source's holds carried onto the resized duet (see the module documentation).
fn carry_holds(source: &Dance, resized: &mut Dance) {
    let holds = source_holds(source);
    for (frame, holds) in holds.iter().enumerate() {
        if holds.is_empty() {
            continue;
        }
        let mut lead_global = globals(&resized.lead, frame);
        let mut follow_global = globals(&resized.follow, frame);
        for hold in holds {
            let arm = |wrist: usize| ARMS[usize::from(wrist == 21)];
            let (lead_arm, follow_arm) = (arm(hold.lead), arm(hold.follow));
            let lead_wrist = resized.lead.frame_positions(frame)[hold.lead];
            let follow_wrist = resized.follow.frame_positions(frame)[hold.follow];
            let middle = scale(add(lead_wrist, follow_wrist), 0.5);
            let blend = |from: Vec3, to: Vec3| add(from, scale(sub(to, from), hold.weight));
            // Meet half-way; in a full hold the follow then reaches where the lead got to, and
            // the lead where the follow got to (an arm too short for half-way takes the rest).
            let half = scale(hold.between, 0.5);
            let lead_target = blend(lead_wrist, sub(middle, half));
            let reached = reach(&resized.lead, frame, &mut lead_global, lead_arm, lead_target);
            let full = hold.weight >= 1.0;
            let follow_target = if full { add(reached, hold.between) } else { blend(follow_wrist, add(middle, half)) };
            let reached = reach(&resized.follow, frame, &mut follow_global, follow_arm, follow_target);
            if full {
                reach(&resized.lead, frame, &mut lead_global, lead_arm, sub(reached, hold.between));
            }
        }
        set_frame(&mut resized.lead, frame, &lead_global);
        set_frame(&mut resized.follow, frame, &follow_global);
    }
}

/// Two-bone IK of `arm` (shoulder, elbow, wrist) in `frame`: turns the shoulder and elbow (their
/// entries of `global`) so that the wrist reaches `target` as nearly as the arm allows, the elbow
/// bending on its side; the wrist keeps its world rotation. Returns where the wrist is now.
fn reach(motion: &DancerMotion, frame: usize, global: &mut [Mat3], arm: [usize; 3], target: Vec3) -> Vec3 {
    let offsets = &motion.skeleton.offsets;
    let [root, middle, end] = arm;
    let local: Vec<Mat3> = {
        let mut local: Vec<Mat3> = vec![Mat3::IDENTITY; JOINT_COUNT];
        for j in 0..JOINT_COUNT {
            local[j] = match motion.skeleton.parents[j] {
                Some(p) => global[p].transpose().mul(&global[j]),
                None => global[j],
            };
        }
        local
    };
    let positions = forward_kinematics(&motion.skeleton, motion.root_translation[frame], &local).position;
    let wrist_rotation = global[end];
    let shoulder = positions[root];
    let (upper, lower) = (norm(offsets[middle]), norm(offsets[end]));
    let Some(direction) = normalized(sub(target, shoulder)) else { return positions[end] };
    let distance = norm(sub(target, shoulder)).clamp((upper - lower).abs() * 1.001 + 1e-4, (upper + lower) * 0.999);
    let goal = add(shoulder, scale(direction, distance));
    let bend = {
        let current = sub(positions[middle], shoulder);
        let axis = normalized(sub(positions[end], shoulder)).unwrap_or(direction);
        let side = sub(current, scale(axis, dot(current, axis)));
        let side = if norm(side) > 1e-3 { side } else { [0.0, -1.0, 0.0] };
        let side = sub(side, scale(direction, dot(side, direction)));
        normalized(side).unwrap_or([0.0, 0.0, 1.0])
    };
    let along = (upper * upper - lower * lower + distance * distance) / (2.0 * distance);
    let height = (upper * upper - along * along).max(0.0).sqrt();
    let elbow_goal = add(add(shoulder, scale(direction, along)), scale(bend, height));
    let root_rotation = Mat3::swing(sub(positions[middle], shoulder), sub(elbow_goal, shoulder)).mul(&global[root]);
    let middle_rotation = root_rotation.mul(&global[root].transpose().mul(&global[middle]));
    let lower_now = middle_rotation.apply(offsets[end]);
    global[middle] = Mat3::swing(lower_now, sub(goal, elbow_goal)).mul(&middle_rotation);
    global[root] = root_rotation;
    global[end] = wrist_rotation;
    add(add(shoulder, root_rotation.apply(offsets[middle])), global[middle].apply(offsets[end]))
}

/// The animation of one character: per frame, the local rotation of each humanoid bone node
/// (`(node, rotations)`), and the hips node's local translation.
pub(super) struct NodeTracks {
    pub rotations: Vec<(usize, Vec<Quat>)>,
    pub hips: (usize, Vec<Vec3>),
}

/// The bones of `character` following `motion` (its resized dancer) with alignment `swings`.
pub(super) fn node_tracks(character: &Character, motion: &DancerMotion, swings: &[Mat3; JOINT_COUNT]) -> NodeTracks {
    let hierarchy = &character.hierarchy;
    let nodes = &character.bones.nodes;
    let count = hierarchy.parents.len();
    let mut joint_of = vec![None; count];
    for (joint, node) in nodes.iter().enumerate() {
        if let Some(n) = node {
            joint_of[*n] = Some(joint);
        }
    }
    let facing = character.facing;
    let unturn = facing.transpose();
    let hips = nodes[0].expect("hips are required");
    let driven: Vec<usize> = hierarchy.order.iter().copied().filter(|&n| joint_of[n].is_some()).collect();
    let mut rotations: Vec<(usize, Vec<Quat>)> = driven.iter().map(|&n| (n, Vec::new())).collect();
    let mut translations = Vec::new();
    let mut world = vec![Mat3::IDENTITY; count];
    for frame in 0..motion.frame_count() {
        let global = globals(motion, frame);
        for &n in &hierarchy.order {
            let parent = hierarchy.parents[n].map_or(Mat3::IDENTITY, |p| world[p]);
            world[n] = match joint_of[n] {
                Some(j) => facing.mul(&global[j]).mul(&swings[j]).mul(&unturn).mul(&hierarchy.world[n].rotation),
                None => parent.mul(&hierarchy.rest_rotation[n]),
            };
        }
        for (n, track) in rotations.iter_mut() {
            let parent = hierarchy.parents[*n].map_or(Mat3::IDENTITY, |p| world[p]);
            track.push(parent.transpose().mul(&world[*n]).to_quat());
        }
        let pelvis = motion.root_translation[frame];
        let target = facing.apply([pelvis[0], pelvis[1] + character.toe_level, pelvis[2]]);
        let local = match hierarchy.parents[hips] {
            Some(p) => {
                let parent = &hierarchy.world[p];
                scale(parent.rotation.transpose().apply(sub(target, parent.position)), 1.0 / parent.scale)
            }
            None => target,
        };
        translations.push(local);
    }
    NodeTracks { rotations, hips: (hips, translations) }
}
