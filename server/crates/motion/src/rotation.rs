//! 3×3 rotations, unit quaternions, the 6D representation and the vector algebra around them:
//! the one rotation module of the Rust side (decoding, clean-up and every encoder use it).
//!
//! Convention: column vectors, `v_parent = R · v_child`, right-handed and Y-up; matrices are
//! stored row-major (`m[row][col]`); quaternions are `[x, y, z, w]` (glTF's order, as in
//! [`crate::DancerMotion::local_rotations`]). The 6D representation is the first two **rows**
//! of `R` (pytorch3d's `matrix_to_rotation_6d`), docs/contracts.md §2.

pub type Vec3 = [f32; 3];
/// A quaternion `[x, y, z, w]`.
pub type Quat = [f32; 4];

pub const QUAT_IDENTITY: Quat = [0.0, 0.0, 0.0, 1.0];

/// A rotation matrix, row-major.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Mat3(pub [[f32; 3]; 3]);

impl Mat3 {
    pub const IDENTITY: Mat3 = Mat3([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]);

    /// Rotation by `angle` radians about +Y: maps `(x, z)` to `(x cos a + z sin a, −x sin a + z cos a)`
    /// (docs/contracts.md §3), so `rotation_y(θ)` turns a character facing +Z to heading θ.
    pub fn rotation_y(angle: f32) -> Mat3 {
        let (s, c) = angle.sin_cos();
        Mat3([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])
    }

    pub fn mul(&self, other: &Mat3) -> Mat3 {
        let (a, b) = (&self.0, &other.0);
        let mut out = [[0.0f32; 3]; 3];
        for (r, row) in out.iter_mut().enumerate() {
            for (c, value) in row.iter_mut().enumerate() {
                *value = a[r][0] * b[0][c] + a[r][1] * b[1][c] + a[r][2] * b[2][c];
            }
        }
        Mat3(out)
    }

    pub fn apply(&self, v: [f32; 3]) -> [f32; 3] {
        let m = &self.0;
        [
            m[0][0] * v[0] + m[0][1] * v[1] + m[0][2] * v[2],
            m[1][0] * v[0] + m[1][1] * v[1] + m[1][2] * v[2],
            m[2][0] * v[0] + m[2][1] * v[1] + m[2][2] * v[2],
        ]
    }

    /// The inverse of a rotation.
    pub fn transpose(&self) -> Mat3 {
        let m = &self.0;
        Mat3([[m[0][0], m[1][0], m[2][0]], [m[0][1], m[1][1], m[2][1]], [m[0][2], m[1][2], m[2][2]]])
    }

    /// Decodes 6D (`R[0,0] R[0,1] R[0,2] R[1,0] R[1,1] R[1,2]`) by Gram–Schmidt: row 0 normalised,
    /// row 1 orthogonalised against it and normalised, row 2 = row 0 × row 1. Any input gives a
    /// proper rotation (degenerate rows fall back to an arbitrary orthogonal completion).
    pub fn from_6d(d6: &[f32]) -> Mat3 {
        let row0 = normalize_or([d6[0], d6[1], d6[2]], [1.0, 0.0, 0.0]);
        let a1 = [d6[3], d6[4], d6[5]];
        let projected = sub(a1, scale(row0, dot(row0, a1)));
        let row1 = normalize_or(projected, any_perpendicular(row0));
        let row2 = cross(row0, row1);
        Mat3([row0, row1, row2])
    }

    /// The first two rows, row-major (the inverse of [`Mat3::from_6d`] for a rotation).
    pub fn to_6d(&self) -> [f32; 6] {
        let m = &self.0;
        [m[0][0], m[0][1], m[0][2], m[1][0], m[1][1], m[1][2]]
    }

    /// Unit quaternion `[x, y, z, w]` with `w ≥ 0` (Shepperd's method: numerically stable for
    /// every rotation, including 180°).
    pub fn to_quat(&self) -> [f32; 4] {
        let m = &self.0;
        let trace = m[0][0] + m[1][1] + m[2][2];
        let q = if trace > 0.0 {
            let s = (trace + 1.0).sqrt() * 2.0;
            [(m[2][1] - m[1][2]) / s, (m[0][2] - m[2][0]) / s, (m[1][0] - m[0][1]) / s, 0.25 * s]
        } else if m[0][0] > m[1][1] && m[0][0] > m[2][2] {
            let s = (1.0 + m[0][0] - m[1][1] - m[2][2]).sqrt() * 2.0;
            [0.25 * s, (m[0][1] + m[1][0]) / s, (m[0][2] + m[2][0]) / s, (m[2][1] - m[1][2]) / s]
        } else if m[1][1] > m[2][2] {
            let s = (1.0 + m[1][1] - m[0][0] - m[2][2]).sqrt() * 2.0;
            [(m[0][1] + m[1][0]) / s, 0.25 * s, (m[1][2] + m[2][1]) / s, (m[0][2] - m[2][0]) / s]
        } else {
            let s = (1.0 + m[2][2] - m[0][0] - m[1][1]).sqrt() * 2.0;
            [(m[0][2] + m[2][0]) / s, (m[1][2] + m[2][1]) / s, 0.25 * s, (m[1][0] - m[0][1]) / s]
        };
        let norm = q.iter().map(|c| c * c).sum::<f32>().sqrt();
        let sign = if q[3] < 0.0 { -1.0 } else { 1.0 };
        q.map(|c| sign * c / norm)
    }

    /// The rotation of a unit quaternion `[x, y, z, w]` (normalised first).
    pub fn from_quat(q: [f32; 4]) -> Mat3 {
        let norm = q.iter().map(|c| c * c).sum::<f32>().sqrt();
        Mat3::from_unit_quat(q.map(|c| c / norm))
    }

    /// The rotation of a quaternion taken as unit length as it is (the caller normalised it).
    pub fn from_unit_quat(q: Quat) -> Mat3 {
        let [x, y, z, w] = q;
        Mat3([
            [1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - z * w), 2.0 * (x * z + y * w)],
            [2.0 * (x * y + z * w), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - x * w)],
            [2.0 * (x * z - y * w), 2.0 * (y * z + x * w), 1.0 - 2.0 * (x * x + y * y)],
        ])
    }

    /// The smallest rotation turning direction `from` into direction `to` (Rodrigues). Either
    /// vector of (near) zero length gives the identity: there is no direction to match.
    pub fn swing(from: [f32; 3], to: [f32; 3]) -> Mat3 {
        let (Some(u), Some(v)) = (normalized(from), normalized(to)) else {
            return Mat3::IDENTITY;
        };
        let axis = cross(u, v);
        let sin = norm(axis);
        let cos = dot(u, v);
        if sin < 1e-7 {
            if cos > 0.0 {
                return Mat3::IDENTITY;
            }
            // Opposite directions: half a turn about any axis perpendicular to `u`.
            let k = any_perpendicular(u);
            return axis_angle(k, 0.0, -1.0);
        }
        axis_angle(scale(axis, 1.0 / sin), sin, cos)
    }
}

/// `a` blended towards `b` by weight `w` ∈ [0, 1]: normalised linear interpolation of the
/// quaternions on the same hemisphere (close to slerp for the small angles it blends here, and
/// exactly `a` at 0 and `b` at 1).
pub fn nlerp(a: &Mat3, b: &Mat3, w: f32) -> Mat3 {
    if w <= 0.0 {
        return *a;
    }
    if w >= 1.0 {
        return *b;
    }
    Mat3::from_quat(quat_lerp_shortest(a.to_quat(), b.to_quat(), w))
}

/// Quaternion `a` blended towards `b` by weight `w`, not normalised: linear interpolation with
/// `b` turned onto `a`'s hemisphere, so the blend takes the shorter way round. [`nlerp`] and the
/// beat sync's resampling normalise it.
pub fn quat_lerp_shortest(a: Quat, b: Quat, w: f32) -> Quat {
    let sign = if (0..4).map(|i| a[i] * b[i]).sum::<f32>() < 0.0 { -1.0 } else { 1.0 };
    std::array::from_fn(|i| a[i] * (1.0 - w) + sign * b[i] * w)
}

impl Mat3 {
    /// The mean of rotations that lie close together: their quaternions, each turned onto the
    /// first one's hemisphere, summed and normalised (the chordal mean's usual approximation).
    /// The identity for no rotations.
    pub fn mean(rotations: impl IntoIterator<Item = Mat3>) -> Mat3 {
        let mut sum = [0.0f32; 4];
        let mut first: Option<[f32; 4]> = None;
        for rotation in rotations {
            let q = rotation.to_quat();
            let reference = *first.get_or_insert(q);
            let sign = if (0..4).map(|i| q[i] * reference[i]).sum::<f32>() < 0.0 { -1.0 } else { 1.0 };
            for i in 0..4 {
                sum[i] += sign * q[i];
            }
        }
        if first.is_none() {
            return Mat3::IDENTITY;
        }
        Mat3::from_quat(sum)
    }
}

/// Rotation about unit `axis` by the angle with the given sine and cosine.
fn axis_angle(axis: [f32; 3], sin: f32, cos: f32) -> Mat3 {
    let [x, y, z] = axis;
    let t = 1.0 - cos;
    Mat3([
        [t * x * x + cos, t * x * y - sin * z, t * x * z + sin * y],
        [t * x * y + sin * z, t * y * y + cos, t * y * z - sin * x],
        [t * x * z - sin * y, t * y * z + sin * x, t * z * z + cos],
    ])
}

/// `q / |q|`, computed in f64 so that the stored f32 result is as close to unit length as f32
/// allows (glTF-Validator checks animation rotations for unit length).
pub fn normalize_quat(q: Quat) -> Quat {
    let n = q.iter().map(|&c| f64::from(c) * f64::from(c)).sum::<f64>().sqrt();
    q.map(|c| (f64::from(c) / n) as f32)
}

/// Hamilton product `a · b` (apply `b` first, then `a`).
pub fn quat_mul(a: Quat, b: Quat) -> Quat {
    let [ax, ay, az, aw] = a;
    let [bx, by, bz, bw] = b;
    [
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
        aw * bw - ax * bx - ay * by - az * bz,
    ]
}

/// Rotation by `angle` radians about the unit `axis`.
pub fn quat_from_axis_angle(axis: Vec3, angle: f32) -> Quat {
    let (s, c) = (angle * 0.5).sin_cos();
    [axis[0] * s, axis[1] * s, axis[2] * s, c]
}

/// Euler angles (radians) `(z, x, y)` with `R = Rz(z) · Rx(x) · Ry(y)` of a unit quaternion:
/// BVH's `Zrotation Xrotation Yrotation` channel order (the CMU files' order, which Blender
/// imports). Near `x = ±90°` (gimbal lock) `z` and `y` are not unique; the returned pair still
/// reproduces `R`.
pub fn quat_to_euler_zxy(q: Quat) -> Vec3 {
    let m = Mat3::from_unit_quat(q).0;
    // Rz·Rx·Ry has m[2][1] = sin x, m[0][1] = −sin z cos x, m[1][1] = cos z cos x,
    // m[2][0] = −cos x sin y, m[2][2] = cos x cos y. atan2 keeps x accurate near ±90°, where
    // asin(m[2][1]) would lose half of f32's digits.
    let cos_x = m[0][1].hypot(m[1][1]);
    let x = m[2][1].atan2(cos_x);
    if cos_x > 1e-6 {
        let z = (-m[0][1]).atan2(m[1][1]);
        let y = (-m[2][0]).atan2(m[2][2]);
        [z, x, y]
    } else {
        // cos x = 0: only z ± y is defined; put it all into z (y = 0), from the first column.
        let z = m[1][0].atan2(m[0][0]);
        [z, x, 0.0]
    }
}

pub fn dot(a: [f32; 3], b: [f32; 3]) -> f32 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

pub fn cross(a: [f32; 3], b: [f32; 3]) -> [f32; 3] {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}

pub fn add(a: [f32; 3], b: [f32; 3]) -> [f32; 3] {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

pub fn sub(a: [f32; 3], b: [f32; 3]) -> [f32; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

pub fn scale(a: [f32; 3], s: f32) -> [f32; 3] {
    [a[0] * s, a[1] * s, a[2] * s]
}

pub fn norm(a: [f32; 3]) -> f32 {
    dot(a, a).sqrt()
}

/// `a / |a|`, or `None` when `a` is too short to have a direction.
pub fn normalized(a: [f32; 3]) -> Option<[f32; 3]> {
    let n = norm(a);
    (n > 1e-8).then(|| scale(a, 1.0 / n))
}

/// `a / |a|`, or `fallback` when `a` is too short to have a direction.
pub fn normalize_or(a: [f32; 3], fallback: [f32; 3]) -> [f32; 3] {
    normalized(a).unwrap_or(fallback)
}

/// A unit vector perpendicular to unit `u`.
fn any_perpendicular(u: [f32; 3]) -> [f32; 3] {
    let helper = if u[0].abs() < 0.9 { [1.0, 0.0, 0.0] } else { [0.0, 1.0, 0.0] };
    normalize_or(cross(u, helper), [0.0, 0.0, 1.0])
}

#[cfg(test)]
mod tests {
    use super::*;

    fn assert_mat_close(a: &Mat3, b: &Mat3, tol: f32) {
        for r in 0..3 {
            for c in 0..3 {
                assert!((a.0[r][c] - b.0[r][c]).abs() < tol, "{a:?} vs {b:?}");
            }
        }
    }

    /// A spread of rotations, including near-180° ones where naive quaternion extraction fails.
    fn sample_rotations() -> Vec<Mat3> {
        let mut out = vec![Mat3::IDENTITY, Mat3::rotation_y(std::f32::consts::PI)];
        for i in 0..40 {
            let f = i as f32;
            let axis = normalized([(f * 0.7).sin(), (f * 1.3).cos(), (f * 0.37).sin() + 0.1]).unwrap();
            let angle = -3.1 + f * 0.155;
            out.push(axis_angle(axis, angle.sin(), angle.cos()));
        }
        out
    }

    #[test]
    fn rotation_y_turns_plus_z_towards_plus_x_for_positive_angles() {
        let forward = Mat3::rotation_y(std::f32::consts::FRAC_PI_2).apply([0.0, 0.0, 1.0]);
        assert!((forward[0] - 1.0).abs() < 1e-6 && forward[2].abs() < 1e-6);
    }

    #[test]
    fn six_d_round_trips_and_uses_rows() {
        for r in sample_rotations() {
            let d6 = r.to_6d();
            assert_eq!(&d6[..3], &r.0[0]);
            assert_mat_close(&Mat3::from_6d(&d6), &r, 1e-5);
        }
    }

    #[test]
    fn six_d_decoding_orthonormalises_arbitrary_input() {
        let m = Mat3::from_6d(&[2.0, 0.1, 0.0, 0.3, 3.0, 0.2]);
        assert_mat_close(&m.mul(&m.transpose()), &Mat3::IDENTITY, 1e-5);
        let det = dot(m.0[0], cross(m.0[1], m.0[2]));
        assert!((det - 1.0).abs() < 1e-5);
        // Row 0 keeps the direction of the first three numbers.
        assert!((m.0[0][0] - 2.0 / (4.01f32).sqrt()).abs() < 1e-5);
    }

    #[test]
    fn quaternions_round_trip_including_half_turns() {
        for r in sample_rotations() {
            let q = r.to_quat();
            assert!(q[3] >= 0.0);
            assert!((q.iter().map(|c| c * c).sum::<f32>() - 1.0).abs() < 1e-5);
            assert_mat_close(&Mat3::from_quat(q), &r, 1e-5);
        }
    }

    #[test]
    fn quaternion_of_a_quarter_turn_about_y_is_the_textbook_one() {
        let q = Mat3::rotation_y(std::f32::consts::FRAC_PI_2).to_quat();
        let h = std::f32::consts::FRAC_1_SQRT_2;
        for (got, want) in q.iter().zip([0.0, h, 0.0, h]) {
            assert!((got - want).abs() < 1e-6, "{q:?}");
        }
    }

    #[test]
    fn swing_maps_one_direction_onto_another() {
        let cases = [
            ([0.0, 1.0, 0.0], [1.0, 1.0, 0.0]),
            ([0.0, 0.0, 2.0], [0.0, 0.0, -1.0]),
            ([0.3, -0.2, 0.9], [0.3, -0.2, 0.9]),
            ([1.0, 0.0, 0.0], [-1.0, 0.0, 0.0]),
        ];
        for (from, to) in cases {
            let got = Mat3::swing(from, to).apply(normalized(from).unwrap());
            let want = normalized(to).unwrap();
            for k in 0..3 {
                assert!((got[k] - want[k]).abs() < 1e-5, "{from:?}->{to:?}: {got:?}");
            }
        }
    }

    #[test]
    fn quarter_turn_about_y_takes_z_to_x() {
        // Right-handed: +Z → +X, i.e. column 2 of the matrix is +X.
        let m = Mat3::from_unit_quat(quat_from_axis_angle([0.0, 1.0, 0.0], std::f32::consts::FRAC_PI_2)).0;
        for (got, want) in [m[0][2], m[1][2], m[2][2]].iter().zip([1.0, 0.0, 0.0]) {
            assert!((got - want).abs() < 1e-6, "{m:?}");
        }
    }

    #[test]
    fn euler_zxy_recomposes_the_rotation() {
        let axis = |i: usize| {
            let mut a = [0.0; 3];
            a[i] = 1.0;
            a
        };
        for q in [
            normalize_quat([0.3, -0.2, 0.5, 0.7]),
            normalize_quat([-0.6, 0.1, 0.05, 0.2]),
            quat_from_axis_angle([1.0, 0.0, 0.0], std::f32::consts::FRAC_PI_2), // gimbal lock
            QUAT_IDENTITY,
        ] {
            let [z, x, y] = quat_to_euler_zxy(q);
            let r = quat_mul(
                quat_mul(quat_from_axis_angle(axis(2), z), quat_from_axis_angle(axis(0), x)),
                quat_from_axis_angle(axis(1), y),
            );
            assert_mat_close(&Mat3::from_unit_quat(r), &Mat3::from_unit_quat(q), 1e-5);
        }
    }
}
