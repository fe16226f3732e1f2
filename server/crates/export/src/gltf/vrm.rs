//! VRM of one dancer, on the VRM rig ([`Rig::Vrm`]): the `.vrma` animation and the mannequin as a
//! VRM 1.0 model. Both are binary glTF written by the builders of the parent module.
//!
//! **`.vrma`** (`VRMC_vrm_animation`, `specVersion` `1.0`): the dancer's 22 joints as nodes named
//! by their VRM humanoid bones under the character node (`lead`, identity, the scene's one root),
//! `humanoid.humanBones` mapping every one of them to its node, and one animation (named after the
//! dancer: a rotation channel per bone and the hips' translation, LINEAR, a keyframe per frame).
//! No mesh, skin or material: it is an animation file. The specification requires:
//! - the nodes' own transforms (the file's rest pose) to be the VRM T-pose: here every rotation is
//!   identity on the rig's T-pose rest offsets, with the hips at the dancer's rest offset
//!   (`offsets[0]`, its standing pelvis height, metres, feet near y = 0);
//! - no scale channels, and translation on the hips only.
//!
//! How three-vrm (`@pixiv/three-vrm-animation`) plays it, which fixes what the file must hold:
//! - each bone's rotation becomes `R_parent,rest · q · R_bone,rest⁻¹` (world rest rotations of the
//!   file's nodes), a rotation relative to the T-pose that its normalized humanoid applies to any
//!   avatar. Our rest rotations are identity, so the file's rotations are those values as they are;
//! - the hips' translation is taken to model space through the hips' parent (identity here) and
//!   multiplied by `avatar rest hips height / file rest hips height` (the world y of each one's
//!   hips node at rest): the travel is scaled to the avatar's leg length, and a rest hips height
//!   near zero would make the factor meaningless (three-vrm warns below 1 mm). On the mannequin of
//!   the same dancer ([`encode_vrm_model`]) the two heights are the same number and the factor is
//!   exactly 1, so the avatar reproduces the dance's joint positions.
//!
//! **`.vrm`** (`VRMC_vrm`, `specVersion` `1.0`): the same skeleton at rest (T-pose, feet on the
//! floor, facing +Z) skinned with the body mesh of the glTF output, no animation; `meta` names
//! the model, its author and licence (VRM Public License 1.0 as the specification requires, its
//! every permission granted, and CC0 1.0 as `otherLicenseUrl`: the mesh is procedural, ours).

use gltf_json::{Index, Node, Root};
use serde_json::{json, Map, Value};

use super::{
    add_body, add_skeleton, animation, finish_buffer, glb, key_frames, keyframes, new_root, push_key_times, push_scene,
    scene_extras, BufferBuilder, Character, Look, NodePose, COLOURS,
};
use crate::error::ExportError;
use crate::rig::on_rig;
use crate::{Dance, Dancer, ExportOptions, Rig};

/// The version of both extensions written.
const SPEC_VERSION: &str = "1.0";
/// VRM 1.0 requires this licence URL (the VRM Public License 1.0) in every model's `meta`.
const VRM_PUBLIC_LICENSE_URL: &str = "https://vrm.dev/licenses/1.0/";
/// The licence of the mannequin on top of the VRM one: public domain dedication.
const CC0_URL: &str = "https://creativecommons.org/publicdomain/zero/1.0/";

/// `.vrma` of `dancer`. `options.root_motion` has been applied to `dance` by the caller;
/// `options.rig` is `smpl` or `vrm` (checked by [`ExportOptions::check`]) and the file is VRM.
pub fn encode_vrma(dance: &Dance, dancer: Dancer, options: &ExportOptions) -> Result<Vec<u8>, ExportError> {
    let options = ExportOptions { rig: Rig::Vrm, ..*options };
    let motion = on_rig(motion_of(dance, dancer), Rig::Vrm)?;
    let mut root = new_root();
    let mut buffer = BufferBuilder::default();
    let keys = key_frames(dance);
    let time_input = push_key_times(&mut root, &mut buffer, &keys, dance.fps);
    let look = look(dancer);
    let character = add_skeleton(&mut root, &look, &motion, NodePose::Rest);
    let tracks = keyframes(&mut root, &mut buffer, &motion, &character, &keys);
    root.push(animation(dancer.name(), time_input, &tracks));
    push_scene(&mut root, vec![character.node], Some(scene_extras(dance, &options)))?;
    add_extension(
        &mut root,
        "VRMC_vrm_animation",
        json!({ "specVersion": SPEC_VERSION, "humanoid": humanoid(&character) }),
    );
    let bin = finish_buffer(&mut root, buffer)?;
    glb::container(&root.to_vec()?, &bin)
}

/// `.vrm` of `dancer`'s mannequin at rest (see the module documentation).
pub fn encode_vrm_model(dance: &Dance, dancer: Dancer) -> Result<Vec<u8>, ExportError> {
    let motion = on_rig(motion_of(dance, dancer), Rig::Vrm)?;
    let mut root = new_root();
    let mut buffer = BufferBuilder::default();
    let look = look(dancer);
    let character = add_skeleton(&mut root, &look, &motion, NodePose::Rest);
    let body = add_body(&mut root, &mut buffer, &look, &motion.skeleton, &character)?;
    push_scene(&mut root, vec![character.node, body], None)?;
    let meta = json!({
        "name": format!("DuoDance mannequin ({})", dancer.name()),
        "version": env!("CARGO_PKG_VERSION"),
        "authors": ["DuoDance"],
        "copyrightInformation": "DuoDance; dedicated to the public domain (CC0 1.0)",
        "licenseUrl": VRM_PUBLIC_LICENSE_URL,
        "avatarPermission": "everyone",
        "allowExcessivelyViolentUsage": true,
        "allowExcessivelySexualUsage": true,
        "commercialUsage": "corporation",
        "allowPoliticalOrReligiousUsage": true,
        "allowAntisocialOrHateUsage": true,
        "creditNotation": "unnecessary",
        "allowRedistribution": true,
        "modification": "allowModificationRedistribution",
        "otherLicenseUrl": CC0_URL,
    });
    add_extension(
        &mut root,
        "VRMC_vrm",
        json!({ "specVersion": SPEC_VERSION, "meta": meta, "humanoid": humanoid(&character) }),
    );
    let bin = finish_buffer(&mut root, buffer)?;
    glb::container(&root.to_vec()?, &bin)
}

fn motion_of(dance: &Dance, dancer: Dancer) -> &duodance_motion::DancerMotion {
    match dancer {
        Dancer::Lead => &dance.lead,
        Dancer::Follow => &dance.follow,
    }
}

/// One dancer alone: bare bone names, the dancer's colour, no root bone (VRM has none).
fn look(dancer: Dancer) -> Look<'static> {
    let colour = COLOURS[match dancer {
        Dancer::Lead => 0,
        Dancer::Follow => 1,
    }];
    Look { role: dancer.name(), prefix: "", colour, root_bone: false }
}

/// `humanoid` of both extensions: every joint's VRM bone name → its node.
fn humanoid(character: &Character) -> Value {
    let bones: Map<String, Value> = Rig::Vrm
        .bone_names()
        .iter()
        .zip(&character.joints)
        .map(|(bone, node): (&&str, &Index<Node>)| (bone.to_string(), json!({ "node": node.value() })))
        .collect();
    json!({ "humanBones": bones })
}

/// Declares the root-level extension `name` with `value`, and lists it as used (not required:
/// a plain glTF reader still gets the skeleton, mesh and animation).
fn add_extension(root: &mut Root, name: &str, value: Value) {
    let extensions = root.extensions.get_or_insert_with(Default::default);
    extensions.others.insert(name.to_string(), value);
    root.extensions_used.push(name.to_string());
}
