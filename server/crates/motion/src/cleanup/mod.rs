//! Contact clean-up of a generated duet, after the sampler and before every encoder: partners
//! that touch but never pass through each other, feet on the floor and locked while planted.
//!
//! # Stages, in order
//! 1. `partners`: the two bodies' capsules are pushed apart by moving the dancers
//!    horizontally, spread over neighbouring frames; held hands reach back to their holds.
//! 2. `feet`: footplants locked, feet and toes kept above the floor, legs by two-bone IK; the
//!    upper body keeps its pose, and the pelvis its motion except where it must come down (at
//!    most [`MAX_PELVIS_SINK_M`]) for a stretched leg to reach its locked foot (held hands reach
//!    back up by the same amount).
//!
//! Both work on global joint rotations; local rotations and positions are rebuilt once at the end
//! by forward kinematics, so `DancerMotion`'s invariant (positions = FK of rotations) holds.
//! Units: metres, Y up, floor y = 0; rotations rotate their children (glTF).

mod feet;
mod filter;
mod limb;
mod partners;

pub use feet::{
    LANDING_FRAMES, LIFT_RADIUS, MAX_PELVIS_SINK_M, MIN_PLANT_FRAMES, PELVIS_EASE_FRAMES, PLANT_MAX_SPEED_M_S,
    SMOOTHING_RADIUS, SWING_EASE_FRAMES,
};
pub use partners::{PartnerReport, RESOLVED_M, SPREAD_FRAMES, SPREAD_PASSES};

use crate::dance::DancerMotion;
use crate::kinematics::forward_kinematics;
use crate::rotation::Mat3;

/// What the clean-up did to one dancer's feet.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct CleanupReport {
    /// Leg-frames held by a footplant (both legs counted).
    pub locked_leg_frames: usize,
    /// Footplants found (both legs).
    pub plants: usize,
    /// Leg-frames whose raw ankle or toe joint was under the floor.
    pub floor_lifts: usize,
    /// The fastest a locked foot (ankle or toe joint, after its landing frames) moves
    /// horizontally, m/s.
    #[serde(default)]
    pub locked_speed_max_m_s: f32,
    /// Share of those frame steps where it moves at most 2 cm/s (1 with no locked frames).
    #[serde(default)]
    pub locked_still: f32,
    /// The deepest the pelvis was lowered for a locked foot the leg could not reach, metres.
    #[serde(default)]
    pub pelvis_sink_max_m: f32,
    /// Frames where the pelvis was lowered (by more than 1 mm).
    #[serde(default)]
    pub sunk_frames: usize,
}

/// The clean-up of a duet, as the dance documents record it.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Cleanup {
    /// `None` when the lead was given with the request: it comes back exactly as it was sent.
    pub lead: Option<CleanupReport>,
    pub follow: CleanupReport,
    /// The partners' separation.
    #[serde(default)]
    pub partners: PartnerReport,
}

/// Cleans `dance` (the lead too unless it was given) and records it in
/// `dance.generation.cleanup`. The first `kept_frames` frames stay as they are (a continued
/// dance's prefix, given with the request).
pub fn clean(dance: &mut crate::Dance, lead_given: bool, kept_frames: usize) {
    let fps = dance.fps;
    if dance.lead.skeleton.joint_count() <= feet::LAST_LEG_JOINT
        || dance.follow.skeleton.joint_count() <= feet::LAST_LEG_JOINT
    {
        dance.generation.cleanup =
            Some(Cleanup { lead: None, follow: CleanupReport::default(), partners: PartnerReport::default() });
        return;
    }
    // Locking feet and lifting them to the floor bends knees towards the partner again, so the
    // push is solved twice: on the dance as generated, then on the cleaned one for what its feet
    // brought back. Each round cleans the dance as generated, moved by the push so far, with
    // the same footplants and holds (found on the dance as generated).
    let raw = (dance.lead.clone(), dance.follow.clone());
    let plants = [&raw.0, &raw.1].map(|motion| feet::find_plants(motion, fps, kept_frames));
    let holds = partners::hold_weights(&raw.0, &raw.1);
    let mut push = vec![[0.0f32; 3]; dance.frame_count()];
    let mut held_wrist_frames = 0;
    let mut reports = (None, (CleanupReport::default(), feet::Plants::default()));
    for _ in 0..ROUNDS {
        let more = partners::push_apart(&dance.lead, &dance.follow, kept_frames);
        for (total, more) in push.iter_mut().zip(more) {
            *total = crate::rotation::add(*total, more);
        }
        let shifts = partners::shifts(&push, !lead_given);
        (dance.lead, dance.follow) = raw.clone();
        held_wrist_frames = 0;
        let mut clean_one = |motion: &mut DancerMotion, side: usize| {
            partners::translate(motion, &shifts[side]);
            let mut global = global_rotations(motion);
            let legs = feet::plan_legs(motion, &global, &plants[side], kept_frames);
            // A pelvis sink moves the whole body down, and the holding hands reach back up.
            let sink = feet::pelvis_sink(motion, &legs, kept_frames);
            let (pelvis_sink_max_m, sunk_frames) =
                (sink.iter().copied().fold(0.0, f32::max), sink.iter().filter(|&&d| d > 1e-3).count());
            let sink: Vec<[f32; 3]> = sink.into_iter().map(|d| [0.0, -d, 0.0]).collect();
            partners::translate(motion, &sink);
            let moved: Vec<[f32; 3]> =
                shifts[side].iter().zip(&sink).map(|(&a, &b)| crate::rotation::add(a, b)).collect();
            held_wrist_frames += partners::keep_holds(motion, &mut global, &holds[side], &moved);
            let report = CleanupReport {
                pelvis_sink_max_m,
                sunk_frames,
                ..feet::clean_feet(motion, &mut global, &legs, kept_frames)
            };
            rebuild(motion, &global);
            (report, legs.plants)
        };
        let lead = (!lead_given).then(|| clean_one(&mut dance.lead, 0));
        reports = (lead, clean_one(&mut dance.follow, 1));
    }
    // How still the locked feet are, measured once on the final motion.
    let (mut lead, mut follow) = reports;
    for (held, motion) in [(lead.as_mut(), &dance.lead), (Some(&mut follow), &dance.follow)] {
        if let Some((report, plants)) = held {
            (report.locked_speed_max_m_s, report.locked_still) = feet::locked_speeds(motion, plants, fps);
        }
    }
    let partners = PartnerReport::of(&push, held_wrist_frames);
    dance.generation.cleanup = Some(Cleanup { lead: lead.map(|(report, _)| report), follow: follow.0, partners });
}

/// Rounds of separation and feet (see [`clean`]).
const ROUNDS: usize = 2;

/// Per frame, the global rotation of every joint (forward kinematics of the local rotations).
fn global_rotations(motion: &DancerMotion) -> Vec<Vec<Mat3>> {
    (0..motion.frame_count())
        .map(|f| {
            let local: Vec<Mat3> = motion.frame_rotations(f).iter().map(|&q| Mat3::from_quat(q)).collect();
            forward_kinematics(&motion.skeleton, motion.root_translation[f], &local).global
        })
        .collect()
}

/// Local rotations back from `global`, then every position by forward kinematics.
fn rebuild(motion: &mut DancerMotion, global: &[Vec<Mat3>]) {
    let joints = motion.skeleton.joint_count();
    for (f, frame) in global.iter().enumerate() {
        for j in 1..joints {
            let parent = motion.skeleton.parents[j].unwrap_or(0);
            motion.local_rotations[f * joints + j] = frame[parent].transpose().mul(&frame[j]).to_quat();
        }
        let local: Vec<Mat3> = motion.frame_rotations(f).iter().map(|&q| Mat3::from_quat(q)).collect();
        let pose = forward_kinematics(&motion.skeleton, motion.root_translation[f], &local);
        motion.positions[f * joints..(f + 1) * joints].copy_from_slice(&pose.position);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::contact_metrics::{deepest_overlap, held_wrists};
    use crate::rotation::{add, dot, norm, scale, sub};
    use crate::skeleton::JOINT_COUNT;
    use crate::test_dancers::{self, posed_dancer, Pose};
    use crate::{Dance, MusicInfo};
    use feet::STILL_M_S;

    /// A figure 1.7 m tall with 0.84 m legs, upper arms down and forearms forward; `pose(f)` gives frame f's
    /// root translation, heading (radians about +Y) and local rotations to change.
    fn dancer(
        frames: usize,
        pose: impl Fn(usize) -> ([f32; 3], f32, Vec<(usize, Mat3)>),
        contact: bool,
    ) -> DancerMotion {
        let mut offsets = vec![[0.0; 3]; JOINT_COUNT];
        offsets[0] = [0.0, 0.95, 0.0];
        offsets[1] = [0.08, -0.05, 0.0];
        offsets[2] = [-0.08, -0.05, 0.0];
        offsets[4] = [0.0, -0.42, 0.0];
        offsets[5] = [0.0, -0.42, 0.0];
        offsets[7] = [0.0, -0.42, 0.0];
        offsets[8] = [0.0, -0.42, 0.0];
        offsets[10] = [0.0, -0.06, 0.12];
        offsets[11] = [0.0, -0.06, 0.12];
        offsets[3] = [0.0, 0.1, 0.0];
        offsets[6] = [0.0, 0.15, 0.0];
        offsets[9] = [0.0, 0.15, 0.0];
        offsets[12] = [0.0, 0.1, 0.0];
        offsets[15] = [0.0, 0.12, 0.0];
        offsets[13] = [0.07, 0.08, 0.0];
        offsets[14] = [-0.07, 0.08, 0.0];
        offsets[16] = [0.1, 0.0, 0.0];
        offsets[17] = [-0.1, 0.0, 0.0];
        offsets[18] = [0.0, -0.15, 0.0];
        offsets[19] = [0.0, -0.15, 0.0];
        offsets[20] = [0.0, 0.0, 0.16];
        offsets[21] = [0.0, 0.0, 0.16];
        posed_dancer(offsets, frames, |f| {
            let (root, heading, rotations) = pose(f);
            Pose { root, heading, rotations, contacts: [contact; 4] }
        })
    }

    fn duet(lead: DancerMotion, follow: DancerMotion) -> Dance {
        test_dancers::duet(lead, follow, MusicInfo { tempo_bpm: 120.0, beats_s: Vec::new(), duration_s: 1.0 })
    }

    /// A partner standing 20 m away: the feet are cleaned alone.
    fn far_partner(frames: usize) -> DancerMotion {
        dancer(frames, |_| ([20.0, 0.95, 0.0], 0.0, Vec::new()), false)
    }

    fn joint(motion: &DancerMotion, f: usize, j: usize) -> [f32; 3] {
        motion.positions[f * JOINT_COUNT + j]
    }

    fn horizontal(v: [f32; 3]) -> f32 {
        (v[0] * v[0] + v[2] * v[2]).sqrt()
    }

    #[test]
    fn a_sinking_planted_foot_is_lifted_to_the_floor_and_held_still() {
        // The pelvis sinks 8 cm and drifts 6 cm forward over a plant: the raw feet go under the
        // floor and slide with it.
        let frames = 20;
        let lead = dancer(frames, |f| ([0.0, 0.95 - 0.004 * f as f32, 0.003 * f as f32], 0.0, Vec::new()), true);
        let mut dance = duet(lead, far_partner(frames));
        let raw = dance.clone();
        assert!(joint(&raw.lead, 19, 10)[1] < -0.05, "the raw toe sinks");
        clean(&mut dance, false, 0);
        let report = dance.generation.cleanup.unwrap().lead.unwrap();
        assert_eq!(report.plants, 2);
        for f in 0..frames {
            for toe in [10, 11] {
                assert!(joint(&dance.lead, f, toe)[1] >= -1e-4, "frame {f}: toe {:?}", joint(&dance.lead, f, toe));
            }
            // The upper body keeps its motion.
            for j in [0, 9, 15, 20] {
                assert!(norm(sub(joint(&dance.lead, f, j), joint(&raw.lead, f, j))) < 1e-5);
            }
        }
        // Nor any corner of the soles (the glTF body's feet).
        let lowest = crate::contact_metrics::measure(&dance).lowest_foot_m;
        assert!(lowest >= -1e-4, "a sole corner reaches {lowest} m");
        assert!(crate::contact_metrics::measure(&raw).lowest_foot_m < -0.05);
        // Locked: once landed, the ankle and the toe stay put (under 2 cm/s) for the rest of the
        // plant, while the raw foot slides on at 9 cm/s.
        for j in [7, 10] {
            for f in LANDING_FRAMES..frames - 1 {
                let speed = horizontal(sub(joint(&dance.lead, f + 1, j), joint(&dance.lead, f, j))) * 30.0;
                assert!(speed < 0.02, "frame {f}: joint {j} moves at {speed} m/s");
            }
        }
    }

    #[test]
    fn a_rising_pelvis_sinks_as_little_as_a_locked_foot_needs() {
        // Standing with slightly bent legs (the raw ankles 5 cm low, held at flat-foot height),
        // then the pelvis rises 10 cm over the plant: the straight legs fall 1–2 cm short of the
        // held feet, which would drag them up and along.
        let frames = 40;
        let lead = dancer(
            frames,
            |f| ([0.0, 0.90 + 0.1 * (f.saturating_sub(10).min(20) as f32 / 20.0), 0.0], 0.0, Vec::new()),
            true,
        );
        let mut dance = duet(lead, far_partner(frames));
        let raw = dance.clone();
        clean(&mut dance, false, 0);
        let report = dance.generation.cleanup.unwrap().lead.unwrap();
        assert_eq!(report.plants, 2, "{report:?}");
        assert!(report.locked_speed_max_m_s <= STILL_M_S && report.locked_still == 1.0, "{report:?}");
        let mut deepest = 0.0f32;
        for f in 0..frames {
            let moved = sub(dance.lead.root_translation[f], raw.lead.root_translation[f]);
            assert!(moved[0] == 0.0 && moved[2] == 0.0 && moved[1] <= 0.0, "frame {f}: the pelvis moved {moved:?}");
            deepest = deepest.max(-moved[1]);
            if f < 5 {
                assert_eq!(moved[1], 0.0, "frame {f}: legs that reach keep the pelvis");
            }
        }
        // Hips at 0.95 m over ankles held at 6 cm need 0.89 m of leg, the legs are 0.84 m.
        assert!(deepest > 0.04 && deepest < 0.06, "the pelvis sank {deepest} m");
    }

    #[test]
    fn a_foot_the_body_leaves_behind_is_let_go_not_dragged() {
        // Flagged in contact the whole time while the body glides 1.2 m forward at 0.9 m/s (under
        // the plant speed bound): one hold cannot be reached, so the plant splits, and every held
        // piece is still.
        let frames = 40;
        let lead = dancer(frames, |f| ([0.0, 0.93, 0.03 * f as f32], 0.0, Vec::new()), true);
        let mut dance = duet(lead, far_partner(frames));
        clean(&mut dance, false, 0);
        let report = dance.generation.cleanup.unwrap().lead.unwrap();
        assert!(report.plants > 2, "{report:?}");
        assert!(report.locked_speed_max_m_s <= STILL_M_S, "{report:?}");
    }

    #[test]
    fn a_swinging_foot_follows_its_path_and_the_bend_keeps_its_side() {
        // The left leg swings in front, its foot off the floor, no contact: nothing to lock. Its
        // ankle follows its own (smoothed) path; its knee bends towards the toes, never back.
        let swing = |f: usize| Mat3::swing([0.0, -1.0, 0.0], [0.0, -1.0, 0.5 + 0.4 * (f as f32 * 0.3).sin().powi(2)]);
        let lead = dancer(30, |f| ([0.0, 0.95, 0.0], 0.0, vec![(1, swing(f))]), false);
        let mut dance = duet(lead, far_partner(30));
        let raw = dance.clone();
        clean(&mut dance, false, 0);
        // No foot is flagged in contact, so none is locked: the standing right foot, low and
        // still, keeps its place by itself (below), and the swinging left foot follows its path.
        assert_eq!(dance.generation.cleanup.unwrap().lead.unwrap().plants, 0);
        let (cleaned, raw) = (&dance.lead, &raw.lead);
        for f in 0..30 {
            let ankle_moved = norm(sub(joint(cleaned, f, 7), joint(raw, f, 7)));
            // The smoothing rounds a swing this fast (a 0.35 s period) by up to 3.5 cm at its turns.
            assert!(ankle_moved < 0.035, "frame {f}: the swinging ankle moved {ankle_moved} m");
            let (hip, knee, ankle) = (joint(cleaned, f, 1), joint(cleaned, f, 4), joint(cleaned, f, 7));
            let toes = sub(joint(cleaned, f, 10), ankle);
            let bend = sub(knee, add(hip, scale(sub(ankle, hip), 0.5)));
            assert!(dot(bend, toes) >= 0.0, "frame {f}: the knee bends backwards");
            for j in [5, 8, 11] {
                let moved = norm(sub(joint(cleaned, f, j), joint(raw, f, j)));
                assert!(moved < 1e-4, "frame {f}: the standing leg's joint {j} moved {moved} m");
            }
        }
    }

    #[test]
    fn a_flagged_foot_that_moves_fast_is_not_locked() {
        // Flagged in contact but sliding at 1.5 m/s: a misprediction, not a plant.
        let lead = dancer(20, |f| ([0.05 * f as f32, 0.95, 0.0], 0.0, Vec::new()), true);
        let mut dance = duet(lead, far_partner(20));
        clean(&mut dance, false, 0);
        assert_eq!(dance.generation.cleanup.unwrap().lead.unwrap().plants, 0);
    }

    /// Partners face to face, pelvises `distance(f)` apart, the lead's left thigh raised towards
    /// the follow (its shin hanging down), the hands (forearms forward) meeting in the middle;
    /// both in the air (feet 20 cm up), so that no footplant holds their feet.
    fn close_duet(frames: usize, distance: impl Fn(usize) -> f32 + Copy) -> Dance {
        let thigh_up = Mat3::swing([0.0, -1.0, 0.0], [0.0, -0.2, 1.0]);
        let lead = dancer(frames, |_| ([0.0, 1.15, 0.0], 0.0, vec![(1, thigh_up), (4, thigh_up.transpose())]), false);
        let follow = dancer(frames, move |f| ([0.0, 1.15, distance(f)], std::f32::consts::PI, Vec::new()), false);
        duet(lead, follow)
    }

    #[test]
    fn overlapping_partners_are_pushed_apart_smoothly_and_keep_their_hands() {
        // Apart at first, then closing in to 45 cm apart for a second: the lead's raised knee
        // passes into the follow's legs and pelvis, while the hands (16 cm in front of each) hold.
        let frames = 60;
        let distance = |f: usize| 0.9 - 0.045 * (f.clamp(10, 20) - 10) as f32;
        let mut dance = close_duet(frames, distance);
        let raw = dance.clone();
        let raw_deepest = (0..frames).map(|f| deepest_overlap(&raw.lead, &raw.follow, f)).fold(0.0, f32::max);
        assert!(raw_deepest > 0.03, "the test must start from an overlap ({raw_deepest} m)");
        clean(&mut dance, false, 0);
        for f in 0..frames {
            let depth = deepest_overlap(&dance.lead, &dance.follow, f);
            assert!(depth <= crate::contact_metrics::OVERLAP_TOLERANCE_M, "frame {f}: {depth} m deep");
            // Holds of the raw dance are holds still.
            assert_eq!(
                held_wrists(&raw.lead, &raw.follow, f).is_empty(),
                held_wrists(&dance.lead, &dance.follow, f).is_empty(),
                "frame {f}"
            );
        }
        assert!(held_wrists(&raw.lead, &raw.follow, 30).len() > 0, "the test must hold hands");
        // Both move, each half the way, and no frame jumps: a push ramps over SPREAD_FRAMES.
        let report = dance.generation.cleanup.unwrap().partners;
        assert!(report.largest_push_m > 0.02 && report.largest_push_m < 0.3, "{report:?}");
        for dancer in [(&dance.lead, &raw.lead), (&dance.follow, &raw.follow)] {
            let shift = |f: usize| sub(dancer.0.root_translation[f], dancer.1.root_translation[f]);
            for f in 1..frames {
                let step = norm(sub(shift(f), shift(f - 1)));
                assert!(
                    step < 0.6 * report.largest_push_m / SPREAD_FRAMES as f32,
                    "frame {f}: the root jumps {step} m"
                );
            }
        }
    }

    #[test]
    fn a_given_lead_and_kept_frames_stay_exactly_as_they_were() {
        let frames = 60;
        let mut dance = close_duet(frames, |_| 0.45);
        let raw = dance.clone();
        clean(&mut dance, true, 10);
        assert_eq!(dance.lead, raw.lead, "a given lead comes back as it was sent");
        let joints = JOINT_COUNT;
        assert_eq!(dance.follow.positions[..10 * joints], raw.follow.positions[..10 * joints]);
        assert_eq!(dance.follow.local_rotations[..10 * joints], raw.follow.local_rotations[..10 * joints]);
        // The follow alone moves away, once the kept frames are behind.
        assert!(deepest_overlap(&raw.lead, &raw.follow, 30) > 0.03);
        for f in 10 + SPREAD_FRAMES..frames {
            let depth = deepest_overlap(&dance.lead, &dance.follow, f);
            assert!(depth <= crate::contact_metrics::OVERLAP_TOLERANCE_M, "frame {f}: {depth} m deep");
        }
    }
}
