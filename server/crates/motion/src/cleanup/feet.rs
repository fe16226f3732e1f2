//! Feet on the floor and locked while planted, the legs solved by two-bone IK so the pelvis and
//! the upper body keep their motion (after Kovar, Schreiner and Gleicher, "Footskate cleanup for
//! motion capture editing", SCA 2002, without moving the root).
//!
//! Per leg (hip → knee → ankle → toe joint):
//! 1. **Footplants** are runs of frames where the model marks the ankle or toe in contact, or
//!    either is lower than InterGen's contact heights ([`CONTACT_HEIGHT_M`]), and the toe moves
//!    slower than [`PLANT_MAX_SPEED_M_S`] horizontally (a flagged foot that moves fast is a
//!    misprediction, not a plant), at least [`MIN_PLANT_FRAMES`] long.
//! 2. Each plant holds the **whole foot**: one ankle position (the mean over the plant, at no less
//!    than the ankle's flat-foot height) and one foot orientation (the mean over the plant).
//! 3. Outside plants the ankle follows its own path, raised to flat-foot height where it sinks
//!    and smoothed over ±[`SMOOTHING_RADIUS`] frames (the sampler's jitter out, landings kept in
//!    time); [`BLEND_FRAMES`] frames either side of a plant blend from it to the plant's hold
//!    (smoothstep), so constraints switching on and off do not pop.
//! 4. The sole (the glTF body's foot, [`crate::body`]) is kept above the floor: a sinking heel
//!    raises the ankle, a sinking toe or tip turns the foot up about the ankle, by amounts ramped
//!    over ±[`LIFT_RADIUS`] frames (no snap).
//! 5. **Two-bone IK** ([`limb::reach`]) places the knee on the side the leg bends to (smoothed
//!    over the same frames as the ankle, so no knee flips or flutters).

use super::filter::{smooth_envelope, triangle};
use super::limb::{self, Chain};
use super::CleanupReport;
use crate::body::{self, Sole};
use crate::contact_metrics::CONTACT_HEIGHT_M;
use crate::dance::DancerMotion;
use crate::rotation::{add, nlerp, norm, scale, sub, Mat3};

/// A planted toe moves slower than this horizontally, m/s. Real plants slide at a median of
/// 0.14–0.20 m/s under the InterGen contact rule, whose own bound is 0.95 m/s; a little above that
/// also catches the hurried plants of a sampled dance, while a swinging foot is faster still.
pub const PLANT_MAX_SPEED_M_S: f32 = 1.2;
/// Shortest footplant, frames (0.1 s at 30 fps): a single flagged frame is noise.
pub const MIN_PLANT_FRAMES: usize = 3;
/// Frames either side of a plant over which the leg blends between free and locked.
pub const BLEND_FRAMES: usize = 5;
/// Half-width of the smoothing of the free ankle path and of the knee's bend side, frames: the
/// sampler's frame-to-frame jitter out, at the price of rounding the turns of fast swings by up
/// to 3 cm.
pub const SMOOTHING_RADIUS: usize = 2;
/// Frames over which a toe lift ramps in and out.
pub const LIFT_RADIUS: usize = 3;

/// The joints of one leg in SMPL order, and the contact flags (`DancerMotion::foot_contacts`
/// columns) of its ankle and toe.
#[derive(Debug, Clone, Copy)]
struct Leg {
    chain: Chain,
    toe: usize,
    ankle_flag: usize,
    toe_flag: usize,
}

const LEGS: [Leg; 2] = [
    Leg { chain: Chain { root: 1, middle: 4, end: 7 }, toe: 10, ankle_flag: 0, toe_flag: 1 },
    Leg { chain: Chain { root: 2, middle: 5, end: 8 }, toe: 11, ankle_flag: 2, toe_flag: 3 },
];

/// The highest joint index the feet read.
pub(super) const LAST_LEG_JOINT: usize = 11;

/// The footplants of each leg (left, right): frame ranges.
pub(super) type Plants = [Vec<std::ops::Range<usize>>; 2];

/// The footplants of `motion`'s legs (see the module doc), from `kept_frames` on.
pub(super) fn find_plants(motion: &DancerMotion, fps: f32, kept_frames: usize) -> Plants {
    LEGS.map(|leg| {
        footplants(motion, leg, fps)
            .into_iter()
            .filter(|plant| plant.end > kept_frames)
            .map(|plant| plant.start.max(kept_frames)..plant.end)
            .collect()
    })
}

/// Cleans both legs of one dancer in `global` (per frame, global joint rotations; `positions`
/// are those of `motion` before), holding the feet over `plants`. Frames before `kept_frames`
/// are left as they are, and a plant they end in stays where they leave the foot.
pub(super) fn clean_feet(
    motion: &DancerMotion,
    global: &mut [Vec<Mat3>],
    plants: &Plants,
    kept_frames: usize,
) -> CleanupReport {
    let frames = motion.frame_count();
    let offsets = &motion.skeleton.offsets;
    let rest = body::rest_positions(&motion.skeleton);
    let mut report = CleanupReport::default();
    for (leg, plants) in LEGS.into_iter().zip(plants) {
        let (ankle, toe) = (leg.chain.end, leg.toe);
        let flat_ankle_height = (rest[ankle][1] - rest[toe][1]).max(0.0);
        report.plants += plants.len();
        report.locked_leg_frames += plants.iter().map(|run| run.len()).sum::<usize>();
        let mut targets = leg_targets(motion, global, leg, plants, flat_ankle_height, kept_frames);
        let foot = Foot {
            sole: body::sole(&rest, ankle, toe),
            toe_offset: offsets[toe],
            toe_local: global.iter().map(|frame| frame[ankle].transpose().mul(&frame[toe])).collect(),
        };
        lift_soles(&mut targets, &foot);
        let poles: Vec<[f32; 3]> = (0..frames)
            .map(|f| {
                let positions = motion.frame_positions(f);
                limb::bend_direction(positions, leg.chain, sub(positions[toe], positions[ankle]))
            })
            .collect();
        let poles = triangle(&poles, SMOOTHING_RADIUS);
        for f in kept_frames..frames {
            let positions = motion.frame_positions(f);
            report.floor_lifts += usize::from(positions[ankle][1] < 0.0 || positions[toe][1] < 0.0);
            let unchanged = norm(sub(targets.ankle[f], positions[ankle])) < 1e-5 && targets.foot[f] == global[f][ankle];
            if unchanged {
                continue; // a free leg above the floor keeps its exact pose
            }
            let frame = &mut global[f];
            let reached = limb::reach(offsets, leg.chain, positions, frame, targets.ankle[f], poles[f]);
            let rotation = lifted_to_floor(&foot, f, targets.foot[f], reached);
            // The toe joint's own rotation follows the foot's change.
            frame[toe] = rotation.mul(&foot.toe_local[f]);
            frame[ankle] = rotation;
        }
    }
    report
}

/// What one leg is asked to do, per frame.
struct LegTargets {
    /// Where the ankle goes, metres.
    ankle: Vec<[f32; 3]>,
    /// The foot's global rotation.
    foot: Vec<Mat3>,
}

/// The leg's footplants: frame ranges, each at least [`MIN_PLANT_FRAMES`] long.
fn footplants(motion: &DancerMotion, leg: Leg, fps: f32) -> Vec<std::ops::Range<usize>> {
    let frames = motion.frame_count();
    let joints = motion.skeleton.joint_count();
    let toe = |f: usize| motion.positions[f * joints + leg.toe];
    let horizontal_speed = |f: usize| {
        let (a, b) = if f + 1 < frames { (toe(f), toe(f + 1)) } else { (toe(f.saturating_sub(1)), toe(f)) };
        ((b[0] - a[0]).powi(2) + (b[2] - a[2]).powi(2)).sqrt() * fps
    };
    let low = |f: usize| {
        let at = |j: usize| motion.positions[f * joints + j][1];
        at(leg.chain.end) < CONTACT_HEIGHT_M[0] || at(leg.toe) < CONTACT_HEIGHT_M[1]
    };
    let planted: Vec<bool> = (0..frames)
        .map(|f| {
            let flags = motion.foot_contacts[f];
            (flags[leg.ankle_flag] || flags[leg.toe_flag] || low(f)) && horizontal_speed(f) < PLANT_MAX_SPEED_M_S
        })
        .collect();
    let mut runs = Vec::new();
    let mut start = None;
    for f in 0..=frames {
        match (start, planted.get(f).copied().unwrap_or(false)) {
            (None, true) => start = Some(f),
            (Some(s), false) => {
                if f - s >= MIN_PLANT_FRAMES {
                    runs.push(s..f);
                }
                start = None;
            }
            _ => {}
        }
    }
    runs
}

/// The ankle position and foot rotation of every frame: held during plants, the leg's own
/// (smoothed, raised to the floor) elsewhere, blended between the two near each plant.
fn leg_targets(
    motion: &DancerMotion,
    global: &[Vec<Mat3>],
    leg: Leg,
    plants: &[std::ops::Range<usize>],
    flat_ankle_height: f32,
    kept_frames: usize,
) -> LegTargets {
    let joints = motion.skeleton.joint_count();
    let ankle_joint = leg.chain.end;
    let ankle = |f: usize| motion.positions[f * joints + ankle_joint];
    let free_path: Vec<[f32; 3]> = (0..motion.frame_count())
        .map(|f| {
            let mut p = ankle(f);
            p[1] = p[1].max(flat_ankle_height);
            p
        })
        .collect();
    let mut targets = LegTargets {
        ankle: triangle(&free_path, SMOOTHING_RADIUS),
        foot: global.iter().map(|frame| frame[ankle_joint]).collect(),
    };
    // (distance to the nearest plant, its hold) per frame.
    let mut nearest: Vec<Option<(usize, [f32; 3], Mat3)>> = vec![None; targets.ankle.len()];
    for plant in plants {
        let n = plant.len() as f32;
        let (anchor, foot) = if plant.start == kept_frames && kept_frames > 0 {
            // A plant at the first cleaned frame: the foot stays where the kept frames leave it.
            (ankle(kept_frames - 1), global[kept_frames - 1][ankle_joint])
        } else {
            let mean = plant.clone().map(ankle).fold([0.0; 3], add);
            let position = [mean[0] / n, (mean[1] / n).max(flat_ankle_height), mean[2] / n];
            (position, Mat3::mean(plant.clone().map(|f| global[f][ankle_joint])))
        };
        let from = plant.start.saturating_sub(BLEND_FRAMES);
        let to = (plant.end + BLEND_FRAMES).min(targets.ankle.len());
        for f in from..to {
            let distance = if f < plant.start {
                plant.start - f
            } else if f >= plant.end {
                f + 1 - plant.end
            } else {
                0
            };
            if nearest[f].is_none_or(|(d, _, _)| distance < d) {
                nearest[f] = Some((distance, anchor, foot));
            }
        }
    }
    for (f, near) in nearest.into_iter().enumerate() {
        if let Some((distance, anchor, foot)) = near {
            let x = 1.0 - distance as f32 / (BLEND_FRAMES + 1) as f32;
            let w = x * x * (3.0 - 2.0 * x);
            targets.ankle[f] = add(scale(anchor, w), scale(targets.ankle[f], 1.0 - w));
            targets.foot[f] = nlerp(&targets.foot[f], &foot, w);
        }
    }
    targets
}

/// The sole of one leg's foot and the toe joint's rotation relative to the foot per frame: what
/// places the sole's corners (see [`crate::body`]) for a given ankle position and foot rotation.
struct Foot {
    sole: Sole,
    toe_offset: [f32; 3],
    toe_local: Vec<Mat3>,
}

impl Foot {
    /// The lowest heel corner and the lowest corner at or past the toe joint, for the ankle at
    /// `ankle` with global rotation `foot` in frame `f`, metres above the floor.
    fn lowest(&self, f: usize, ankle: [f32; 3], foot: &Mat3) -> (f32, f32) {
        let height = |o: [f32; 3]| ankle[1] + foot.apply(o)[1];
        let heel = height(self.sole.ankle_corners[0]).min(height(self.sole.ankle_corners[1]));
        let toe_joint = add(ankle, foot.apply(self.toe_offset));
        let toe_rotation = foot.mul(&self.toe_local[f]);
        let front = self.sole.ankle_corners[2..].iter().map(|&o| height(o));
        let tip = self.sole.toe_corners.iter().map(|&o| toe_joint[1] + toe_rotation.apply(o)[1]);
        (heel, front.chain(tip).fold(f32::INFINITY, f32::min))
    }
}

/// Keeps the target soles above the floor: a toe that would sink turns the foot up about the
/// ankle, then a heel that would sink raises the ankle, each by as much as needed, ramped over
/// ±[`LIFT_RADIUS`] frames.
fn lift_soles(targets: &mut LegTargets, foot: &Foot) {
    // The toe first: turning the foot up lowers the heel, raising the ankle lifts every corner.
    let frames = targets.ankle.len();
    let toe_need: Vec<f32> =
        (0..frames).map(|f| (-foot.lowest(f, targets.ankle[f], &targets.foot[f]).1).max(0.0)).collect();
    for (rotation, rise) in targets.foot.iter_mut().zip(smooth_envelope(&toe_need, LIFT_RADIUS)) {
        if rise > 0.0 {
            let toe = rotation.apply(foot.toe_offset);
            *rotation = raise_toe(rotation, toe, toe[1] + rise);
        }
    }
    let heel_need: Vec<f32> =
        (0..frames).map(|f| (-foot.lowest(f, targets.ankle[f], &targets.foot[f]).0).max(0.0)).collect();
    for (ankle, rise) in targets.ankle.iter_mut().zip(smooth_envelope(&heel_need, LIFT_RADIUS)) {
        ankle[1] += rise;
    }
}

/// `rotation` (the foot's global rotation) unless, with the ankle at `ankle`, a corner of the
/// sole at or past the toe joint is under the floor; then turned up about the ankle by as much.
fn lifted_to_floor(foot: &Foot, f: usize, rotation: Mat3, ankle: [f32; 3]) -> Mat3 {
    let deficit = -foot.lowest(f, ankle, &rotation).1;
    if deficit <= 0.0 {
        return rotation;
    }
    let toe = rotation.apply(foot.toe_offset);
    raise_toe(&rotation, toe, toe[1] + deficit)
}

/// `foot` turned about the ankle so its toe vector (now `toe`) has height `height` relative to the
/// ankle (clamped to the foot's length), keeping its heading.
fn raise_toe(foot: &Mat3, toe: [f32; 3], height: f32) -> Mat3 {
    let length = norm(toe);
    let rise = height.clamp(-length, length);
    let flat = (toe[0].powi(2) + toe[2].powi(2)).sqrt();
    let spread = (length * length - rise * rise).max(0.0).sqrt();
    let raised = if flat > 1e-6 { [toe[0] * spread / flat, rise, toe[2] * spread / flat] } else { [spread, rise, 0.0] };
    Mat3::swing(toe, raised).mul(foot)
}
