//! Parses the BVH output with a minimal reader written here (not the writer's code), runs
//! forward kinematics (`parent · T(OFFSET) · R(channels in listed order)`) and compares every
//! joint of every frame with the JSON document's positions.

mod common;

use std::io::Read;

use common::{json_joint_names, json_positions, max_error, Rigid, ROUND_TRIP_TOLERANCE_M};
use duodance_export::synthetic::synthetic_duet;
use duodance_export::{encode, Dancer, ExportOptions, Format, Rig, RootMotion};

const FRAMES: usize = 95;

struct BvhJoint {
    name: String,
    parent: Option<usize>,
    offset: [f64; 3],
    channels: Vec<String>,
}

struct Bvh {
    joints: Vec<BvhJoint>,
    frame_time: f64,
    frames: Vec<Vec<f64>>,
}

fn parse(text: &str) -> Bvh {
    let mut tokens = text.split_whitespace().peekable();
    let mut next = || tokens.next().expect("unexpected end of BVH");
    assert_eq!(next(), "HIERARCHY");
    let mut joints: Vec<BvhJoint> = Vec::new();
    // Stack of open blocks: Some(joint) or None for an End Site.
    let mut open: Vec<Option<usize>> = Vec::new();
    loop {
        match next() {
            "ROOT" | "JOINT" => {
                let parent = open.iter().rev().find_map(|b| *b);
                joints.push(BvhJoint { name: next().to_string(), parent, offset: [0.0; 3], channels: Vec::new() });
                assert_eq!(next(), "{");
                open.push(Some(joints.len() - 1));
            }
            "End" => {
                assert_eq!(next(), "Site");
                assert_eq!(next(), "{");
                open.push(None);
            }
            "OFFSET" => {
                let offset = [0; 3].map(|_| next().parse::<f64>().expect("offset"));
                if let Some(Some(joint)) = open.last() {
                    joints[*joint].offset = offset;
                }
            }
            "CHANNELS" => {
                let count: usize = next().parse().expect("channel count");
                let joint = open.last().copied().flatten().expect("channels inside a joint");
                joints[joint].channels = (0..count).map(|_| next().to_string()).collect();
            }
            "}" => {
                open.pop();
            }
            "MOTION" => break,
            other => panic!("unexpected token {other}"),
        }
    }
    assert!(open.is_empty(), "unbalanced braces");
    assert_eq!(next(), "Frames:");
    let count: usize = next().parse().expect("frame count");
    assert_eq!((next(), next()), ("Frame", "Time:"));
    let frame_time: f64 = next().parse().expect("frame time");
    let per_frame: usize = joints.iter().map(|j| j.channels.len()).sum();
    let frames = (0..count).map(|_| (0..per_frame).map(|_| next().parse::<f64>().expect("value")).collect()).collect();
    Bvh { joints, frame_time, frames }
}

impl Bvh {
    fn positions(&self, joint_names: &[String]) -> Vec<Vec<[f64; 3]>> {
        self.frames
            .iter()
            .map(|values| {
                let mut world: Vec<Rigid> = Vec::with_capacity(self.joints.len());
                let mut values = values.iter();
                for joint in &self.joints {
                    let mut local = Rigid::translation(joint.offset);
                    for channel in &joint.channels {
                        let v = *values.next().expect("value");
                        let step = match channel.as_str() {
                            "Xposition" => Rigid::translation([v, 0.0, 0.0]),
                            "Yposition" => Rigid::translation([0.0, v, 0.0]),
                            "Zposition" => Rigid::translation([0.0, 0.0, v]),
                            "Xrotation" => Rigid::axis_rotation(0, v),
                            "Yrotation" => Rigid::axis_rotation(1, v),
                            "Zrotation" => Rigid::axis_rotation(2, v),
                            other => panic!("unknown channel {other}"),
                        };
                        local = local.then_local(&step);
                    }
                    let global = joint.parent.map_or(local, |p| world[p].then_local(&local));
                    world.push(global);
                }
                joint_names
                    .iter()
                    .map(|name| {
                        let index = self.joints.iter().position(|j| &j.name == name).expect("joint in BVH");
                        world[index].translation
                    })
                    .collect()
            })
            .collect()
    }
}

fn check_round_trip(root_motion: RootMotion, rig: Rig) {
    let dance = synthetic_duet(FRAMES);
    let json_options = ExportOptions { root_motion, ..Default::default() };
    let document: serde_json::Value =
        serde_json::from_slice(&encode(&dance, Format::Json, &json_options).unwrap()).unwrap();
    let options = ExportOptions { rig, ..json_options };
    for dancer in [Dancer::Lead, Dancer::Follow] {
        let text = String::from_utf8(encode(&dance, Format::Bvh(dancer), &options).unwrap()).unwrap();
        let bvh = parse(&text);
        assert_eq!(bvh.frames.len(), FRAMES);
        // a tool that takes the rate as 1 / frame time reads 30 fps to 1e-7, not 30.00003
        assert!((1.0 / bvh.frame_time - 30.0).abs() < 1e-7, "frame time {}", bvh.frame_time);
        assert_eq!(bvh.joints[0].channels.len(), 6, "the root has position channels");
        // The JSON document's joints are SMPL's, in the order of every rig's bone map.
        assert_eq!(json_joint_names(&document, dancer.name()), Rig::Smpl.bone_names());
        let joints: Vec<String> = rig.bone_names().iter().map(|name| name.to_string()).collect();
        let (error, frame, joint) = max_error(&bvh.positions(&joints), &json_positions(&document, dancer.name()));
        assert!(error < ROUND_TRIP_TOLERANCE_M, "{dancer:?}: {error} m at frame {frame} joint {joint}");
        println!("BVH {root_motion:?} {dancer:?}: largest joint error {error:.2e} m (frame {frame}, joint {joint})");
    }
}

#[test]
fn bvh_forward_kinematics_reproduces_the_json_positions() {
    check_round_trip(RootMotion::World, Rig::Smpl);
    check_round_trip(RootMotion::World, Rig::Mixamo);
}

#[test]
fn in_place_bvh_reproduces_the_in_place_json() {
    check_round_trip(RootMotion::InPlace, Rig::Smpl);
    check_round_trip(RootMotion::InPlace, Rig::Vrm);
}

#[test]
fn the_zip_holds_both_dancers_bvh() {
    let dance = synthetic_duet(FRAMES);
    let options = ExportOptions::default();
    let zip = encode(&dance, Format::BvhZip, &options).unwrap();
    let mut archive = zip::ZipArchive::new(std::io::Cursor::new(zip)).expect("a zip archive");
    assert_eq!(archive.len(), 2);
    for dancer in [Dancer::Lead, Dancer::Follow] {
        let mut entry = archive.by_name(&format!("{}.bvh", dancer.name())).expect("entry");
        assert_eq!(entry.compression(), zip::CompressionMethod::Deflated);
        let mut text = Vec::new();
        entry.read_to_end(&mut text).unwrap();
        assert_eq!(text, encode(&dance, Format::Bvh(dancer), &options).unwrap());
    }
}
