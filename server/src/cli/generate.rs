//! `duodance generate AUDIO --out FILE`: one song → one dance file, with a progress bar.
//! The format follows the file extension ([`super::output`]). `--lead` / `--prefix` take JSON
//! dance documents (as this command writes them) whose motion the new dance keeps.

use std::path::PathBuf;
use std::sync::{Arc, Mutex};
use std::time::Instant;

use anyhow::Context as _;
use duodance_audio::Decoder;
use indicatif::{ProgressBar, ProgressStyle};

use super::output::Output;
use duodance_engine::{
    CancellationToken, Engine, EngineConfig, GenerateOptions, Generation, GivenDance, GivenMotion, MotionPart, Progress,
};

#[derive(Debug, clap::Args)]
pub struct Args {
    /// The song (any format the audio decoder reads: WAV, FLAC, MP3, OGG, AAC/M4A, …).
    pub audio: PathBuf,
    #[command(flatten)]
    pub output: Output,
    /// RNG seed: the same song, options, seed and model version give byte-identical output.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// DDIM steps, 1…200 (default: the model's manifest).
    #[arg(long)]
    pub steps: Option<u32>,
    /// Classifier-free guidance weight at every step (default: the model's schedule, manifest `sampler`).
    #[arg(long)]
    pub guidance: Option<f32>,
    /// DDIM eta, 0…1 (default: the model's manifest).
    #[arg(long)]
    pub eta: Option<f32>,
    /// Model name, a directory under --models-dir (default: the default model).
    #[arg(long)]
    pub model: Option<String>,
    /// Reactive mode: dance with the lead of this JSON dance document (exported with root motion)
    /// from the first frame on; only the follow is generated.
    #[arg(long, value_name = "DANCE.json", conflicts_with = "prefix")]
    pub lead: Option<PathBuf>,
    /// Continue this JSON dance document (exported with root motion): its last --prefix-s
    /// seconds become the new dance's first frames.
    #[arg(long, value_name = "DANCE.json")]
    pub prefix: Option<PathBuf>,
    /// Seconds at the end of --prefix that are kept: more than 0, at most 5 (default 1).
    #[arg(long, value_name = "S", requires = "prefix")]
    pub prefix_s: Option<f32>,
    #[arg(long, env = "DUODANCE_MODELS_DIR", default_value = "server/models")]
    pub models_dir: PathBuf,
    /// ONNX Runtime intra-op threads.
    #[arg(long, default_value_t = 2)]
    pub threads: usize,
    /// The ONNX Runtime library (default: $ORT_DYLIB_PATH, else .ort/libonnxruntime.so).
    #[arg(long)]
    pub onnxruntime: Option<PathBuf>,
    /// Longest song accepted, seconds.
    #[arg(long, default_value_t = 600.0)]
    pub max_audio_s: f32,
    /// Keep the sampler's timing: no beat sync (the steps moved onto the music's dance beats by a
    /// smooth time warp), which is on by default.
    #[arg(long)]
    pub no_beat_sync: bool,
    /// Write the sampler's raw motion: no contact clean-up (partners pushed apart, feet on the
    /// floor and locked while planted), which is on by default.
    #[arg(long)]
    pub no_cleanup: bool,
    /// Close the dance into a loop, for clips a game repeats: it ends in the pose and place it
    /// began (one frame shorter), its seam measured in `generation.loop`. Not with --lead or
    /// --prefix.
    #[arg(long = "loop", conflicts_with_all = ["lead", "prefix"])]
    pub loop_dance: bool,
    #[command(flatten)]
    pub characters: super::characters::Characters,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    args.output.check()?;
    let characters = args.characters.read(&args.output)?;
    let audio = std::fs::read(&args.audio).with_context(|| format!("cannot read {}", args.audio.display()))?;
    let config = EngineConfig {
        models_dir: args.models_dir.clone(),
        default_model: args.model.clone(),
        workers: 1,
        queue_capacity: 1,
        intra_op_threads: args.threads,
        max_audio_s: args.max_audio_s,
        single_model: true,
        // One file of the user's own: a decoder crash ends only this command.
        decoder: Decoder::InProcess,
    };
    let read = |part: MotionPart, path: &PathBuf| -> anyhow::Result<GivenDance> {
        let bytes = std::fs::read(path).with_context(|| format!("cannot read {}", path.display()))?;
        GivenDance::read(part, &bytes, args.max_audio_s).with_context(|| path.display().to_string())
    };
    let motion = GivenMotion {
        lead: args.lead.as_ref().map(|path| read(MotionPart::Lead, path)).transpose()?,
        prefix: args.prefix.as_ref().map(|path| read(MotionPart::Prefix, path)).transpose()?,
    };
    let engine = Engine::start_with_onnxruntime(config, args.onnxruntime.as_deref())?;
    let options = GenerateOptions {
        model: args.model.clone(),
        seed: args.seed,
        steps: args.steps,
        guidance: args.guidance,
        eta: args.eta,
        start_s: None,
        duration_s: None,
        prefix_s: args.prefix_s,
        beat_sync: args.no_beat_sync.then_some(false),
        cleanup: args.no_cleanup.then_some(false),
        loop_dance: args.loop_dance.then_some(true),
    };
    // Checked before the song is decoded, as the service does.
    let request = engine.resolve(options, &motion)?;
    let bar = ProgressBar::new(1);
    bar.set_style(
        ProgressStyle::with_template("{msg:>12} [{bar:40}] {pos}/{len} steps, {elapsed} elapsed, ETA {eta}")?
            .progress_chars("=> "),
    );
    bar.set_message("decoding");
    let progress_bar = bar.clone();
    let started = Instant::now();
    // Seconds since start at which features were ready and the last step finished.
    let stages = Arc::new(Mutex::new([0.0f64; 2]));
    let stage_times = stages.clone();
    let progress = Arc::new(move |p: Progress| {
        let now = started.elapsed().as_secs_f64();
        let mut stages = stage_times.lock().unwrap_or_else(|poisoned| poisoned.into_inner());
        match p {
            Progress::FeaturesReady => {
                stages[0] = now;
                progress_bar.set_message("denoising");
            }
            Progress::Denoising { step, of } => {
                stages[1] = now;
                progress_bar.set_length(u64::from(of));
                progress_bar.set_position(u64::from(step));
            }
            Progress::Done => progress_bar.set_message("decoded"),
        }
    });
    let generation = Generation { audio, request, motion, progress, cancel: CancellationToken::new() };
    let dance = engine.submit(generation)?.wait_blocking()?;
    bar.finish();
    let generated = started.elapsed().as_secs_f64();
    match &characters {
        Some(characters) => characters.write(&dance, &args.output)?,
        None => args.output.write(&dance)?,
    }
    let seconds = started.elapsed().as_secs_f64();
    let [features_s, denoised_s] = *stages.lock().unwrap_or_else(|poisoned| poisoned.into_inner());
    eprintln!(
        "stages: decode + features {features_s:.2} s, denoising {:.2} s, motion decode {:.2} s, export {:.2} s",
        denoised_s - features_s,
        generated - denoised_s,
        seconds - generated
    );
    eprintln!(
        "{}: {:.1} s of music, {} frames, model {} ({}), {} steps, {:.1} s ({:.2}× real time)",
        args.output.out.display(),
        dance.music.duration_s,
        dance.frame_count(),
        dance.generation.model,
        dance.generation.model_version,
        dance.generation.steps,
        seconds,
        f64::from(dance.music.duration_s) / seconds
    );
    for warning in &dance.warnings {
        eprintln!("warning: {warning}");
    }
    Ok(())
}
