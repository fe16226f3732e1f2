//! The JSON dance document (`application/json`), schema `Dance` in `openapi.yaml`: written by
//! [`encode`], read back by [`read::decode`] (to continue a dance, or to dance with its lead).
//!
//! Small metadata first (fps, frame count, skeletons, music, generation, warnings), then the
//! per-frame arrays, one flat row of numbers per frame: compact (no object per frame or joint)
//! and readable by streaming parsers row by row. Positions are rounded to 0.01 mm and quaternion
//! components to 1e-6: far below what a viewer shows, and fewer digits than f32's shortest form
//! (sizes in `benchmarks/export.md`).
//!
//! The layout is defined once, by [`Document`]: generic over how rows are held, so the writer
//! fills it with borrowed, rounded rows of a [`Dance`] and the reader deserialises the very same
//! field names and nesting into flat rows (no allocation per row, lists capped while parsing)
//! that it then checks. The two cannot drift apart.

pub mod read;

use std::borrow::Cow;

use duodance_motion::beat_sync::BeatSync;
use duodance_motion::cleanup::Cleanup;
use duodance_motion::looping::LoopReport;
use duodance_motion::{Dance, DancerMotion, EarlyGuidance};
use serde::ser::{SerializeSeq, Serializer};
use serde::{Deserialize, Serialize};

use crate::error::ExportError;
use crate::RootMotion;

/// The document's `format` field.
const FORMAT: &str = "duodance-dance";
/// Version of this document's layout; bumped on any incompatible change.
pub const FORMAT_VERSION: u32 = 1;
/// Decimal places of positions and translations (metres): 0.01 mm.
const POSITION_DECIMALS: i32 = 5;
/// Decimal places of quaternion components.
const ROTATION_DECIMALS: i32 = 6;
/// Names of the foot-contact columns (docs/contracts.md §2).
const CONTACT_JOINTS: [&str; 4] = ["left_ankle", "left_foot", "right_ankle", "right_foot"];

/// The length of the animation, what glTF's keyframe times span: from the first frame to the
/// last, `(frame_count − 1) / fps` (for a whole song its duration), and for a looped dance to
/// the return to the first frame, `frame_count / fps` (the loop's period).
pub(crate) fn animation_seconds(dance: &Dance) -> f32 {
    crate::gltf::key_frames(dance).len().saturating_sub(1) as f32 / dance.fps
}

pub fn encode(dance: &Dance, root_motion: RootMotion) -> Result<Vec<u8>, ExportError> {
    let document: Written<'_> = Document {
        format: Cow::Borrowed(FORMAT),
        format_version: FORMAT_VERSION,
        fps: dance.fps,
        frame_count: dance.frame_count(),
        duration_s: animation_seconds(dance),
        root_motion,
        contact_joints: CONTACT_JOINTS.map(Cow::Borrowed),
        music: Music {
            tempo_bpm: dance.music.tempo_bpm,
            beats_s: Cow::Borrowed(&dance.music.beats_s),
            duration_s: dance.music.duration_s,
        },
        generation: Generation {
            model: Cow::Borrowed(&dance.generation.model),
            model_version: Cow::Borrowed(&dance.generation.model_version),
            seed: dance.generation.seed,
            sampler: Sampler {
                steps: dance.generation.steps,
                eta: dance.generation.eta,
                guidance: dance.generation.guidance,
                early_guidance: dance.generation.early_guidance,
            },
            beat_sync: dance.generation.beat_sync,
            cleanup: dance.generation.cleanup,
            looped: dance.generation.looped,
        },
        warnings: Cow::Borrowed(&dance.warnings),
        dancers: Dancers { lead: written_dancer(&dance.lead), follow: written_dancer(&dance.follow) },
    };
    Ok(serde_json::to_vec(&document)?)
}

/// The document as written: a dance's values, borrowed and rounded on the way out.
type Written<'a> = Document<'a, Rows<'a, 3>, Rows<'a, 4>, Contacts<'a>>;

/// The whole document. `R3` holds rows of 3-vectors (positions, translations, offsets), `R4` rows
/// of quaternions, `C` the foot-contact rows.
#[derive(Serialize, Deserialize)]
struct Document<'a, R3, R4, C> {
    format: Cow<'a, str>,
    format_version: u32,
    fps: f32,
    frame_count: usize,
    duration_s: f32,
    root_motion: RootMotion,
    contact_joints: [Cow<'a, str>; 4],
    music: Music<'a>,
    generation: Generation<'a>,
    #[serde(deserialize_with = "read::at_most::<_, _, { read::MAX_WARNINGS }>")]
    warnings: Cow<'a, [String]>,
    dancers: Dancers<'a, R3, R4, C>,
}

#[derive(Serialize, Deserialize)]
struct Music<'a> {
    tempo_bpm: f32,
    #[serde(deserialize_with = "read::at_most::<_, _, { read::MAX_BEATS }>")]
    beats_s: Cow<'a, [f32]>,
    duration_s: f32,
}

#[derive(Serialize, Deserialize)]
struct Generation<'a> {
    model: Cow<'a, str>,
    model_version: Cow<'a, str>,
    seed: u64,
    sampler: Sampler,
    /// Written only when beat sync moved the steps.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    beat_sync: Option<BeatSync>,
    /// Written only when the contact clean-up ran (documents without it are raw sampler output).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    cleanup: Option<Cleanup>,
    /// Written only when the dance was closed into a loop.
    #[serde(default, rename = "loop", skip_serializing_if = "Option::is_none")]
    looped: Option<LoopReport>,
}

#[derive(Serialize, Deserialize)]
struct Sampler {
    steps: u32,
    eta: f32,
    guidance: f32,
    /// Written only when the sampler used one (older documents have none).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    early_guidance: Option<EarlyGuidance>,
}

#[derive(Serialize, Deserialize)]
struct Dancers<'a, R3, R4, C> {
    lead: Dancer<'a, R3, R4, C>,
    follow: Dancer<'a, R3, R4, C>,
}

#[derive(Serialize, Deserialize)]
struct Dancer<'a, R3, R4, C> {
    skeleton: SkeletonJson<'a, R3>,
    /// `[frames][joints × 3]`, metres.
    positions: R3,
    /// `[frames][joints × 4]`, `x, y, z, w` relative to the parent.
    rotations: R4,
    /// `[frames][3]`, metres (equal to the pelvis position).
    root_translation: R3,
    /// `[frames][4]` of 0/1 in [`CONTACT_JOINTS`] order.
    foot_contacts: C,
}

#[derive(Serialize, Deserialize)]
struct SkeletonJson<'a, R3> {
    #[serde(deserialize_with = "read::at_most::<_, _, { read::MAX_JOINTS }>")]
    joint_names: Cow<'a, [String]>,
    /// `-1` for the root.
    #[serde(deserialize_with = "read::at_most::<_, _, { read::MAX_JOINTS }>")]
    parents: Cow<'a, [i64]>,
    /// `[joints][3]`, metres, in the parent's frame.
    offsets: R3,
}

fn written_dancer(motion: &DancerMotion) -> Dancer<'_, Rows<'_, 3>, Rows<'_, 4>, Contacts<'_>> {
    let joints = motion.skeleton.joint_count();
    Dancer {
        skeleton: SkeletonJson {
            joint_names: Cow::Borrowed(&motion.skeleton.joint_names),
            parents: motion.skeleton.parents.iter().map(|p| p.map_or(-1, |p| p as i64)).collect::<Vec<_>>().into(),
            offsets: Rows { values: &motion.skeleton.offsets, per_row: 1, decimals: POSITION_DECIMALS },
        },
        positions: Rows { values: &motion.positions, per_row: joints, decimals: POSITION_DECIMALS },
        rotations: Rows { values: &motion.local_rotations, per_row: joints, decimals: ROTATION_DECIMALS },
        root_translation: Rows { values: &motion.root_translation, per_row: 1, decimals: POSITION_DECIMALS },
        foot_contacts: Contacts(&motion.foot_contacts),
    }
}

/// `values` written as rows of `per_row × N` rounded numbers.
struct Rows<'a, const N: usize> {
    values: &'a [[f32; N]],
    per_row: usize,
    decimals: i32,
}

impl<const N: usize> Serialize for Rows<'_, N> {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        let scale = 10f64.powi(self.decimals);
        let mut rows = serializer.serialize_seq(Some(self.values.len() / self.per_row))?;
        for chunk in self.values.chunks(self.per_row) {
            // `+ 0.0` turns −0.0 into 0.0 so rounding does not print "-0.0".
            let row: Vec<f64> = chunk.iter().flatten().map(|&v| (f64::from(v) * scale).round() / scale + 0.0).collect();
            rows.serialize_element(&row)?;
        }
        rows.end()
    }
}

/// Foot contacts written as rows of 0/1.
struct Contacts<'a>(&'a [[bool; 4]]);

impl Serialize for Contacts<'_> {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        let mut rows = serializer.serialize_seq(Some(self.0.len()))?;
        for frame in self.0 {
            rows.serialize_element(&frame.map(u8::from))?;
        }
        rows.end()
    }
}
