//! The skinned body of each character: a smooth mannequin, light enough for any viewer.
//!
//! Tubes run along chains of bones (torso, legs, neck, arms), each bone's tube as thick as its
//! body part. Where a body-volume capsule of `duodance_motion::contact_metrics` covers the part,
//! the tube has its radius, so what the overlap measure calls passing through is what a viewer
//! sees. Round caps close the tubes; the head and the hands are ellipsoids past their joints.
//! Around each joint of a chain the vertices blend from one bone to the next over a few
//! centimetres, so a bent knee or elbow folds the tube instead of opening a gap at the joint.
//!
//! The feet are the flat-bottomed blocks of `duodance_motion::body` (heel to toe joint, and a toe
//! block, both rigid on the ankle), so a foot that the clean-up puts on the floor rests on it; the
//! shin ends flat on the blocks' top, never below it, so the soles stay the lowest points.
//!
//! A skeleton without SMPL's hierarchy gets one thin tube per bone.

use std::f32::consts::{FRAC_PI_2, PI, TAU};

use duodance_motion::body::{self as feet, Sole, FEET, FOOT_WIDTH_M, TOE_BLOCK_HEIGHT_M, TOE_TIP_M};
use duodance_motion::contact_metrics::CAPSULES;
use duodance_motion::rotation::{add, cross, dot, norm, normalize_or, scale, sub, Vec3};
use duodance_motion::skeleton::PARENTS;
use duodance_motion::Skeleton;

/// Torso radius, pelvis to upper chest, metres.
const TORSO_RADIUS_M: f32 = capsule_radius(0, 9);
/// Thigh radius, hip to knee, metres.
const THIGH_RADIUS_M: f32 = capsule_radius(1, 4);
/// Shin radius, knee to ankle, metres.
const SHIN_RADIUS_M: f32 = capsule_radius(4, 7);
/// Upper arm radius (and the shoulder's, collar to shoulder joint), metres.
const UPPER_ARM_RADIUS_M: f32 = capsule_radius(16, 18);
/// Radius of the neck-and-head capsule, metres: half the head ellipsoid's depth.
const HEAD_RADIUS_M: f32 = capsule_radius(9, 15);
/// Neck radius, metres (the overlap measure counts the neck in the head's capsule).
const NECK_RADIUS_M: f32 = 0.05;
/// Forearm radius, metres (the overlap measure leaves forearms out, for hand holds).
const FOREARM_RADIUS_M: f32 = 0.04;
/// The forearm narrows to this at the wrist joint, metres.
const WRIST_RADIUS_M: f32 = 0.03;
/// The shin narrows to this at the ankle, metres: half the foot blocks' width, so it ends on
/// their top without overhanging their sides.
const ANKLE_RADIUS_M: f32 = 0.5 * FOOT_WIDTH_M;

/// Head ellipsoid's semi-axes, metres: height, depth (front to back), width.
const HEAD_SEMI_AXES_M: [f32; 3] = [1.15 * HEAD_RADIUS_M, HEAD_RADIUS_M, 0.85 * HEAD_RADIUS_M];
/// Height of the head ellipsoid's centre above the head joint, which sits low in the head (about
/// at the jaw), metres.
const HEAD_LIFT_M: f32 = 0.08;
/// Hand ellipsoid's semi-axes, metres: length along the forearm, thickness, width.
const HAND_SEMI_AXES_M: [f32; 3] = [0.09, 0.025, 0.045];
/// Distance of the hand ellipsoid's centre past the wrist joint, metres.
const HAND_REACH_M: f32 = 0.075;

/// Radius of the tube of each bone of a skeleton without SMPL's hierarchy, metres.
const BONE_RADIUS_M: f32 = 0.035;
/// Half the stretch of a chain over which vertices hand over from one bone to the next around
/// a joint, metres (less where a bone is short).
const BLEND_HALF_WIDTH_M: f32 = 0.04;
/// Rings on each side of a joint within its blend, for a smooth fold when it bends.
const BLEND_RINGS: usize = 3;
/// Latitude steps of a round cap from its rim to its pole.
const CAP_RINGS: usize = 3;
/// Bands of the head's ellipsoid from pole to pole.
const HEAD_BANDS: usize = 10;
/// Bands of a hand's ellipsoid from pole to pole.
const HAND_BANDS: usize = 8;
/// Vertices around the torso and the head.
const TRUNK_SEGMENTS: usize = 16;
/// Vertices around the legs and the arms.
const LIMB_SEGMENTS: usize = 12;
/// Vertices around the neck and the hands.
const SMALL_SEGMENTS: usize = 10;
/// Vertices around the tubes of a skeleton without SMPL's hierarchy.
const BONE_SEGMENTS: usize = 8;
/// Bones shorter than this have no direction and get no tube, metres.
const MIN_BONE_LENGTH_M: f32 = 1e-4;

/// Rest-pose directions: up, down, and backwards, where the tubes' texture seams run.
const UP: Vec3 = [0.0, 1.0, 0.0];
const DOWN: Vec3 = [0.0, -1.0, 0.0];
const BACK: Vec3 = [0.0, 0.0, -1.0];

/// Triangle mesh in the bind (rest) pose.
#[derive(Default)]
pub struct BodyMesh {
    /// `[vertices]`, metres, rest pose in the character's frame.
    pub positions: Vec<Vec3>,
    /// `[vertices]`, unit normals: smooth on the tubes and ellipsoids, flat on the feet's faces.
    pub normals: Vec<Vec3>,
    /// `[vertices]`, `TEXCOORD_0` in [0, 1]: around each part and along it (a cylindrical
    /// unwrap per part; each face of a foot block on its own).
    pub uvs: Vec<[f32; 2]>,
    /// `[vertices]`, `JOINTS_0`: the joint a vertex moves with, or near a joint those of the
    /// bones meeting there (three where a bone is shorter than its two blends); unused slots 0
    /// with weight 0.
    pub joints: Vec<[u8; 4]>,
    /// `[vertices]`, `WEIGHTS_0`, summing to 1.
    pub weights: Vec<[f32; 4]>,
    /// Counter-clockwise triangles seen from outside, `[triangles × 3]`.
    pub indices: Vec<u16>,
}

/// Rest-pose global positions of the joints: offsets accumulated down the hierarchy.
pub fn rest_positions(skeleton: &Skeleton) -> Vec<Vec3> {
    feet::rest_positions(skeleton)
}

/// The body of `skeleton`: `None` if the mesh would need more vertices than `u16` indices
/// address or more joints than `u8` joint indices (neither happens for 22 joints).
pub fn build(skeleton: &Skeleton) -> Option<BodyMesh> {
    if skeleton.joint_count() > usize::from(u8::MAX) + 1 {
        return None;
    }
    let rest = rest_positions(skeleton);
    let mut mesh = BodyMesh::default();
    let smpl = skeleton.parents.iter().map(|p| p.map_or(-1, |p| p as i32)).eq(PARENTS);
    if smpl {
        let (tubes, ellipsoids) = smpl_parts(&rest);
        tubes.iter().for_each(|tube| mesh.add_tube(tube));
        ellipsoids.iter().for_each(|ellipsoid| mesh.add_ellipsoid(ellipsoid));
        for (ankle, toe) in FEET {
            mesh.add_foot(&feet::sole(&rest, ankle, toe), rest[ankle], rest[toe], ankle as u8);
        }
    } else {
        bone_tubes(skeleton, &rest).iter().for_each(|tube| mesh.add_tube(tube));
    }
    (mesh.positions.len() <= usize::from(u16::MAX) + 1).then_some(mesh)
}

/// Radius of the body-volume capsule from joint `a` to joint `b`, metres: checked when this
/// module compiles.
const fn capsule_radius(a: usize, b: usize) -> f32 {
    let mut i = 0;
    while i < CAPSULES.len() {
        let (from, to, radius) = CAPSULES[i];
        if from == a && to == b {
            return radius;
        }
        i += 1;
    }
    panic!("no body-volume capsule between these joints");
}

/// How a tube is closed before its first joint or past its last.
#[derive(Clone, Copy, PartialEq)]
enum Cap {
    /// A hemisphere as wide as the tube there.
    Round,
    /// A cone one radius long, for an end inside another part (the neck's, in the chest and the
    /// head), where roundness would cost triangles nobody sees.
    Hidden,
    /// A horizontal disc on the joint, the last hand-over turning the rings level and ending on
    /// the joint instead of straddling it: the shin, whose end moves with the foot block it
    /// stands on. Only past a tube's last node.
    Flat,
}

/// A tube along a chain of joints, each the parent of the next.
struct Tube {
    /// `(joint, rest position)` of each node along the tube, metres.
    nodes: Vec<(usize, Vec3)>,
    /// The joint the part before the first node moves with (its parent), if any.
    start_parent: Option<usize>,
    /// Radius of each bone's stretch (one per consecutive pair of nodes), metres.
    radii: Vec<f32>,
    /// Radius of the tube at its last node, metres.
    end_radius: f32,
    /// Closures before the first node and past the last.
    caps: [Cap; 2],
    /// Vertices around.
    segments: usize,
    /// Rest direction of the texture seam (projected onto each ring's plane).
    seam: Vec3,
}

/// A closed ellipsoid rigid on one joint (head, hands).
struct Ellipsoid {
    joint: usize,
    /// Rest centre, metres.
    centre: Vec3,
    /// Unit direction of the first semi-axis.
    axis: Vec3,
    /// Rest direction of the second semi-axis and the texture seam (projected perpendicular
    /// to `axis`).
    seam: Vec3,
    /// Semi-axes along `axis`, along `seam` and across both, metres.
    semi_axes: [f32; 3],
    /// Vertices around.
    segments: usize,
    /// Bands from pole to pole.
    bands: usize,
}

/// The SMPL mannequin: tubes for the torso, the legs (down to the feet's top), the neck and the
/// arms (from the collar); ellipsoids for the head and the hands.
fn smpl_parts(rest: &[Vec3]) -> (Vec<Tube>, Vec<Ellipsoid>) {
    let parent = |joint: usize| usize::try_from(PARENTS[joint]).ok();
    let tube = |joints: &[usize], radii: &[f32], end_radius, caps, segments, seam| Tube {
        nodes: joints.iter().map(|&j| (j, rest[j])).collect(),
        start_parent: parent(joints[0]),
        radii: radii.to_vec(),
        end_radius,
        caps,
        segments,
        seam,
    };
    let mut tubes = vec![
        tube(&[0, 3, 6, 9], &[TORSO_RADIUS_M; 3], TORSO_RADIUS_M, [Cap::Round; 2], TRUNK_SEGMENTS, BACK),
        tube(&[9, 12, 15], &[NECK_RADIUS_M; 2], NECK_RADIUS_M, [Cap::Hidden; 2], SMALL_SEGMENTS, BACK),
    ];
    for (joints, (ankle, toe)) in [[1, 4, 7], [2, 5, 8]].into_iter().zip(FEET) {
        let radii = [THIGH_RADIUS_M, SHIN_RADIUS_M];
        let mut leg = tube(&joints, &radii, ANKLE_RADIUS_M, [Cap::Round, Cap::Flat], LIMB_SEGMENTS, BACK);
        // The ankle block's top: the ankle's height, unless the ankle is lower than the toe block.
        leg.nodes[2].1[1] = rest[toe][1] + feet::sole(rest, ankle, toe).ankle_block_height;
        tubes.push(leg);
    }
    let mut ellipsoids = vec![Ellipsoid {
        joint: 15,
        centre: add(rest[15], scale(UP, HEAD_LIFT_M)),
        axis: UP,
        seam: BACK,
        semi_axes: HEAD_SEMI_AXES_M,
        segments: TRUNK_SEGMENTS,
        bands: HEAD_BANDS,
    }];
    for arm in [[13, 16, 18, 20], [14, 17, 19, 21]] {
        let radii = [UPPER_ARM_RADIUS_M, UPPER_ARM_RADIUS_M, FOREARM_RADIUS_M];
        tubes.push(tube(&arm, &radii, WRIST_RADIUS_M, [Cap::Round; 2], LIMB_SEGMENTS, DOWN));
        let (elbow, wrist) = (arm[2], arm[3]);
        let axis = normalize_or(sub(rest[wrist], rest[elbow]), DOWN);
        ellipsoids.push(Ellipsoid {
            joint: wrist,
            centre: add(rest[wrist], scale(axis, HAND_REACH_M)),
            axis,
            seam: DOWN,
            semi_axes: HAND_SEMI_AXES_M,
            segments: SMALL_SEGMENTS,
            bands: HAND_BANDS,
        });
    }
    (tubes, ellipsoids)
}

/// One round-ended tube per bone, for a skeleton without SMPL's hierarchy.
fn bone_tubes(skeleton: &Skeleton, rest: &[Vec3]) -> Vec<Tube> {
    (0..skeleton.joint_count())
        .filter_map(|joint| Some((skeleton.parents[joint]?, joint)))
        .map(|(parent, joint)| Tube {
            nodes: vec![(parent, rest[parent]), (joint, rest[joint])],
            start_parent: skeleton.parents[parent],
            radii: vec![BONE_RADIUS_M],
            end_radius: BONE_RADIUS_M,
            caps: [Cap::Round; 2],
            segments: BONE_SEGMENTS,
            seam: if normalize_or(skeleton.offsets[joint], UP)[1].abs() < 0.9 { DOWN } else { BACK },
        })
        .collect()
}

/// `JOINTS_0` and `WEIGHTS_0` of a vertex: the weights sum to 1, unused slots are joint 0 with
/// weight 0.
type Skin = ([u8; 4], [f32; 4]);

/// One ring of a part: an ellipse around `centre` with semi-axes `radii` along `u` and `v`
/// (`u × v` is the part's direction there); a pole where both radii are 0.
#[derive(Clone, Copy)]
struct Station {
    centre: Vec3,
    u: Vec3,
    v: Vec3,
    radii: [f32; 2],
    /// How `centre` and `radii` change towards the next station (any common scale): the
    /// surface's slope there, which gives the normals.
    rates: (Vec3, [f32; 2]),
    skin: Skin,
}

impl Station {
    /// A ring around `axis` of the given radii, its `u` towards `seam`, on a cylinder.
    fn new(centre: Vec3, axis: Vec3, seam: Vec3, radii: [f32; 2], skin: Skin) -> Station {
        let fallback = normalize_or(cross(axis, [1.0, 0.0, 0.0]), normalize_or(cross(axis, UP), BACK));
        let u = normalize_or(sub(seam, scale(axis, dot(seam, axis))), fallback);
        Station { centre, u, v: cross(axis, u), radii, rates: (axis, [0.0; 2]), skin }
    }

    /// The same ring with its centre and radii changing at `rates` along the part.
    fn moving(self, centre_rate: Vec3, radii_rate: [f32; 2]) -> Station {
        Station { rates: (centre_rate, radii_rate), ..self }
    }

    fn is_pole(&self) -> bool {
        self.radii == [0.0; 2]
    }

    /// The point at angle `phi` from `u` towards `v`.
    fn point(&self, phi: f32) -> Vec3 {
        let (sin, cos) = phi.sin_cos();
        add(self.centre, add(scale(self.u, self.radii[0] * cos), scale(self.v, self.radii[1] * sin)))
    }

    /// The outward unit normal at angle `phi`: around the ring × along the part.
    fn normal(&self, phi: f32) -> Vec3 {
        let (sin, cos) = phi.sin_cos();
        let ([ru, rv], (centre_rate, [ru_rate, rv_rate])) = (self.radii, self.rates);
        let around = add(scale(self.u, -ru * sin), scale(self.v, rv * cos));
        let along = add(centre_rate, add(scale(self.u, ru_rate * cos), scale(self.v, rv_rate * sin)));
        normalize_or(cross(around, along), cross(self.u, self.v))
    }
}

/// Where a tube's vertices hand over from one stretch to the next: a smoothstep across arc
/// lengths `centre ± half` along the chain, metres.
struct Handover {
    centre: f32,
    half: f32,
}

impl Handover {
    /// How far the hand-over has gone at arc length `s`: 0 before it, 1 after.
    fn progress(&self, s: f32) -> f32 {
        let x = ((s - self.centre + self.half) / (2.0 * self.half)).clamp(0.0, 1.0);
        x * x * (3.0 - 2.0 * x)
    }
}

/// A stretch of a tube between two hand-overs: the joint it moves with, its radius (metres) and
/// its direction.
#[derive(Clone, Copy)]
struct Stretch {
    joint: usize,
    radius: f32,
    direction: Vec3,
}

/// A tube's chain laid out along its arc length.
///
/// Stretch `k` weighs `p(k−1) − p(k)` at arc length `s`, with `p` the progress of the hand-overs
/// around it (before the first 1, past the last 0): the weights sum to 1, and the radius and the
/// rings' direction are blended with them. Each hand-over is at most as wide on either side as
/// the bones there, so they come in order and a vertex lies within at most two: three
/// influences at most, where a short bone's two hand-overs overlap (the upper chest's).
struct Chain<'a> {
    tube: &'a Tube,
    /// Unit direction of each bone.
    directions: Vec<Vec3>,
    /// Arc length at each node, metres.
    starts: Vec<f32>,
    /// In order along the tube, one more than the hand-overs.
    stretches: Vec<Stretch>,
    handovers: Vec<Handover>,
}

/// Where a tube's surface runs at one arc length.
struct Sample {
    centre: Vec3,
    axis: Vec3,
    radius: f32,
    skin: Skin,
}

impl<'a> Chain<'a> {
    /// `None` if a bone is too short to have a direction.
    fn new(tube: &'a Tube) -> Option<Chain<'a>> {
        let points: Vec<Vec3> = tube.nodes.iter().map(|&(_, p)| p).collect();
        let lengths: Vec<f32> = points.windows(2).map(|w| norm(sub(w[1], w[0]))).collect();
        if lengths.iter().any(|&l| l < MIN_BONE_LENGTH_M) {
            return None;
        }
        let directions: Vec<Vec3> =
            points.windows(2).zip(&lengths).map(|(w, &l)| scale(sub(w[1], w[0]), 1.0 / l)).collect();
        let starts: Vec<f32> = std::iter::once(0.0)
            .chain(lengths.iter().scan(0.0, |s, l| {
                *s += l;
                Some(*s)
            }))
            .collect();
        let bones = lengths.len();
        let stretch = |k: usize| Stretch { joint: tube.nodes[k].0, radius: tube.radii[k], direction: directions[k] };
        let mut stretches = Vec::new();
        let mut handovers = Vec::new();
        // A hidden start needs no hand-over: nobody sees it bend.
        if let Some(parent) = tube.start_parent.filter(|_| tube.caps[0] != Cap::Hidden) {
            stretches.push(Stretch { joint: parent, ..stretch(0) });
            handovers.push(Handover { centre: 0.0, half: BLEND_HALF_WIDTH_M.min(lengths[0]) });
        }
        for k in 0..bones {
            stretches.push(stretch(k));
            if k + 1 < bones {
                let half = BLEND_HALF_WIDTH_M.min(lengths[k]).min(lengths[k + 1]);
                handovers.push(Handover { centre: starts[k + 1], half });
            }
        }
        // A flat end's hand-over ends on the last node, its rings turning level; half the bone
        // keeps it clear of the one before. Else it straddles the node, and the radius is
        // `end_radius` halfway, on the node.
        let (last, length) = (stretch(bones - 1), lengths[bones - 1]);
        let joint = tube.nodes[bones].0;
        if tube.caps[1] == Cap::Flat {
            let half = BLEND_HALF_WIDTH_M.min(0.5 * length);
            handovers.push(Handover { centre: starts[bones] - half, half });
            stretches.push(Stretch { joint, radius: tube.end_radius, direction: DOWN });
        } else {
            handovers.push(Handover { centre: starts[bones], half: BLEND_HALF_WIDTH_M.min(length) });
            stretches.push(Stretch { joint, radius: 2.0 * tube.end_radius - last.radius, ..last });
        }
        Some(Chain { tube, directions, starts, stretches, handovers })
    }

    fn length(&self) -> f32 {
        self.starts[self.starts.len() - 1]
    }

    /// The surface at arc length `s` (beyond the ends: the ends' bones carried on straight).
    fn sample(&self, s: f32) -> Sample {
        let bone = self.starts[1..self.directions.len()].partition_point(|&start| start <= s);
        let centre = add(self.tube.nodes[bone].1, scale(self.directions[bone], s - self.starts[bone]));
        let progress: Vec<f32> = self.handovers.iter().map(|h| h.progress(s)).collect();
        let weight = |k: usize| {
            let before = if k == 0 { 1.0 } else { progress[k - 1] };
            (before - progress.get(k).copied().unwrap_or(0.0)).max(0.0)
        };
        let (mut joints, mut weights) = ([0u8; 4], [0.0f32; 4]);
        let (mut radius, mut axis, mut total, mut used) = (0.0, [0.0; 3], 0.0, 0);
        for (k, stretch) in self.stretches.iter().enumerate() {
            let w = weight(k);
            if w > 0.0 && used < 4 {
                (joints[used], weights[used]) = (stretch.joint as u8, w);
                used += 1;
                total += w;
                radius += w * stretch.radius;
                axis = add(axis, scale(stretch.direction, w));
            }
        }
        weights = weights.map(|w| w / total);
        let axis = normalize_or(axis, self.directions[bone]);
        Sample { centre, axis, radius: radius / total, skin: (joints, weights) }
    }

    /// Arc lengths of the rings: every node and, through each hand-over, `BLEND_RINGS` rings to
    /// a side.
    fn ring_arc_lengths(&self) -> Vec<f32> {
        let length = self.length();
        let mut arcs = self.starts.clone();
        for handover in &self.handovers {
            let step = handover.half / BLEND_RINGS as f32;
            arcs.extend((0..=2 * BLEND_RINGS).map(|k| handover.centre - handover.half + step * k as f32));
        }
        arcs.retain(|s| (0.0..=length).contains(s));
        arcs.sort_by(f32::total_cmp);
        arcs.dedup_by(|a, b| (*a - *b).abs() < 1e-6);
        arcs
    }

    /// The cap at one end (`0` first, `1` last), from its rim to its pole, rim excluded.
    fn cap(&self, end: usize) -> Vec<Station> {
        let (s, sign) = if end == 0 { (0.0, -1.0) } else { (self.length(), 1.0) };
        let rim = self.sample(s);
        let outward = scale(rim.axis, sign);
        let seam = self.tube.seam;
        let at = |reach: f32, radius: f32| {
            let skin = self.sample(s + sign * reach).skin;
            Station::new(add(rim.centre, scale(outward, reach)), rim.axis, seam, [radius; 2], skin)
        };
        match self.tube.caps[end] {
            // Latitude `angle` from the rim: towards the next station (along the axis) the centre
            // moves by cos, the radius by ∓sin.
            Cap::Round => (1..=CAP_RINGS)
                .map(|k| {
                    let angle = FRAC_PI_2 * k as f32 / CAP_RINGS as f32;
                    let (sin, cos) = angle.sin_cos();
                    let radius = if k == CAP_RINGS { 0.0 } else { rim.radius * cos };
                    at(rim.radius * sin, radius).moving(scale(rim.axis, cos), [-sign * sin; 2])
                })
                .collect(),
            Cap::Hidden => vec![at(rim.radius, 0.0)],
            Cap::Flat => vec![at(0.0, 0.0)],
        }
    }
}

impl BodyMesh {
    /// A tube with its caps; nothing if a bone of it has no direction.
    fn add_tube(&mut self, tube: &Tube) {
        let Some(chain) = Chain::new(tube) else {
            return;
        };
        // The radius' slope along the tube, from samples this far apart (metres).
        const STEP_M: f32 = 1e-3;
        let rings = chain.ring_arc_lengths().into_iter().map(|s| {
            let sample = chain.sample(s);
            let slope = (chain.sample(s + STEP_M).radius - chain.sample(s - STEP_M).radius) / (2.0 * STEP_M);
            Station::new(sample.centre, sample.axis, tube.seam, [sample.radius; 2], sample.skin)
                .moving(sample.axis, [slope; 2])
        });
        let mut stations: Vec<Station> = chain.cap(0).into_iter().rev().collect();
        stations.extend(rings);
        stations.extend(chain.cap(1));
        let mut sheets = vec![stations];
        if tube.caps[1] == Cap::Flat {
            // The disc, from a copy of the last ring whose radius shrinks to the pole.
            let pole = sheets[0].pop().expect("a pole");
            let rim = sheets[0][sheets[0].len() - 1].moving([0.0; 3], [-1.0; 2]);
            sheets.push(vec![rim, pole]);
        }
        self.add_part(&sheets, tube.segments);
    }

    /// An ellipsoid, pole to pole along its axis.
    fn add_ellipsoid(&mut self, ellipsoid: &Ellipsoid) {
        let [along, radial_u, radial_v] = ellipsoid.semi_axes;
        let skin = ([ellipsoid.joint as u8, 0, 0, 0], [1.0, 0.0, 0.0, 0.0]);
        let bands = ellipsoid.bands;
        let stations: Vec<Station> = (0..=bands)
            .map(|k| {
                let angle = PI * k as f32 / bands as f32;
                let (sin, cos) = if k == 0 || k == bands { (0.0, angle.cos()) } else { angle.sin_cos() };
                let centre = add(ellipsoid.centre, scale(ellipsoid.axis, -along * cos));
                Station::new(centre, ellipsoid.axis, ellipsoid.seam, [radial_u * sin, radial_v * sin], skin)
                    .moving(scale(ellipsoid.axis, along * sin), [radial_u * cos, radial_v * cos])
            })
            .collect();
        self.add_part(&[stations], ellipsoid.segments);
    }

    /// A closed part from its sheets of stations in order along it, a crease between sheets
    /// (each sheet starts where the one before ends). The texture's `v` runs along the whole
    /// profile from 0 to 1.
    fn add_part(&mut self, sheets: &[Vec<Station>], segments: usize) {
        let stations: Vec<&Station> = sheets.iter().flatten().collect();
        let mut along = vec![0.0f32];
        for pair in stations.windows(2) {
            let mean = |s: &Station| 0.5 * (s.radii[0] + s.radii[1]);
            let step = norm(sub(pair[1].centre, pair[0].centre)).hypot(mean(pair[1]) - mean(pair[0]));
            along.push(along[along.len() - 1] + step);
        }
        let total = along[along.len() - 1].max(f32::MIN_POSITIVE);
        let mut tex_v = along.iter().map(|a| (a / total).clamp(0.0, 1.0));
        for sheet in sheets {
            let sheet_v: Vec<f32> = tex_v.by_ref().take(sheet.len()).collect();
            self.add_sheet(sheet, &sheet_v, segments);
        }
    }

    /// One smooth sheet between consecutive stations: `segments + 1` vertices per ring (the
    /// seam twice, at u = 0 and 1), `segments` per pole; a pole's normal points out along the
    /// part.
    fn add_sheet(&mut self, sheet: &[Station], tex_v: &[f32], segments: usize) {
        let last = sheet.len() - 1;
        let angle = |j: usize| TAU * (j % segments) as f32 / segments as f32;
        let mut firsts = Vec::with_capacity(sheet.len());
        for (i, station) in sheet.iter().enumerate() {
            firsts.push(self.positions.len());
            let axis = cross(station.u, station.v);
            let vertices = if station.is_pole() { segments } else { segments + 1 };
            for j in 0..vertices {
                let (position, normal, u) = if station.is_pole() {
                    let outward = if i == 0 { scale(axis, -1.0) } else { axis };
                    (station.centre, outward, (j as f32 + 0.5) / segments as f32)
                } else {
                    (station.point(angle(j)), station.normal(angle(j)), j as f32 / segments as f32)
                };
                let (joints, weights) = station.skin;
                self.positions.push(position);
                self.normals.push(normal);
                self.uvs.push([u, tex_v[i]]);
                self.joints.push(joints);
                self.weights.push(weights);
            }
        }
        for i in 0..last {
            let (a, b) = (firsts[i], firsts[i + 1]);
            for j in 0..segments {
                let [a0, a1, b0, b1] = [a + j, a + j + 1, b + j, b + j + 1].map(|k| k as u16);
                if sheet[i].is_pole() {
                    self.indices.extend([a0, b1, b0]);
                } else if sheet[i + 1].is_pole() {
                    self.indices.extend([a0, a1, b0]);
                } else {
                    self.indices.extend([a0, a1, b1, a0, b1, b0]);
                }
            }
        }
    }

    /// The two blocks of a foot (see `duodance_motion::body`), heel to toe joint and toe joint to
    /// tip, both on the sole's plane and bound to the ankle.
    fn add_foot(&mut self, sole: &Sole, ankle: Vec3, toe: Vec3, ankle_joint: u8) {
        let forward = sole.forward;
        let heel = add(ankle, scale(add(sole.corners[0], sole.corners[1]), 0.5));
        // The sole's plane is the toe joint's height, so the toe block starts at the joint itself.
        let heel_to_toe = dot(sub(toe, heel), forward).max(MIN_BONE_LENGTH_M);
        // (where the block's bottom starts, its length along the foot, its height)
        for (start, length, height) in
            [(heel, heel_to_toe, sole.ankle_block_height), (toe, TOE_TIP_M, TOE_BLOCK_HEIGHT_M)]
        {
            let centre = add(add(start, scale(forward, 0.5 * length)), [0.0, 0.5 * height, 0.0]);
            let half = [0.5 * length, 0.5 * height, 0.5 * FOOT_WIDTH_M];
            self.add_cuboid(centre, forward, [0.0, 1.0, 0.0], half, ankle_joint);
        }
    }

    /// A box centred on `centre` with unit axes `axis`, `u` (perpendicular to it) and
    /// `axis × u`, half extents `half` along them, bound to `joint`; each face textured on its own.
    fn add_cuboid(&mut self, centre: Vec3, axis: Vec3, u: Vec3, half: [f32; 3], joint: u8) {
        // A right-handed frame (axis, u, v): axis × u = v, u × v = axis, v × axis = u.
        let v = cross(axis, u);
        // Each face: (normal, its half extent, tangent s, its half extent, tangent t, …) with s × t = normal.
        let neg = |a: Vec3| scale(a, -1.0);
        let faces = [
            (axis, half[0], u, half[1], v, half[2]),
            (neg(axis), half[0], v, half[2], u, half[1]),
            (u, half[1], v, half[2], axis, half[0]),
            (neg(u), half[1], axis, half[0], v, half[2]),
            (v, half[2], axis, half[0], u, half[1]),
            (neg(v), half[2], u, half[1], axis, half[0]),
        ];
        for (normal, hn, s, hs, t, ht) in faces {
            let first = self.positions.len() as u16;
            let face_centre = add(centre, scale(normal, hn));
            // Counter-clockwise seen from outside: (−s −t), (+s −t), (+s +t), (−s +t).
            for (ss, tt) in [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)] {
                let corner = add(scale(s, ss * hs), scale(t, tt * ht));
                self.positions.push(add(face_centre, corner));
                self.normals.push(normal);
                self.uvs.push([0.5 * (ss + 1.0), 0.5 * (tt + 1.0)]);
                self.joints.push([joint, 0, 0, 0]);
                self.weights.push([1.0, 0.0, 0.0, 0.0]);
            }
            self.indices.extend([first, first + 1, first + 2, first, first + 2, first + 3]);
        }
    }
}

#[cfg(test)]
mod tests {
    use std::collections::HashMap;

    use std::f32::consts::FRAC_PI_3;

    use duodance_motion::rotation::{quat_from_axis_angle, Mat3};

    use super::*;
    use crate::synthetic::adult_skeleton;

    /// The SMPL adult, and a small skeleton of another hierarchy (a chain that branches).
    fn skeletons() -> [(Skeleton, usize); 2] {
        let branching = Skeleton {
            joint_names: ["root", "middle", "left", "right"].map(String::from).to_vec(),
            parents: vec![None, Some(0), Some(1), Some(1)],
            offsets: vec![[0.0, 1.0, 0.0], [0.0, 0.3, 0.0], [0.2, 0.1, 0.03], [-0.2, 0.1, 0.05]],
        };
        // With the number of closed parts each body has: torso, neck, head, two legs, arms,
        // hands and feet (a foot's two blocks share their bottom edge); one tube per bone.
        [(adult_skeleton(1.0), 11), (branching, 3)]
    }

    /// For each vertex, the first vertex at its position (seams and poles repeat positions).
    fn welded(mesh: &BodyMesh) -> Vec<usize> {
        let mut first = HashMap::new();
        let key = |p: &Vec3| p.map(|c| (f64::from(c) * 1e5).round() as i64);
        mesh.positions.iter().enumerate().map(|(i, p)| *first.entry(key(p)).or_insert(i)).collect()
    }

    /// The signed volume each connected part of the welded mesh encloses, m³.
    fn part_volumes(mesh: &BodyMesh, weld: &[usize]) -> Vec<f64> {
        fn find(parent: &mut [usize], mut i: usize) -> usize {
            while parent[i] != i {
                parent[i] = parent[parent[i]];
                i = parent[i];
            }
            i
        }
        let mut parent: Vec<usize> = (0..mesh.positions.len()).collect();
        let triangles: Vec<[usize; 3]> =
            mesh.indices.chunks(3).map(|t| [0, 1, 2].map(|k| weld[usize::from(t[k])])).collect();
        for &[a, b, c] in &triangles {
            for other in [b, c] {
                let (ra, ro) = (find(&mut parent, a), find(&mut parent, other));
                parent[ro] = ra;
            }
        }
        let mut volumes: HashMap<usize, f64> = HashMap::new();
        for &[a, b, c] in &triangles {
            let part = find(&mut parent, a);
            let [a, b, c] = [a, b, c].map(|k| mesh.positions[k].map(f64::from));
            let det = a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0])
                + a[2] * (b[0] * c[1] - b[1] * c[0]);
            *volumes.entry(part).or_default() += det / 6.0;
        }
        volumes.into_values().collect()
    }

    /// Distance along the ray from `origin` in unit direction `direction` to the nearest
    /// triangle, metres (infinite if it hits none).
    fn first_hit(positions: &[Vec3], indices: &[u16], origin: Vec3, direction: Vec3) -> f32 {
        let mut nearest = f32::INFINITY;
        for triangle in indices.chunks(3) {
            let [a, b, c] = [0, 1, 2].map(|k| positions[usize::from(triangle[k])]);
            // Möller–Trumbore.
            let (e1, e2) = (sub(b, a), sub(c, a));
            let p = cross(direction, e2);
            let det = dot(e1, p);
            if det.abs() < 1e-12 {
                continue;
            }
            let to_origin = sub(origin, a);
            let u = dot(to_origin, p) / det;
            let q = cross(to_origin, e1);
            let v = dot(direction, q) / det;
            let t = dot(e2, q) / det;
            if (0.0..=1.0).contains(&u) && v >= 0.0 && u + v <= 1.0 && t > 0.0 {
                nearest = nearest.min(t);
            }
        }
        nearest
    }

    /// Distance from `p` to the polyline through `points`, metres.
    fn distance_to_polyline(p: Vec3, points: &[Vec3]) -> f32 {
        points
            .windows(2)
            .map(|w| {
                let along = sub(w[1], w[0]);
                let t = (dot(sub(p, w[0]), along) / dot(along, along)).clamp(0.0, 1.0);
                norm(sub(p, add(w[0], scale(along, t))))
            })
            .fold(f32::INFINITY, f32::min)
    }

    /// The mesh skinned by linear blending (inverse bind matrices: translation by −rest position)
    /// with `joint` and everything below it turned by `rotation` about `joint`; the posed joints;
    /// which joints turned.
    fn bent(skeleton: &Skeleton, mesh: &BodyMesh, joint: usize, rotation: Mat3) -> (Vec<Vec3>, Vec<Vec3>, Vec<bool>) {
        let rest = rest_positions(skeleton);
        let below = |mut j: usize| loop {
            if j == joint {
                break true;
            }
            match skeleton.parents[j] {
                Some(parent) => j = parent,
                None => break false,
            }
        };
        let turned: Vec<bool> = (0..skeleton.joint_count()).map(below).collect();
        let global: Vec<Mat3> = turned.iter().map(|&t| if t { rotation } else { Mat3::IDENTITY }).collect();
        let posed: Vec<Vec3> = (0..skeleton.joint_count())
            .map(|j| if turned[j] { add(rest[joint], rotation.apply(sub(rest[j], rest[joint]))) } else { rest[j] })
            .collect();
        let skin = |(x, (joints, weights)): (&Vec3, (&[u8; 4], &[f32; 4]))| {
            (0..4).fold([0.0; 3], |sum, k| {
                let j = usize::from(joints[k]);
                add(sum, scale(add(posed[j], global[j].apply(sub(*x, rest[j]))), weights[k]))
            })
        };
        (mesh.positions.iter().zip(mesh.joints.iter().zip(&mesh.weights)).map(skin).collect(), posed, turned)
    }

    #[test]
    fn every_part_is_closed_and_wound_counter_clockwise_around_outward_normals() {
        for (skeleton, parts) in skeletons() {
            let mesh = build(&skeleton).expect("few joints");
            // Each triangle turns counter-clockwise around its vertices' normals, which are
            // within 60° of it (45° at the neck's hidden cones): smooth, yet true to the surface…
            for triangle in mesh.indices.chunks(3) {
                let [a, b, c] = [0, 1, 2].map(|k| mesh.positions[usize::from(triangle[k])]);
                let face = normalize_or(cross(sub(b, a), sub(c, a)), [0.0; 3]);
                for &k in triangle {
                    let agreement = dot(face, mesh.normals[usize::from(k)]);
                    assert!(agreement > FRAC_PI_3.cos(), "triangle {triangle:?}: {agreement}");
                }
            }
            // …every edge is walked as often one way as the other (no hole, no part flipped
            // against itself)…
            let weld = welded(&mesh);
            let mut edges: HashMap<(usize, usize), i32> = HashMap::new();
            for triangle in mesh.indices.chunks(3) {
                for k in 0..3 {
                    let (a, b) = (weld[usize::from(triangle[k])], weld[usize::from(triangle[(k + 1) % 3])]);
                    assert_ne!(a, b, "degenerate triangle {triangle:?}");
                    *edges.entry((a.min(b), a.max(b))).or_default() += if a < b { 1 } else { -1 };
                }
            }
            assert!(edges.values().all(|&balance| balance == 0));
            // …and each closed part encloses a positive volume, so the normals point out of it.
            let volumes = part_volumes(&mesh, &weld);
            assert_eq!(volumes.len(), parts);
            assert!(volumes.iter().all(|&v| v > 1e-5), "{volumes:?}");
        }
    }

    #[test]
    fn weights_sum_to_one_and_blend_only_the_bones_at_a_joint() {
        for (skeleton, _) in skeletons() {
            let mesh = build(&skeleton).expect("few joints");
            let mut blended = [0; 3];
            for (joints, weights) in mesh.joints.iter().zip(&mesh.weights) {
                assert!((weights.iter().sum::<f32>() - 1.0).abs() < 1e-6, "{weights:?}");
                assert!(weights.iter().all(|w| (0.0..=1.0).contains(w)), "{weights:?}");
                assert!((0..4).all(|k| weights[k] > 0.0 || joints[k] == 0), "unused slots name joint 0: {joints:?}");
                let mut used: Vec<usize> =
                    (0..4).filter(|&k| weights[k] > 0.0).map(|k| usize::from(joints[k])).collect();
                assert!(used.iter().all(|&j| j < skeleton.joint_count()));
                // glTF allows four. Near a joint, the two bones meeting there; where a short bone's
                // two joints are both near, the three joints in a row.
                assert!((1..=3).contains(&used.len()), "influences {joints:?} {weights:?}");
                used.sort_unstable();
                for pair in used.windows(2) {
                    assert_eq!(skeleton.parents[pair[1]], Some(pair[0]), "influences {joints:?} {weights:?}");
                }
                blended[used.len() - 1] += 1;
            }
            assert!(blended[1] > 0, "no vertex is blended");
        }
    }

    #[test]
    fn normals_are_unit_and_texture_coordinates_in_the_unit_square() {
        for (skeleton, _) in skeletons() {
            let mesh = build(&skeleton).expect("few joints");
            let vertices = mesh.positions.len();
            assert!([mesh.normals.len(), mesh.uvs.len(), mesh.joints.len(), mesh.weights.len()] == [vertices; 4]);
            assert!(mesh.normals.iter().all(|n| (norm(*n) - 1.0).abs() < 1e-5));
            assert!(mesh.uvs.iter().flatten().all(|c| (0.0..=1.0).contains(c)));
            // The unwrap spans the square, not a corner of it.
            let spread = |k: usize| mesh.uvs.iter().map(|uv| uv[k]).fold(0.0f32, f32::max);
            assert!(spread(0) == 1.0 && spread(1) == 1.0);
        }
    }

    #[test]
    fn the_body_is_light() {
        let mesh = build(&adult_skeleton(1.0)).expect("22 joints fit");
        let triangles = mesh.indices.len() / 3;
        println!("{triangles} triangles, {} vertices", mesh.positions.len());
        assert!(triangles <= 4000, "{triangles} triangles");
        assert!(mesh.indices.iter().all(|&i| usize::from(i) < mesh.positions.len()));
    }

    #[test]
    fn the_feet_are_the_lowest_part_and_flat_on_the_toe_joints_plane() {
        // So a foot the clean-up puts flat with its toe joint at y = 0 rests on the floor.
        let skeleton = adult_skeleton(1.0);
        let mesh = build(&skeleton).expect("22 joints fit");
        let toe_height = rest_positions(&skeleton)[10][1];
        let lowest = mesh.positions.iter().map(|p| p[1]).fold(f32::INFINITY, f32::min);
        assert!((lowest - toe_height).abs() < 1e-5, "lowest vertex {lowest} m, toe joint {toe_height} m");
        let on_the_sole = mesh.positions.iter().filter(|p| (p[1] - toe_height).abs() < 1e-5).count();
        // Two blocks per foot, four bottom corners each, on three faces each.
        assert_eq!(on_the_sole, 2 * 2 * 4 * 3);
    }

    #[test]
    fn the_shins_end_on_the_foot_blocks_top() {
        let skeleton = adult_skeleton(1.0);
        let mesh = build(&skeleton).expect("22 joints fit");
        let rest = rest_positions(&skeleton);
        for (ankle, toe) in FEET {
            let floor = rest[toe][1];
            let top = floor + feet::sole(&rest, ankle, toe).ankle_block_height;
            let near = |p: &&Vec3| norm(sub([p[0], 0.0, p[2]], [rest[ankle][0], 0.0, rest[ankle][2]])) < 0.3;
            // Below the top there are only the blocks' corners: on the sole or the toe block's top.
            for p in mesh.positions.iter().filter(near).filter(|p| p[1] < top - 1e-5) {
                let block_height = [floor, floor + TOE_BLOCK_HEIGHT_M].iter().any(|h| (p[1] - h).abs() < 1e-5);
                assert!(block_height, "{p:?} is below the ankle block's top {top} m");
            }
            // The shin's end ring and disc lie on it, within the block's width.
            let on_top = mesh.positions.iter().filter(near).filter(|p| (p[1] - top).abs() < 1e-5);
            let end = on_top.filter(|p| norm(sub(**p, [rest[ankle][0], top, rest[ankle][2]])) <= ANKLE_RADIUS_M + 1e-5);
            assert!(end.count() >= 2 * LIMB_SEGMENTS);
        }
    }

    #[test]
    fn the_head_reaches_above_the_head_joint() {
        let skeleton = adult_skeleton(1.0);
        let mesh = build(&skeleton).expect("22 joints fit");
        let head_top = mesh.positions.iter().map(|p| p[1]).fold(f32::NEG_INFINITY, f32::max);
        let head = rest_positions(&skeleton)[15][1];
        assert!(head_top > head + 0.1, "the head reaches {head_top} m, head joint at {head} m");
    }

    #[test]
    fn limbs_and_torso_are_as_thick_as_the_body_volume_capsules() {
        let skeleton = adult_skeleton(1.0);
        let mesh = build(&skeleton).expect("22 joints fit");
        let rest = rest_positions(&skeleton);
        // The capsules of one bone each (thighs, shins, upper arms), and the torso's middle bone.
        let bones: Vec<(usize, usize, f32)> = CAPSULES
            .into_iter()
            .filter(|&(a, b, _)| skeleton.parents[b] == Some(a))
            .chain([(3, 6, TORSO_RADIUS_M)])
            .collect();
        assert_eq!(bones.len(), 7);
        for (a, b, radius) in bones {
            let middle = scale(add(rest[a], rest[b]), 0.5);
            let skin = ([0; 4], [1.0, 0.0, 0.0, 0.0]);
            let station = Station::new(middle, normalize_or(sub(rest[b], rest[a]), UP), BACK, [1.0; 2], skin);
            for k in 0..8 {
                let direction = sub(station.point(TAU * k as f32 / 8.0 + 0.1), middle);
                let hit = first_hit(&mesh.positions, &mesh.indices, middle, direction);
                // A polygon of 12 sides is cos(15°) of its radius away across its flats.
                assert!(
                    hit <= radius + 1e-4 && hit >= radius * (PI / 12.0).cos() - 1e-4,
                    "{a}–{b}: {hit} m, {radius} m"
                );
            }
        }
    }

    #[test]
    fn a_knee_or_an_elbow_bent_90_degrees_leaves_no_gap() {
        let skeleton = adult_skeleton(1.0);
        let mesh = build(&skeleton).expect("22 joints fit");
        let rest = rest_positions(&skeleton);
        // (joint, the chain through it, axis of the bend, the thicker bone's radius): the left
        // shin swings back, the left forearm forward.
        let bends: [(usize, &[usize], Vec3, f32); 2] =
            [(4, &[1, 4, 7, 10], [1.0, 0.0, 0.0], THIGH_RADIUS_M), (18, &[16, 18, 20], DOWN, UPPER_ARM_RADIUS_M)];
        for (joint, chain, axis, radius) in bends {
            let rotation = Mat3::from_unit_quat(quat_from_axis_angle(axis, FRAC_PI_2));
            let (positions, posed, turned) = bent(&skeleton, &mesh, joint, rotation);
            // Nothing that moves comes off the bones further than it sat at rest.
            let rest_line: Vec<Vec3> = chain.iter().map(|&j| rest[j]).collect();
            let posed_line: Vec<Vec3> = chain.iter().map(|&j| posed[j]).collect();
            for (k, joints) in mesh.joints.iter().enumerate() {
                if (0..4).any(|s| mesh.weights[k][s] > 0.0 && turned[usize::from(joints[s])]) {
                    let (before, after) = (
                        distance_to_polyline(mesh.positions[k], &rest_line),
                        distance_to_polyline(positions[k], &posed_line),
                    );
                    assert!(
                        after <= before + 0.01,
                        "joint {joint}: vertex {k} {before} m off the bones at rest, {after} m bent"
                    );
                }
            }
            // The joint stays wrapped: every way out of it, other than along the two bones,
            // meets the skin about a radius away.
            let centre = posed[joint];
            let bones = [chain[0], chain[2]].map(|j| normalize_or(sub(posed[j], centre), UP));
            let count = 400;
            let mut rays = 0;
            for k in 0..count {
                let y = 1.0 - 2.0 * (k as f32 + 0.5) / count as f32;
                let angle = k as f32 * PI * (3.0 - 5.0f32.sqrt());
                let direction = [(1.0 - y * y).sqrt() * angle.cos(), y, (1.0 - y * y).sqrt() * angle.sin()];
                if bones.iter().any(|&bone| dot(direction, bone) > 0.5) {
                    continue;
                }
                let hit = first_hit(&positions, &mesh.indices, centre, direction);
                let reach = radius / (PI / 3.0).sin() + 0.01;
                assert!(hit <= reach, "joint {joint}: open towards {direction:?} ({hit} m)");
                rays += 1;
            }
            assert!(rays > count / 3, "{rays} rays");
        }
    }
}
