//! Encoders of a [`Dance`] for game engines, animators and people: JSON, glTF 2.0 (`.gltf` with an
//! embedded buffer, or binary `.glb`), BVH (one dancer, or both zipped) and a PNG contact sheet;
//! and the reader of the JSON document, so a dance can be given back as motion to keep.
//!
//! Every encoder reads only [`duodance_motion::Dance`], so ground-truth motion exports exactly
//! like generated motion; [`synthetic::synthetic_duet`] makes one without a model.
//!
//! # Layout
//! - [`encode`], [`Format`], [`ExportOptions`]: the API of the HTTP layer and the CLI.
//! - `validate`: the dance's invariants, checked once before any encoder runs.
//! - `root_motion`: the in-place option (the couple's travel removed).
//! - `json/` (the document's one layout, its writer; `read`: [`read_json`], [`ReadError`]),
//!   `gltf/` (document, binary buffer, body mesh, GLB container), `bvh`, `preview`.
//! - [`synthetic`]: a procedural duet for tests and samples. Rotations and vectors come from
//!   `duodance_motion::rotation`, the one rotation module.

mod bvh;
mod error;
mod gltf;
mod json;
mod preview;
mod root_motion;
pub mod synthetic;
mod validate;

use std::borrow::Cow;
use std::str::FromStr;

pub use duodance_motion::Dance;
pub use error::ExportError;
pub use json::read::{decode as read_json, ReadError};
pub use preview::PreviewOptions;

/// One of the two partners.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Dancer {
    Lead,
    Follow,
}

impl Dancer {
    pub fn name(self) -> &'static str {
        match self {
            Dancer::Lead => "lead",
            Dancer::Follow => "follow",
        }
    }
}

impl FromStr for Dancer {
    type Err = ExportError;
    fn from_str(name: &str) -> Result<Self, ExportError> {
        match name {
            "lead" => Ok(Dancer::Lead),
            "follow" => Ok(Dancer::Follow),
            other => Err(ExportError::UnknownDancer(other.to_string())),
        }
    }
}

/// An output file type. BVH holds one skeleton, hence one dancer; [`Format::BvhZip`] holds both.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Format {
    Json,
    /// glTF 2.0 JSON with the buffer embedded as a base64 data URI.
    Gltf,
    /// Binary glTF 2.0 (one JSON chunk, one BIN chunk).
    Glb,
    Bvh(Dancer),
    /// `lead.bvh` and `follow.bvh` in one zip archive (deflate).
    BvhZip,
}

impl Format {
    /// The format names accepted by [`Format::parse`].
    pub const NAMES: [&'static str; 4] = ["json", "gltf", "glb", "bvh"];

    /// Parses a request's `format` and optional `dancer`: `bvh` with a dancer is that dancer's
    /// BVH, `bvh` without one is the zip of both; other formats refuse a dancer.
    pub fn parse(format: &str, dancer: Option<&str>) -> Result<Format, ExportError> {
        let dancer = dancer.map(Dancer::from_str).transpose()?;
        let both = |format: Format, name: &'static str| match dancer {
            None => Ok(format),
            Some(_) => Err(ExportError::DancerNotApplicable { format: name }),
        };
        match format {
            "json" => both(Format::Json, "json"),
            "gltf" => both(Format::Gltf, "gltf"),
            "glb" => both(Format::Glb, "glb"),
            "bvh" => Ok(dancer.map_or(Format::BvhZip, Format::Bvh)),
            other => Err(ExportError::UnknownFormat(other.to_string())),
        }
    }

    /// The HTTP `Content-Type` of the encoded bytes.
    pub fn content_type(self) -> &'static str {
        match self {
            Format::Json => "application/json",
            Format::Gltf => "model/gltf+json",
            Format::Glb => "model/gltf-binary",
            // BVH has no registered media type; it is plain ASCII text.
            Format::Bvh(_) => "text/plain; charset=utf-8",
            Format::BvhZip => "application/zip",
        }
    }

    /// The file-name extension, without the dot.
    pub fn extension(self) -> &'static str {
        match self {
            Format::Json => "json",
            Format::Gltf => "gltf",
            Format::Glb => "glb",
            Format::Bvh(_) => "bvh",
            Format::BvhZip => "zip",
        }
    }
}

/// Where the dancers' roots go.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RootMotion {
    /// The motion as danced: the couple travels across the floor.
    #[default]
    World,
    /// The couple's horizontal travel removed (its pelvis midpoint stays at x = z = 0), for
    /// engines that move the character themselves. Heights, spacing and turns are kept.
    InPlace,
}

/// Options that apply to every format.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ExportOptions {
    pub root_motion: RootMotion,
}

/// Encodes `dance` as `format`. Fails only on a malformed dance (a bug upstream) or an I/O-free
/// encoder error; never panics on bad input.
pub fn encode(dance: &Dance, format: Format, options: &ExportOptions) -> Result<Vec<u8>, ExportError> {
    validate::check_dance(dance)?;
    let dance = match options.root_motion {
        RootMotion::World => Cow::Borrowed(dance),
        RootMotion::InPlace => Cow::Owned(root_motion::in_place(dance)),
    };
    match format {
        Format::Json => json::encode(&dance, options.root_motion),
        Format::Gltf => gltf::encode_gltf(&dance, options.root_motion),
        Format::Glb => gltf::encode_glb(&dance, options.root_motion),
        Format::Bvh(dancer) => Ok(bvh::encode(&dance, dancer)),
        Format::BvhZip => bvh::encode_zip(&dance),
    }
}

/// A PNG contact sheet of both dancers as stick figures at a few instants (front and top views).
pub fn render_preview_png(dance: &Dance, options: &PreviewOptions) -> Result<Vec<u8>, ExportError> {
    validate::check_dance(dance)?;
    preview::render_png(dance, options)
}
