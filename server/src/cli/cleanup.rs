//! `duodance cleanup DANCE.json --out CLEAN.json`: the contact clean-up of the service
//! (`duodance_motion::cleanup`) on a dance document, e.g. one generated with `--no-cleanup`; prints
//! the contact measures before and after as JSON (`duodance_motion::contact_metrics`), so the
//! evaluation scores the very code the service runs.

use std::path::PathBuf;

use anyhow::Context as _;
use duodance_export::{ExportOptions, Format};
use duodance_motion::cleanup::clean;
use duodance_motion::contact_metrics::measure;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// A JSON dance document written with root motion (not `in_place`).
    pub dance: PathBuf,
    /// Where to write the cleaned document (JSON).
    #[arg(long)]
    pub out: PathBuf,
    /// Keep the lead exactly as it is (it was given, as in reactive mode): clean the follow only.
    #[arg(long)]
    pub keep_lead: bool,
}

/// Frames accepted in the document: an hour at 30 fps.
const MAX_FRAMES: usize = 108_000;

pub fn run(args: Args) -> anyhow::Result<()> {
    let bytes = std::fs::read(&args.dance).with_context(|| format!("cannot read {}", args.dance.display()))?;
    let mut dance = duodance_export::read_json(&bytes, MAX_FRAMES).with_context(|| args.dance.display().to_string())?;
    let before = measure(&dance);
    let started = std::time::Instant::now();
    clean(&mut dance, args.keep_lead, 0);
    let seconds = started.elapsed().as_secs_f64();
    let after = measure(&dance);
    let written = duodance_export::encode(&dance, Format::Json, &ExportOptions::default())?;
    std::fs::write(&args.out, written).with_context(|| format!("cannot write {}", args.out.display()))?;
    let report = serde_json::json!({
        "frames": dance.frame_count(),
        "raw": before,
        "cleaned": after,
        "cleanup": dance.generation.cleanup,
        "cleanup_s": seconds,
    });
    println!("{}", serde_json::to_string_pretty(&report)?);
    Ok(())
}
