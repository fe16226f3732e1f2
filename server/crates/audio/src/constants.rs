//! Every number of the audio–motion contract (docs/contracts.md §1) and of the librosa 0.11
//! definitions we reproduce, in one place. Nothing else in the crate hard-codes them.

// ---- The contract with the model (repeated in `model-export/.../constants.py` and the manifest) ----

/// Feature sample rate, Hz. EDGE's choice: `SAMPLE_RATE / HOP_LENGTH` = 30 frames per second,
/// the motion frame rate, so feature frame `i` and motion frame `i` are both centred at `i / 30` s.
pub const SAMPLE_RATE: u32 = 15_360;
/// STFT hop, samples at [`SAMPLE_RATE`].
pub const HOP_LENGTH: usize = 512;
/// STFT size, samples at [`SAMPLE_RATE`] (133 ms).
pub const N_FFT: usize = 2048;
/// Feature (and motion) frames per second.
pub const FPS: u32 = SAMPLE_RATE / HOP_LENGTH as u32;
const _: () = assert!((SAMPLE_RATE as usize).is_multiple_of(HOP_LENGTH) && FPS == 30);

/// Bands of the `mel` feature set.
pub const N_MELS_FEATURE: usize = 80;
/// Bands of the mel spectrogram behind MFCC and the onset envelope (librosa's default `n_mels`).
pub const N_MELS_LIBROSA_DEFAULT: usize = 128;
/// MFCC coefficients of the `baseline` set (DCT-II, orthonormal).
pub const N_MFCC: usize = 20;
/// Pitch classes of the chroma features.
pub const N_CHROMA: usize = 12;

/// Dimensions of each named feature set (docs/contracts.md §1).
pub const BASELINE_DIMS: usize = 1 + N_MFCC + N_CHROMA + 1 + 1;
pub const MEL_DIMS: usize = N_MELS_FEATURE;
pub const RHYTHM_DIMS: usize = 8;
const _: () = assert!(BASELINE_DIMS == 35);

// ---- Decoding limits ----

/// Shortest accepted audio, seconds: below one second there is no beat to dance to.
pub const MIN_DURATION_S: f32 = 1.0;
/// Default cap on decoded audio, seconds (10 min); decoding stops with `too_long` past it.
pub const DEFAULT_MAX_DURATION_S: f32 = 600.0;
/// Peak absolute amplitude (full scale = 1.0) at or below which a file counts as silent
/// (-80 dBFS: dither or an idle analogue input, never music).
pub const SILENCE_PEAK: f32 = 1e-4;
/// A file is reported truncated when it decodes to less than its header declares by more than this
/// many seconds (codec priming/padding accounts for a few ms and must not warn).
pub const TRUNCATION_TOLERANCE_S: f64 = 0.1;
/// Packets in a row that fail to decode before the stream counts as corrupt rather than damaged.
pub const MAX_CONSECUTIVE_DECODE_ERRORS: usize = 64;
/// Input frames per resampler call (native rate). Only affects speed, not the result.
pub const RESAMPLER_CHUNK_FRAMES: usize = 4096;

// ---- Spectral definitions (librosa 0.11 defaults) ----

/// Floor of power before taking decibels (`power_to_db`'s `amin`).
pub const POWER_DB_FLOOR: f32 = 1e-10;
/// Dynamic range kept below the song's maximum by librosa's `power_to_db(top_db=80)`, used by the
/// `baseline` set's MFCC and onset envelope (EDGE's definition). The `mel` set does not clip.
pub const BASELINE_TOP_DB: f32 = 80.0;

/// Chroma CENS: constant-Q bins per octave, octaves, lowest frequency (C1, Hz).
pub const CQT_BINS_PER_OCTAVE: usize = 36;
pub const CQT_OCTAVES: usize = 7;
pub const CQT_FMIN_HZ: f64 = 32.703_195_662_574_83;
/// Relative energy a constant-Q filter's spectrum may drop (librosa `sparsity`).
pub const CQT_SPARSITY: f64 = 0.01;
/// CENS quantisation thresholds of the L1-normalised chroma, each worth 0.25.
pub const CENS_QUANT_STEPS: [f32; 4] = [0.4, 0.2, 0.1, 0.05];
/// CENS temporal smoothing: a Hann window of this many non-zero taps (frames).
pub const CENS_SMOOTHING_FRAMES: usize = 41;

/// Onset peak picking (librosa `onset_detect` defaults converted to frames at 30 fps:
/// `pre_max = 0.03·sr//hop = 0`, `post_max = 1`, `pre_avg = 3`, `post_avg = 4`, `wait = 0`).
pub const ONSET_PEAK_PRE_MAX: usize = 0;
pub const ONSET_PEAK_POST_MAX: usize = 1;
pub const ONSET_PEAK_PRE_AVG: usize = 3;
pub const ONSET_PEAK_POST_AVG: usize = 4;
pub const ONSET_PEAK_WAIT: usize = 0;
pub const ONSET_PEAK_DELTA: f32 = 0.07;

// ---- Beat tracking (librosa `beat_track` / `tempo` defaults) ----

/// Centre of the log-normal tempo prior, BPM.
pub const TEMPO_PRIOR_BPM: f64 = 120.0;
/// Width of the tempo prior, octaves. librosa's is 1: at 190–215 BPM that prior alone outweighs
/// the beat's support against the 2/3-tempo reading of salsa's tresillo.
pub const TEMPO_PRIOR_STD_OCTAVES: f64 = 1.5;
/// Fastest tempo considered, BPM.
pub const MAX_TEMPO_BPM: f64 = 320.0;
/// Lags, in beat periods, at which the mean tempogram is read to score a tempo, each with its
/// weight (`beats::metrical_strength`): the eighth note (half weight: swing's eighths are uneven),
/// the beat, the half bar and the bar.
pub const TEMPO_COMB: [(f64, f64); 4] = [(0.5, 0.5), (1.0, 1.0), (2.0, 1.0), (4.0, 1.0)];
/// Candidate beat periods per frame of lag: the comb's longest lag is 4 periods, so the score is
/// linear between periods that are multiples of a quarter frame.
pub const TEMPO_PERIODS_PER_FRAME: usize = 4;
const _: () = assert!(TEMPO_COMB[TEMPO_COMB.len() - 1].0 == TEMPO_PERIODS_PER_FRAME as f64);
/// Autocorrelation window of the tempogram, seconds (8 s = 240 frames).
pub const TEMPOGRAM_WINDOW_S: f64 = 8.0;
/// How strictly the DP beat tracker keeps the tempo (Ellis 2007's `tightness`).
pub const BEAT_TIGHTNESS: f64 = 100.0;
/// Frames by which librosa's beat frames trail the beat itself: its onset envelope puts the flux
/// between frames `m − 1` and `m` at `m + 2`, so a sharp attack at frame `c` peaks at `c + 1`
/// (librosa's own `beat_track` on `clicks` at 0.5 s says 0.533 s). Beat frames and times are
/// reported this much earlier; the onset envelope and onset peaks stay exactly librosa's.
pub const BEAT_LATENCY_FRAMES: usize = 1;
/// Segments of the tempo path a drifting song's beats follow (`beats::Tempogram::tempo_path`),
/// seconds.
pub const TEMPO_PATH_SEGMENT_S: f64 = 1.0;
/// The most the tempo path changes from one segment to the next, octaves (0.085: 6%).
pub const TEMPO_PATH_MAX_CHANGE_OCTAVES: f64 = 0.085;
/// What the tempo path pays per squared octave of change between neighbouring segments, in the
/// units of the tempo score (log metrical strength): a 2% step costs 0.08, a 6% one 0.7.
pub const TEMPO_PATH_CHANGE_COST: f64 = 100.0;
/// A song whose tempo path's fastest tempo is within this ratio of its slowest is steady: its
/// beats keep one period, the global tempo's.
pub const STEADY_TEMPO_RATIO: f64 = 1.1;
/// Length of the windows of the per-window tempo (the model's 5-second window), seconds.
pub const TEMPO_WINDOW_S: f64 = 5.0;

/// Tempo that the `rhythm` set's local-tempo dimension divides by (so 120 BPM reads 1.0).
pub const RHYTHM_TEMPO_REFERENCE_BPM: f32 = 120.0;
/// Beats per bar and per dance phrase of the `rhythm` set's count phases.
pub const RHYTHM_COUNTS: [usize; 2] = [4, 8];
