//! Property test standing in for a `cargo fuzz` target (which needs a nightly toolchain): random
//! bytes and mutated real files go through decode + features and must come back as a result or
//! a typed error — never a panic, a hang or non-finite features. Bounded: 64 + 64 cases
//! (`PROPTEST_CASES` overrides), a few seconds in CI.

use duodance_audio::{compute_features, decode, DecodeLimits, FeatureSet};
use duodance_test_support::shared_music;
use proptest::prelude::*;

/// Small real files of different containers (MP3, WAV u8, OGG Vorbis, FLAC, MPEG-2.5 MP3).
const SEEDS: [&str; 5] = [
    "edge/edge_short_0.3s.mp3",
    "tracks/short_7s_u8_11k_mono_pygame_house-lo.wav",
    "tracks/short_8s_latin_lmms_latin-guitar03.ogg",
    "edge/edge_silence_3s_48k_stereo.flac",
    "edge/edge_wrong-ext_mp3-mpeg2.5-11k_named.wav",
];

fn seeds() -> Vec<Vec<u8>> {
    SEEDS.iter().map(|p| std::fs::read(shared_music().join(p)).unwrap()).collect()
}

/// Decodes and, when that succeeds, checks the features are well-formed.
fn check(bytes: &[u8]) {
    let limits = DecodeLimits { max_duration_s: 30.0, ..DecodeLimits::default() };
    match decode(bytes, &limits) {
        Ok(audio) => {
            assert!(audio.duration_s >= 1.0 && audio.duration_s <= 30.0 + 1e-3);
            assert!(audio.samples_15360.iter().all(|s| s.is_finite()));
            let set = FeatureSet::parse("baseline+mel+rhythm").unwrap();
            let features = compute_features(&audio.samples_15360, &set);
            assert_eq!(features.frames, 1 + audio.samples_15360.len() / 512);
            assert!(features.data.iter().all(|v| v.is_finite()), "non-finite features");
        }
        // A typed error (its code is the contract's by construction) is the other accepted end.
        Err(_) => {}
    }
}

/// One way of damaging a file.
#[derive(Debug, Clone)]
enum Mutation {
    Flip { at: usize, value: u8 },
    Truncate { keep: usize },
    Insert { at: usize, bytes: Vec<u8> },
}

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        4 => (any::<usize>(), any::<u8>()).prop_map(|(at, value)| Mutation::Flip { at, value }),
        1 => any::<usize>().prop_map(|keep| Mutation::Truncate { keep }),
        1 => (any::<usize>(), prop::collection::vec(any::<u8>(), 1..64))
            .prop_map(|(at, bytes)| Mutation::Insert { at, bytes }),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

    #[test]
    fn random_bytes_never_panic(bytes in prop::collection::vec(any::<u8>(), 0..4096)) {
        check(&bytes);
    }

    #[test]
    fn mutated_real_files_never_panic(
        seed in 0..SEEDS.len(),
        mutations in prop::collection::vec(mutation(), 1..12),
    ) {
        let mut bytes = seeds()[seed].clone();
        for m in mutations {
            match m {
                Mutation::Flip { at, value } if !bytes.is_empty() => {
                    let i = at % bytes.len();
                    bytes[i] = value;
                }
                Mutation::Truncate { keep } => bytes.truncate(keep % (bytes.len() + 1)),
                Mutation::Insert { at, bytes: chunk } => {
                    let i = at % (bytes.len() + 1);
                    bytes.splice(i..i, chunk);
                }
                Mutation::Flip { .. } => {}
            }
        }
        check(&bytes);
    }
}

#[test]
fn known_headers_with_garbage_bodies_fail_cleanly() {
    // Container magic followed by noise: each must be a typed error or a decode, never a panic.
    let noise: Vec<u8> = (0..2048u32).map(|i| (i.wrapping_mul(2_654_435_761) >> 24) as u8).collect();
    for magic in [
        &b"RIFF\x10\x00\x00\x00WAVEfmt "[..],
        b"fLaC",
        b"OggS\x00\x02",
        b"ID3\x04\x00",
        b"\xff\xfb\x90",
        b"\x00\x00\x00\x18ftypM4A ",
    ] {
        let mut bytes = magic.to_vec();
        bytes.extend_from_slice(&noise);
        check(&bytes);
    }
}
