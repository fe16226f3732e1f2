//! Why an upload could not be turned into features. Codes are stable: clients match on them.

use duodance_error_code::ErrorCode;

/// A user-facing audio failure (never a panic).
#[derive(Debug, Clone, PartialEq, thiserror::Error, serde::Serialize, serde::Deserialize)]
pub enum AudioError {
    #[error("the file is empty")]
    Empty,
    #[error("the file is not audio in a format we can read")]
    NotAudio,
    #[error("the audio codec `{codec}` is not supported")]
    UnsupportedCodec { codec: String },
    #[error("the audio is too short: {duration_s:.2} s, at least {min_s:.2} s needed")]
    TooShort { duration_s: f32, min_s: f32 },
    #[error("the audio is too long: more than {max_s:.0} s")]
    TooLong { max_s: f32 },
    #[error("the audio is silent")]
    Silent,
    #[error("the audio stream is corrupt: {detail}")]
    Corrupt { detail: String },
}

impl AudioError {
    /// Stable machine-readable code (`application/problem+json` `code`).
    pub fn code(&self) -> ErrorCode {
        match self {
            AudioError::Empty => ErrorCode::EmptyFile,
            AudioError::NotAudio => ErrorCode::NotAudio,
            AudioError::UnsupportedCodec { .. } => ErrorCode::UnsupportedCodec,
            AudioError::TooShort { .. } => ErrorCode::TooShort,
            AudioError::TooLong { .. } => ErrorCode::TooLong,
            AudioError::Silent => ErrorCode::Silent,
            AudioError::Corrupt { .. } => ErrorCode::Corrupt,
        }
    }
}
