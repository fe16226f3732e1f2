//! `POST /v1/dances`: generate while the client waits (clips up to `--max-sync-audio-s`).

use std::sync::Arc;

use axum::extract::State;
use axum::http::{header, HeaderMap};
use axum::response::Response;

use super::characters;
use super::extract::{GenerationQuery, Upload};
use super::generation;
use super::metrics::Metrics;
use super::output::OutputSpec;
use super::problem::ApiError;
use super::results;
use super::state::AppState;
use duodance_engine::{CancellationToken, GenerateError};

/// Cancels the generation when dropped while armed: the handler's future is dropped only when
/// the client disconnects, so a vanished client frees its worker at the next denoising step.
/// Every way the handler itself returns disarms it first.
struct CancelOnDisconnect {
    armed: Option<(CancellationToken, Arc<Metrics>)>,
    result: String,
}

impl CancelOnDisconnect {
    fn disarm(&mut self) {
        self.armed = None;
    }
}

impl Drop for CancelOnDisconnect {
    fn drop(&mut self) {
        if let Some((token, metrics)) = self.armed.take() {
            token.cancel();
            metrics.count_client_disconnect();
            tracing::info!(result = %self.result, "the client disconnected before its dance was ready; generation canceled");
        }
    }
}

/// `If-None-Match: *`: "answer 304 if you have any representation". Only a stored result has
/// one, so the 304 waits until the store says it does.
fn asks_for_any(headers: &HeaderMap) -> bool {
    headers
        .get_all(header::IF_NONE_MATCH)
        .iter()
        .filter_map(|v| v.to_str().ok())
        .any(|value| value.split(',').any(|tag| tag.trim() == "*"))
}

pub async fn create_dance(
    State(state): State<AppState>,
    query: GenerationQuery,
    headers: HeaderMap,
    mut upload: Upload,
) -> Result<Response, ApiError> {
    let spec = OutputSpec::choose(&query.output, &headers, "json")?;
    let mut options = query.options;
    let cap = state.limits.max_sync_audio_s;
    match options.duration_s {
        Some(requested) if requested > cap => {
            return Err(GenerateError::InvalidParameter {
                name: "duration_s",
                message: format!("synchronous requests generate at most {cap} s; use POST /v1/jobs for longer"),
            }
            .into())
        }
        Some(_) => {}
        None => options.duration_s = Some(cap),
    }
    let characters = characters::read(std::mem::take(&mut upload.characters), &spec).await?;
    let motion = generation::read_motion(&state, upload.lead.take(), upload.prefix.take()).await?;
    let prepared = generation::prepare(&state, &upload.audio, options, &motion)?;
    let any = asks_for_any(&headers);
    if let Some(characters) = characters {
        // The dance (cached as usual), then the characters, which are not.
        let dance = match results::load(&state, &prepared.key).await? {
            Some(dance) => dance,
            None => generate(&state, upload, motion, &prepared).await?,
        };
        return characters::response(dance, characters, &prepared.key).await;
    }
    // A named entity tag is our content address: the client can only have it from us.
    if !any && results::client_has(&headers, &prepared.key, &spec) {
        return Ok(results::not_modified(&prepared.key, &spec));
    }
    if let Some(dance) = results::load(&state, &prepared.key).await? {
        if any {
            return Ok(results::not_modified(&prepared.key, &spec));
        }
        state.metrics.count_cache_hit();
        return results::dance_response(&state, &dance, &prepared.key, &spec, true);
    }
    let dance = generate(&state, upload, motion, &prepared).await?;
    results::dance_response(&state, &dance, &prepared.key, &spec, false)
}

/// Generates (and stores) the dance while the client waits, canceled if it disconnects.
async fn generate(
    state: &AppState,
    mut upload: Upload,
    motion: duodance_engine::GivenMotion,
    prepared: &generation::Prepared,
) -> Result<duodance_motion::Dance, ApiError> {
    // A result that could not be stored would be generated for nothing (and a sync dance is
    // always stored): refused before the generation while the store takes no writes.
    state.store_health.check_without_waiting(&*state.store).await.map_err(ApiError::StoreUnwritable)?;
    let cancel = CancellationToken::new();
    let audio = Vec::from(std::mem::take(&mut upload.audio));
    let submitted = generation::submit(state, audio, motion, prepared, Arc::new(|_| {}), cancel.clone())?;
    let mut on_disconnect = CancelOnDisconnect {
        armed: Some((cancel.clone(), state.metrics.clone())),
        result: prepared.key.as_str().to_owned(),
    };
    // The engine's queue now bounds this upload; its slot can take the next one.
    drop(upload);
    let timeout = state.limits.request_timeout;
    let outcome = tokio::time::timeout(timeout, generation::finish(state, prepared, submitted)).await;
    on_disconnect.disarm();
    match outcome {
        Ok(outcome) => outcome,
        Err(_elapsed) => {
            cancel.cancel();
            Err(ApiError::Timeout { limit_s: timeout.as_secs() })
        }
    }
}
