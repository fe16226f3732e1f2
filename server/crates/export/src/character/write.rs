//! One GLB of both characters and their dance: the two documents merged (every index offset,
//! their buffers concatenated into the one BIN chunk), each character's scene under a node named
//! after its role (`lead`, `follow`) that turns it to face +Z and puts its floor at y = 0, and
//! three animations, `dance` (both), `lead` and `follow`, a keyframe per frame, LINEAR.
//!
//! Kept: nodes, meshes, skins, materials, textures, images, samplers, cameras, and the
//! extensions of materials and textures. Dropped: the characters' own animations, the documents'
//! root extensions (the VRM model data, lights) and node and primitive extensions, whose indices
//! point into them. The humanoid bones and every skin joint rest as the meshes are bound
//! ([`super::read`]), so a viewer that does not play the animation shows the characters at rest.

use duodance_motion::Dance;
use serde_json::{json, Map, Value};

use super::read::Document;
use super::retarget::{node_tracks, Retargeted};
use super::Character;
use crate::error::ExportError;
use crate::gltf::{hemisphere_continuous, key_frames};

/// The document being written and its BIN chunk.
struct Out {
    json: Map<String, Value>,
    bin: Vec<u8>,
}

const ARRAYS: [&str; 11] = [
    "accessors",
    "bufferViews",
    "images",
    "materials",
    "meshes",
    "nodes",
    "samplers",
    "skins",
    "textures",
    "cameras",
    "animations",
];

impl Out {
    fn array(&mut self, name: &str) -> &mut Vec<Value> {
        let value = self.json.entry(name.to_string()).or_insert_with(|| Value::Array(Vec::new()));
        value.as_array_mut().expect("an array")
    }

    fn len(&self, name: &str) -> usize {
        self.json.get(name).and_then(Value::as_array).map_or(0, Vec::len)
    }

    fn pad(&mut self) {
        self.bin.resize(self.bin.len().div_ceil(4) * 4, 0);
    }

    /// An accessor of float `values` (`kind`: SCALAR, VEC3, VEC4), with bounds when asked.
    fn floats(&mut self, values: &[f32], kind: &str, bounds: bool) -> usize {
        self.pad();
        let width = match kind {
            "SCALAR" => 1,
            "VEC3" => 3,
            _ => 4,
        };
        let view = self.len("bufferViews");
        let offset = self.bin.len();
        self.bin.extend(values.iter().flat_map(|v| v.to_le_bytes()));
        self.array("bufferViews").push(json!({ "buffer": 0, "byteOffset": offset, "byteLength": 4 * values.len() }));
        let mut accessor =
            json!({ "bufferView": view, "componentType": 5126, "count": values.len() / width, "type": kind });
        if bounds {
            let column = |c: usize| values.iter().skip(c).step_by(width).copied();
            let min: Vec<f32> = (0..width).map(|c| column(c).fold(f32::INFINITY, f32::min)).collect();
            let max: Vec<f32> = (0..width).map(|c| column(c).fold(f32::NEG_INFINITY, f32::max)).collect();
            accessor["min"] = json!(min);
            accessor["max"] = json!(max);
        }
        let index = self.len("accessors");
        self.array("accessors").push(accessor);
        index
    }
}

/// Adds `by` to the index at `value[key]`, if there is one.
fn shift(value: &mut Value, key: &str, by: usize) {
    if let Some(index) = value.get(key).and_then(Value::as_u64) {
        value[key] = json!(index as usize + by);
    }
}

/// Adds `by` to every `key` index in `value`, at any depth (texture references in materials and
/// their extensions are all `index`).
fn shift_all(value: &mut Value, key: &str, by: usize) {
    match value {
        Value::Object(map) => {
            for (name, inner) in map.iter_mut() {
                if name == key && inner.is_u64() {
                    *inner = json!(inner.as_u64().unwrap() as usize + by);
                } else {
                    shift_all(inner, key, by);
                }
            }
        }
        Value::Array(items) => items.iter_mut().for_each(|item| shift_all(item, key, by)),
        _ => {}
    }
}

/// Copies `character`'s document into `out`; returns its scene's root nodes, in `out`'s indices,
/// split into skinned-mesh nodes (which stay scene roots) and the rest.
fn merge(out: &mut Out, character: &Character) -> (Vec<usize>, Vec<usize>) {
    let Document { json: source, buffers } = &character.document;
    let base = |out: &Out, name: &str| out.len(name);
    let (accessors, views, images, materials, meshes, nodes, samplers, skins, textures, cameras) = (
        base(out, "accessors"),
        base(out, "bufferViews"),
        base(out, "images"),
        base(out, "materials"),
        base(out, "meshes"),
        base(out, "nodes"),
        base(out, "samplers"),
        base(out, "skins"),
        base(out, "textures"),
        base(out, "cameras"),
    );
    let mut buffer_starts = Vec::new();
    for bytes in buffers {
        out.pad();
        buffer_starts.push(out.bin.len());
        out.bin.extend_from_slice(bytes);
    }
    let items = |name: &str| source[name].as_array().cloned().unwrap_or_default();
    for mut view in items("bufferViews") {
        let buffer = view["buffer"].as_u64().unwrap_or(0) as usize;
        let offset = view["byteOffset"].as_u64().unwrap_or(0) as usize;
        view["buffer"] = json!(0);
        view["byteOffset"] = json!(buffer_starts.get(buffer).copied().unwrap_or(0) + offset);
        out.array("bufferViews").push(view);
    }
    for mut accessor in items("accessors") {
        shift(&mut accessor, "bufferView", views);
        if let Some(sparse) = accessor.get_mut("sparse") {
            shift(&mut sparse["indices"], "bufferView", views);
            shift(&mut sparse["values"], "bufferView", views);
        }
        out.array("accessors").push(accessor);
    }
    for mut image in items("images") {
        shift(&mut image, "bufferView", views);
        out.array("images").push(image);
    }
    for sampler in items("samplers") {
        out.array("samplers").push(sampler);
    }
    for camera in items("cameras") {
        out.array("cameras").push(camera);
    }
    for mut texture in items("textures") {
        shift(&mut texture, "sampler", samplers);
        shift(&mut texture, "source", images);
        if let Some(extensions) = texture.get_mut("extensions").and_then(Value::as_object_mut) {
            extensions.values_mut().for_each(|e| shift(e, "source", images));
        }
        out.array("textures").push(texture);
    }
    for mut material in items("materials") {
        shift_all(&mut material, "index", textures);
        out.array("materials").push(material);
    }
    for mut mesh in items("meshes") {
        for primitive in mesh.get_mut("primitives").and_then(Value::as_array_mut).into_iter().flatten() {
            if let Some(attributes) = primitive.get_mut("attributes").and_then(Value::as_object_mut) {
                attributes.values_mut().for_each(|a| *a = json!(a.as_u64().unwrap_or(0) as usize + accessors));
            }
            shift(primitive, "indices", accessors);
            shift(primitive, "material", materials);
            for target in primitive.get_mut("targets").and_then(Value::as_array_mut).into_iter().flatten() {
                if let Some(target) = target.as_object_mut() {
                    target.values_mut().for_each(|a| *a = json!(a.as_u64().unwrap_or(0) as usize + accessors));
                }
            }
            if let Some(primitive) = primitive.as_object_mut() {
                primitive.remove("extensions");
            }
        }
        out.array("meshes").push(mesh);
    }
    let mut joints = vec![false; character.hierarchy.parents.len()];
    for mut skin in items("skins") {
        for joint in skin["joints"].as_array().into_iter().flatten().filter_map(Value::as_u64) {
            if let Some(j) = joints.get_mut(joint as usize) {
                *j = true;
            }
        }
        shift(&mut skin, "inverseBindMatrices", accessors);
        shift(&mut skin, "skeleton", nodes);
        if let Some(list) = skin.get_mut("joints").and_then(Value::as_array_mut) {
            list.iter_mut().for_each(|j| *j = json!(j.as_u64().unwrap_or(0) as usize + nodes));
        }
        out.array("skins").push(skin);
    }
    let hierarchy = &character.hierarchy;
    let humanoid: Vec<bool> =
        (0..joints.len()).map(|n| joints[n] || character.bones.nodes.contains(&Some(n))).collect();
    for (index, mut node) in items("nodes").into_iter().enumerate() {
        if let Some(children) = node.get_mut("children").and_then(Value::as_array_mut) {
            children.iter_mut().for_each(|c| *c = json!(c.as_u64().unwrap_or(0) as usize + nodes));
        }
        shift(&mut node, "mesh", meshes);
        shift(&mut node, "skin", skins);
        shift(&mut node, "camera", cameras);
        if let Some(map) = node.as_object_mut() {
            map.remove("extensions");
            if humanoid[index] {
                // Rest as bound: the animation sets these nodes' rotations relative to it.
                let local = &hierarchy.local[index];
                if map.remove("matrix").is_some() {
                    map.insert("translation".into(), json!(local.translation));
                    map.insert("scale".into(), json!([local.scale, local.scale, local.scale]));
                }
                map.insert("rotation".into(), json!(hierarchy.rest_rotation[index].to_quat()));
            }
        }
        out.array("nodes").push(node);
    }
    let scene = source["scene"].as_u64().unwrap_or(0) as usize;
    let roots: Vec<usize> = match source["scenes"][scene]["nodes"].as_array() {
        Some(list) => list.iter().filter_map(Value::as_u64).map(|n| n as usize).collect(),
        None => (0..hierarchy.parents.len()).filter(|&n| hierarchy.parents[n].is_none()).collect(),
    };
    let skinned = |n: &usize| source["nodes"][*n]["skin"].is_u64() && source["nodes"][*n]["children"].is_null();
    let (meshes_at_root, others): (Vec<usize>, Vec<usize>) = roots.into_iter().partition(skinned);
    (meshes_at_root.into_iter().map(|n| n + nodes).collect(), others.into_iter().map(|n| n + nodes).collect())
}

/// Every extension name used anywhere below `value`.
fn extensions_in(value: &Value, names: &mut Vec<String>) {
    match value {
        Value::Object(map) => {
            for (key, inner) in map {
                if key == "extensions" {
                    for name in inner.as_object().into_iter().flat_map(|e| e.keys()) {
                        if !names.contains(name) {
                            names.push(name.clone());
                        }
                    }
                }
                extensions_in(inner, names);
            }
        }
        Value::Array(items) => items.iter().for_each(|item| extensions_in(item, names)),
        _ => {}
    }
}

/// The GLB (see the module documentation).
pub(super) fn glb(dance: &Dance, retargeted: &Retargeted, characters: [&Character; 2]) -> Result<Vec<u8>, ExportError> {
    let mut out = Out { json: Map::new(), bin: Vec::new() };
    out.json.insert(
        "asset".into(),
        json!({ "version": "2.0", "generator": format!("DuoDance {}", env!("CARGO_PKG_VERSION")) }),
    );
    for name in ARRAYS {
        out.array(name);
    }
    let mut scene_nodes = Vec::new();
    let mut tracks = Vec::new();
    let motions = [&retargeted.dance.lead, &retargeted.dance.follow];
    for (side, (role, character)) in ["lead", "follow"].into_iter().zip(characters).enumerate() {
        let node_base = out.len("nodes");
        let (skinned, roots) = merge(&mut out, character);
        let unturn = character.facing.transpose().to_quat();
        let wrapper = out.len("nodes");
        out.array("nodes").push(json!({
            "name": role,
            "translation": [0.0, -character.floor, 0.0],
            "rotation": unturn,
            "children": roots,
        }));
        scene_nodes.push(wrapper);
        scene_nodes.extend(skinned);
        let node_tracks = node_tracks(character, motions[side], &retargeted.swings[side]);
        tracks.push((role, node_base, node_tracks));
    }
    let frames = retargeted.dance.frame_count();
    let keys = key_frames(&retargeted.dance);
    let times: Vec<f32> = (0..keys.len()).map(|k| k as f32 / dance.fps).collect();
    let input = out.floats(&times, "SCALAR", true);
    let mut per_role = Vec::new();
    for (role, node_base, node_tracks) in &tracks {
        let mut channels: Vec<(usize, &str, usize)> = Vec::new();
        for (node, rotations) in &node_tracks.rotations {
            channels.push((
                node + node_base,
                "rotation",
                out.floats(&hemisphere_continuous(keys.iter().map(|&f| rotations[f])), "VEC4", false),
            ));
        }
        let (hips, translations) = &node_tracks.hips;
        let flat: Vec<f32> = keys.iter().flat_map(|&f| translations[f]).collect();
        channels.push((hips + node_base, "translation", out.floats(&flat, "VEC3", false)));
        per_role.push((*role, channels));
    }
    let animation = |name: &str, channels: &[(usize, &str, usize)]| {
        json!({
            "name": name,
            "samplers": channels.iter().map(|(_, _, output)| json!({ "input": input, "output": output, "interpolation": "LINEAR" })).collect::<Vec<_>>(),
            "channels": channels.iter().enumerate().map(|(s, (node, path, _))| json!({ "sampler": s, "target": { "node": node, "path": path } })).collect::<Vec<_>>(),
        })
    };
    let all: Vec<(usize, &str, usize)> = per_role.iter().flat_map(|(_, c)| c.iter().copied()).collect();
    out.array("animations").push(animation("dance", &all));
    for (role, channels) in &per_role {
        out.array("animations").push(animation(role, channels));
    }
    out.json.insert(
        "scenes".into(),
        json!([{ "name": "duet", "nodes": scene_nodes, "extras": {
            "fps": dance.fps,
            "frame_count": frames,
            "characters": characters.iter().map(|c| c.bones_found_by()).collect::<Vec<_>>(),
            "toe_heights_m": retargeted.toe_heights_m,
            "tempo_bpm": dance.music.tempo_bpm,
            "beats_s": dance.music.beats_s,
            "model": dance.generation.model,
            "seed": dance.generation.seed,
        } }]),
    );
    out.json.insert("scene".into(), json!(0));
    out.pad();
    if u32::try_from(out.bin.len() + 1024).is_err() {
        return Err(ExportError::TooLarge { bytes: out.bin.len() });
    }
    out.json.insert("buffers".into(), json!([{ "byteLength": out.bin.len() }]));
    for name in ARRAYS {
        if out.len(name) == 0 {
            out.json.remove(name);
        }
    }
    let mut used = Vec::new();
    extensions_in(&Value::Object(out.json.clone()), &mut used);
    let mut required: Vec<String> = Vec::new();
    for character in characters {
        for name in character.document.json["extensionsRequired"].as_array().into_iter().flatten() {
            let name = name.as_str().unwrap_or_default().to_string();
            if used.contains(&name) && !required.contains(&name) {
                required.push(name);
            }
        }
    }
    if !used.is_empty() {
        out.json.insert("extensionsUsed".into(), json!(used));
    }
    if !required.is_empty() {
        out.json.insert("extensionsRequired".into(), json!(required));
    }
    let text = serde_json::to_vec(&Value::Object(out.json))?;
    container(&text, &out.bin)
}

/// The binary glTF container: a 12-byte header, the JSON chunk (space-padded) and the BIN chunk
/// (zero-padded), each to 4 bytes (glTF 2.0 §4.4).
fn container(json: &[u8], bin: &[u8]) -> Result<Vec<u8>, ExportError> {
    let padded = |n: usize| n.div_ceil(4) * 4;
    let total = 12 + 8 + padded(json.len()) + 8 + padded(bin.len());
    let length = |n: usize| u32::try_from(n).map_err(|_| ExportError::TooLarge { bytes: total });
    let mut glb = Vec::with_capacity(total);
    glb.extend_from_slice(b"glTF");
    glb.extend_from_slice(&2u32.to_le_bytes());
    glb.extend_from_slice(&length(total)?.to_le_bytes());
    for (kind, data, fill) in [(b"JSON", json, b' '), (b"BIN\0", bin, 0u8)] {
        glb.extend_from_slice(&length(padded(data.len()))?.to_le_bytes());
        glb.extend_from_slice(kind);
        glb.extend_from_slice(data);
        glb.resize(glb.len() + padded(data.len()) - data.len(), fill);
    }
    Ok(glb)
}
