//! The decoded dance: what every encoder (JSON, glTF, BVH, PNG) reads.
//!
//! Plain data, no behaviour beyond accessors, so exporters can be tested from ground-truth motion
//! without a model. Units: metres, Y-up, a character at rest faces +Z with its left side at +X.

use serde::{Deserialize, Serialize};

/// A joint hierarchy with rest offsets (one per dancer: lead and follow have different sizes).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Skeleton {
    /// Joint names in SMPL order (`pelvis`, `left_hip`, …), see docs/contracts.md §2.
    pub joint_names: Vec<String>,
    /// Parent index of each joint; `None` for the root (joint 0).
    pub parents: Vec<Option<usize>>,
    /// Rest position of each joint relative to its parent, in the parent's frame (metres).
    /// `offsets[0]` is the root's rest position above the floor origin.
    pub offsets: Vec<[f32; 3]>,
}

impl Skeleton {
    pub fn joint_count(&self) -> usize {
        self.joint_names.len()
    }
}

/// One dancer's animation, `frames × joints`, frame-major.
///
/// Invariant: `positions` are forward kinematics of (`skeleton.offsets`, `root_translation`,
/// `local_rotations`), so every encoder reproduces them from rotations within float error.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DancerMotion {
    pub skeleton: Skeleton,
    /// Global joint positions, metres: index `frame * joints + joint`.
    pub positions: Vec<[f32; 3]>,
    /// Local joint rotations relative to the parent as unit quaternions `[x, y, z, w]`
    /// (glTF order); joint 0's is the root's global rotation. Index `frame * joints + joint`.
    pub local_rotations: Vec<[f32; 4]>,
    /// Root (pelvis) translation per frame, metres, world frame.
    pub root_translation: Vec<[f32; 3]>,
    /// Foot contacts per frame: left ankle, left foot, right ankle, right foot.
    pub foot_contacts: Vec<[bool; 4]>,
}

impl DancerMotion {
    pub fn frame_count(&self) -> usize {
        self.root_translation.len()
    }

    /// Positions of one frame, `[joints]`.
    pub fn frame_positions(&self, frame: usize) -> &[[f32; 3]] {
        let j = self.skeleton.joint_count();
        &self.positions[frame * j..(frame + 1) * j]
    }

    /// Local rotations of one frame, `[joints]`.
    pub fn frame_rotations(&self, frame: usize) -> &[[f32; 4]] {
        let j = self.skeleton.joint_count();
        &self.local_rotations[frame * j..(frame + 1) * j]
    }
}

/// The music the dance was made for, as the beat tracker heard it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct MusicInfo {
    pub tempo_bpm: f32,
    pub beats_s: Vec<f32>,
    pub duration_s: f32,
}

/// How the dance was generated, so a result can be reproduced and cached.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct GenerationInfo {
    pub model: String,
    pub model_version: String,
    pub seed: u64,
    pub steps: u32,
    pub eta: f32,
    pub guidance: f32,
    /// A stronger guidance weight for the first, noisiest steps, when the sampler used one.
    pub early_guidance: Option<EarlyGuidance>,
    /// How the steps were moved onto the dance beats; `None` when beat sync did not run or
    /// found nothing to move. Absent from documents written before beat sync existed.
    #[serde(default)]
    pub beat_sync: Option<crate::beat_sync::BeatSync>,
    /// What the contact clean-up changed, per dancer; `None` when it did not run.
    pub cleanup: Option<crate::cleanup::Cleanup>,
    /// How the dance was closed into a loop (its seam measured on the final motion); `None`
    /// when it was not looped. Absent from documents written before looping existed.
    #[serde(default, rename = "loop")]
    pub looped: Option<crate::looping::LoopReport>,
}

/// A guidance weight for the DDIM steps whose diffusion time is `t ≥ min_t` (the model
/// manifest's `sampler.early_guidance`, docs/contracts.md §5); the sampler
/// (`duodance_inference::sampler`) applies it, the dance documents record it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EarlyGuidance {
    /// The steps with diffusion time `t ≥ min_t` (0…train_steps − 1) use `weight`.
    pub min_t: i64,
    pub weight: f32,
}

/// A generated (or ground-truth) duet.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Dance {
    /// Frames per second of every per-frame array (30).
    pub fps: f32,
    pub lead: DancerMotion,
    pub follow: DancerMotion,
    pub music: MusicInfo,
    pub generation: GenerationInfo,
    /// Things the user should know, e.g. "audio truncated: decoded 24.3 s of a declared 48.6 s".
    pub warnings: Vec<String>,
}

impl Dance {
    pub fn frame_count(&self) -> usize {
        self.lead.frame_count()
    }

    /// Both dancers with their role names, in output order.
    pub fn dancers(&self) -> [(&'static str, &DancerMotion); 2] {
        [("lead", &self.lead), ("follow", &self.follow)]
    }
}
