//! The service's decoder: uploads decoded in a child process of the real binary
//! (`duodance decode-worker`), bounded in address space. The same samples as decoding in process;
//! a child that runs out of its bound or hangs costs only its own upload (a `corrupt` refusal).

use std::path::PathBuf;
use std::time::{Duration, Instant};

use duodance_audio::{decode, ChildDecoder, DecodeLimits};

fn shared_music(relative: &str) -> Vec<u8> {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../shared/music").join(relative);
    std::fs::read(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

fn worker() -> ChildDecoder {
    ChildDecoder {
        program: env!("CARGO_BIN_EXE_duodance").into(),
        args: vec!["decode-worker".into()],
        timeout: Duration::from_secs(60),
    }
}

/// `script` run by `sh -c` with the binary as `$0`; the decoder's own arguments are ignored.
fn shell(script: &str, timeout: Duration) -> ChildDecoder {
    ChildDecoder {
        program: "/bin/sh".into(),
        args: vec!["-c".into(), script.into(), env!("CARGO_BIN_EXE_duodance").into()],
        timeout,
    }
}

#[test]
fn the_child_decodes_exactly_what_the_process_decodes() {
    let limits = DecodeLimits::default();
    for file in ["tracks/swing_openmsx_moo-moo-boogie_aac_30s.m4a", "tracks/short_7s_u8_11k_mono_pygame_house-lo.wav"] {
        let bytes = shared_music(file);
        assert_eq!(worker().decode(&bytes, &limits), decode(&bytes, &limits), "{file}");
    }
    for file in
        ["edge/edge_not-audio_text.mp3", "edge/edge_unsupported-codec_opus.ogg", "edge/edge_silence_3s_48k_stereo.flac"]
    {
        let bytes = shared_music(file);
        let (child, local) = (worker().decode(&bytes, &limits), decode(&bytes, &limits));
        assert!(local.is_err(), "{file}");
        assert_eq!(child, local, "{file}");
    }
}

#[test]
fn a_child_that_exhausts_its_address_space_is_a_corrupt_upload() {
    // The real worker under a 40 MB bound: reading a 7.8 MB FLAC and decoding it needs more, the
    // allocation fails and the child aborts (SIGABRT), as it would on a hostile header.
    let starved = shell(
        r#"exec "$0" decode-worker --max-duration-s 600 --min-duration-s 1 --address-space-bytes 40000000"#,
        Duration::from_secs(60),
    );
    let bytes = shared_music("tracks/slow_frozen-bubble_introzik_44k_s24_45s.flac");
    let error = starved.decode(&bytes, &DecodeLimits::default()).unwrap_err();
    assert_eq!(error.code(), duodance_error_code::ErrorCode::Corrupt);
    assert!(error.to_string().contains("more memory than a file of its size may use"), "{error}");
    // The bound the service computes leaves room for the same file.
    assert!(worker().decode(&bytes, &DecodeLimits::default()).is_ok());
}

#[test]
fn a_child_that_hangs_is_killed_at_its_deadline() {
    let started = Instant::now();
    let error = shell("sleep 30", Duration::from_secs(1)).decode(b"RIFF", &DecodeLimits::default()).unwrap_err();
    assert!(started.elapsed() < Duration::from_secs(10), "{:?}", started.elapsed());
    assert!(error.to_string().contains("longer than 1 s"), "{error}");
}
