//! Every error the service answers with, as `application/problem+json` (RFC 9457) carrying a
//! stable `code` (docs/contracts.md §6). [`status_of`] is the one place that maps a code to an
//! HTTP status; nothing else in the service chooses an error status.

use axum::http::{header, HeaderValue, StatusCode};
use axum::response::{IntoResponse, Response};
use serde::Serialize;

use crate::store::StoreError;
use duodance_engine::GenerateError;
use duodance_error_code::ErrorCode;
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
    pub fn code(&self) -> ErrorCode {
        match self {
            ApiError::Generate(e) => e.code(),
            ApiError::Export(e) => e.code(),
            ApiError::PayloadTooLarge { .. } => ErrorCode::PayloadTooLarge,
            ApiError::UnsupportedMediaType(_) => ErrorCode::UnsupportedMediaType,
            ApiError::InvalidRequest { .. } => ErrorCode::InvalidParameter,
            ApiError::NotFound(_) => ErrorCode::NotFound,
            ApiError::MethodNotAllowed => ErrorCode::MethodNotAllowed,
            ApiError::Unauthorized => ErrorCode::Unauthorized,
            ApiError::UploadTimeout { .. } | ApiError::UploadTooSlow { .. } => ErrorCode::UploadTimeout,
            ApiError::UriTooLong { .. } => ErrorCode::UriTooLong,
            ApiError::HeadersTooLarge => ErrorCode::HeadersTooLarge,
            ApiError::Timeout { .. } => ErrorCode::Timeout,
            ApiError::JobNotReady { .. } => ErrorCode::JobNotReady,
            ApiError::JobFailed { .. } => ErrorCode::JobFailed,
            ApiError::IdempotencyConflict => ErrorCode::IdempotencyConflict,
            ApiError::NotReady(_) => ErrorCode::NotReady,
            ApiError::JobRecordDamaged(_) => ErrorCode::JobRecordDamaged,
            ApiError::Store(e) if e.is_unavailable() => ErrorCode::StorageUnavailable,
            ApiError::StoreUnwritable(_) => ErrorCode::StorageUnavailable,
            ApiError::Store(_) | ApiError::Internal(_) => ErrorCode::Internal,
        }
    }

    /// What the client is told: internal details stay in the logs.
    fn public_detail(&self) -> String {
        match self.code() {
            ErrorCode::Internal => {
                "internal error; the server log has the details under this request's x-request-id".into()
            }
            ErrorCode::StorageUnavailable => {
                "the result store takes no writes now (full, read-only or unreachable); try again later".into()
            }
            _ => self.to_string(),
        }
    }
}

/// The HTTP status of each error code: the single mapping of the service. Exhaustive, so a new
/// code does not compile until it is given a status here.
pub fn status_of(code: ErrorCode) -> StatusCode {
    match code {
        ErrorCode::InvalidParameter => StatusCode::BAD_REQUEST,
        ErrorCode::Unauthorized => StatusCode::UNAUTHORIZED,
        ErrorCode::NotFound | ErrorCode::ModelNotFound => StatusCode::NOT_FOUND,
        ErrorCode::MethodNotAllowed => StatusCode::METHOD_NOT_ALLOWED,
        ErrorCode::UploadTimeout => StatusCode::REQUEST_TIMEOUT,
        ErrorCode::JobNotReady | ErrorCode::JobFailed | ErrorCode::IdempotencyConflict | ErrorCode::Canceled => {
            StatusCode::CONFLICT
        }
        ErrorCode::PayloadTooLarge => StatusCode::PAYLOAD_TOO_LARGE,
        ErrorCode::UriTooLong => StatusCode::URI_TOO_LONG,
        ErrorCode::HeadersTooLarge => StatusCode::REQUEST_HEADER_FIELDS_TOO_LARGE,
        ErrorCode::UnsupportedMediaType => StatusCode::UNSUPPORTED_MEDIA_TYPE,
        // The upload arrived intact but is not audio we can dance to, or a given dance document
        // we cannot keep.
        ErrorCode::EmptyFile
        | ErrorCode::NotAudio
        | ErrorCode::UnsupportedCodec
        | ErrorCode::TooShort
        | ErrorCode::TooLong
        | ErrorCode::Silent
        | ErrorCode::Corrupt
        | ErrorCode::InvalidMotion
        | ErrorCode::InvalidCharacter => StatusCode::UNPROCESSABLE_ENTITY,
        ErrorCode::Overloaded | ErrorCode::NotReady | ErrorCode::StorageUnavailable => StatusCode::SERVICE_UNAVAILABLE,
        ErrorCode::JobRecordDamaged => StatusCode::GONE,
        ErrorCode::Timeout => StatusCode::GATEWAY_TIMEOUT,
        ErrorCode::Internal => StatusCode::INTERNAL_SERVER_ERROR,
        // Job-only codes are never a problem+json answer; were one sent, the job's state is the
        // server's to explain.
        ErrorCode::Interrupted | ErrorCode::ResultDamaged => StatusCode::INTERNAL_SERVER_ERROR,
    }
}

/// Codes after which the same request may succeed later: a failed job's `retryable` flag, and
/// the problem+json answers sent with `Retry-After`.
pub fn is_retryable(code: ErrorCode) -> bool {
    matches!(
        code,
        ErrorCode::Overloaded
            | ErrorCode::NotReady
            | ErrorCode::Timeout
            | ErrorCode::Interrupted
            | ErrorCode::StorageUnavailable
            | ErrorCode::ResultDamaged
    )
}

/// The `application/problem+json` body.
#[derive(Debug, Serialize)]
struct Problem {
    r#type: String,
    title: &'static str,
    status: u16,
    code: ErrorCode,
    detail: String,
}

impl IntoResponse for ApiError {
    fn into_response(self) -> Response {
        let code = self.code();
        let status = status_of(code);
        if status.is_server_error() && !matches!(code, ErrorCode::Overloaded | ErrorCode::NotReady) {
            tracing::error!(error = %self, code = code.as_str(), "request failed");
        } else {
            tracing::debug!(error = %self, code = code.as_str(), "request refused");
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
        if matches!(code, ErrorCode::Overloaded | ErrorCode::NotReady | ErrorCode::StorageUnavailable) {
            headers.insert(header::RETRY_AFTER, HeaderValue::from(RETRY_AFTER_S));
        }
        if code == ErrorCode::Unauthorized {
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
    fn only_internal_and_job_only_codes_are_a_500() {
        for &code in ErrorCode::ALL {
            let is_500 = status_of(code) == StatusCode::INTERNAL_SERVER_ERROR;
            assert_eq!(is_500, code == ErrorCode::Internal || code.is_job_only(), "{code}");
        }
    }

    #[tokio::test]
    async fn the_problem_body_carries_the_wire_name() {
        let response = ApiError::Generate(GenerateError::Audio(AudioError::Silent)).into_response();
        assert_eq!(response.status(), StatusCode::UNPROCESSABLE_ENTITY);
        let body = axum::body::to_bytes(response.into_body(), usize::MAX).await.unwrap();
        let problem: serde_json::Value = serde_json::from_slice(&body).unwrap();
        assert_eq!(problem["code"], "silent");
        assert_eq!(problem["type"], "urn:duodance:problem:silent");
    }

    #[test]
    fn internal_details_are_not_sent_to_clients() {
        let error = ApiError::Generate(GenerateError::Internal("onnx: secret path /srv/x".into()));
        assert!(!error.public_detail().contains("/srv/x"));
        let error = ApiError::Generate(GenerateError::Audio(AudioError::Silent));
        assert_eq!(error.code(), ErrorCode::Silent);
        assert_eq!(status_of(error.code()), StatusCode::UNPROCESSABLE_ENTITY);
    }

    #[test]
    fn a_full_or_read_only_store_is_a_503_to_retry_not_an_internal_error() {
        for errno in [28, 30, 122] {
            let error = ApiError::from(StoreError::Io {
                key: "results/x".into(),
                source: std::io::Error::from_raw_os_error(errno),
            });
            assert_eq!(error.code(), ErrorCode::StorageUnavailable, "errno {errno}");
            assert!(!error.public_detail().contains("results/x"));
            let response = error.into_response();
            assert_eq!(response.status(), StatusCode::SERVICE_UNAVAILABLE);
            assert_eq!(response.headers()[header::RETRY_AFTER], RETRY_AFTER_S.to_string());
        }
        assert!(is_retryable(ErrorCode::StorageUnavailable));
        let broken = ApiError::from(StoreError::InvalidKey("..".into()));
        assert_eq!(broken.code(), ErrorCode::Internal);
    }

    #[test]
    fn overload_tells_the_client_when_to_come_back() {
        let response = ApiError::Generate(GenerateError::Overloaded).into_response();
        assert_eq!(response.status(), StatusCode::SERVICE_UNAVAILABLE);
        assert_eq!(response.headers()[header::RETRY_AFTER], RETRY_AFTER_S.to_string());
        assert_eq!(response.headers()[header::CONTENT_TYPE], "application/problem+json");
    }
}
