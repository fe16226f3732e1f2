//! The generation flow shared by `POST /v1/dances` and jobs: read the given dance documents,
//! resolve options against the model, compute the content address, submit to the engine with
//! stage timing, store the result.

use std::sync::Arc;

use bytes::Bytes;
use duodance_motion::Dance;

use super::metrics::{Stage, StageClock};
use super::problem::ApiError;
use super::results::{self, ResultKey};
use super::service::SubmittedDance;
use super::state::AppState;
use duodance_engine::{
    CancellationToken, GenerateError, GenerateOptions, Generation, GivenDance, GivenMotion, MotionPart, Progress,
    ProgressFn, ResolvedRequest,
};

/// A request resolved against its model: what will be generated and under which key.
#[derive(Debug, Clone)]
pub struct Prepared {
    pub request: ResolvedRequest,
    pub key: ResultKey,
}

/// Reads the uploaded dance documents (`invalid_motion` when one cannot be used), on a blocking
/// thread: a 10-minute dance is about 40 MB of JSON to parse and hash.
pub async fn read_motion(
    state: &AppState,
    lead: Option<Bytes>,
    prefix: Option<Bytes>,
) -> Result<GivenMotion, ApiError> {
    if lead.is_none() && prefix.is_none() {
        return Ok(GivenMotion::default());
    }
    let max_audio_s = state.limits.max_audio_s;
    let read = move || -> Result<GivenMotion, GenerateError> {
        let read =
            |part, bytes: Option<Bytes>| bytes.map(|bytes| GivenDance::read(part, &bytes, max_audio_s)).transpose();
        Ok(GivenMotion { lead: read(MotionPart::Lead, lead)?, prefix: read(MotionPart::Prefix, prefix)? })
    };
    let motion = tokio::task::spawn_blocking(read)
        .await
        .map_err(|e| ApiError::Internal(format!("reading the dance documents: {e}")))??;
    Ok(motion)
}

/// Resolves the request against the served models ([`ResolvedRequest::resolve`]: defaults,
/// ranges, the model's schedule) and computes its key; fails with `model_not_found` or
/// `invalid_parameter` before any work is queued.
pub fn prepare(
    state: &AppState,
    audio: &[u8],
    options: GenerateOptions,
    motion: &GivenMotion,
) -> Result<Prepared, ApiError> {
    let request = ResolvedRequest::resolve(&state.service.models(), options, motion)?;
    let key = ResultKey::compute(audio, &request, motion);
    Ok(Prepared { request, key })
}

/// Queues the generation of `audio` keeping `motion` (both move to the engine, in memory: a job
/// does not store its inputs); `progress` additionally drives the per-stage latency metrics.
pub fn submit(
    state: &AppState,
    audio: Vec<u8>,
    motion: GivenMotion,
    prepared: &Prepared,
    progress: ProgressFn,
    cancel: CancellationToken,
) -> Result<SubmittedDance, ApiError> {
    let metrics = state.metrics.clone();
    let clock = StageClock::start();
    let timed: ProgressFn = Arc::new(move |event| {
        match event {
            Progress::FeaturesReady => metrics.observe_stage(Stage::QueueAndFeatures, clock.lap()),
            Progress::Denoising { step, of } if step == of => metrics.observe_stage(Stage::Denoise, clock.lap()),
            Progress::Done => metrics.observe_stage(Stage::MotionDecode, clock.lap()),
            Progress::Denoising { .. } => {}
        }
        progress(event);
    });
    let generation = Generation { audio, request: prepared.request.clone(), motion, progress: timed, cancel };
    state.service.submit(generation).map_err(|e| {
        if matches!(e, GenerateError::Overloaded) {
            state.metrics.count_generation(e.code().as_str());
        }
        ApiError::from(e)
    })
}

/// Waits for a submitted generation and stores its dance under the prepared key.
pub async fn finish(state: &AppState, prepared: &Prepared, submitted: SubmittedDance) -> Result<Dance, ApiError> {
    match submitted.dance.await {
        Ok(dance) => {
            state.metrics.count_generation("ok");
            results::save(state, &prepared.key, &dance).await?;
            Ok(dance)
        }
        Err(e) => {
            state.metrics.count_generation(e.code().as_str());
            Err(e.into())
        }
    }
}
