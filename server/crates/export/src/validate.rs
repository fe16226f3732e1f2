//! Checks a [`Dance`] once, before any encoder indexes into it, so that a malformed dance is an
//! [`ExportError::InvalidDance`] instead of an out-of-bounds panic deep inside an encoder.

use duodance_motion::{Dance, DancerMotion};

use crate::error::ExportError;

/// Quaternions shorter than this are treated as corrupt rather than normalised.
const MIN_QUATERNION_NORM: f32 = 1e-3;

pub fn check_dance(dance: &Dance) -> Result<(), ExportError> {
    let invalid = |message: String| Err(ExportError::InvalidDance(message));
    if !(dance.fps.is_finite() && dance.fps > 0.0) {
        return invalid(format!("fps must be positive, got {}", dance.fps));
    }
    let frames = dance.frame_count();
    if frames == 0 {
        return invalid("the dance has no frames".into());
    }
    for (role, motion) in dance.dancers() {
        check_dancer(motion, frames).map_err(|message| ExportError::InvalidDance(format!("{role}: {message}")))?;
    }
    // JSON has no NaN or infinity (serde_json would write `null`, which the schema refuses).
    let music = &dance.music;
    let generation = &dance.generation;
    let scalars = [
        music.tempo_bpm,
        music.duration_s,
        generation.eta,
        generation.guidance,
        generation.early_guidance.map_or(0.0, |early| early.weight),
    ];
    if scalars.iter().chain(&music.beats_s).any(|v| !v.is_finite()) {
        return invalid("tempo, beat times, duration, eta and guidance must be finite".into());
    }
    Ok(())
}

fn check_dancer(motion: &DancerMotion, frames: usize) -> Result<(), String> {
    let skeleton = &motion.skeleton;
    let joints = skeleton.joint_count();
    if joints == 0 {
        return Err("the skeleton has no joints".into());
    }
    if skeleton.parents.len() != joints || skeleton.offsets.len() != joints {
        return Err(format!(
            "skeleton has {joints} names, {} parents and {} offsets",
            skeleton.parents.len(),
            skeleton.offsets.len()
        ));
    }
    // Encoders walk joints in index order and need every parent before its children.
    for (joint, parent) in skeleton.parents.iter().enumerate() {
        match (joint, parent) {
            (0, None) => {}
            (0, Some(_)) => return Err("joint 0 must be the root".into()),
            (_, Some(p)) if *p < joint => {}
            (_, _) => return Err(format!("joint {joint} must have a parent with a smaller index")),
        }
    }
    for name in &skeleton.joint_names {
        // BVH separates tokens by whitespace; glTF node names are prefixed with the role.
        if name.is_empty() || name.chars().any(|c| c.is_whitespace() || c.is_control()) {
            return Err(format!("joint name {name:?} must be non-empty without whitespace"));
        }
    }
    let lengths = [
        ("root_translation", motion.root_translation.len(), frames),
        ("foot_contacts", motion.foot_contacts.len(), frames),
        ("positions", motion.positions.len(), frames * joints),
        ("local_rotations", motion.local_rotations.len(), frames * joints),
    ];
    for (field, actual, expected) in lengths {
        if actual != expected {
            return Err(format!("{field} has {actual} entries, expected {expected}"));
        }
    }
    let finite = |values: &[f32]| values.iter().all(|v| v.is_finite());
    if !skeleton.offsets.iter().all(|v| finite(v))
        || !motion.positions.iter().all(|v| finite(v))
        || !motion.root_translation.iter().all(|v| finite(v))
        || !motion.local_rotations.iter().all(|q| finite(q))
    {
        return Err("offsets, positions, translations and rotations must be finite".into());
    }
    if let Some(index) =
        motion.local_rotations.iter().position(|q| q.iter().map(|c| c * c).sum::<f32>().sqrt() < MIN_QUATERNION_NORM)
    {
        return Err(format!("rotation of frame {} joint {} is not a unit quaternion", index / joints, index % joints));
    }
    Ok(())
}
