//! What a client gets back: the export format (`format` + `dancer` query, or `Accept`) and the
//! in-place option, and the one call that encodes a [`Dance`] (the export crate does the work).

use axum::http::{header, HeaderMap};
use bytes::Bytes;
use duodance_export::{encode, ExportOptions, Format, RootMotion};
use duodance_motion::Dance;

use super::problem::ApiError;

/// Media types a client may name in `Accept` instead of `format=`, and the format name each
/// stands for. (Single-dancer BVH needs `dancer=`, so it is reached through the query only.)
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
    /// Remove the couple's travel (root motion) so they dance around the origin.
    pub in_place: bool,
}

impl OutputSpec {
    /// From the query (which wins), else the first `Accept` type that names a format, else
    /// `default_format` (browsers and curl send `*/*` and get that).
    pub fn choose(
        format: Option<&str>,
        dancer: Option<&str>,
        in_place: Option<bool>,
        headers: &HeaderMap,
        default_format: &str,
    ) -> Result<Self, ApiError> {
        let name = format.or_else(|| format_from_accept(headers)).unwrap_or(default_format);
        let format = Format::parse(name, dancer)?;
        Ok(Self { format, in_place: in_place.unwrap_or(false) })
    }

    /// A short stable label of this encoding, e.g. `glb.world` or `bvh-lead.in-place`.
    pub fn label(&self) -> String {
        let format = match self.format {
            Format::Bvh(dancer) => format!("bvh-{}", dancer.name()),
            Format::BvhZip => "bvh-both".to_owned(),
            other => other.extension().to_owned(),
        };
        let placement = if self.in_place { "in-place" } else { "world" };
        format!("{format}.{placement}")
    }

    /// The encoded bytes.
    pub fn encode(&self, dance: &Dance) -> Result<Bytes, ApiError> {
        let root_motion = if self.in_place { RootMotion::InPlace } else { RootMotion::World };
        Ok(Bytes::from(encode(dance, self.format, &ExportOptions { root_motion })?))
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

    #[test]
    fn query_wins_over_accept_and_accept_over_the_default() {
        let glb = accept("model/gltf-binary;q=0.9, */*");
        let spec = OutputSpec::choose(Some("bvh"), Some("lead"), None, &glb, "json").unwrap();
        assert_eq!(spec.format, Format::Bvh(Dancer::Lead));
        assert_eq!(OutputSpec::choose(None, None, None, &glb, "json").unwrap().format, Format::Glb);
        assert_eq!(OutputSpec::choose(None, None, None, &accept("*/*"), "gltf").unwrap().format, Format::Gltf);
    }

    #[test]
    fn unknown_values_are_invalid_parameters() {
        let none = HeaderMap::new();
        for (format, dancer) in [(Some("fbx"), None), (Some("bvh"), Some("both2")), (Some("glb"), Some("lead"))] {
            let error = OutputSpec::choose(format, dancer, None, &none, "json").unwrap_err();
            assert_eq!(error.code(), duodance_error_code::ErrorCode::InvalidParameter, "{format:?} {dancer:?}");
        }
    }

    #[test]
    fn labels_differ_for_every_choice() {
        let formats = [
            Format::Json,
            Format::Gltf,
            Format::Glb,
            Format::Bvh(Dancer::Lead),
            Format::Bvh(Dancer::Follow),
            Format::BvhZip,
        ];
        let mut labels = std::collections::HashSet::new();
        for format in formats {
            for in_place in [false, true] {
                assert!(labels.insert(OutputSpec { format, in_place }.label()));
            }
        }
    }
}
