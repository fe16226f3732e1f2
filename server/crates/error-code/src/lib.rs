//! The stable error codes clients match on (docs/contracts.md §6): the `code` of every
//! `application/problem+json` answer and of a failed job's `error`.
//!
//! One enum for every crate, so a code is a type, not a string: a misspelt code does not
//! compile, and the HTTP layer's map from code to status (`server/src/http/problem.rs`) is an
//! exhaustive `match` that a new code cannot fall through.

use std::fmt;

/// Declares [`ErrorCode`] with its wire names, [`ErrorCode::ALL`] and [`ErrorCode::as_str`] from
/// one list, so the three cannot drift apart.
macro_rules! error_codes {
    ($($(#[doc = $doc:literal])* $variant:ident = $name:literal,)+) => {
        /// A stable machine-readable error code. Serialised as its wire name (`"not_audio"`).
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
        pub enum ErrorCode {
            $($(#[doc = $doc])* $variant,)+
        }

        impl ErrorCode {
            /// Every code, in the order of docs/contracts.md §6.
            pub const ALL: &'static [ErrorCode] = &[$(ErrorCode::$variant,)+];

            /// The wire name, e.g. `"not_audio"`.
            pub const fn as_str(self) -> &'static str {
                match self {
                    $(ErrorCode::$variant => $name,)+
                }
            }
        }
    };
}

error_codes! {
    // The upload is not audio the service can dance to (duodance_audio::AudioError).
    /// The upload has no bytes.
    EmptyFile = "empty_file",
    /// No container or codec the decoder knows.
    NotAudio = "not_audio",
    /// A known container holding a codec the decoder does not have.
    UnsupportedCodec = "unsupported_codec",
    /// Under one second of audio.
    TooShort = "too_short",
    /// Longer than the server's `--max-audio-s`.
    TooLong = "too_long",
    /// No sound to dance to.
    Silent = "silent",
    /// A stream that breaks its own container or codec rules.
    Corrupt = "corrupt",
    // Given motion (duodance_export::ReadError).
    /// A dance document given as the lead or prefix that cannot be kept.
    InvalidMotion = "invalid_motion",
    /// A character file (glTF/GLB/VRM) given to dance on that cannot be used.
    InvalidCharacter = "invalid_character",
    // The engine's own refusals.
    /// A query, header, body part or option out of its documented range.
    InvalidParameter = "invalid_parameter",
    /// No loaded model of that name.
    ModelNotFound = "model_not_found",
    /// Every worker busy and the queue full.
    Overloaded = "overloaded",
    /// Canceled by the client (or by its disconnect).
    Canceled = "canceled",
    /// A bug or a broken model: details go to the log, not to the client.
    Internal = "internal",
    // HTTP only.
    /// The body is over the upload limit.
    PayloadTooLarge = "payload_too_large",
    /// A body that is neither audio nor multipart with an `audio` field.
    UnsupportedMediaType = "unsupported_media_type",
    /// The body did not arrive in time, or arrived too slowly.
    UploadTimeout = "upload_timeout",
    /// A request target beyond what the connection layer parses.
    UriTooLong = "uri_too_long",
    /// A request head too large or with too many headers.
    HeadersTooLarge = "headers_too_large",
    /// No such path, job or result.
    NotFound = "not_found",
    /// A missing or wrong bearer token.
    Unauthorized = "unauthorized",
    /// The request ran past the server's request timeout.
    Timeout = "timeout",
    /// The path exists but not for this method.
    MethodNotAllowed = "method_not_allowed",
    /// The job's result was asked for while it is queued or running.
    JobNotReady = "job_not_ready",
    /// The job's result was asked for after it failed or was canceled.
    JobFailed = "job_failed",
    /// An `Idempotency-Key` reused for a different request.
    IdempotencyConflict = "idempotency_conflict",
    /// `/readyz` before the models are loaded, or while draining.
    NotReady = "not_ready",
    /// The result store takes no writes or cannot be reached.
    StorageUnavailable = "storage_unavailable",
    /// The job's stored record cannot be read.
    JobRecordDamaged = "job_record_damaged",
    // A failed job's `error.code` only.
    /// The server stopped while the job was pending (or its owner's heartbeat went stale).
    Interrupted = "interrupted",
    /// A succeeded job's stored result is missing or does not match its record.
    ResultDamaged = "result_damaged",
}

impl ErrorCode {
    /// The code of a wire name, if it is one.
    pub fn parse(name: &str) -> Option<ErrorCode> {
        ErrorCode::ALL.iter().copied().find(|code| code.as_str() == name)
    }

    /// Whether the code reaches clients only as a failed job's `error.code`, never as the code of
    /// a problem+json answer.
    pub const fn is_job_only(self) -> bool {
        matches!(self, ErrorCode::Interrupted | ErrorCode::ResultDamaged)
    }
}

impl fmt::Display for ErrorCode {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl serde::Serialize for ErrorCode {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        serializer.serialize_str(self.as_str())
    }
}

impl<'de> serde::Deserialize<'de> for ErrorCode {
    fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        let name = <std::borrow::Cow<'de, str>>::deserialize(deserializer)?;
        ErrorCode::parse(&name).ok_or_else(|| serde::de::Error::custom(format!("unknown error code `{name}`")))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_code_round_trips_through_its_wire_name() {
        for &code in ErrorCode::ALL {
            let json = serde_json::to_string(&code).unwrap();
            assert_eq!(json, format!("\"{}\"", code.as_str()));
            assert_eq!(serde_json::from_str::<ErrorCode>(&json).unwrap(), code);
            assert_eq!(ErrorCode::parse(code.as_str()), Some(code));
        }
        assert!(serde_json::from_str::<ErrorCode>("\"oops\"").is_err());
    }

    #[test]
    fn wire_names_are_distinct_snake_case() {
        let mut names: Vec<&str> = ErrorCode::ALL.iter().map(|code| code.as_str()).collect();
        assert!(names.iter().all(|name| name.bytes().all(|b| b.is_ascii_lowercase() || b == b'_')));
        names.sort_unstable();
        names.dedup();
        assert_eq!(names.len(), ErrorCode::ALL.len());
    }
}
