//! Writes every export format, rig and option of a procedural duet into a directory, with
//! `index.json` saying what each file must hold, for the real-client checks of
//! `scripts/ci/40-export.sh` (glTF-Validator, three.js and three-vrm in Chromium) and
//! `45-blender.sh` (Blender imports every glTF and BVH and compares it with the index), and for
//! looking at by hand. Also each dancer's mannequin as a VRM 1.0 model (`mannequin-lead.vrm`),
//! which the `.vrma` samples play on.
//!
//! `cargo run -p duodance-export --example write_samples -- OUT_DIR [SECONDS]` (default 10 s).

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use duodance_export::synthetic::synthetic_duet;
use duodance_export::{
    encode, render_preview_png, vrm_model, Dance, Dancer, ExportError, ExportOptions, Format, PreviewOptions, Rig,
    RootMotion,
};
use duodance_motion::cleanup::clean;
use duodance_motion::skeleton::JOINT_COUNT;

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
        let path = out_dir.join(format!("mannequin-{}.vrm", dancer.name()));
        std::fs::write(&path, vrm_model(&dance, dancer)?)?;
        println!("{}", path.display());
    }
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

/// What `tests/export/blender_import.py` checks of one animation file: its characters and their
/// bone names (the rig's, with the role in front where the file holds both), its frames, and the
/// world positions of a few joints at a few frames, taken from the JSON document of the same
/// dance and placement (the reference every format must match). `None` for JSON, the zip and
/// the VRM animations (no armature for Blender: `tests/export/three-vrm.mjs` checks them).
fn index_entry(dance: &Dance, sample: &Sample, file: &str) -> Result<Option<serde_json::Value>, ExportError> {
    let (kind, mesh, roles): (_, _, Vec<&str>) = match sample.format {
        Format::Gltf(None) | Format::Glb(None) => ("gltf", !sample.options.skeleton_only, vec!["lead", "follow"]),
        Format::Gltf(Some(dancer)) | Format::Glb(Some(dancer)) => {
            ("gltf", !sample.options.skeleton_only, vec![dancer.name()])
        }
        Format::Bvh(dancer) => ("bvh", false, vec![dancer.name()]),
        Format::Json | Format::BvhZip | Format::Vrma(_) => return Ok(None),
    };
    let placement = ExportOptions { root_motion: sample.options.root_motion, ..Default::default() };
    let document: serde_json::Value = serde_json::from_slice(&encode(dance, Format::Json, &placement)?)?;
    let prefixed = roles.len() > 1;
    let frames = dance.frame_count();
    let bone = |role: &str, joint: usize| {
        let name = sample.options.rig.bone_names()[joint];
        if prefixed {
            format!("{role}_{name}")
        } else {
            name.to_string()
        }
    };
    let mut characters = Vec::new();
    let mut checks = Vec::new();
    for &role in &roles {
        let mut bones: Vec<String> = (0..JOINT_COUNT).map(|joint| bone(role, joint)).collect();
        if sample.options.root_bone {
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
    let floor_frames: Vec<usize> = if sample.cleaned { (0..frames).step_by(5).collect() } else { Vec::new() };
    Ok(Some(serde_json::json!({
        "file": file,
        "kind": kind,
        "frames": frames,
        "mesh": mesh,
        "characters": characters,
        "checks": checks,
        "floor_frames": floor_frames,
    })))
}
