//! The HTTP/1.1 accept loop. `axum::serve` offers no header read timeout and no per-address
//! limit, so connections that never finish their headers would stay open for as long as their
//! clients like; here each connection gets both, and graceful shutdown as `axum::serve` does it.
//!
//! It also answers hyper's own refusals of an oversized request head (414, 431), which hyper
//! sends as bare status lines before any route runs, as problem+json like every other error.

use std::collections::HashMap;
use std::io;
use std::net::IpAddr;
use std::pin::{pin, Pin};
use std::sync::{Arc, Mutex};
use std::task::{ready, Context, Poll};
use std::time::Duration;

use axum::extract::ConnectInfo;
use axum::response::IntoResponse;
use axum::Router;
use hyper::body::Incoming;
use hyper_util::rt::{TokioIo, TokioTimer};
use hyper_util::service::TowerToHyperService;
use tokio::io::{AsyncRead, AsyncWrite, ReadBuf};
use tokio::net::{TcpListener, TcpStream};
use tokio_util::sync::CancellationToken;
use tower::ServiceExt;

use super::metrics::Metrics;
use super::problem::ApiError;

/// Longest request target hyper parses, bytes (its `MAX_URI_LEN`); longer ones get 414.
const MAX_URI_BYTES: usize = u16::MAX as usize - 1;

/// How long to pause accepting after an accept error such as "too many open files": the error
/// would otherwise repeat at once in a busy loop, and a second lets connections close.
const ACCEPT_ERROR_PAUSE: Duration = Duration::from_secs(1);

/// Per-connection limits.
pub struct ConnectionLimits {
    pub header_read_timeout: Duration,
    /// Open connections per client address; 0 = no cap.
    pub max_per_ip: usize,
}

/// Serves `app` on `listener` until `stopping` is cancelled, then lets open connections finish
/// their current request and waits for all of them to close.
pub async fn serve(
    listener: TcpListener,
    app: Router,
    limits: ConnectionLimits,
    metrics: Arc<Metrics>,
    stopping: CancellationToken,
) {
    let rewrites = Arc::new(HeadErrorResponses::render().await);
    let per_ip = Arc::new(PerAddress { max: limits.max_per_ip, open: Mutex::new(HashMap::new()) });
    let mut http = hyper::server::conn::http1::Builder::new();
    http.timer(TokioTimer::new()).header_read_timeout(limits.header_read_timeout);
    // Dropped by each connection task when it ends: `closed()` below waits for all of them.
    let (all_closed, connection_open) = tokio::sync::watch::channel(());
    loop {
        let (stream, peer) = tokio::select! {
            accepted = listener.accept() => match accepted {
                Ok(accepted) => accepted,
                Err(e) => {
                    if !is_connection_error(&e) {
                        tracing::error!(error = %e, "accepting a connection failed; pausing");
                        tokio::time::sleep(ACCEPT_ERROR_PAUSE).await;
                    }
                    continue;
                }
            },
            () = stopping.cancelled() => break,
        };
        let Some(counted) = per_ip.open(peer.ip().to_canonical()) else {
            metrics.count_refused_connection();
            tracing::debug!(client = %peer, "connection refused: its address holds the most connections allowed");
            continue;
        };
        let service = app.clone().map_request(move |mut request: axum::http::Request<Incoming>| {
            request.extensions_mut().insert(ConnectInfo(peer));
            request
        });
        let io = TokioIo::new(ProblemHeadErrors { inner: stream, rewrites: rewrites.clone(), pending: None });
        let connection = http.serve_connection(io, TowerToHyperService::new(service));
        let stopping = stopping.clone();
        let connection_open = connection_open.clone();
        tokio::spawn(async move {
            let mut connection = pin!(connection);
            let mut asked_to_stop = false;
            loop {
                tokio::select! {
                    outcome = connection.as_mut() => {
                        if let Err(e) = outcome {
                            tracing::debug!(client = %peer, error = %e, "connection ended with an error");
                        }
                        break;
                    }
                    () = stopping.cancelled(), if !asked_to_stop => {
                        asked_to_stop = true;
                        connection.as_mut().graceful_shutdown();
                    }
                }
            }
            drop(counted);
            drop(connection_open);
        });
    }
    drop(listener);
    drop(connection_open);
    all_closed.closed().await;
}

/// Errors of one connection that `accept` reports; the listener itself is fine.
fn is_connection_error(e: &io::Error) -> bool {
    matches!(
        e.kind(),
        io::ErrorKind::ConnectionRefused | io::ErrorKind::ConnectionAborted | io::ErrorKind::ConnectionReset
    )
}

/// Open connections per client address.
struct PerAddress {
    max: usize,
    open: Mutex<HashMap<IpAddr, usize>>,
}

impl PerAddress {
    /// Counts a new connection from `ip`, or `None` when its address is at the cap.
    fn open(self: &Arc<Self>, ip: IpAddr) -> Option<OpenConnection> {
        let mut open = self.open.lock().unwrap_or_else(|poisoned| poisoned.into_inner());
        let count = open.entry(ip).or_insert(0);
        if self.max > 0 && *count >= self.max {
            return None;
        }
        *count += 1;
        Some(OpenConnection { addresses: self.clone(), ip })
    }
}

/// One counted connection; dropping it uncounts it.
struct OpenConnection {
    addresses: Arc<PerAddress>,
    ip: IpAddr,
}

impl Drop for OpenConnection {
    fn drop(&mut self) {
        let mut open = self.addresses.open.lock().unwrap_or_else(|poisoned| poisoned.into_inner());
        if let Some(count) = open.get_mut(&self.ip) {
            *count -= 1;
            if *count == 0 {
                open.remove(&self.ip);
            }
        }
    }
}

/// The complete responses (status line to body) sent instead of hyper's bare ones.
struct HeadErrorResponses {
    uri_too_long: Vec<u8>,
    headers_too_large: Vec<u8>,
}

impl HeadErrorResponses {
    async fn render() -> Self {
        Self {
            uri_too_long: raw_response(ApiError::UriTooLong { limit_bytes: MAX_URI_BYTES }).await,
            headers_too_large: raw_response(ApiError::HeadersTooLarge).await,
        }
    }

    /// The replacement for a write that starts one of hyper's automatic responses. hyper writes
    /// such a response whole, at the start of a write, and closes the connection after it.
    fn replacement(&self, written: &[u8]) -> Option<&[u8]> {
        if written.starts_with(b"HTTP/1.1 414 ") {
            Some(&self.uri_too_long)
        } else if written.starts_with(b"HTTP/1.1 431 ") {
            Some(&self.headers_too_large)
        } else {
            None
        }
    }
}

/// `error` as the bytes of an HTTP/1.1 response that closes its connection.
async fn raw_response(error: ApiError) -> Vec<u8> {
    let response = error.into_response();
    let status = response.status();
    let content_type = response.headers().get(axum::http::header::CONTENT_TYPE).cloned();
    let body = axum::body::to_bytes(response.into_body(), usize::MAX).await.expect("an in-memory body");
    let mut raw = format!(
        "HTTP/1.1 {} {}\r\ncontent-type: {}\r\ncontent-length: {}\r\nconnection: close\r\n\r\n",
        status.as_str(),
        status.canonical_reason().unwrap_or(""),
        content_type.as_ref().and_then(|v| v.to_str().ok()).unwrap_or("application/problem+json"),
        body.len(),
    )
    .into_bytes();
    raw.extend_from_slice(&body);
    raw
}

/// A connection whose writes pass through, except hyper's automatic responses to a request
/// head it cannot parse, which are replaced by problem+json ones.
struct ProblemHeadErrors {
    inner: TcpStream,
    rewrites: Arc<HeadErrorResponses>,
    /// A replacement not yet fully written, and how much of it was.
    pending: Option<(Vec<u8>, usize)>,
}

impl ProblemHeadErrors {
    /// Writes what remains of a replacement; `Ready(Ok)` once nothing is pending.
    fn poll_pending(&mut self, cx: &mut Context<'_>) -> Poll<io::Result<()>> {
        while let Some((bytes, written)) = &mut self.pending {
            if *written == bytes.len() {
                self.pending = None;
                break;
            }
            let n = ready!(Pin::new(&mut self.inner).poll_write(cx, &bytes[*written..]))?;
            if n == 0 {
                return Poll::Ready(Err(io::ErrorKind::WriteZero.into()));
            }
            *written += n;
        }
        Poll::Ready(Ok(()))
    }
}

impl AsyncRead for ProblemHeadErrors {
    fn poll_read(mut self: Pin<&mut Self>, cx: &mut Context<'_>, buf: &mut ReadBuf<'_>) -> Poll<io::Result<()>> {
        Pin::new(&mut self.inner).poll_read(cx, buf)
    }
}

impl AsyncWrite for ProblemHeadErrors {
    fn poll_write(mut self: Pin<&mut Self>, cx: &mut Context<'_>, buf: &[u8]) -> Poll<io::Result<usize>> {
        let this = &mut *self;
        ready!(this.poll_pending(cx))?;
        if let Some(replacement) = this.rewrites.replacement(buf) {
            this.pending = Some((replacement.to_vec(), 0));
            // hyper's own response is consumed whole; the replacement goes out in its place,
            // now or at the flush that follows.
            if let Poll::Ready(Err(e)) = this.poll_pending(cx) {
                return Poll::Ready(Err(e));
            }
            return Poll::Ready(Ok(buf.len()));
        }
        Pin::new(&mut this.inner).poll_write(cx, buf)
    }

    fn poll_flush(mut self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<io::Result<()>> {
        ready!(self.poll_pending(cx))?;
        Pin::new(&mut self.inner).poll_flush(cx)
    }

    fn poll_shutdown(mut self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<io::Result<()>> {
        ready!(self.poll_pending(cx))?;
        Pin::new(&mut self.inner).poll_shutdown(cx)
    }
}
