//! A simple skinned body so the characters are visible in any viewer: one box per bone, rigidly
//! bound to the bone's parent joint, plus a box past each leaf joint (head, hands). The feet are
//! the flat-bottomed blocks of `duodance_motion::body` (heel to toe joint, and a toe block, both
//! on the ankle), so a foot the clean-up puts on the floor rests on it.

use duodance_motion::body::{self as feet, Sole, FEET, FOOT_WIDTH_M, TOE_BLOCK_HEIGHT_M, TOE_TIP_M};
use duodance_motion::rotation::{add, cross, dot, norm, normalize_or, scale, sub, Vec3};
use duodance_motion::Skeleton;

/// Width and depth of every box, metres.
const BONE_THICKNESS_M: f32 = 0.07;
/// Length of the box beyond a leaf joint (head, hand, toe), metres.
const LEAF_LENGTH_M: f32 = 0.12;
/// Bones shorter than this get no box (a degenerate direction), metres.
const MIN_BONE_LENGTH_M: f32 = 1e-4;

/// Triangle mesh in the bind (rest) pose, every vertex weighted 1.0 to one joint.
#[derive(Default)]
pub struct BodyMesh {
    /// `[vertices]`, metres, rest pose in the character's frame.
    pub positions: Vec<Vec3>,
    /// `[vertices]`, unit face normals (flat shading: 4 vertices per face).
    pub normals: Vec<Vec3>,
    /// `[vertices]`, `JOINTS_0`: the bound joint first, unused slots 0 with weight 0.
    pub joints: Vec<[u8; 4]>,
    /// `[vertices]`, `WEIGHTS_0`: `[1, 0, 0, 0]`.
    pub weights: Vec<[f32; 4]>,
    /// Counter-clockwise triangles, `[triangles × 3]`.
    pub indices: Vec<u16>,
}

/// Rest-pose global positions of the joints: offsets accumulated down the hierarchy.
pub fn rest_positions(skeleton: &Skeleton) -> Vec<Vec3> {
    feet::rest_positions(skeleton)
}

/// The body of `skeleton`: `None` if the mesh would need more vertices than `u16` indices
/// address or more joints than `u8` joint indices (neither happens for 22 joints).
pub fn build(skeleton: &Skeleton) -> Option<BodyMesh> {
    let joints = skeleton.joint_count();
    if joints > usize::from(u8::MAX) + 1 {
        return None;
    }
    let rest = rest_positions(skeleton);
    let foot_of = |toe: usize| FEET.iter().position(|&(_, t)| t == toe).filter(|_| joints > FEET[1].1);
    let mut mesh = BodyMesh::default();
    for joint in 0..joints {
        if let Some(foot) = foot_of(joint) {
            let (ankle, toe) = FEET[foot];
            mesh.add_foot(&feet::sole(&rest, ankle, toe), rest[ankle], rest[toe], ankle as u8);
            continue;
        }
        if let Some(parent) = skeleton.parents[joint] {
            mesh.add_box(rest[parent], rest[joint], parent as u8);
        }
        let is_leaf = !skeleton.parents.contains(&Some(joint));
        let bone = skeleton.offsets[joint];
        if is_leaf && norm(bone) > MIN_BONE_LENGTH_M {
            let tip = add(rest[joint], scale(normalize_or(bone, [0.0, 1.0, 0.0]), LEAF_LENGTH_M));
            mesh.add_box(rest[joint], tip, joint as u8);
        }
    }
    (mesh.positions.len() <= usize::from(u16::MAX) + 1).then_some(mesh)
}

impl BodyMesh {
    /// A box from `from` to `to`, `BONE_THICKNESS_M` wide, bound to `joint`.
    fn add_box(&mut self, from: Vec3, to: Vec3, joint: u8) {
        let along = sub(to, from);
        let length = norm(along);
        if length < MIN_BONE_LENGTH_M {
            return;
        }
        let axis = scale(along, 1.0 / length);
        let helper = if axis[1].abs() < 0.9 { [0.0, 1.0, 0.0] } else { [1.0, 0.0, 0.0] };
        let u = normalize_or(cross(axis, helper), [1.0, 0.0, 0.0]);
        let centre = scale(add(from, to), 0.5);
        self.add_cuboid(centre, axis, u, [0.5 * length, 0.5 * BONE_THICKNESS_M, 0.5 * BONE_THICKNESS_M], joint);
    }

    /// The two blocks of a foot (see `duodance_motion::body`), heel to toe joint and toe joint to
    /// tip, both on the sole's plane and bound to the ankle.
    fn add_foot(&mut self, sole: &Sole, ankle: Vec3, toe: Vec3, ankle_joint: u8) {
        let forward = sole.forward;
        let heel = add(ankle, scale(add(sole.corners[0], sole.corners[1]), 0.5));
        // The sole's plane is the toe joint's height, so the toe block starts at the joint itself.
        let heel_to_toe = dot(sub(toe, heel), forward).max(MIN_BONE_LENGTH_M);
        // (where the block's bottom starts, its length along the foot, its height)
        for (start, length, height) in
            [(heel, heel_to_toe, sole.ankle_block_height), (toe, TOE_TIP_M, TOE_BLOCK_HEIGHT_M)]
        {
            let centre = add(add(start, scale(forward, 0.5 * length)), [0.0, 0.5 * height, 0.0]);
            let half = [0.5 * length, 0.5 * height, 0.5 * FOOT_WIDTH_M];
            self.add_cuboid(centre, forward, [0.0, 1.0, 0.0], half, ankle_joint);
        }
    }

    /// A box centred on `centre` with unit axes `axis`, `u` (perpendicular to it) and
    /// `axis × u`, half extents `half` along them, bound to `joint`.
    fn add_cuboid(&mut self, centre: Vec3, axis: Vec3, u: Vec3, half: [f32; 3], joint: u8) {
        // A right-handed frame (axis, u, v): axis × u = v, u × v = axis, v × axis = u.
        let v = cross(axis, u);
        // Each face: (normal, its half extent, tangent s, its half extent, tangent t, …) with s × t = normal.
        let neg = |a: Vec3| scale(a, -1.0);
        let faces = [
            (axis, half[0], u, half[1], v, half[2]),
            (neg(axis), half[0], v, half[2], u, half[1]),
            (u, half[1], v, half[2], axis, half[0]),
            (neg(u), half[1], axis, half[0], v, half[2]),
            (v, half[2], axis, half[0], u, half[1]),
            (neg(v), half[2], u, half[1], axis, half[0]),
        ];
        for (normal, hn, s, hs, t, ht) in faces {
            let first = self.positions.len() as u16;
            let face_centre = add(centre, scale(normal, hn));
            // Counter-clockwise seen from outside: (−s −t), (+s −t), (+s +t), (−s +t).
            for (ss, tt) in [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)] {
                let corner = add(scale(s, ss * hs), scale(t, tt * ht));
                self.positions.push(add(face_centre, corner));
                self.normals.push(normal);
                self.joints.push([joint, 0, 0, 0]);
                self.weights.push([1.0, 0.0, 0.0, 0.0]);
            }
            self.indices.extend([first, first + 1, first + 2, first, first + 2, first + 3]);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synthetic::adult_skeleton;

    #[test]
    fn faces_wind_counter_clockwise_around_their_outward_normals() {
        let mesh = build(&adult_skeleton(1.0)).expect("22 joints fit");
        assert!(!mesh.indices.is_empty());
        for triangle in mesh.indices.chunks(3) {
            let [a, b, c] = [0, 1, 2].map(|k| mesh.positions[usize::from(triangle[k])]);
            let winding = cross(sub(b, a), sub(c, a));
            let normal = mesh.normals[usize::from(triangle[0])];
            assert!(dot(winding, normal) > 0.0);
            assert!((norm(normal) - 1.0).abs() < 1e-5);
        }
    }

    #[test]
    fn the_feet_are_the_lowest_part_and_flat_on_the_toe_joints_plane() {
        // So a foot the clean-up puts flat with its toe joint at y = 0 rests on the floor.
        let skeleton = adult_skeleton(1.0);
        let mesh = build(&skeleton).expect("22 joints fit");
        let toe_height = rest_positions(&skeleton)[10][1];
        let lowest = mesh.positions.iter().map(|p| p[1]).fold(f32::INFINITY, f32::min);
        assert!((lowest - toe_height).abs() < 1e-5, "lowest vertex {lowest} m, toe joint {toe_height} m");
        let on_the_sole = mesh.positions.iter().filter(|p| (p[1] - toe_height).abs() < 1e-5).count();
        // Two blocks per foot, four bottom corners each, on three faces each.
        assert_eq!(on_the_sole, 2 * 2 * 4 * 3);
    }

    #[test]
    fn every_bone_has_a_box_and_leaves_get_an_extra_one() {
        let skeleton = adult_skeleton(1.0);
        let mesh = build(&skeleton).expect("22 joints fit");
        // 21 bones + 5 leaves (head, 2 toes, 2 wrists), 24 vertices per box.
        assert_eq!(mesh.positions.len(), (21 + 5) * 24);
        let head_top = mesh.positions.iter().map(|p| p[1]).fold(f32::NEG_INFINITY, f32::max);
        let head = rest_positions(&skeleton)[15][1];
        assert!(head_top > head + 0.1, "head box reaches {head_top} m, head joint at {head} m");
    }
}
