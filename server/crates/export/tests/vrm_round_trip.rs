//! The VRM outputs read back with the `gltf` crate: the `.vrma`'s `VRMC_vrm_animation` maps all
//! 22 humanoid bones to the nodes of those names, its nodes rest in the T-pose (identity
//! rotations), and forward kinematics of its animation reproduces the JSON document's positions;
//! the mannequin `.vrm` (`VRMC_vrm`) has the same skeleton at the same rest, skinned, unanimated.

mod common;

use common::gltf_asset::read;
use common::{json_positions, max_error, ROUND_TRIP_TOLERANCE_M};
use duodance_export::synthetic::synthetic_duet;
use duodance_export::{encode, vrm_model, Dancer, ExportOptions, Format, Rig, RootMotion};
use serde_json::Value;

const FRAMES: usize = 95;

/// The document and its root-level extension `name`.
fn document_with(bytes: &[u8], name: &str) -> (gltf::Document, Value) {
    let gltf = gltf::Gltf::from_slice(bytes).expect("the gltf crate reads the GLB");
    assert!(gltf.document.extensions_used().any(|used| used == name), "{name} is in extensionsUsed");
    let extension = gltf.document.extension_value(name).unwrap_or_else(|| panic!("the {name} extension")).clone();
    (gltf.document, extension)
}

/// Every one of our 22 joints' VRM bone maps to the node of that name, and nothing else is mapped.
fn check_human_bones(document: &gltf::Document, extension: &Value) {
    let bones = extension["humanoid"]["humanBones"].as_object().expect("humanoid.humanBones");
    assert_eq!(bones.len(), 22);
    for bone in Rig::Vrm.bone_names() {
        let node = bones[*bone]["node"].as_u64().unwrap_or_else(|| panic!("humanBones.{bone}.node")) as usize;
        assert_eq!(document.nodes().nth(node).and_then(|n| n.name()), Some(*bone));
    }
}

/// The VRM T-pose rest: identity rotations everywhere, the hips at the dancer's standing height.
/// Returns the rest hips height.
fn check_rest(document: &gltf::Document) -> f32 {
    for node in document.nodes() {
        let (_, rotation, scale) = node.transform().decomposed();
        assert_eq!((rotation, scale), ([0.0, 0.0, 0.0, 1.0], [1.0; 3]), "node {:?} rests unrotated", node.name());
    }
    let hips = document.nodes().find(|n| n.name() == Some("hips")).expect("hips");
    let height = hips.transform().decomposed().0[1];
    assert!(height > 0.5, "rest hips height {height} m");
    height
}

#[test]
fn the_vrma_maps_every_bone_and_rests_in_the_t_pose() {
    let dance = synthetic_duet(FRAMES);
    for dancer in [Dancer::Lead, Dancer::Follow] {
        let bytes = encode(&dance, Format::Vrma(dancer), &ExportOptions::default()).unwrap();
        let (document, extension) = document_with(&bytes, "VRMC_vrm_animation");
        assert_eq!(extension["specVersion"], "1.0");
        check_human_bones(&document, &extension);
        check_rest(&document);
        assert_eq!(document.meshes().count() + document.skins().count() + document.materials().count(), 0);
        let animations: Vec<&str> = document.animations().filter_map(|a| a.name()).collect();
        assert_eq!(animations, [dancer.name()]);
        // Rotations on every bone, translation on the hips only, no scale (the specification).
        let animation = document.animations().next().unwrap();
        for channel in animation.channels() {
            let (node, property) = (channel.target().node(), channel.target().property());
            match property {
                gltf::animation::Property::Rotation => {}
                gltf::animation::Property::Translation => assert_eq!(node.name(), Some("hips")),
                other => panic!("{other:?} channel on {:?}", node.name()),
            }
        }
        assert_eq!(animation.channels().count(), 23);
    }
}

#[test]
fn vrma_forward_kinematics_reproduces_the_json_positions() {
    let dance = synthetic_duet(FRAMES);
    for root_motion in [RootMotion::World, RootMotion::InPlace] {
        let options = ExportOptions { root_motion, ..Default::default() };
        let document: Value = serde_json::from_slice(&encode(&dance, Format::Json, &options).unwrap()).unwrap();
        for dancer in [Dancer::Lead, Dancer::Follow] {
            let asset = read(&encode(&dance, Format::Vrma(dancer), &options).unwrap(), dancer.name());
            assert_eq!(asset.key_times.len(), FRAMES);
            let names: Vec<String> = Rig::Vrm.bone_names().iter().map(|b| b.to_string()).collect();
            let (error, frame, joint) =
                max_error(&asset.joint_positions(&names, FRAMES), &json_positions(&document, dancer.name()));
            assert!(
                error < ROUND_TRIP_TOLERANCE_M,
                "{dancer:?} {root_motion:?}: {error} m at frame {frame} joint {joint}"
            );
            println!(
                "vrma {dancer:?} {root_motion:?}: largest joint error {error:.2e} m (frame {frame}, joint {joint})"
            );
        }
    }
}

#[test]
fn the_mannequin_is_a_vrm_1_model_of_the_same_rest_skeleton() {
    let dance = synthetic_duet(FRAMES);
    for dancer in [Dancer::Lead, Dancer::Follow] {
        let bytes = vrm_model(&dance, dancer).unwrap();
        let (document, extension) = document_with(&bytes, "VRMC_vrm");
        assert_eq!(extension["specVersion"], "1.0");
        check_human_bones(&document, &extension);
        let meta = &extension["meta"];
        assert_eq!(meta["name"], format!("DuoDance mannequin ({})", dancer.name()));
        assert_eq!(meta["authors"], serde_json::json!(["DuoDance"]));
        assert_eq!(meta["licenseUrl"], "https://vrm.dev/licenses/1.0/");
        assert_eq!(meta["otherLicenseUrl"], "https://creativecommons.org/publicdomain/zero/1.0/");
        assert_eq!(document.animations().count(), 0);
        let body = document.nodes().find(|n| n.name() == Some(&format!("{}_body", dancer.name()))).expect("body");
        assert_eq!(body.skin().expect("skinned").joints().count(), 22);
        // The same rest as the animation's, so three-vrm's hips scale (avatar rest hips height
        // over the animation's) is exactly 1 on it.
        let vrma = encode(&dance, Format::Vrma(dancer), &ExportOptions::default()).unwrap();
        let (animation_document, _) = document_with(&vrma, "VRMC_vrm_animation");
        assert_eq!(check_rest(&document), check_rest(&animation_document));
        for name in Rig::Vrm.bone_names() {
            let rest =
                |d: &gltf::Document| d.nodes().find(|n| n.name() == Some(*name)).unwrap().transform().decomposed().0;
            assert_eq!(rest(&document), rest(&animation_document), "{name}");
        }
    }
}
