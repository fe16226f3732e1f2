//! A model directory (docs/contracts.md §4) opened for sampling: manifest, skeleton, normaliser.

use std::path::{Path, PathBuf};

use duodance_audio::FeatureSet;
use duodance_motion::{DuetSkeleton, SkeletonError};

use crate::manifest::{Manifest, ManifestError};
use crate::onnx::{GraphFiles, OnnxDenoiser, OnnxError, OnnxRuntime, SessionThreads};

pub const MANIFEST_FILE: &str = "manifest.json";

#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    #[error("model directory {dir}: missing {file}")]
    MissingFile { dir: PathBuf, file: String },
    #[error("model directory {dir}: {source}")]
    Manifest { dir: PathBuf, source: ManifestError },
    #[error("model directory {dir}: {source}")]
    Skeleton { dir: PathBuf, source: SkeletonError },
    #[error(transparent)]
    Onnx(#[from] OnnxError),
}

/// `x_norm = (x − mean) / std`, per value (motion: 524; audio: A). Arithmetic in f64 like the
/// reference.
#[derive(Debug, Clone, PartialEq)]
pub struct Normalizer {
    pub motion_mean: Vec<f32>,
    pub motion_std: Vec<f32>,
    pub audio_mean: Vec<f32>,
    pub audio_std: Vec<f32>,
}

impl Normalizer {
    /// Raw `[F, A]` audio features → normalised.
    pub fn normalize_audio(&self, raw: &[f32]) -> Vec<f32> {
        let stats = self.audio_mean.iter().zip(&self.audio_std).cycle();
        raw.iter().zip(stats).map(|(&x, (&m, &s))| ((f64::from(x) - f64::from(m)) / f64::from(s)) as f32).collect()
    }

    /// In place on `[.., 524]`.
    pub fn normalize_motion(&self, values: &mut [f32]) {
        let stats = self.motion_mean.iter().zip(&self.motion_std).cycle();
        for (x, (&m, &s)) in values.iter_mut().zip(stats) {
            *x = ((f64::from(*x) - f64::from(m)) / f64::from(s)) as f32;
        }
    }

    /// In place on `[.., 524]`.
    pub fn denormalize_motion(&self, values: &mut [f32]) {
        let stats = self.motion_mean.iter().zip(&self.motion_std).cycle();
        for (x, (&m, &s)) in values.iter_mut().zip(stats) {
            *x = (f64::from(*x) * f64::from(s) + f64::from(m)) as f32;
        }
    }
}

/// Everything the sampler and decoder need from a model directory, except the (per-worker)
/// denoiser sessions, which [`Model::open_denoiser`] creates.
#[derive(Debug, Clone)]
pub struct Model {
    pub dir: PathBuf,
    pub manifest: Manifest,
    pub feature_set: FeatureSet,
    pub skeleton: DuetSkeleton,
    pub normalizer: Normalizer,
}

impl Model {
    /// Reads and validates `manifest.json` and the skeleton, and checks both graph files exist
    /// (the graphs themselves are checked by [`Model::open_denoiser`]).
    pub fn open(dir: &Path) -> Result<Self, ModelError> {
        let missing = |file: &str| ModelError::MissingFile { dir: dir.to_path_buf(), file: file.to_string() };
        let text = std::fs::read_to_string(dir.join(MANIFEST_FILE)).map_err(|_| missing(MANIFEST_FILE))?;
        let manifest_error = |source| ModelError::Manifest { dir: dir.to_path_buf(), source };
        let manifest = Manifest::from_json(&text).map_err(manifest_error)?;
        let feature_set = manifest.feature_set().map_err(manifest_error)?;
        let skeleton_path = dir.join(&manifest.motion.skeleton);
        if !skeleton_path.is_file() {
            return Err(missing(&manifest.motion.skeleton));
        }
        let skeleton = DuetSkeleton::load(&skeleton_path)
            .map_err(|source| ModelError::Skeleton { dir: dir.to_path_buf(), source })?;
        for graph in [&manifest.graphs.audio_context, &manifest.graphs.denoiser] {
            if !dir.join(&graph.file).is_file() {
                return Err(missing(&graph.file));
            }
        }
        let n = &manifest.normalizer;
        let normalizer = Normalizer {
            motion_mean: n.motion_mean.clone(),
            motion_std: n.motion_std.clone(),
            audio_mean: n.audio_mean.clone(),
            audio_std: n.audio_std.clone(),
        };
        Ok(Model { dir: dir.to_path_buf(), manifest, feature_set, skeleton, normalizer })
    }

    pub fn name(&self) -> &str {
        &self.manifest.name
    }

    pub fn graph_files(&self) -> GraphFiles {
        let graphs = &self.manifest.graphs;
        GraphFiles {
            audio_context: self.dir.join(&graphs.audio_context.file),
            denoiser: self.dir.join(&graphs.denoiser.file),
        }
    }

    /// New ONNX Runtime sessions for this model's two graphs.
    pub fn open_denoiser(&self, runtime: OnnxRuntime, threads: SessionThreads) -> Result<OnnxDenoiser, ModelError> {
        let (dims, context) = (self.manifest.features.dims, self.manifest.context_tensors());
        Ok(OnnxDenoiser::open(runtime, &self.graph_files(), dims, context, threads)?)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn normalisation_round_trips_and_cycles_over_dims() {
        let n = Normalizer {
            motion_mean: vec![1.0; 524],
            motion_std: vec![2.0; 524],
            audio_mean: vec![0.0, 10.0],
            audio_std: vec![1.0, 5.0],
        };
        assert_eq!(n.normalize_audio(&[1.0, 20.0, 2.0, 0.0]), vec![1.0, 2.0, 2.0, -2.0]);
        let mut motion = vec![3.0f32; 1048];
        n.normalize_motion(&mut motion);
        assert!(motion.iter().all(|&v| v == 1.0));
        n.denormalize_motion(&mut motion);
        assert!(motion.iter().all(|&v| v == 3.0));
    }

    #[test]
    fn a_missing_directory_names_the_missing_file() {
        let error = Model::open(Path::new("/nonexistent/model")).unwrap_err();
        assert!(matches!(error, ModelError::MissingFile { ref file, .. } if file == MANIFEST_FILE), "{error}");
    }
}
