//! A duet closed into a loop, for clips a game plays over and over: the dance ends in the pose
//! and the place it began, and the step the played loop takes from its last frame back to its
//! first is like the steps inside the clip.
//!
//! [`prepare_loop`] runs on the sampled duet before the contact clean-up (which then cleans the
//! closed motion: feet locked, partners apart), and [`finish_loop`] after it ([`close_loop`] is
//! both, for a dance that is not cleaned). Closing is in two parts:
//! 1. **Travel.** The couple's placement (the midpoint of the two pelvises on the floor, facing
//!    the lead's heading) at the last frame is brought back to the first frame's by a yaw about
//!    +Y around that midpoint and a floor translation, ramped linearly in time from nothing at
//!    the first frame to all of it at the last. Both dancers move alike, so the partners keep
//!    their relation, and the correction grows at a steady rate (no jolt, at the seam either).
//! 2. **Pose.** Over the last [`BLEND_S`] seconds every joint's local rotation (the roots' too)
//!    and each root's translation take on, eased by a smoothstep, the difference between the
//!    first frame and the last: an offset blend, so the motion keeps its own movement while it
//!    drifts into place, and the last frame becomes the first one's pose. After the clean-up the
//!    same blend runs again for what the clean-up did differently at the two ends, and that
//!    closing frame is dropped: the played loop goes from the frame before it to the first
//!    frame, about one ordinary step (the clip's own last step), and never shows a pose twice.
//!
//! Positions are rebuilt by forward kinematics, so `DancerMotion`'s invariant holds; foot
//! contacts keep each frame's own flags (its motion is its own, moved smoothly). The first frame
//! stays exactly as it was. [`LoopReport`] records the seam, measured on the final dance.
//! Units: metres, radians, Y up.

use crate::canonical::heading;
use crate::dance::{Dance, DancerMotion};
use crate::kinematics::forward_kinematics;
use crate::rotation::{normalize_quat, quat_mul, Mat3, Quat};
use crate::skeleton::JOINT_COUNT;

/// Seconds at the end of the clip over which the pose eases into the first frame's (30 frames at
/// 30 fps): long enough that the blend adds only a few percent of the pose difference per frame,
/// short enough to leave the rest of the dance as generated.
pub const BLEND_S: f32 = 1.0;

/// How a dance was closed into a loop, as the dance documents record it (`generation.loop`).
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct LoopReport {
    /// The largest displacement of any joint of either dancer from the last frame to the first:
    /// the step the played loop takes at its seam, metres.
    pub seam_m: f32,
    /// The largest displacement of any joint of either dancer between consecutive frames inside
    /// the clip, metres: what the seam is judged against.
    pub largest_step_m: f32,
    /// Frames at the end over which the pose eased into the first frame's.
    pub blend_frames: usize,
    /// How far the couple's midpoint had travelled on the floor from the first frame to the
    /// last, taken back over the clip, metres.
    pub travel_m: f32,
    /// The turn about +Y that brings the lead's heading at the last frame back to the first
    /// frame's, spread over the clip, radians in (−π, π].
    pub turn_rad: f32,
}

/// Closes `dance` into a loop (see the module docs) and records it in `dance.generation.looped`:
/// [`prepare_loop`] then [`finish_loop`]. The dance comes back one frame shorter; its first frame
/// is unchanged. A dance of fewer than three frames is left as it is (and recorded).
pub fn close_loop(dance: &mut Dance) {
    prepare_loop(dance);
    finish_loop(dance);
}

/// The travel taken back and the end eased into the start; the dance keeps all its frames, the
/// last one now the first one's pose (the closing frame), so that later stages (the contact
/// clean-up) work on the closed motion before [`finish_loop`] drops it. Records the loop in
/// `dance.generation.looped` (its seam measured by [`finish_loop`]).
pub fn prepare_loop(dance: &mut Dance) {
    let frames = dance.frame_count();
    let mut report = LoopReport::default();
    if frames >= 3 && dance.follow.frame_count() == frames {
        let last = frames - 1;
        // 1. Travel, from the placements of the dance as generated.
        let placements: Vec<([f32; 2], f32)> = (0..frames).map(|f| placement(dance, f)).collect();
        let (start, end) = (placements[0], placements[last]);
        let turn = wrap_angle(start.1 - end.1);
        let travel = [start.0[0] - end.0[0], start.0[1] - end.0[1]];
        for (f, &(centre, _)) in placements.iter().enumerate().skip(1) {
            let s = f as f32 / last as f32;
            let yaw = Mat3::rotation_y(s * turn);
            let moved = |p: [f32; 3]| {
                let about = yaw.apply([p[0] - centre[0], 0.0, p[2] - centre[1]]);
                [about[0] + centre[0] + s * travel[0], p[1], about[2] + centre[1] + s * travel[1]]
            };
            for motion in [&mut dance.lead, &mut dance.follow] {
                let joints = motion.skeleton.joint_count();
                motion.root_translation[f] = moved(motion.root_translation[f]);
                let root = &mut motion.local_rotations[f * joints];
                *root = yaw.mul(&Mat3::from_quat(*root)).to_quat();
            }
        }
        // 2. Pose: the last frame becomes the first one's.
        let blend = ((BLEND_S * dance.fps).round() as usize).clamp(1, last);
        for motion in [&mut dance.lead, &mut dance.follow] {
            blend_into_start(motion, blend);
            rebuild_positions(motion);
        }
        report = LoopReport { blend_frames: blend, travel_m: travel[0].hypot(travel[1]), turn_rad: turn, ..report };
    }
    dance.generation.looped = Some(report);
}

/// After [`prepare_loop`] and whatever changed the motion since: the last frames ease again into
/// the first frame's pose by the same offset blend, now small (what the clean-up did differently
/// at the two ends, e.g. a foot held by a footplant across the seam, which slides over the last
/// second to where the first frame has it), then the closing frame is dropped and the seam
/// measured into `dance.generation.looped`. Nothing for a dance that was not prepared; called
/// once per [`prepare_loop`] (each call drops a frame).
pub fn finish_loop(dance: &mut Dance) {
    let Some(mut report) = dance.generation.looped else {
        return;
    };
    if report.blend_frames > 0 && dance.frame_count() > report.blend_frames {
        for motion in [&mut dance.lead, &mut dance.follow] {
            blend_into_start(motion, report.blend_frames);
            drop_last_frame(motion);
            rebuild_positions(motion);
        }
    }
    (report.seam_m, report.largest_step_m) = seam_and_largest_step(dance);
    dance.generation.looped = Some(report);
}

/// The largest joint displacement (metres, both dancers) from the last frame to the first, and
/// between consecutive frames inside the clip; zeros for a dance of one frame.
pub fn seam_and_largest_step(dance: &Dance) -> (f32, f32) {
    let (mut seam, mut step) = (0.0f32, 0.0f32);
    for (_, motion) in dance.dancers() {
        let frames = motion.frame_count();
        if frames < 2 {
            continue;
        }
        seam = seam.max(largest_move(motion.frame_positions(frames - 1), motion.frame_positions(0)));
        for f in 1..frames {
            step = step.max(largest_move(motion.frame_positions(f - 1), motion.frame_positions(f)));
        }
    }
    (seam, step)
}

fn largest_move(a: &[[f32; 3]], b: &[[f32; 3]]) -> f32 {
    a.iter().zip(b).map(|(p, q)| (0..3).map(|k| (p[k] - q[k]).powi(2)).sum::<f32>().sqrt()).fold(0.0, f32::max)
}

/// The couple's placement at frame `f`: the midpoint of the two pelvises on the floor `[x, z]`
/// and the lead's heading (radians about +Y, from its hips and shoulders; 0 for a skeleton that
/// is not the SMPL one).
fn placement(dance: &Dance, f: usize) -> ([f32; 2], f32) {
    let (a, b) = (dance.lead.root_translation[f], dance.follow.root_translation[f]);
    let lead = dance.lead.frame_positions(f);
    let facing = if lead.len() == JOINT_COUNT {
        let flat: Vec<f32> = lead.iter().flatten().copied().collect();
        heading(&flat)
    } else {
        0.0
    };
    ([0.5 * (a[0] + b[0]), 0.5 * (a[2] + b[2])], facing)
}

/// `angle` in (−π, π].
fn wrap_angle(angle: f32) -> f32 {
    let tau = std::f32::consts::TAU;
    let wrapped = angle - tau * (angle / tau).round();
    if wrapped <= -std::f32::consts::PI {
        wrapped + tau
    } else {
        wrapped
    }
}

/// `3u² − 2u³` for `u` in [0, 1]: 0 and 1 at the ends, with zero slope there.
fn smoothstep(u: f32) -> f32 {
    let u = u.clamp(0.0, 1.0);
    u * u * (3.0 - 2.0 * u)
}

/// The last `blend` frames take on, eased, the difference from the last frame to the first: per
/// joint the rotation `q₀ · q_last⁻¹` (raised to the ease's weight, applied before the frame's
/// own rotation), per root the translation `t₀ − t_last`; at the last frame both apply whole.
fn blend_into_start(motion: &mut DancerMotion, blend: usize) {
    let joints = motion.skeleton.joint_count();
    let last = motion.frame_count() - 1;
    let conjugate = |q: Quat| [-q[0], -q[1], -q[2], q[3]];
    let corrections: Vec<Quat> = (0..joints)
        .map(|j| quat_mul(motion.local_rotations[j], conjugate(motion.local_rotations[last * joints + j])))
        .collect();
    let (first, end) = (motion.root_translation[0], motion.root_translation[last]);
    let shift = [first[0] - end[0], first[1] - end[1], first[2] - end[2]];
    for f in last - blend + 1..=last {
        let w = smoothstep((f + blend - last) as f32 / blend as f32);
        for (j, &correction) in corrections.iter().enumerate() {
            let q = &mut motion.local_rotations[f * joints + j];
            *q = normalize_quat(quat_mul(power(correction, w), *q));
        }
        let t = &mut motion.root_translation[f];
        *t = [t[0] + w * shift[0], t[1] + w * shift[1], t[2] + w * shift[2]];
    }
}

/// The rotation `q` scaled to the fraction `w` of its angle (about the same axis, the short way).
fn power(q: Quat, w: f32) -> Quat {
    let q = if q[3] < 0.0 { q.map(|c| -c) } else { q };
    let sin_half = (q[0] * q[0] + q[1] * q[1] + q[2] * q[2]).sqrt();
    if sin_half < 1e-9 {
        return [0.0, 0.0, 0.0, 1.0];
    }
    let half = w * sin_half.atan2(q[3]);
    let s = half.sin() / sin_half;
    [q[0] * s, q[1] * s, q[2] * s, half.cos()]
}

fn drop_last_frame(motion: &mut DancerMotion) {
    let joints = motion.skeleton.joint_count();
    let frames = motion.frame_count() - 1;
    motion.positions.truncate(frames * joints);
    motion.local_rotations.truncate(frames * joints);
    motion.root_translation.truncate(frames);
    motion.foot_contacts.truncate(frames);
}

/// Every position but the first frame's (unchanged) by forward kinematics.
fn rebuild_positions(motion: &mut DancerMotion) {
    let joints = motion.skeleton.joint_count();
    for f in 1..motion.frame_count() {
        let local: Vec<Mat3> = motion.frame_rotations(f).iter().map(|&q| Mat3::from_quat(q)).collect();
        let pose = forward_kinematics(&motion.skeleton, motion.root_translation[f], &local);
        motion.positions[f * joints..(f + 1) * joints].copy_from_slice(&pose.position);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rotation::quat_from_axis_angle;
    use crate::test_dancers::{self, posed_dancer, Pose};
    use crate::MusicInfo;

    /// A standing figure (hips ±8 cm, shoulders ±18 cm, limbs down), `pose(f)` giving frame f's
    /// root translation, heading (radians about +Y) and some joints' local rotations.
    fn dancer(frames: usize, pose: impl Fn(usize) -> ([f32; 3], f32, Vec<(usize, Quat)>)) -> DancerMotion {
        let offsets: Vec<[f32; 3]> = (0..JOINT_COUNT)
            .map(|j| match j {
                0 => [0.0, 0.95, 0.0],
                1 => [0.08, -0.05, 0.0],
                2 => [-0.08, -0.05, 0.0],
                13 => [0.07, 0.08, 0.0],
                14 => [-0.07, 0.08, 0.0],
                16 => [0.11, 0.0, 0.0],
                17 => [-0.11, 0.0, 0.0],
                3 | 6 | 9 | 12 | 15 => [0.0, 0.12, 0.0],
                10 | 11 => [0.0, -0.06, 0.12],
                _ => [0.0, -0.3, 0.0],
            })
            .collect();
        posed_dancer(offsets, frames, |f| {
            let (root, heading, changes) = pose(f);
            let rotations = changes.into_iter().map(|(joint, q)| (joint, Mat3::from_quat(q))).collect();
            Pose { root, heading, rotations, contacts: [f % 20 < 10; 4] }
        })
    }

    fn duet(lead: DancerMotion, follow: DancerMotion) -> Dance {
        test_dancers::duet(lead, follow, MusicInfo::default())
    }

    /// Arms and a knee swinging at unrelated rates: no frame repeats another.
    fn limbs(f: usize) -> Vec<(usize, Quat)> {
        let t = f as f32 / 30.0;
        vec![
            (16, quat_from_axis_angle([0.0, 0.0, 1.0], 0.9 * (2.1 * t).sin())),
            (17, quat_from_axis_angle([1.0, 0.0, 0.0], 0.7 * (3.3 * t).cos())),
            (4, quat_from_axis_angle([1.0, 0.0, 0.0], 0.5 + 0.4 * (1.7 * t).sin())),
        ]
    }

    fn close(a: [f32; 3], b: [f32; 3], tolerance: f32) -> bool {
        (0..3).all(|k| (a[k] - b[k]).abs() <= tolerance)
    }

    #[test]
    fn a_travelling_duet_ends_where_it_began_with_a_seam_like_a_step() {
        // 4 s: the couple walks 2 m along +X while turning 100°, the follow a metre in front of
        // the lead and drifting to its side.
        let frames = 120;
        let s = |f: usize| f as f32 / frames as f32;
        let lead = dancer(frames, |f| ([2.0 * s(f), 0.95 + 0.05 * (4.0 * s(f)).sin(), 0.0], 1.75 * s(f), limbs(f)));
        let follow = dancer(frames, |f| {
            ([2.0 * s(f) + 0.6 * s(f), 0.9, 1.0 - 0.3 * s(f)], std::f32::consts::PI + 1.75 * s(f), limbs(f + 17))
        });
        let mut dance = duet(lead, follow);
        let raw = dance.clone();
        let (raw_seam, raw_step) = seam_and_largest_step(&raw);
        assert!(raw_seam > 5.0 * raw_step, "the test must start far from a loop ({raw_seam} vs {raw_step} m)");

        close_loop(&mut dance);
        assert_eq!(dance.frame_count(), frames - 1);
        let report = dance.generation.looped.unwrap();
        println!("raw seam {raw_seam} m, largest step {raw_step} m; looped {report:?}");
        assert_eq!(report.blend_frames, 30);
        assert!((report.turn_rad + 1.75 * (frames - 1) as f32 / frames as f32).abs() < 1e-3, "{report:?}");
        assert!(report.travel_m > 2.0, "{report:?}");
        assert_eq!((report.seam_m, report.largest_step_m), seam_and_largest_step(&dance));
        assert!(report.seam_m <= report.largest_step_m, "{report:?}");
        // The seam is a step like the clip's last ones.
        let step_before = |f: usize| {
            largest_move(dance.lead.frame_positions(f - 1), dance.lead.frame_positions(f))
                .max(largest_move(dance.follow.frame_positions(f - 1), dance.follow.frame_positions(f)))
        };
        let last_steps = (frames - 6..frames - 1).map(step_before).fold(0.0, f32::max);
        assert!(report.seam_m < 1.5 * last_steps + 0.005, "{report:?} vs last steps of {last_steps} m");
        for (looped, raw) in [(&dance.lead, &raw.lead), (&dance.follow, &raw.follow)] {
            // The first frame exactly as it was.
            assert_eq!(looped.frame_positions(0), raw.frame_positions(0));
            assert_eq!(looped.frame_rotations(0), raw.frame_rotations(0));
            assert_eq!(looped.root_translation[0], raw.root_translation[0]);
            for f in 0..looped.frame_count() {
                // Positions are the forward kinematics of the rotations.
                let local: Vec<Mat3> = looped.frame_rotations(f).iter().map(|&q| Mat3::from_quat(q)).collect();
                let posed = forward_kinematics(&looped.skeleton, looped.root_translation[f], &local);
                for (j, p) in posed.position.iter().enumerate() {
                    assert!(close(*p, looped.frame_positions(f)[j], 1e-5), "frame {f} joint {j}");
                }
                assert_eq!(looped.foot_contacts[f], raw.foot_contacts[f]);
            }
            // Before the blend, the motion is the raw one turned and moved by a slow ramp: its
            // shape (distances between joints) is the same.
            for f in [10, 50, 80] {
                let (a, b) = (looped.frame_positions(f), raw.frame_positions(f));
                let spread = |p: &[[f32; 3]]| largest_move(&[p[20]], &[p[10]]);
                assert!((spread(a) - spread(b)).abs() < 1e-4, "frame {f}");
            }
        }
    }

    #[test]
    fn what_a_later_stage_changes_at_the_end_is_eased_into_the_seam_too() {
        let frames = 90;
        let lead = dancer(frames, |f| ([0.01 * f as f32, 0.95, 0.0], 0.0, limbs(f)));
        let follow = dancer(frames, |f| ([0.01 * f as f32, 0.9, 1.0], std::f32::consts::PI, limbs(f + 9)));
        let mut dance = duet(lead, follow);
        let raw = dance.clone();
        prepare_loop(&mut dance);
        // Prepared: every frame kept, the closing one the first one's pose.
        assert_eq!(dance.frame_count(), frames);
        for (_, motion) in dance.dancers() {
            assert!(largest_move(motion.frame_positions(frames - 1), motion.frame_positions(0)) < 1e-4);
        }
        // A stage after it raises the lead's right leg and moves the follow 30 cm aside over 8
        // frames, then holds them there to the end (as a footplant held across the seam would).
        for (i, f) in (frames - 20..frames).enumerate() {
            let a = ((i + 1) as f32 / 8.0).min(1.0);
            dance.lead.local_rotations[f * JOINT_COUNT + 2] = quat_from_axis_angle([1.0, 0.0, 0.0], -0.6 * a);
            dance.follow.root_translation[f][0] += 0.3 * a;
        }
        for motion in [&mut dance.lead, &mut dance.follow] {
            rebuild_positions(motion);
        }
        let (held_seam, _) = seam_and_largest_step(&dance);
        assert!(held_seam > 0.25, "{held_seam}");
        finish_loop(&mut dance);
        assert_eq!(dance.frame_count(), frames - 1);
        let report = dance.generation.looped.unwrap();
        println!("{report:?}");
        assert!(report.seam_m <= report.largest_step_m, "{report:?}");
        assert!(report.largest_step_m < 0.1, "the ease spreads the change over the blend: {report:?}");
        assert_eq!(dance.lead.frame_positions(0), raw.lead.frame_positions(0));
        assert_eq!(dance.follow.frame_positions(0), raw.follow.frame_positions(0));
    }

    #[test]
    fn a_dance_that_already_loops_comes_back_without_its_closing_frame() {
        // One period of a circle walk and arm swings, its last frame the first one's pose.
        let period = 90;
        let phase = |f: usize| std::f32::consts::TAU * f as f32 / period as f32;
        let limbs = |f: usize| vec![(16, quat_from_axis_angle([0.0, 0.0, 1.0], 0.8 * phase(f).sin()))];
        let lead = dancer(period + 1, |f| ([phase(f).cos(), 0.95, phase(f).sin()], 0.0, limbs(f)));
        let follow =
            dancer(period + 1, |f| ([phase(f).cos(), 0.9, phase(f).sin() + 1.0], std::f32::consts::PI, limbs(f + 30)));
        let mut dance = duet(lead, follow);
        let raw = dance.clone();
        close_loop(&mut dance);
        assert_eq!(dance.frame_count(), period);
        let report = dance.generation.looped.unwrap();
        assert!(report.travel_m < 1e-5 && report.turn_rad.abs() < 1e-5, "{report:?}");
        for (looped, raw) in [(&dance.lead, &raw.lead), (&dance.follow, &raw.follow)] {
            for f in 0..period {
                for j in 0..JOINT_COUNT {
                    let (a, b) = (looped.frame_positions(f)[j], raw.frame_positions(f)[j]);
                    assert!(close(a, b, 1e-4), "frame {f} joint {j}: {a:?} vs {b:?}");
                }
            }
        }
        // Its seam is its own step from the last frame to the closing one.
        let closing = largest_move(raw.lead.frame_positions(period - 1), raw.lead.frame_positions(period))
            .max(largest_move(raw.follow.frame_positions(period - 1), raw.follow.frame_positions(period)));
        assert!((report.seam_m - closing).abs() < 1e-4, "{report:?} vs {closing} m");
        assert!(report.seam_m <= report.largest_step_m + 1e-6, "{report:?}");
    }

    #[test]
    fn a_very_short_dance_is_left_as_it_is() {
        let mut dance = duet(
            dancer(2, |_| ([0.0, 0.95, 0.0], 0.0, Vec::new())),
            dancer(2, |f| ([f as f32, 0.9, 1.0], 0.0, Vec::new())),
        );
        let raw = dance.clone();
        close_loop(&mut dance);
        assert_eq!((dance.lead.clone(), dance.follow.clone()), (raw.lead, raw.follow));
        assert!((dance.generation.looped.unwrap().seam_m - 1.0).abs() < 1e-5);
    }

    #[test]
    fn angles_wrap_into_the_half_open_turn() {
        use std::f32::consts::PI;
        for (angle, want) in [(0.5, 0.5), (PI, PI), (-PI, PI), (3.0 * PI / 2.0, -PI / 2.0), (-5.0, 2.0 * PI - 5.0)] {
            assert!((wrap_angle(angle) - want).abs() < 1e-5, "{angle} → {}", wrap_angle(angle));
        }
    }
}
