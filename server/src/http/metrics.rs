//! Prometheus metrics (`GET /metrics`, text exposition format): requests by route and status,
//! latency per route and per pipeline stage, queue depth and generations in flight.

use std::sync::Mutex;
use std::time::{Duration, Instant};

use axum::extract::{MatchedPath, Request, State};
use axum::http::{header, HeaderValue};
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};
use prometheus_client::encoding::text::encode;
use prometheus_client::encoding::EncodeLabelSet;
use prometheus_client::metrics::counter::Counter;
use prometheus_client::metrics::family::Family;
use prometheus_client::metrics::gauge::Gauge;
use prometheus_client::metrics::histogram::{exponential_buckets, Histogram};
use prometheus_client::registry::Registry;

use super::state::AppState;

#[derive(Debug, Clone, Hash, PartialEq, Eq, EncodeLabelSet)]
struct RequestLabels {
    method: String,
    /// The route template (`/v1/jobs/{id}`), never the raw path, so ids do not explode the series.
    route: String,
    status: u16,
}

#[derive(Debug, Clone, Hash, PartialEq, Eq, EncodeLabelSet)]
struct RouteLabels {
    route: String,
}

/// A pipeline stage whose duration is observed.
#[derive(Debug, Clone, Copy, Hash, PartialEq, Eq)]
pub enum Stage {
    /// Submission → features ready: waiting for a worker, decoding, features.
    QueueAndFeatures,
    /// Features ready → last denoising step.
    Denoise,
    /// Last denoising step → dance returned (motion decode).
    MotionDecode,
    /// Dance → response bytes (JSON/glTF/BVH encoding).
    Encode,
    /// Reading or writing the result store.
    Store,
}

impl Stage {
    fn name(self) -> &'static str {
        match self {
            Stage::QueueAndFeatures => "queue_and_features",
            Stage::Denoise => "denoise",
            Stage::MotionDecode => "motion_decode",
            Stage::Encode => "encode",
            Stage::Store => "store",
        }
    }
}

#[derive(Debug, Clone, Hash, PartialEq, Eq, EncodeLabelSet)]
struct StageLabels {
    stage: String,
}

#[derive(Debug, Clone, Hash, PartialEq, Eq, EncodeLabelSet)]
struct OutcomeLabels {
    outcome: String,
}

type HistogramFamily<L> = Family<L, Histogram, fn() -> Histogram>;

/// Every metric of the service. Cheap to update from any thread (atomics).
pub struct Metrics {
    /// Written only at scrape time; a `Mutex` because `Registry` is not `Sync`.
    registry: Mutex<Registry>,
    requests: Family<RequestLabels, Counter>,
    request_seconds: HistogramFamily<RouteLabels>,
    stage_seconds: HistogramFamily<StageLabels>,
    generations: Family<OutcomeLabels, Counter>,
    cache_hits: Counter,
    slow_uploads: Counter,
    client_disconnects: Counter,
    refused_connections: Counter,
    queue_depth: Gauge,
    in_flight: Gauge,
    active_jobs: Gauge,
}

fn latency_histogram() -> Histogram {
    // 5 ms … ~164 s: from a cached JSON answer to a long song on one core.
    Histogram::new(exponential_buckets(0.005, 2.0, 16))
}

impl Metrics {
    pub fn new() -> Self {
        let mut registry = Registry::with_prefix("duodance");
        let requests = Family::<RequestLabels, Counter>::default();
        let request_seconds = HistogramFamily::<RouteLabels>::new_with_constructor(latency_histogram);
        let stage_seconds = HistogramFamily::<StageLabels>::new_with_constructor(latency_histogram);
        let generations = Family::<OutcomeLabels, Counter>::default();
        let cache_hits = Counter::default();
        let slow_uploads = Counter::default();
        let client_disconnects = Counter::default();
        let refused_connections = Counter::default();
        let queue_depth = Gauge::default();
        let in_flight = Gauge::default();
        let active_jobs = Gauge::default();
        registry.register("http_requests", "HTTP requests answered", requests.clone());
        registry.register("http_request_duration_seconds", "HTTP request latency", request_seconds.clone());
        registry.register("stage_duration_seconds", "Duration of each pipeline stage", stage_seconds.clone());
        registry.register("generations", "Generations finished, by outcome (ok or error code)", generations.clone());
        registry.register("result_cache_hits", "Requests answered from the result store", cache_hits.clone());
        registry.register(
            "slow_uploads_cut",
            "Uploads cut off with 408 for arriving below the minimum rate",
            slow_uploads.clone(),
        );
        registry.register(
            "client_disconnects",
            "Synchronous requests whose client left before the dance was ready (generation canceled)",
            client_disconnects.clone(),
        );
        registry.register(
            "connections_refused",
            "Connections closed at accept: their address already held the most allowed",
            refused_connections.clone(),
        );
        registry.register("queue_depth", "Generations waiting for a worker", queue_depth.clone());
        registry.register("in_flight", "Generations running on workers", in_flight.clone());
        registry.register("active_jobs", "Jobs queued or running on this replica", active_jobs.clone());
        Self {
            registry: Mutex::new(registry),
            requests,
            request_seconds,
            stage_seconds,
            generations,
            cache_hits,
            slow_uploads,
            client_disconnects,
            refused_connections,
            queue_depth,
            in_flight,
            active_jobs,
        }
    }

    pub fn observe_stage(&self, stage: Stage, elapsed: Duration) {
        self.stage_seconds.get_or_create(&StageLabels { stage: stage.name().into() }).observe(elapsed.as_secs_f64());
    }

    /// `outcome`: `ok` or the error code.
    pub fn count_generation(&self, outcome: &str) {
        self.generations.get_or_create(&OutcomeLabels { outcome: outcome.into() }).inc();
    }

    pub fn count_cache_hit(&self) {
        self.cache_hits.inc();
    }

    pub fn count_slow_upload(&self) {
        self.slow_uploads.inc();
    }

    pub fn count_client_disconnect(&self) {
        self.client_disconnects.inc();
    }

    pub fn count_refused_connection(&self) {
        self.refused_connections.inc();
    }

    /// The text exposition, with the engine gauges sampled now.
    fn render(&self, queue_depth: usize, in_flight: usize, active_jobs: usize) -> String {
        self.queue_depth.set(queue_depth as i64);
        self.in_flight.set(in_flight as i64);
        self.active_jobs.set(active_jobs as i64);
        let mut text = String::new();
        let registry = self.registry.lock().unwrap_or_else(|poisoned| poisoned.into_inner());
        encode(&mut text, &registry).expect("writing to a String cannot fail");
        text
    }
}

impl Default for Metrics {
    fn default() -> Self {
        Self::new()
    }
}

/// Times consecutive stages: each [`lap`](Self::lap) is the time since the previous one.
pub struct StageClock {
    started: Mutex<Instant>,
}

impl StageClock {
    pub fn start() -> Self {
        Self { started: Mutex::new(Instant::now()) }
    }

    /// Time since the start or the previous lap, and restart the clock.
    pub fn lap(&self) -> Duration {
        let mut started = self.started.lock().unwrap_or_else(|poisoned| poisoned.into_inner());
        let now = Instant::now();
        let elapsed = now - *started;
        *started = now;
        elapsed
    }
}

/// Middleware (a route layer, so the matched route template is known): counts and times requests.
pub async fn track_requests(State(state): State<AppState>, request: Request, next: Next) -> Response {
    let route =
        request.extensions().get::<MatchedPath>().map(|p| p.as_str().to_owned()).unwrap_or_else(|| "unmatched".into());
    let method = request.method().to_string();
    let started = Instant::now();
    let response = next.run(request).await;
    let metrics = &state.metrics;
    metrics
        .requests
        .get_or_create(&RequestLabels { method, route: route.clone(), status: response.status().as_u16() })
        .inc();
    metrics.request_seconds.get_or_create(&RouteLabels { route }).observe(started.elapsed().as_secs_f64());
    response
}

/// `GET /metrics`.
pub async fn metrics_endpoint(State(state): State<AppState>) -> impl IntoResponse {
    let text = state.metrics.render(state.service.queue_depth(), state.service.in_flight(), state.jobs.active_count());
    ([(header::CONTENT_TYPE, HeaderValue::from_static("text/plain; version=0.0.4; charset=utf-8"))], text)
}
