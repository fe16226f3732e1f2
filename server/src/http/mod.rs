//! The HTTP service (`duodance serve`): axum routes over the generation engine.
//!
//! # Layout
//! - [`run`] / [`serve`]: bind, serve until the shutdown future resolves, drain, stop.
//! - [`router`]: every route and layer; `openapi.yaml` at the repository root is its contract.
//! - `dances` (synchronous), `jobs/` (asynchronous, SSE), `meta` (models, health).
//! - `extract` (upload and query parsing), `output` (formats), `results` (content addressing,
//!   ETags), `generation` (the flow both endpoints share).
//! - `problem`: errors as problem+json, the one code → status mapping.
//! - `connections` (the accept loop: header timeout, connections per address), `admission`
//!   (upload slots, per address and by data rate).
//! - `auth`, `metrics`; `service`: the [`DanceService`] seam the engine implements.

mod admission;
mod auth;
mod characters;
mod connections;
mod dances;
mod extract;
mod generation;
pub mod jobs;
mod meta;
pub mod metrics;
pub mod output;
pub mod problem;
pub mod results;
pub mod service;
pub mod state;
mod web;

use std::future::Future;
use std::sync::Arc;
use std::time::Duration;

use anyhow::Context;
use axum::extract::{DefaultBodyLimit, Request};
use axum::middleware::from_fn_with_state;
use axum::response::IntoResponse;
use axum::routing::{get, post};
use axum::Router;
use tokio::net::TcpListener;
use tower_http::catch_panic::CatchPanicLayer;
use tower_http::request_id::{MakeRequestUuid, PropagateRequestIdLayer, SetRequestIdLayer};
use tower_http::trace::{DefaultOnResponse, TraceLayer};
use tower_http::LatencyUnit;

use crate::config::ServeConfig;
use crate::store::{LocalDirStore, S3Store, Store};
pub use service::{DanceService, SubmittedDance};
pub use state::AppState;

/// Every route of the service, with its layers.
pub fn router(state: AppState) -> Router {
    let api = Router::new()
        .route("/v1/dances", post(dances::create_dance))
        .route("/v1/jobs", post(jobs::routes::create_job))
        .route("/v1/jobs/{id}", get(jobs::routes::get_job).delete(jobs::routes::cancel_job))
        .route("/v1/jobs/{id}/events", get(jobs::routes::job_events))
        .route("/v1/jobs/{id}/result", get(jobs::routes::job_result))
        .route("/v1/models", get(meta::list_models))
        .route_layer(from_fn_with_state(state.clone(), auth::require_bearer));
    let operations = Router::new()
        .route("/healthz", get(meta::healthz))
        .route("/readyz", get(meta::readyz))
        .route("/metrics", get(metrics::metrics_endpoint));
    api.merge(operations)
        .merge(web::router())
        .route_layer(from_fn_with_state(state.clone(), metrics::track_requests))
        .fallback(meta::not_found)
        .method_not_allowed_fallback(meta::method_not_allowed)
        .layer(DefaultBodyLimit::max(state.limits.max_request_bytes() + extract::MULTIPART_OVERHEAD_BYTES))
        .layer(CatchPanicLayer::custom(|_| problem::ApiError::Internal("a handler panicked".into()).into_response()))
        .layer(PropagateRequestIdLayer::x_request_id())
        .layer(
            TraceLayer::new_for_http()
                .make_span_with(|request: &Request| {
                    let request_id = request.headers().get("x-request-id").and_then(|v| v.to_str().ok()).unwrap_or("");
                    tracing::info_span!("request", method = %request.method(), path = %request.uri().path(), request_id)
                })
                .on_response(DefaultOnResponse::new().level(tracing::Level::INFO).latency_unit(LatencyUnit::Millis)),
        )
        .layer(SetRequestIdLayer::x_request_id(MakeRequestUuid))
        .with_state(state)
}

/// Starts the engine and the store from `config`, then [`serve`]s.
pub async fn run(
    config: ServeConfig,
    listener: TcpListener,
    shutdown: impl Future<Output = ()> + Send + 'static,
) -> anyhow::Result<()> {
    let service = service::start_engine(&config).await?;
    let store: Arc<dyn Store> = match &config.store_url {
        Some(url) => Arc::new(S3Store::open(url).await?),
        None => Arc::new(
            LocalDirStore::open(&config.data_dir)
                .await
                .with_context(|| format!("opening the data directory {}", config.data_dir.display()))?,
        ),
    };
    serve(AppState::new(&config, service, store), listener, config.shutdown_grace(), shutdown).await
}

/// Serves `state` on `listener` until `shutdown` resolves; then stops accepting, lets open
/// requests and live jobs finish for up to `grace`, and records the jobs still running as
/// interrupted (failed, retryable). Meanwhile live jobs' progress and heartbeats go to the store
/// (`JobRegistry::sync_to_store`) for the other replicas.
pub async fn serve(
    state: AppState,
    listener: TcpListener,
    grace: Duration,
    shutdown: impl Future<Output = ()> + Send + 'static,
) -> anyhow::Result<()> {
    let interrupted = state.jobs.recover_interrupted().await.context("recovering job records")?;
    if interrupted > 0 {
        tracing::warn!(interrupted, "pending jobs without a live owner (stopped replica) are now failed (retryable)");
    }
    let stopping = state.shutdown.clone();
    tokio::spawn(state.jobs.clone().sync_to_store(stopping.clone()));
    tokio::spawn({
        let stopping = stopping.clone();
        async move {
            shutdown.await;
            tracing::info!("shutdown requested");
            stopping.cancel();
        }
    });
    tracing::info!(address = %listener.local_addr()?, "listening");
    let limits = connections::ConnectionLimits {
        header_read_timeout: state.limits.header_read_timeout,
        max_per_ip: state.limits.max_connections_per_ip,
    };
    let server = connections::serve(listener, router(state.clone()), limits, state.metrics.clone(), stopping.clone());
    let open_requests = async {
        tokio::select! {
            () = server => Ok(()),
            () = async { stopping.cancelled().await; tokio::time::sleep(grace).await } => {
                tracing::warn!(grace_s = grace.as_secs(), "requests still open after the grace period are dropped");
                Ok(())
            }
        }
    };
    let live_jobs = async {
        stopping.cancelled().await;
        state.jobs.drain(grace).await;
    };
    let (served, ()) = tokio::join!(open_requests, live_jobs);
    tracing::info!("stopped");
    served
}
