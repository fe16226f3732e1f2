//! Writes every export format of a procedural duet into a directory, for the real-client checks
//! of `scripts/ci/40-export.sh` (glTF-Validator, three.js in Chromium) and for looking at by hand.
//!
//! `cargo run -p duodance-export --example write_samples -- OUT_DIR [SECONDS]` (default 10 s).

use std::path::PathBuf;
use std::process::ExitCode;

use duodance_export::synthetic::synthetic_duet;
use duodance_export::{encode, render_preview_png, Dancer, ExportOptions, Format, PreviewOptions, RootMotion};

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

fn write_all(out_dir: &std::path::Path, seconds: f32) -> Result<(), Box<dyn std::error::Error>> {
    std::fs::create_dir_all(out_dir)?;
    let dance = synthetic_duet((seconds * 30.0).round() as usize);
    let world = ExportOptions::default();
    let in_place = ExportOptions { root_motion: RootMotion::InPlace };
    let files = [
        ("duet", Format::Json, world),
        ("duet", Format::Gltf, world),
        ("duet", Format::Glb, world),
        ("duet-in-place", Format::Glb, in_place),
        ("lead", Format::Bvh(Dancer::Lead), world),
        ("follow", Format::Bvh(Dancer::Follow), world),
        ("duet-bvh", Format::BvhZip, world),
    ];
    for (stem, format, options) in files {
        let path = out_dir.join(format!("{stem}.{}", format.extension()));
        std::fs::write(&path, encode(&dance, format, &options)?)?;
        println!("{}", path.display());
    }
    let path = out_dir.join("preview.png");
    std::fs::write(&path, render_preview_png(&dance, &PreviewOptions::default())?)?;
    println!("{}", path.display());
    Ok(())
}
