//! Every file of `../shared/music/` decodes, or fails with the right stable code
//! (the table of `../shared/music/README.md`).

mod common;

use duodance_audio::{compute_features, decode, decode_file, AudioError, DecodeFileError, DecodeLimits, FeatureSet};
use duodance_test_support::shared_music;

fn decode_shared(relative: &str) -> Result<duodance_audio::DecodedAudio, AudioError> {
    let bytes = std::fs::read(shared_music().join(relative)).unwrap();
    decode(&bytes, &DecodeLimits::default())
}

#[test]
fn every_track_decodes_with_its_rate_and_length() {
    // (file, native rate, channels, duration in seconds per the README, codec)
    let tracks = [
        ("fast_mono_mu-cade_mcd1.ogg", 44_100, 1, 76.8, "vorbis"),
        ("medium_pangzero_UPiPang.mp3", 44_100, 2, 83.0, "mp3"),
        ("short_6s_22k_mono_chromium-bsu_music-game.wav", 22_050, 1, 6.5, "pcm_s16le"),
        ("short_7s_u8_11k_mono_pygame_house-lo.wav", 11_025, 1, 7.1, "pcm_u8"),
        ("short_8s_latin_lmms_latin-guitar03.ogg", 44_100, 2, 8.05, "vorbis"),
        ("slow_22k_mono_alienblaster_playon.wav", 22_050, 1, 48.6, "pcm_s16le"),
        ("slow_frozen-bubble_introzik_44k_s24_45s.flac", 44_100, 2, 45.0, "flac"),
        ("slow_lmms_alf42red-mauiwowi_48k_60s.ogg", 48_000, 2, 60.0, "vorbis"),
        ("swing_openmsx_moo-moo-boogie_48k_30s.wav", 48_000, 2, 30.0, "pcm_s16le"),
        ("swing_openmsx_moo-moo-boogie_aac_30s.m4a", 48_000, 2, 30.0, "aac"),
        ("waltz34_openmsx_boogi-marabi_48k.flac", 48_000, 2, 107.3, "flac"),
    ];
    let listed: Vec<String> = std::fs::read_dir(shared_music().join("tracks"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(listed.len(), tracks.len(), "a track was added or removed: {listed:?}");
    for (name, rate, channels, duration_s, codec) in tracks {
        let audio = decode_shared(&format!("tracks/{name}")).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(audio.source.sample_rate, rate, "{name}");
        assert_eq!(audio.source.channels, channels, "{name}");
        assert_eq!(audio.source.codec, codec, "{name}");
        assert!((audio.duration_s - duration_s).abs() < 0.1, "{name}: {} s", audio.duration_s);
        assert!(audio.warnings.is_empty(), "{name}: {:?}", audio.warnings);
        let expected_len = (audio.duration_s * 15_360.0).round() as usize;
        assert_eq!(audio.samples_15360.len(), expected_len);
        let peak = audio.samples_15360.iter().fold(0.0f32, |m, s| m.max(s.abs()));
        assert!(peak > 0.05 && peak <= 1.5, "{name}: peak {peak}");
    }
}

#[test]
fn bad_inputs_fail_with_their_stable_codes() {
    let cases = [
        ("edge_empty_0bytes.wav", "empty_file"),
        ("edge_not-audio_text.mp3", "not_audio"),
        ("edge_short_0.3s.mp3", "too_short"),
        ("edge_short_0.5s_44k_stereo.wav", "too_short"),
        ("edge_silence_10s_22k_mono.wav", "silent"),
        ("edge_silence_3s_48k_stereo.flac", "silent"),
        ("edge_unsupported-codec_opus.ogg", "unsupported_codec"),
    ];
    for (name, code) in cases {
        let error = decode_shared(&format!("edge/{name}")).expect_err(name);
        assert_eq!(error.code().as_str(), code, "{name}: {error}");
    }
    let opus = decode_shared("edge/edge_unsupported-codec_opus.ogg").unwrap_err();
    assert_eq!(opus, AudioError::UnsupportedCodec { codec: "opus".to_string() });
    assert!(opus.to_string().contains("opus"));
}

#[test]
fn truncated_files_decode_what_is_there_and_say_so() {
    // (file, decoded seconds per the README, declared seconds or None if the header declares none)
    let cases = [
        ("edge_truncated_40pct.flac", 39.8, Some(107.3)),
        ("edge_truncated_header-lies.wav", 24.3, Some(48.6)),
        ("edge_truncated_midframe.mp3", 33.2, None),
    ];
    for (name, decoded_s, declared_s) in cases {
        let audio = decode_shared(&format!("edge/{name}")).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert!((audio.duration_s - decoded_s).abs() < 0.2, "{name}: {} s", audio.duration_s);
        match declared_s {
            Some(declared) => {
                let expected = format!("truncated: decoded {decoded_s:.1} s of a declared {declared:.1} s");
                assert!(audio.warnings.iter().any(|w| w == &expected), "{name}: {:?}", audio.warnings);
            }
            None => assert!(audio.warnings.iter().all(|w| !w.starts_with("truncated")), "{name}: {:?}", audio.warnings),
        }
    }
}

#[test]
fn decoding_a_file_streams_to_the_same_result_as_decoding_its_bytes() {
    // `decode_file` streams regular files to the decoder; `decode` gets the bytes in memory.
    for folder in ["tracks", "edge"] {
        for entry in std::fs::read_dir(shared_music().join(folder)).unwrap() {
            let path = entry.unwrap().path();
            let from_bytes = decode(&std::fs::read(&path).unwrap(), &DecodeLimits::default());
            let from_file = decode_file(&path, &DecodeLimits::default()).map_err(|e| match e {
                DecodeFileError::Audio { error, .. } => error,
                read => panic!("{read}"),
            });
            assert_eq!(from_file, from_bytes, "{}", path.display());
        }
    }
}

#[test]
fn formats_are_detected_by_content_not_by_name() {
    let mp3 = decode_shared("edge/edge_wrong-ext_mp3-mpeg2.5-11k_named.wav").unwrap();
    assert_eq!((mp3.source.codec.as_str(), mp3.source.sample_rate, mp3.source.channels), ("mp3", 11_025, 1));
    let vorbis = decode_shared("edge/edge_wrong-ext_oggvorbis_named.mp3").unwrap();
    assert_eq!(vorbis.source.codec, "vorbis");
    assert!(vorbis.duration_s > 1.0);
}

#[test]
fn the_same_excerpt_in_wav_and_aac_gives_nearly_the_same_features() {
    let wav = decode_shared("tracks/swing_openmsx_moo-moo-boogie_48k_30s.wav").unwrap();
    let aac = decode_shared("tracks/swing_openmsx_moo-moo-boogie_aac_30s.m4a").unwrap();
    let set = FeatureSet::parse("mel").unwrap();
    let (a, b) = (compute_features(&wav.samples_15360, &set), compute_features(&aac.samples_15360, &set));
    let frames = a.frames.min(b.frames);
    // Mid-band log-mel agrees frame by frame (AAC is lossy: not exactly).
    for band in [10, 30, 50] {
        let (x, y): (Vec<f32>, Vec<f32>) = (0..frames).map(|t| (a.frame(t)[band], b.frame(t)[band])).unzip();
        let r = common::pearson(&x, &y);
        assert!(r > 0.9, "band {band}: r = {r}");
    }
}

/// The M4A's edit list starts presentation 1,024 samples in (the AAC encoder's priming, 21 ms at
/// 48 kHz) and ends it before the last packet's padding; with both trimmed, the AAC decode lines
/// up with the WAV it was encoded from, start and end.
#[test]
fn the_aac_priming_and_padding_are_trimmed_so_m4a_and_wav_line_up() {
    let wav = decode_shared("tracks/swing_openmsx_moo-moo-boogie_48k_30s.wav").unwrap();
    let aac = decode_shared("tracks/swing_openmsx_moo-moo-boogie_aac_30s.m4a").unwrap();
    let (a, b) = (&wav.samples_15360, &aac.samples_15360);
    let span = 2 * 15_360..7 * 15_360; // 5 s of music, away from the edges
    let max_lag = 640_i64; // ±42 ms at 15,360 Hz, twice the priming
    let correlation =
        |lag: i64| -> f64 { span.clone().map(|i| a[i] as f64 * b[(i as i64 + lag) as usize] as f64).sum() };
    let best = (-max_lag..=max_lag).max_by(|&x, &y| correlation(x).total_cmp(&correlation(y))).unwrap();
    assert!(best.abs() <= 1, "the AAC decode is {best} samples (at 15,360 Hz) off the WAV");
    let extra = b.len() as i64 - a.len() as i64;
    assert!(extra.abs() <= 1, "the AAC decode is {extra} samples (at 15,360 Hz) longer than the WAV");
}
