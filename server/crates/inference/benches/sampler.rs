//! Criterion benches of the sampler's own cost (fake denoiser: no model time) and of one ONNX
//! denoiser step of the tiny test model (skipped when ONNX Runtime or the fixture is missing).
//!
//! `cargo bench -p duodance-inference --bench sampler`

use criterion::{criterion_group, criterion_main, Criterion};
use duodance_inference::denoiser::WINDOW_VALUES;
use duodance_inference::manifest::WINDOW_FRAMES;
use duodance_inference::onnx::{init_runtime, resolve_library, SessionThreads};
use duodance_inference::{
    sample_song, AudioContext, Constraints, ContextInput, Denoiser, DenoiserInput, FakeDenoiser, Model, Normalizer,
    SamplerSettings, SeededNoise, StepHooks,
};

const AUDIO_DIMS: usize = 80;

fn sampler_overhead(c: &mut Criterion) {
    // 30 s song = 901 frames = 11 windows; 10 steps, guidance 2 (both row kinds run).
    let frames = 901;
    let audio = vec![0.1f32; frames * AUDIO_DIMS];
    let normalizer = Normalizer {
        motion_mean: vec![0.0; 524],
        motion_std: vec![1.0; 524],
        audio_mean: vec![0.0; AUDIO_DIMS],
        audio_std: vec![1.0; AUDIO_DIMS],
    };
    let alphas: Vec<f64> = (0..1000).map(|t| 1.0 - (t as f64 + 1.0) / 1001.0).collect();
    let settings = SamplerSettings { steps: 10, guidance: 2.0, early_guidance: None, eta: 0.0, max_batch: 16 };
    c.bench_function("sample_song 30 s, 10 steps, fake denoiser", |b| {
        b.iter(|| {
            let mut denoiser = FakeDenoiser::new(AUDIO_DIMS);
            let mut noise = SeededNoise::new(1);
            sample_song(
                &mut denoiser,
                &audio,
                &normalizer,
                &alphas,
                &settings,
                &Constraints::default(),
                &mut noise,
                &StepHooks::none(),
            )
            .unwrap()
        })
    });
}

fn onnx_step(c: &mut Criterion) {
    let dir = duodance_test_support::fixtures().join("models/tiny-test");
    let library = resolve_library(None);
    let (Ok(model), Ok(environment)) = (Model::open(&dir), init_runtime(&library)) else {
        eprintln!("skipping the ONNX bench: no tiny-test model or no ONNX Runtime at {}", library.display());
        return;
    };
    let mut denoiser = model.open_denoiser(environment, SessionThreads::for_pool(1, 1)).unwrap();
    for rows in [2usize, 16] {
        let x_t = vec![0.1f32; rows * WINDOW_VALUES];
        let audio = vec![0.1f32; rows * WINDOW_FRAMES * denoiser.audio_dims()];
        let timesteps = vec![500i64; rows];
        let mask = vec![1.0f32; rows];
        let audio_input = ContextInput { audio: &audio, audio_mask: &mask };
        let values = denoiser.context_values().to_vec();
        c.bench_function(&format!("tiny-test ONNX audio context, {rows} rows, 1 thread"), |b| {
            b.iter(|| denoiser.encode_audio(&audio_input, &mut AudioContext::new(&values)).unwrap())
        });
        let mut context = AudioContext::new(&values);
        denoiser.encode_audio(&audio_input, &mut context).unwrap();
        let mut x0 = vec![0.0f32; x_t.len()];
        c.bench_function(&format!("tiny-test ONNX denoiser step, {rows} rows, 1 thread"), |b| {
            b.iter(|| {
                let input = DenoiserInput { x_t: &x_t, timesteps: &timesteps, context: context.view(0..rows) };
                denoiser.denoise(&input, &mut x0).unwrap();
            })
        });
    }
}

criterion_group!(benches, sampler_overhead, onnx_step);
criterion_main!(benches);
