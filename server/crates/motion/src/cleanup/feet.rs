//! Feet on the floor and locked while planted, the legs solved by two-bone IK so the pelvis and
//! the upper body keep their motion (after Kovar, Schreiner and Gleicher, "Footskate cleanup for
//! motion capture editing", SCA 2002), the pelvis lowered only where a stretched leg cannot reach
//! its locked foot.
//!
//! Per leg (hip → knee → ankle → toe joint):
//! 1. **Footplants** are runs of frames where the model marks the ankle or toe in contact and the
//!    toe moves slower than [`PLANT_MAX_SPEED_M_S`] horizontally (a flagged foot that moves fast
//!    is a misprediction, not a plant), at least [`MIN_PLANT_FRAMES`] long. The flags alone say
//!    when a foot lands, not its height: a sampled dance keeps its feet within InterGen's contact
//!    heights on 85–96% of frames, gliding between steps, and holding every low, slow frame
//!    locked the legs for 73–90% of the dance and broke its step tempo.
//! 2. Each plant holds the **whole foot**: one ankle position (the mean over the plant, at no less
//!    than the ankle's flat-foot height) and one foot orientation (the mean over the plant).
//! 3. Outside plants the ankle follows its own path, raised to flat-foot height where it sinks
//!    and smoothed over ±[`SMOOTHING_RADIUS`] frames (the sampler's jitter out, landings kept in
//!    time), moved by a correction that carries the foot from one plant's hold to the next: what
//!    the hold changes at a plant's last frame eases into what the next one changes at its first
//!    over the whole swing between them (smoothstep), and in or out over [`SWING_EASE_FRAMES`] before
//!    the first plant and after the last. So the foot keeps its own speed profile and lands when
//!    the model lands it, and a foot that slid while planted does not catch up its slide in a few
//!    frames after the plant (which added acceleration). The hold itself eases in over the
//!    plant's first [`LANDING_FRAMES`] frames.
//! 4. The sole (the glTF body's foot, [`crate::body`]) is kept above the floor: a sinking tip
//!    turns the foot up about the ankle, then a sinking heel raises the ankle, by amounts ramped
//!    over ±[`LIFT_RADIUS`] frames (no snap), never into a landed plant's frames.
//! 5. **Reach**: where a hold is beyond the leg's reach from its hip (the pelvis rose or moved on
//!    during a long plant), the pelvis comes down by the least amount that lets the leg reach,
//!    eased over ±[`PELVIS_EASE_FRAMES`] ([`pelvis_sink`]); a hold that would need more than
//!    [`MAX_PELVIS_SINK_M`] is let go there (the plant split, [`plan_legs`]): the foot was sliding
//!    with the body, and holding it would only drag it.
//! 6. **Two-bone IK** ([`limb::reach`]) places the knee on the side the leg bends to (smoothed
//!    over the same frames as the ankle, so no knee flips or flutters).

use super::filter::{smooth_envelope, triangle};
use super::limb::{self, Chain};
use super::CleanupReport;
use crate::body::{self, Sole};
use crate::dance::DancerMotion;
use crate::rotation::{add, nlerp, norm, scale, sub, Mat3};

/// A planted toe moves slower than this horizontally, m/s. Real plants slide at a median of
/// 0.14–0.20 m/s under the InterGen contact rule, whose own bound is 0.95 m/s; a little above that
/// also catches the hurried plants of a sampled dance, while a swinging foot is faster still.
pub const PLANT_MAX_SPEED_M_S: f32 = 1.2;
/// Shortest footplant, frames (0.1 s at 30 fps): a single flagged frame is noise.
pub const MIN_PLANT_FRAMES: usize = 3;
/// Frames over which a plant's correction of the free leg eases in before the first plant and
/// out after the last (between two plants it eases over the whole swing).
pub const SWING_EASE_FRAMES: usize = 15;
/// Frames at the start of a plant over which the foot comes to rest: it lands when the model
/// lands it (a hold blended in before the plant would stop the foot early and move every landing
/// ahead of the beat), and keeps its own deceleration for these frames.
pub const LANDING_FRAMES: usize = 3;
/// Half-width of the smoothing of the free ankle path and of the knee's bend side, frames: the
/// sampler's frame-to-frame jitter out, at the price of rounding the turns of fast swings by up
/// to 3.5 cm.
pub const SMOOTHING_RADIUS: usize = 2;
/// Frames over which a sole lift (tip turned up, heel raised) ramps in and out.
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

/// What both legs of one dancer are asked to do (left, right): the ankle targets and foot
/// rotations of every frame, the soles already kept above the floor, and the footplants that
/// hold them.
pub(super) struct LegPlan {
    legs: [LegTargets; 2],
    /// The footplants held: those found, less the frames no leg could reach (see [`plan_legs`]).
    pub plants: Plants,
    /// Leg-frames whose ankle or toe joint was under the floor before the clean-up.
    floor_lifts: usize,
}

/// Plans both legs of one dancer: holds over `plants`, the free paths elsewhere, soles above the
/// floor (see the module doc). `global`: per frame, the dancer's global joint rotations.
///
/// A plant frame whose hold is out of the leg's reach even with the pelvis down by
/// [`MAX_PELVIS_SINK_M`] is let go (the plant split there, pieces shorter than
/// [`MIN_PLANT_FRAMES`] dropped), and the legs planned again: a flagged foot the body has left
/// far behind was sliding with it, not planted, and holding it would drag it anyway.
pub(super) fn plan_legs(motion: &DancerMotion, global: &[Vec<Mat3>], plants: &Plants, kept_frames: usize) -> LegPlan {
    let rest = body::rest_positions(&motion.skeleton);
    let plan_leg = |side: usize, plants: &[std::ops::Range<usize>]| {
        let leg = LEGS[side];
        let (ankle, toe) = (leg.chain.end, leg.toe);
        let flat_ankle_height = (rest[ankle][1] - rest[toe][1]).max(0.0);
        let mut targets = leg_targets(motion, global, leg, plants, flat_ankle_height, kept_frames);
        let mut held = vec![false; motion.frame_count()];
        for plant in plants {
            held[(plant.start + LANDING_FRAMES).min(plant.end)..plant.end].fill(true);
        }
        lift_soles(&mut targets, &body::sole(&rest, ankle, toe), motion.skeleton.offsets[toe], &held);
        targets
    };
    let plants = [0, 1].map(|side| {
        // Each split moves the anchors of the pieces (the mean over fewer frames), so a piece
        // may again hold out of reach: split until none does.
        // A piece that still holds out of reach after the last pass is let go whole.
        let mut plants = plants[side].clone();
        for pass in 0..=MAX_SPLIT_PASSES {
            let targets = plan_leg(side, &plants);
            let reachable = |f: usize| sink_needed(motion, LEGS[side], &targets, f) <= MAX_PELVIS_SINK_M;
            let holds = |plant: &std::ops::Range<usize>, f: usize| f < plant.start + LANDING_FRAMES || reachable(f);
            let split: Vec<_> = if pass < MAX_SPLIT_PASSES {
                plants.iter().flat_map(|plant| runs(plant.clone().filter(|&f| holds(plant, f)))).collect()
            } else {
                plants.iter().filter(|plant| (plant.start..plant.end).all(|f| holds(plant, f))).cloned().collect()
            };
            if split == plants {
                break;
            }
            plants = split;
        }
        plants
    });
    LegPlan {
        legs: [0, 1].map(|side| plan_leg(side, &plants[side])),
        floor_lifts: (kept_frames..motion.frame_count())
            .flat_map(|f| {
                LEGS.map(|leg| [leg.chain.end, leg.toe].iter().any(|&j| motion.frame_positions(f)[j][1] < 0.0))
            })
            .filter(|&under| under)
            .count(),
        plants,
    }
}

/// Most times a leg's plants are split where their holds are out of reach. A split moves the
/// piece's anchor a little, so the frame next to the cut can fall out of reach in turn: on the
/// 70 dances of the cleaned evaluation a leg needed up to 9 passes.
const MAX_SPLIT_PASSES: usize = 16;

/// The runs of consecutive frames in `frames` (ascending) at least [`MIN_PLANT_FRAMES`] long.
fn runs(frames: impl Iterator<Item = usize>) -> Vec<std::ops::Range<usize>> {
    let mut runs: Vec<std::ops::Range<usize>> = Vec::new();
    for f in frames {
        match runs.last_mut() {
            Some(run) if run.end == f => run.end = f + 1,
            _ => runs.push(f..f + 1),
        }
    }
    runs.retain(|run| run.len() >= MIN_PLANT_FRAMES);
    runs
}

/// How far the pelvis must come down in frame `f` for `leg` to reach its target ankle (metres,
/// less [`SINK_SLACK_M`]; ≤ 0 where it reaches). A target further across than the leg is long
/// needs the hip at its height.
fn sink_needed(motion: &DancerMotion, leg: Leg, targets: &LegTargets, f: usize) -> f32 {
    let offsets = &motion.skeleton.offsets;
    let chain = leg.chain;
    let reach = (norm(offsets[chain.middle]) + norm(offsets[chain.end])) * limb::MAX_REACH;
    let hip = motion.frame_positions(f)[chain.root];
    let target = targets.ankle[f];
    let across = (hip[0] - target[0]).hypot(hip[2] - target[2]).min(reach);
    (hip[1] - target[1]) - (reach * reach - across * across).sqrt() - SINK_SLACK_M
}

/// How far the pelvis sinks in each frame (metres, ≥ 0) so that every locked ankle of `plan` is
/// within the leg's reach of its hip: the least drop that does it, eased in and out over
/// ±[`PELVIS_EASE_FRAMES`]. Zero wherever the legs reach (almost every frame). Without it a
/// pelvis that rises during a long plant drags the stretched leg's foot along the floor after it.
/// Frames before `kept_frames` do not sink.
pub(super) fn pelvis_sink(motion: &DancerMotion, plan: &LegPlan, kept_frames: usize) -> Vec<f32> {
    let mut need = vec![0.0f32; motion.frame_count()];
    for ((&leg, targets), plants) in LEGS.iter().zip(&plan.legs).zip(&plan.plants) {
        for f in plants.iter().flat_map(|plant| plant.start + LANDING_FRAMES..plant.end) {
            need[f] = need[f].max(sink_needed(motion, leg, targets, f).min(MAX_PELVIS_SINK_M));
        }
    }
    let mut sink = smooth_envelope(&need, PELVIS_EASE_FRAMES);
    let kept = kept_frames.min(sink.len());
    sink[..kept].fill(0.0);
    sink
}

/// The deepest the pelvis sinks for a locked foot, metres: a hold that needs more is let go
/// rather than the body crouch visibly.
pub const MAX_PELVIS_SINK_M: f32 = 0.08;
/// Frames over which a pelvis sink eases in and out (0.2 s at 30 fps).
pub const PELVIS_EASE_FRAMES: usize = 6;
/// A locked ankle this close beyond the leg's reach keeps the pelvis where it is, metres: a
/// standing leg is often straight (a millimetre past the IK's longest reach, which keeps a little
/// bend), and lowering the hips for it would bend the knee by centimetres. The foot lags by at
/// most this.
const SINK_SLACK_M: f32 = 0.001;

/// Solves both legs of one dancer in `global` (per frame, global joint rotations; `positions`
/// are those of `motion`, moved by any pelvis sink) to `plan`. Frames before `kept_frames`
/// are left as they are, and a plant they end in stays where they leave the foot.
pub(super) fn clean_feet(
    motion: &DancerMotion,
    global: &mut [Vec<Mat3>],
    plan: &LegPlan,
    kept_frames: usize,
) -> CleanupReport {
    let frames = motion.frame_count();
    let offsets = &motion.skeleton.offsets;
    let rest = body::rest_positions(&motion.skeleton);
    let report = CleanupReport {
        plants: plan.plants.iter().map(Vec::len).sum(),
        locked_leg_frames: plan.plants.iter().flatten().map(|run| run.len()).sum(),
        floor_lifts: plan.floor_lifts,
        ..CleanupReport::default()
    };
    for (leg, targets) in LEGS.into_iter().zip(&plan.legs) {
        let (ankle, toe) = (leg.chain.end, leg.toe);
        let sole = body::sole(&rest, ankle, toe);
        let toe_local: Vec<Mat3> = global.iter().map(|frame| frame[ankle].transpose().mul(&frame[toe])).collect();
        let poles: Vec<[f32; 3]> = (0..frames)
            .map(|f| {
                let positions = motion.frame_positions(f);
                limb::bend_direction(positions, leg.chain, sub(positions[toe], positions[ankle]))
            })
            .collect();
        let poles = triangle(&poles, SMOOTHING_RADIUS);
        for f in kept_frames..frames {
            let positions = motion.frame_positions(f);
            let unchanged = norm(sub(targets.ankle[f], positions[ankle])) < 1e-5 && targets.foot[f] == global[f][ankle];
            if unchanged {
                continue; // a free leg above the floor keeps its exact pose
            }
            let frame = &mut global[f];
            let reached = limb::reach(offsets, leg.chain, positions, frame, targets.ankle[f], poles[f]);
            let rotation = lifted_to_floor(&sole, offsets[toe], targets.foot[f], reached);
            // The toe joint's own rotation follows the foot's change.
            frame[toe] = rotation.mul(&toe_local[f]);
            frame[ankle] = rotation;
        }
    }
    report
}

/// A locked foot moving no faster than this is still, m/s.
pub const STILL_M_S: f32 = 0.02;

/// How still the locked feet of `motion` (as it is now) are: the fastest horizontal speed of an
/// ankle or toe joint from the end of its landing frames to the end of its plant (m/s), and the
/// share of those frame steps at most [`STILL_M_S`]. A toe may move while its ankle holds: the
/// foot turns up about the ankle where the sole would sink next to the plant.
pub(super) fn locked_speeds(motion: &DancerMotion, plants: &Plants, fps: f32) -> (f32, f32) {
    let joints = motion.skeleton.joint_count();
    let (mut fastest, mut still, mut steps) = (0.0f32, 0usize, 0usize);
    for (leg, plants) in LEGS.iter().zip(plants) {
        for plant in plants {
            for f in plant.start + LANDING_FRAMES..plant.end.saturating_sub(1) {
                for j in [leg.chain.end, leg.toe] {
                    let (a, b) = (motion.positions[f * joints + j], motion.positions[(f + 1) * joints + j]);
                    let speed = (b[0] - a[0]).hypot(b[2] - a[2]) * fps;
                    fastest = fastest.max(speed);
                    still += usize::from(speed <= STILL_M_S);
                    steps += 1;
                }
            }
        }
    }
    (fastest, if steps == 0 { 1.0 } else { still as f32 / steps as f32 })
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
    let planted: Vec<bool> = (0..frames)
        .map(|f| {
            let flags = motion.foot_contacts[f];
            (flags[leg.ankle_flag] || flags[leg.toe_flag]) && horizontal_speed(f) < PLANT_MAX_SPEED_M_S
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

/// The ankle position and foot rotation of every frame: held during plants, the leg's own path
/// (smoothed, raised to the floor) moved by a correction elsewhere. The correction is what a plant
/// changes at its ends (its anchor minus the free path at its first and last frame, for the
/// position; the hold turned off the free foot, for the rotation), eased from one plant's end to
/// the next plant's start over the whole swing between them (smoothstep, zero slope at both ends),
/// and from or to nothing over at most [`SWING_EASE_FRAMES`] before the first plant and after the
/// last. The foot keeps its own speed profile, so it lands when the model lands it; a correction
/// spread over the swing changes its acceleration far less than one caught up in a few frames.
/// Over a plant's first [`LANDING_FRAMES`] the corrected path eases into the anchor.
fn leg_targets(
    motion: &DancerMotion,
    global: &[Vec<Mat3>],
    leg: Leg,
    plants: &[std::ops::Range<usize>],
    flat_ankle_height: f32,
    kept_frames: usize,
) -> LegTargets {
    let frames = motion.frame_count();
    let joints = motion.skeleton.joint_count();
    let ankle_joint = leg.chain.end;
    let ankle = |f: usize| motion.positions[f * joints + ankle_joint];
    let free_path: Vec<[f32; 3]> = (0..frames)
        .map(|f| {
            let mut p = ankle(f);
            p[1] = p[1].max(flat_ankle_height);
            p
        })
        .collect();
    let free = LegTargets {
        ankle: triangle(&free_path, SMOOTHING_RADIUS),
        foot: global.iter().map(|frame| frame[ankle_joint]).collect(),
    };
    let mut targets = LegTargets { ankle: free.ankle.clone(), foot: free.foot.clone() };
    // Each plant's anchor, and its corrections at its first and last frame.
    let holds: Vec<Hold> = plants
        .iter()
        .map(|plant| {
            let continued = plant.start == kept_frames && kept_frames > 0;
            let (anchor, foot) = if continued {
                // A plant at the first cleaned frame: the foot stays where the kept frames leave it.
                (ankle(kept_frames - 1), global[kept_frames - 1][ankle_joint])
            } else {
                let n = plant.len() as f32;
                let mean = plant.clone().map(ankle).fold([0.0; 3], add);
                let position = [mean[0] / n, (mean[1] / n).max(flat_ankle_height), mean[2] / n];
                (position, Mat3::mean(plant.clone().map(|f| global[f][ankle_joint])))
            };
            let correction =
                |f: usize| Correction { shift: sub(anchor, free.ankle[f]), turn: foot.mul(&free.foot[f].transpose()) };
            Hold {
                plant: plant.clone(),
                continued,
                anchor,
                foot,
                first: correction(plant.start),
                last: correction(plant.end - 1),
            }
        })
        .collect();
    // The swings: from the previous plant's last frame (or nothing) to the next plant's first (or nothing).
    let none = Correction { shift: [0.0; 3], turn: Mat3::IDENTITY };
    let mut swings = Vec::new();
    let mut from = (kept_frames.saturating_sub(1), none, true);
    for hold in &holds {
        swings.push((from, (hold.plant.start, hold.first, false)));
        from = (hold.plant.end - 1, hold.last, false);
    }
    swings.push((from, (frames, none, true)));
    for ((start, before, free_before), (end, after, free_after)) in swings {
        // An end with no plant is reached SWING_EASE_FRAMES away from the plant at the other end.
        let start = if free_before { start.max(end.saturating_sub(SWING_EASE_FRAMES + 1)) } else { start };
        let end = if free_after { end.min(start + SWING_EASE_FRAMES + 1) } else { end };
        for f in start.max(kept_frames)..end.min(frames) {
            let x = smoothstep((f - start) as f32 / (end - start) as f32);
            let shift = add(scale(before.shift, 1.0 - x), scale(after.shift, x));
            targets.ankle[f] = add(free.ankle[f], shift);
            targets.foot[f] = nlerp(&before.turn, &after.turn, x).mul(&free.foot[f]);
        }
    }
    for hold in &holds {
        for f in hold.plant.clone() {
            let landed =
                if hold.continued { 1.0 } else { (f - hold.plant.start + 1) as f32 / (LANDING_FRAMES + 1) as f32 };
            let w = smoothstep(landed);
            let landing = (add(free.ankle[f], hold.first.shift), hold.first.turn.mul(&free.foot[f]));
            targets.ankle[f] = add(scale(hold.anchor, w), scale(landing.0, 1.0 - w));
            targets.foot[f] = nlerp(&landing.1, &hold.foot, w);
        }
    }
    targets
}

/// A footplant and where it holds the foot.
struct Hold {
    plant: std::ops::Range<usize>,
    /// It starts where the kept frames end, and holds the foot where they leave it.
    continued: bool,
    anchor: [f32; 3],
    foot: Mat3,
    /// The correction of the free leg at the plant's first and last frame.
    first: Correction,
    last: Correction,
}

/// What a target changes of the free leg: the ankle moved by `shift` (metres), the foot turned by
/// `turn` (global, applied before the free foot's rotation).
#[derive(Clone, Copy)]
struct Correction {
    shift: [f32; 3],
    turn: Mat3,
}

/// `3x² − 2x³` of `x` clamped to [0, 1]: an ease with zero slope at both ends.
fn smoothstep(x: f32) -> f32 {
    let x = x.clamp(0.0, 1.0);
    x * x * (3.0 - 2.0 * x)
}

/// Keeps the target soles above the floor: a toe that would sink turns the foot up about the
/// ankle, then a heel that would sink raises the ankle, each by as much as needed, ramped over
/// ±[`LIFT_RADIUS`] frames. The ramps stay out of the frames where `held` (a landed foot): a
/// lift the swing next to a plant needs does not move the locked foot.
fn lift_soles(targets: &mut LegTargets, sole: &Sole, toe_offset: [f32; 3], held: &[bool]) {
    let frames = targets.ankle.len();
    let rises = |need: Vec<f32>| {
        let envelope = smooth_envelope(&need, LIFT_RADIUS);
        (0..frames).map(move |f| if held[f] { need[f] } else { envelope[f] })
    };
    // The toe first: turning the foot up lowers the heel, raising the ankle lifts every corner.
    let toe_need =
        (0..frames).map(|f| (-body::lowest_corners(sole, targets.ankle[f], &targets.foot[f]).1).max(0.0)).collect();
    for (rotation, rise) in targets.foot.iter_mut().zip(rises(toe_need)) {
        if rise > 0.0 {
            *rotation = raise_tip(rotation, sole, toe_offset, rise);
        }
    }
    let heel_need =
        (0..frames).map(|f| (-body::lowest_corners(sole, targets.ankle[f], &targets.foot[f]).0).max(0.0)).collect();
    for (ankle, rise) in targets.ankle.iter_mut().zip(rises(heel_need)) {
        ankle[1] += rise;
    }
}

/// `rotation` (the foot's global rotation) unless, with the ankle at `ankle`, a tip corner of the
/// sole is under the floor; then turned up about the ankle by as much.
fn lifted_to_floor(sole: &Sole, toe_offset: [f32; 3], rotation: Mat3, ankle: [f32; 3]) -> Mat3 {
    let deficit = -body::lowest_corners(sole, ankle, &rotation).1;
    if deficit <= 0.0 {
        return rotation;
    }
    raise_tip(&rotation, sole, toe_offset, deficit)
}

/// `rotation` turned up about the ankle so the sole's tip rises by about `rise`: the toe joint
/// rises by `rise` scaled by its share of the heel-to-tip length (the tip is further out).
fn raise_tip(rotation: &Mat3, sole: &Sole, toe_offset: [f32; 3], rise: f32) -> Mat3 {
    let toe = rotation.apply(toe_offset);
    let reach = (sole.heel_to_toe + body::TOE_TIP_M - body::HEEL_M).max(norm(toe));
    raise_toe(rotation, toe, toe[1] + rise * norm(toe) / reach)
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
