//! The dance on the user's own characters: one or two humanoid glTF/GLB/VRM characters (lead,
//! follow) read, the duet retargeted onto their proportions, and one GLB holding both characters
//! (their meshes, skins and materials as they came) with the dance as animations.
//!
//! # Stages
//! 1. `read`: the container (GLB; glTF JSON with `data:` URIs only; VRM is a GLB) and the rest
//!    pose the meshes are bound in. `bones`: which node is which humanoid bone (the VRM humanoid,
//!    else the node names).
//! 2. [`Character::parse`] puts the bones into our frame: facing +Z, left at +X (a yaw `F` of
//!    the character's scene), and finds its floor (the lowest skinned vertex at rest) and the
//!    height of its toe joints above it.
//! 3. `retarget`: the duet resized to the characters' bone lengths, hand holds carried over from
//!    the source, then the contact clean-up (`duodance_motion::cleanup::clean`) at the new sizes,
//!    then each SMPL joint's rotation onto its bone.
//! 4. `write`: the two documents merged, the animations added.
//!
//! Units: metres, Y up, 30 fps (the dance's).

mod bones;
mod read;
mod retarget;
mod write;

use duodance_error_code::ErrorCode;
use duodance_motion::rotation::{sub, Mat3, Vec3};
use duodance_motion::skeleton::{JOINT_COUNT, LEFT_HIP, LEFT_SHOULDER, RIGHT_HIP, RIGHT_SHOULDER};
use duodance_motion::Dance;

pub use retarget::{retarget, Retargeted};

use crate::error::ExportError;
use crate::Dancer;

/// The largest character file read, bytes (64 MiB): a GLB avatar with its textures is a few MiB.
pub const MAX_CHARACTER_BYTES: usize = 64 << 20;

/// Why a character file cannot carry the dance. Every variant is the caller's file, not a bug.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CharacterError {
    #[error("the file is {bytes} bytes, over the {limit} bytes a character may have")]
    TooLarge { bytes: usize, limit: usize },
    #[error("not a glTF character: {0}")]
    NotGltf(String),
    #[error("unsupported: {0}")]
    Unsupported(String),
    #[error(
        "no humanoid bones: no VRM humanoid and no node named like a humanoid bone (VRM, Mixamo, SMPL, Unreal, \
         Rigify or side-suffixed names, docs/characters.md)"
    )]
    NoHumanoidBones,
    #[error("missing humanoid bones ({found_by}): {}", missing.join(", "))]
    MissingBones { found_by: String, missing: Vec<String> },
    #[error("the skeleton cannot be used: {0}")]
    Skeleton(String),
    #[error("non-finite transform: {0}")]
    NonFinite(String),
}

impl CharacterError {
    /// The stable error code: a character that cannot be used is `invalid_character` (422).
    pub fn code(&self) -> ErrorCode {
        ErrorCode::InvalidCharacter
    }
}

/// A humanoid character read from a glTF/GLB/VRM file, ready to be danced.
#[derive(Debug, Clone)]
pub struct Character {
    document: read::Document,
    hierarchy: read::Hierarchy,
    bones: bones::Bones,
    /// `F`: our frame (facing +Z, left +X) into the character's scene, a turn about +Y.
    facing: Mat3,
    /// Rest position of each SMPL joint in our frame (`F⁻¹ · scene`), metres: the bone's node,
    /// else (an optional joint) its parent's position, or for toes a point ahead of the ankle.
    rest: [Vec3; JOINT_COUNT],
    /// Height of the character's floor in its scene (its lowest skinned vertex), metres.
    floor: f32,
    /// Height of the toe joints at rest in its scene, metres (mean of both).
    toe_level: f32,
}

impl Character {
    /// Reads a character file: GLB / VRM bytes, or glTF JSON with embedded buffers.
    pub fn parse(bytes: &[u8]) -> Result<Character, CharacterError> {
        if bytes.len() > MAX_CHARACTER_BYTES {
            return Err(CharacterError::TooLarge { bytes: bytes.len(), limit: MAX_CHARACTER_BYTES });
        }
        let document = read::container(bytes)?;
        let hierarchy = read::hierarchy(&document)?;
        let bones = bones::find(&document.json, &hierarchy.names)?;
        let node = |j: usize| bones.nodes[j].expect("a required bone");
        let position = |j: usize| hierarchy.world[node(j)].position;
        // Bone names and the hierarchy must agree: each bone below the bone of its SMPL parent.
        for joint in 1..JOINT_COUNT {
            let Some(child) = bones.nodes[joint] else { continue };
            let Some(parent) = retarget::present_parent(&bones.nodes, joint) else { continue };
            let parent_node = bones.nodes[parent].expect("present");
            let mut above = hierarchy.parents[child];
            while above.is_some_and(|a| a != parent_node) {
                above = hierarchy.parents[above.unwrap()];
            }
            if above.is_none() {
                return Err(CharacterError::Skeleton(format!(
                    "bone {} (node {child}) is not below bone {} (node {parent_node})",
                    hierarchy.names[child].as_deref().unwrap_or("?"),
                    hierarchy.names[parent_node].as_deref().unwrap_or("?"),
                )));
            }
        }
        // Facing: the left side is from the right hip and shoulder to the left ones.
        let left = duodance_motion::rotation::add(
            sub(position(LEFT_HIP), position(RIGHT_HIP)),
            sub(position(LEFT_SHOULDER), position(RIGHT_SHOULDER)),
        );
        if left[0].hypot(left[2]) < 1e-4 {
            return Err(CharacterError::Skeleton("the left and right bones are in the same place".into()));
        }
        // rotation_y(θ) maps +X to (cos θ, 0, −sin θ).
        let facing = Mat3::rotation_y((-left[2]).atan2(left[0]));
        let unturn = facing.transpose();
        let mut rest = [[0.0f32; 3]; JOINT_COUNT];
        for joint in 0..JOINT_COUNT {
            rest[joint] = match bones.nodes[joint] {
                Some(n) => unturn.apply(hierarchy.world[n].position),
                None => rest[duodance_motion::skeleton::PARENTS[joint] as usize],
            };
        }
        let legs = rest[0][1] - rest[7][1].min(rest[8][1]);
        if rest[15][1] - rest[0][1] < 0.1 * legs || legs <= 0.0 {
            return Err(CharacterError::Skeleton("the character is not upright at rest (glTF is Y up)".into()));
        }
        let floor_guess = hierarchy.lowest_vertex.unwrap_or(0.0);
        // Missing toes: on the floor, a fifth of the leg ahead of the ankle.
        for (toe, ankle) in [(10, 7), (11, 8)] {
            if bones.nodes[toe].is_none() {
                let a = rest[ankle];
                rest[toe] = [a[0], floor_guess.min(a[1]), a[2] + 0.2 * legs];
            }
        }
        let toe_level = 0.5 * (rest[10][1] + rest[11][1]);
        let floor = floor_guess.min(toe_level);
        if !rest.iter().flatten().all(|v| v.is_finite()) || !floor.is_finite() {
            return Err(CharacterError::NonFinite("the bones' rest positions".into()));
        }
        Ok(Character { document, hierarchy, bones, facing, rest, floor, toe_level })
    }

    /// How the bones were found: `VRM 1.0 humanoid`, `Unreal bone names`, ….
    pub fn bones_found_by(&self) -> &str {
        &self.bones.source
    }

    /// Height of the hips (pelvis joint) above the character's floor at rest, metres.
    pub fn hips_height_m(&self) -> f32 {
        self.rest[0][1] - self.floor
    }
}

/// One GLB holding both characters dancing `dance` (a character not given is our mannequin of
/// that dancer, as [`crate::vrm_model`] makes it). Animations: `dance` (both), `lead`,
/// `follow`, a keyframe per frame. Also returns the retargeted duet (see [`Retargeted`]).
pub fn encode_on_characters(
    dance: &Dance,
    lead: Option<&Character>,
    follow: Option<&Character>,
) -> Result<(Vec<u8>, Retargeted), ExportError> {
    crate::validate::check_dance(dance)?;
    let mannequin = |dancer: Dancer| -> Result<Character, ExportError> {
        let bytes = crate::gltf::vrm::encode_vrm_model(dance, dancer)?;
        Character::parse(&bytes).map_err(|error| ExportError::Character { dancer: dancer.name(), error })
    };
    let lead_own;
    let lead = match lead {
        Some(c) => c,
        None => {
            lead_own = mannequin(Dancer::Lead)?;
            &lead_own
        }
    };
    let follow_own;
    let follow = match follow {
        Some(c) => c,
        None => {
            follow_own = mannequin(Dancer::Follow)?;
            &follow_own
        }
    };
    let retargeted = retarget(dance, lead, follow)?;
    let bytes = write::glb(dance, &retargeted, [lead, follow])?;
    Ok((bytes, retargeted))
}
