//! Why an export failed. Bad requests and malformed dances are typed errors, never panics.

use duodance_error_code::ErrorCode;

/// Every failure of [`crate::encode`] and [`crate::render_preview_png`].
#[derive(Debug, thiserror::Error)]
pub enum ExportError {
    /// The requested format name is not one of [`crate::Format::NAMES`].
    #[error("unknown format `{0}` (expected one of {names})", names = crate::Format::NAMES.join(", "))]
    UnknownFormat(String),
    /// The requested dancer is neither `lead` nor `follow`.
    #[error("unknown dancer `{0}` (expected lead or follow)")]
    UnknownDancer(String),
    /// The requested rig is not one of [`crate::Rig::NAMES`].
    #[error("unknown rig `{0}` (expected one of {names})", names = crate::Rig::NAMES.join(", "))]
    UnknownRig(String),
    /// An option the requested format cannot carry (`dancer` for json, which always holds both;
    /// `rig` for json, which is always SMPL, and a rig other than VRM for vrma; `root_bone`
    /// outside glTF/GLB).
    #[error("`{option}` does not apply to format `{format}`")]
    OptionNotApplicable { option: &'static str, format: &'static str },
    /// The format holds one dancer and the request named none (`vrma`).
    #[error("format `{format}` holds one dancer: name it with `dancer` (lead or follow)")]
    DancerRequired { format: &'static str },
    /// A preview option is out of its documented range.
    #[error("invalid preview option `{name}`: {message}")]
    InvalidPreviewOption { name: &'static str, message: String },
    /// The dance breaks an invariant of [`duodance_motion::Dance`] (a bug upstream, or a
    /// hand-made dance): lengths that disagree, non-finite numbers, zero quaternions, ….
    #[error("invalid dance: {0}")]
    InvalidDance(String),
    /// The binary glTF would exceed the 4 GiB that GLB's 32-bit lengths can address.
    #[error("the dance is too long for one glTF buffer ({bytes} bytes)")]
    TooLarge { bytes: usize },
    #[error("writing JSON failed: {0}")]
    Json(#[from] serde_json::Error),
    #[error("writing the zip archive failed: {0}")]
    Zip(#[from] zip::result::ZipError),
    #[error("encoding the PNG failed: {0}")]
    Png(String),
    /// A user character (`lead` or `follow`) that cannot carry the dance.
    #[error("{dancer} character: {error}")]
    Character { dancer: &'static str, error: crate::character::CharacterError },
}

impl ExportError {
    /// The stable error code of docs/contracts.md §6: the caller's mistakes are
    /// `invalid_parameter`, everything else is `internal`.
    pub fn code(&self) -> ErrorCode {
        match self {
            ExportError::UnknownFormat(_)
            | ExportError::UnknownDancer(_)
            | ExportError::UnknownRig(_)
            | ExportError::OptionNotApplicable { .. }
            | ExportError::DancerRequired { .. }
            | ExportError::InvalidPreviewOption { .. } => ErrorCode::InvalidParameter,
            ExportError::InvalidDance(_)
            | ExportError::TooLarge { .. }
            | ExportError::Json(_)
            | ExportError::Zip(_)
            | ExportError::Png(_) => ErrorCode::Internal,
            ExportError::Character { error, .. } => error.code(),
        }
    }
}
