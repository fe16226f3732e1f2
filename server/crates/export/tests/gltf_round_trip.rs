//! Parses the glTF and GLB output back with the `gltf` crate (an independent reader), runs
//! forward kinematics over its node hierarchy and animation, and compares every joint of every
//! frame with the JSON document's positions.

mod common;

use std::collections::HashMap;

use common::{json_joint_names, json_positions, max_error, Rigid, ROUND_TRIP_TOLERANCE_M};
use duodance_export::synthetic::synthetic_duet;
use duodance_export::{encode, ExportOptions, Format, RootMotion};
use gltf::animation::util::ReadOutputs;

const FRAMES: usize = 95;

/// Per node: the parent and the local translation/rotation per frame (animated or static).
struct Asset {
    document: gltf::Document,
    parent: HashMap<usize, usize>,
    translations: HashMap<usize, Vec<[f64; 3]>>,
    rotations: HashMap<usize, Vec<[f64; 4]>>,
    key_times: Vec<f32>,
}

fn read(bytes: &[u8]) -> Asset {
    let (document, buffers, _) = gltf::import_slice(bytes).expect("the gltf crate reads the asset");
    let mut parent = HashMap::new();
    for node in document.nodes() {
        for child in node.children() {
            parent.insert(child.index(), node.index());
        }
    }
    let animation = document.animations().next().expect("one animation");
    assert_eq!(document.animations().count(), 1);
    let mut translations = HashMap::new();
    let mut rotations = HashMap::new();
    let mut key_times = Vec::new();
    for channel in animation.channels() {
        let reader = channel.reader(|buffer| Some(&buffers[buffer.index()]));
        key_times = reader.read_inputs().expect("inputs").collect();
        let node = channel.target().node().index();
        match reader.read_outputs().expect("outputs") {
            ReadOutputs::Translations(values) => {
                translations.insert(node, values.map(|v| v.map(f64::from)).collect());
            }
            ReadOutputs::Rotations(values) => {
                rotations.insert(node, values.into_f32().map(|q| q.map(f64::from)).collect());
            }
            ReadOutputs::Scales(_) | ReadOutputs::MorphTargetWeights(_) => {
                panic!("only rotations and translations are animated")
            }
        }
    }
    Asset { document, parent, translations, rotations, key_times }
}

impl Asset {
    fn node(&self, name: &str) -> gltf::Node<'_> {
        self.document.nodes().find(|n| n.name() == Some(name)).unwrap_or_else(|| panic!("node {name}"))
    }

    /// World transform of `node` at keyframe `frame`.
    fn world(&self, node: usize, frame: usize) -> Rigid {
        let (translation, rotation, scale) = self.document.nodes().nth(node).expect("node").transform().decomposed();
        assert_eq!(scale, [1.0; 3], "no scaling is expected");
        let t = self.translations.get(&node).map_or(translation.map(f64::from), |v| v[frame]);
        let r = self.rotations.get(&node).map_or(rotation.map(f64::from), |v| v[frame]);
        let local = Rigid::from_translation_quaternion(t, r);
        match self.parent.get(&node) {
            Some(&parent) => self.world(parent, frame).then_local(&local),
            None => local,
        }
    }

    fn joint_positions(&self, role: &str, joints: &[String], frames: usize) -> Vec<Vec<[f64; 3]>> {
        let nodes: Vec<usize> = joints.iter().map(|j| self.node(&format!("{role}_{j}")).index()).collect();
        (0..frames).map(|f| nodes.iter().map(|&n| self.world(n, f).translation).collect()).collect()
    }
}

fn check_round_trip(format: Format, root_motion: RootMotion) {
    let dance = synthetic_duet(FRAMES);
    let options = ExportOptions { root_motion };
    let document: serde_json::Value = serde_json::from_slice(&encode(&dance, Format::Json, &options).unwrap()).unwrap();
    let asset = read(&encode(&dance, format, &options).unwrap());
    assert_eq!(asset.key_times.len(), FRAMES);
    assert!((asset.key_times[30] - 1.0).abs() < 1e-6, "30 fps keyframes");
    for role in ["lead", "follow"] {
        let joints = json_joint_names(&document, role);
        let (error, frame, joint) =
            max_error(&asset.joint_positions(role, &joints, FRAMES), &json_positions(&document, role));
        assert!(error < ROUND_TRIP_TOLERANCE_M, "{format:?} {role}: {error} m at frame {frame} joint {joint}");
        println!("{format:?} {root_motion:?} {role}: largest joint error {error:.2e} m (frame {frame}, joint {joint})");
    }
}

#[test]
fn gltf_forward_kinematics_reproduces_the_json_positions() {
    check_round_trip(Format::Gltf, RootMotion::World);
}

#[test]
fn glb_forward_kinematics_reproduces_the_json_positions_in_place_too() {
    check_round_trip(Format::Glb, RootMotion::World);
    check_round_trip(Format::Glb, RootMotion::InPlace);
}

#[test]
fn the_skins_bind_the_rest_pose_and_the_scene_carries_the_music() {
    let dance = synthetic_duet(FRAMES);
    let asset = read(&encode(&dance, Format::Glb, &ExportOptions::default()).unwrap());
    let (_, buffers, _) = gltf::import_slice(encode(&dance, Format::Glb, &ExportOptions::default()).unwrap()).unwrap();
    let scene = asset.document.default_scene().expect("a default scene");
    let roots: Vec<&str> = scene.nodes().filter_map(|n| n.name()).collect();
    assert_eq!(roots, ["lead", "lead_body", "follow", "follow_body"]);
    for (role, motion) in dance.dancers() {
        let body = asset.node(&format!("{role}_body"));
        let skin = body.skin().expect("the body is skinned");
        let inverse_bind: Vec<[[f32; 4]; 4]> =
            skin.reader(|b| Some(&buffers[b.index()])).read_inverse_bind_matrices().expect("IBMs").collect();
        // Rest pose: offsets accumulated from the root, rotations identity.
        let mut rest = vec![[0.0f32; 3]; motion.skeleton.joint_count()];
        for (joint, parent) in motion.skeleton.parents.iter().enumerate() {
            let base = parent.map_or([0.0; 3], |p| rest[p]);
            rest[joint] = [0, 1, 2].map(|i| base[i] + motion.skeleton.offsets[joint][i]);
        }
        for (joint, (node, matrix)) in skin.joints().zip(&inverse_bind).enumerate() {
            assert_eq!(node.name(), Some(format!("{role}_{}", motion.skeleton.joint_names[joint]).as_str()));
            for i in 0..3 {
                assert!((matrix[3][i] + rest[joint][i]).abs() < 1e-6, "{role} joint {joint} bind translation");
            }
        }
    }
    let extras: serde_json::Value = serde_json::from_str(scene.extras().as_ref().expect("scene extras").get()).unwrap();
    assert_eq!(extras["tempo_bpm"], 120.0);
    assert_eq!(extras["root_motion"], "world");
    assert_eq!(extras["beats_s"].as_array().unwrap().len(), dance.music.beats_s.len());
}
