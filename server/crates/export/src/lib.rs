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
//! - `rig`: named humanoid rigs ([`Rig`]: SMPL, VRM 1.0, Mixamo) and their T-pose rest.
//! - `json/` (the document's one layout, its writer; `read`: [`read_json`], [`ReadError`]),
//!   `gltf/` (document, binary buffer, body mesh, GLB container; `vrm`: the `.vrma` animation
//!   and the mannequin as a VRM 1.0 model, [`vrm_model`]), `bvh`, `preview`.
//! - [`character`]: the dance retargeted onto the user's own humanoid characters, one GLB of both.
//! - [`synthetic`]: a procedural duet for tests and samples. Rotations and vectors come from
//!   `duodance_motion::rotation`, the one rotation module.

mod bvh;
pub mod character;
mod error;
mod gltf;
mod json;
mod preview;
mod rig;
mod root_motion;
pub mod synthetic;
mod validate;

use std::borrow::Cow;
use std::str::FromStr;

pub use character::{encode_on_characters, Character, CharacterError};
pub use duodance_motion::Dance;
pub use error::ExportError;
pub use json::read::{decode as read_json, ReadError};
pub use preview::PreviewOptions;
pub use rig::Rig;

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

/// An output file type. glTF holds both dancers, or one when a dancer is named (a character of
/// its own for engines that import characters one by one); BVH holds one skeleton, hence one
/// dancer; [`Format::BvhZip`] holds both; a VRM animation holds one dancer.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Format {
    Json,
    /// glTF 2.0 JSON with the buffer embedded as a base64 data URI.
    Gltf(Option<Dancer>),
    /// Binary glTF 2.0 (one JSON chunk, one BIN chunk).
    Glb(Option<Dancer>),
    Bvh(Dancer),
    /// `lead.bvh` and `follow.bvh` in one zip archive (deflate).
    BvhZip,
    /// A VRM animation (`.vrma`: binary glTF with the `VRMC_vrm_animation` 1.0 extension) of one
    /// dancer on the VRM rig's T-pose, for VRM avatars (three-vrm, UniVRM). Always the VRM rig:
    /// [`ExportOptions::rig`] may be `smpl` (the default, read as "not named") or `vrm`, and
    /// another standard rig is refused.
    Vrma(Dancer),
}

impl Format {
    /// The format names accepted by [`Format::parse`].
    pub const NAMES: [&'static str; 5] = ["json", "gltf", "glb", "bvh", "vrma"];

    /// Parses a request's `format` and optional `dancer`: `gltf`/`glb` with a dancer hold that
    /// dancer alone, `bvh` with a dancer is that dancer's BVH, `bvh` without one is the zip of
    /// both; `vrma` needs a dancer ([`ExportError::DancerRequired`] without one); `json` always
    /// holds both and refuses a dancer.
    pub fn parse(format: &str, dancer: Option<&str>) -> Result<Format, ExportError> {
        let dancer = dancer.map(Dancer::from_str).transpose()?;
        match format {
            "json" => match dancer {
                None => Ok(Format::Json),
                Some(_) => Err(ExportError::OptionNotApplicable { option: "dancer", format: "json" }),
            },
            "gltf" => Ok(Format::Gltf(dancer)),
            "glb" => Ok(Format::Glb(dancer)),
            "bvh" => Ok(dancer.map_or(Format::BvhZip, Format::Bvh)),
            "vrma" => dancer.map(Format::Vrma).ok_or(ExportError::DancerRequired { format: "vrma" }),
            other => Err(ExportError::UnknownFormat(other.to_string())),
        }
    }

    /// The HTTP `Content-Type` of the encoded bytes.
    pub fn content_type(self) -> &'static str {
        match self {
            Format::Json => "application/json",
            Format::Gltf(_) => "model/gltf+json",
            Format::Glb(_) => "model/gltf-binary",
            // BVH has no registered media type; it is plain ASCII text.
            Format::Bvh(_) => "text/plain; charset=utf-8",
            Format::BvhZip => "application/zip",
            // No media type is registered for VRM; a `.vrma` is a GLB, and is served as one.
            Format::Vrma(_) => "model/gltf-binary",
        }
    }

    /// The file-name extension, without the dot.
    pub fn extension(self) -> &'static str {
        match self {
            Format::Json => "json",
            Format::Gltf(_) => "gltf",
            Format::Glb(_) => "glb",
            Format::Bvh(_) => "bvh",
            Format::BvhZip => "zip",
            Format::Vrma(_) => "vrma",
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

/// How the dance is laid out in the file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ExportOptions {
    /// Every format.
    pub root_motion: RootMotion,
    /// The animation formats (glTF/GLB, BVH); JSON is our document and always SMPL; a VRM
    /// animation is always on the VRM rig (`smpl`, the default, or `vrm`; `mixamo` is refused).
    pub rig: Rig,
    /// glTF/GLB: a ground-plane `root` bone above each pelvis carries the character's travel and
    /// heading (its pelvis projected on the floor, and the pelvis' yaw), as engines that drive a
    /// character by root motion expect; the pelvis keeps the rest of its motion beneath it.
    pub root_bone: bool,
    /// glTF/GLB: the skeletons and their animations without the body meshes, for engines that
    /// bring their own characters (the skins stay, so importers still build armatures). The other
    /// formats hold no mesh anyway.
    pub skeleton_only: bool,
}

impl ExportOptions {
    /// Refuses an option the format cannot carry, so a request never silently loses one.
    pub fn check(&self, format: Format) -> Result<(), ExportError> {
        let name = format.extension();
        let rig_refused = match format {
            Format::Json => self.rig != Rig::Smpl,
            Format::Vrma(_) => !matches!(self.rig, Rig::Smpl | Rig::Vrm),
            _ => false,
        };
        if rig_refused {
            return Err(ExportError::OptionNotApplicable { option: "rig", format: name });
        }
        if self.root_bone && !matches!(format, Format::Gltf(_) | Format::Glb(_)) {
            return Err(ExportError::OptionNotApplicable { option: "root_bone", format: name });
        }
        Ok(())
    }
}

/// Encodes `dance` as `format`. Fails only on a malformed dance (a bug upstream) or an I/O-free
/// encoder error; never panics on bad input.
pub fn encode(dance: &Dance, format: Format, options: &ExportOptions) -> Result<Vec<u8>, ExportError> {
    validate::check_dance(dance)?;
    options.check(format)?;
    let dance = match options.root_motion {
        RootMotion::World => Cow::Borrowed(dance),
        RootMotion::InPlace => Cow::Owned(root_motion::in_place(dance)),
    };
    match format {
        Format::Json => json::encode(&dance, options.root_motion),
        Format::Gltf(dancer) => gltf::encode_gltf(&dance, dancer, options),
        Format::Glb(dancer) => gltf::encode_glb(&dance, dancer, options),
        Format::Bvh(dancer) => bvh::encode(&dance, dancer, options.rig),
        Format::BvhZip => bvh::encode_zip(&dance, options.rig),
        Format::Vrma(dancer) => gltf::vrm::encode_vrma(&dance, dancer, options),
    }
}

/// The mannequin of `dancer` as a VRM 1.0 model (`.vrm`: binary glTF with the `VRMC_vrm` 1.0
/// extension): the dancer's skeleton on the VRM rig in its T-pose rest, skinned with the body
/// mesh of the glTF output, no animation. A [`Format::Vrma`] of the same dance and dancer plays on
/// it joint for joint; any other VRM 1.0 avatar plays that animation too. The mesh is procedural;
/// the model is released under CC0 1.0 (its `meta`).
pub fn vrm_model(dance: &Dance, dancer: Dancer) -> Result<Vec<u8>, ExportError> {
    validate::check_dance(dance)?;
    gltf::vrm::encode_vrm_model(dance, dancer)
}

/// A PNG contact sheet of both dancers as stick figures at a few instants (front and top views).
pub fn render_preview_png(dance: &Dance, options: &PreviewOptions) -> Result<Vec<u8>, ExportError> {
    validate::check_dance(dance)?;
    preview::render_png(dance, options)
}
