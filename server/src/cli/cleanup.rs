//! `duodance cleanup DANCE.{json,npy} --out CLEAN.{json,glb,npy,…} [--raw-out RAW.…] [--beats BEATS.json]
//! [--picture WORST.png]`: the contact clean-up of the service (`duodance_motion::cleanup`), after
//! its beat sync with --beats (`duodance_motion::beat_sync`), on a dance document (e.g. one
//! generated with `--no-cleanup`) or on the sampler's raw 524-d motion as `.npy` (what the Python
//! evaluation generates); prints the contact measures before and after as JSON
//! (`duodance_motion::contact_metrics`) and how far the partners were pushed apart, so the
//! figures score the very code the service runs. (The readers refuse dances without frames.)

use std::path::{Path, PathBuf};

use anyhow::{bail, Context as _};
use duodance_export::PreviewOptions;
use duodance_motion::beat_sync::sync_to_beats;
use duodance_motion::cleanup::clean;
use duodance_motion::contact_metrics::{deepest_overlap, measure};
use duodance_motion::looping::{seam_and_largest_step, LoopReport};
use duodance_motion::representation::{DANCER_DIMS, PAIR_DIMS};
use duodance_motion::skeleton::{DuetSkeleton, FPS};
use duodance_motion::{decode_dancer, Dance, DancerMotion, GenerationInfo, MusicInfo, RotationSource};

use super::output::{write_file, Output};

#[derive(Debug, clap::Args)]
pub struct Args {
    /// The dance: a JSON dance document written with root motion (not `in_place`), or a `.npy`
    /// of the sampler's motion, float32 [frames, 524] (lead | follow, docs/contracts.md §2),
    /// decoded with --skeleton as the service decodes it.
    pub dance: PathBuf,
    /// The model's `skeleton.json` (its directory under server/models), for a `.npy` dance.
    #[arg(long)]
    pub skeleton: Option<PathBuf>,
    #[command(flatten)]
    pub output: Output,
    /// Keep the lead exactly as it is (it was given, as in reactive mode): clean the follow only.
    #[arg(long)]
    pub keep_lead: bool,
    /// Also draw the worst frame (where the raw partners' bodies overlap deepest) before and
    /// after, as a PNG: raw on the left, cleaned on the right, front view above top view.
    #[arg(long, value_name = "PNG")]
    pub picture: Option<PathBuf>,
    /// Also write the dance as it came in (decoded, before beat sync and the clean-up), in the format and with
    /// the options of --out: the raw side of a comparison on exactly the motion that was cleaned.
    #[arg(long, value_name = "PATH")]
    pub raw_out: Option<PathBuf>,
    /// The song's beats as `duodance beats SONG` prints them (JSON with `beats_s`, seconds): the
    /// steps are first moved onto the song's dance beats (`duodance_motion::beat_sync`, as the
    /// service does before the clean-up; not with --keep-lead). --raw-out is the dance before both.
    #[arg(long, value_name = "JSON")]
    pub beats: Option<PathBuf>,
}

/// Beats accepted in a --beats file: one every 0.1 s for an hour.
const MAX_BEATS: usize = 36_000;

/// Frames accepted in the document: an hour at 30 fps.
const MAX_FRAMES: usize = 108_000;

pub fn run(args: Args) -> anyhow::Result<()> {
    args.output.check()?;
    let raw_output = args.raw_out.as_ref().map(|out| Output { out: out.clone(), ..args.output.clone() });
    if let Some(output) = &raw_output {
        output.check()?;
    }
    let bytes = std::fs::read(&args.dance).with_context(|| format!("cannot read {}", args.dance.display()))?;
    let is_npy = args.dance.extension().is_some_and(|e| e.eq_ignore_ascii_case("npy"));
    let mut dance = match (is_npy, &args.skeleton) {
        (true, Some(skeleton)) => read_motion(&bytes, skeleton),
        (true, None) => bail!("a .npy dance needs --skeleton (the model's skeleton.json)"),
        (false, Some(_)) => bail!("--skeleton is for a .npy dance; a dance document carries its skeletons"),
        (false, None) => Ok(duodance_export::read_json(&bytes, MAX_FRAMES)?),
    }
    .with_context(|| args.dance.display().to_string())?;
    let before = measure(&dance);
    let raw = dance.clone();
    if let Some(path) = &args.beats {
        let beats_s = read_beats(path).with_context(|| path.display().to_string())?;
        dance.music.beats_s = beats_s.iter().map(|&b| b as f32).collect();
        if !args.keep_lead {
            sync_to_beats(&mut dance, &beats_s, 0);
        }
    }
    let started = std::time::Instant::now();
    clean(&mut dance, args.keep_lead, 0);
    let seconds = started.elapsed().as_secs_f64();
    // A looped document's seam is what the played loop shows: measured again on the cleaned motion.
    if dance.generation.looped.is_some() {
        let (seam_m, largest_step_m) = seam_and_largest_step(&dance);
        dance.generation.looped = dance.generation.looped.map(|l| LoopReport { seam_m, largest_step_m, ..l });
    }
    let after = measure(&dance);
    args.output.write(&dance)?;
    if let Some(output) = &raw_output {
        output.write(&raw)?;
    }
    let worst = worst_frame(&raw);
    if let Some(path) = &args.picture {
        let png = duodance_export::render_preview_png(
            &before_and_after(&raw, &dance, worst),
            &PreviewOptions { panels: 2, panel_px: 480 },
        )?;
        write_file(path, &png)?;
    }
    let report = serde_json::json!({
        "frames": dance.frame_count(),
        "worst_frame": worst,
        "push_m": push_percentiles(&raw, &dance),
        "raw": before,
        "cleaned": after,
        "beat_sync": dance.generation.beat_sync,
        "cleanup": dance.generation.cleanup,
        "cleanup_s": seconds,
    });
    super::print_line(&serde_json::to_string_pretty(&report)?)
}

/// A dance from the sampler's `[frames, 524]` motion, decoded as the service decodes it
/// (`pipeline.rs`: positions fitted, root motion); no music or generation settings are known.
fn read_motion(bytes: &[u8], skeleton: &Path) -> anyhow::Result<Dance> {
    let (shape, values) = duodance_audio::npy::read_f32(bytes)?;
    let frames = match shape[..] {
        [frames, PAIR_DIMS] if (2..=MAX_FRAMES).contains(&frames) => frames,
        _ => bail!("expected float32 [frames, {PAIR_DIMS}] with 2…{MAX_FRAMES} frames, got {shape:?}"),
    };
    let skeleton = DuetSkeleton::load(skeleton)?;
    let decode = |offset, skeleton| decode_dancer(&values, PAIR_DIMS, offset, skeleton, RotationSource::default());
    Ok(Dance {
        fps: FPS as f32,
        lead: decode(0, &skeleton.lead)?,
        follow: decode(DANCER_DIMS, &skeleton.follow)?,
        music: MusicInfo { tempo_bpm: 0.0, beats_s: Vec::new(), duration_s: (frames - 1) as f32 / FPS as f32 },
        generation: GenerationInfo::default(),
        warnings: Vec::new(),
    })
}

/// The `beats_s` of a `duodance beats` document: finite, ascending, at most [`MAX_BEATS`].
fn read_beats(path: &Path) -> anyhow::Result<Vec<f64>> {
    #[derive(serde::Deserialize)]
    struct Beats {
        beats_s: Vec<f64>,
    }
    let bytes = std::fs::read(path)?;
    let Beats { beats_s } = serde_json::from_slice(&bytes).context("expected a JSON object with `beats_s`")?;
    if beats_s.len() > MAX_BEATS {
        bail!("{} beats, more than {MAX_BEATS}", beats_s.len());
    }
    if beats_s.iter().any(|b| !b.is_finite() || *b < 0.0) || beats_s.windows(2).any(|w| w[1] <= w[0]) {
        bail!("`beats_s` must be finite, non-negative seconds in ascending order");
    }
    Ok(beats_s)
}

/// The frame where the partners' capsules overlap deepest.
fn worst_frame(dance: &Dance) -> usize {
    (0..dance.frame_count())
        .map(|f| (f, deepest_overlap(&dance.lead, &dance.follow, f)))
        .fold((0, f32::NEG_INFINITY), |best, (f, depth)| if depth > best.1 { (f, depth) } else { best })
        .0
}

/// A two-frame dance: `frame` of `raw`, then the same frame of `cleaned` (what the preview
/// draws as its two panels).
fn before_and_after(raw: &Dance, cleaned: &Dance, frame: usize) -> Dance {
    let pair = |a: &DancerMotion, b: &DancerMotion| {
        let joints = a.skeleton.joint_count();
        let rows = frame * joints..(frame + 1) * joints;
        DancerMotion {
            skeleton: a.skeleton.clone(),
            positions: [&a.positions[rows.clone()], &b.positions[rows.clone()]].concat(),
            local_rotations: [&a.local_rotations[rows.clone()], &b.local_rotations[rows]].concat(),
            root_translation: vec![a.root_translation[frame], b.root_translation[frame]],
            foot_contacts: vec![a.foot_contacts[frame], b.foot_contacts[frame]],
        }
    };
    Dance { lead: pair(&raw.lead, &cleaned.lead), follow: pair(&raw.follow, &cleaned.follow), ..cleaned.clone() }
}

/// How far the partners were moved apart, per frame (the horizontal change of the follow's root
/// relative to the lead's): median, 90th percentile and largest, metres.
fn push_percentiles(raw: &Dance, cleaned: &Dance) -> serde_json::Value {
    let relative = |d: &Dance, f: usize| {
        let (a, b) = (d.lead.root_translation[f], d.follow.root_translation[f]);
        [b[0] - a[0], b[2] - a[2]]
    };
    let mut pushes: Vec<f32> = (0..raw.frame_count())
        .map(|f| {
            let (before, after) = (relative(raw, f), relative(cleaned, f));
            (after[0] - before[0]).hypot(after[1] - before[1])
        })
        .collect();
    pushes.sort_by(f32::total_cmp);
    let at =
        |q: f32| pushes.get(((pushes.len().saturating_sub(1)) as f32 * q).round() as usize).copied().unwrap_or(0.0);
    serde_json::json!({ "median": at(0.5), "p90": at(0.9), "largest": at(1.0) })
}
