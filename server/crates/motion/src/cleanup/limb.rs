//! Two-bone inverse kinematics (hip–knee–ankle, shoulder–elbow–wrist) on global rotations.

use crate::rotation::{add, dot, norm, normalized, scale, sub, Mat3};

/// A chain of three joints: `root` (hip, shoulder) turns, `middle` (knee, elbow) bends, `end`
/// (ankle, wrist) is placed.
#[derive(Debug, Clone, Copy)]
pub(super) struct Chain {
    pub root: usize,
    pub middle: usize,
    pub end: usize,
}

/// A middle joint nearer than this to the root–end line is straight: its side is float noise,
/// metres.
const STRAIGHT_M: f32 = 1e-3;
/// The chain never straightens beyond this share of its length: a fully straight chain has no
/// bend direction and pops.
pub(super) const MAX_REACH: f32 = 0.999;

/// The side the chain bends to in a frame (unit): the middle joint's offset from the root–end
/// line, else `fallback` (for a leg, the toes; for an arm, forward).
pub(super) fn bend_direction(positions: &[[f32; 3]], chain: Chain, fallback: [f32; 3]) -> [f32; 3] {
    let (root, middle, end) = (positions[chain.root], positions[chain.middle], positions[chain.end]);
    let axis = normalized(sub(end, root)).unwrap_or([0.0, -1.0, 0.0]);
    let current = sub(middle, root);
    let bend = sub(current, scale(axis, dot(current, axis)));
    let pole = if norm(bend) > STRAIGHT_M { bend } else { fallback };
    normalized(pole).unwrap_or([0.0, 0.0, 1.0])
}

/// Turns the chain's root and middle (their entries of `global`, this frame's global rotations)
/// so that its end reaches `target` as nearly as the chain allows, bending in the plane of root,
/// target and `pole` on the pole's side (so a knee never flips). `positions`: the frame's
/// positions before; the end joint's own global rotation is left to the caller. Returns where
/// the end now is.
pub(super) fn reach(
    offsets: &[[f32; 3]],
    chain: Chain,
    positions: &[[f32; 3]],
    global: &mut [Mat3],
    target: [f32; 3],
    pole: [f32; 3],
) -> [f32; 3] {
    let root = positions[chain.root];
    let upper = norm(offsets[chain.middle]);
    let lower = norm(offsets[chain.end]);
    let to_target = sub(target, root);
    let Some(direction) = normalized(to_target) else { return positions[chain.end] };
    let length = upper + lower;
    let shortest = (upper - lower).abs() * 1.001 + 1e-4;
    let distance = norm(to_target).clamp(shortest, length * MAX_REACH);
    let end_goal = add(root, scale(direction, distance));
    // The middle joint in the plane of root, goal and pole.
    let along = (upper * upper - lower * lower + distance * distance) / (2.0 * distance);
    let height = (upper * upper - along * along).max(0.0).sqrt();
    let side = normalized(sub(pole, scale(direction, dot(pole, direction)))).unwrap_or([0.0, 0.0, 1.0]);
    let middle_goal = add(add(root, scale(direction, along)), scale(side, height));

    let current = sub(positions[chain.middle], root);
    let root_rotation = Mat3::swing(current, sub(middle_goal, root)).mul(&global[chain.root]);
    let middle_local = global[chain.root].transpose().mul(&global[chain.middle]);
    let middle_rotation = root_rotation.mul(&middle_local);
    let lower_now = middle_rotation.apply(offsets[chain.end]);
    global[chain.middle] = Mat3::swing(lower_now, sub(end_goal, middle_goal)).mul(&middle_rotation);
    global[chain.root] = root_rotation;
    add(add(root, root_rotation.apply(offsets[chain.middle])), global[chain.middle].apply(offsets[chain.end]))
}
