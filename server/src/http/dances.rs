//! `POST /v1/dances`: generate while the client waits (clips up to `--max-sync-audio-s`).

use std::sync::Arc;

use axum::extract::State;
use axum::http::HeaderMap;
use axum::response::Response;

use super::extract::{ApiQuery, GenerationQuery, Upload};
use super::generation;
use super::output::OutputSpec;
use super::problem::ApiError;
use super::results;
use super::state::AppState;
use crate::pipeline::{CancelToken, GenerateError};

/// Cancels the generation when dropped while armed. The handler's future is dropped when the
/// client disconnects, so a vanished client frees its worker at the next denoising step.
struct CancelOnDrop(Option<CancelToken>);

impl CancelOnDrop {
    fn disarm(mut self) {
        self.0 = None;
    }
}

impl Drop for CancelOnDrop {
    fn drop(&mut self) {
        if let Some(token) = &self.0 {
            token.cancel();
        }
    }
}

pub async fn create_dance(
    State(state): State<AppState>,
    ApiQuery(query): ApiQuery<GenerationQuery>,
    headers: HeaderMap,
    mut upload: Upload,
) -> Result<Response, ApiError> {
    let spec = OutputSpec::choose(query.format.as_deref(), query.dancer.as_deref(), query.in_place, &headers, "json")?;
    let mut options = query.options()?;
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
    let motion = generation::read_motion(&state, upload.lead.take(), upload.prefix.take()).await?;
    let prepared = generation::prepare(&state, &upload.audio, options, &motion)?;
    if results::client_has(&headers, &prepared.key, &spec) {
        return Ok(results::not_modified(&prepared.key, &spec));
    }
    if let Some(dance) = results::load(&state, &prepared.key).await? {
        state.metrics.count_cache_hit();
        return results::dance_response(&state, &dance, &prepared.key, &spec, true);
    }
    let cancel = CancelToken::new();
    let cancel_on_disconnect = CancelOnDrop(Some(cancel.clone()));
    let audio = Vec::from(std::mem::take(&mut upload.audio));
    let submitted = generation::submit(&state, audio, motion, &prepared, Arc::new(|_| {}), cancel.clone())?;
    // The engine's queue now bounds this upload; its slot can take the next one.
    drop(upload);
    let timeout = state.limits.request_timeout;
    let dance = match tokio::time::timeout(timeout, generation::finish(&state, &prepared, submitted)).await {
        Ok(outcome) => outcome?,
        Err(_elapsed) => return Err(ApiError::Timeout { limit_s: timeout.as_secs() }),
    };
    cancel_on_disconnect.disarm();
    results::dance_response(&state, &dance, &prepared.key, &spec, false)
}
