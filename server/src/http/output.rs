//! What a client gets back: the export format (`format` + `dancer` query, or `Accept`), the
//! in-place, rig and root-bone options, and the one call that encodes a [`Dance`] (the export
//! crate does the work).

use axum::http::{header, HeaderMap};
use bytes::Bytes;
use duodance_export::{encode, ExportOptions, Format, Rig, RootMotion};
use duodance_motion::Dance;

use super::extract::ResultQuery;
use super::problem::ApiError;

/// Media types a client may name in `Accept` instead of `format=`, and the format name each
/// stands for. (Single-dancer files need `dancer=`, so they are reached through the query only.)
const ACCEPTED_MEDIA_TYPES: [(&str, &str); 4] = [
    ("application/json", "json"),
    ("model/gltf+json", "gltf"),
    ("model/gltf-binary", "glb"),
    ("application/zip", "bvh"),
];

/// How one response encodes a stored dance. Part of the `ETag`: the same stored dance has one
/// entity tag per encoding.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct OutputSpec {
    pub format: Format,
    pub options: ExportOptions,
}

impl OutputSpec {
    /// From the query (which wins), else the first `Accept` type that names a format, else
    /// `default_format` (browsers and curl send `*/*` and get that). An option the format cannot
    /// carry (a rig for JSON, a root bone outside glTF) is refused here, before any work.
    pub fn choose(query: &ResultQuery, headers: &HeaderMap, default_format: &str) -> Result<Self, ApiError> {
        let name = query.format.as_deref().or_else(|| format_from_accept(headers)).unwrap_or(default_format);
        let format = Format::parse(name, query.dancer.as_deref())?;
        let rig = query.rig.as_deref().map(str::parse::<Rig>).transpose()?.unwrap_or_default();
        let root_motion = if query.in_place.unwrap_or(false) { RootMotion::InPlace } else { RootMotion::World };
        let options = ExportOptions {
            root_motion,
            rig,
            root_bone: query.root_bone.unwrap_or(false),
            skeleton_only: query.skeleton_only.unwrap_or(false),
        };
        options.check(format)?;
        Ok(Self { format, options })
    }

    /// A short stable label of this encoding, e.g. `glb.world`, `bvh-lead.in-place` or
    /// `glb-follow.world.mixamo.root-bone` (the rig and root bone only where they are not the
    /// default, so the labels of earlier encodings stay as they were).
    pub fn label(&self) -> String {
        let format = match self.format {
            Format::Bvh(dancer) | Format::Gltf(Some(dancer)) | Format::Glb(Some(dancer)) | Format::Vrma(dancer) => {
                format!("{}-{}", self.format.extension(), dancer.name())
            }
            Format::BvhZip => "bvh-both".to_owned(),
            other => other.extension().to_owned(),
        };
        let placement = match self.options.root_motion {
            RootMotion::InPlace => "in-place",
            RootMotion::World => "world",
        };
        let mut label = format!("{format}.{placement}");
        if self.options.rig != Rig::Smpl {
            label = format!("{label}.{}", self.options.rig.name());
        }
        if self.options.root_bone {
            label.push_str(".root-bone");
        }
        if self.options.skeleton_only {
            label.push_str(".skeleton");
        }
        label
    }

    /// The encoded bytes.
    pub fn encode(&self, dance: &Dance) -> Result<Bytes, ApiError> {
        Ok(Bytes::from(encode(dance, self.format, &self.options)?))
    }
}

fn format_from_accept(headers: &HeaderMap) -> Option<&'static str> {
    let accept = headers.get(header::ACCEPT)?.to_str().ok()?;
    accept.split(',').find_map(|item| {
        let media = item.split(';').next().unwrap_or("").trim();
        ACCEPTED_MEDIA_TYPES.iter().find(|(t, _)| t.eq_ignore_ascii_case(media)).map(|(_, name)| *name)
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use axum::http::HeaderValue;
    use duodance_export::Dancer;

    fn accept(value: &str) -> HeaderMap {
        let mut headers = HeaderMap::new();
        headers.insert(header::ACCEPT, HeaderValue::from_str(value).unwrap());
        headers
    }

    fn query(format: Option<&str>, dancer: Option<&str>) -> ResultQuery {
        ResultQuery { format: format.map(Into::into), dancer: dancer.map(Into::into), ..Default::default() }
    }

    #[test]
    fn query_wins_over_accept_and_accept_over_the_default() {
        let glb = accept("model/gltf-binary;q=0.9, */*");
        let spec = OutputSpec::choose(&query(Some("bvh"), Some("lead")), &glb, "json").unwrap();
        assert_eq!(spec.format, Format::Bvh(Dancer::Lead));
        assert_eq!(OutputSpec::choose(&query(None, None), &glb, "json").unwrap().format, Format::Glb(None));
        let gltf = OutputSpec::choose(&query(None, None), &accept("*/*"), "gltf").unwrap();
        assert_eq!(gltf.format, Format::Gltf(None));
        let one = OutputSpec::choose(&query(Some("glb"), Some("follow")), &glb, "json").unwrap();
        assert_eq!(one.format, Format::Glb(Some(Dancer::Follow)));
    }

    #[test]
    fn unknown_values_and_options_a_format_cannot_carry_are_invalid_parameters() {
        let none = HeaderMap::new();
        let rig = |format: &str, rig: &str| ResultQuery { rig: Some(rig.into()), ..query(Some(format), None) };
        let root_bone = |format: &str| ResultQuery { root_bone: Some(true), ..query(Some(format), None) };
        for bad in [
            query(Some("fbx"), None),
            query(Some("bvh"), Some("both2")),
            query(Some("json"), Some("lead")),
            rig("glb", "unreal"),
            rig("json", "vrm"),
            query(Some("vrma"), None),
            ResultQuery { rig: Some("mixamo".into()), ..query(Some("vrma"), Some("lead")) },
            ResultQuery { root_bone: Some(true), ..query(Some("vrma"), Some("lead")) },
            root_bone("bvh"),
            root_bone("json"),
        ] {
            let error = OutputSpec::choose(&bad, &none, "json").unwrap_err();
            assert_eq!(error.code(), duodance_error_code::ErrorCode::InvalidParameter, "{bad:?}");
        }
        assert!(OutputSpec::choose(&rig("bvh", "mixamo"), &none, "json").is_ok());
        assert!(OutputSpec::choose(&root_bone("gltf"), &none, "json").is_ok());
        let vrma = ResultQuery { rig: Some("vrm".into()), ..query(Some("vrma"), Some("follow")) };
        assert_eq!(OutputSpec::choose(&vrma, &none, "json").unwrap().format, Format::Vrma(Dancer::Follow));
    }

    #[test]
    fn labels_differ_for_every_choice_and_the_defaults_keep_their_old_labels() {
        let formats = [
            Format::Json,
            Format::Gltf(None),
            Format::Glb(None),
            Format::Glb(Some(Dancer::Lead)),
            Format::Gltf(Some(Dancer::Follow)),
            Format::Bvh(Dancer::Lead),
            Format::Bvh(Dancer::Follow),
            Format::BvhZip,
            Format::Vrma(Dancer::Lead),
            Format::Vrma(Dancer::Follow),
        ];
        let mut labels = std::collections::HashSet::new();
        for format in formats {
            for root_motion in [RootMotion::World, RootMotion::InPlace] {
                for rig in [Rig::Smpl, Rig::Vrm, Rig::Mixamo] {
                    for (root_bone, skeleton_only) in [(false, false), (true, false), (false, true), (true, true)] {
                        let options = ExportOptions { root_motion, rig, root_bone, skeleton_only };
                        let spec = OutputSpec { format, options };
                        assert!(labels.insert(spec.label()), "{}", spec.label());
                    }
                }
            }
        }
        let plain = OutputSpec { format: Format::Glb(None), options: ExportOptions::default() };
        assert_eq!(plain.label(), "glb.world");
    }
}
