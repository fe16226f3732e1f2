//! glTF 2.0 of the duet, written with `gltf-json`.
//!
//! Scene roots per dancer (`lead`, then `follow`):
//! - `lead`: the character node (identity), parent of the joint hierarchy `lead_pelvis`, … named
//!   `<role>_<joint>`. Joint nodes carry the rest offsets as translations and frame 0's pose;
//!   the bind pose of the skin is the rest pose (all rotations identity).
//! - `lead_body`: the skinned box mesh. glTF ignores a skinned mesh node's own transform, so it is
//!   a scene root (the validator warns otherwise).
//!
//! One animation `dance`, LINEAR, keyframes at `frame / fps` s for the whole song: a rotation
//! channel per joint and a translation channel for each pelvis. The scene's `extras` carry the
//! music's tempo and beat times, the root-motion mode and the generation settings.

mod body;
mod buffer;
mod glb;

use base64::Engine as _;
use duodance_motion::rotation::{normalize_quat, scale, Quat, QUAT_IDENTITY};
use duodance_motion::{Dance, DancerMotion};
use gltf_json::accessor::Type;
use gltf_json::animation::{Channel, Interpolation, Property, Sampler, Target};
use gltf_json::material::{PbrBaseColorFactor, PbrMetallicRoughness, StrengthFactor};
use gltf_json::mesh::{Mode, Primitive, Semantic};
use gltf_json::scene::UnitQuaternion;
use gltf_json::validation::{Checked, USize64};
use gltf_json::{Accessor, Animation, Index, Material, Mesh, Node, Root, Scene, Skin};

use crate::error::ExportError;
use crate::RootMotion;
use buffer::{BufferBuilder, Usage};

/// Linear RGBA base colours: blue for the lead, orange for the follow.
const COLOURS: [[f32; 4]; 2] = [[0.10, 0.30, 0.85, 1.0], [0.95, 0.40, 0.10, 1.0]];

/// `.gltf`: the document with its buffer as a base64 data URI.
pub fn encode_gltf(dance: &Dance, root_motion: RootMotion) -> Result<Vec<u8>, ExportError> {
    let (mut root, bin) = build(dance, root_motion)?;
    let encoded = base64::engine::general_purpose::STANDARD.encode(&bin);
    root.buffers[0].uri = Some(format!("data:application/octet-stream;base64,{encoded}"));
    Ok(root.to_vec()?)
}

/// `.glb`: the document and its buffer in one binary container.
pub fn encode_glb(dance: &Dance, root_motion: RootMotion) -> Result<Vec<u8>, ExportError> {
    let (root, bin) = build(dance, root_motion)?;
    glb::container(&root.to_vec()?, &bin)
}

/// The document (buffer 0 without a URI) and the bytes of buffer 0. `root_motion` only labels
/// the scene's extras: the caller has already applied it to `dance`.
fn build(dance: &Dance, root_motion: RootMotion) -> Result<(Root, Vec<u8>), ExportError> {
    let mut root = Root {
        asset: gltf_json::Asset {
            generator: Some(format!("DuoDance {}", env!("CARGO_PKG_VERSION"))),
            ..Default::default()
        },
        ..Default::default()
    };
    let mut buffer = BufferBuilder::default();
    let frames = dance.frame_count();
    let times: Vec<f32> = (0..frames).map(|f| f as f32 / dance.fps).collect();
    let time_input = buffer.push_f32(&mut root, &times, Type::Scalar, Usage::Other, true);

    let mut animation = Animation {
        name: Some("dance".into()),
        channels: Vec::new(),
        samplers: Vec::new(),
        extensions: None,
        extras: Default::default(),
    };
    let mut scene_nodes = Vec::new();
    for ((role, motion), colour) in dance.dancers().into_iter().zip(COLOURS) {
        let character = add_character(&mut root, &mut buffer, role, motion, colour)?;
        animate(&mut root, &mut buffer, &mut animation, time_input, motion, &character.joints);
        scene_nodes.extend([character.node, character.body]);
    }
    root.push(animation);

    let extras = serde_json::json!({
        "fps": dance.fps,
        "frame_count": frames,
        "root_motion": root_motion,
        "tempo_bpm": dance.music.tempo_bpm,
        "beats_s": dance.music.beats_s,
        "duration_s": crate::json::animation_seconds(dance),
        "music_duration_s": dance.music.duration_s,
        "model": dance.generation.model,
        "model_version": dance.generation.model_version,
        "seed": dance.generation.seed,
        "warnings": dance.warnings,
    });
    let scene = root.push(Scene {
        name: Some("duet".into()),
        nodes: scene_nodes,
        extensions: None,
        extras: Some(serde_json::value::to_raw_value(&extras)?),
    });
    root.scene = Some(scene);

    buffer.pad_to(4);
    if u32::try_from(buffer.bytes.len()).is_err() {
        return Err(ExportError::TooLarge { bytes: buffer.bytes.len() });
    }
    root.push(gltf_json::Buffer {
        byte_length: USize64::from(buffer.bytes.len()),
        name: None,
        uri: None,
        extensions: None,
        extras: Default::default(),
    });
    Ok((root, buffer.bytes))
}

/// The nodes of one character.
struct Character {
    /// The character's root node (`lead` / `follow`).
    node: Index<Node>,
    /// The skinned mesh node (`lead_body`).
    body: Index<Node>,
    /// Joint nodes in skeleton order.
    joints: Vec<Index<Node>>,
}

fn add_character(
    root: &mut Root,
    buffer: &mut BufferBuilder,
    role: &str,
    motion: &DancerMotion,
    colour: [f32; 4],
) -> Result<Character, ExportError> {
    let skeleton = &motion.skeleton;
    let joint_count = skeleton.joint_count();
    // Nodes are pushed in skeleton order; children are filled in once every index is known.
    let first = root.nodes.len();
    let joints: Vec<Index<Node>> = (0..joint_count).map(|j| Index::new((first + j) as u32)).collect();
    for joint in 0..joint_count {
        let children: Vec<Index<Node>> =
            (joint + 1..joint_count).filter(|&c| skeleton.parents[c] == Some(joint)).map(|c| joints[c]).collect();
        let translation = if joint == 0 { motion.root_translation[0] } else { skeleton.offsets[joint] };
        root.push(Node {
            name: Some(format!("{role}_{}", skeleton.joint_names[joint])),
            translation: Some(translation),
            rotation: Some(UnitQuaternion(normalize_quat(motion.frame_rotations(0)[joint]))),
            children: (!children.is_empty()).then_some(children),
            ..Default::default()
        });
    }
    let node = root.push(Node { name: Some(role.to_string()), children: Some(vec![joints[0]]), ..Default::default() });

    // Bind pose = rest pose: joint j sits at its rest position with identity rotation.
    let inverse_bind: Vec<f32> = body::rest_positions(skeleton)
        .into_iter()
        .flat_map(|p| translation_matrix_column_major(scale(p, -1.0)))
        .collect();
    let inverse_bind_matrices = buffer.push_f32(root, &inverse_bind, Type::Mat4, Usage::Other, false);
    let skin = root.push(Skin {
        name: Some(format!("{role}_skin")),
        inverse_bind_matrices: Some(inverse_bind_matrices),
        joints: joints.clone(),
        skeleton: Some(node),
        extensions: None,
        extras: Default::default(),
    });

    let mesh = body::build(skeleton).ok_or_else(|| {
        ExportError::InvalidDance(format!("{role}: {joint_count} joints are too many for the body mesh"))
    })?;
    let flat = |v: &[[f32; 3]]| v.iter().flatten().copied().collect::<Vec<f32>>();
    let weights: Vec<f32> = mesh.weights.iter().flatten().copied().collect();
    let attributes = [
        (Semantic::Positions, buffer.push_f32(root, &flat(&mesh.positions), Type::Vec3, Usage::Vertex, true)),
        (Semantic::Normals, buffer.push_f32(root, &flat(&mesh.normals), Type::Vec3, Usage::Vertex, false)),
        (Semantic::Joints(0), buffer.push_joints(root, &mesh.joints)),
        (Semantic::Weights(0), buffer.push_f32(root, &weights, Type::Vec4, Usage::Vertex, false)),
    ];
    let indices = buffer.push_indices(root, &mesh.indices);
    let material = root.push(Material {
        name: Some(role.to_string()),
        pbr_metallic_roughness: PbrMetallicRoughness {
            base_color_factor: PbrBaseColorFactor(colour),
            metallic_factor: StrengthFactor(0.0),
            roughness_factor: StrengthFactor(0.8),
            ..Default::default()
        },
        ..Default::default()
    });
    let mesh = root.push(Mesh {
        name: Some(format!("{role}_body")),
        primitives: vec![Primitive {
            attributes: attributes.into_iter().map(|(s, a)| (Checked::Valid(s), a)).collect(),
            indices: Some(indices),
            material: Some(material),
            mode: Checked::Valid(Mode::Triangles),
            targets: None,
            extensions: None,
            extras: Default::default(),
        }],
        weights: None,
        extensions: None,
        extras: Default::default(),
    });
    let body = root.push(Node {
        name: Some(format!("{role}_body")),
        mesh: Some(mesh),
        skin: Some(skin),
        ..Default::default()
    });
    Ok(Character { node, body, joints })
}

/// Adds the rotation channel of every joint and the translation channel of the root.
fn animate(
    root: &mut Root,
    buffer: &mut BufferBuilder,
    animation: &mut Animation,
    time_input: Index<Accessor>,
    motion: &DancerMotion,
    joints: &[Index<Node>],
) {
    let joint_count = joints.len();
    let frames = motion.frame_count();
    let mut add_channel = |node: Index<Node>, path: Property, output: Index<Accessor>| {
        let sampler = Index::push(
            &mut animation.samplers,
            Sampler {
                input: time_input,
                interpolation: Checked::Valid(Interpolation::Linear),
                output,
                extensions: None,
                extras: Default::default(),
            },
        );
        animation.channels.push(Channel {
            sampler,
            target: Target { node, path: Checked::Valid(path), extensions: None, extras: Default::default() },
            extensions: None,
            extras: Default::default(),
        });
    };
    for (joint, &node) in joints.iter().enumerate() {
        let rotations = hemisphere_continuous((0..frames).map(|f| motion.local_rotations[f * joint_count + joint]));
        let output = buffer.push_f32(root, &rotations, Type::Vec4, Usage::Other, false);
        add_channel(node, Property::Rotation, output);
    }
    let translations: Vec<f32> = motion.root_translation.iter().flatten().copied().collect();
    let output = buffer.push_f32(root, &translations, Type::Vec3, Usage::Other, false);
    add_channel(joints[0], Property::Translation, output);
}

/// Column-major 4×4 matrix of a pure translation, as glTF stores matrices.
fn translation_matrix_column_major(t: [f32; 3]) -> [f32; 16] {
    [1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, t[0], t[1], t[2], 1.0]
}

/// Unit quaternions, each negated where needed to lie in the hemisphere of the previous one:
/// the same rotations, but linear/slerp interpolation between keyframes takes the short way.
fn hemisphere_continuous(rotations: impl Iterator<Item = Quat>) -> Vec<f32> {
    let mut previous = QUAT_IDENTITY;
    let mut flat = Vec::new();
    for q in rotations {
        let mut q = normalize_quat(q);
        if q.iter().zip(previous).map(|(a, b)| a * b).sum::<f32>() < 0.0 {
            q = q.map(|c| -c);
        }
        flat.extend_from_slice(&q);
        previous = q;
    }
    flat
}
