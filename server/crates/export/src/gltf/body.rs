//! A simple skinned body so the characters are visible in any viewer: one box per bone, rigidly
//! bound to the bone's parent joint, plus a box past each leaf joint (head, hands, toes).

use duodance_motion::Skeleton;

use crate::math::{self, Vec3};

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
    let mut positions: Vec<Vec3> = Vec::with_capacity(skeleton.joint_count());
    for (joint, offset) in skeleton.offsets.iter().enumerate() {
        let parent = skeleton.parents[joint].map_or([0.0; 3], |p| positions[p]);
        positions.push(math::add(parent, *offset));
    }
    positions
}

/// The body of `skeleton`: `None` if the mesh would need more vertices than `u16` indices
/// address or more joints than `u8` joint indices (neither happens for 22 joints).
pub fn build(skeleton: &Skeleton) -> Option<BodyMesh> {
    let joints = skeleton.joint_count();
    if joints > usize::from(u8::MAX) + 1 {
        return None;
    }
    let rest = rest_positions(skeleton);
    let mut mesh = BodyMesh::default();
    for joint in 0..joints {
        if let Some(parent) = skeleton.parents[joint] {
            mesh.add_box(rest[parent], rest[joint], parent as u8);
        }
        let is_leaf = !skeleton.parents.contains(&Some(joint));
        let bone = skeleton.offsets[joint];
        if is_leaf && math::length(bone) > MIN_BONE_LENGTH_M {
            let tip = math::add(rest[joint], math::scale(math::normalize(bone), LEAF_LENGTH_M));
            mesh.add_box(rest[joint], tip, joint as u8);
        }
    }
    (mesh.positions.len() <= usize::from(u16::MAX) + 1).then_some(mesh)
}

impl BodyMesh {
    /// A box from `from` to `to`, `BONE_THICKNESS_M` wide, bound to `joint`.
    fn add_box(&mut self, from: Vec3, to: Vec3, joint: u8) {
        let along = math::sub(to, from);
        let length = math::length(along);
        if length < MIN_BONE_LENGTH_M {
            return;
        }
        // A right-handed frame (axis, u, v): axis × u = v, u × v = axis, v × axis = u.
        let axis = math::scale(along, 1.0 / length);
        let helper = if axis[1].abs() < 0.9 { [0.0, 1.0, 0.0] } else { [1.0, 0.0, 0.0] };
        let u = math::normalize(math::cross(axis, helper));
        let v = math::cross(axis, u);
        let centre = math::scale(math::add(from, to), 0.5);
        let half = [0.5 * length, 0.5 * BONE_THICKNESS_M, 0.5 * BONE_THICKNESS_M];
        // Each face: (normal, its half extent, tangent s, its half extent, tangent t, …) with s × t = normal.
        let neg = |a: Vec3| math::scale(a, -1.0);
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
            let face_centre = math::add(centre, math::scale(normal, hn));
            // Counter-clockwise seen from outside: (−s −t), (+s −t), (+s +t), (−s +t).
            for (ss, tt) in [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)] {
                let corner = math::add(math::scale(s, ss * hs), math::scale(t, tt * ht));
                self.positions.push(math::add(face_centre, corner));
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
            let winding = math::cross(math::sub(b, a), math::sub(c, a));
            let normal = mesh.normals[usize::from(triangle[0])];
            assert!(math::dot(winding, normal) > 0.0);
            assert!((math::length(normal) - 1.0).abs() < 1e-5);
        }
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
