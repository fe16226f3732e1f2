//! Writes every export format, rig and option of a procedural duet into a directory, with
//! `index.json` saying what each file must hold, for the real-client checks of
//! `scripts/ci/40-export.sh` (glTF-Validator, three.js and three-vrm in Chromium) and
//! `45-blender.sh` (Blender imports every glTF, BVH, VRM animation and VRM model and compares it
//! with the index), and for looking at by hand. Also each dancer's mannequin as a VRM 1.0 model
//! (`mannequin-lead.vrm`), which the `.vrma` samples play on, and the duet retargeted onto two
//! characters (`duet-on-characters.glb`: the lead's mannequin on the Mixamo rig, the follow's VRM
//! model).
//!
//! Fails when a file of both dancers has no frame where the JSON document holds hands: the hold
//! check must not pass for want of holds (the synthetic duet reaches for the first hold at
//! 1.5 s, so SECONDS must be 2 or more).
//!
//! `cargo run -p duodance-export --example write_samples -- OUT_DIR [SECONDS]` (default 10 s).

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use duodance_export::character::Retargeted;
use duodance_export::synthetic::synthetic_duet;
use duodance_export::{
    encode, encode_on_characters, render_preview_png, vrm_model, Character, Dance, Dancer, ExportOptions, Format,
    PreviewOptions, Rig, RootMotion,
};
use duodance_motion::cleanup::clean;
use duodance_motion::contact_metrics::{HAND_HOLD_DISTANCE_M, WRISTS};
use duodance_motion::rotation::{add, norm, scale, Vec3};
use duodance_motion::skeleton::JOINT_COUNT;
use duodance_motion::Skeleton;

fn main() -> ExitCode {
    let mut args = std::env::args().skip(1);
    let (Some(out_dir), seconds) = (args.next().map(PathBuf::from), args.next()) else {
        eprintln!("usage: write_samples OUT_DIR [SECONDS]");
        return ExitCode::FAILURE;
    };
    let seconds: f32 = match seconds.map(|s| s.parse()) {
        None => 10.0,
        Some(Ok(s)) if s > 0.0 => s,
        Some(_) => {
            eprintln!("SECONDS must be a positive number");
            return ExitCode::FAILURE;
        }
    };
    match write_all(&out_dir, seconds) {
        Ok(()) => ExitCode::SUCCESS,
        Err(error) => {
            eprintln!("write_samples: {error}");
            ExitCode::FAILURE
        }
    }
}

/// A file to write: its name, format and options.
struct Sample {
    stem: &'static str,
    format: Format,
    options: ExportOptions,
    /// Cleaned by the contact stage first, so its soles are on the floor (the Blender check
    /// measures them); the synthetic duet itself lets its feet dip a few centimetres.
    cleaned: bool,
}

fn write_all(out_dir: &Path, seconds: f32) -> Result<(), Box<dyn std::error::Error>> {
    std::fs::create_dir_all(out_dir)?;
    let dance = synthetic_duet((seconds * 30.0).round() as usize);
    let mut cleaned = dance.clone();
    clean(&mut cleaned, false, 0);
    let world = ExportOptions::default();
    let in_place = ExportOptions { root_motion: RootMotion::InPlace, ..world };
    let vrm = ExportOptions { rig: Rig::Vrm, ..world };
    let mixamo = ExportOptions { rig: Rig::Mixamo, ..world };
    let sample = |stem, format, options| Sample { stem, format, options, cleaned: false };
    let samples = [
        sample("duet", Format::Json, world),
        sample("duet", Format::Gltf(None), world),
        sample("duet", Format::Glb(None), world),
        sample("duet-in-place", Format::Glb(None), in_place),
        sample("duet-vrm", Format::Glb(None), vrm),
        sample("duet-mixamo-root-bone", Format::Glb(None), ExportOptions { root_bone: true, ..mixamo }),
        sample("lead-mixamo", Format::Glb(Some(Dancer::Lead)), mixamo),
        sample("follow-vrm", Format::Gltf(Some(Dancer::Follow)), vrm),
        sample("duet-mixamo-skeleton", Format::Glb(None), ExportOptions { skeleton_only: true, ..mixamo }),
        sample("lead", Format::Bvh(Dancer::Lead), world),
        sample("follow", Format::Bvh(Dancer::Follow), world),
        sample("lead-mixamo", Format::Bvh(Dancer::Lead), mixamo),
        sample("duet-bvh", Format::BvhZip, world),
        sample("lead", Format::Vrma(Dancer::Lead), world),
        sample("follow", Format::Vrma(Dancer::Follow), world),
        Sample { stem: "duet-cleaned", format: Format::Glb(None), options: world, cleaned: true },
    ];
    let mut entries = Vec::new();
    for sample in &samples {
        let source = if sample.cleaned { &cleaned } else { &dance };
        let file = format!("{}.{}", sample.stem, sample.format.extension());
        std::fs::write(out_dir.join(&file), encode(source, sample.format, &sample.options)?)?;
        println!("{}", out_dir.join(&file).display());
        if let Some(entry) = index_entry(source, sample, &file)? {
            entries.push(entry);
        }
    }
    for dancer in [Dancer::Lead, Dancer::Follow] {
        let file = format!("mannequin-{}.vrm", dancer.name());
        std::fs::write(out_dir.join(&file), vrm_model(&dance, dancer)?)?;
        println!("{}", out_dir.join(&file).display());
        entries.push(mannequin_entry(&dance, dancer, &file));
    }
    // The duet on two characters of its own (the lead's mannequin on the Mixamo rig, the
    // follow's as a VRM model), as a request carrying characters gets it.
    let lead = encode(&dance, Format::Glb(Some(Dancer::Lead)), &mixamo)?;
    let follow = vrm_model(&dance, Dancer::Follow)?;
    let (lead, follow) = (Character::parse(&lead)?, Character::parse(&follow)?);
    let (on_characters, retargeted) = encode_on_characters(&dance, Some(&lead), Some(&follow))?;
    let file = "duet-on-characters.glb";
    std::fs::write(out_dir.join(file), on_characters)?;
    println!("{}", out_dir.join(file).display());
    entries.push(characters_entry(&retargeted, file)?);
    let index = serde_json::json!({ "fps": dance.fps, "entries": entries });
    std::fs::write(out_dir.join("index.json"), serde_json::to_vec_pretty(&index)?)?;
    let path = out_dir.join("preview.png");
    std::fs::write(&path, render_preview_png(&dance, &PreviewOptions::default())?)?;
    println!("{}", path.display());
    Ok(())
}

/// Joints whose world positions the importer must reproduce: the wrists (hand holds), the
/// ankles (feet on the floor) and the head.
const CHECKED_JOINTS: [usize; 5] = [20, 21, 7, 8, 15];

/// Most hand-hold frames listed per file of both dancers, spread over the clip.
const HOLD_FRAMES: usize = 8;

/// Joints whose rest positions the VRM model must hold: hips, an elbow, the wrists, the ankles
/// and the head.
const REST_CHECKED_JOINTS: [usize; 7] = [0, 18, 20, 21, 7, 8, 15];

/// The VRM rig's T-pose (docs/rigs.md): the direction of the one bone below each limb joint at
/// rest (legs straight down, the arms along ±X from the clavicles to the hands). The other
/// joints keep the skeleton's rest offsets.
const T_POSE_DIRECTIONS: [(usize, Vec3); 10] = [
    (1, [0.0, -1.0, 0.0]),
    (2, [0.0, -1.0, 0.0]),
    (4, [0.0, -1.0, 0.0]),
    (5, [0.0, -1.0, 0.0]),
    (13, [1.0, 0.0, 0.0]),
    (16, [1.0, 0.0, 0.0]),
    (18, [1.0, 0.0, 0.0]),
    (14, [-1.0, 0.0, 0.0]),
    (17, [-1.0, 0.0, 0.0]),
    (19, [-1.0, 0.0, 0.0]),
];

/// The joints' rest positions on the VRM rig: each bone keeps its length and, below a limb
/// joint, points along the T-pose; metres, Y-up, the hips at the skeleton's rest pelvis.
fn t_pose_rest_positions(skeleton: &Skeleton) -> Vec<Vec3> {
    let mut positions: Vec<Vec3> = Vec::with_capacity(skeleton.joint_count());
    for (joint, &offset) in skeleton.offsets.iter().enumerate() {
        positions.push(match skeleton.parents[joint] {
            None => offset,
            Some(parent) => {
                let along = T_POSE_DIRECTIONS.iter().find(|(limb, _)| *limb == parent);
                let offset = along.map_or(offset, |(_, direction)| scale(*direction, norm(offset)));
                add(positions[parent], offset)
            }
        });
    }
    positions
}

/// What `tests/export/blender_import.py` checks of a dancer's VRM mannequin: a static model
/// (no animation) of one armature with the VRM humanoid bone names, its skinned body resting on
/// the floor, and the rest positions of a few joints, those of the dancer's skeleton in the
/// VRM T-pose (the data `vrm_model` builds the model from).
fn mannequin_entry(dance: &Dance, dancer: Dancer, file: &str) -> serde_json::Value {
    let motion = match dancer {
        Dancer::Lead => &dance.lead,
        Dancer::Follow => &dance.follow,
    };
    let rest = t_pose_rest_positions(&motion.skeleton);
    let names = Rig::Vrm.bone_names();
    let rest_checks: Vec<serde_json::Value> = REST_CHECKED_JOINTS
        .iter()
        .map(|&joint| serde_json::json!({ "bone": names[joint], "position": rest[joint] }))
        .collect();
    serde_json::json!({
        "file": file,
        "kind": "gltf",
        "static": true,
        "mesh": true,
        "characters": [{ "role": dancer.name(), "bones": names }],
        "rest_checks": rest_checks,
    })
}

/// What `tests/export/blender_import.py` checks of the duet on two characters: the characters'
/// own bone names (the lead's Mixamo ones, the follow's VRM ones, bare), and the joints, soles
/// and holds where the retargeted duet has them, each character raised by its toe height as
/// the GLB shows it.
fn characters_entry(retargeted: &Retargeted, file: &str) -> Result<serde_json::Value, Box<dyn std::error::Error>> {
    let mut shown = retargeted.dance.clone();
    for (motion, lift) in [&mut shown.lead, &mut shown.follow].into_iter().zip(retargeted.toe_heights_m) {
        motion.positions.iter_mut().chain(&mut motion.root_translation).for_each(|p| p[1] += lift);
    }
    let document: serde_json::Value =
        serde_json::from_slice(&encode(&shown, Format::Json, &ExportOptions::default())?)?;
    let bone = |role: &str, joint: usize| {
        let rig = if role == "lead" { Rig::Mixamo } else { Rig::Vrm };
        rig.bone_names()[joint].to_string()
    };
    let placed =
        Placed { document: &document, file, kind: "gltf", mesh: true, roles: &["lead", "follow"], floor: true };
    placed.entry(&bone, false)
}

/// A lead wrist and a follow wrist (joint indices) held, and their distance, metres.
type HeldPair = (usize, usize, f64);

/// The frames where the JSON document holds hands (a lead wrist within [`HAND_HOLD_DISTANCE_M`]
/// of a follow wrist), at most [`HOLD_FRAMES`] spread evenly over them: each with its wrist
/// pairs and their distance in the document, metres.
fn hold_frames(document: &serde_json::Value, frames: usize) -> Vec<(usize, Vec<HeldPair>)> {
    let wrist = |role: &str, frame: usize, joint: usize| -> Option<[f64; 3]> {
        let row = &document["dancers"][role]["positions"][frame];
        Some([row[3 * joint].as_f64()?, row[3 * joint + 1].as_f64()?, row[3 * joint + 2].as_f64()?])
    };
    let mut held = Vec::new();
    for frame in 0..frames {
        let mut pairs = Vec::new();
        for a in WRISTS {
            for b in WRISTS {
                let (Some(p), Some(q)) = (wrist("lead", frame, a), wrist("follow", frame, b)) else {
                    continue;
                };
                let distance = (0..3).map(|i| (p[i] - q[i]).powi(2)).sum::<f64>().sqrt();
                if distance <= f64::from(HAND_HOLD_DISTANCE_M) {
                    pairs.push((a, b, distance));
                }
            }
        }
        if !pairs.is_empty() {
            held.push((frame, pairs));
        }
    }
    if held.len() <= HOLD_FRAMES {
        return held;
    }
    let last = held.len() - 1;
    (0..HOLD_FRAMES).map(|i| held[i * last / (HOLD_FRAMES - 1)].clone()).collect()
}

/// What `tests/export/blender_import.py` checks of one animation file: its characters and their
/// bone names (the rig's, with the role in front where the file holds both), its frames, the
/// world positions of a few joints at a few frames, taken from the JSON document of the same
/// dance and placement (the reference every format must match), and, for both dancers, the
/// frames where that document holds hands. A VRM animation (kind `vrma`: Blender makes empties
/// of its nodes, no armature) lists the VRM humanoid names of its nodes. `None` for JSON and the
/// zip; an error when a file of both dancers has no hand hold to check.
fn index_entry(
    dance: &Dance,
    sample: &Sample,
    file: &str,
) -> Result<Option<serde_json::Value>, Box<dyn std::error::Error>> {
    let (kind, mesh, roles, rig): (_, _, Vec<&str>, _) = match sample.format {
        Format::Gltf(None) | Format::Glb(None) => {
            ("gltf", !sample.options.skeleton_only, vec!["lead", "follow"], sample.options.rig)
        }
        Format::Gltf(Some(dancer)) | Format::Glb(Some(dancer)) => {
            ("gltf", !sample.options.skeleton_only, vec![dancer.name()], sample.options.rig)
        }
        Format::Bvh(dancer) => ("bvh", false, vec![dancer.name()], sample.options.rig),
        Format::Vrma(dancer) => ("vrma", false, vec![dancer.name()], Rig::Vrm),
        Format::Json | Format::BvhZip => return Ok(None),
    };
    let placement = ExportOptions { root_motion: sample.options.root_motion, ..Default::default() };
    let document: serde_json::Value = serde_json::from_slice(&encode(dance, Format::Json, &placement)?)?;
    let prefixed = roles.len() > 1;
    let bone = |role: &str, joint: usize| {
        let name = rig.bone_names()[joint];
        if prefixed {
            format!("{role}_{name}")
        } else {
            name.to_string()
        }
    };
    let placed = Placed { document: &document, file, kind, mesh, roles: &roles, floor: sample.cleaned };
    placed.entry(&bone, sample.options.root_bone).map(Some)
}

/// A file's JSON reference: the document every bone's world position in the file must match.
struct Placed<'a> {
    document: &'a serde_json::Value,
    file: &'a str,
    kind: &'a str,
    mesh: bool,
    roles: &'a [&'a str],
    /// Whether the soles are on the floor (the body's lowest vertex is checked every 5 frames).
    floor: bool,
}

impl Placed<'_> {
    /// The index entry of [`index_entry`], the bones named by `bone(role, joint)`, and each
    /// character's root bone (`root`, `lead_root` where the file holds both) with `root_bone`.
    fn entry(
        &self,
        bone: &dyn Fn(&str, usize) -> String,
        root_bone: bool,
    ) -> Result<serde_json::Value, Box<dyn std::error::Error>> {
        let Self { document, file, kind, mesh, roles, floor } = *self;
        let frames = document["frame_count"].as_u64().ok_or("the document has no frame_count")? as usize;
        let prefixed = roles.len() > 1;
        let mut characters = Vec::new();
        let mut checks = Vec::new();
        for &role in roles {
            let mut bones: Vec<String> = (0..JOINT_COUNT).map(|joint| bone(role, joint)).collect();
            if root_bone {
                bones.push(if prefixed { format!("{role}_root") } else { "root".into() });
            }
            characters.push(serde_json::json!({ "role": role, "bones": bones }));
            for frame in [0, 1, frames / 3, frames / 2, frames - 1] {
                let row = &document["dancers"][role]["positions"][frame];
                for joint in CHECKED_JOINTS {
                    let position: Vec<&serde_json::Value> = (0..3).map(|axis| &row[3 * joint + axis]).collect();
                    checks.push(serde_json::json!({ "frame": frame, "bone": bone(role, joint), "position": position }));
                }
            }
        }
        let floor_frames: Vec<usize> = if floor { (0..frames).step_by(5).collect() } else { Vec::new() };
        let mut holds = Vec::new();
        if prefixed {
            for (frame, pairs) in hold_frames(document, frames) {
                for (lead, follow, distance) in pairs {
                    holds.push(serde_json::json!({
                        "frame": frame,
                        "lead_bone": bone("lead", lead),
                        "follow_bone": bone("follow", follow),
                        "distance_m": distance,
                    }));
                }
            }
            if holds.is_empty() {
                return Err(format!(
                    "{file}: the JSON document holds hands on no frame (no lead wrist within {HAND_HOLD_DISTANCE_M} m \
                 of a follow wrist), so Blender would have no hold to check"
                )
                .into());
            }
        }
        Ok(serde_json::json!({
            "file": file,
            "kind": kind,
            "frames": frames,
            "mesh": mesh,
            "characters": characters,
            "checks": checks,
            "floor_frames": floor_frames,
            "holds": holds,
            "hold_distance_m": HAND_HOLD_DISTANCE_M,
        }))
    }
}
