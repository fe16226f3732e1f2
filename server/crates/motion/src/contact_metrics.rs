//! Contact measures of a duet as a viewer sees it: feet against the floor, planted feet sliding,
//! the two bodies' volumes overlapping, and smoothness. The clean-up is judged by them
//! (`duodance cleanup --out …` prints them before and after) beside the real takes.
//!
//! Bodies are capsules per bone ([`CAPSULES`]), radii from the shipped mannequin's proportions;
//! forearms are left out so that holding hands does not count as passing through.

use crate::body;
use crate::dance::{Dance, DancerMotion};
use crate::kinematics::forward_kinematics;
use crate::rotation::{add, dot, norm, scale, sub, Mat3};

/// A foot joint (ankle or toe) or a corner of a sole ([`crate::body`], the glTF body's feet) this
/// far below y = 0 counts as under the floor, metres.
pub const FLOOR_TOLERANCE_M: f32 = 0.01;
/// Capsules overlapping by more than this count as passing through each other, metres.
pub const OVERLAP_TOLERANCE_M: f32 = 0.01;
/// InterGen's contact rule: a foot joint is in contact when it moves less than this per frame…
pub const CONTACT_SPEED_M_PER_FRAME: f32 = 0.031_622_776; // √0.001
/// …and is lower than this above the floor: ankle, toe (docs/contracts.md §2).
pub const CONTACT_HEIGHT_M: [f32; 2] = [0.12, 0.05];

/// A wrist of each dancer this near the other's counts as a hand hold, metres (the evaluation's
/// `HAND_CONTACT_DISTANCE_M`, the data card's hand-holding check).
pub const HAND_HOLD_DISTANCE_M: f32 = 0.15;
/// Left and right wrist (SMPL).
pub const WRISTS: [usize; 2] = [20, 21];

/// Ankles and toe joints, left then right (SMPL).
const FOOT_JOINTS: [usize; 4] = [7, 10, 8, 11];

/// `(joint, joint, radius m)`: pelvis–spine3 13 cm, spine3–head 10 cm, thighs 7.5 cm, shins
/// 5.5 cm, upper arms 5 cm.
pub const CAPSULES: [(usize, usize, f32); 8] = [
    (0, 9, 0.13),
    (9, 15, 0.10),
    (1, 4, 0.075),
    (2, 5, 0.075),
    (4, 7, 0.055),
    (5, 8, 0.055),
    (16, 18, 0.05),
    (17, 19, 0.05),
];

/// The measures of one duet (both dancers pooled where per dancer).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct ContactMetrics {
    /// Share of dancer-frames with a foot joint or a sole corner more than [`FLOOR_TOLERANCE_M`]
    /// under the floor.
    pub under_floor: f32,
    /// Lowest foot joint or sole corner over the dance, metres (negative: under the floor).
    pub lowest_foot_m: f32,
    /// Median horizontal speed of foot joints in contact by InterGen's rule, m/s.
    pub contact_foot_speed_m_s: f32,
    /// Share of frames where a capsule of one dancer overlaps one of the other by more than
    /// [`OVERLAP_TOLERANCE_M`].
    pub overlap: f32,
    /// Deepest overlap, metres.
    pub deepest_overlap_m: f32,
    /// Mean joint acceleration magnitude over both dancers, m/s².
    pub mean_acceleration_m_s2: f32,
    /// Share of frames where a wrist of one dancer is within [`HAND_HOLD_DISTANCE_M`] of one of
    /// the other's.
    pub hand_hold: f32,
}

pub fn measure(dance: &Dance) -> ContactMetrics {
    let fps = dance.fps;
    let frames = dance.frame_count();
    let dancers = [&dance.lead, &dance.follow];
    let mut under = 0usize;
    let mut lowest = f32::INFINITY;
    let mut contact_speeds = Vec::new();
    let mut acceleration = (0.0f64, 0usize);
    for dancer in dancers {
        let soles = (dancer.skeleton.joint_count() > FOOT_JOINTS[3]).then(|| body::soles(&dancer.skeleton));
        for f in 0..frames {
            let feet = FOOT_JOINTS.map(|j| joint(dancer, f, j));
            let joints_low = feet.iter().map(|p| p[1]).fold(f32::INFINITY, f32::min);
            let low = soles.as_ref().map_or(joints_low, |soles| joints_low.min(lowest_sole(dancer, soles, f)));
            lowest = lowest.min(low);
            under += usize::from(low < -FLOOR_TOLERANCE_M);
            if f + 1 < frames {
                for (k, &j) in FOOT_JOINTS.iter().enumerate() {
                    let (a, b) = (joint(dancer, f, j), joint(dancer, f + 1, j));
                    if norm(sub(b, a)) < CONTACT_SPEED_M_PER_FRAME && a[1] < CONTACT_HEIGHT_M[k % 2] {
                        contact_speeds.push(((b[0] - a[0]).powi(2) + (b[2] - a[2]).powi(2)).sqrt() * fps);
                    }
                }
            }
            if f >= 1 && f + 1 < frames {
                for j in 0..dancer.skeleton.joint_count() {
                    let (a, b, c) = (joint(dancer, f - 1, j), joint(dancer, f, j), joint(dancer, f + 1, j));
                    let second = sub(add(a, c), scale(b, 2.0));
                    acceleration.0 += f64::from(norm(second) * fps * fps);
                    acceleration.1 += 1;
                }
            }
        }
    }
    let (mut overlapping, mut deepest, mut holding) = (0usize, 0.0f32, 0usize);
    for f in 0..frames {
        holding += usize::from(!held_wrists(&dance.lead, &dance.follow, f).is_empty());
        let depth = deepest_overlap(&dance.lead, &dance.follow, f);
        overlapping += usize::from(depth > OVERLAP_TOLERANCE_M);
        deepest = deepest.max(depth);
    }
    ContactMetrics {
        under_floor: under as f32 / (2 * frames).max(1) as f32,
        lowest_foot_m: if lowest.is_finite() { lowest } else { 0.0 },
        contact_foot_speed_m_s: median(&mut contact_speeds),
        overlap: overlapping as f32 / frames.max(1) as f32,
        deepest_overlap_m: deepest,
        mean_acceleration_m_s2: (acceleration.0 / acceleration.1.max(1) as f64) as f32,
        hand_hold: holding as f32 / frames.max(1) as f32,
    }
}

/// The wrist pairs `(lead wrist, follow wrist)` (joint indices) within [`HAND_HOLD_DISTANCE_M`]
/// of each other in `frame`.
pub fn held_wrists(lead: &DancerMotion, follow: &DancerMotion, frame: usize) -> Vec<(usize, usize)> {
    wrists_within(lead, follow, frame, HAND_HOLD_DISTANCE_M)
}

/// The wrist pairs `(lead wrist, follow wrist)` within `distance` metres of each other in `frame`.
pub fn wrists_within(lead: &DancerMotion, follow: &DancerMotion, frame: usize, distance: f32) -> Vec<(usize, usize)> {
    let mut pairs = Vec::new();
    for a in WRISTS {
        for b in WRISTS {
            if norm(sub(joint(lead, frame, a), joint(follow, frame, b))) <= distance {
                pairs.push((a, b));
            }
        }
    }
    pairs
}

/// The lowest sole corner of either foot of `dancer` in `frame`, metres.
fn lowest_sole(dancer: &DancerMotion, soles: &[body::Sole; 2], frame: usize) -> f32 {
    let local: Vec<Mat3> = dancer.frame_rotations(frame).iter().map(|&q| Mat3::from_quat(q)).collect();
    let global = forward_kinematics(&dancer.skeleton, dancer.root_translation[frame], &local).global;
    body::FEET
        .iter()
        .zip(soles)
        .map(|(&(ankle, _), sole)| {
            let (heel, tip) = body::lowest_corners(sole, joint(dancer, frame, ankle), &global[ankle]);
            heel.min(tip)
        })
        .fold(f32::INFINITY, f32::min)
}

fn joint(dancer: &DancerMotion, frame: usize, joint: usize) -> [f32; 3] {
    dancer.positions[frame * dancer.skeleton.joint_count() + joint]
}

fn median(values: &mut [f32]) -> f32 {
    if values.is_empty() {
        return 0.0;
    }
    values.sort_by(f32::total_cmp);
    values[values.len() / 2]
}

/// The deepest overlap of any capsule of `a` with any capsule of `b` in `frame`, metres (0 when
/// none touch).
pub fn deepest_overlap(a: &DancerMotion, b: &DancerMotion, frame: usize) -> f32 {
    let mut deepest = 0.0f32;
    for &(a0, a1, ra) in &CAPSULES {
        for &(b0, b1, rb) in &CAPSULES {
            let distance =
                segment_distance(joint(a, frame, a0), joint(a, frame, a1), joint(b, frame, b0), joint(b, frame, b1));
            deepest = deepest.max(ra + rb - distance);
        }
    }
    deepest
}

/// The shortest distance between segments `p0–p1` and `q0–q1`.
pub fn segment_distance(p0: [f32; 3], p1: [f32; 3], q0: [f32; 3], q1: [f32; 3]) -> f32 {
    let (p, q) = closest_points(p0, p1, q0, q1);
    norm(sub(p, q))
}

/// The closest points of segments `p0–p1` and `q0–q1`, one on each (the method of Ericson,
/// "Real-Time Collision Detection" §5.1.9).
pub fn closest_points(p0: [f32; 3], p1: [f32; 3], q0: [f32; 3], q1: [f32; 3]) -> ([f32; 3], [f32; 3]) {
    let (d1, d2, r) = (sub(p1, p0), sub(q1, q0), sub(p0, q0));
    let (a, e, f) = (dot(d1, d1), dot(d2, d2), dot(d2, r));
    const EPS: f32 = 1e-12;
    let (s, t) = if a <= EPS && e <= EPS {
        (0.0, 0.0)
    } else if a <= EPS {
        (0.0, (f / e).clamp(0.0, 1.0))
    } else {
        let c = dot(d1, r);
        if e <= EPS {
            ((-c / a).clamp(0.0, 1.0), 0.0)
        } else {
            let b = dot(d1, d2);
            let denom = a * e - b * b;
            let mut s = if denom > EPS { ((b * f - c * e) / denom).clamp(0.0, 1.0) } else { 0.0 };
            let mut t = (b * s + f) / e;
            if t < 0.0 {
                t = 0.0;
                s = (-c / a).clamp(0.0, 1.0);
            } else if t > 1.0 {
                t = 1.0;
                s = ((b - c) / a).clamp(0.0, 1.0);
            }
            (s, t)
        }
    };
    (add(p0, scale(d1, s)), add(q0, scale(d2, t)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn segment_distances_of_known_configurations() {
        let close = |a: f32, b: f32| (a - b).abs() < 1e-6;
        // Parallel, 1 apart.
        assert!(close(segment_distance([0.0; 3], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [1.0, 1.0, 0.0]), 1.0));
        // Crossing at right angles, 0.5 apart in z.
        assert!(close(segment_distance([-1.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, -1.0, 0.5], [0.0, 1.0, 0.5]), 0.5));
        // End to end along a line, a gap of 2.
        assert!(close(segment_distance([0.0; 3], [1.0, 0.0, 0.0], [3.0, 0.0, 0.0], [4.0, 0.0, 0.0]), 2.0));
        // A point against a segment.
        assert!(close(segment_distance([0.5, 2.0, 0.0], [0.5, 2.0, 0.0], [0.0; 3], [1.0, 0.0, 0.0]), 2.0));
    }
}
