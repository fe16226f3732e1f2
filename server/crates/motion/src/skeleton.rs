//! The 22-joint SMPL-order skeleton and `skeleton.json` (docs/contracts.md §2).

use std::path::Path;

use serde::Deserialize;

use crate::dance::Skeleton;

/// Joint names in SMPL order; `skeleton.json` must list exactly these.
pub const JOINT_NAMES: [&str; JOINT_COUNT] = [
    "pelvis",
    "left_hip",
    "right_hip",
    "spine1",
    "left_knee",
    "right_knee",
    "spine2",
    "left_ankle",
    "right_ankle",
    "spine3",
    "left_foot",
    "right_foot",
    "neck",
    "left_collar",
    "right_collar",
    "head",
    "left_shoulder",
    "right_shoulder",
    "left_elbow",
    "right_elbow",
    "left_wrist",
    "right_wrist",
];
pub const JOINT_COUNT: usize = 22;
/// SMPL parents; `-1` marks the root. Every parent precedes its children.
pub const PARENTS: [i32; JOINT_COUNT] = [-1, 0, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 9, 9, 12, 13, 14, 16, 17, 18, 19];
/// Joints whose contacts the representation stores: left ankle, left foot, right ankle, right foot.
pub const CONTACT_JOINTS: [usize; 4] = [7, 10, 8, 11];
pub const LEFT_HIP: usize = 1;
pub const RIGHT_HIP: usize = 2;
pub const LEFT_SHOULDER: usize = 16;
pub const RIGHT_SHOULDER: usize = 17;
/// Motion frames per second.
pub const FPS: u32 = 30;

/// Why a `skeleton.json` cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum SkeletonError {
    #[error("cannot read {path}: {source}")]
    Io { path: String, source: std::io::Error },
    #[error("skeleton.json is not valid: {0}")]
    Json(#[from] serde_json::Error),
    #[error("skeleton.json: {0}")]
    Mismatch(String),
}

/// Both dancers' skeletons as the model was trained with them.
#[derive(Debug, Clone, PartialEq)]
pub struct DuetSkeleton {
    pub lead: Skeleton,
    pub follow: Skeleton,
}

#[derive(Deserialize)]
struct SkeletonFile {
    joints: Vec<String>,
    parents: Vec<i32>,
    fps: u32,
    dancers: DancersFile,
    contact_joints: Vec<usize>,
}

#[derive(Deserialize)]
struct DancersFile {
    lead: DancerFile,
    follow: DancerFile,
}

#[derive(Deserialize)]
struct DancerFile {
    offsets: Vec<[f32; 3]>,
}

impl DuetSkeleton {
    pub fn load(path: &Path) -> Result<Self, SkeletonError> {
        let text = std::fs::read_to_string(path)
            .map_err(|source| SkeletonError::Io { path: path.display().to_string(), source })?;
        Self::from_json(&text)
    }

    /// Parses and checks `skeleton.json` against the contract: the server only knows how to
    /// decode this exact joint set, so any difference is an error rather than silent garbage.
    pub fn from_json(text: &str) -> Result<Self, SkeletonError> {
        let file: SkeletonFile = serde_json::from_str(text)?;
        let mismatch = |what: String| Err(SkeletonError::Mismatch(what));
        if file.joints != JOINT_NAMES {
            return mismatch(format!("joints {:?} are not the 22 SMPL joints in order", file.joints));
        }
        if file.parents != PARENTS {
            return mismatch(format!("parents {:?} are not the SMPL parents", file.parents));
        }
        if file.fps != FPS {
            return mismatch(format!("fps {} (expected {FPS})", file.fps));
        }
        if file.contact_joints != CONTACT_JOINTS {
            return mismatch(format!("contact_joints {:?} (expected {CONTACT_JOINTS:?})", file.contact_joints));
        }
        let dancer = |role: &str, offsets: Vec<[f32; 3]>| {
            if offsets.len() != JOINT_COUNT {
                return Err(SkeletonError::Mismatch(format!(
                    "{role} has {} offsets (expected {JOINT_COUNT})",
                    offsets.len()
                )));
            }
            if offsets.iter().flatten().any(|v| !v.is_finite()) {
                return Err(SkeletonError::Mismatch(format!("{role} offsets are not finite")));
            }
            Ok(smpl_skeleton(offsets))
        };
        Ok(DuetSkeleton {
            lead: dancer("lead", file.dancers.lead.offsets)?,
            follow: dancer("follow", file.dancers.follow.offsets)?,
        })
    }
}

/// A [`Skeleton`] with the SMPL joint names and parents and the given rest offsets (metres).
pub fn smpl_skeleton(offsets: Vec<[f32; 3]>) -> Skeleton {
    Skeleton {
        joint_names: JOINT_NAMES.iter().map(|n| n.to_string()).collect(),
        parents: PARENTS.iter().map(|&p| usize::try_from(p).ok()).collect(),
        offsets,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn json_with(edit: impl FnOnce(&mut serde_json::Value)) -> String {
        let offsets: Vec<[f32; 3]> = (0..JOINT_COUNT).map(|j| [0.0, 0.1 * j as f32, 0.0]).collect();
        let mut value = serde_json::json!({
            "joints": JOINT_NAMES, "parents": PARENTS, "fps": 30,
            "dancers": {"lead": {"offsets": offsets}, "follow": {"offsets": offsets}},
            "contact_joints": CONTACT_JOINTS,
        });
        edit(&mut value);
        value.to_string()
    }

    #[test]
    fn reads_a_contract_skeleton() {
        let duet = DuetSkeleton::from_json(&json_with(|_| {})).unwrap();
        assert_eq!(duet.lead.joint_count(), 22);
        assert_eq!(duet.lead.parents[0], None);
        assert_eq!(duet.lead.parents[21], Some(19));
        assert!((duet.follow.offsets[3][1] - 0.3).abs() < 1e-6);
    }

    #[test]
    fn rejects_other_skeletons_with_a_reason() {
        let wrong_parents = json_with(|v| v["parents"][4] = 0.into());
        let short = json_with(|v| v["dancers"]["follow"]["offsets"] = serde_json::json!([[0, 0, 0]]));
        let fps = json_with(|v| v["fps"] = 60.into());
        for text in [wrong_parents, short, fps] {
            assert!(matches!(DuetSkeleton::from_json(&text), Err(SkeletonError::Mismatch(_))));
        }
        assert!(matches!(DuetSkeleton::from_json("{"), Err(SkeletonError::Json(_))));
    }
}
