//! Content-addressed results: a dance is stored once under the sha256 of everything that
//! determines it, and served with an `ETag` per encoding and immutable caching headers.

use axum::http::{header, HeaderMap, HeaderValue, StatusCode};
use axum::response::{IntoResponse, Response};
use bytes::Bytes;
use duodance_motion::Dance;
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

use super::metrics::{Stage, StageClock};
use super::output::OutputSpec;
use super::problem::ApiError;
use super::state::AppState;
use crate::pipeline::{GenerateOptions, GivenDance, GivenMotion, ModelInfo};
use crate::store::StoreKey;

/// Bumped when the stored representation or the hashed fields change, so old entries are never
/// served for a new meaning. 2: given motion (`lead`, `prefix`, `prefix_s`).
const RESULT_SCHEMA: u32 = 2;

/// Stored dances never change (the key is their content address): caches may keep them forever.
const IMMUTABLE: &str = "public, max-age=31536000, immutable";

/// sha256 (hex) of the audio bytes, the model name and version, the fully resolved options
/// (seed included) and the given dance documents' bytes. Equal keys ⇒ byte-identical dances
/// (pipeline determinism contract).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(transparent)]
pub struct ResultKey(String);

impl ResultKey {
    /// `options` must be resolved (no `None` that a model default would fill), or equal requests
    /// written differently would get different keys.
    pub fn compute(audio: &[u8], model: &ModelInfo, options: &GenerateOptions, motion: &GivenMotion) -> Self {
        #[derive(Serialize)]
        struct Hashed<'a> {
            schema: u32,
            audio_sha256: String,
            model: &'a str,
            model_version: &'a str,
            options: &'a GenerateOptions,
            lead_sha256: Option<&'a str>,
            prefix_sha256: Option<&'a str>,
        }
        fn digest(given: &Option<GivenDance>) -> Option<&str> {
            given.as_ref().map(|g| g.sha256.as_str())
        }
        let hashed = Hashed {
            schema: RESULT_SCHEMA,
            audio_sha256: hex::encode(Sha256::digest(audio)),
            model: &model.name,
            model_version: &model.version,
            options,
            lead_sha256: digest(&motion.lead),
            prefix_sha256: digest(&motion.prefix),
        };
        let canonical = serde_json::to_vec(&hashed).expect("plain data always serialises");
        Self(hex::encode(Sha256::digest(canonical)))
    }

    /// A key read back from a job record; `None` if it is not a sha256 hex digest.
    pub fn parse(hex_digest: &str) -> Option<Self> {
        (hex_digest.len() == 64 && hex_digest.bytes().all(|b| b.is_ascii_hexdigit() && !b.is_ascii_uppercase()))
            .then(|| Self(hex_digest.to_owned()))
    }

    pub fn as_str(&self) -> &str {
        &self.0
    }

    fn store_key(&self) -> StoreKey {
        StoreKey::new(format!("results/{}.dance.json", self.0)).expect("a hex digest is a valid key")
    }

    /// The entity tag of one encoding of this result.
    fn etag(&self, spec: &OutputSpec) -> String {
        format!("\"{}.{}\"", self.0, spec.label())
    }
}

/// The stored dance, if this result was generated before.
pub async fn load(state: &AppState, key: &ResultKey) -> Result<Option<Dance>, ApiError> {
    let clock = StageClock::start();
    let stored = state.store.get(&key.store_key()).await?;
    state.metrics.observe_stage(Stage::Store, clock.lap());
    stored
        .map(|bytes| {
            serde_json::from_slice(&bytes)
                .map_err(|e| ApiError::Internal(format!("stored result {} is unreadable: {e}", key.as_str())))
        })
        .transpose()
}

pub async fn save(state: &AppState, key: &ResultKey, dance: &Dance) -> Result<(), ApiError> {
    let clock = StageClock::start();
    let bytes = serde_json::to_vec(dance).map_err(|e| ApiError::Internal(format!("serialising a dance: {e}")))?;
    state.store.put(&key.store_key(), Bytes::from(bytes)).await?;
    state.metrics.observe_stage(Stage::Store, clock.lap());
    Ok(())
}

/// Whether the client's `If-None-Match` already holds this encoding (then answer 304).
pub fn client_has(headers: &HeaderMap, key: &ResultKey, spec: &OutputSpec) -> bool {
    let etag = key.etag(spec);
    headers
        .get_all(header::IF_NONE_MATCH)
        .iter()
        .filter_map(|v| v.to_str().ok())
        .any(|value| value.split(',').map(str::trim).any(|tag| tag == "*" || tag.trim_start_matches("W/") == etag))
}

/// `304 Not Modified` for a client that has this encoding.
pub fn not_modified(key: &ResultKey, spec: &OutputSpec) -> Response {
    let mut response = StatusCode::NOT_MODIFIED.into_response();
    set_cache_headers(response.headers_mut(), key, spec);
    response
}

/// The encoded dance with its caching headers; `from_store` says whether it was generated now.
pub fn dance_response(
    state: &AppState,
    dance: &Dance,
    key: &ResultKey,
    spec: &OutputSpec,
    from_store: bool,
) -> Result<Response, ApiError> {
    let clock = StageClock::start();
    let body = spec.encode(dance)?;
    state.metrics.observe_stage(Stage::Encode, clock.lap());
    let mut response = body.into_response();
    let headers = response.headers_mut();
    headers.insert(header::CONTENT_TYPE, HeaderValue::from_static(spec.format.content_type()));
    let filename = format!("inline; filename=\"dance-{}.{}\"", &key.as_str()[..12], spec.format.extension());
    headers.insert(header::CONTENT_DISPOSITION, HeaderValue::from_str(&filename).expect("ASCII"));
    headers.insert("x-duodance-cache", HeaderValue::from_static(if from_store { "hit" } else { "miss" }));
    set_cache_headers(headers, key, spec);
    Ok(response)
}

fn set_cache_headers(headers: &mut HeaderMap, key: &ResultKey, spec: &OutputSpec) {
    headers.insert(header::ETAG, HeaderValue::from_str(&key.etag(spec)).expect("hex and label are ASCII"));
    headers.insert(header::CACHE_CONTROL, HeaderValue::from_static(IMMUTABLE));
    headers.insert("x-duodance-result", HeaderValue::from_str(key.as_str()).expect("hex is ASCII"));
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pipeline::MotionPart;
    use duodance_export::Format;

    fn model(version: &str) -> ModelInfo {
        ModelInfo {
            name: "m".into(),
            version: version.into(),
            description: String::new(),
            feature_set: "mel+rhythm".into(),
            default: true,
            steps: 50,
            eta: 0.0,
            guidance: 2.0,
            early_guidance: None,
            distillation: None,
        }
    }

    #[test]
    fn every_input_of_a_dance_changes_its_key() {
        let options = GenerateOptions { seed: 1, steps: Some(50), ..Default::default() };
        let none = GivenMotion::default();
        let base = ResultKey::compute(b"audio", &model("1"), &options, &none);
        assert_eq!(base, ResultKey::compute(b"audio", &model("1"), &options.clone(), &none));
        assert_ne!(base, ResultKey::compute(b"audio!", &model("1"), &options, &none));
        assert_ne!(base, ResultKey::compute(b"audio", &model("2"), &options, &none));
        assert_ne!(
            base,
            ResultKey::compute(b"audio", &model("1"), &GenerateOptions { seed: 2, ..options.clone() }, &none)
        );
        assert_ne!(
            base,
            ResultKey::compute(b"audio", &model("1"), &GenerateOptions { steps: Some(49), ..options.clone() }, &none)
        );
        // A given dance is an input like the audio: by its bytes, and by the part it came in.
        let document = |frames| {
            let dance = duodance_export::synthetic::synthetic_duet(frames);
            let bytes = duodance_export::encode(&dance, Format::Json, &Default::default()).unwrap();
            GivenDance::read(MotionPart::Lead, &bytes, 60.0).unwrap()
        };
        let lead = |given| GivenMotion { lead: Some(given), prefix: None };
        let reactive = ResultKey::compute(b"audio", &model("1"), &options, &lead(document(10)));
        assert_ne!(base, reactive);
        assert_eq!(reactive, ResultKey::compute(b"audio", &model("1"), &options, &lead(document(10))));
        assert_ne!(reactive, ResultKey::compute(b"audio", &model("1"), &options, &lead(document(11))));
        let continued = GivenMotion { lead: None, prefix: Some(document(10)) };
        assert_ne!(reactive, ResultKey::compute(b"audio", &model("1"), &options, &continued));
        assert!(ResultKey::parse(base.as_str()).is_some());
        assert!(ResultKey::parse("../../etc/passwd").is_none());
    }

    #[test]
    fn if_none_match_matches_only_the_same_encoding() {
        let key = ResultKey::compute(b"a", &model("1"), &GenerateOptions::default(), &GivenMotion::default());
        let json = OutputSpec { format: Format::Json, in_place: false };
        let glb = OutputSpec { format: Format::Glb, ..json };
        let mut headers = HeaderMap::new();
        headers.insert(header::IF_NONE_MATCH, HeaderValue::from_str(&format!("\"x\", W/{}", key.etag(&json))).unwrap());
        assert!(client_has(&headers, &key, &json));
        assert!(!client_has(&headers, &key, &glb));
        assert!(!client_has(&HeaderMap::new(), &key, &json));
    }
}
