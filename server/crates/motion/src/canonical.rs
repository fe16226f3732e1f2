//! Heading and the canonical transform of a pair frame (docs/contracts.md §3), and the planar
//! rigid transforms (rotation about +Y, translation in x–z) that relate stitched windows.

use crate::dance::DancerMotion;
use crate::representation::{DANCER_DIMS, POSITIONS, VELOCITIES};
use crate::rotation::{sub, Mat3};
use crate::skeleton::{JOINT_COUNT, LEFT_HIP, LEFT_SHOULDER, RIGHT_HIP, RIGHT_SHOULDER};

/// `p ↦ R_y(angle) · p + (tx, 0, tz)`: a yaw and a floor translation. Heights are never changed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanarTransform {
    /// Radians about +Y (see [`Mat3::rotation_y`]).
    pub angle: f32,
    /// Translation applied after the rotation, metres.
    pub tx: f32,
    pub tz: f32,
}

impl PlanarTransform {
    pub const IDENTITY: PlanarTransform = PlanarTransform { angle: 0.0, tx: 0.0, tz: 0.0 };

    /// `C_f` of docs/contracts.md §3: moves `root` to x = z = 0 and turns `heading` to +Z.
    pub fn canonical(root: [f32; 3], heading: f32) -> Self {
        let rotated = rotate_xz(-heading, root[0], root[2]);
        PlanarTransform { angle: -heading, tx: -rotated.0, tz: -rotated.1 }
    }

    /// The canonical transform of a frame whose first 262 values are the lead's (a pair frame or
    /// a lead-only frame), from the lead's pelvis and heading.
    pub fn canonical_of_frame(frame: &[f32]) -> Self {
        let lead = &frame[POSITIONS];
        Self::canonical([lead[0], lead[1], lead[2]], heading(lead))
    }

    pub fn apply_point(&self, p: [f32; 3]) -> [f32; 3] {
        let (x, z) = rotate_xz(self.angle, p[0], p[2]);
        [x + self.tx, p[1], z + self.tz]
    }

    /// Directions and velocities: rotated, not translated.
    pub fn apply_vector(&self, v: [f32; 3]) -> [f32; 3] {
        let (x, z) = rotate_xz(self.angle, v[0], v[2]);
        [x, v[1], z]
    }

    /// `self ∘ inner`: first `inner`, then `self`.
    pub fn compose(&self, inner: &PlanarTransform) -> PlanarTransform {
        let (x, z) = rotate_xz(self.angle, inner.tx, inner.tz);
        PlanarTransform { angle: self.angle + inner.angle, tx: x + self.tx, tz: z + self.tz }
    }

    pub fn inverse(&self) -> PlanarTransform {
        let (x, z) = rotate_xz(-self.angle, self.tx, self.tz);
        PlanarTransform { angle: -self.angle, tx: -x, tz: -z }
    }

    /// Transforms motion in place: any buffer of whole 262-value dancer frames (pair frames of
    /// 524 are two of them). Positions are rotated and translated, velocities rotated; local
    /// rotations and contacts do not depend on the world frame.
    pub fn apply_to_frames(&self, values: &mut [f32]) {
        debug_assert_eq!(values.len() % DANCER_DIMS, 0);
        for dancer in values.chunks_exact_mut(DANCER_DIMS) {
            for joint in dancer[POSITIONS].chunks_exact_mut(3) {
                let p = self.apply_point([joint[0], joint[1], joint[2]]);
                joint.copy_from_slice(&p);
            }
            for joint in dancer[VELOCITIES].chunks_exact_mut(3) {
                let v = self.apply_vector([joint[0], joint[1], joint[2]]);
                joint.copy_from_slice(&v);
            }
        }
    }

    /// The rotation part as a matrix.
    pub fn rotation(&self) -> Mat3 {
        Mat3::rotation_y(self.angle)
    }

    /// Moves a decoded dancer: its positions and root translation, and its root's rotation
    /// turned by the yaw (the other local rotations are relative to their parents), so its
    /// positions stay the forward kinematics of its rotations.
    pub fn apply_to_motion(&self, motion: &mut DancerMotion) {
        let joints = motion.skeleton.joint_count();
        let turn = self.rotation();
        for p in motion.positions.iter_mut().chain(motion.root_translation.iter_mut()) {
            *p = self.apply_point(*p);
        }
        for root in motion.local_rotations.iter_mut().step_by(joints.max(1)) {
            *root = turn.mul(&Mat3::from_quat(*root)).to_quat();
        }
    }
}

/// `R_y(a)` on `(x, z)`: `(x cos a + z sin a, −x sin a + z cos a)`.
fn rotate_xz(angle: f32, x: f32, z: f32) -> (f32, f32) {
    let (s, c) = angle.sin_cos();
    (x * c + z * s, -x * s + z * c)
}

/// Facing angle θ of one dancer from its 22 joint positions (66 values): `across` = right minus
/// left hip plus right minus left shoulder, flattened; `forward = up × across`;
/// `θ = atan2(forward.x, forward.z)`, so a dancer facing +Z has θ = 0. A degenerate pose (hips
/// and shoulders on one vertical line) gives θ = 0 instead of NaN.
pub fn heading(positions: &[f32]) -> f32 {
    debug_assert_eq!(positions.len(), 3 * JOINT_COUNT);
    let joint = |j: usize| [positions[3 * j], positions[3 * j + 1], positions[3 * j + 2]];
    let hips = sub(joint(RIGHT_HIP), joint(LEFT_HIP));
    let shoulders = sub(joint(RIGHT_SHOULDER), joint(LEFT_SHOULDER));
    let (across_x, across_z) = (hips[0] + shoulders[0], hips[2] + shoulders[2]);
    // forward = (across.z, 0, −across.x); atan2 does not need it normalised.
    let (forward_x, forward_z) = (across_z, -across_x);
    if forward_x == 0.0 && forward_z == 0.0 {
        return 0.0;
    }
    forward_x.atan2(forward_z)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kinematics::forward_kinematics;
    use crate::rotation::quat_from_axis_angle;
    use crate::skeleton::smpl_skeleton;

    #[test]
    fn a_moved_dancer_is_still_the_forward_kinematics_of_its_rotations() {
        let offsets = (0..JOINT_COUNT).map(|j| [0.02 * j as f32, if j == 0 { 0.9 } else { -0.1 }, 0.01]).collect();
        let skeleton = smpl_skeleton(offsets);
        let mut motion = DancerMotion {
            skeleton,
            positions: Vec::new(),
            local_rotations: Vec::new(),
            root_translation: Vec::new(),
            foot_contacts: Vec::new(),
        };
        for f in 0..4 {
            let rotations: Vec<[f32; 4]> =
                (0..JOINT_COUNT).map(|j| quat_from_axis_angle([0.3, 1.0, 0.2], 0.1 * (f + j) as f32)).collect();
            let local: Vec<Mat3> = rotations.iter().map(|&q| Mat3::from_quat(q)).collect();
            let root = [0.5 * f as f32, 0.9, -0.2];
            motion.positions.extend(forward_kinematics(&motion.skeleton, root, &local).position);
            motion.local_rotations.extend(rotations);
            motion.root_translation.push(root);
            motion.foot_contacts.push([false; 4]);
        }
        let before = motion.clone();
        let transform = PlanarTransform { angle: 2.1, tx: -3.0, tz: 0.7 };
        transform.apply_to_motion(&mut motion);
        for f in 0..4 {
            let local: Vec<Mat3> = motion.frame_rotations(f).iter().map(|&q| Mat3::from_quat(q)).collect();
            let posed = forward_kinematics(&motion.skeleton, motion.root_translation[f], &local);
            for (j, p) in posed.position.iter().enumerate() {
                assert!(close(*p, motion.frame_positions(f)[j]), "frame {f} joint {j}");
                assert!(close(*p, transform.apply_point(before.frame_positions(f)[j])));
            }
        }
    }

    fn close(a: [f32; 3], b: [f32; 3]) -> bool {
        (0..3).all(|k| (a[k] - b[k]).abs() < 1e-5)
    }

    /// A standing dancer facing +Z (left at +X) at `root`, its 66 positions turned by `yaw`.
    fn dancer_positions(root: [f32; 3], yaw: f32) -> Vec<f32> {
        let turn = Mat3::rotation_y(yaw);
        let mut out = vec![0.0; 66];
        let local = |j: usize| match j {
            LEFT_HIP => [0.1, -0.05, 0.0],
            RIGHT_HIP => [-0.1, -0.05, 0.0],
            LEFT_SHOULDER => [0.18, 0.45, 0.0],
            RIGHT_SHOULDER => [-0.18, 0.45, 0.0],
            _ => [0.0, 0.2, 0.05 * j as f32],
        };
        for j in 0..JOINT_COUNT {
            let p = if j == 0 { [0.0; 3] } else { turn.apply(local(j)) };
            out[3 * j..3 * j + 3].copy_from_slice(&[p[0] + root[0], p[1] + root[1], p[2] + root[2]]);
        }
        out
    }

    #[test]
    fn heading_is_zero_facing_plus_z_and_follows_the_yaw() {
        assert!(heading(&dancer_positions([0.0; 3], 0.0)).abs() < 1e-6);
        for yaw in [0.5f32, -2.0, 3.0] {
            assert!((heading(&dancer_positions([1.0, 0.9, -2.0], yaw)) - yaw).abs() < 1e-5);
        }
    }

    use crate::representation::PAIR_DIMS;

    #[test]
    fn canonical_transform_puts_the_lead_at_the_origin_facing_plus_z() {
        let mut frame = vec![0.0; PAIR_DIMS];
        frame[..66].copy_from_slice(&dancer_positions([1.5, 0.9, -0.7], 2.2));
        frame[DANCER_DIMS..DANCER_DIMS + 66].copy_from_slice(&dancer_positions([2.0, 0.8, 0.0], -1.0));
        let c = PlanarTransform::canonical_of_frame(&frame);
        c.apply_to_frames(&mut frame);
        assert!(close([frame[0], frame[1], frame[2]], [0.0, 0.9, 0.0]));
        assert!(heading(&frame[..66]).abs() < 1e-5);
        // The follow keeps its distance to the lead (a rigid transform of both).
        let follow_root = [frame[DANCER_DIMS], frame[DANCER_DIMS + 1], frame[DANCER_DIMS + 2]];
        let dist = (follow_root[0].powi(2) + follow_root[2].powi(2)).sqrt();
        assert!((dist - (0.5f32.powi(2) + 0.7f32.powi(2)).sqrt()).abs() < 1e-5);
    }

    #[test]
    fn compose_and_inverse_agree_with_applying_in_turn() {
        let a = PlanarTransform { angle: 0.7, tx: 1.0, tz: -2.0 };
        let b = PlanarTransform::canonical([0.3, 1.0, 0.4], -1.1);
        let p = [0.2, 1.7, -0.9];
        assert!(close(a.compose(&b).apply_point(p), a.apply_point(b.apply_point(p))));
        assert!(close(a.inverse().apply_point(a.apply_point(p)), p));
        assert!(close(a.compose(&a.inverse()).apply_point(p), p));
        let v = [0.5, 0.1, 0.2];
        assert!(close(a.apply_vector(v), sub(a.apply_point(v), a.apply_point([0.0; 3]))));
    }
}
