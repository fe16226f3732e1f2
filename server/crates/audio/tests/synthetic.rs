//! Synthetic signals with known answers, through the whole path (WAV bytes → decode → features),
//! over a matrix of sample rates, channel counts and sample formats.

use std::f32::consts::TAU;

use duodance_audio::chroma::pitch_class_of_bin;
use duodance_audio::mel::hz_to_mel;
use duodance_audio::{compute_features, decode, track_beats, DecodeLimits, FeatureSet};
use duodance_error_code::ErrorCode;
use duodance_test_support::{wav_bytes, WavFormat};

/// `seconds` of interleaved audio: every channel carries `mono(t)`.
fn interleaved(rate: u32, channels: u16, seconds: f32, mono: impl Fn(f32) -> f32) -> Vec<f32> {
    let frames = (rate as f32 * seconds) as usize;
    (0..frames).flat_map(|i| std::iter::repeat_n(mono(i as f32 / rate as f32), channels as usize)).collect()
}

/// Clicks: 10 ms decaying 1 kHz bursts every `60 / bpm` seconds starting at `first_s`.
fn click(bpm: f32, first_s: f32) -> impl Fn(f32) -> f32 {
    let period = 60.0 / bpm;
    move |t| {
        if t < first_s {
            return 0.0;
        }
        let since = (t - first_s) % period;
        if since < 0.010 {
            0.8 * (-since / 0.002).exp() * (TAU * 1_000.0 * since).sin()
        } else {
            0.0
        }
    }
}

#[test]
fn a_click_track_at_120_bpm_gives_120_bpm_and_its_beats() {
    for rate in [22_050, 44_100] {
        let bytes = wav_bytes(WavFormat::S16, rate, 1, &interleaved(rate, 1, 20.0, click(120.0, 0.5)));
        let audio = decode(&bytes, &DecodeLimits::default()).unwrap();
        let beats = track_beats(&audio.samples_15360);
        assert!((beats.tempo_bpm - 120.0).abs() <= 1.0, "{rate} Hz: {} BPM", beats.tempo_bpm);
        assert!(beats.beats_s.len() >= 36, "{rate} Hz: {} beats", beats.beats_s.len());
        for &beat in &beats.beats_s {
            let nearest_click = 0.5 + ((beat - 0.5) / 0.5).round() * 0.5;
            assert!((beat - nearest_click).abs() <= 0.020, "{rate} Hz: beat at {beat} s");
        }
    }
}

#[test]
fn rhythm_phase_is_zero_on_the_clicks_and_tempo_reads_one() {
    let rate = 15_360;
    let bytes = wav_bytes(WavFormat::F32, rate, 1, &interleaved(rate, 1, 12.0, click(120.0, 0.5)));
    let audio = decode(&bytes, &DecodeLimits::default()).unwrap();
    let rhythm = compute_features(&audio.samples_15360, &FeatureSet::parse("rhythm").unwrap());
    // Clicks at 0.5 s + k/2 s = frames 15 + 15k: sin(phase) = 0, cos(phase) = 1 there.
    for frame in (60..300).step_by(15) {
        let row = rhythm.frame(frame);
        assert!(row[0].abs() < 1e-3 && row[1] > 0.999, "frame {frame}: {row:?}");
        assert!((row[6] - 1.0).abs() < 0.01, "frame {frame}: tempo {}", row[6]);
    }
    // Halfway between clicks the phase is ½: cos = −1.
    assert!(rhythm.frame(97)[1] < -0.97);
}

#[test]
fn a_sine_lands_in_its_mel_band_and_chroma_bin_at_every_rate_and_layout() {
    let formats = [WavFormat::U8, WavFormat::S16, WavFormat::S24, WavFormat::S32, WavFormat::F32];
    let rates = [8_000, 11_025, 16_000, 22_050, 32_000, 44_100, 48_000];
    let channel_counts = [1u16, 2, 6];
    let freq = 440.0f32; // A4: chroma class 9
    let set = FeatureSet::parse("baseline+mel").unwrap();
    let bins_hz = |band: usize| {
        // Mel band edges: 82 points equally spaced in mel from 0 to 7,680 Hz.
        hz_to_mel(7_680.0) * band as f64 / 81.0
    };
    let expected_band = (0..80).min_by(|&a, &b| {
        let (ca, cb) = (bins_hz(a + 1), bins_hz(b + 1));
        (ca - hz_to_mel(freq as f64)).abs().total_cmp(&(cb - hz_to_mel(freq as f64)).abs())
    });
    for (i, &rate) in rates.iter().enumerate() {
        // Every rate once with every format and channel count, without the full product.
        let format = formats[i % formats.len()];
        let channels = channel_counts[i % channel_counts.len()];
        let samples = interleaved(rate, channels, 2.0, |t| 0.5 * (TAU * freq * t).sin());
        let audio = decode(&wav_bytes(format, rate, channels, &samples), &DecodeLimits::default())
            .unwrap_or_else(|e| panic!("{rate} Hz {format:?} ×{channels}: {e}"));
        assert_eq!(audio.samples_15360.len(), 2 * 15_360, "{rate} Hz");
        let features = compute_features(&audio.samples_15360, &set);
        assert_eq!(features.frames, 1 + 2 * 15_360 / 512);
        let middle = features.frame(features.frames / 2);
        let chroma = &middle[21..33];
        let class = (0..12).max_by(|&a, &b| chroma[a].total_cmp(&chroma[b])).unwrap();
        assert_eq!(class, 9, "{rate} Hz {format:?} ×{channels}: chroma {chroma:?}");
        let mel = &middle[35..115];
        let band = (0..80).max_by(|&a, &b| mel[a].total_cmp(&mel[b]));
        assert_eq!(band, expected_band, "{rate} Hz {format:?} ×{channels}");
    }
    assert_eq!(pitch_class_of_bin(3 * 36 + 27), 9);
}

#[test]
fn downmix_is_the_mean_of_the_channels() {
    // Left = sine, right = −sine: the mean is silence.
    let rate = 44_100;
    let frames = rate as usize * 2;
    let samples: Vec<f32> = (0..frames)
        .flat_map(|i| {
            let s = 0.5 * (TAU * 440.0 * i as f32 / rate as f32).sin();
            [s, -s]
        })
        .collect();
    let error = decode(&wav_bytes(WavFormat::F32, rate, 2, &samples), &DecodeLimits::default()).unwrap_err();
    assert_eq!(error.code(), ErrorCode::Silent);
}

#[test]
fn decoding_stops_at_the_duration_cap() {
    let rate = 8_000;
    let samples = interleaved(rate, 1, 5.0, |t| 0.3 * (TAU * 200.0 * t).sin());
    let limits = DecodeLimits { max_duration_s: 3.0, ..DecodeLimits::default() };
    let error = decode(&wav_bytes(WavFormat::S16, rate, 1, &samples), &limits).unwrap_err();
    assert_eq!(error.code(), ErrorCode::TooLong);
    assert!(decode(&wav_bytes(WavFormat::S16, rate, 1, &samples), &DecodeLimits::default()).is_ok());
}

#[test]
fn a_header_claiming_hours_allocates_nothing_of_it() {
    // A WAV whose data chunk claims an hour but holds 2 s: decodes the 2 s, warns about truncation.
    let rate = 8_000;
    let mut bytes = wav_bytes(WavFormat::S16, rate, 1, &interleaved(rate, 1, 2.0, |t| (TAU * 300.0 * t).sin()));
    let one_hour_bytes = rate * 2 * 3_600;
    bytes[4..8].copy_from_slice(&(36 + one_hour_bytes).to_le_bytes());
    bytes[40..44].copy_from_slice(&one_hour_bytes.to_le_bytes());
    let audio = decode(&bytes, &DecodeLimits::default()).unwrap();
    assert!((audio.duration_s - 2.0).abs() < 0.01);
    assert!(
        audio.warnings.iter().any(|w| w == "truncated: decoded 2.0 s of a declared 3600.0 s"),
        "{:?}",
        audio.warnings
    );
}
