//! The JSON dance document (`application/json`), schema `DanceDocument` in `openapi.yaml`.
//!
//! Small metadata first (fps, frame count, skeletons, music, generation, warnings), then the
//! per-frame arrays, one flat row of numbers per frame: compact (no object per frame or joint)
//! and readable by streaming parsers row by row. Positions are rounded to 0.01 mm and quaternion
//! components to 1e-6: far below what a viewer shows, and fewer digits than f32's shortest form
//! (sizes in `benchmarks/export.md`).

use duodance_motion::{Dance, DancerMotion};
use serde::ser::{SerializeSeq, Serializer};
use serde::Serialize;

use crate::error::ExportError;
use crate::RootMotion;

/// Version of this document's layout; bumped on any incompatible change.
pub const FORMAT_VERSION: u32 = 1;
/// Decimal places of positions and translations (metres): 0.01 mm.
const POSITION_DECIMALS: i32 = 5;
/// Decimal places of quaternion components.
const ROTATION_DECIMALS: i32 = 6;
/// Names of the foot-contact columns (docs/contracts.md §2).
const CONTACT_JOINTS: [&str; 4] = ["left_ankle", "left_foot", "right_ankle", "right_foot"];

pub fn encode(dance: &Dance, root_motion: RootMotion) -> Result<Vec<u8>, ExportError> {
    let document = Document {
        format: "duodance-dance",
        format_version: FORMAT_VERSION,
        fps: dance.fps,
        frame_count: dance.frame_count(),
        duration_s: dance.frame_count() as f32 / dance.fps,
        root_motion,
        contact_joints: CONTACT_JOINTS,
        music: Music {
            tempo_bpm: dance.music.tempo_bpm,
            beats_s: &dance.music.beats_s,
            duration_s: dance.music.duration_s,
        },
        generation: Generation {
            model: &dance.generation.model,
            model_version: &dance.generation.model_version,
            seed: dance.generation.seed,
            sampler: Sampler {
                steps: dance.generation.steps,
                eta: dance.generation.eta,
                guidance: dance.generation.guidance,
            },
        },
        warnings: &dance.warnings,
        dancers: Dancers {
            lead: Dancer::new(&dance.lead),
            follow: Dancer::new(&dance.follow),
        },
    };
    Ok(serde_json::to_vec(&document)?)
}

#[derive(Serialize)]
struct Document<'a> {
    format: &'static str,
    format_version: u32,
    fps: f32,
    frame_count: usize,
    duration_s: f32,
    root_motion: RootMotion,
    contact_joints: [&'static str; 4],
    music: Music<'a>,
    generation: Generation<'a>,
    warnings: &'a [String],
    dancers: Dancers<'a>,
}

#[derive(Serialize)]
struct Music<'a> {
    tempo_bpm: f32,
    beats_s: &'a [f32],
    duration_s: f32,
}

#[derive(Serialize)]
struct Generation<'a> {
    model: &'a str,
    model_version: &'a str,
    seed: u64,
    sampler: Sampler,
}

#[derive(Serialize)]
struct Sampler {
    steps: u32,
    eta: f32,
    guidance: f32,
}

#[derive(Serialize)]
struct Dancers<'a> {
    lead: Dancer<'a>,
    follow: Dancer<'a>,
}

#[derive(Serialize)]
struct Dancer<'a> {
    skeleton: SkeletonJson<'a>,
    /// `[frames][joints × 3]`, metres.
    positions: Rows<'a, 3>,
    /// `[frames][joints × 4]`, `x, y, z, w` relative to the parent.
    rotations: Rows<'a, 4>,
    /// `[frames][3]`, metres (equal to the pelvis position).
    root_translation: Rows<'a, 3>,
    /// `[frames][4]` of 0/1 in [`CONTACT_JOINTS`] order.
    #[serde(serialize_with = "serialize_contacts")]
    foot_contacts: &'a [[bool; 4]],
}

impl<'a> Dancer<'a> {
    fn new(motion: &'a DancerMotion) -> Self {
        let joints = motion.skeleton.joint_count();
        Dancer {
            skeleton: SkeletonJson {
                joint_names: &motion.skeleton.joint_names,
                parents: motion
                    .skeleton
                    .parents
                    .iter()
                    .map(|p| p.map_or(-1, |p| p as i64))
                    .collect(),
                offsets: Rows {
                    values: &motion.skeleton.offsets,
                    per_row: 1,
                    decimals: POSITION_DECIMALS,
                },
            },
            positions: Rows {
                values: &motion.positions,
                per_row: joints,
                decimals: POSITION_DECIMALS,
            },
            rotations: Rows {
                values: &motion.local_rotations,
                per_row: joints,
                decimals: ROTATION_DECIMALS,
            },
            root_translation: Rows {
                values: &motion.root_translation,
                per_row: 1,
                decimals: POSITION_DECIMALS,
            },
            foot_contacts: &motion.foot_contacts,
        }
    }
}

#[derive(Serialize)]
struct SkeletonJson<'a> {
    joint_names: &'a [String],
    /// `-1` for the root.
    parents: Vec<i64>,
    /// `[joints][3]`, metres, in the parent's frame.
    offsets: Rows<'a, 3>,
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
            let row: Vec<f64> = chunk
                .iter()
                .flatten()
                .map(|&v| (f64::from(v) * scale).round() / scale + 0.0)
                .collect();
            rows.serialize_element(&row)?;
        }
        rows.end()
    }
}

fn serialize_contacts<S: Serializer>(
    contacts: &&[[bool; 4]],
    serializer: S,
) -> Result<S::Ok, S::Error> {
    let mut rows = serializer.serialize_seq(Some(contacts.len()))?;
    for frame in contacts.iter() {
        rows.serialize_element(&frame.map(u8::from))?;
    }
    rows.end()
}
