//! Motion given with a request — a lead to dance with, or a dance to continue — read from
//! dance documents and turned into the sampler's constraints (inpainting, docs/contracts.md §5).

use duodance_inference::Constraints;
use duodance_motion::kinematics::forward_kinematics;
use duodance_motion::representation::{encode_dancer, DANCER_DIMS, PAIR_DIMS};
use duodance_motion::rotation::Mat3;
use duodance_motion::skeleton::FPS;
use duodance_motion::{Dance, DancerMotion, PlanarTransform};
use sha2::{Digest, Sha256};

use crate::error::GenerateError;

/// Seconds of a prefix dance kept when the request names none.
pub const DEFAULT_PREFIX_S: f32 = 1.0;
/// Longest prefix: one sampler window (150 frames, docs/contracts.md §5).
pub const MAX_PREFIX_S: f32 = 5.0;

/// Which part of a request a dance document came in; names it in errors.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MotionPart {
    Lead,
    Prefix,
}

impl MotionPart {
    pub fn name(self) -> &'static str {
        match self {
            MotionPart::Lead => "lead",
            MotionPart::Prefix => "prefix",
        }
    }
}

impl std::fmt::Display for MotionPart {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// A dance document given with a request, read and checked.
#[derive(Debug, Clone)]
pub struct GivenDance {
    pub dance: Dance,
    /// sha256 (hex) of the document's bytes: what result keys hash, as they hash the audio's.
    pub sha256: String,
}

impl GivenDance {
    /// Reads the JSON dance document sent as `part`. It may be at most as long as the longest
    /// song (`max_audio_s`): a longer lead could never be used. Parsing a long dance takes a
    /// while (about 40 MB for 10 minutes): call this off the async threads.
    pub fn read(part: MotionPart, bytes: &[u8], max_audio_s: f32) -> Result<Self, GenerateError> {
        let dance = duodance_export::read_json(bytes, max_motion_frames(max_audio_s))
            .map_err(|error| GenerateError::InvalidMotion { part, error })?;
        Ok(GivenDance { dance, sha256: hex::encode(Sha256::digest(bytes)) })
    }
}

/// Frames of the longest accepted song, `1 + floor(30 · max_audio_s)` (docs/contracts.md §1).
fn max_motion_frames(max_audio_s: f32) -> usize {
    (f64::from(max_audio_s) * f64::from(FPS)).floor() as usize + 1
}

/// Motion the new dance must keep (inpainting, docs/contracts.md §5). At most one of the two:
/// a prefix already fixes its frames' lead.
#[derive(Debug, Clone, Default)]
pub struct GivenMotion {
    /// Reactive mode: this dance's lead is kept from the new dance's first frame on (as far as
    /// it lasts); only the follow is generated.
    pub lead: Option<GivenDance>,
    /// Continuation: this dance's last `prefix_s` seconds (both dancers) become the new
    /// dance's first frames.
    pub prefix: Option<GivenDance>,
}

impl GivenMotion {
    /// The `prefix_s` a request means: the default with a prefix, refused without one or with
    /// a lead as well. Requests are resolved with this before hashing, so equal requests that
    /// are written differently share one result.
    pub(crate) fn resolve_prefix_s(&self, prefix_s: Option<f32>) -> Result<Option<f32>, GenerateError> {
        if self.lead.is_some() && self.prefix.is_some() {
            return Err(GenerateError::invalid(
                "prefix",
                "cannot be combined with `lead` (a prefix already fixes its frames' lead)",
            ));
        }
        match (&self.prefix, prefix_s) {
            (None, None) => Ok(None),
            (None, Some(_)) => Err(GenerateError::invalid("prefix_s", "applies only with a `prefix` dance")),
            (Some(_), requested) => {
                let seconds = requested.unwrap_or(DEFAULT_PREFIX_S);
                if !(seconds.is_finite() && seconds > 0.0 && seconds <= MAX_PREFIX_S) {
                    return Err(GenerateError::invalid(
                        "prefix_s",
                        format!("{seconds} is not a duration in (0, {MAX_PREFIX_S}] seconds"),
                    ));
                }
                Ok(Some(seconds))
            }
        }
    }

    /// Frames of the prefix dance kept for a resolved `prefix_s` (0 without a prefix):
    /// `round(30 · prefix_s)`, at least 1, at most the prefix dance's length.
    pub(crate) fn prefix_frames(&self, prefix_s: Option<f32>) -> usize {
        match (prefix_s, &self.prefix) {
            (Some(seconds), Some(prefix)) => {
                ((seconds * FPS as f32).round() as usize).max(1).min(prefix.dance.frame_count())
            }
            _ => 0,
        }
    }

    /// The sampler's constraints, each canonical at its first frame: the song starts canonical
    /// (window 0 is the world frame, docs/contracts.md §5), so a given motion is moved to start
    /// there, its lead at x = z = 0 facing +Z. `prefix_frames` ≤ the prefix dance's frames.
    pub(crate) fn constraints(&self, prefix_frames: usize) -> Constraints {
        let lead = self.lead.as_ref().map(|given| canonical_at_first_frame(encode_dancer(&given.dance.lead)));
        let prefix = self.prefix.as_ref().map(|given| {
            let dance = &given.dance;
            let (lead, follow) = (encode_dancer(&dance.lead), encode_dancer(&dance.follow));
            let mut pair = Vec::with_capacity(prefix_frames * PAIR_DIMS);
            for frame in dance.frame_count() - prefix_frames..dance.frame_count() {
                let values = frame * DANCER_DIMS..(frame + 1) * DANCER_DIMS;
                pair.extend_from_slice(&lead[values.clone()]);
                pair.extend_from_slice(&follow[values]);
            }
            canonical_at_first_frame(pair)
        });
        Constraints { prefix, lead }
    }
}

impl GivenMotion {
    /// Puts a generated dance into the given motion's frame, the caller's. The sampler works
    /// canonical at the given motion's first kept frame ([`constraints`](Self::constraints)), so
    /// both dancers are moved back by the inverse of that frame's canonical transform; then a
    /// given lead replaces the generated one exactly as it was sent, for as many frames as it
    /// has (after a shorter lead the generated lead goes on, posed on the given lead's skeleton).
    /// Without given motion the dance stays where the sampler put it (canonical at frame 0).
    pub(crate) fn restore(&self, dance: &mut Dance, prefix_frames: usize) {
        let (reference, frame) = match (&self.lead, &self.prefix) {
            (Some(lead), _) => (&lead.dance.lead, 0),
            (None, Some(prefix)) => (&prefix.dance.lead, prefix.dance.frame_count() - prefix_frames),
            (None, None) => return,
        };
        let pose: Vec<f32> = reference.frame_positions(frame).iter().flatten().copied().collect();
        let back = PlanarTransform::canonical_of_frame(&pose).inverse();
        back.apply_to_motion(&mut dance.lead);
        back.apply_to_motion(&mut dance.follow);
        if let Some(lead) = &self.lead {
            dance.lead = given_lead_then_generated(&lead.dance.lead, &dance.lead);
        }
    }
}

/// The given lead's frames as they are, then the generated lead's frames past its end, the
/// generated rotations and root posed on the given skeleton (forward kinematics).
fn given_lead_then_generated(given: &DancerMotion, generated: &DancerMotion) -> DancerMotion {
    let joints = given.skeleton.joint_count();
    let kept = given.frame_count().min(generated.frame_count());
    let mut lead = DancerMotion {
        skeleton: given.skeleton.clone(),
        positions: given.positions[..kept * joints].to_vec(),
        local_rotations: given.local_rotations[..kept * joints].to_vec(),
        root_translation: given.root_translation[..kept].to_vec(),
        foot_contacts: given.foot_contacts[..kept].to_vec(),
    };
    for f in kept..generated.frame_count() {
        let rotations = generated.frame_rotations(f);
        let local: Vec<Mat3> = rotations.iter().map(|&q| Mat3::from_quat(q)).collect();
        let root = generated.root_translation[f];
        lead.positions.extend(forward_kinematics(&lead.skeleton, root, &local).position);
        lead.local_rotations.extend_from_slice(rotations);
        lead.root_translation.push(root);
        lead.foot_contacts.push(generated.foot_contacts[f]);
    }
    lead
}

/// `frames` (whole 262-value dancer frames, lead first) moved by the canonical transform of
/// their first frame (docs/contracts.md §3).
fn canonical_at_first_frame(mut frames: Vec<f32>) -> Vec<f32> {
    PlanarTransform::canonical_of_frame(&frames[..DANCER_DIMS]).apply_to_frames(&mut frames);
    frames
}

#[cfg(test)]
mod tests {
    use duodance_error_code::ErrorCode;

    use super::*;
    use crate::testing::given;

    #[test]
    fn prefix_seconds_are_resolved_and_checked() {
        let dance = given(&duodance_export::synthetic::synthetic_duet(40));
        let none = GivenMotion::default();
        let prefix = GivenMotion { lead: None, prefix: Some(dance.clone()) };
        assert_eq!(none.resolve_prefix_s(None).unwrap(), None);
        assert_eq!(prefix.resolve_prefix_s(None).unwrap(), Some(DEFAULT_PREFIX_S));
        assert_eq!(prefix.resolve_prefix_s(Some(5.0)).unwrap(), Some(5.0));
        let name = |result: Result<Option<f32>, GenerateError>| match result {
            Err(GenerateError::InvalidParameter { name, .. }) => name,
            other => panic!("{other:?}"),
        };
        assert_eq!(name(none.resolve_prefix_s(Some(1.0))), "prefix_s");
        for bad in [0.0, -1.0, 5.01, f32::NAN] {
            assert_eq!(name(prefix.resolve_prefix_s(Some(bad))), "prefix_s", "{bad}");
        }
        let both = GivenMotion { lead: Some(dance.clone()), prefix: Some(dance) };
        assert_eq!(name(both.resolve_prefix_s(None)), "prefix");
        // 5 s of a 40-frame dance: the whole dance; 1 s: 30 frames.
        assert_eq!(prefix.prefix_frames(Some(5.0)), 40);
        assert_eq!(prefix.prefix_frames(Some(1.0)), 30);
        assert_eq!(none.prefix_frames(None), 0);
    }

    #[test]
    fn a_given_dance_longer_than_the_longest_song_is_refused() {
        let document = duodance_export::encode(
            &duodance_export::synthetic::synthetic_duet(62),
            duodance_export::Format::Json,
            &Default::default(),
        )
        .unwrap();
        // 2 s of audio have 61 frames.
        let error = GivenDance::read(MotionPart::Prefix, &document, 2.0).unwrap_err();
        assert_eq!(error.code(), ErrorCode::InvalidMotion);
        assert!(error.to_string().contains("`prefix`") && error.to_string().contains("62 frames"), "{error}");
        assert!(GivenDance::read(MotionPart::Prefix, &document, 2.04).is_ok());
    }
}
