//! Reading a user character: the container (GLB, or glTF JSON whose buffers are `data:` URIs),
//! its node hierarchy and its rest pose.
//!
//! The rest pose is the pose the mesh is bound in: a node that is a skin joint rests at the
//! inverse of its inverse bind matrix (glTF: a vertex is `Σ w · world(joint) · IBM(joint) · v`,
//! so at `world = IBM⁻¹` the mesh shows as stored), every other node at its own transform below
//! its parent. Node translations and scales are kept; a file whose node rotations hold some
//! other pose (a first animation frame) still rests as it was bound. Scales are taken as
//! uniform (the mean of the three axes), which every humanoid exporter writes.

use base64::Engine as _;
use duodance_motion::rotation::{add, cross, normalize_or, scale, Mat3, Vec3};
use serde_json::Value;

use super::CharacterError;

/// A glTF document and its buffers' bytes, buffer by buffer.
#[derive(Debug, Clone)]
pub(crate) struct Document {
    pub json: Value,
    pub buffers: Vec<Vec<u8>>,
}

/// One node's own transform, decomposed: translation (parent units), rotation, uniform scale.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Local {
    pub translation: Vec3,
    pub rotation: Mat3,
    pub scale: f32,
}

/// Where a node rests in the scene: position (metres), rotation, uniform scale.
#[derive(Debug, Clone, Copy)]
pub(crate) struct World {
    pub position: Vec3,
    pub rotation: Mat3,
    pub scale: f32,
}

/// The node hierarchy of a document at rest.
#[derive(Debug, Clone)]
pub(crate) struct Hierarchy {
    pub names: Vec<Option<String>>,
    pub parents: Vec<Option<usize>>,
    /// Every node, parents before children.
    pub order: Vec<usize>,
    pub local: Vec<Local>,
    /// Rest rotation of each node relative to its parent (`world(parent)⁻¹ · world(node)`).
    pub rest_rotation: Vec<Mat3>,
    pub world: Vec<World>,
    /// Lowest point of the skinned meshes at rest (their `POSITION` bounds), metres; `None`
    /// without skinned meshes.
    pub lowest_vertex: Option<f32>,
}

/// Parses GLB bytes or glTF JSON text.
pub(crate) fn container(bytes: &[u8]) -> Result<Document, CharacterError> {
    if bytes.starts_with(b"glTF") {
        return glb(bytes);
    }
    let json: Value = serde_json::from_slice(bytes)
        .map_err(|e| CharacterError::NotGltf(format!("neither binary glTF nor glTF JSON ({e})")))?;
    let buffers = embedded_buffers(&json, None)?;
    Ok(Document { json, buffers })
}

fn glb(bytes: &[u8]) -> Result<Document, CharacterError> {
    let word = |at: usize| -> Option<u32> { Some(u32::from_le_bytes(bytes.get(at..at + 4)?.try_into().ok()?)) };
    let bad = |why: &str| CharacterError::NotGltf(format!("broken binary glTF: {why}"));
    if word(4) != Some(2) {
        return Err(bad("not version 2"));
    }
    let mut at = 12;
    let mut json = None;
    let mut bin = None;
    while at + 8 <= bytes.len() {
        let (length, kind) = (word(at).ok_or_else(|| bad("chunk header"))? as usize, &bytes[at + 4..at + 8]);
        let data = bytes.get(at + 8..at + 8 + length).ok_or_else(|| bad("a chunk runs past the end"))?;
        match kind {
            b"JSON" if json.is_none() => json = Some(data),
            b"BIN\0" if bin.is_none() => bin = Some(data.to_vec()),
            _ => {}
        }
        at += 8 + length;
    }
    let json: Value = serde_json::from_slice(json.ok_or_else(|| bad("no JSON chunk"))?)
        .map_err(|e| CharacterError::NotGltf(format!("its JSON chunk does not parse ({e})")))?;
    let buffers = embedded_buffers(&json, bin)?;
    Ok(Document { json, buffers })
}

/// The bytes of every buffer: the GLB's BIN chunk for a first buffer without a URI, else a
/// base64 `data:` URI. External files are refused: a request carries one file per character.
fn embedded_buffers(json: &Value, mut bin: Option<Vec<u8>>) -> Result<Vec<Vec<u8>>, CharacterError> {
    if !json.is_object() || !json["asset"].is_object() {
        return Err(CharacterError::NotGltf("the JSON has no glTF `asset`".into()));
    }
    let mut buffers = Vec::new();
    for (index, buffer) in json["buffers"].as_array().into_iter().flatten().enumerate() {
        let bytes = match buffer["uri"].as_str() {
            None if index == 0 => bin.take().ok_or_else(|| CharacterError::NotGltf("buffer 0 has no data".into()))?,
            None => return Err(CharacterError::NotGltf(format!("buffer {index} has no data"))),
            Some(uri) => decode_data_uri(uri).ok_or_else(|| {
                CharacterError::Unsupported(format!(
                    "buffer {index} refers to a separate file; embed it (GLB, or a data: URI)"
                ))
            })?,
        };
        let declared = buffer["byteLength"].as_u64().unwrap_or(0) as usize;
        if bytes.len() < declared {
            return Err(CharacterError::NotGltf(format!("buffer {index} is shorter than its byteLength")));
        }
        buffers.push(bytes);
    }
    for (index, image) in json["images"].as_array().into_iter().flatten().enumerate() {
        if image["uri"].as_str().is_some_and(|uri| !uri.starts_with("data:")) {
            return Err(CharacterError::Unsupported(format!(
                "image {index} refers to a separate file; embed it (GLB, or a data: URI)"
            )));
        }
    }
    for required in json["extensionsRequired"].as_array().into_iter().flatten() {
        let name = required.as_str().unwrap_or_default();
        if matches!(name, "KHR_draco_mesh_compression" | "EXT_meshopt_compression" | "KHR_mesh_quantization") {
            return Err(CharacterError::Unsupported(format!("the required extension {name}")));
        }
    }
    Ok(buffers)
}

fn decode_data_uri(uri: &str) -> Option<Vec<u8>> {
    let (head, data) = uri.strip_prefix("data:")?.split_once(',')?;
    head.ends_with(";base64").then(|| base64::engine::general_purpose::STANDARD.decode(data).ok())?
}

/// The floats of accessor `index` (component type FLOAT, not sparse), element by element.
pub(crate) fn read_floats(document: &Document, index: usize) -> Option<Vec<Vec<f32>>> {
    let accessor = &document.json["accessors"][index];
    if accessor["componentType"].as_u64()? != 5126 || accessor.get("sparse").is_some() {
        return None;
    }
    let width = match accessor["type"].as_str()? {
        "SCALAR" => 1,
        "VEC2" => 2,
        "VEC3" => 3,
        "VEC4" => 4,
        "MAT4" => 16,
        _ => return None,
    };
    let count = accessor["count"].as_u64()? as usize;
    let view = &document.json["bufferViews"][accessor["bufferView"].as_u64()? as usize];
    let bytes = document.buffers.get(view["buffer"].as_u64()? as usize)?;
    let start =
        view["byteOffset"].as_u64().unwrap_or(0) as usize + accessor["byteOffset"].as_u64().unwrap_or(0) as usize;
    let stride = view["byteStride"].as_u64().map_or(4 * width, |s| s as usize);
    (0..count)
        .map(|i| {
            (0..width)
                .map(|c| {
                    let at = start + i * stride + 4 * c;
                    Some(f32::from_le_bytes(bytes.get(at..at + 4)?.try_into().ok()?))
                })
                .collect()
        })
        .collect()
}

/// The node hierarchy and rest pose (see the module documentation).
pub(crate) fn hierarchy(document: &Document) -> Result<Hierarchy, CharacterError> {
    let json = &document.json;
    let nodes = json["nodes"].as_array().map(Vec::as_slice).unwrap_or_default();
    if nodes.is_empty() {
        return Err(CharacterError::NoHumanoidBones);
    }
    let count = nodes.len();
    let mut parents = vec![None; count];
    for (index, node) in nodes.iter().enumerate() {
        for child in node["children"].as_array().into_iter().flatten() {
            let child = child.as_u64().map(|c| c as usize).filter(|&c| c < count && c != index);
            let child = child.ok_or_else(|| CharacterError::Skeleton(format!("node {index} has a bad child")))?;
            if parents[child].replace(index).is_some() {
                return Err(CharacterError::Skeleton(format!("node {child} has two parents")));
            }
        }
    }
    let mut order: Vec<usize> = (0..count).filter(|&n| parents[n].is_none()).collect();
    let mut next = 0;
    while next < order.len() {
        let node = order[next];
        order.extend((0..count).filter(|&c| parents[c] == Some(node)));
        next += 1;
    }
    if order.len() != count {
        return Err(CharacterError::Skeleton("the node hierarchy has a cycle".into()));
    }
    let local: Vec<Local> = nodes.iter().enumerate().map(|(i, n)| local_transform(n, i)).collect::<Result<_, _>>()?;
    let bind = bind_rotations(document, count);
    let mut world = vec![World { position: [0.0; 3], rotation: Mat3::IDENTITY, scale: 1.0 }; count];
    let mut rest_rotation = vec![Mat3::IDENTITY; count];
    for &node in &order {
        let parent =
            parents[node].map_or(World { position: [0.0; 3], rotation: Mat3::IDENTITY, scale: 1.0 }, |p| world[p]);
        let own = &local[node];
        let rotation = bind[node].unwrap_or_else(|| parent.rotation.mul(&own.rotation));
        rest_rotation[node] = parent.rotation.transpose().mul(&rotation);
        world[node] = World {
            position: add(parent.position, parent.rotation.apply(scale(own.translation, parent.scale))),
            rotation,
            scale: parent.scale * own.scale,
        };
    }
    let names = nodes.iter().map(|n| n["name"].as_str().map(str::to_string)).collect();
    Ok(Hierarchy { names, parents, order, local, rest_rotation, world, lowest_vertex: lowest_skinned_vertex(json) })
}

/// A node's translation, rotation and uniform scale, from its matrix or its TRS.
fn local_transform(node: &Value, index: usize) -> Result<Local, CharacterError> {
    let numbers = |key: &str, n: usize| -> Option<Vec<f32>> {
        let values: Vec<f32> = node[key].as_array()?.iter().map(|v| v.as_f64().unwrap_or(f64::NAN) as f32).collect();
        (values.len() == n).then_some(values)
    };
    let local = if let Some(m) = numbers("matrix", 16) {
        // Column-major: columns 0–2 are the scaled axes, column 3 the translation.
        let columns = [0, 4, 8].map(|c| [m[c], m[c + 1], m[c + 2]]);
        let scales = columns.map(duodance_motion::rotation::norm);
        Local { translation: [m[12], m[13], m[14]], rotation: orthonormal(columns), scale: mean(scales) }
    } else {
        let t = numbers("translation", 3).unwrap_or(vec![0.0; 3]);
        let r = numbers("rotation", 4).unwrap_or(vec![0.0, 0.0, 0.0, 1.0]);
        let s = numbers("scale", 3).unwrap_or(vec![1.0; 3]);
        Local {
            translation: [t[0], t[1], t[2]],
            rotation: Mat3::from_quat([r[0], r[1], r[2], r[3]]),
            scale: mean([s[0], s[1], s[2]]),
        }
    };
    let finite = local.translation.iter().chain(local.rotation.0.iter().flatten()).all(|v| v.is_finite());
    if !finite || !local.scale.is_finite() || local.scale.abs() < 1e-6 {
        return Err(CharacterError::NonFinite(format!("node {index} has a non-finite or zero transform")));
    }
    Ok(local)
}

fn mean(values: [f32; 3]) -> f32 {
    values.iter().sum::<f32>() / 3.0
}

/// The rotation nearest to the matrix whose columns are `columns` (Gram–Schmidt of the first two,
/// the third their cross product).
fn orthonormal(columns: [Vec3; 3]) -> Mat3 {
    let x = normalize_or(columns[0], [1.0, 0.0, 0.0]);
    let y = normalize_or(
        duodance_motion::rotation::sub(columns[1], scale(x, duodance_motion::rotation::dot(x, columns[1]))),
        [0.0, 1.0, 0.0],
    );
    let z = cross(x, y);
    Mat3([[x[0], y[0], z[0]], [x[1], y[1], z[1]], [x[2], y[2], z[2]]])
}

/// The bind rotation of each skin joint: the rotation part of its inverse bind matrix' inverse
/// (the first skin that lists the joint decides).
fn bind_rotations(document: &Document, count: usize) -> Vec<Option<Mat3>> {
    let mut bind = vec![None; count];
    for skin in document.json["skins"].as_array().into_iter().flatten() {
        let Some(matrices) = skin["inverseBindMatrices"].as_u64().and_then(|a| read_floats(document, a as usize))
        else {
            continue;
        };
        for (joint, m) in skin["joints"].as_array().into_iter().flatten().zip(matrices) {
            let Some(joint) = joint.as_u64().map(|j| j as usize).filter(|&j| j < count) else { continue };
            if bind[joint].is_some() || m.iter().any(|v| !v.is_finite()) {
                continue;
            }
            // The inverse of a rotation-and-scale matrix has the transposed rotation.
            let columns = [0, 4, 8].map(|c| [m[c], m[c + 1], m[c + 2]]);
            bind[joint] = Some(orthonormal(columns).transpose());
        }
    }
    bind
}

/// The lowest `POSITION` bound of the skinned primitives (at bind, a skinned mesh's vertices are
/// in scene space).
fn lowest_skinned_vertex(json: &Value) -> Option<f32> {
    let mut lowest: Option<f32> = None;
    for node in json["nodes"].as_array().into_iter().flatten() {
        let (Some(mesh), Some(_)) = (node["mesh"].as_u64(), node["skin"].as_u64()) else { continue };
        for primitive in json["meshes"][mesh as usize]["primitives"].as_array().into_iter().flatten() {
            let Some(accessor) = primitive["attributes"]["POSITION"].as_u64() else { continue };
            if let Some(y) = json["accessors"][accessor as usize]["min"][1].as_f64() {
                lowest = Some(lowest.map_or(y as f32, |l| l.min(y as f32)));
            }
        }
    }
    lowest
}
