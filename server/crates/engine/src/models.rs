//! The model directories an engine serves: which ones, which is the default, and what clients
//! see of each ([`ModelInfo`], `GET /v1/models`).

use std::collections::BTreeMap;
use std::path::Path;
use std::sync::Arc;

use anyhow::Context as _;
use duodance_inference::manifest::Distillation;
use duodance_inference::Model;
use duodance_motion::EarlyGuidance;

use crate::error::GenerateError;

/// Longest model name accepted; names are directory names under the models dir.
const MAX_MODEL_NAME_LEN: usize = 64;

/// A model the engine serves, for `GET /v1/models`, request resolution and cache keys.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ModelInfo {
    pub name: String,
    pub version: String,
    pub description: String,
    pub feature_set: String,
    pub default: bool,
    pub steps: u32,
    pub eta: f32,
    pub guidance: f32,
    /// The default schedule's weight for the first steps (manifest `sampler.early_guidance`).
    pub early_guidance: Option<EarlyGuidance>,
    /// A guidance-distilled model's teacher schedule (manifest `training.distillation`): what its
    /// guidance 1 reproduces, in one row per window and step instead of two.
    pub distillation: Option<Distillation>,
    /// Diffusion steps the model was trained with (manifest `diffusion.train_steps`): the most
    /// DDIM steps it can take.
    #[serde(skip)]
    pub train_steps: u32,
}

impl ModelInfo {
    pub(crate) fn of(name: &str, model: &Model, default: bool) -> ModelInfo {
        let m = &model.manifest;
        ModelInfo {
            name: name.to_string(),
            version: m.version.clone(),
            description: m.description.clone(),
            feature_set: m.features.set.clone(),
            default,
            steps: m.sampler.steps,
            eta: m.sampler.eta,
            guidance: m.sampler.guidance,
            early_guidance: m.sampler.early_guidance,
            distillation: m.training.distillation,
            train_steps: m.diffusion.train_steps as u32,
        }
    }
}

/// The model a request names among `models`, `None` = the one marked default. A name that
/// could not be a model directory (empty, too long, other characters than `A–Z a–z 0–9 . _ -`,
/// a leading dot) is an invalid parameter; a well-formed one not served is `UnknownModel`.
pub fn find_model<'a>(models: &'a [ModelInfo], name: Option<&str>) -> Result<&'a ModelInfo, GenerateError> {
    let Some(name) = name else {
        return models.iter().find(|m| m.default).ok_or_else(|| GenerateError::Internal("no default model".into()));
    };
    let well_formed = !name.is_empty()
        && name.len() <= MAX_MODEL_NAME_LEN
        && name.bytes().all(|b| b.is_ascii_alphanumeric() || b"._-".contains(&b))
        && !name.starts_with('.');
    if !well_formed {
        return Err(GenerateError::invalid("model", "a model name is 1–64 characters of A–Z a–z 0–9 . _ -"));
    }
    models.iter().find(|m| m.name == name).ok_or_else(|| GenerateError::UnknownModel(name.to_string()))
}

/// Every sub-directory of `models_dir` with a `manifest.json`, opened and validated, by
/// directory name (the name clients use).
pub(crate) fn load_models(models_dir: &Path) -> anyhow::Result<BTreeMap<String, Arc<Model>>> {
    let entries = std::fs::read_dir(models_dir)
        .with_context(|| format!("cannot read the models directory {}", models_dir.display()))?;
    let mut loaded = BTreeMap::new();
    for entry in entries {
        let dir = entry?.path();
        if !dir.join(duodance_inference::model::MANIFEST_FILE).is_file() {
            continue;
        }
        let name = dir.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        let model = Model::open(&dir)?;
        loaded.insert(name, Arc::new(model));
    }
    anyhow::ensure!(!loaded.is_empty(), "no model (a directory with manifest.json) under {}", models_dir.display());
    Ok(loaded)
}

/// The configured default, else the one model whose manifest says `"default": true`, else the
/// only model.
pub(crate) fn choose_default(
    loaded: &BTreeMap<String, Arc<Model>>,
    configured: Option<&str>,
) -> anyhow::Result<String> {
    if let Some(name) = configured {
        anyhow::ensure!(
            loaded.contains_key(name),
            "the default model `{name}` is not among {:?}",
            loaded.keys().collect::<Vec<_>>()
        );
        return Ok(name.to_string());
    }
    let marked: Vec<&String> = loaded.iter().filter(|(_, m)| m.manifest.default).map(|(n, _)| n).collect();
    match (marked.as_slice(), loaded.len()) {
        ([one], _) => Ok((*one).clone()),
        ([], 1) => Ok(loaded.keys().next().cloned().unwrap_or_default()),
        _ => anyhow::bail!(
            "cannot choose a default among {:?}: configure one, or mark exactly one manifest `\"default\": true`",
            loaded.keys().collect::<Vec<_>>()
        ),
    }
}

#[cfg(test)]
mod tests {
    use duodance_error_code::ErrorCode;

    use super::*;
    use crate::testing::FakeRun;

    #[test]
    fn a_request_names_a_served_model_or_gets_the_default() {
        let run = FakeRun::new();
        let other = ModelInfo { name: "other".into(), default: false, ..run.info.clone() };
        let models = [other, run.info.clone()];
        assert_eq!(find_model(&models, None).unwrap().name, "tiny-test");
        assert_eq!(find_model(&models, Some("other")).unwrap().name, "other");
        let code = |name| find_model(&models, Some(name)).unwrap_err().code();
        assert_eq!(code("nope"), ErrorCode::ModelNotFound);
        for malformed in ["", "..", ".hidden", "a/b", "x y", &"m".repeat(65)] {
            assert_eq!(code(malformed), ErrorCode::InvalidParameter, "{malformed:?}");
        }
    }
}
