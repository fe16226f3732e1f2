//! Parses the glTF and GLB output back with the `gltf` crate (an independent reader), runs
//! forward kinematics over its node hierarchy and animation, and compares every joint of every
//! frame with the JSON document's positions.

mod common;

use common::gltf_asset::read;
use common::{json_joint_names, json_positions, max_error, ROUND_TRIP_TOLERANCE_M};
use duodance_export::synthetic::synthetic_duet;
use duodance_export::{encode, Dancer, ExportOptions, Format, Rig, RootMotion};

const FRAMES: usize = 95;

/// The node names of `role`'s joints in SMPL order: the rig's bones, prefixed with the role
/// where the file holds both dancers.
fn bone_names(rig: Rig, role: &str, both: bool) -> Vec<String> {
    let prefix = if both { format!("{role}_") } else { String::new() };
    rig.bone_names().iter().map(|bone| format!("{prefix}{bone}")).collect()
}

/// Every joint of every frame of the file's characters, through the animation that moves each
/// (`dance` with both dancers, and each character's own), against the JSON document's positions.
fn check_round_trip(format: Format, options: ExportOptions) {
    let dance = synthetic_duet(FRAMES);
    let json_options = ExportOptions { root_motion: options.root_motion, ..Default::default() };
    let document: serde_json::Value =
        serde_json::from_slice(&encode(&dance, Format::Json, &json_options).unwrap()).unwrap();
    let bytes = encode(&dance, format, &options).unwrap();
    let roles: Vec<&str> = match format {
        Format::Gltf(Some(dancer)) | Format::Glb(Some(dancer)) => vec![dancer.name()],
        _ => vec!["lead", "follow"],
    };
    let both = roles.len() == 2;
    let (document_gltf, _, _) = gltf::import_slice(&bytes).unwrap();
    let animations: Vec<&str> = document_gltf.animations().filter_map(|a| a.name()).collect();
    assert_eq!(animations, if both { vec!["dance", "lead", "follow"] } else { roles.clone() });
    for &role in &roles {
        assert_eq!(json_joint_names(&document, role), Rig::Smpl.bone_names());
        for animation in if both { vec!["dance", role] } else { vec![role] } {
            let asset = read(&bytes, animation);
            assert_eq!(asset.key_times.len(), FRAMES);
            assert!((asset.key_times[30] - 1.0).abs() < 1e-6, "30 fps keyframes");
            let names = bone_names(options.rig, role, both);
            let (error, frame, joint) =
                max_error(&asset.joint_positions(&names, FRAMES), &json_positions(&document, role));
            assert!(
                error < ROUND_TRIP_TOLERANCE_M,
                "{format:?} {options:?} {role} in `{animation}`: {error} m at frame {frame} joint {joint}"
            );
            println!("{format:?} {options:?} {role} `{animation}`: largest joint error {error:.2e} m (frame {frame}, joint {joint})");
        }
    }
}

#[test]
fn gltf_forward_kinematics_reproduces_the_json_positions() {
    check_round_trip(Format::Gltf(None), ExportOptions::default());
}

#[test]
fn glb_forward_kinematics_reproduces_the_json_positions_in_place_too() {
    check_round_trip(Format::Glb(None), ExportOptions::default());
    check_round_trip(Format::Glb(None), ExportOptions { root_motion: RootMotion::InPlace, ..Default::default() });
}

#[test]
fn every_rig_one_dancer_and_the_root_bone_reproduce_the_json_positions() {
    for rig in [Rig::Vrm, Rig::Mixamo] {
        check_round_trip(Format::Glb(None), ExportOptions { rig, ..Default::default() });
        check_round_trip(Format::Gltf(Some(Dancer::Follow)), ExportOptions { rig, ..Default::default() });
    }
    for root_motion in [RootMotion::World, RootMotion::InPlace] {
        let options = ExportOptions {
            root_motion,
            rig: Rig::Mixamo,
            root_bone: true,
            skeleton_only: root_motion == RootMotion::InPlace,
        };
        check_round_trip(Format::Glb(None), options);
        check_round_trip(Format::Glb(Some(Dancer::Lead)), options);
    }
}

#[test]
fn the_root_bone_stands_on_the_floor_under_the_pelvis_facing_its_way() {
    let dance = synthetic_duet(FRAMES);
    let options = ExportOptions { root_bone: true, ..Default::default() };
    let asset = read(&encode(&dance, Format::Glb(Some(Dancer::Lead)), &options).unwrap(), "lead");
    let root = asset.node("root");
    assert_eq!(asset.node("pelvis").index(), root.children().next().expect("the pelvis under the root").index());
    for frame in [0, 40, FRAMES - 1] {
        let world = asset.world(root.index(), frame);
        let pelvis = dance.lead.root_translation[frame];
        assert!(world.translation[1].abs() < 1e-9, "the root is on the floor");
        assert!((world.translation[0] - f64::from(pelvis[0])).abs() < 1e-6);
        assert!((world.translation[2] - f64::from(pelvis[2])).abs() < 1e-6);
        // The root turns about +Y only, and its forward (+Z) points where the hips face.
        let forward = [world.rotation[0][2], world.rotation[1][2], world.rotation[2][2]];
        assert!(forward[1].abs() < 1e-6 && world.rotation[1][1] > 1.0 - 1e-6);
        let hips = dance.lead.frame_positions(frame);
        let across = [hips[1][0] - hips[2][0], hips[1][2] - hips[2][2]]; // right → left hip, +X at rest
        let hip_forward = [-across[1], across[0]]; // left × up, on the floor
        let cosine = (forward[0] * f64::from(hip_forward[0]) + forward[2] * f64::from(hip_forward[1]))
            / f64::from(hip_forward[0].hypot(hip_forward[1]));
        assert!(cosine > 0.9, "frame {frame}: root forward {forward:?}, hips face {hip_forward:?}");
    }
}

#[test]
fn the_skins_bind_the_rest_pose_and_the_scene_carries_the_music() {
    let dance = synthetic_duet(FRAMES);
    let bytes = encode(&dance, Format::Glb(None), &ExportOptions::default()).unwrap();
    let asset = read(&bytes, "dance");
    let (_, buffers, _) = gltf::import_slice(&bytes).unwrap();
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

#[test]
fn a_skeleton_only_file_has_skins_and_animations_but_no_mesh() {
    let dance = synthetic_duet(FRAMES);
    let options = ExportOptions { skeleton_only: true, ..Default::default() };
    let (document, _, _) = gltf::import_slice(encode(&dance, Format::Glb(None), &options).unwrap()).unwrap();
    assert_eq!(document.meshes().count(), 0);
    assert_eq!(document.skins().map(|skin| skin.joints().count()).collect::<Vec<_>>(), [22, 22]);
    assert_eq!(document.animations().count(), 3);
    let roots: Vec<&str> = document.default_scene().unwrap().nodes().filter_map(|n| n.name()).collect();
    assert_eq!(roots, ["lead", "follow"]);
}

#[test]
fn a_looped_dance_closes_its_animations_with_the_first_frame_again() {
    let mut dance = synthetic_duet(FRAMES);
    dance.generation.looped = Some(duodance_motion::looping::LoopReport::default());
    let bytes = encode(&dance, Format::Glb(None), &ExportOptions::default()).unwrap();
    for animation in ["dance", "lead", "follow"] {
        let asset = read(&bytes, animation);
        assert_eq!(asset.key_times.len(), FRAMES + 1, "`{animation}`: every frame and the closing key");
        assert!((asset.key_times[FRAMES] - FRAMES as f32 / 30.0).abs() < 1e-5);
        for role in ["lead", "follow"] {
            let positions = asset.joint_positions(&bone_names(Rig::Smpl, role, true), FRAMES + 1);
            let (first, closing) = (&positions[0], &positions[FRAMES]);
            let apart = first.iter().zip(closing).map(|(a, b)| (0..3).map(|i| (a[i] - b[i]).abs()).fold(0.0, f64::max));
            assert!(apart.fold(0.0, f64::max) < 1e-5, "`{animation}` {role}: the closing key is the first frame");
        }
    }
    // The document and the file agree on the loop's length: its period, frame_count / fps.
    let extras = read(&bytes, "dance").document.default_scene().unwrap().extras().as_ref().unwrap().get().to_owned();
    let extras: serde_json::Value = serde_json::from_str(&extras).unwrap();
    let document: serde_json::Value =
        serde_json::from_slice(&encode(&dance, Format::Json, &ExportOptions::default()).unwrap()).unwrap();
    assert_eq!(extras["frame_count"], FRAMES);
    for duration in [&extras["duration_s"], &document["duration_s"]] {
        assert!((duration.as_f64().unwrap() - FRAMES as f64 / 30.0).abs() < 1e-5, "{duration}");
    }
    let vrma = encode(&dance, Format::Vrma(Dancer::Lead), &ExportOptions::default()).unwrap();
    assert_eq!(read(&vrma, "lead").key_times.len(), FRAMES + 1);
    // Unlooped, one key per frame.
    dance.generation.looped = None;
    let bytes = encode(&dance, Format::Glb(None), &ExportOptions::default()).unwrap();
    assert_eq!(read(&bytes, "dance").key_times.len(), FRAMES);
}
