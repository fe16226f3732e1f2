//! glTF 2.0 of the duet, written with `gltf-json`.
//!
//! Scene roots per character (`lead`, then `follow`; or the one dancer asked for):
//! - `lead`: the character node (identity), parent of the joint hierarchy. Bones are named by the
//!   rig ([`crate::Rig`]): `<role>_<bone>` (`lead_pelvis`, `lead_hips`, `lead_mixamorig:Hips`)
//!   when the file holds both dancers, the bare bone name when it holds one. Joint nodes carry the
//!   rest offsets as translations and frame 0's pose; the bind pose of the skin is the rest pose
//!   (all rotations identity). With the root-bone option a `root` node (`lead_root`) sits between
//!   the character and the pelvis, on the floor.
//! - `lead_body`: the skinned mesh. glTF ignores a skinned mesh node's own transform, so it is a
//!   scene root (the validator warns otherwise). With the skeleton-only option there is no body,
//!   only the skin (`lead_skin`), for engines that bring their own characters.
//!
//! Animations, LINEAR, keyframes at `frame / fps` s for the whole song: a rotation channel per
//! joint and a translation channel for each pelvis (and root). A looped dance
//! (`generation.loop`) has one more key, the first frame again at `frame_count / fps`
//! ([`key_frames`]), so a player looping the clip steps across the seam in one frame time like
//! across any other step. With both dancers, `dance` moves
//! the couple and `lead` / `follow` each move one character (engines that play a clip per
//! character); they share their keyframe data. The scene's `extras` carry the music's tempo and
//! beat times, the root-motion mode, the rig and the generation settings.
//!
//! `vrm` builds the `.vrma` animation and the VRM mannequin from the same pieces ([`add_skeleton`]
//! at rest, [`add_body`], [`keyframes`], [`animation`]).

mod body;
mod buffer;
mod glb;
pub mod vrm;

use base64::Engine as _;
use duodance_motion::rotation::{
    normalize_quat, quat_from_axis_angle, quat_mul, scale, Mat3, Quat, Vec3, QUAT_IDENTITY,
};
use duodance_motion::{Dance, DancerMotion, Skeleton};
use gltf_json::accessor::Type;
use gltf_json::animation::{Channel, Interpolation, Property, Sampler, Target};
use gltf_json::material::{PbrBaseColorFactor, PbrMetallicRoughness, StrengthFactor};
use gltf_json::mesh::{Mode, Primitive, Semantic};
use gltf_json::scene::UnitQuaternion;
use gltf_json::validation::{Checked, USize64};
use gltf_json::{Accessor, Animation, Index, Material, Mesh, Node, Root, Scene, Skin};

use crate::error::ExportError;
use crate::rig::on_rig;
use crate::{Dancer, ExportOptions};
use buffer::{BufferBuilder, Usage};

/// Linear RGBA base colours: blue for the lead, orange for the follow.
const COLOURS: [[f32; 4]; 2] = [[0.10, 0.30, 0.85, 1.0], [0.95, 0.40, 0.10, 1.0]];

/// `.gltf`: the document with its buffer as a base64 data URI; one dancer's character when
/// `dancer` names one, else both.
pub fn encode_gltf(dance: &Dance, dancer: Option<Dancer>, options: &ExportOptions) -> Result<Vec<u8>, ExportError> {
    let (mut root, bin) = build(dance, dancer, options)?;
    let encoded = base64::engine::general_purpose::STANDARD.encode(&bin);
    root.buffers[0].uri = Some(format!("data:application/octet-stream;base64,{encoded}"));
    Ok(root.to_vec()?)
}

/// `.glb`: the document and its buffer in one binary container.
pub fn encode_glb(dance: &Dance, dancer: Option<Dancer>, options: &ExportOptions) -> Result<Vec<u8>, ExportError> {
    let (root, bin) = build(dance, dancer, options)?;
    glb::container(&root.to_vec()?, &bin)
}

/// The document (buffer 0 without a URI) and the bytes of buffer 0. `options.root_motion` only
/// labels the scene's extras: the caller has already applied it to `dance`.
fn build(dance: &Dance, dancer: Option<Dancer>, options: &ExportOptions) -> Result<(Root, Vec<u8>), ExportError> {
    let mut root = new_root();
    let mut buffer = BufferBuilder::default();
    let keys = key_frames(dance);
    let time_input = push_key_times(&mut root, &mut buffer, &keys, dance.fps);

    let characters: Vec<(&str, &DancerMotion, [f32; 4])> = dance
        .dancers()
        .into_iter()
        .zip(COLOURS)
        .filter(|((role, _), _)| dancer.is_none_or(|d| d.name() == *role))
        .map(|((role, motion), colour)| (role, motion, colour))
        .collect();
    // Bone names carry the role only where two characters share the file.
    let prefixed = characters.len() > 1;
    let mut scene_nodes = Vec::new();
    let mut tracks = Vec::new();
    for (role, motion, colour) in characters {
        let motion = on_rig(motion, options.rig)?;
        let prefix = if prefixed { format!("{role}_") } else { String::new() };
        let look = Look { role, prefix: &prefix, colour, root_bone: options.root_bone };
        let character = add_skeleton(&mut root, &look, &motion, NodePose::FirstFrame);
        scene_nodes.push(character.node);
        if options.skeleton_only {
            add_skin(&mut root, &mut buffer, role, &motion.skeleton, &character);
        } else {
            scene_nodes.push(add_body(&mut root, &mut buffer, &look, &motion.skeleton, &character)?);
        }
        tracks.push((role, keyframes(&mut root, &mut buffer, &motion, &character, &keys)));
    }
    if tracks.len() > 1 {
        let all: Vec<Track> = tracks.iter().flat_map(|(_, t)| t.iter().copied()).collect();
        root.push(animation("dance", time_input, &all));
    }
    for (role, track) in &tracks {
        root.push(animation(role, time_input, track));
    }
    push_scene(&mut root, scene_nodes, Some(scene_extras(dance, options)))?;
    let bin = finish_buffer(&mut root, buffer)?;
    Ok((root, bin))
}

/// An empty document naming its generator.
fn new_root() -> Root {
    Root {
        asset: gltf_json::Asset {
            generator: Some(format!("DuoDance {}", env!("CARGO_PKG_VERSION"))),
            ..Default::default()
        },
        ..Default::default()
    }
}

/// The frame each keyframe shows: every frame in order, and for a looped dance
/// (`generation.loop`) frame 0 once more, the closing key at `frame_count / fps` s. Without it a
/// player looping the clip would jump from the last frame to the first at the wrap, in no time.
pub(crate) fn key_frames(dance: &Dance) -> Vec<usize> {
    let frames = dance.frame_count();
    let closing = dance.generation.looped.is_some() && frames > 1;
    (0..frames).chain(closing.then_some(0)).collect()
}

/// The keyframe times of the animations: key `k` at `k / fps` s (`keys` from [`key_frames`]).
fn push_key_times(root: &mut Root, buffer: &mut BufferBuilder, keys: &[usize], fps: f32) -> Index<Accessor> {
    let times: Vec<f32> = (0..keys.len()).map(|k| k as f32 / fps).collect();
    buffer.push_f32(root, &times, Type::Scalar, Usage::Other, true)
}

/// The scene's `extras`: the music's tempo and beats, the placement, rig and generation settings.
fn scene_extras(dance: &Dance, options: &ExportOptions) -> serde_json::Value {
    serde_json::json!({
        "fps": dance.fps,
        "frame_count": dance.frame_count(),
        "root_motion": options.root_motion,
        "rig": options.rig,
        "root_bone": options.root_bone,
        "skeleton_only": options.skeleton_only,
        "tempo_bpm": dance.music.tempo_bpm,
        "beats_s": dance.music.beats_s,
        "duration_s": crate::json::animation_seconds(dance),
        "music_duration_s": dance.music.duration_s,
        "model": dance.generation.model,
        "model_version": dance.generation.model_version,
        "seed": dance.generation.seed,
        "warnings": dance.warnings,
    })
}

/// The default scene `duet` with `nodes` as its roots.
fn push_scene(root: &mut Root, nodes: Vec<Index<Node>>, extras: Option<serde_json::Value>) -> Result<(), ExportError> {
    let scene = root.push(Scene {
        name: Some("duet".into()),
        nodes,
        extensions: None,
        extras: extras.map(|e| serde_json::value::to_raw_value(&e)).transpose()?,
    });
    root.scene = Some(scene);
    Ok(())
}

/// Closes buffer 0: pads it, declares it in the document (without a URI) and returns its bytes.
fn finish_buffer(root: &mut Root, mut buffer: BufferBuilder) -> Result<Vec<u8>, ExportError> {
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
    Ok(buffer.bytes)
}

/// How one character is named and dressed.
struct Look<'a> {
    /// `lead` / `follow`: the character node's and the material's name.
    role: &'a str,
    /// Put before every bone name: `lead_` when both dancers share the file, else empty.
    prefix: &'a str,
    /// Linear RGBA base colour of the body.
    colour: [f32; 4],
    /// A ground-plane `root` bone above the pelvis ([`ExportOptions::root_bone`]).
    root_bone: bool,
}

/// The transforms the joint nodes hold outside the animation.
#[derive(Clone, Copy, PartialEq)]
enum NodePose {
    /// Frame 0's pose, so a viewer that does not play the animation shows the dance's start.
    FirstFrame,
    /// The rest pose: every rotation identity, the pelvis at its rest offset (the root bone, if
    /// any, at the origin). VRM requires its humanoid nodes to rest so, in the T-pose.
    Rest,
}

/// The nodes of one character.
struct Character {
    /// The character's node (`lead` / `follow`).
    node: Index<Node>,
    /// Joint nodes in skeleton order.
    joints: Vec<Index<Node>>,
    /// The ground-plane root bone and the motion it carries, when asked for.
    root_bone: Option<(Index<Node>, RootBoneMotion)>,
}

/// The split of the pelvis' world motion between a root bone on the floor and the pelvis below
/// it, per frame: the root stands at the pelvis' floor projection turned by its heading (yaw), so
/// the pelvis' local translation is only its height.
struct RootBoneMotion {
    /// Root bone translation, metres: `(pelvis x, 0, pelvis z)`.
    root_translation: Vec<Vec3>,
    /// Root bone rotation about +Y: the pelvis' heading.
    root_rotation: Vec<Quat>,
    /// Pelvis translation relative to the root, metres: `(0, pelvis height, 0)`.
    pelvis_translation: Vec<Vec3>,
    /// Pelvis rotation relative to the root: the heading taken out.
    pelvis_rotation: Vec<Quat>,
}

impl RootBoneMotion {
    fn of(motion: &DancerMotion) -> Self {
        let joints = motion.skeleton.joint_count();
        let mut split = RootBoneMotion {
            root_translation: Vec::new(),
            root_rotation: Vec::new(),
            pelvis_translation: Vec::new(),
            pelvis_rotation: Vec::new(),
        };
        for (frame, pelvis) in motion.root_translation.iter().enumerate() {
            let rotation = normalize_quat(motion.local_rotations[frame * joints]);
            let yaw = heading(rotation);
            let unturn = quat_from_axis_angle([0.0, 1.0, 0.0], -yaw);
            split.root_translation.push([pelvis[0], 0.0, pelvis[2]]);
            split.root_rotation.push(quat_from_axis_angle([0.0, 1.0, 0.0], yaw));
            split.pelvis_translation.push([0.0, pelvis[1], 0.0]);
            split.pelvis_rotation.push(normalize_quat(quat_mul(unturn, rotation)));
        }
        split
    }
}

/// The yaw (radians about +Y, 0 facing +Z) of a pelvis rotation: the direction of its forward
/// axis and of the forward that its left-right axis implies, summed on the floor, so that a
/// pelvis tipped far forward or sideways still has a steady heading.
fn heading(pelvis: Quat) -> f32 {
    let rotation = Mat3::from_unit_quat(pelvis);
    let forward = rotation.apply([0.0, 0.0, 1.0]);
    let left = rotation.apply([1.0, 0.0, 0.0]);
    // left × up = forward for an upright pelvis.
    (forward[0] - left[2]).atan2(forward[2] + left[0])
}

/// The joint hierarchy of one character under its character node, the joints posed `pose`.
fn add_skeleton(root: &mut Root, look: &Look, motion: &DancerMotion, pose: NodePose) -> Character {
    let (role, prefix) = (look.role, look.prefix);
    let skeleton = &motion.skeleton;
    let joint_count = skeleton.joint_count();
    let root_motion = look.root_bone.then(|| RootBoneMotion::of(motion));
    // Nodes are pushed in skeleton order; children are filled in once every index is known.
    let first = root.nodes.len();
    let joints: Vec<Index<Node>> = (0..joint_count).map(|j| Index::new((first + j) as u32)).collect();
    for joint in 0..joint_count {
        let children: Vec<Index<Node>> =
            (joint + 1..joint_count).filter(|&c| skeleton.parents[c] == Some(joint)).map(|c| joints[c]).collect();
        let (translation, rotation) = match (pose, joint, &root_motion) {
            (NodePose::Rest, _, _) => (skeleton.offsets[joint], QUAT_IDENTITY),
            (NodePose::FirstFrame, 0, Some(split)) => (split.pelvis_translation[0], split.pelvis_rotation[0]),
            (NodePose::FirstFrame, 0, None) => (motion.root_translation[0], motion.frame_rotations(0)[0]),
            (NodePose::FirstFrame, _, _) => (skeleton.offsets[joint], motion.frame_rotations(0)[joint]),
        };
        root.push(Node {
            name: Some(format!("{prefix}{}", skeleton.joint_names[joint])),
            translation: Some(translation),
            rotation: Some(UnitQuaternion(normalize_quat(rotation))),
            children: (!children.is_empty()).then_some(children),
            ..Default::default()
        });
    }
    let root_bone = root_motion.map(|split| {
        let (translation, rotation) = match pose {
            NodePose::Rest => ([0.0; 3], QUAT_IDENTITY),
            NodePose::FirstFrame => (split.root_translation[0], split.root_rotation[0]),
        };
        let node = root.push(Node {
            name: Some(format!("{prefix}root")),
            translation: Some(translation),
            rotation: Some(UnitQuaternion(rotation)),
            children: Some(vec![joints[0]]),
            ..Default::default()
        });
        (node, split)
    });
    let top = root_bone.as_ref().map_or(joints[0], |(node, _)| *node);
    let node = root.push(Node { name: Some(role.to_string()), children: Some(vec![top]), ..Default::default() });
    Character { node, joints, root_bone }
}

/// The skin of `character` (`lead_skin`: its joints and their bind pose). Without a body it is
/// what importers build an armature from (Blender's glTF importer makes bones of a skin's joints).
fn add_skin(
    root: &mut Root,
    buffer: &mut BufferBuilder,
    role: &str,
    skeleton: &Skeleton,
    character: &Character,
) -> Index<Skin> {
    // Bind pose = rest pose: joint j sits at its rest position with identity rotation; the root
    // bone, last of the skin's joints so the mesh's joint indices stay the skeleton's, at the origin.
    let mut inverse_bind: Vec<f32> = body::rest_positions(skeleton)
        .into_iter()
        .flat_map(|p| translation_matrix_column_major(scale(p, -1.0)))
        .collect();
    let mut skin_joints = character.joints.clone();
    if let Some((node, _)) = &character.root_bone {
        inverse_bind.extend(translation_matrix_column_major([0.0; 3]));
        skin_joints.push(*node);
    }
    let inverse_bind_matrices = buffer.push_f32(root, &inverse_bind, Type::Mat4, Usage::Other, false);
    root.push(Skin {
        name: Some(format!("{role}_skin")),
        inverse_bind_matrices: Some(inverse_bind_matrices),
        joints: skin_joints,
        skeleton: Some(character.node),
        extensions: None,
        extras: Default::default(),
    })
}

/// The skinned body of `character` (`lead_body`: its skin, mesh and material); returns its node,
/// which must be a scene root.
fn add_body(
    root: &mut Root,
    buffer: &mut BufferBuilder,
    look: &Look,
    skeleton: &Skeleton,
    character: &Character,
) -> Result<Index<Node>, ExportError> {
    let role = look.role;
    let joint_count = skeleton.joint_count();
    let skin = add_skin(root, buffer, role, skeleton, character);
    let mesh = body::build(skeleton).ok_or_else(|| {
        ExportError::InvalidDance(format!("{role}: {joint_count} joints are too many for the body mesh"))
    })?;
    let flat = |v: &[[f32; 3]]| v.iter().flatten().copied().collect::<Vec<f32>>();
    let weights: Vec<f32> = mesh.weights.iter().flatten().copied().collect();
    let attributes = [
        (Semantic::Positions, buffer.push_f32(root, &flat(&mesh.positions), Type::Vec3, Usage::Vertex, true)),
        (Semantic::Normals, buffer.push_f32(root, &flat(&mesh.normals), Type::Vec3, Usage::Vertex, false)),
        (Semantic::TexCoords(0), buffer.push_f32(root, mesh.uvs.as_flattened(), Type::Vec2, Usage::Vertex, false)),
        (Semantic::Joints(0), buffer.push_joints(root, &mesh.joints)),
        (Semantic::Weights(0), buffer.push_f32(root, &weights, Type::Vec4, Usage::Vertex, false)),
    ];
    let indices = buffer.push_indices(root, &mesh.indices);
    let material = root.push(Material {
        name: Some(role.to_string()),
        pbr_metallic_roughness: PbrMetallicRoughness {
            base_color_factor: PbrBaseColorFactor(look.colour),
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
    Ok(body)
}

/// One animated property of one node and the accessor of its values (one per keyframe).
#[derive(Clone, Copy)]
struct Track {
    node: Index<Node>,
    path: Property,
    output: Index<Accessor>,
}

/// The keyframe data of one character at the frames `keys` ([`key_frames`]): a rotation per
/// joint, the pelvis' translation, and the root bone's translation and rotation when it has one.
fn keyframes(
    root: &mut Root,
    buffer: &mut BufferBuilder,
    motion: &DancerMotion,
    character: &Character,
    keys: &[usize],
) -> Vec<Track> {
    let joint_count = character.joints.len();
    let mut push = |values: Vec<f32>, kind: Type| buffer.push_f32(root, &values, kind, Usage::Other, false);
    let flat = |values: &[Vec3]| keys.iter().flat_map(|&f| values[f]).collect::<Vec<f32>>();
    let split = character.root_bone.as_ref().map(|(_, split)| split);
    let mut tracks = Vec::new();
    for (joint, &node) in character.joints.iter().enumerate() {
        let rotations = match (joint, split) {
            (0, Some(split)) => hemisphere_continuous(keys.iter().map(|&f| split.pelvis_rotation[f])),
            _ => hemisphere_continuous(keys.iter().map(|&f| motion.local_rotations[f * joint_count + joint])),
        };
        tracks.push(Track { node, path: Property::Rotation, output: push(rotations, Type::Vec4) });
    }
    let pelvis = split.map_or(&motion.root_translation, |split| &split.pelvis_translation);
    tracks.push(Track {
        node: character.joints[0],
        path: Property::Translation,
        output: push(flat(pelvis), Type::Vec3),
    });
    if let Some((node, split)) = &character.root_bone {
        let rotations = hemisphere_continuous(keys.iter().map(|&f| split.root_rotation[f]));
        tracks.push(Track {
            node: *node,
            path: Property::Translation,
            output: push(flat(&split.root_translation), Type::Vec3),
        });
        tracks.push(Track { node: *node, path: Property::Rotation, output: push(rotations, Type::Vec4) });
    }
    tracks
}

/// An animation named `name` playing `tracks` on the keyframe times `time_input` (LINEAR).
fn animation(name: &str, time_input: Index<Accessor>, tracks: &[Track]) -> Animation {
    let samplers = tracks
        .iter()
        .map(|track| Sampler {
            input: time_input,
            interpolation: Checked::Valid(Interpolation::Linear),
            output: track.output,
            extensions: None,
            extras: Default::default(),
        })
        .collect();
    let channels = tracks
        .iter()
        .enumerate()
        .map(|(sampler, track)| Channel {
            sampler: Index::new(sampler as u32),
            target: Target {
                node: track.node,
                path: Checked::Valid(track.path),
                extensions: None,
                extras: Default::default(),
            },
            extensions: None,
            extras: Default::default(),
        })
        .collect();
    Animation { name: Some(name.to_string()), channels, samplers, extensions: None, extras: Default::default() }
}

/// Column-major 4×4 matrix of a pure translation, as glTF stores matrices.
fn translation_matrix_column_major(t: [f32; 3]) -> [f32; 16] {
    [1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, t[0], t[1], t[2], 1.0]
}

/// Unit quaternions, each negated where needed to lie in the hemisphere of the previous one:
/// the same rotations, but linear/slerp interpolation between keyframes takes the short way.
pub(crate) fn hemisphere_continuous(rotations: impl Iterator<Item = Quat>) -> Vec<f32> {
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
