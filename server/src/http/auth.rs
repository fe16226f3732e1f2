//! Optional bearer-token authentication of `/v1/*` (`--api-keys`).

use axum::extract::{Request, State};
use axum::http::header;
use axum::middleware::Next;
use axum::response::Response;

use super::problem::ApiError;
use super::state::{digest, AppState};

/// Route layer of the API routes: passes everything when no key is configured.
pub async fn require_bearer(State(state): State<AppState>, request: Request, next: Next) -> Result<Response, ApiError> {
    let accepted = &state.limits.api_key_digests;
    if accepted.is_empty() {
        return Ok(next.run(request).await);
    }
    let token = request
        .headers()
        .get(header::AUTHORIZATION)
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.split_once(' '))
        .filter(|(scheme, _)| scheme.eq_ignore_ascii_case("bearer"))
        .map(|(_, token)| token.trim());
    match token {
        Some(token) if accepted.contains(&digest(token)) => Ok(next.run(request).await),
        _ => Err(ApiError::Unauthorized),
    }
}
