//! What a caller may ask of a generation, and the one place that resolves it against a model:
//! defaults filled in, ranges checked, the model's sampler schedule applied. The HTTP routes,
//! the CLI and the result cache key all use the [`ResolvedRequest`] made here, so the same
//! inputs give the same dance whichever way they came in.

use duodance_inference::SamplerSettings;

use crate::error::GenerateError;
use crate::given::GivenMotion;
use crate::job::MAX_BATCH_ROWS;
use crate::models::{find_model, ModelInfo};

/// Most DDIM steps a request may ask for (or the model's training steps, if fewer). A
/// generation's cost grows linearly with its steps: 200 is 4× the largest model default (50) and
/// 1/5 of the diffusion's 1,000 training steps, so one request costs a worker at most 4× a
/// default one.
pub const MAX_STEPS: u32 = 200;
/// Largest accepted guidance weight: beyond this, x0 extrapolates far outside the data.
pub const MAX_GUIDANCE: f32 = 20.0;
/// Shortest stretch of audio a request may ask for, seconds (the decoder needs one second).
const MIN_DURATION_S: f32 = 1.0;

/// What a caller may choose per request. `None` = the model manifest's default; an absent seed
/// is 0.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default)]
pub struct GenerateOptions {
    /// Model name (a directory under the models dir); `None` = the default model.
    pub model: Option<String>,
    /// RNG seed: same audio bytes + options + seed + model version ⇒ byte-identical output.
    pub seed: u64,
    /// DDIM steps (1…[`MAX_STEPS`]).
    pub steps: Option<u32>,
    /// Classifier-free guidance weight (0 = unconditional, 1 = conditional only), one weight for
    /// every step; `None` = the model's schedule (its guidance, and its early guidance if any).
    pub guidance: Option<f32>,
    /// DDIM eta (0 = deterministic given the initial noise).
    pub eta: Option<f32>,
    /// Use the audio from this second on (default 0).
    pub start_s: Option<f32>,
    /// Use at most this many seconds of audio, ≥ 1 (default: to the end, within the configured
    /// cap).
    pub duration_s: Option<f32>,
    /// Seconds at the end of the given prefix dance that become the new dance's first frames
    /// (default [`DEFAULT_PREFIX_S`](crate::DEFAULT_PREFIX_S), at most
    /// [`MAX_PREFIX_S`](crate::MAX_PREFIX_S)); only with a prefix.
    pub prefix_s: Option<f32>,
    /// Beat sync of the generated dancers (`duodance_motion::beat_sync`): their steps moved onto
    /// the music's dance beats by a smooth time warp (80–125% of their own speed). `None` = on;
    /// `Some(false)` keeps the sampler's timing. Not with a given lead, which comes back as sent.
    #[serde(default)]
    pub beat_sync: Option<bool>,
    /// Contact clean-up of the generated dancers (`duodance_motion::cleanup`): partners pushed
    /// apart, feet on the floor and locked while planted. `None` = on; `Some(false)` gives the
    /// sampler's raw motion.
    #[serde(default)]
    pub cleanup: Option<bool>,
    /// Close the dance into a loop (`duodance_motion::looping`), for clips a game repeats: it
    /// ends in the pose and place it began, one frame shorter, its seam measured in
    /// `generation.loop`. `None` = off (resolved to `None` when off, and then left out of what
    /// result keys hash, so unlooped dances keep their keys). Not with a given lead or prefix,
    /// whose frames come back as they were sent.
    #[serde(default, rename = "loop", skip_serializing_if = "Option::is_none")]
    pub loop_dance: Option<bool>,
}

/// A request resolved against its model: every option checked and every default filled in.
/// Only [`resolve`](Self::resolve) makes one, so holding one means the worker can fail only on
/// the audio.
#[derive(Debug, Clone, PartialEq)]
pub struct ResolvedRequest {
    model: ModelInfo,
    options: GenerateOptions,
    pub(crate) settings: SamplerSettings,
}

impl ResolvedRequest {
    /// Resolves `options` against the model they name among `models` (`None` = the default) and
    /// the `motion` given with them: `model_not_found` for a model not served, else
    /// `invalid_parameter` naming the first option out of range.
    pub fn resolve(
        models: &[ModelInfo],
        options: GenerateOptions,
        motion: &GivenMotion,
    ) -> Result<ResolvedRequest, GenerateError> {
        let model = find_model(models, options.model.as_deref())?.clone();
        let max_steps = MAX_STEPS.min(model.train_steps);
        let steps = options.steps.unwrap_or(model.steps);
        if !(1..=max_steps).contains(&steps) {
            return Err(GenerateError::invalid("steps", format!("{steps} is not in 1…{max_steps}")));
        }
        // A request's guidance is one weight for every step; without one, the model's schedule
        // (its early guidance too, which no single weight filled in could express).
        let (guidance, early_guidance) = match options.guidance {
            Some(guidance) => (guidance, None),
            None => (model.guidance, model.early_guidance),
        };
        if !in_range(guidance, 0.0, MAX_GUIDANCE) {
            return Err(GenerateError::invalid("guidance", format!("{guidance} is not a number in 0…{MAX_GUIDANCE}")));
        }
        let eta = options.eta.unwrap_or(model.eta);
        if !in_range(eta, 0.0, 1.0) {
            return Err(GenerateError::invalid("eta", format!("{eta} is not a number in 0…1")));
        }
        let start_s = options.start_s.unwrap_or(0.0);
        if !in_range(start_s, 0.0, f32::MAX) {
            return Err(GenerateError::invalid("start_s", format!("{start_s} is not a time ≥ 0 (seconds)")));
        }
        if let Some(d) = options.duration_s {
            if !in_range(d, MIN_DURATION_S, f32::MAX) {
                return Err(GenerateError::invalid("duration_s", format!("{d} is not a duration ≥ 1 (seconds)")));
            }
        }
        let prefix_s = motion.resolve_prefix_s(options.prefix_s)?;
        let loop_dance = options.loop_dance.filter(|&looped| looped);
        if loop_dance.is_some() {
            if let Some(part) = [(motion.lead.is_some(), "lead"), (motion.prefix.is_some(), "prefix")]
                .into_iter()
                .find_map(|(given, part)| given.then_some(part))
            {
                return Err(GenerateError::invalid(
                    "loop",
                    format!("cannot be combined with a given `{part}` (its frames come back as they were sent)"),
                ));
            }
        }
        let options = GenerateOptions {
            model: Some(model.name.clone()),
            steps: Some(steps),
            eta: Some(eta),
            start_s: Some(start_s),
            prefix_s,
            loop_dance,
            ..options
        };
        let settings = SamplerSettings { steps, guidance, early_guidance, eta, max_batch: MAX_BATCH_ROWS };
        Ok(ResolvedRequest { model, options, settings })
    }

    /// The model the request runs on.
    pub fn model(&self) -> &ModelInfo {
        &self.model
    }

    /// The options with every default filled in (`guidance` stays `None` for the model's
    /// schedule): what result keys hash and job records show, so equal requests written
    /// differently share one result.
    pub fn options(&self) -> &GenerateOptions {
        &self.options
    }

    pub(crate) fn start_s(&self) -> f32 {
        self.options.start_s.unwrap_or(0.0)
    }

    /// Whether beat sync runs (on unless asked off).
    pub(crate) fn beat_sync(&self) -> bool {
        self.options.beat_sync.unwrap_or(true)
    }

    /// Whether the contact clean-up runs (on unless asked off).
    pub(crate) fn cleanup(&self) -> bool {
        self.options.cleanup.unwrap_or(true)
    }

    /// Whether the dance is closed into a loop (off unless asked for).
    pub(crate) fn loop_dance(&self) -> bool {
        self.options.loop_dance == Some(true)
    }
}

fn in_range(value: f32, low: f32, high: f32) -> bool {
    value.is_finite() && (low..=high).contains(&value)
}

#[cfg(test)]
mod tests {
    use duodance_motion::EarlyGuidance;

    use super::*;
    use crate::testing::{given, FakeRun};

    fn resolve(info: &ModelInfo, options: GenerateOptions) -> Result<ResolvedRequest, GenerateError> {
        ResolvedRequest::resolve(std::slice::from_ref(info), options, &GivenMotion::default())
    }

    #[test]
    fn the_model_schedule_applies_unless_the_request_names_a_guidance() {
        let mut run = FakeRun::new();
        let early = EarlyGuidance { min_t: 832, weight: 5.75 };
        run.info.early_guidance = Some(early);
        let settings =
            |guidance| resolve(&run.info, GenerateOptions { guidance, ..Default::default() }).unwrap().settings;
        let default = settings(None);
        assert_eq!((default.guidance, default.early_guidance), (run.info.guidance, Some(early)));
        let explicit = settings(Some(3.0));
        assert_eq!((explicit.guidance, explicit.early_guidance), (3.0, None));
        let request = resolve(&run.info, GenerateOptions::default()).unwrap();
        let dance = run.dance(&request, &GivenMotion::default());
        assert_eq!(
            dance.generation.early_guidance,
            Some(early),
            "the document records the schedule it was sampled with"
        );
    }

    #[test]
    fn defaults_are_filled_in_so_equal_requests_resolve_equal() {
        let run = FakeRun::new();
        let implicit = resolve(&run.info, GenerateOptions { seed: 4, ..Default::default() }).unwrap();
        let explicit = GenerateOptions {
            model: Some("tiny-test".into()),
            seed: 4,
            steps: Some(run.info.steps),
            eta: Some(run.info.eta),
            start_s: Some(0.0),
            ..Default::default()
        };
        assert_eq!(implicit, resolve(&run.info, explicit.clone()).unwrap());
        assert_eq!(implicit.options(), &explicit);
        assert!(implicit.cleanup());
        let prefix = GivenMotion { lead: None, prefix: Some(given(&duodance_export::synthetic::synthetic_duet(40))) };
        let continued = ResolvedRequest::resolve(&[run.info.clone()], GenerateOptions::default(), &prefix).unwrap();
        assert_eq!(continued.options().prefix_s, Some(crate::DEFAULT_PREFIX_S));
    }

    #[test]
    fn a_loop_is_refused_with_given_motion_and_off_is_the_default_written_out() {
        let run = FakeRun::new();
        let looped = GenerateOptions { loop_dance: Some(true), ..Default::default() };
        let request = resolve(&run.info, looped.clone()).unwrap();
        assert!(request.loop_dance());
        assert_eq!(serde_json::to_value(request.options()).unwrap()["loop"], true);
        // Off, written out or left out, is one request, and hashes as before looping existed.
        let off = resolve(&run.info, GenerateOptions { loop_dance: Some(false), ..Default::default() }).unwrap();
        assert_eq!(off, resolve(&run.info, GenerateOptions::default()).unwrap());
        assert!(!off.loop_dance());
        assert!(serde_json::to_value(off.options()).unwrap().get("loop").is_none());
        let parsed: GenerateOptions = serde_json::from_str(r#"{"loop": true}"#).unwrap();
        assert_eq!(parsed.loop_dance, Some(true));
        let dance = given(&duodance_export::synthetic::synthetic_duet(40));
        for (motion, part) in [
            (GivenMotion { lead: Some(dance.clone()), prefix: None }, "`lead`"),
            (GivenMotion { lead: None, prefix: Some(dance) }, "`prefix`"),
        ] {
            match ResolvedRequest::resolve(&[run.info.clone()], looped.clone(), &motion) {
                Err(GenerateError::InvalidParameter { name: "loop", message }) => {
                    assert!(message.contains(part), "{message}")
                }
                other => panic!("{other:?}"),
            }
        }
    }

    #[test]
    fn every_range_is_checked_and_names_its_parameter() {
        let run = FakeRun::new();
        let name = |options: GenerateOptions| match resolve(&run.info, options) {
            Err(GenerateError::InvalidParameter { name, .. }) => name,
            other => panic!("{other:?}"),
        };
        let cases: [(GenerateOptions, &str); 11] = [
            (GenerateOptions { steps: Some(0), ..Default::default() }, "steps"),
            (GenerateOptions { steps: Some(MAX_STEPS + 1), ..Default::default() }, "steps"),
            (GenerateOptions { guidance: Some(f32::NAN), ..Default::default() }, "guidance"),
            (GenerateOptions { guidance: Some(MAX_GUIDANCE + 0.5), ..Default::default() }, "guidance"),
            (GenerateOptions { eta: Some(2.0), ..Default::default() }, "eta"),
            (GenerateOptions { start_s: Some(-1.0), ..Default::default() }, "start_s"),
            (GenerateOptions { start_s: Some(f32::INFINITY), ..Default::default() }, "start_s"),
            (GenerateOptions { duration_s: Some(0.5), ..Default::default() }, "duration_s"),
            (GenerateOptions { duration_s: Some(f32::INFINITY), ..Default::default() }, "duration_s"),
            (GenerateOptions { prefix_s: Some(1.0), ..Default::default() }, "prefix_s"),
            (GenerateOptions { model: Some("../x".into()), ..Default::default() }, "model"),
        ];
        for (options, want) in cases {
            assert_eq!(name(options.clone()), want, "{options:?}");
        }
        assert!(resolve(&run.info, GenerateOptions { steps: Some(MAX_STEPS), ..Default::default() }).is_ok());
        let few_train_steps = ModelInfo { train_steps: 50, ..run.info.clone() };
        let over = resolve(&few_train_steps, GenerateOptions { steps: Some(51), ..Default::default() });
        assert!(matches!(over, Err(GenerateError::InvalidParameter { name: "steps", .. })), "{over:?}");
        let unknown = resolve(&run.info, GenerateOptions { model: Some("nope".into()), ..Default::default() });
        assert!(matches!(unknown, Err(GenerateError::UnknownModel(_))));
    }
}
