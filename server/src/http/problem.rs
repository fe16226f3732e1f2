//! Every error the service answers with, as `application/problem+json` (RFC 9457) carrying a
//! stable `code` (docs/contracts.md §6). [`status_of`] is the one place that maps a code to an
//! HTTP status; nothing else in the service chooses an error status.

use axum::http::{header, HeaderValue, StatusCode};
use axum::response::{IntoResponse, Response};
use serde::Serialize;

use crate::pipeline::GenerateError;
use crate::store::StoreError;
use duodance_export::ExportError;

/// Seconds a refused client is told to wait (`Retry-After`) before trying again. Generations take
/// seconds, so a shorter hint would only bring the same client back into a still-full queue.
pub const RETRY_AFTER_S: u32 = 2;

/// Why a request failed, in the client's terms.
#[derive(Debug, thiserror::Error)]
pub enum ApiError {
    #[error(transparent)]
    Generate(#[from] GenerateError),
    /// A format choice the exporter refuses, or (a bug) a dance it cannot encode.
    #[error(transparent)]
    Export(#[from] ExportError),
    #[error("the upload is larger than the limit of {limit_bytes} bytes")]
    PayloadTooLarge { limit_bytes: usize },
    #[error(
        "unsupported media type `{0}`: send the audio as the raw body (audio/* or \
         application/octet-stream) or as the field `audio` of multipart/form-data"
    )]
    UnsupportedMediaType(String),
    /// A malformed query, header or body part (the engine's own parameter errors arrive as
    /// `Generate(InvalidParameter)`; both share the code `invalid_parameter`).
    #[error("invalid parameter `{name}`: {message}")]
    InvalidRequest { name: String, message: String },
    #[error("{0} not found")]
    NotFound(String),
    #[error("method not allowed on this path")]
    MethodNotAllowed,
    #[error("missing or invalid bearer token")]
    Unauthorized,
    #[error("the upload did not arrive within {limit_s} s")]
    UploadTimeout { limit_s: u64 },
    #[error("the upload arrived slower than the minimum of {min_bytes_per_s} bytes/s and was cut off")]
    UploadTooSlow { min_bytes_per_s: u64 },
    /// Answered by the connection layer for a request line hyper refuses to parse.
    #[error("the request target is longer than {limit_bytes} bytes")]
    UriTooLong { limit_bytes: usize },
    /// Answered by the connection layer for a request head hyper refuses to parse.
    #[error("the request headers are too large or too many")]
    HeadersTooLarge,
    #[error("the request took longer than {limit_s} s and was canceled")]
    Timeout { limit_s: u64 },
    #[error("the job is {state}; its result is not available yet")]
    JobNotReady { state: &'static str },
    #[error("the job ended without a result ({state}); see the job's `error`")]
    JobFailed { state: &'static str },
    #[error("the Idempotency-Key was already used for a different request")]
    IdempotencyConflict,
    #[error("not ready: {0}")]
    NotReady(String),
    /// A job whose stored record cannot be read (not JSON, not a job, over the size limit):
    /// its state and result are lost, the request can be submitted again.
    #[error("the stored record of job `{0}` is damaged; submit the request again")]
    JobRecordDamaged(String),
    /// Storage trouble is the service's fault, never the client's: logged, sent as
    /// `storage_unavailable` when it passes by itself or by an operator's hand (a full disk, a
    /// read-only mount, an unreachable bucket), else as `internal`.
    #[error(transparent)]
    Store(#[from] StoreError),
    /// The store's last probe write failed (`StoreHealth`), so work whose result could not be
    /// stored is refused before it starts.
    #[error("the result store takes no writes: {0}")]
    StoreUnwritable(String),
    #[error("internal error: {0}")]
    Internal(String),
}

impl ApiError {
    pub fn invalid(name: impl Into<String>, message: impl Into<String>) -> Self {
        ApiError::InvalidRequest { name: name.into(), message: message.into() }
    }

    /// The stable machine-readable code (docs/contracts.md §6).
    pub fn code(&self) -> &'static str {
        match self {
            ApiError::Generate(e) => e.code(),
            ApiError::Export(e) => e.code(),
            ApiError::PayloadTooLarge { .. } => "payload_too_large",
            ApiError::UnsupportedMediaType(_) => "unsupported_media_type",
            ApiError::InvalidRequest { .. } => "invalid_parameter",
            ApiError::NotFound(_) => "not_found",
            ApiError::MethodNotAllowed => "method_not_allowed",
            ApiError::Unauthorized => "unauthorized",
            ApiError::UploadTimeout { .. } | ApiError::UploadTooSlow { .. } => "upload_timeout",
            ApiError::UriTooLong { .. } => "uri_too_long",
            ApiError::HeadersTooLarge => "headers_too_large",
            ApiError::Timeout { .. } => "timeout",
            ApiError::JobNotReady { .. } => "job_not_ready",
            ApiError::JobFailed { .. } => "job_failed",
            ApiError::IdempotencyConflict => "idempotency_conflict",
            ApiError::NotReady(_) => "not_ready",
            ApiError::JobRecordDamaged(_) => "job_record_damaged",
            ApiError::Store(e) if e.is_unavailable() => "storage_unavailable",
            ApiError::StoreUnwritable(_) => "storage_unavailable",
            ApiError::Store(_) | ApiError::Internal(_) => "internal",
        }
    }

    /// What the client is told: internal details stay in the logs.
    fn public_detail(&self) -> String {
        match self {
            other if other.code() == "internal" => {
                "internal error; the server log has the details under this request's x-request-id".into()
            }
            other if other.code() == "storage_unavailable" => {
                "the result store takes no writes now (full, read-only or unreachable); try again later".into()
            }
            other => other.to_string(),
        }
    }
}

/// The HTTP status of each error code: the single mapping of the service.
pub fn status_of(code: &str) -> StatusCode {
    match code {
        "invalid_parameter" => StatusCode::BAD_REQUEST,
        "unauthorized" => StatusCode::UNAUTHORIZED,
        "not_found" | "model_not_found" => StatusCode::NOT_FOUND,
        "method_not_allowed" => StatusCode::METHOD_NOT_ALLOWED,
        "upload_timeout" => StatusCode::REQUEST_TIMEOUT,
        "job_not_ready" | "job_failed" | "idempotency_conflict" | "canceled" => StatusCode::CONFLICT,
        "payload_too_large" => StatusCode::PAYLOAD_TOO_LARGE,
        "uri_too_long" => StatusCode::URI_TOO_LONG,
        "headers_too_large" => StatusCode::REQUEST_HEADER_FIELDS_TOO_LARGE,
        "unsupported_media_type" => StatusCode::UNSUPPORTED_MEDIA_TYPE,
        // The upload arrived intact but is not audio we can dance to, or a given dance document
        // we cannot keep.
        "empty_file" | "not_audio" | "unsupported_codec" | "too_short" | "too_long" | "silent" | "corrupt"
        | "invalid_motion" => StatusCode::UNPROCESSABLE_ENTITY,
        "overloaded" | "not_ready" | "storage_unavailable" => StatusCode::SERVICE_UNAVAILABLE,
        "job_record_damaged" => StatusCode::GONE,
        "timeout" => StatusCode::GATEWAY_TIMEOUT,
        _ => StatusCode::INTERNAL_SERVER_ERROR,
    }
}

/// Codes after which the same request may succeed later: a failed job's `retryable` flag.
pub fn is_retryable(code: &str) -> bool {
    matches!(code, "overloaded" | "not_ready" | "timeout" | "interrupted" | "storage_unavailable" | "result_damaged")
}

/// The `application/problem+json` body.
#[derive(Debug, Serialize)]
struct Problem {
    r#type: String,
    title: &'static str,
    status: u16,
    code: &'static str,
    detail: String,
}

impl IntoResponse for ApiError {
    fn into_response(self) -> Response {
        let code = self.code();
        let status = status_of(code);
        if status.is_server_error() && code != "overloaded" && code != "not_ready" {
            tracing::error!(error = %self, code, "request failed");
        } else {
            tracing::debug!(error = %self, code, "request refused");
        }
        let problem = Problem {
            r#type: format!("urn:duodance:problem:{code}"),
            title: status.canonical_reason().unwrap_or("Error"),
            status: status.as_u16(),
            code,
            detail: self.public_detail(),
        };
        let body = serde_json::to_vec(&problem).expect("a Problem always serialises");
        let mut response = (status, body).into_response();
        let headers = response.headers_mut();
        headers.insert(header::CONTENT_TYPE, HeaderValue::from_static("application/problem+json"));
        if matches!(code, "overloaded" | "not_ready" | "storage_unavailable") {
            headers.insert(header::RETRY_AFTER, HeaderValue::from(RETRY_AFTER_S));
        }
        if code == "unauthorized" {
            headers.insert(header::WWW_AUTHENTICATE, HeaderValue::from_static("Bearer"));
        }
        response
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use duodance_audio::AudioError;

    #[test]
    fn every_contract_code_has_a_deliberate_status() {
        // docs/contracts.md §6: none of these may fall through to 500.
        for code in [
            "empty_file",
            "not_audio",
            "unsupported_codec",
            "too_short",
            "too_long",
            "silent",
            "corrupt",
            "invalid_parameter",
            "model_not_found",
            "overloaded",
            "canceled",
            "payload_too_large",
            "unsupported_media_type",
            "not_found",
            "unauthorized",
            "timeout",
            "upload_timeout",
            "invalid_motion",
            "storage_unavailable",
            "job_record_damaged",
            "uri_too_long",
            "headers_too_large",
        ] {
            assert_ne!(status_of(code), StatusCode::INTERNAL_SERVER_ERROR, "{code}");
        }
        assert_eq!(status_of("internal"), StatusCode::INTERNAL_SERVER_ERROR);
    }

    #[test]
    fn internal_details_are_not_sent_to_clients() {
        let error = ApiError::Generate(GenerateError::Internal("onnx: secret path /srv/x".into()));
        assert!(!error.public_detail().contains("/srv/x"));
        let error = ApiError::Generate(GenerateError::Audio(AudioError::Silent));
        assert_eq!(error.code(), "silent");
        assert_eq!(status_of(error.code()), StatusCode::UNPROCESSABLE_ENTITY);
    }

    #[test]
    fn a_full_or_read_only_store_is_a_503_to_retry_not_an_internal_error() {
        for errno in [28, 30, 122] {
            let error = ApiError::from(StoreError::Io {
                key: "results/x".into(),
                source: std::io::Error::from_raw_os_error(errno),
            });
            assert_eq!(error.code(), "storage_unavailable", "errno {errno}");
            assert!(!error.public_detail().contains("results/x"));
            let response = error.into_response();
            assert_eq!(response.status(), StatusCode::SERVICE_UNAVAILABLE);
            assert_eq!(response.headers()[header::RETRY_AFTER], RETRY_AFTER_S.to_string());
        }
        assert!(is_retryable("storage_unavailable"));
        let broken = ApiError::from(StoreError::InvalidKey("..".into()));
        assert_eq!(broken.code(), "internal");
    }

    #[test]
    fn overload_tells_the_client_when_to_come_back() {
        let response = ApiError::Generate(GenerateError::Overloaded).into_response();
        assert_eq!(response.status(), StatusCode::SERVICE_UNAVAILABLE);
        assert_eq!(response.headers()[header::RETRY_AFTER], RETRY_AFTER_S.to_string());
        assert_eq!(response.headers()[header::CONTENT_TYPE], "application/problem+json");
    }
}
