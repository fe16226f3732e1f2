//! `manifest.json` of a model directory (docs/contracts.md §4), parsed and checked against what
//! this server can run. Every mismatch is a [`ManifestError`] naming the field, so a bad export
//! fails at start instead of producing garbage motion.

use std::collections::BTreeMap;

use serde::Deserialize;

use duodance_audio::constants::{FPS, HOP_LENGTH, N_FFT, SAMPLE_RATE};
use duodance_audio::FeatureSet;
use duodance_motion::representation::{DANCER_DIMS, PAIR_DIMS};

use crate::sampler::EarlyGuidance;

/// The manifest layout this server reads.
pub const FORMAT_VERSION: u32 = 1;
/// Frames per 5 s window (30 fps).
pub const WINDOW_FRAMES: usize = 150;
/// Frames shared by consecutive windows (2.5 s).
pub const OVERLAP_FRAMES: usize = 75;

#[derive(Debug, Clone, Deserialize)]
pub struct Manifest {
    pub format_version: u32,
    pub name: String,
    pub version: String,
    pub description: String,
    /// Optional: marks the model the engine serves when a request names none.
    #[serde(default)]
    pub default: bool,
    pub features: FeaturesSpec,
    pub motion: MotionSpec,
    pub normalizer: NormalizerSpec,
    pub diffusion: DiffusionSpec,
    pub sampler: SamplerDefaults,
    pub graphs: Graphs,
    /// How the weights came to be; the server reads only `training.distillation`.
    #[serde(default)]
    pub training: TrainingSpec,
}

#[derive(Debug, Clone, Default, Deserialize)]
pub struct TrainingSpec {
    /// Present on a guidance-distilled model.
    #[serde(default)]
    pub distillation: Option<Distillation>,
}

/// The teacher's guidance schedule a guidance-distilled model learned to reproduce in its
/// conditional row (docs/contracts.md §4): its `sampler.guidance` is 1, and a weight g on it acts
/// as g times this schedule.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, serde::Serialize)]
pub struct Distillation {
    pub guidance: f32,
    #[serde(default)]
    pub early_guidance: Option<EarlyGuidance>,
    /// The DDIM steps the student was trained on.
    pub steps: u32,
}

#[derive(Debug, Clone, Deserialize)]
pub struct FeaturesSpec {
    /// Feature set name, e.g. `mel+rhythm`.
    pub set: String,
    pub dims: usize,
    pub sample_rate: u32,
    pub hop_length: usize,
    pub n_fft: usize,
    pub fps: u32,
}

#[derive(Debug, Clone, Deserialize)]
pub struct MotionSpec {
    pub fps: u32,
    pub window_frames: usize,
    pub overlap_frames: usize,
    pub dims_per_dancer: usize,
    pub dancers: Vec<String>,
    /// File name of the skeleton inside the model directory.
    pub skeleton: String,
}

#[derive(Debug, Clone, Deserialize)]
pub struct NormalizerSpec {
    pub motion_mean: Vec<f32>,
    pub motion_std: Vec<f32>,
    pub audio_mean: Vec<f32>,
    pub audio_std: Vec<f32>,
}

#[derive(Debug, Clone, Deserialize)]
pub struct DiffusionSpec {
    pub train_steps: usize,
    pub schedule: String,
    pub prediction: String,
    /// ᾱ_t for t = 0…train_steps−1.
    pub alphas_cumprod: Vec<f64>,
}

#[derive(Debug, Clone, Deserialize)]
pub struct SamplerDefaults {
    pub steps: u32,
    pub eta: f32,
    pub guidance: f32,
    /// A stronger weight for the first, noisiest steps; absent: `guidance` at every step.
    #[serde(default)]
    pub early_guidance: Option<EarlyGuidance>,
}

/// The model's two ONNX graphs (docs/contracts.md §4).
#[derive(Debug, Clone, Deserialize)]
pub struct Graphs {
    /// `audio [B, 150, A]`, `audio_mask [B]` → the context tensors; run once per window of a
    /// request (and once for the null audio).
    pub audio_context: GraphSpec,
    /// `x_t`, `timestep` and the context tensors → `x0`; run at every DDIM step.
    pub denoiser: GraphSpec,
}

#[derive(Debug, Clone, Deserialize)]
pub struct GraphSpec {
    pub file: String,
    /// Input name → shape (`-1` = dynamic).
    pub inputs: BTreeMap<String, Vec<i64>>,
    pub outputs: BTreeMap<String, Vec<i64>>,
}

/// One per-window tensor the audio-context graph outputs and the denoiser graph takes (e.g.
/// `audio_in [150, C]`, `audio_kv [blocks, 2, heads, 150, head_dim]`); the server passes them
/// through by name without knowing what they hold.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ContextTensor {
    pub name: String,
    /// The shape of one window's tensor (the graphs' shape without the batch dim).
    pub shape: Vec<usize>,
}

impl ContextTensor {
    /// f32 values per window.
    pub fn values(&self) -> usize {
        self.shape.iter().product()
    }
}

/// Why a manifest cannot be served.
#[derive(Debug, thiserror::Error)]
pub enum ManifestError {
    #[error("manifest.json is not valid: {0}")]
    Json(#[from] serde_json::Error),
    #[error("manifest field `{field}`: {message}")]
    Field { field: &'static str, message: String },
    #[error("unknown feature set `{set}`: {reason}")]
    UnknownFeatureSet { set: String, reason: String },
}

fn field(field: &'static str, message: impl Into<String>) -> ManifestError {
    ManifestError::Field { field, message: message.into() }
}

fn expect_eq<T: PartialEq + std::fmt::Debug>(name: &'static str, got: T, want: T) -> Result<(), ManifestError> {
    if got == want {
        Ok(())
    } else {
        Err(field(name, format!("{got:?}, this server needs {want:?}")))
    }
}

impl Manifest {
    /// Parses and validates against the contract and the feature sets the audio crate computes.
    pub fn from_json(text: &str) -> Result<Self, ManifestError> {
        let value: serde_json::Value = serde_json::from_str(text)?;
        // Named here rather than by serde's "missing field": a manifest with only `denoiser` is an
        // export from before the audio-context split, and the fix is a re-export.
        if value.get("graphs").is_some_and(|g| g.get("denoiser").is_some() && g.get("audio_context").is_none()) {
            return Err(field(
                "graphs.audio_context",
                "missing: this server runs the music's part of the network as its own graph, once per \
                 request (docs/contracts.md §4); a manifest with only `denoiser` is a single-graph export \
                 from an older model-export: export the model again (`duodance-train export`)",
            ));
        }
        let manifest: Manifest = serde_json::from_value(value)?;
        manifest.validate()?;
        Ok(manifest)
    }

    /// The context tensors, in the order the audio-context graph lists them in the manifest
    /// (validated at load: every one is also a denoiser input of the same shape).
    pub fn context_tensors(&self) -> Vec<ContextTensor> {
        let outputs = &self.graphs.audio_context.outputs;
        outputs
            .iter()
            .map(|(name, shape)| ContextTensor {
                name: name.clone(),
                shape: shape[1..].iter().map(|&d| d as usize).collect(),
            })
            .collect()
    }

    /// The feature set the model was trained on (validated at load, so this cannot fail later).
    pub fn feature_set(&self) -> Result<FeatureSet, ManifestError> {
        FeatureSet::parse(&self.features.set)
            .map_err(|e| ManifestError::UnknownFeatureSet { set: self.features.set.clone(), reason: e.to_string() })
    }

    fn validate(&self) -> Result<(), ManifestError> {
        expect_eq("format_version", self.format_version, FORMAT_VERSION)?;
        let f = &self.features;
        let dims = self.feature_set()?.dims();
        expect_eq("features.dims", f.dims, dims)?;
        expect_eq("features.sample_rate", f.sample_rate, SAMPLE_RATE)?;
        expect_eq("features.hop_length", f.hop_length, HOP_LENGTH)?;
        expect_eq("features.n_fft", f.n_fft, N_FFT)?;
        expect_eq("features.fps", f.fps, FPS)?;
        let m = &self.motion;
        expect_eq("motion.fps", m.fps, FPS)?;
        expect_eq("motion.window_frames", m.window_frames, WINDOW_FRAMES)?;
        expect_eq("motion.overlap_frames", m.overlap_frames, OVERLAP_FRAMES)?;
        expect_eq("motion.dims_per_dancer", m.dims_per_dancer, DANCER_DIMS)?;
        expect_eq("motion.dancers", m.dancers.as_slice(), &["lead".to_string(), "follow".to_string()][..])?;
        let n = &self.normalizer;
        check_normalizer("normalizer.motion_mean", &n.motion_mean, PAIR_DIMS, false)?;
        check_normalizer("normalizer.motion_std", &n.motion_std, PAIR_DIMS, true)?;
        check_normalizer("normalizer.audio_mean", &n.audio_mean, dims, false)?;
        check_normalizer("normalizer.audio_std", &n.audio_std, dims, true)?;
        let d = &self.diffusion;
        expect_eq("diffusion.prediction", d.prediction.as_str(), "x0")?;
        expect_eq("diffusion.alphas_cumprod (length)", d.alphas_cumprod.len(), d.train_steps)?;
        if d.alphas_cumprod.iter().any(|a| !(a.is_finite() && *a > 0.0 && *a < 1.0)) {
            return Err(field("diffusion.alphas_cumprod", "values must lie in (0, 1)"));
        }
        if d.alphas_cumprod.windows(2).any(|w| w[1] > w[0]) {
            return Err(field("diffusion.alphas_cumprod", "must not increase with t"));
        }
        let s = &self.sampler;
        if s.steps == 0 || s.steps as usize > d.train_steps {
            return Err(field("sampler.steps", format!("{} is not in 1…{}", s.steps, d.train_steps)));
        }
        if !(0.0..=1.0).contains(&s.eta) {
            return Err(field("sampler.eta", format!("{} is not in [0, 1]", s.eta)));
        }
        if !s.guidance.is_finite() {
            return Err(field("sampler.guidance", "must be finite"));
        }
        if let Some(early) = s.early_guidance {
            if early.min_t < 0 || early.min_t as usize >= d.train_steps {
                return Err(field(
                    "sampler.early_guidance.min_t",
                    format!("{} is not in 0…{}", early.min_t, d.train_steps - 1),
                ));
            }
            if !early.weight.is_finite() {
                return Err(field("sampler.early_guidance.weight", "must be finite"));
            }
        }
        self.validate_graphs(dims)
    }

    /// Both graphs' tensors: the audio-context graph takes exactly `audio` and `audio_mask` and
    /// outputs at least one context tensor, each `[-1, d…]` with fixed d ≥ 1; the denoiser takes
    /// exactly `x_t`, `timestep` and those context tensors (same names and shapes) and outputs
    /// `x0`.
    fn validate_graphs(&self, dims: usize) -> Result<(), ManifestError> {
        let window = WINDOW_FRAMES as i64;
        let (context, step) = (&self.graphs.audio_context, &self.graphs.denoiser);
        let audio_inputs = [("audio", vec![-1, window, dims as i64]), ("audio_mask", vec![-1])];
        expect_tensors("graphs.audio_context.inputs", &context.inputs, &audio_inputs)?;
        if context.outputs.is_empty() {
            return Err(field("graphs.audio_context.outputs", "no context tensor"));
        }
        for (name, shape) in &context.outputs {
            if shape.len() < 2 || shape[0] != -1 || shape[1..].iter().any(|&d| d < 1) {
                return Err(field(
                    "graphs.audio_context.outputs",
                    format!("`{name}` is {shape:?}, expected [-1, d…] with every d ≥ 1"),
                ));
            }
        }
        let mut step_inputs = vec![("x_t", vec![-1, window, PAIR_DIMS as i64]), ("timestep", vec![-1])];
        step_inputs.extend(context.outputs.iter().map(|(name, shape)| (name.as_str(), shape.clone())));
        expect_tensors("graphs.denoiser.inputs", &step.inputs, &step_inputs)?;
        expect_tensors("graphs.denoiser.outputs", &step.outputs, &[("x0", vec![-1, window, PAIR_DIMS as i64])])
    }
}

/// `got` has exactly the tensors of `want`, with those shapes.
fn expect_tensors(
    name: &'static str,
    got: &BTreeMap<String, Vec<i64>>,
    want: &[(&str, Vec<i64>)],
) -> Result<(), ManifestError> {
    for (tensor, shape) in want {
        match got.get(*tensor) {
            Some(found) if found == shape => {}
            found => return Err(field(name, format!("`{tensor}` is {found:?}, expected {shape:?}"))),
        }
    }
    if got.len() != want.len() {
        let names: Vec<&str> = want.iter().map(|(tensor, _)| *tensor).collect();
        return Err(field(name, format!("{:?}, expected exactly {names:?}", got.keys().collect::<Vec<_>>())));
    }
    Ok(())
}

fn check_normalizer(name: &'static str, values: &[f32], len: usize, positive: bool) -> Result<(), ManifestError> {
    if values.len() != len {
        return Err(field(name, format!("{} values, expected {len}", values.len())));
    }
    if values.iter().any(|v| !v.is_finite() || (positive && *v <= 0.0)) {
        let what = if positive { "finite and > 0" } else { "finite" };
        return Err(field(name, format!("every value must be {what}")));
    }
    Ok(())
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// A valid manifest for a `mel` (80-d) model, as JSON, for tests to edit.
    pub(crate) fn manifest_json() -> serde_json::Value {
        let alphas: Vec<f64> = (0..1000).map(|t| 1.0 - (t as f64 + 1.0) / 1001.0).collect();
        serde_json::json!({
            "format_version": 1, "name": "test", "version": "test-1", "description": "unit test",
            "features": {"set": "mel", "dims": 80, "sample_rate": 15360, "hop_length": 512, "n_fft": 2048, "fps": 30},
            "motion": {"fps": 30, "window_frames": 150, "overlap_frames": 75, "dims_per_dancer": 262,
                       "dancers": ["lead", "follow"], "skeleton": "skeleton.json"},
            "normalizer": {"motion_mean": vec![0.0; 524], "motion_std": vec![1.0; 524],
                           "audio_mean": vec![0.0; 80], "audio_std": vec![1.0; 80]},
            "diffusion": {"train_steps": 1000, "schedule": "cosine", "prediction": "x0", "alphas_cumprod": alphas},
            "sampler": {"steps": 50, "eta": 0.0, "guidance": 2.0},
            "graphs": {
                "audio_context": {"file": "audio_context.onnx",
                    "inputs": {"audio": [-1, 150, 80], "audio_mask": [-1]},
                    "outputs": {"audio_in": [-1, 150, 32], "audio_kv": [-1, 2, 2, 2, 150, 16]}},
                "denoiser": {"file": "denoiser.onnx",
                    "inputs": {"x_t": [-1, 150, 524], "timestep": [-1], "audio_in": [-1, 150, 32], "audio_kv": [-1, 2, 2, 2, 150, 16]},
                    "outputs": {"x0": [-1, 150, 524]}}},
            "training": {"preset": "tiny"}
        })
    }

    fn parse(value: &serde_json::Value) -> Result<Manifest, ManifestError> {
        Manifest::from_json(&value.to_string())
    }

    #[test]
    fn accepts_a_contract_manifest() {
        let manifest = parse(&manifest_json()).unwrap();
        assert_eq!(manifest.sampler.steps, 50);
        assert_eq!(manifest.sampler.early_guidance, None);
        let mut value = manifest_json();
        value["sampler"]["early_guidance"] = serde_json::json!({"min_t": 832, "weight": 5.75});
        assert_eq!(parse(&value).unwrap().sampler.early_guidance, Some(EarlyGuidance { min_t: 832, weight: 5.75 }));
        assert!(!manifest.default);
        assert_eq!(manifest.training.distillation, None);
        value["training"]["distillation"] = serde_json::json!({"teacher": "x.pt", "guidance": 8.0,
            "early_guidance": {"min_t": 700, "weight": 12.0}, "steps": 50, "teacher_step": 20218});
        assert_eq!(
            parse(&value).unwrap().training.distillation,
            Some(Distillation {
                guidance: 8.0,
                early_guidance: Some(EarlyGuidance { min_t: 700, weight: 12.0 }),
                steps: 50
            })
        );
        let context = manifest.context_tensors();
        assert_eq!(
            context.iter().map(|c| (c.name.as_str(), c.values())).collect::<Vec<_>>(),
            [("audio_in", 4800), ("audio_kv", 19200)]
        );
    }

    #[test]
    fn a_single_graph_manifest_is_refused_with_a_clear_error() {
        let mut value = manifest_json();
        value["graphs"].as_object_mut().unwrap().remove("audio_context");
        value["graphs"]["denoiser"]["inputs"] =
            serde_json::json!({"x_t": [-1, 150, 524], "timestep": [-1], "audio": [-1, 150, 80], "audio_mask": [-1]});
        let error = parse(&value).unwrap_err();
        assert!(matches!(error, ManifestError::Field { field: "graphs.audio_context", .. }), "{error}");
        assert!(error.to_string().contains("export the model again"), "{error}");
    }

    #[test]
    fn names_the_offending_field() {
        type Edit = fn(&mut serde_json::Value);
        let cases: [(&str, Edit); 11] = [
            ("features.dims", |v| v["features"]["dims"] = 88.into()),
            ("motion.window_frames", |v| v["motion"]["window_frames"] = 120.into()),
            ("normalizer.motion_std", |v| v["normalizer"]["motion_std"][3] = 0.0.into()),
            ("sampler.steps", |v| v["sampler"]["steps"] = 0.into()),
            ("sampler.early_guidance.min_t", |v| {
                v["sampler"]["early_guidance"] = serde_json::json!({"min_t": 1000, "weight": 5.0})
            }),
            ("graphs.audio_context.inputs", |v| {
                v["graphs"]["audio_context"]["inputs"]["audio"] = serde_json::json!([-1, 150, 35])
            }),
            ("graphs.audio_context.outputs", |v| {
                v["graphs"]["audio_context"]["outputs"]["audio_in"] = serde_json::json!([-1, 150, 0])
            }),
            // a context tensor the denoiser does not take, and one whose shape differs
            ("graphs.denoiser.inputs", |v| {
                v["graphs"]["audio_context"]["outputs"]["extra"] = serde_json::json!([-1, 3])
            }),
            ("graphs.denoiser.inputs", |v| {
                v["graphs"]["denoiser"]["inputs"]["audio_kv"] = serde_json::json!([-1, 2, 2, 2, 150, 8])
            }),
            ("graphs.denoiser.outputs", |v| {
                v["graphs"]["denoiser"]["outputs"]["x0"] = serde_json::json!([-1, 150, 262])
            }),
            ("diffusion.alphas_cumprod", |v| v["diffusion"]["alphas_cumprod"][10] = 0.9999.into()),
        ];
        for (name, edit) in cases {
            let mut value = manifest_json();
            edit(&mut value);
            match parse(&value) {
                Err(ManifestError::Field { field, .. }) => assert_eq!(field, name),
                other => panic!("{name}: {other:?}"),
            }
        }
    }

    #[test]
    fn unknown_feature_sets_and_missing_fields_are_errors() {
        let mut value = manifest_json();
        value["features"]["set"] = "jukebox".into();
        assert!(matches!(parse(&value), Err(ManifestError::UnknownFeatureSet { .. })));
        let mut value = manifest_json();
        value.as_object_mut().unwrap().remove("diffusion");
        assert!(matches!(parse(&value), Err(ManifestError::Json(_))));
    }
}
