//! `duodance beats AUDIO`: tempo and beat times as JSON on stdout
//! (`{"tempo_bpm", "beats_s", "duration_s", "warnings", "window_tempos"}`, docs/contracts.md §1).

use std::path::PathBuf;

use duodance_audio::constants::DEFAULT_MAX_DURATION_S;
use duodance_audio::{decode_file, track_beats, DecodeLimits, WindowTempo};

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Audio file: WAV, FLAC, MP3, OGG Vorbis or AAC (M4A/MP4), detected by content.
    pub audio: PathBuf,
    /// Longest audio accepted, seconds; longer files fail with `too_long`.
    #[arg(long, default_value_t = DEFAULT_MAX_DURATION_S)]
    pub max_duration_s: f32,
}

/// The JSON printed by `duodance beats`.
#[derive(Debug, serde::Serialize)]
struct BeatsReport<'a> {
    /// Global tempo, BPM (0 if the audio has no onsets).
    tempo_bpm: f64,
    /// Beat times, seconds from the start.
    beats_s: &'a [f64],
    /// Decoded duration, seconds.
    duration_s: f64,
    /// Non-fatal decoding problems, e.g. truncation.
    warnings: &'a [String],
    /// Tempo of consecutive 5-second windows, for tracks whose tempo drifts.
    window_tempos: &'a [WindowTempo],
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let limits = DecodeLimits { max_duration_s: args.max_duration_s, ..DecodeLimits::default() };
    let audio = decode_file(&args.audio, &limits)?;
    let beats = track_beats(&audio.samples_15360);
    let report = BeatsReport {
        tempo_bpm: beats.tempo_bpm,
        beats_s: &beats.beats_s,
        duration_s: audio.duration_s,
        warnings: &audio.warnings,
        window_tempos: &beats.window_tempos,
    };
    super::print_line(&serde_json::to_string(&report)?)
}
