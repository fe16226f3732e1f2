//! Partners that touch but never pass through each other: the two bodies' capsules
//! ([`CAPSULES`], the same the measures use) are pushed apart by moving the dancers
//! horizontally, the push spread over neighbouring frames, and the hand holds the model made
//! kept by reaching the held arms back (two-bone IK of shoulder–elbow–wrist).
//!
//! Moving a whole dancer is the least visible change that separates torsos and legs, which is
//! where generated partners pass through each other (interleaved thighs and shins, chest against
//! chest): bending the legs away would slide planted feet, and leaning the torso would change
//! the dance. The feet are cleaned after the push, so a planted foot still stays where it lands.
//!
//! Per frame the relative push is solved in closed form for the deepest overlapping pair, then
//! the next, until every pair clears [`RESOLVED_M`]. Over time it is spread as a smooth envelope
//! (±[`SPREAD_FRAMES`]); what the spreading leaves is solved and spread again, [`SPREAD_PASSES`]
//! rounds in all.

use super::filter::{smooth_envelope, smooth_vector_envelope, triangle};
use super::limb::{self, Chain};
use crate::contact_metrics::{closest_points, wrists_within, CAPSULES, HAND_HOLD_DISTANCE_M, WRISTS};
use crate::dance::DancerMotion;
use crate::rotation::{add, dot, norm, normalized, scale, sub, Mat3};

/// The overlap a push leaves at most, metres: half the measures' tolerance, so rounding over
/// frames does not bring pairs back over it.
pub const RESOLVED_M: f32 = 0.005;
/// Half-width over which a push ramps in and out, frames (0.2 s at 30 fps): a dancer shifted
/// 10 cm moves at under 0.5 m/s because of it.
pub const SPREAD_FRAMES: usize = 6;
/// Rounds of solving what is left and spreading it: the spreading of neighbouring pushes that
/// point different ways can leave a little.
pub const SPREAD_PASSES: usize = 4;
/// Hands nearer than this many hold distances keep their distance: so a push neither breaks a
/// hold nor makes one of hands that only passed near each other.
const HOLD_KEPT_WITHIN: f32 = 2.0;
/// Frames over which an arm blends into and out of holding its partner's hand.
const HOLD_BLEND_FRAMES: usize = 4;
/// Pairs solved per frame at most (each solve clears one pair).
const MAX_SOLVES: usize = 12;

/// What the separation did to a duet.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PartnerReport {
    /// Frames where the partners were moved apart (by more than a millimetre).
    pub pushed_frames: usize,
    /// The largest distance the partners were moved apart, metres.
    pub largest_push_m: f32,
    /// Wrist-frames (both dancers) whose hold was kept by reaching back.
    pub held_wrist_frames: usize,
}

/// The arms, in SMPL order.
const ARMS: [Chain; 2] = [Chain { root: 16, middle: 18, end: 20 }, Chain { root: 17, middle: 19, end: 21 }];

/// The relative push (the follow's shift minus the lead's, metres, horizontal) per frame that
/// moves `lead` and `follow` apart where their capsules overlap, from `kept_frames` on (ramped in
/// after them, so no kept frame moves).
pub(super) fn push_apart(lead: &DancerMotion, follow: &DancerMotion, kept_frames: usize) -> Vec<[f32; 3]> {
    let frames = lead.frame_count().min(follow.frame_count());
    let solve = |push: &[[f32; 3]]| -> Vec<[f32; 3]> {
        (0..frames)
            .map(|f| {
                if f < kept_frames {
                    [0.0; 3]
                } else {
                    frame_push(lead.frame_positions(f), follow.frame_positions(f), push[f])
                }
            })
            .collect()
    };
    let mut push = vec![[0.0; 3]; frames];
    for _ in 0..SPREAD_PASSES {
        let residual = solve(&push);
        push = add_tracks(&push, &smooth_vector_envelope(&residual, SPREAD_FRAMES));
    }
    if kept_frames > 0 {
        for (f, p) in push.iter_mut().enumerate() {
            let ramp = (f + 1).saturating_sub(kept_frames) as f32 / (SPREAD_FRAMES + 1) as f32;
            *p = scale(*p, ramp.min(1.0));
        }
    }
    push
}

/// Each dancer's shift per frame, `[lead, follow]`, for a relative `push`: half each, or all of
/// it the follow's when the lead may not move.
pub(super) fn shifts(push: &[[f32; 3]], lead_movable: bool) -> [Vec<[f32; 3]>; 2] {
    let lead_share = if lead_movable { 0.5 } else { 0.0 };
    [push.iter().map(|&p| scale(p, -lead_share)).collect(), push.iter().map(|&p| scale(p, 1.0 - lead_share)).collect()]
}

impl PartnerReport {
    /// The report of a separation whose relative push per frame was `push`.
    pub(super) fn of(push: &[[f32; 3]], held_wrist_frames: usize) -> PartnerReport {
        let pushed: Vec<f32> = push.iter().map(|&p| norm(p)).collect();
        PartnerReport {
            pushed_frames: pushed.iter().filter(|&&d| d > 1e-3).count(),
            largest_push_m: pushed.iter().copied().fold(0.0, f32::max),
            held_wrist_frames,
        }
    }
}

/// Reaches `dancer`'s holding arms (in `global`, per frame global rotations, positions those of
/// `motion`) back by the dancer's shift, so a wrist that held its partner's stays on it; returns
/// the wrist-frames held.
pub(super) fn keep_holds(
    motion: &DancerMotion,
    global: &mut [Vec<Mat3>],
    weight: &[[f32; 2]],
    shift: &[[f32; 3]],
) -> usize {
    let mut held = 0;
    // The side each elbow bends to, smoothed like the knees': a nearly straight arm's side is
    // noise, and following it frame by frame would flutter the elbow.
    let poles = ARMS.map(|arm| {
        let sides: Vec<[f32; 3]> =
            (0..global.len()).map(|f| limb::bend_direction(motion.frame_positions(f), arm, [0.0, -1.0, 0.0])).collect();
        triangle(&sides, super::SMOOTHING_RADIUS)
    });
    for (f, frame) in global.iter_mut().enumerate() {
        let positions = motion.frame_positions(f);
        for ((arm, &w), poles) in ARMS.iter().zip(&weight[f]).zip(&poles) {
            let back = scale(shift[f], -w);
            if w <= 0.0 || norm(back) < 1e-5 {
                continue;
            }
            held += usize::from(w >= 1.0);
            let target = add(positions[arm.end], back);
            limb::reach(&motion.skeleton.offsets, *arm, positions, frame, target, poles[f]);
        }
    }
    held
}

/// Per frame, the hold weight of each wrist of each dancer, `[lead, follow]`: 1 while it is
/// within [`HOLD_KEPT_WITHIN`] hold distances of a partner's wrist, ramped over
/// [`HOLD_BLEND_FRAMES`] either side.
pub(super) fn hold_weights(lead: &DancerMotion, follow: &DancerMotion) -> [Vec<[f32; 2]>; 2] {
    let frames = lead.frame_count().min(follow.frame_count());
    let mut held = [[vec![0.0f32; frames], vec![0.0f32; frames]], [vec![0.0f32; frames], vec![0.0f32; frames]]];
    for f in 0..frames {
        for (a, b) in wrists_within(lead, follow, f, HOLD_KEPT_WITHIN * HAND_HOLD_DISTANCE_M) {
            held[0][wrist_side(a)][f] = 1.0;
            held[1][wrist_side(b)][f] = 1.0;
        }
    }
    held.map(|[left, right]| {
        let (left, right) = (smooth_envelope(&left, HOLD_BLEND_FRAMES), smooth_envelope(&right, HOLD_BLEND_FRAMES));
        left.into_iter().zip(right).map(|(l, r)| [l.min(1.0), r.min(1.0)]).collect()
    })
}

fn wrist_side(joint: usize) -> usize {
    usize::from(joint == WRISTS[1])
}

/// The horizontal push of the follow relative to the lead (on top of `already`, which is
/// applied first) that brings every capsule pair of one frame to within [`RESOLVED_M`]; zero
/// when none overlaps more.
fn frame_push(lead: &[[f32; 3]], follow: &[[f32; 3]], already: [f32; 3]) -> [f32; 3] {
    let mut push = [0.0f32; 3];
    for _ in 0..MAX_SOLVES {
        let offset = add(already, push);
        let mut deepest: Option<(f32, [f32; 3], f32)> = None; // (depth, lead→follow vector, needed distance)
        for &(a0, a1, ra) in &CAPSULES {
            for &(b0, b1, rb) in &CAPSULES {
                let (p, q) = closest_points(lead[a0], lead[a1], add(follow[b0], offset), add(follow[b1], offset));
                let between = sub(q, p);
                let depth = ra + rb - norm(between);
                if depth > RESOLVED_M && deepest.is_none_or(|(d, _, _)| depth > d) {
                    deepest = Some((depth, between, ra + rb - RESOLVED_M * 0.5));
                }
            }
        }
        let Some((_, between, needed)) = deepest else { break };
        let direction = normalized([between[0], 0.0, between[2]])
            .or_else(|| {
                let pelvis = sub(add(follow[0], offset), lead[0]);
                normalized([pelvis[0], 0.0, pelvis[2]])
            })
            .unwrap_or([0.0, 0.0, 1.0]);
        // |between + t·direction| = needed, the larger root.
        let along = dot(between, direction);
        let t = -along + (along * along - dot(between, between) + needed * needed).max(0.0).sqrt();
        push = add(push, scale(direction, t.max(1e-4)));
    }
    push
}

fn add_tracks(a: &[[f32; 3]], b: &[[f32; 3]]) -> Vec<[f32; 3]> {
    a.iter().zip(b).map(|(&x, &y)| add(x, y)).collect()
}

/// Moves every joint and the root of `dancer` by `shift[f]` in each frame.
pub(super) fn translate(dancer: &mut DancerMotion, shift: &[[f32; 3]]) {
    let joints = dancer.skeleton.joint_count();
    for (f, &offset) in shift.iter().enumerate().take(dancer.frame_count()) {
        if offset == [0.0; 3] {
            continue;
        }
        dancer.root_translation[f] = add(dancer.root_translation[f], offset);
        for p in &mut dancer.positions[f * joints..(f + 1) * joints] {
            *p = add(*p, offset);
        }
    }
}
