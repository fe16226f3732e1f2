//! The dance on the user's own characters: 10 s of real salsa (CMU take 12, cleaned as the
//! server cleans a generated dance) retargeted onto two characters of very different sizes and
//! conventions, made here from our own exports:
//! - the lead, 1.55 m tall: the mannequin on the Mixamo rig (T-pose bind, its nodes posed in
//!   the mocap rest, so the rest must come from the bind matrices);
//! - the follow, 1.90 m tall: the mannequin bound in an A-pose (arms 45° down) with Unreal
//!   bone names (`pelvis`, `thigh_l`, `upperarm_l`, …).
//!
//! Judged: soles within 1 cm of the floor on ≥ 99 % of the source's planted foot-frames, hand
//! holds within 3 cm of the source's wrist distance, capsule overlap no worse than the source's;
//! and the GLB, read back by the `gltf` crate, shows the joints where the retargeted duet has
//! them. Bad characters are typed errors with the `invalid_character` code.

mod common;

use duodance_export::character::Retargeted;
use duodance_export::synthetic::synthetic_duet;
use duodance_export::{
    encode, encode_on_characters, vrm_model, Character, CharacterError, Dancer, ExportError, ExportOptions, Format, Rig,
};
use duodance_motion::body::{lowest_corners, soles, FEET};
use duodance_motion::contact_metrics::{measure, wrists_within, HAND_HOLD_DISTANCE_M};
use duodance_motion::kinematics::forward_kinematics;
use duodance_motion::representation::{decode_dancer, RotationSource, DANCER_DIMS, PAIR_DIMS};
use duodance_motion::rotation::{norm, scale, sub, Mat3, Vec3};
use duodance_motion::skeleton::{smpl_skeleton, JOINT_COUNT};
use duodance_motion::{Dance, DancerMotion, DuetSkeleton, Skeleton};
use duodance_test_support::{read_npy, repo_root, UNREAL_BONE_NAMES as UNREAL};

/// The salsa take, cleaned as the server cleans a dance.
fn source_dance() -> Dance {
    let dir = repo_root().join("tests/fixtures/motion");
    let (_, frames) = read_npy(&dir.join("take12_10s.npy"));
    let skeleton = DuetSkeleton::load(&dir.join("skeleton.json")).unwrap();
    let decode = |offset: usize, skeleton: &Skeleton| {
        decode_dancer(&frames, PAIR_DIMS, offset, skeleton, RotationSource::default()).unwrap()
    };
    let mut dance = synthetic_duet(1);
    dance.lead = decode(0, &skeleton.lead);
    dance.follow = decode(DANCER_DIMS, &skeleton.follow);
    dance.music.duration_s = dance.frame_count() as f32 / dance.fps;
    dance.music.beats_s.clear();
    duodance_motion::cleanup::clean(&mut dance, false, 0);
    dance
}

/// A one-frame dance whose `dancer` stands at rest on `skeleton` (the other one too).
fn standing(skeleton: Skeleton) -> Dance {
    let local = vec![Mat3::IDENTITY; JOINT_COUNT];
    let root = skeleton.offsets[0];
    let position = forward_kinematics(&skeleton, root, &local).position;
    let motion = DancerMotion {
        skeleton,
        positions: position,
        local_rotations: vec![[0.0, 0.0, 0.0, 1.0]; JOINT_COUNT],
        root_translation: vec![root],
        foot_contacts: vec![[true; 4]],
    };
    let mut dance = synthetic_duet(1);
    dance.lead = motion.clone();
    dance.follow = motion;
    dance
}

/// The mannequin of `skeleton` as a one-character GLB on `rig`.
fn mannequin(skeleton: Skeleton, rig: Rig) -> Vec<u8> {
    encode(&standing(skeleton), Format::Glb(Some(Dancer::Lead)), &ExportOptions { rig, ..Default::default() }).unwrap()
}

/// Height of a character GLB: its skinned mesh's vertical extent, metres.
fn mesh_height(glb: &[u8]) -> f32 {
    let (document, _, _) = gltf::import_slice(glb).unwrap();
    let mesh = document.meshes().next().unwrap();
    let bounds = mesh.primitives().next().unwrap().bounding_box();
    bounds.max[1] - bounds.min[1]
}

/// `skeleton` scaled so that its mannequin (built by `make`) is `height` metres tall.
fn sized(skeleton: &Skeleton, height: f32, make: impl Fn(Skeleton) -> Vec<u8>) -> Vec<u8> {
    let mut factor = 1.0;
    let scaled = |f: f32| smpl_skeleton(skeleton.offsets.iter().map(|&o| scale(o, f)).collect());
    for _ in 0..3 {
        let now = mesh_height(&make(scaled(factor)));
        // The head's and feet's sizes are fixed: scale what the bones make of the height.
        factor *= 1.0 + (height - now) / (now - 0.25);
    }
    let glb = make(scaled(factor));
    let now = mesh_height(&glb);
    assert!((now - height).abs() < 0.01, "mannequin {now} m tall, wanted {height}");
    glb
}

/// The mannequin bound in an A-pose (arms 45° down), with Unreal bone names.
fn a_pose_unreal(mut skeleton: Skeleton) -> Vec<u8> {
    for (joints, side) in [([18, 20], 1.0f32), ([19, 21], -1.0)] {
        let down = [side * std::f32::consts::FRAC_1_SQRT_2, -std::f32::consts::FRAC_1_SQRT_2, 0.0];
        for j in joints {
            skeleton.offsets[j] = scale(down, norm(skeleton.offsets[j]));
        }
    }
    skeleton.joint_names = UNREAL.iter().map(|n| n.to_string()).collect();
    mannequin(skeleton, Rig::Smpl)
}

/// The lowest sole corner of each foot of `motion` in `frame`, metres (left, right).
fn sole_heights(motion: &DancerMotion, frame: usize) -> [f32; 2] {
    let local: Vec<Mat3> = motion.frame_rotations(frame).iter().map(|&q| Mat3::from_quat(q)).collect();
    let global = forward_kinematics(&motion.skeleton, motion.root_translation[frame], &local).global;
    let soles = soles(&motion.skeleton);
    [0, 1].map(|side| {
        let ankle = FEET[side].0;
        let (heel, tip) = lowest_corners(&soles[side], motion.frame_positions(frame)[ankle], &global[ankle]);
        heel.min(tip)
    })
}

#[test]
fn a_duet_on_two_characters_of_other_sizes_keeps_floor_holds_and_bodies_apart() {
    let source = source_dance();
    let mixamo = Rig::Mixamo.bone_names().map(String::from);
    let unreal = UNREAL.map(String::from);
    // A short Mixamo lead and a tall A-posed Unreal follow, then the other way round.
    for (lead_height, follow_height) in [(1.55, 1.90), (1.90, 1.55)] {
        eprintln!("lead {lead_height} m (Mixamo), follow {follow_height} m (A-pose, Unreal names)");
        let lead_glb = sized(&source.lead.skeleton, lead_height, |s| mannequin(s, Rig::Mixamo));
        let follow_glb = sized(&source.follow.skeleton, follow_height, a_pose_unreal);
        let lead = Character::parse(&lead_glb).unwrap();
        let follow = Character::parse(&follow_glb).unwrap();
        assert_eq!(lead.bones_found_by(), "Mixamo bone names");
        assert_eq!(follow.bones_found_by(), "Unreal bone names");
        let (glb, retargeted) = encode_on_characters(&source, Some(&lead), Some(&follow)).unwrap();
        if let Ok(dir) = std::env::var("DUODANCE_CHARACTER_GLB_DIR") {
            std::fs::write(format!("{dir}/lead-{lead_height}-mixamo.glb"), &lead_glb).unwrap();
            std::fs::write(format!("{dir}/follow-{follow_height}-a-pose-unreal.glb"), &follow_glb).unwrap();
            std::fs::write(format!("{dir}/duet-on-characters-{lead_height}-{follow_height}.glb"), &glb).unwrap();
        }
        judge(&source, &glb, &retargeted, [&mixamo, &unreal]);
    }
}

/// The judged figures of `retargeted` (and its `glb`) against `source`; `names`: each
/// character's bone names in SMPL order.
fn judge(source: &Dance, glb: &[u8], retargeted: &Retargeted, names: [&[String; JOINT_COUNT]; 2]) {
    let result = &retargeted.dance;
    assert_eq!(result.frame_count(), source.frame_count());

    // Soles: on the source's planted foot-frames (flagged in contact, the sole within 1 cm of
    // the floor), the character's sole is within 1 cm of it.
    let (mut planted, mut on_floor, mut worst) = (0usize, 0usize, 0.0f32);
    for (source_motion, motion) in [(&source.lead, &result.lead), (&source.follow, &result.follow)] {
        for f in 0..source.frame_count() {
            let before = sole_heights(source_motion, f);
            let after = sole_heights(motion, f);
            for side in 0..2 {
                let flagged = source_motion.foot_contacts[f][2 * side] || source_motion.foot_contacts[f][2 * side + 1];
                if flagged && before[side].abs() <= 0.01 {
                    planted += 1;
                    on_floor += usize::from(after[side].abs() <= 0.01);
                    worst = worst.max(after[side].abs());
                }
            }
        }
    }
    let share = on_floor as f32 / planted as f32;
    eprintln!(
        "soles: {on_floor}/{planted} planted foot-frames within 1 cm ({:.2} %), worst {:.1} mm",
        100.0 * share,
        worst * 1e3
    );
    assert!(planted > 100 && share >= 0.99, "{on_floor}/{planted} planted foot-frames on the floor");

    // Holds: wherever the source's wrists hold (within the measures' 15 cm, and within the 30 cm
    // that the retargeting carries), the characters' are as far apart ± 3 cm.
    for within in [HAND_HOLD_DISTANCE_M, 2.0 * HAND_HOLD_DISTANCE_M] {
        let (mut holds, mut kept, mut largest) = (0usize, 0usize, 0.0f32);
        for f in 0..source.frame_count() {
            let apart = |d: &Dance, (a, b): (usize, usize)| {
                norm(sub(d.follow.frame_positions(f)[b], d.lead.frame_positions(f)[a]))
            };
            // Each wrist holds one hand: the nearest pair first.
            let mut pairs = wrists_within(&source.lead, &source.follow, f, within);
            pairs.sort_by(|&p, &q| apart(source, p).total_cmp(&apart(source, q)));
            let mut holding: Vec<(usize, usize)> = Vec::new();
            for (a, b) in pairs {
                if holding.iter().all(|&(x, y)| x != a && y != b) {
                    holding.push((a, b));
                }
            }
            for pair in holding {
                let distance = |d: &Dance| apart(d, pair);
                let error = (distance(result) - distance(source)).abs();
                holds += 1;
                kept += usize::from(error <= 0.03);
                largest = largest.max(error);
            }
        }
        eprintln!(
            "holds within {within} m: {kept}/{holds} wrist-pair frames within 3 cm of the source's distance, \
             largest {:.1} mm",
            largest * 1e3
        );
        assert!(holds > 40 && kept == holds, "{kept}/{holds} holds kept, largest error {largest} m");
    }

    // Bodies: capsule overlap no worse than the source's.
    let (before, after) = (measure(source), measure(result));
    eprintln!(
        "capsules: overlap {:.2} % of frames (source {:.2} %), deepest {:.1} mm (source {:.1} mm)",
        100.0 * after.overlap,
        100.0 * before.overlap,
        after.deepest_overlap_m * 1e3,
        before.deepest_overlap_m * 1e3
    );
    assert!(after.overlap <= before.overlap + 1e-6, "{after:?} vs {before:?}");
    assert!(after.deepest_overlap_m <= before.deepest_overlap_m.max(0.01), "{after:?} vs {before:?}");

    // The GLB: every humanoid bone where the retargeted duet has its joint (raised by the
    // toe height), within 1 mm.
    let asset = common::gltf_asset::read(glb, "dance");
    let mut largest = 0.0f64;
    for (side, (motion, names)) in [(&result.lead, names[0]), (&result.follow, names[1])].into_iter().enumerate() {
        let lift = retargeted.toe_heights_m[side];
        for (joint, name) in names.iter().enumerate() {
            if joint == 10 || joint == 11 {
                continue; // toes: not driven (the model's toe rotations are noise)
            }
            let node = asset.node(name).index();
            for f in (0..motion.frame_count()).step_by(7) {
                let got = asset.world(node, f).translation;
                let want = motion.frame_positions(f)[joint];
                let want: Vec3 = [want[0], want[1] + lift, want[2]];
                let error = (0..3).map(|k| (got[k] - f64::from(want[k])).powi(2)).sum::<f64>().sqrt();
                largest = largest.max(error);
            }
        }
    }
    eprintln!("GLB joints: largest error {:.3} mm", largest * 1e3);
    assert!(largest < 1e-3, "a bone is {largest} m from its joint");
    let (document, _, _) = gltf::import_slice(glb).unwrap();
    let names: Vec<_> = document.animations().map(|a| a.name().unwrap_or_default().to_string()).collect();
    assert_eq!(names, ["dance", "lead", "follow"]);
    assert_eq!(document.meshes().count(), 2);
    assert_eq!(document.skins().count(), 2);
}

#[test]
fn a_missing_character_is_our_mannequin_and_vrm_humanoids_are_read() {
    let dance = synthetic_duet(30);
    let vrm = vrm_model(&dance, Dancer::Follow).unwrap();
    let character = Character::parse(&vrm).unwrap();
    assert_eq!(character.bones_found_by(), "VRM 1.0 humanoid");
    let (glb, retargeted) = encode_on_characters(&dance, None, Some(&character)).unwrap();
    assert_eq!(retargeted.dance.frame_count(), 30);
    let (document, _, _) = gltf::import_slice(&glb).unwrap();
    assert_eq!(document.skins().count(), 2);
}

#[test]
fn bad_characters_are_refused_naming_what_is_wrong() {
    let skeleton = synthetic_duet(1).lead.skeleton;
    let named = |names: &dyn Fn(usize) -> String| {
        let mut s = skeleton.clone();
        s.joint_names = (0..JOINT_COUNT).map(names).collect();
        mannequin(s, Rig::Smpl)
    };
    let no_bones = named(&|j| format!("bone{j}"));
    assert_eq!(Character::parse(&no_bones).unwrap_err(), CharacterError::NoHumanoidBones);
    let missing = named(&|j| if j == 19 || j == 7 { format!("extra{j}") } else { UNREAL[j].to_string() });
    match Character::parse(&missing).unwrap_err() {
        CharacterError::MissingBones { missing, found_by } => {
            assert_eq!(missing, ["foot_l", "lowerarm_r"]);
            assert_eq!(found_by, "Unreal bone names");
        }
        other => panic!("{other:?}"),
    }
    assert!(matches!(Character::parse(b"not a model"), Err(CharacterError::NotGltf(_))));
    let huge = vec![0u8; duodance_export::character::MAX_CHARACTER_BYTES + 1];
    assert!(matches!(Character::parse(&huge), Err(CharacterError::TooLarge { .. })));
    let error = ExportError::Character { dancer: "lead", error: CharacterError::NoHumanoidBones };
    assert_eq!(error.code().as_str(), "invalid_character");
    assert!(error.to_string().starts_with("lead character: no humanoid bones"), "{error}");
}

/// Column-major 4×4 product `a · b`.
fn mat_mul(a: &[[f64; 4]; 4], b: &[[f64; 4]; 4]) -> [[f64; 4]; 4] {
    // gltf's matrices are column-major: m[column][row].
    std::array::from_fn(|c| std::array::from_fn(|r| (0..4).map(|k| a[k][r] * b[c][k]).sum()))
}

/// World position of node `name` at keyframe `frame` of `animation`, scales included.
fn world_position(glb: &[u8], animation: &str, name: &str, frame: usize) -> [f64; 3] {
    use gltf::animation::util::ReadOutputs;
    let (document, buffers, _) = gltf::import_slice(glb).unwrap();
    let mut parent = std::collections::HashMap::new();
    for node in document.nodes() {
        for child in node.children() {
            parent.insert(child.index(), node.index());
        }
    }
    let animation = document.animations().find(|a| a.name() == Some(animation)).unwrap();
    let (mut rotations, mut translations) = (std::collections::HashMap::new(), std::collections::HashMap::new());
    for channel in animation.channels() {
        let reader = channel.reader(|b| Some(&buffers[b.index()]));
        let node = channel.target().node().index();
        match reader.read_outputs().unwrap() {
            ReadOutputs::Rotations(r) => drop(rotations.insert(node, r.into_f32().nth(frame).unwrap())),
            ReadOutputs::Translations(t) => drop(translations.insert(node, t.into_iter().nth(frame).unwrap())),
            _ => {}
        }
    }
    let local = |index: usize| -> [[f64; 4]; 4] {
        let node = document.nodes().nth(index).unwrap();
        let (t, r, s) = node.transform().decomposed();
        let t = translations.get(&index).copied().unwrap_or(t);
        let r = rotations.get(&index).copied().unwrap_or(r);
        gltf::scene::Transform::Decomposed { translation: t, rotation: r, scale: s }.matrix().map(|c| c.map(f64::from))
    };
    let mut node = document.nodes().find(|n| n.name() == Some(name)).unwrap().index();
    let mut world = local(node);
    while let Some(&p) = parent.get(&node) {
        world = mat_mul(&local(p), &world);
        node = p;
    }
    [world[3][0], world[3][1], world[3][2]]
}

/// The Mixamo mannequin as glTF JSON without mesh or skin (so its nodes' own transforms are its
/// rest), optionally under an `Armature` node turned to face −Z and scaled 0.01 with its bones in
/// centimetres, as FBX conversions write characters.
fn bare_skeleton(in_centimetres: bool) -> Vec<u8> {
    let skeleton = synthetic_duet(1).lead.skeleton;
    let text = encode(
        &standing(skeleton),
        Format::Gltf(Some(Dancer::Lead)),
        &ExportOptions { rig: Rig::Mixamo, ..Default::default() },
    )
    .unwrap();
    let mut json: serde_json::Value = serde_json::from_slice(&text).unwrap();
    let root = json.as_object_mut().unwrap();
    for key in ["skins", "meshes", "materials", "animations"] {
        root.remove(key);
    }
    let nodes = json["nodes"].as_array_mut().unwrap();
    for node in nodes.iter_mut() {
        let node = node.as_object_mut().unwrap();
        node.remove("mesh");
        node.remove("skin");
    }
    let character = nodes.iter().position(|n| n["name"] == "lead").unwrap();
    if in_centimetres {
        for node in nodes.iter_mut() {
            if let Some(t) = node.get_mut("translation") {
                *t = serde_json::json!(t
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|v| v.as_f64().unwrap() * 100.0)
                    .collect::<Vec<_>>());
            }
        }
        let hips = nodes[character]["children"].clone();
        let armature = nodes.len();
        nodes.push(serde_json::json!({
            "name": "Armature", "scale": [0.01, 0.01, 0.01], "rotation": [0.0, 1.0, 0.0, 0.0], "children": hips,
        }));
        nodes[character]["children"] = serde_json::json!([armature]);
    }
    json["scenes"][0]["nodes"] = serde_json::json!([character]);
    serde_json::to_vec(&json).unwrap()
}

#[test]
fn an_armature_scaled_to_centimetres_and_facing_back_dances_the_same() {
    let dance = synthetic_duet(40);
    let plain = Character::parse(&bare_skeleton(false)).unwrap();
    let scaled = Character::parse(&bare_skeleton(true)).unwrap();
    assert_eq!(scaled.bones_found_by(), "Mixamo bone names");
    assert!((plain.hips_height_m() - scaled.hips_height_m()).abs() < 1e-4);
    let (_, on_plain) = encode_on_characters(&dance, Some(&plain), None).unwrap();
    let (glb, on_scaled) = encode_on_characters(&dance, Some(&scaled), None).unwrap();
    let (a, b) = (&on_plain.dance.lead, &on_scaled.dance.lead);
    let largest = a.positions.iter().zip(&b.positions).map(|(p, q)| norm(sub(*p, *q))).fold(0.0, f32::max);
    assert!(largest < 1e-4, "the armature's scale and turn moved a joint by {largest} m");
    // The scaled, turned bones are where the retargeted joints are, facing the partner.
    let lift = on_scaled.toe_heights_m[0];
    for f in [0, 13, 39] {
        for (joint, name) in [(0, "mixamorig:Hips"), (20, "mixamorig:LeftHand"), (7, "mixamorig:LeftFoot")] {
            let got = world_position(&glb, "lead", name, f);
            let want = b.frame_positions(f)[joint];
            let error = (0..3)
                .map(|k| (got[k] - f64::from(want[k] + if k == 1 { lift } else { 0.0 })).powi(2))
                .sum::<f64>()
                .sqrt();
            assert!(error < 1e-3, "frame {f} {name}: {got:?} vs {want:?}");
        }
    }
}

#[test]
fn gltf_json_with_embedded_buffers_is_read_and_external_files_are_refused() {
    let skeleton = synthetic_duet(1).follow.skeleton;
    let text = encode(&standing(skeleton), Format::Gltf(Some(Dancer::Follow)), &ExportOptions::default()).unwrap();
    let character = Character::parse(&text).unwrap();
    assert_eq!(character.bones_found_by(), "SMPL bone names");
    let mut json: serde_json::Value = serde_json::from_slice(&text).unwrap();
    json["buffers"][0]["uri"] = "body.bin".into();
    match Character::parse(&serde_json::to_vec(&json).unwrap()) {
        Err(CharacterError::Unsupported(why)) => assert!(why.contains("separate file"), "{why}"),
        other => panic!("{other:?}"),
    }
}
