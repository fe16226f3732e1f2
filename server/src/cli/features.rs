//! `duodance features AUDIO --set SET --out FILE.npy`: the model's audio features as `.npy`
//! (float32 `[frames, dims]`, docs/contracts.md §1). Training calls this, so training and serving
//! share one implementation.

use std::fs::File;
use std::io::BufWriter;
use std::path::PathBuf;

use anyhow::Context;
use duodance_audio::constants::DEFAULT_MAX_DURATION_S;
use duodance_audio::{compute_features, decode_file, npy, DecodeLimits, FeatureSet};

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Audio file: WAV, FLAC, MP3, OGG Vorbis or AAC (M4A/MP4), detected by content.
    pub audio: PathBuf,
    /// Feature set: baseline (35), mel (80), rhythm (8) or a composition such as mel+rhythm (88).
    #[arg(long)]
    pub set: FeatureSet,
    /// Output `.npy` file, float32 `[frames, dims]`, frames = 1 + floor(samples / 512).
    #[arg(long)]
    pub out: PathBuf,
    /// Longest audio accepted, seconds; longer files fail with `too_long`.
    #[arg(long, default_value_t = DEFAULT_MAX_DURATION_S)]
    pub max_duration_s: f32,
    /// Also write the decoded mono 15,360 Hz samples as float32 `.npy` `[samples]` (what the
    /// librosa parity script feeds to librosa).
    #[arg(long)]
    pub dump_samples: Option<PathBuf>,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let limits = DecodeLimits { max_duration_s: args.max_duration_s, ..DecodeLimits::default() };
    let audio = decode_file(&args.audio, &limits)?;
    for warning in &audio.warnings {
        eprintln!("warning: {}: {warning}", args.audio.display());
    }
    let features = compute_features(&audio.samples_15360, &args.set);
    let out = File::create(&args.out).with_context(|| format!("creating {}", args.out.display()))?;
    features.write_npy(BufWriter::new(out)).with_context(|| format!("writing {}", args.out.display()))?;
    if let Some(path) = &args.dump_samples {
        let file = File::create(path).with_context(|| format!("creating {}", path.display()))?;
        npy::write_f32(BufWriter::new(file), &[audio.samples_15360.len()], &audio.samples_15360)
            .with_context(|| format!("writing {}", path.display()))?;
    }
    Ok(())
}
