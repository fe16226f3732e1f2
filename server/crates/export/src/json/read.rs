//! Reads a JSON dance document back into a [`Dance`], for generation that keeps a given motion
//! (a lead to react to, a dance to continue).
//!
//! Only what a model can use is accepted: the contract's 22 SMPL joints in order
//! (docs/contracts.md §2; every model is checked to have exactly these when it loads), 30 fps,
//! and root motion kept. A document written with `in_place` is refused: its roots are shifted by
//! the couple's centre, so one dancer's travel there depends on the partner's and is not that
//! dancer's motion. Each dancer keeps its own skeleton offsets (a dance of another model, with
//! other body sizes, still reads).

use std::borrow::Cow;
use std::fmt;
use std::marker::PhantomData;

use duodance_motion::skeleton::{smpl_skeleton, FPS, JOINT_COUNT, JOINT_NAMES, PARENTS};
use duodance_motion::{Dance, DancerMotion, GenerationInfo, MusicInfo};
use serde::de::{DeserializeSeed, Deserializer, IgnoredAny, SeqAccess, Visitor};
use serde::Deserialize;

use super::{Document, CONTACT_JOINTS, FORMAT, FORMAT_VERSION};
use crate::validate::check_dance;
use crate::RootMotion;

/// The document as read: rows flattened while parsing, checked against the skeleton after
/// parsing so that a bad row is reported by name and index.
type Parsed = Document<'static, FlatRows<3>, FlatRows<4>, FlatRows<4>>;
type ParsedDancer = super::Dancer<'static, FlatRows<3>, FlatRows<4>, FlatRows<4>>;

/// Most entries accepted in `warnings` (a dance carries a handful).
pub const MAX_WARNINGS: usize = 256;
/// Most entries accepted in `music.beats_s`: 300 bpm for the longest song any server accepts
/// (an hour) is 18,000.
pub const MAX_BEATS: usize = 100_000;
/// Most entries accepted in a skeleton's `joint_names` and `parents` (the model has 22; a longer
/// list is refused by name after parsing, as long as it is not absurdly long).
pub const MAX_JOINTS: usize = 1_024;

/// Deserialises a JSON array of at most `MAX` elements, refusing it at element `MAX + 1`, so a
/// list cannot make the reader allocate more than `MAX` elements whatever the document's size.
pub(super) fn at_most<'de, D, T, const MAX: usize>(deserializer: D) -> Result<Cow<'static, [T]>, D::Error>
where
    D: Deserializer<'de>,
    T: Deserialize<'de> + Clone,
{
    struct Capped<T, const MAX: usize>(PhantomData<T>);
    impl<'de, T: Deserialize<'de>, const MAX: usize> Visitor<'de> for Capped<T, MAX> {
        type Value = Vec<T>;
        fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
            write!(f, "an array of at most {MAX} elements")
        }
        fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Vec<T>, A::Error> {
            let mut items = Vec::new();
            while let Some(item) = seq.next_element()? {
                if items.len() == MAX {
                    return Err(serde::de::Error::invalid_length(MAX + 1, &self));
                }
                items.push(item);
            }
            Ok(items)
        }
    }
    deserializer.deserialize_seq(Capped::<T, MAX>(PhantomData)).map(Cow::Owned)
}

/// Most numbers stored of one row (the widest the contract has is 22 joints × 4 = 88); a longer
/// row is counted to its end, not stored, and refused as ragged.
const MAX_ROW_NUMBERS: usize = 4 * MAX_JOINTS;

/// A `[rows][numbers]` array read without a `Vec` per row: the numbers of each row go straight
/// into one flat buffer of `N`-vectors as they are parsed. Rows of `Vec`s cost 24 bytes each even
/// when empty (a document of `[]` rows cost 15× its size); here the buffer holds at most 4 bytes
/// per number written (≥ 2 bytes of JSON each, `0,`), ×2 for the buffer's growth and ×1.5 while
/// it moves: at most 6 bytes per byte of document, 0.8 for a real one (tests/document_memory.rs). The first row sets the width; the first row
/// of another width is remembered and every later row is only counted, never stored.
pub(super) struct FlatRows<const N: usize> {
    values: Vec<[f32; N]>,
    rows: usize,
    /// Numbers in the first row (0 without rows).
    width: usize,
    /// `(row, numbers)` of the first row whose width differs from the first row's.
    ragged: Option<(usize, usize)>,
}

impl<'de, const N: usize> Deserialize<'de> for FlatRows<N> {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        deserializer.deserialize_seq(RowsVisitor::<N>)
    }
}

struct RowsVisitor<const N: usize>;

impl<'de, const N: usize> Visitor<'de> for RowsVisitor<N> {
    type Value = FlatRows<N>;
    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("an array of rows of numbers")
    }
    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<FlatRows<N>, A::Error> {
        let mut rows = FlatRows { values: Vec::new(), rows: 0, width: 0, ragged: None };
        loop {
            let keep = match (rows.rows, rows.ragged) {
                (0, _) => Some(None),
                (_, None) => Some(Some(rows.width)),
                (_, Some(_)) => None,
            };
            let Some(expected) = keep else {
                if seq.next_element::<IgnoredAny>()?.is_none() {
                    break;
                }
                rows.rows += 1;
                continue;
            };
            let Some(len) = seq.next_element_seed(RowSeed { out: &mut rows.values, expected })? else { break };
            match expected {
                None => rows.width = len,
                Some(width) if len != width => rows.ragged = Some((rows.rows, len)),
                Some(_) => {}
            }
            rows.rows += 1;
        }
        Ok(rows)
    }
}

/// One row, appended to `out` when it has `expected` numbers (any multiple of `N` for the first
/// row, `expected = None`); its length is returned either way.
struct RowSeed<'v, const N: usize> {
    out: &'v mut Vec<[f32; N]>,
    expected: Option<usize>,
}

impl<'de, const N: usize> DeserializeSeed<'de> for RowSeed<'_, N> {
    type Value = usize;
    fn deserialize<D: Deserializer<'de>>(self, deserializer: D) -> Result<usize, D::Error> {
        deserializer.deserialize_seq(self)
    }
}

impl<'de, const N: usize> Visitor<'de> for RowSeed<'_, N> {
    type Value = usize;
    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("a row of numbers")
    }
    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<usize, A::Error> {
        let start = self.out.len();
        let limit = self.expected.unwrap_or(MAX_ROW_NUMBERS).min(MAX_ROW_NUMBERS);
        let mut vector = [0.0f32; N];
        let mut len = 0;
        // f64 first: a number beyond f32 becomes infinite here and is refused by range later.
        while let Some(value) = seq.next_element::<f64>()? {
            if len < limit {
                vector[len % N] = value as f32;
                if len % N == N - 1 {
                    self.out.push(vector);
                }
            }
            len += 1;
        }
        let complete = len <= limit
            && match self.expected {
                None => len % N == 0,
                Some(expected) => len == expected,
            };
        if !complete {
            self.out.truncate(start);
        }
        Ok(len)
    }
}

/// Why bytes are not a usable dance document. Every variant is the client's mistake: code
/// `invalid_motion` (docs/contracts.md §6).
#[derive(Debug, thiserror::Error)]
pub enum ReadError {
    #[error("not JSON: {0}")]
    NotJson(serde_json::Error),
    /// Valid JSON, but a field is missing or has the wrong type.
    #[error("not a dance document (schema `Dance` of openapi.yaml): {0}")]
    Schema(serde_json::Error),
    #[error("`format` is {0:?}, expected \"duodance-dance\"")]
    WrongFormat(String),
    #[error("`format_version` {0} is not supported (this server reads version {FORMAT_VERSION})")]
    UnsupportedVersion(u32),
    #[error("the dance was exported in place (`root_motion` = in_place), which removes the couple's travel; export it with root motion (in_place=false, the default)")]
    InPlace,
    #[error("`fps` is {0}, expected {FPS}")]
    FrameRate(f32),
    #[error("`contact_joints` are {0:?}, expected {CONTACT_JOINTS:?}")]
    ContactJoints(Vec<String>),
    #[error("the dance has no frames")]
    NoFrames,
    #[error("the dance has {frames} frames; at most {max} are accepted")]
    TooManyFrames { frames: usize, max: usize },
    /// The skeleton is not the model's (joint names or parents differ).
    #[error("{dancer}: {message}")]
    Skeleton { dancer: &'static str, message: String },
    #[error("{dancer}.{field} has {rows} rows, expected {expected}")]
    RowCount { dancer: &'static str, field: &'static str, rows: usize, expected: usize },
    #[error("{dancer}.{field} row {row} has {len} numbers, expected {expected}")]
    RaggedRow { dancer: &'static str, field: &'static str, row: usize, len: usize, expected: usize },
    /// A number beyond what the field can mean (`MAX_COORDINATE_M`, `MAX_QUATERNION_COMPONENT`)
    /// or too large for f32 (JSON itself has no NaN or infinity).
    #[error("{dancer}.{field} row {row} has a number out of range (|value| ≤ {limit})")]
    OutOfRange { dancer: &'static str, field: &'static str, row: usize, limit: f32 },
    #[error("{dancer}.foot_contacts row {row} has a value other than 0 or 1")]
    Contact { dancer: &'static str, row: usize },
    /// Anything else the encoders would refuse (a zero quaternion, non-finite music times, …).
    #[error("{0}")]
    Invalid(String),
}

impl ReadError {
    /// The stable error code of docs/contracts.md §6.
    pub fn code(&self) -> duodance_error_code::ErrorCode {
        duodance_error_code::ErrorCode::InvalidMotion
    }

    fn from_json(error: serde_json::Error) -> Self {
        match error.classify() {
            serde_json::error::Category::Data => ReadError::Schema(error),
            _ => ReadError::NotJson(error),
        }
    }
}

/// Parses and checks a document written by `json::encode` (or by hand to its schema) of at
/// most `max_frames` frames.
pub fn decode(bytes: &[u8], max_frames: usize) -> Result<Dance, ReadError> {
    let document: Parsed = serde_json::from_slice(bytes).map_err(ReadError::from_json)?;
    if document.format != FORMAT {
        return Err(ReadError::WrongFormat(document.format.into_owned()));
    }
    if document.format_version != FORMAT_VERSION {
        return Err(ReadError::UnsupportedVersion(document.format_version));
    }
    if document.root_motion == RootMotion::InPlace {
        return Err(ReadError::InPlace);
    }
    if document.fps != FPS as f32 {
        return Err(ReadError::FrameRate(document.fps));
    }
    if document.contact_joints != CONTACT_JOINTS {
        return Err(ReadError::ContactJoints(document.contact_joints.map(|c| c.into_owned()).to_vec()));
    }
    let frames = document.frame_count;
    if frames == 0 {
        return Err(ReadError::NoFrames);
    }
    if frames > max_frames {
        return Err(ReadError::TooManyFrames { frames, max: max_frames });
    }
    let generation = document.generation;
    let dance = Dance {
        fps: document.fps,
        lead: dancer("lead", document.dancers.lead, frames)?,
        follow: dancer("follow", document.dancers.follow, frames)?,
        music: MusicInfo {
            tempo_bpm: document.music.tempo_bpm,
            beats_s: document.music.beats_s.into_owned(),
            duration_s: document.music.duration_s,
        },
        generation: GenerationInfo {
            model: generation.model.into_owned(),
            model_version: generation.model_version.into_owned(),
            seed: generation.seed,
            steps: generation.sampler.steps,
            eta: generation.sampler.eta,
            guidance: generation.sampler.guidance,
            early_guidance: generation.sampler.early_guidance,
            beat_sync: generation.beat_sync,
            cleanup: generation.cleanup,
            looped: generation.looped,
        },
        warnings: document.warnings.into_owned(),
    };
    check_dance(&dance).map_err(|e| ReadError::Invalid(e.to_string()))?;
    Ok(dance)
}

fn dancer(role: &'static str, dancer: ParsedDancer, frames: usize) -> Result<DancerMotion, ReadError> {
    let skeleton_error = |message: String| ReadError::Skeleton { dancer: role, message };
    if dancer.skeleton.joint_names.as_ref() != JOINT_NAMES {
        return Err(skeleton_error(format!(
            "joint_names {:?} are not the model's {JOINT_COUNT} SMPL joints in order",
            dancer.skeleton.joint_names
        )));
    }
    if !dancer.skeleton.parents.iter().copied().eq(PARENTS.iter().map(|&p| i64::from(p))) {
        return Err(skeleton_error(format!(
            "parents {:?} are not the SMPL parents {PARENTS:?}",
            dancer.skeleton.parents
        )));
    }
    let vectors = Vectors { dancer: role };
    let offsets =
        vectors.flatten::<3>("skeleton.offsets", dancer.skeleton.offsets, JOINT_COUNT, 1, MAX_COORDINATE_M)?;
    let positions = vectors.flatten::<3>("positions", dancer.positions, frames, JOINT_COUNT, MAX_COORDINATE_M)?;
    let local_rotations =
        vectors.flatten::<4>("rotations", dancer.rotations, frames, JOINT_COUNT, MAX_QUATERNION_COMPONENT)?;
    let root_translation =
        vectors.flatten::<3>("root_translation", dancer.root_translation, frames, 1, MAX_COORDINATE_M)?;
    let foot_contacts = contacts(role, dancer.foot_contacts, frames)?;
    Ok(DancerMotion { skeleton: smpl_skeleton(offsets), positions, local_rotations, root_translation, foot_contacts })
}

/// The largest |coordinate| accepted in positions, offsets and root translations, metres: far
/// beyond any dance floor, and small enough that every distance, square and product the cleanup,
/// kinematics and encoders form stays finite in f32.
pub const MAX_COORDINATE_M: f32 = 1.0e4;

/// The largest |component| of a rotation quaternion accepted (unit quaternions have ≤ 1; an
/// unnormalised one is normalised, and its squared norm must stay finite).
pub const MAX_QUATERNION_COMPONENT: f32 = 1.0e3;

/// Turns one dancer's rows into flat `[f32; N]` values, naming the dancer in errors.
struct Vectors {
    dancer: &'static str,
}

impl Vectors {
    /// `rows` must be `count` rows of `per_row × N` numbers within ±`limit`.
    fn flatten<const N: usize>(
        &self,
        field: &'static str,
        rows: FlatRows<N>,
        count: usize,
        per_row: usize,
        limit: f32,
    ) -> Result<Vec<[f32; N]>, ReadError> {
        let dancer = self.dancer;
        let expected = per_row * N;
        if rows.rows != count {
            return Err(ReadError::RowCount { dancer, field, rows: rows.rows, expected: count });
        }
        if count > 0 && rows.width != expected {
            return Err(ReadError::RaggedRow { dancer, field, row: 0, len: rows.width, expected });
        }
        if let Some((row, len)) = rows.ragged {
            return Err(ReadError::RaggedRow { dancer, field, row, len, expected });
        }
        if let Some(at) = rows.values.iter().flatten().position(|v| !(v.abs() <= limit)) {
            return Err(ReadError::OutOfRange { dancer, field, row: at / expected, limit });
        }
        Ok(rows.values)
    }
}

fn contacts(dancer: &'static str, rows: FlatRows<4>, frames: usize) -> Result<Vec<[bool; 4]>, ReadError> {
    let field = "foot_contacts";
    if rows.rows != frames {
        return Err(ReadError::RowCount { dancer, field, rows: rows.rows, expected: frames });
    }
    if frames > 0 && rows.width != 4 {
        return Err(ReadError::RaggedRow { dancer, field, row: 0, len: rows.width, expected: 4 });
    }
    if let Some((row, len)) = rows.ragged {
        return Err(ReadError::RaggedRow { dancer, field, row, len, expected: 4 });
    }
    rows.values
        .iter()
        .enumerate()
        .map(|(row, values)| match values.iter().all(|&v| v == 0.0 || v == 1.0) {
            true => Ok(values.map(|v| v == 1.0)),
            false => Err(ReadError::Contact { dancer, row }),
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synthetic::synthetic_duet;
    use serde_json::{json, Value};

    const MAX_FRAMES: usize = 1000;

    fn written(frames: usize) -> Value {
        let bytes = super::super::encode(&synthetic_duet(frames), RootMotion::World).unwrap();
        serde_json::from_slice(&bytes).unwrap()
    }

    fn read(document: &Value) -> Result<Dance, ReadError> {
        decode(&serde_json::to_vec(document).unwrap(), MAX_FRAMES)
    }

    fn read_with(edit: impl FnOnce(&mut Value)) -> ReadError {
        let mut document = written(12);
        edit(&mut document);
        read(&document).expect_err("the edited document must be refused")
    }

    #[test]
    fn what_the_writer_writes_the_reader_reads_back_within_the_rounding() {
        let mut dance = synthetic_duet(40);
        dance.generation.early_guidance = Some(duodance_motion::EarlyGuidance { min_t: 832, weight: 5.75 });
        dance.generation.looped = Some(duodance_motion::looping::LoopReport {
            seam_m: 0.021,
            largest_step_m: 0.083,
            blend_frames: 30,
            travel_m: 1.7,
            turn_rad: -0.4,
        });
        let bytes = super::super::encode(&dance, RootMotion::World).unwrap();
        let back = decode(&bytes, MAX_FRAMES).unwrap();
        assert_eq!(back.frame_count(), 40);
        assert_eq!((back.fps, &back.music.beats_s, &back.warnings), (dance.fps, &dance.music.beats_s, &dance.warnings));
        assert_eq!(back.generation, dance.generation);
        for ((_, got), (_, want)) in back.dancers().into_iter().zip(dance.dancers()) {
            assert_eq!(got.skeleton.joint_names, want.skeleton.joint_names);
            assert_eq!(got.skeleton.parents, want.skeleton.parents);
            assert_eq!(got.foot_contacts, want.foot_contacts);
            let worst = |a: &[f32], b: &[f32]| a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f32::max);
            let flat3 = |v: &[[f32; 3]]| v.iter().flatten().copied().collect::<Vec<f32>>();
            let flat4 = |v: &[[f32; 4]]| v.iter().flatten().copied().collect::<Vec<f32>>();
            // Positions are written to 1e-5 m, quaternion components to 1e-6.
            assert!(worst(&flat3(&got.positions), &flat3(&want.positions)) <= 0.5e-5 + 1e-6);
            assert!(worst(&flat3(&got.root_translation), &flat3(&want.root_translation)) <= 0.5e-5 + 1e-6);
            assert!(worst(&flat3(&got.skeleton.offsets), &flat3(&want.skeleton.offsets)) <= 0.5e-5 + 1e-6);
            assert!(worst(&flat4(&got.local_rotations), &flat4(&want.local_rotations)) <= 0.5e-6 + 1e-7);
        }
        // Written again, the read dance gives the same bytes: nothing was lost or renamed.
        assert_eq!(super::super::encode(&back, RootMotion::World).unwrap(), bytes);
    }

    #[test]
    fn broken_json_and_other_documents_are_named() {
        assert!(matches!(decode(b"{\"format\": ", MAX_FRAMES), Err(ReadError::NotJson(_))));
        assert!(matches!(decode(b"RIFF....WAVE", MAX_FRAMES), Err(ReadError::NotJson(_))));
        assert!(matches!(decode(b"{\"asset\": {\"version\": \"2.0\"}}", MAX_FRAMES), Err(ReadError::Schema(_))));
        let missing = read_with(|d| drop(d.as_object_mut().unwrap().remove("dancers")));
        assert!(matches!(&missing, ReadError::Schema(_)) && missing.to_string().contains("dancers"), "{missing}");
        assert!(matches!(read_with(|d| d["format"] = json!("gltf")), ReadError::WrongFormat(f) if f == "gltf"));
        assert!(matches!(read_with(|d| d["format_version"] = json!(2)), ReadError::UnsupportedVersion(2)));
        assert!(matches!(read_with(|d| d["root_motion"] = json!("in_place")), ReadError::InPlace));
        assert!(matches!(read_with(|d| d["fps"] = json!(60)), ReadError::FrameRate(f) if f == 60.0));
        assert!(matches!(read_with(|d| d["contact_joints"][0] = json!("left_toe")), ReadError::ContactJoints(_)));
    }

    #[test]
    fn a_skeleton_other_than_the_models_is_refused() {
        let renamed = read_with(|d| d["dancers"]["follow"]["skeleton"]["joint_names"][3] = json!("spine"));
        assert!(matches!(renamed, ReadError::Skeleton { dancer: "follow", .. }), "{renamed}");
        let fewer = read_with(|d| drop(d["dancers"]["lead"]["skeleton"]["joint_names"].as_array_mut().unwrap().pop()));
        assert!(matches!(fewer, ReadError::Skeleton { dancer: "lead", .. }), "{fewer}");
        let reparented = read_with(|d| d["dancers"]["lead"]["skeleton"]["parents"][4] = json!(0));
        assert!(matches!(reparented, ReadError::Skeleton { dancer: "lead", .. }), "{reparented}");
    }

    #[test]
    fn rows_must_match_the_frames_and_joints() {
        let short = read_with(|d| drop(d["dancers"]["lead"]["positions"].as_array_mut().unwrap().pop()));
        assert!(
            matches!(short, ReadError::RowCount { dancer: "lead", field: "positions", rows: 11, expected: 12 }),
            "{short}"
        );
        let declared = read_with(|d| d["frame_count"] = json!(13));
        assert!(matches!(declared, ReadError::RowCount { rows: 12, expected: 13, .. }), "{declared}");
        let ragged = read_with(|d| drop(d["dancers"]["follow"]["rotations"][5].as_array_mut().unwrap().pop()));
        assert!(
            matches!(
                ragged,
                ReadError::RaggedRow { dancer: "follow", field: "rotations", row: 5, len: 87, expected: 88 }
            ),
            "{ragged}"
        );
        let offsets = read_with(|d| d["dancers"]["lead"]["skeleton"]["offsets"][2] = json!([0.0, 1.0]));
        assert!(matches!(offsets, ReadError::RaggedRow { field: "skeleton.offsets", row: 2, .. }), "{offsets}");
        let contacts = read_with(|d| d["dancers"]["lead"]["foot_contacts"][0] = json!([0, 1, 0]));
        assert!(matches!(contacts, ReadError::RaggedRow { field: "foot_contacts", row: 0, .. }), "{contacts}");
        assert!(matches!(
            read_with(|d| d["dancers"]["lead"]["foot_contacts"][3][1] = json!(2)),
            ReadError::Contact { row: 3, .. }
        ));
    }

    #[test]
    fn numbers_beyond_f32_and_degenerate_rotations_are_refused() {
        let huge = read_with(|d| d["dancers"]["follow"]["root_translation"][7][0] = json!(1e39));
        assert!(
            matches!(huge, ReadError::OutOfRange { dancer: "follow", field: "root_translation", row: 7, .. }),
            "{huge}"
        );
        // Finite in f32 but beyond what a coordinate or a rotation can mean (a 1e38 position once
        // overflowed to a non-finite value deep in the pipeline, a 500).
        for (field, row) in [("positions", 3), ("rotations", 4), ("root_translation", 0)] {
            let error = read_with(|d| d["dancers"]["lead"][field][row][1] = json!(1e38));
            assert!(matches!(error, ReadError::OutOfRange { dancer: "lead", field: f, .. } if f == field), "{error}");
        }
        let offset = read_with(|d| d["dancers"]["lead"]["skeleton"]["offsets"][5][2] = json!(-2e4));
        assert!(matches!(offset, ReadError::OutOfRange { field: "skeleton.offsets", .. }), "{offset}");
        let zero = read_with(|d| {
            let row = d["dancers"]["lead"]["rotations"][2].as_array_mut().unwrap();
            row[..4].iter_mut().for_each(|c| *c = json!(0.0));
        });
        assert!(matches!(&zero, ReadError::Invalid(m) if m.contains("quaternion")), "{zero}");
        assert!(matches!(read_with(|d| d["music"]["tempo_bpm"] = json!(1e39)), ReadError::Invalid(_)));
    }

    #[test]
    fn length_is_bounded() {
        assert!(matches!(read_with(|d| d["frame_count"] = json!(0)), ReadError::NoFrames));
        let document = written(12);
        let bytes = serde_json::to_vec(&document).unwrap();
        assert!(matches!(decode(&bytes, 11), Err(ReadError::TooManyFrames { frames: 12, max: 11 })));
        assert!(decode(&bytes, 12).is_ok());
    }
}
