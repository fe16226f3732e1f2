//! Test-side helpers, written independently of the encoders: f64 rigid transforms and a reader
//! of the joint positions in the JSON document (the reference every other format must match).

#![allow(dead_code)] // each test binary uses a different subset

use serde_json::Value;

pub mod gltf_asset;

/// Tolerance of the round trips: 1 mm, far below what a viewer shows.
pub const ROUND_TRIP_TOLERANCE_M: f64 = 1e-3;

/// A rigid transform `p ↦ R p + t` in f64.
#[derive(Clone, Copy, Debug)]
pub struct Rigid {
    pub rotation: [[f64; 3]; 3],
    pub translation: [f64; 3],
}

impl Rigid {
    pub const IDENTITY: Rigid =
        Rigid { rotation: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]], translation: [0.0; 3] };

    /// `T(t) · R(q)` with `q = [x, y, z, w]` (normalised here).
    pub fn from_translation_quaternion(t: [f64; 3], q: [f64; 4]) -> Rigid {
        let n = q.iter().map(|c| c * c).sum::<f64>().sqrt();
        let [x, y, z, w] = q.map(|c| c / n);
        let rotation = [
            [1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - z * w), 2.0 * (x * z + y * w)],
            [2.0 * (x * y + z * w), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - x * w)],
            [2.0 * (x * z - y * w), 2.0 * (y * z + x * w), 1.0 - 2.0 * (x * x + y * y)],
        ];
        Rigid { rotation, translation: t }
    }

    /// Rotation by `degrees` about the coordinate axis `axis` (0 = X, 1 = Y, 2 = Z).
    pub fn axis_rotation(axis: usize, degrees: f64) -> Rigid {
        let (s, c) = degrees.to_radians().sin_cos();
        let (i, j) = ((axis + 1) % 3, (axis + 2) % 3);
        let mut rotation = Rigid::IDENTITY.rotation;
        rotation[i][i] = c;
        rotation[i][j] = -s;
        rotation[j][i] = s;
        rotation[j][j] = c;
        Rigid { rotation, translation: [0.0; 3] }
    }

    pub fn translation(t: [f64; 3]) -> Rigid {
        Rigid { translation: t, ..Rigid::IDENTITY }
    }

    /// `self ∘ other` (apply `other` first).
    pub fn then_local(&self, other: &Rigid) -> Rigid {
        let rotation = std::array::from_fn(|r| {
            std::array::from_fn(|c| (0..3).map(|k| self.rotation[r][k] * other.rotation[k][c]).sum())
        });
        Rigid { rotation, translation: self.apply(other.translation) }
    }

    pub fn apply(&self, p: [f64; 3]) -> [f64; 3] {
        std::array::from_fn(|r| self.translation[r] + (0..3).map(|k| self.rotation[r][k] * p[k]).sum::<f64>())
    }
}

pub fn distance(a: [f64; 3], b: [f64; 3]) -> f64 {
    (0..3).map(|i| (a[i] - b[i]).powi(2)).sum::<f64>().sqrt()
}

/// The JSON document's `dancers.<role>.positions` as `[frames][joints]`.
pub fn json_positions(document: &Value, role: &str) -> Vec<Vec<[f64; 3]>> {
    let rows = document["dancers"][role]["positions"].as_array().expect("positions array");
    rows.iter()
        .map(|row| {
            let row: Vec<f64> = row.as_array().expect("row").iter().map(|v| v.as_f64().expect("number")).collect();
            row.chunks(3).map(|p| [p[0], p[1], p[2]]).collect()
        })
        .collect()
}

/// The JSON document's `dancers.<role>.skeleton.joint_names`.
pub fn json_joint_names(document: &Value, role: &str) -> Vec<String> {
    document["dancers"][role]["skeleton"]["joint_names"]
        .as_array()
        .expect("joint names")
        .iter()
        .map(|n| n.as_str().expect("string").to_string())
        .collect()
}

/// Largest distance between `actual[frame][joint]` and the JSON positions, and where it is.
pub fn max_error(actual: &[Vec<[f64; 3]>], expected: &[Vec<[f64; 3]>]) -> (f64, usize, usize) {
    assert_eq!(actual.len(), expected.len(), "frame counts differ");
    let mut worst = (0.0, 0, 0);
    for (frame, (a, e)) in actual.iter().zip(expected).enumerate() {
        assert_eq!(a.len(), e.len(), "joint counts differ at frame {frame}");
        for (joint, (pa, pe)) in a.iter().zip(e).enumerate() {
            let d = distance(*pa, *pe);
            if d > worst.0 {
                worst = (d, frame, joint);
            }
        }
    }
    worst
}
