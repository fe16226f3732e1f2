//! Measures how far the decoded (FK) joint positions land from the positions the model
//! predicted, for both rotation sources (6D channel vs fitted to positions), on a generated song.
//!
//! `cargo run --release -p duodance-inference --example rotation_discrepancy -- [MODEL_DIR] [SECONDS]`
//! (default: tests/fixtures/models/tiny-test, 20 s; audio features are random draws from the
//! model's own audio normaliser, so this measures the decoder, not the music).

use std::path::PathBuf;

use duodance_inference::onnx::{init_runtime, resolve_library, SessionThreads};
use duodance_inference::{sample_song, Constraints, Model, NoiseSource, SamplerSettings, SeededNoise, StepHooks};
use duodance_motion::representation::{decode_dancer, position_error, RotationSource, DANCER_DIMS, PAIR_DIMS};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let dir = args.next().map(PathBuf::from).unwrap_or_else(|| PathBuf::from("tests/fixtures/models/tiny-test"));
    let seconds: f32 = args.next().map(|s| s.parse()).transpose()?.unwrap_or(20.0);
    let model = Model::open(&dir)?;
    let environment = init_runtime(&resolve_library(None))?;
    let mut denoiser = model.open_denoiser(environment, SessionThreads::for_pool(1, 1))?;
    let dims = model.manifest.features.dims;
    let frames = 1 + (seconds * 15_360.0) as usize / 512;
    let mut audio = vec![0.0f32; frames * dims];
    SeededNoise::new(99).fill(&mut audio)?;
    for (i, v) in audio.iter_mut().enumerate() {
        *v = model.normalizer.audio_mean[i % dims] + model.normalizer.audio_std[i % dims] * *v;
    }
    let s = &model.manifest.sampler;
    let settings = SamplerSettings {
        steps: s.steps,
        guidance: s.guidance,
        early_guidance: s.early_guidance,
        eta: s.eta,
        max_batch: 16,
    };
    let output = sample_song(
        &mut denoiser,
        &audio,
        &model.normalizer,
        &model.manifest.diffusion.alphas_cumprod,
        &settings,
        &Constraints::default(),
        &mut SeededNoise::new(1),
        &StepHooks::none(),
    )?;
    println!("model {} ({}), {seconds} s, {frames} frames, {} steps", model.name(), model.manifest.version, s.steps);
    println!("| dancer | rotations from | mean |FK − predicted| mm | max mm |");
    println!("|---|---|---|---|");
    for (role, offset, skeleton) in [("lead", 0, &model.skeleton.lead), ("follow", DANCER_DIMS, &model.skeleton.follow)]
    {
        for source in [RotationSource::SixD, RotationSource::FitToPositions] {
            let motion = decode_dancer(&output.motion, PAIR_DIMS, offset, skeleton, source)?;
            let e = position_error(&motion, &output.motion, PAIR_DIMS, offset);
            println!("| {role} | {source:?} | {:.1} | {:.1} |", e.mean_m * 1e3, e.max_m * 1e3);
        }
    }
    Ok(())
}
