//! Why a generation did not produce a dance.

use duodance_error_code::ErrorCode;

use crate::given::MotionPart;

/// Why a generation did not produce a dance. Every variant has a stable [`code`](Self::code)
/// that the HTTP layer maps to a status (in one place: `http::problem::status_of`).
#[derive(Debug, thiserror::Error)]
pub enum GenerateError {
    /// The upload is not usable audio (empty, not audio, unsupported codec, too short, …).
    #[error(transparent)]
    Audio(#[from] duodance_audio::AudioError),
    #[error("invalid parameter `{name}`: {message}")]
    InvalidParameter { name: &'static str, message: String },
    /// A given dance document (`lead` or `prefix`) that cannot be used.
    #[error("invalid motion `{part}`: {error}")]
    InvalidMotion { part: MotionPart, error: duodance_export::ReadError },
    #[error("unknown model `{0}`")]
    UnknownModel(String),
    /// The worker queue is full; retry later.
    #[error("all workers are busy and the queue is full")]
    Overloaded,
    #[error("the generation was canceled")]
    Canceled,
    /// A bug or a broken model; details are logged, not sent to clients.
    #[error("internal error: {0}")]
    Internal(String),
}

impl GenerateError {
    pub fn code(&self) -> ErrorCode {
        match self {
            GenerateError::Audio(e) => e.code(),
            GenerateError::InvalidParameter { .. } => ErrorCode::InvalidParameter,
            GenerateError::InvalidMotion { error, .. } => error.code(),
            GenerateError::UnknownModel(_) => ErrorCode::ModelNotFound,
            GenerateError::Overloaded => ErrorCode::Overloaded,
            GenerateError::Canceled => ErrorCode::Canceled,
            GenerateError::Internal(_) => ErrorCode::Internal,
        }
    }

    pub(crate) fn invalid(name: &'static str, message: impl Into<String>) -> Self {
        GenerateError::InvalidParameter { name, message: message.into() }
    }
}
