//! Decoding real motion: 10 s of CMU salsa take 12 encoded by the data pipeline
//! (`model-export/tools/make_motion_fixture.py` → `tests/fixtures/motion/`). Positions rebuilt by
//! forward kinematics must match the stored ones within 1 cm, bone lengths must stay constant,
//! and the canonical transform must match the Python reference.

use duodance_motion::representation::{
    decode_dancer, encode_dancer, position_error, RotationSource, CONTACTS, DANCER_DIMS, PAIR_DIMS, POSITIONS,
    ROTATIONS_6D, VELOCITIES,
};
use duodance_motion::{DuetSkeleton, PlanarTransform};
use duodance_test_support::{read_npy, relative_error, repo_root};

fn fixture() -> (Vec<f32>, DuetSkeleton) {
    let dir = repo_root().join("tests/fixtures/motion");
    let (shape, frames) = read_npy(&dir.join("take12_10s.npy"));
    assert_eq!(shape, vec![300, PAIR_DIMS]);
    (frames, DuetSkeleton::load(&dir.join("skeleton.json")).unwrap())
}

#[test]
fn fk_reproduces_the_captured_positions_within_a_centimetre() {
    let (frames, duet) = fixture();
    for (role, offset, skeleton) in [("lead", 0, &duet.lead), ("follow", DANCER_DIMS, &duet.follow)] {
        for source in [RotationSource::SixD, RotationSource::FitToPositions] {
            let motion = decode_dancer(&frames, PAIR_DIMS, offset, skeleton, source).unwrap();
            let error = position_error(&motion, &frames, PAIR_DIMS, offset);
            eprintln!("{role} {source:?}: mean {:.2} µm, max {:.2} µm", error.mean_m * 1e6, error.max_m * 1e6);
            assert!(error.max_m < 0.01, "{role} {source:?}: {error:?}");
        }
    }
}

#[test]
fn bone_lengths_are_the_skeleton_offsets_on_every_frame() {
    let (frames, duet) = fixture();
    let motion = decode_dancer(&frames, PAIR_DIMS, DANCER_DIMS, &duet.follow, RotationSource::default()).unwrap();
    for f in 0..motion.frame_count() {
        let p = motion.frame_positions(f);
        for (j, parent) in motion.skeleton.parents.iter().enumerate() {
            let Some(parent) = *parent else { continue };
            let length = (0..3).map(|k| (p[j][k] - p[parent][k]).powi(2)).sum::<f32>().sqrt();
            let rest = motion.skeleton.offsets[j].iter().map(|v| v * v).sum::<f32>().sqrt();
            assert!((length - rest).abs() < 1e-4, "frame {f} joint {j}: {length} vs {rest}");
        }
    }
}

#[test]
fn contacts_and_root_come_from_their_channels_and_re_encode() {
    let (frames, duet) = fixture();
    let lead = decode_dancer(&frames, PAIR_DIMS, 0, &duet.lead, RotationSource::SixD).unwrap();
    let stored_contacts =
        |f: usize| -> [bool; 4] { std::array::from_fn(|k| frames[f * PAIR_DIMS + CONTACTS.start + k] > 0.5) };
    assert!((0..300).all(|f| lead.foot_contacts[f] == stored_contacts(f)));
    assert!(lead.foot_contacts.iter().flatten().any(|&c| c) && lead.foot_contacts.iter().flatten().any(|&c| !c));
    assert!((0..300)
        .all(|f| lead.root_translation[f]
            == [frames[f * PAIR_DIMS], frames[f * PAIR_DIMS + 1], frames[f * PAIR_DIMS + 2]]));
    let encoded = encode_dancer(&lead);
    let decoded_again = decode_dancer(&encoded, DANCER_DIMS, 0, &duet.lead, RotationSource::SixD).unwrap();
    let error = position_error(&decoded_again, &encoded, DANCER_DIMS, 0);
    assert!(error.max_m < 1e-4, "{error:?}");
    let stored_positions: Vec<f32> = frames.chunks_exact(PAIR_DIMS).flat_map(|f| f[POSITIONS].to_vec()).collect();
    let re_encoded: Vec<f32> = encoded.chunks_exact(DANCER_DIMS).flat_map(|f| f[POSITIONS].to_vec()).collect();
    assert!(relative_error(&re_encoded, &stored_positions) < 0.01);
}

#[test]
fn canonical_transform_matches_the_python_reference() {
    let (frames, _) = fixture();
    let (_, reference) = read_npy(&repo_root().join("tests/fixtures/motion/take12_canonical_f150.npy"));
    let transform = PlanarTransform::canonical_of_frame(&frames[150 * PAIR_DIMS..151 * PAIR_DIMS]);
    let mut span = frames[140 * PAIR_DIMS..160 * PAIR_DIMS].to_vec();
    transform.apply_to_frames(&mut span);
    let error = relative_error(&span, &reference);
    assert!(error < 1e-5, "relative error {error:.2e}");
}

/// Largest |rust − python| over one channel range of every frame of one dancer.
fn channel_error(rust: &[f32], python: &[f32], python_offset: usize, channels: std::ops::Range<usize>) -> f32 {
    rust.chunks_exact(DANCER_DIMS)
        .zip(python.chunks_exact(PAIR_DIMS))
        .flat_map(|(r, p)| channels.clone().map(move |c| (r[c] - p[python_offset + c]).abs()))
        .fold(0.0, f32::max)
}

#[test]
fn the_encoder_matches_the_python_reference_channel_by_channel() {
    // Python decoded the fixture by FK and encoded it again (`representation.encode`); the Rust
    // decoder and encoder make the same round trip. The lead and prefix constraints of a
    // generation are this encoder's output, so every channel must agree, not only positions.
    let (frames, duet) = fixture();
    let (shape, python) = read_npy(&repo_root().join("tests/fixtures/motion/take12_fk_encoded.npy"));
    assert_eq!(shape, vec![300, PAIR_DIMS]);
    for (role, offset, skeleton) in [("lead", 0, &duet.lead), ("follow", DANCER_DIMS, &duet.follow)] {
        let motion = decode_dancer(&frames, PAIR_DIMS, offset, skeleton, RotationSource::SixD).unwrap();
        let rust = encode_dancer(&motion);
        for (channels, name, tolerance) in [
            (POSITIONS, "positions (m)", 1e-5),
            (VELOCITIES, "velocities (m/frame)", 1e-5),
            (ROTATIONS_6D, "6D rotations", 1e-5),
        ] {
            let error = channel_error(&rust, &python, offset, channels);
            eprintln!("{role} {name}: max |rust − python| {error:.2e}");
            assert!(error < tolerance, "{role} {name}: {error:.2e}");
        }
        // Contacts are the given dance's own (a dance document's `foot_contacts`), not re-derived.
        assert_eq!(channel_error(&rust, &frames, offset, CONTACTS), 0.0, "{role} contacts");
    }
}
