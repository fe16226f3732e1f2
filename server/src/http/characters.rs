//! The dance on the user's own characters (`POST /v1/dances` with the multipart parts
//! `lead_character` / `follow_character`): the characters read before any work is queued (422
//! `invalid_character` naming the dancer and what is wrong), the dance generated as usual, then
//! retargeted and written as one GLB holding both characters (docs/characters.md).

use axum::http::{header, HeaderValue};
use axum::response::{IntoResponse, Response};
use bytes::Bytes;
use duodance_export::{Character, ExportError, ExportOptions, Format};
use duodance_motion::Dance;

use super::output::OutputSpec;
use super::problem::ApiError;
use super::results::ResultKey;

/// The characters read (lead, follow; `None`: our mannequin), or `None` when none was sent.
pub type Characters = Option<[Option<Character>; 2]>;

/// Reads the parts on a blocking thread (a character is up to tens of MB of glTF to parse).
/// The output must be the default `format=glb` of both dancers: the GLB holds the characters.
pub async fn read(parts: [Option<Bytes>; 2], spec: &OutputSpec) -> Result<Characters, ApiError> {
    if parts.iter().all(Option::is_none) {
        return Ok(None);
    }
    if spec.format != Format::Glb(None) || spec.options != ExportOptions::default() {
        return Err(ApiError::invalid(
            "format",
            "a dance on characters is one GLB of both: format=glb without dancer, rig, in_place, root_bone or \
             skeleton_only",
        ));
    }
    let parse = move || -> Result<[Option<Character>; 2], ExportError> {
        let [lead, follow] = parts;
        let read = |dancer: &'static str, bytes: Option<Bytes>| {
            bytes.map(|b| Character::parse(&b).map_err(|error| ExportError::Character { dancer, error })).transpose()
        };
        Ok([read("lead", lead)?, read("follow", follow)?])
    };
    let characters = tokio::task::spawn_blocking(parse)
        .await
        .map_err(|e| ApiError::Internal(format!("reading the characters: {e}")))??;
    Ok(Some(characters))
}

/// The GLB of `dance` on `characters`, encoded on a blocking thread. Not cached: the stored
/// result is the dance; its ETag names the plain encodings only.
pub async fn response(dance: Dance, characters: [Option<Character>; 2], key: &ResultKey) -> Result<Response, ApiError> {
    let encode = move || {
        let [lead, follow] = &characters;
        duodance_export::encode_on_characters(&dance, lead.as_ref(), follow.as_ref()).map(|(bytes, _)| bytes)
    };
    let bytes = tokio::task::spawn_blocking(encode)
        .await
        .map_err(|e| ApiError::Internal(format!("retargeting onto the characters: {e}")))??;
    let mut response = Bytes::from(bytes).into_response();
    let headers = response.headers_mut();
    headers.insert(header::CONTENT_TYPE, HeaderValue::from_static("model/gltf-binary"));
    let filename = format!("inline; filename=\"dance-{}-characters.glb\"", &key.as_str()[..12]);
    headers.insert(header::CONTENT_DISPOSITION, HeaderValue::from_str(&filename).expect("ASCII"));
    headers.insert(header::CACHE_CONTROL, HeaderValue::from_static("no-store"));
    headers.insert("x-duodance-result", HeaderValue::from_str(key.as_str()).expect("hex is ASCII"));
    Ok(response)
}
