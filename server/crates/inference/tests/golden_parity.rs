//! Parity with the Python reference sampler (model-export `sampler.py`) on the golden fixtures in
//! `tests/fixtures/golden/` (fixed audio and noise, tiny-test ONNX model): every case's assembled
//! motion, and the first windows of the 20 s song, within 1e-3 relative error.
//!
//! Needs ONNX Runtime (`scripts/fetch-onnxruntime.sh`; `ORT_DYLIB_PATH` is set by
//! `.cargo/config.toml`).

use duodance_inference::noise::RecordedNoise;
use duodance_inference::onnx::{init_runtime, resolve_library, SessionThreads};
use duodance_inference::{sample_song, Constraints, EarlyGuidance, Model, SamplerSettings, StepHooks};
use duodance_test_support::{read_npy, relative_error, repo_root};

const TOLERANCE: f64 = 1e-3;

#[test]
fn rust_sampler_matches_the_python_reference_on_every_golden_case() {
    let golden = repo_root().join("tests/fixtures/golden");
    let index: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(golden.join("index.json")).unwrap()).unwrap();
    let model = Model::open(&golden.join(index["model"].as_str().unwrap())).unwrap();
    assert_eq!(index["model_version"], model.manifest.version.as_str(), "goldens were made with another model version");
    let library = resolve_library(None);
    let environment = init_runtime(&library).unwrap_or_else(|e| panic!("{e}"));
    let mut denoiser = model.open_denoiser(environment, SessionThreads::for_pool(1, 1)).unwrap();
    let noise_scale = index["noise_scale"].as_f64().unwrap() as f32;

    let cases = index["cases"].as_object().unwrap();
    assert!(cases.len() >= 5, "expected the five documented cases");
    let mut report = Vec::new();
    for (name, case) in cases {
        let dir = golden.join(case["dir"].as_str().unwrap());
        let file = |key: &str| case["files"].get(key).map(|f| read_npy(&dir.join(f["file"].as_str().unwrap())).1);
        let scaled = |values: Vec<f32>| values.into_iter().map(|q| q / noise_scale).collect::<Vec<f32>>();
        let mut noise = scaled(file("noise").unwrap());
        noise.extend(file("step_noise").map(scaled).unwrap_or_default());
        let constraints = Constraints { prefix: file("prefix"), lead: file("lead") };
        let settings = SamplerSettings {
            steps: case["steps"].as_u64().unwrap() as u32,
            guidance: case["guidance"].as_f64().unwrap() as f32,
            early_guidance: case.get("early_guidance").map(|early| EarlyGuidance {
                min_t: early["min_t"].as_i64().unwrap(),
                weight: early["weight"].as_f64().unwrap() as f32,
            }),
            eta: case["eta"].as_f64().unwrap() as f32,
            max_batch: 4, // smaller than the 20 s song's 8 windows: chunking is exercised
        };
        let output = sample_song(
            &mut denoiser,
            &file("audio_features").unwrap(),
            &model.normalizer,
            &model.manifest.diffusion.alphas_cumprod,
            &settings,
            &constraints,
            &mut RecordedNoise::new(noise),
            &StepHooks::none(),
        )
        .unwrap();
        let motion_error = relative_error(&output.motion, &file("motion").unwrap());
        report.push(format!("{name}: motion {motion_error:.2e}"));
        assert!(motion_error <= TOLERANCE, "{name}: relative error {motion_error:.3e}");
        if let Some(first_windows) = file("window_x0_first") {
            let window_error = relative_error(&output.window_x0[..first_windows.len()], &first_windows);
            report.push(format!("{name}: first windows {window_error:.2e}"));
            assert!(window_error <= TOLERANCE, "{name}: window x0 relative error {window_error:.3e}");
        }
    }
    eprintln!("golden parity (max |rust − python| / max |python|): {}", report.join("; "));
}
