//! The service's whole configuration: one clap struct, every field settable as `--flag` or as the
//! environment variable `DUODANCE_…`, so a container is configured the same way as a shell.
//!
//! Each doc comment says what the knob costs or protects; `duodance serve --help` prints them.

use std::net::SocketAddr;
use std::path::PathBuf;
use std::time::Duration;

use duodance_audio::{ChildDecoder, Decoder};

use duodance_engine::EngineConfig;

/// Configuration of `duodance serve`.
#[derive(Debug, Clone, clap::Args)]
pub struct ServeConfig {
    /// Address to listen on. Use 0.0.0.0:8080 in a container; port 0 picks a free port.
    #[arg(long, env = "DUODANCE_LISTEN", default_value = "127.0.0.1:8080")]
    pub listen: SocketAddr,

    /// Directory with one sub-directory per model (manifest.json, audio_context.onnx, denoiser.onnx, skeleton.json).
    #[arg(long, env = "DUODANCE_MODELS_DIR", default_value = "server/models")]
    pub models_dir: PathBuf,

    /// Model used when a request names none; unset = the manifest marked default, else the only one.
    #[arg(long, env = "DUODANCE_DEFAULT_MODEL")]
    pub default_model: Option<String>,

    /// Worker threads running generations. Each holds one generation's tensors and keeps about one
    /// core busy: more workers than cores raises latency for everyone without adding throughput.
    #[arg(long, env = "DUODANCE_WORKERS", default_value_t = 1)]
    pub workers: usize,

    /// Generations allowed to wait for a worker. Beyond it requests are refused at once with 503 +
    /// Retry-After instead of waiting: a low value refuses clients sooner, a high value makes them
    /// wait longer (each waiting upload is also held in memory).
    #[arg(long, env = "DUODANCE_QUEUE_CAPACITY", default_value_t = 8)]
    pub queue_capacity: usize,

    /// ONNX Runtime intra-op threads per worker; workers × this should not exceed the cores. When it
    /// fits them and is > 1, the threads spin between operators instead of sleeping: about 17%
    /// faster on two cores, at the price of cores kept busy during a generation.
    #[arg(long, env = "DUODANCE_INTRA_OP_THREADS", default_value_t = 1)]
    pub intra_op_threads: usize,

    /// Longest decoded audio accepted by jobs, seconds; longer uploads get `too_long` (422).
    /// Generation time grows linearly with it (one 5 s window per 2.5 s of music).
    #[arg(long, env = "DUODANCE_MAX_AUDIO_S", default_value_t = 600.0)]
    pub max_audio_s: f32,

    /// Longest clip `POST /v1/dances` generates while the client waits, seconds. Longer songs are
    /// cut to this length (with a warning in the dance); use `/v1/jobs` for whole songs.
    #[arg(long, env = "DUODANCE_MAX_SYNC_AUDIO_S", default_value_t = 30.0)]
    pub max_sync_audio_s: f32,

    /// Largest accepted audio upload, bytes; larger bodies get 413 before they are read into
    /// memory. Peak memory is roughly (workers + queue capacity) × this (plus the dance documents).
    #[arg(long, env = "DUODANCE_MAX_BODY_BYTES", default_value_t = 64 * 1024 * 1024)]
    pub max_body_bytes: usize,

    /// Largest dance document in each multipart part `lead` and `prefix`, bytes (413 beyond).
    /// The JSON export takes about 2.3–2.8 KB per frame, so the default holds a 10-minute dance
    /// (18,000 frames, 42–50 MB). A multipart body may be as large as both limits together.
    /// While uploads are read, memory stays within idle + max-concurrent-uploads × (3 ×
    /// max-body-bytes + 7 × this), whatever the documents hold.
    #[arg(long, env = "DUODANCE_MAX_MOTION_BYTES", default_value_t = 48 * 1024 * 1024)]
    pub max_motion_bytes: usize,

    /// Uploads received at the same time (bodies being read or waiting to enter the queue).
    /// More are refused with 503 once their body passes 64 KiB, before the rest is read, which
    /// bounds memory under load (smaller bodies take a slot once they have arrived).
    #[arg(long, env = "DUODANCE_MAX_CONCURRENT_UPLOADS", default_value_t = 16)]
    pub max_concurrent_uploads: usize,

    /// Longest a synchronous request may wait for its generation (queue and denoising), seconds;
    /// past it the work is canceled and the client gets 504 `timeout`.
    #[arg(long, env = "DUODANCE_REQUEST_TIMEOUT_S", default_value_t = 120)]
    pub request_timeout_s: u64,

    /// Directory where finished results and job records persist across restarts (created if
    /// missing). It grows with every distinct request: prune it externally if needed.
    #[arg(long, env = "DUODANCE_DATA_DIR", default_value = "data")]
    pub data_dir: PathBuf,

    /// Keep results and job records in a bucket instead of --data-dir: `s3://BUCKET[/PREFIX]`.
    /// Every replica given the same URL answers for every job. Credentials, region and endpoint
    /// come from the standard AWS_* variables (AWS_ENDPOINT_URL and AWS_ALLOW_HTTP=true for a
    /// non-AWS server); see server/src/store/s3.rs.
    #[arg(long, env = "DUODANCE_STORE_URL")]
    pub store_url: Option<String>,

    /// This replica's name among the replicas sharing one store, written as the owner of its jobs.
    /// Keep it stable across restarts (e.g. a StatefulSet pod name) and unique per replica: a
    /// restarted replica then reports its interrupted jobs as failed at once, while jobs of a
    /// replica under another name are failed only after 60 s without its heartbeat. Two live
    /// replicas with one name would fail each other's jobs at start. Unset = `HOSTNAME:PORT`
    /// (a random suffix when the port is 0).
    #[arg(long, env = "DUODANCE_INSTANCE_ID")]
    pub instance_id: Option<String>,

    /// Longest the body of one upload may take to arrive, seconds; a slower client gets 408
    /// `upload_timeout` and frees its upload slot. Too low refuses clients on slow links (a 64 MiB
    /// upload in 120 s needs about 0.5 MB/s); too high lets stalled clients hold upload slots.
    #[arg(long, env = "DUODANCE_UPLOAD_TIMEOUT_S", default_value_t = 120)]
    pub upload_timeout_s: u64,

    /// Slowest average rate an upload's body may arrive at, bytes/s, once --upload-rate-grace-s
    /// have passed; a slower upload gets 408 `upload_timeout` and frees its slot. While every slot
    /// is taken, an upload already below this rate for over a second gives its slot to a new one.
    /// The default (8 KiB/s, 64 kbit/s) refuses only links slower than early mobile data; 0 = off.
    #[arg(long, env = "DUODANCE_MIN_UPLOAD_BYTES_PER_S", default_value_t = 8 * 1024)]
    pub min_upload_bytes_per_s: u64,

    /// How long an upload may arrive below --min-upload-bytes-per-s before it is cut off, seconds:
    /// room for a slow start, and the longest a trickling client holds a slot.
    #[arg(long, env = "DUODANCE_UPLOAD_RATE_GRACE_S", default_value_t = 5)]
    pub upload_rate_grace_s: u64,

    /// Upload slots (of --max-concurrent-uploads) one client address may hold at once; more from
    /// it get 503 `overloaded`, so one host cannot take every slot. Behind a reverse proxy every
    /// client has the proxy's address: raise it there, or 0 = no per-address cap.
    #[arg(long, env = "DUODANCE_MAX_UPLOADS_PER_IP", default_value_t = 8)]
    pub max_uploads_per_ip: usize,

    /// Open connections one client address may hold; further ones are closed as soon as they are
    /// accepted. Each costs a socket and a task; behind a reverse proxy raise it, or 0 = no cap.
    #[arg(long, env = "DUODANCE_MAX_CONNECTIONS_PER_IP", default_value_t = 128)]
    pub max_connections_per_ip: usize,

    /// Longest a client may take to send a request's headers, and an idle keep-alive connection
    /// may wait for its next request, seconds; then the connection is closed. Bounds how long
    /// connections that never send a request hold sockets.
    #[arg(long, env = "DUODANCE_HEADER_READ_TIMEOUT_S", default_value_t = 10, value_parser = clap::value_parser!(u64).range(1..))]
    pub header_read_timeout_s: u64,

    /// Bearer tokens accepted on `/v1/*` (comma-separated). Empty = no authentication.
    /// `/healthz`, `/readyz` and `/metrics` stay open so probes and scrapers need no secret.
    #[arg(long, env = "DUODANCE_API_KEYS", value_delimiter = ',', hide_env_values = true)]
    pub api_keys: Vec<String>,

    /// After SIGTERM, how long running work may finish before it is canceled, seconds. Jobs still
    /// running then are recorded as failed and retryable. Keep it below the orchestrator's grace
    /// period (Kubernetes: 30 s by default).
    #[arg(long, env = "DUODANCE_SHUTDOWN_GRACE_S", default_value_t = 20)]
    pub shutdown_grace_s: u64,

    /// Log format: `text` for people, `json` for log collectors.
    #[arg(long, env = "DUODANCE_LOG_FORMAT", value_enum, default_value_t = LogFormat::Text)]
    pub log_format: LogFormat,
}

/// How log lines are written to stderr.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum LogFormat {
    Text,
    Json,
}

/// Longest one upload may take to decode before its child is killed and the upload refused (a
/// 10-minute MP3 decodes in about 3 s on one core).
pub const DECODE_TIMEOUT: Duration = Duration::from_secs(60);

impl ServeConfig {
    /// The engine's part of the configuration. Uploads are decoded in child processes of this
    /// very binary (`duodance decode-worker`), each bounded in memory by its upload's size.
    pub fn engine_config(&self) -> std::io::Result<EngineConfig> {
        let decoder = ChildDecoder::current_exe(&[crate::cli::decode_worker::COMMAND], DECODE_TIMEOUT)?;
        Ok(EngineConfig {
            models_dir: self.models_dir.clone(),
            default_model: self.default_model.clone(),
            workers: self.workers,
            queue_capacity: self.queue_capacity,
            intra_op_threads: self.intra_op_threads,
            max_audio_s: self.max_audio_s,
            single_model: false,
            decoder: Decoder::Child(decoder),
        })
    }

    pub fn request_timeout(&self) -> Duration {
        Duration::from_secs(self.request_timeout_s)
    }

    pub fn upload_timeout(&self) -> Duration {
        Duration::from_secs(self.upload_timeout_s)
    }

    pub fn upload_rate_grace(&self) -> Duration {
        Duration::from_secs(self.upload_rate_grace_s)
    }

    pub fn header_read_timeout(&self) -> Duration {
        Duration::from_secs(self.header_read_timeout_s)
    }

    /// `--instance-id`, or `HOSTNAME:PORT` of this machine and the listen port.
    pub fn instance_id(&self) -> String {
        if let Some(id) = self.instance_id.as_ref().filter(|id| !id.is_empty()) {
            return id.clone();
        }
        let host = std::env::var("HOSTNAME")
            .ok()
            .or_else(|| std::fs::read_to_string("/proc/sys/kernel/hostname").ok())
            .map(|h| h.trim().to_owned())
            .filter(|h| !h.is_empty())
            .unwrap_or_else(|| "localhost".into());
        match self.listen.port() {
            // A free port is picked at random: no later run can be told apart by it.
            0 => format!("{host}:0-{}", uuid::Uuid::new_v4().simple()),
            port => format!("{host}:{port}"),
        }
    }

    pub fn shutdown_grace(&self) -> Duration {
        Duration::from_secs(self.shutdown_grace_s)
    }
}
