//! Request extractors whose every rejection is an [`ApiError`], so malformed input gets the same
//! problem+json answer as everything else: the upload (audio, dance documents) and the query.

use std::borrow::Cow;
use std::net::SocketAddr;

use axum::body::Body;
use axum::extract::rejection::{PathRejection, QueryRejection};
use axum::extract::{ConnectInfo, FromRequest, FromRequestParts, Multipart, Path, Query, Request};
use axum::http::header;
use bytes::{Bytes, BytesMut};
use futures_util::StreamExt;
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

use super::admission::UploadSlot;
use super::problem::ApiError;
use super::state::{AppState, Limits};
use duodance_engine::{GenerateError, GenerateOptions};

/// `Query<T>` answering malformed or unknown parameters with `invalid_parameter`.
#[derive(Debug, FromRequestParts)]
#[from_request(via(Query), rejection(ApiError))]
pub struct ApiQuery<T>(pub T);

impl From<QueryRejection> for ApiError {
    fn from(rejection: QueryRejection) -> Self {
        ApiError::invalid("query", shown(&rejection.body_text()))
    }
}

/// Longest piece of client input quoted in an error message, bytes: enough to recognise a
/// misspelt name, while a huge one cannot turn the error into a large response.
const MAX_QUOTED_BYTES: usize = 80;

/// `text` as quoted in an error message: cut to [`MAX_QUOTED_BYTES`] (at a character boundary).
fn shown(text: &str) -> String {
    if text.len() <= MAX_QUOTED_BYTES {
        return text.to_owned();
    }
    let cut = (0..=MAX_QUOTED_BYTES).rev().find(|&i| text.is_char_boundary(i)).unwrap_or(0);
    format!("{}… ({} bytes)", &text[..cut], text.len())
}

/// `Path<T>` answering a malformed path segment with `invalid_parameter`.
#[derive(Debug, FromRequestParts)]
#[from_request(via(Path), rejection(ApiError))]
pub struct ApiPath<T>(pub T);

impl From<PathRejection> for ApiError {
    fn from(rejection: PathRejection) -> Self {
        ApiError::invalid("path", rejection.body_text())
    }
}

/// The result's encoding: the whole query of `GET /v1/jobs/{id}/result`, and a part of
/// [`GenerationQuery`].
#[derive(Debug, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct ResultQuery {
    pub format: Option<String>,
    pub dancer: Option<String>,
    pub in_place: Option<bool>,
    pub rig: Option<String>,
    pub root_bone: Option<bool>,
    pub skeleton_only: Option<bool>,
}

/// Query of `POST /v1/dances` and `POST /v1/jobs`: the result's encoding (the keys of
/// [`ResultQuery`]) and the generation options (the fields of [`GenerateOptions`]; an absent
/// `seed` is 0, so the same upload maps to the same stored result). Any other key is refused
/// with `invalid_parameter`; the engine checks the ranges (`ResolvedRequest::resolve`).
#[derive(Debug, Default)]
pub struct GenerationQuery {
    pub output: ResultQuery,
    pub options: GenerateOptions,
}

impl<S: Send + Sync> FromRequestParts<S> for GenerationQuery {
    type Rejection = ApiError;

    async fn from_request_parts(parts: &mut axum::http::request::Parts, _state: &S) -> Result<Self, ApiError> {
        GenerationQuery::parse(parts.uri.query().unwrap_or(""))
    }
}

impl GenerationQuery {
    /// Splits the query's pairs between the two types by their field names, then reads each part
    /// as `Query<T>` would read a whole query.
    fn parse(query: &str) -> Result<Self, ApiError> {
        let output_keys = field_names(&ResultQuery::default());
        let (output, options): (Vec<_>, Vec<_>) =
            form_urlencoded::parse(query.as_bytes()).partition(|(key, _)| output_keys.iter().any(|k| k == key));
        // `loop` is written only when set (so unlooped dances keep their result keys).
        let option_keys = field_names(&GenerateOptions { loop_dance: Some(true), ..Default::default() });
        if let Some((unknown, _)) = options.iter().find(|(key, _)| !option_keys.iter().any(|k| k == key)) {
            return Err(ApiError::invalid("query", format!("unknown parameter `{}`", shown(unknown))));
        }
        Ok(GenerationQuery { output: from_pairs(&output)?, options: from_pairs(&options)? })
    }
}

/// The field names `value` serialises with: the keys a query may use for its type.
fn field_names<T: Serialize>(value: &T) -> Vec<String> {
    match serde_json::to_value(value) {
        Ok(serde_json::Value::Object(fields)) => fields.into_iter().map(|(name, _)| name).collect(),
        _ => Vec::new(),
    }
}

/// `T` from query pairs (already percent-decoded), encoded again and read by the same
/// deserializer as `Query<T>`.
fn from_pairs<T: DeserializeOwned>(pairs: &[(Cow<'_, str>, Cow<'_, str>)]) -> Result<T, ApiError> {
    let encoded = form_urlencoded::Serializer::new(String::new()).extend_pairs(pairs).finish();
    serde_urlencoded::from_str(&encoded).map_err(|e| ApiError::invalid("query", shown(&e.to_string())))
}

/// What a generation request uploads: the audio file, as the raw body (`audio/*`,
/// `application/ogg`, `video/mp4`, `application/octet-stream`, or no type) or the part `audio` of
/// `multipart/form-data`; and, in a multipart form only, the parts `lead` and `prefix`: JSON dance
/// documents whose motion the new dance keeps (read by `generation::read_motion`).
///
/// Holds one of the service's upload slots while it lives, so the memory taken by uploads is
/// bounded: with every slot taken the request is refused (503) once its body passes 64 KiB,
/// before the rest is read.
pub struct Upload {
    pub audio: Bytes,
    pub lead: Option<Bytes>,
    pub prefix: Option<Bytes>,
    /// The parts `lead_character` and `follow_character`: humanoid glTF/GLB/VRM characters to
    /// dance on (`POST /v1/dances` only; docs/characters.md).
    pub characters: [Option<Bytes>; 2],
    _slot: UploadSlot,
}

/// Extra bytes a multipart body may carry beyond its parts (boundaries, part headers).
pub(crate) const MULTIPART_OVERHEAD_BYTES: usize = 64 * 1024;

/// The parts of a multipart upload.
#[derive(Default)]
struct Parts {
    audio: Option<Bytes>,
    lead: Option<Bytes>,
    prefix: Option<Bytes>,
    lead_character: Option<Bytes>,
    follow_character: Option<Bytes>,
}

impl FromRequest<AppState> for Upload {
    type Rejection = ApiError;

    async fn from_request(request: Request, state: &AppState) -> Result<Self, ApiError> {
        let limits = &state.limits;
        let media_type = request
            .headers()
            .get(header::CONTENT_TYPE)
            .map(|v| v.to_str().unwrap_or("").to_ascii_lowercase())
            .unwrap_or_default();
        let essence = media_type.split(';').next().unwrap_or("").trim().to_string();
        let is_raw_audio = essence.is_empty()
            || essence.starts_with("audio/")
            || matches!(essence.as_str(), "application/octet-stream" | "application/ogg" | "video/mp4");
        if !is_raw_audio && essence != "multipart/form-data" {
            return Err(ApiError::UnsupportedMediaType(shown(&essence)));
        }
        let declared = request
            .headers()
            .get(header::CONTENT_LENGTH)
            .and_then(|v| v.to_str().ok())
            .and_then(|v| v.parse::<u64>().ok());
        let body_limit = if is_raw_audio { limits.max_body_bytes } else { limits.max_request_bytes() };
        if declared.is_some_and(|n| n > (body_limit + MULTIPART_OVERHEAD_BYTES) as u64) {
            return Err(ApiError::PayloadTooLarge { limit_bytes: body_limit });
        }
        let client =
            request.extensions().get::<ConnectInfo<SocketAddr>>().map(|ConnectInfo(peer)| peer.ip().to_canonical());
        let slot = state.upload_slots.admit(client);
        let counted = slot.clone();
        let request = request.map(|body| {
            Body::from_stream(body.into_data_stream().map(move |chunk| match chunk {
                Ok(chunk) if !counted.receive(chunk.len()) => Err(axum::Error::new("no upload slot is free")),
                other => other,
            }))
        });
        let overloaded = || {
            state.metrics.count_generation(GenerateError::Overloaded.code().as_str());
            ApiError::from(GenerateError::Overloaded)
        };
        let read = async {
            if is_raw_audio {
                let audio = read_limited(request.into_body().into_data_stream(), limits.max_body_bytes).await?;
                Ok(Parts { audio: Some(audio), ..Parts::default() })
            } else {
                let multipart = Multipart::from_request(request, state)
                    .await
                    .map_err(|e| ApiError::invalid("body", e.body_text()))?;
                read_multipart(multipart, limits).await
            }
        };
        // A stalled or trickling client would otherwise hold its slot for as long as it keeps
        // the connection.
        let timeout = limits.upload_timeout;
        let parts = tokio::select! {
            read = tokio::time::timeout(timeout, read) => {
                match read.map_err(|_| ApiError::UploadTimeout { limit_s: timeout.as_secs() })? {
                    // The body stream failed because the upload got no slot.
                    Err(_) if slot.refused() => return Err(overloaded()),
                    read => read?,
                }
            }
            () = slot.cut_off() => {
                state.metrics.count_slow_upload();
                tracing::info!(client = ?client, "upload cut off: it arrived below the minimum rate");
                return Err(ApiError::UploadTooSlow { min_bytes_per_s: slot.min_bytes_per_s() });
            }
        };
        if !slot.finish_reading() {
            return Err(overloaded());
        }
        let audio = parts
            .audio
            .ok_or_else(|| ApiError::invalid("audio", "multipart/form-data without a part named `audio`"))?;
        let characters = [parts.lead_character, parts.follow_character];
        Ok(Self { audio, lead: parts.lead, prefix: parts.prefix, characters, _slot: slot })
    }
}

/// Collects a body stream, refusing it as soon as it passes `limit` bytes.
async fn read_limited<S, E>(mut stream: S, limit: usize) -> Result<Bytes, ApiError>
where
    S: futures_util::Stream<Item = Result<Bytes, E>> + Unpin,
    E: std::fmt::Display,
{
    let mut collected = BytesMut::new();
    while let Some(chunk) = stream.next().await {
        let chunk = chunk.map_err(|e| ApiError::invalid("body", format!("reading the upload: {e}")))?;
        if collected.len() + chunk.len() > limit {
            return Err(ApiError::PayloadTooLarge { limit_bytes: limit });
        }
        collected.extend_from_slice(&chunk);
    }
    Ok(collected.freeze())
}

/// The parts `audio` (at most `max_body_bytes`), `lead`, `prefix`, `lead_character` and
/// `follow_character` (at most `max_motion_bytes` each). Any other part, or a part sent twice,
/// is refused: a misspelt part is not ignored.
async fn read_multipart(mut multipart: Multipart, limits: &Limits) -> Result<Parts, ApiError> {
    // axum refuses a body beyond the whole request's limit (the `DefaultBodyLimit` layer).
    let body_error = |e| multipart_error(e, limits.max_request_bytes());
    let mut parts = Parts::default();
    while let Some(mut field) = multipart.next_field().await.map_err(body_error)? {
        let name = field.name().unwrap_or("").to_owned();
        let (slot, limit) = match name.as_str() {
            "audio" => (&mut parts.audio, limits.max_body_bytes),
            "lead" => (&mut parts.lead, limits.max_motion_bytes),
            "prefix" => (&mut parts.prefix, limits.max_motion_bytes),
            // A character shares the dance documents' limit (and the body's).
            "lead_character" => (&mut parts.lead_character, limits.max_motion_bytes),
            "follow_character" => (&mut parts.follow_character, limits.max_motion_bytes),
            _ => {
                return Err(ApiError::invalid(
                    "body",
                    format!(
                        "unknown part `{}` (expected audio, lead, prefix, lead_character, follow_character)",
                        shown(&name)
                    ),
                ))
            }
        };
        if slot.is_some() {
            return Err(ApiError::invalid(name, "the part is sent more than once"));
        }
        let mut collected = BytesMut::new();
        while let Some(chunk) = field.chunk().await.map_err(body_error)? {
            if collected.len() + chunk.len() > limit {
                return Err(ApiError::PayloadTooLarge { limit_bytes: limit });
            }
            collected.extend_from_slice(&chunk);
        }
        *slot = Some(collected.freeze());
    }
    Ok(parts)
}

fn multipart_error(error: axum::extract::multipart::MultipartError, limit: usize) -> ApiError {
    if error.status() == axum::http::StatusCode::PAYLOAD_TOO_LARGE {
        ApiError::PayloadTooLarge { limit_bytes: limit }
    } else {
        ApiError::invalid("body", error.body_text())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn query(s: &str) -> Result<GenerationQuery, ApiError> {
        GenerationQuery::parse(s)
    }

    #[test]
    fn options_take_the_query_values_and_default_the_seed_to_zero() {
        let query =
            query("steps=4&guidance=1.5&start_s=2&duration_s=8&model=tiny-test&format=glb&in_place=true").unwrap();
        assert_eq!((query.output.format.as_deref(), query.output.in_place), (Some("glb"), Some(true)));
        let options = query.options;
        assert_eq!(options.steps, Some(4));
        assert_eq!(options.guidance, Some(1.5));
        assert_eq!(options.duration_s, Some(8.0));
        assert_eq!(options.model.as_deref(), Some("tiny-test"));
        assert_eq!(options.seed, 0);
        assert_eq!(options.loop_dance, None);
        let looped = self::query("loop=true&cleanup=false&beat_sync=false").unwrap().options;
        assert_eq!((looped.loop_dance, looped.cleanup, looped.beat_sync), (Some(true), Some(false), Some(false)));
        assert!(self::query("loop=maybe").is_err());
    }

    #[test]
    fn unknown_or_malformed_parameters_are_rejected() {
        for bad in ["stpes=4", "steps=four", "seed=-1", "in_place=maybe", "steps=1&steps=2", "format=json&format=glb"] {
            let error = query(bad).unwrap_err();
            assert_eq!(error.code(), duodance_error_code::ErrorCode::InvalidParameter, "{bad}");
        }
        assert!(query("").is_ok());
        assert_eq!(query("seed=7&model=a%2Db").unwrap().options.model.as_deref(), Some("a-b"));
    }

    #[test]
    fn client_input_quoted_in_errors_is_cut_short() {
        // As long as a URI may be (hyper refuses longer ones before the router).
        let long_name = "x".repeat(60 * 1024);
        let error = query(&format!("{long_name}=1")).unwrap_err();
        assert!(error.to_string().len() < 1024, "{} bytes", error.to_string().len());
        assert_eq!(shown("lead"), "lead");
        // Never splits a character: 79 ASCII bytes then a 2-byte one straddling the cut.
        let text = format!("{}é{}", "a".repeat(79), "b".repeat(100));
        assert!(shown(&text).starts_with(&"a".repeat(79)));
    }
}
