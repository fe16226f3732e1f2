//! The little rigid-body algebra the encoders need: unit quaternions `[x, y, z, w]` (glTF order,
//! as in [`duodance_motion::DancerMotion::local_rotations`]), column vectors, right-handed Y-up.

pub type Vec3 = [f32; 3];
pub type Quat = [f32; 4];

pub const IDENTITY: Quat = [0.0, 0.0, 0.0, 1.0];

pub fn add(a: Vec3, b: Vec3) -> Vec3 {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

pub fn sub(a: Vec3, b: Vec3) -> Vec3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

pub fn scale(a: Vec3, s: f32) -> Vec3 {
    [a[0] * s, a[1] * s, a[2] * s]
}

pub fn dot(a: Vec3, b: Vec3) -> f32 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

pub fn cross(a: Vec3, b: Vec3) -> Vec3 {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}

pub fn length(a: Vec3) -> f32 {
    dot(a, a).sqrt()
}

/// `a / |a|`; the caller guarantees `|a| > 0`.
pub fn normalize(a: Vec3) -> Vec3 {
    scale(a, 1.0 / length(a))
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

/// Row-major 3×3 rotation matrix of a unit quaternion: `m[row][col]`, `v' = m · v`.
pub fn quat_to_matrix(q: Quat) -> [[f32; 3]; 3] {
    let [x, y, z, w] = q;
    [
        [1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - z * w), 2.0 * (x * z + y * w)],
        [2.0 * (x * y + z * w), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - x * w)],
        [2.0 * (x * z - y * w), 2.0 * (y * z + x * w), 1.0 - 2.0 * (x * x + y * y)],
    ]
}

/// Euler angles (radians) `(z, x, y)` with `R = Rz(z) · Rx(x) · Ry(y)`: BVH's
/// `Zrotation Xrotation Yrotation` channel order (the CMU files' order, which Blender imports).
/// Near `x = ±90°` (gimbal lock) `z` and `y` are not unique; the returned pair still reproduces `R`.
pub fn quat_to_euler_zxy(q: Quat) -> Vec3 {
    let m = quat_to_matrix(q);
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

/// Column-major 4×4 matrix of a pure translation, as glTF stores matrices.
pub fn translation_matrix_column_major(t: Vec3) -> [f32; 16] {
    [1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, t[0], t[1], t[2], 1.0]
}

#[cfg(test)]
mod tests {
    use super::*;

    fn assert_close(a: &[f32], b: &[f32], tol: f32) {
        for (x, y) in a.iter().zip(b) {
            assert!((x - y).abs() < tol, "{a:?} vs {b:?}");
        }
    }

    #[test]
    fn quarter_turn_about_y_takes_z_to_x() {
        // Right-handed: +Z → +X, i.e. column 2 of the matrix is +X.
        let m = quat_to_matrix(quat_from_axis_angle([0.0, 1.0, 0.0], std::f32::consts::FRAC_PI_2));
        assert_close(&[m[0][2], m[1][2], m[2][2]], &[1.0, 0.0, 0.0], 1e-6);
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
            IDENTITY,
        ] {
            let [z, x, y] = quat_to_euler_zxy(q);
            let r = quat_mul(
                quat_mul(quat_from_axis_angle(axis(2), z), quat_from_axis_angle(axis(0), x)),
                quat_from_axis_angle(axis(1), y),
            );
            assert_close(&quat_to_matrix(r).concat(), &quat_to_matrix(q).concat(), 1e-5);
        }
    }
}
