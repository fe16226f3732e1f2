//! Structured logs on stderr (tracing). `RUST_LOG` filters (default `info`); `--log-format json`
//! writes one JSON object per line for log collectors. Every request's span carries its
//! `request_id` (the `x-request-id` header echoed to the client).

use tracing_subscriber::EnvFilter;

use crate::config::LogFormat;

/// Installs the global subscriber; a second call (e.g. tests) leaves the first in place.
pub fn init(format: LogFormat) {
    let filter = EnvFilter::try_from_default_env().unwrap_or_else(|_| EnvFilter::new("info"));
    let builder = tracing_subscriber::fmt().with_env_filter(filter).with_writer(std::io::stderr);
    let installed = match format {
        LogFormat::Text => builder.try_init(),
        LogFormat::Json => builder.json().with_current_span(true).try_init(),
    };
    // Err only when a subscriber exists already, which is fine.
    drop(installed);
}
