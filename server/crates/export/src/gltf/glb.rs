//! The binary glTF container: a 12-byte header, a JSON chunk and a BIN chunk (glTF 2.0 §4.4).

use crate::error::ExportError;

const MAGIC: &[u8; 4] = b"glTF";
const VERSION: u32 = 2;
const CHUNK_JSON: &[u8; 4] = b"JSON";
const CHUNK_BIN: &[u8; 4] = b"BIN\0";

/// `json` padded with spaces and `bin` padded with zeros to 4 bytes, as the spec requires.
pub fn container(json: &[u8], bin: &[u8]) -> Result<Vec<u8>, ExportError> {
    let padded = |n: usize| n.div_ceil(4) * 4;
    let total = 12 + 8 + padded(json.len()) + 8 + padded(bin.len());
    let length = |n: usize| u32::try_from(n).map_err(|_| ExportError::TooLarge { bytes: total });
    let mut glb = Vec::with_capacity(total);
    glb.extend_from_slice(MAGIC);
    glb.extend_from_slice(&VERSION.to_le_bytes());
    glb.extend_from_slice(&length(total)?.to_le_bytes());
    for (kind, data, fill) in [(CHUNK_JSON, json, b' '), (CHUNK_BIN, bin, 0u8)] {
        glb.extend_from_slice(&length(padded(data.len()))?.to_le_bytes());
        glb.extend_from_slice(kind);
        glb.extend_from_slice(data);
        glb.resize(glb.len() + padded(data.len()) - data.len(), fill);
    }
    Ok(glb)
}
