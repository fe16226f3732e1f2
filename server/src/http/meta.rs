//! Service metadata: the models served, liveness and readiness.

use axum::extract::State;
use axum::Json;
use serde_json::{json, Value};

use super::problem::ApiError;
use super::state::AppState;

/// `GET /v1/models`.
pub async fn list_models(State(state): State<AppState>) -> Json<Value> {
    Json(json!({ "models": state.service.models() }))
}

/// `GET /healthz`: the process answers (liveness; restart it if this fails).
pub async fn healthz() -> Json<Value> {
    Json(json!({ "status": "ok" }))
}

/// `GET /readyz`: a model is loaded, the store takes writes (probed at most once per
/// `STORE_PROBE_INTERVAL`, so a freed disk is ready again without a restart) and the service is
/// not shutting down (send it traffic).
pub async fn readyz(State(state): State<AppState>) -> Result<Json<Value>, ApiError> {
    if state.shutdown.is_cancelled() {
        return Err(ApiError::NotReady("shutting down".into()));
    }
    let models = state.service.models().len();
    if models == 0 {
        return Err(ApiError::NotReady("no model is loaded".into()));
    }
    if let Err(why) = state.store_health.check(&*state.store).await {
        tracing::warn!(error = %why, "not ready: the store takes no writes");
        return Err(ApiError::NotReady("the result store takes no writes (full, read-only or unreachable)".into()));
    }
    Ok(Json(json!({ "status": "ready", "models": models, "queue_depth": state.service.queue_depth() })))
}

/// Fallback of unknown paths.
pub async fn not_found() -> ApiError {
    ApiError::NotFound("this path".into())
}

/// Fallback of known paths with an unsupported method.
pub async fn method_not_allowed() -> ApiError {
    ApiError::MethodNotAllowed
}
