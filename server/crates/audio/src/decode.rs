//! Upload bytes → mono samples at [`SAMPLE_RATE`], with typed errors for everything else.
//!
//! The container and codec are detected from the content (never the file name). Decoding is
//! streaming: packets are decoded, downmixed (mean of channels) and resampled one at a time, so
//! memory follows the decoded duration (capped by [`DecodeLimits::max_duration_s`]) and never a
//! header's claims: those are checked against the file first ([`crate::container_bounds`]) and
//! otherwise only used to *report* truncation. The service runs this in a bounded child process
//! ([`crate::isolated`]).

use std::fs::File;
use std::io::Cursor;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};

use symphonia::core::audio::GenericAudioBufferRef;
use symphonia::core::codecs::audio::well_known as codec_ids;
use symphonia::core::codecs::audio::{AudioCodecId, AudioDecoderOptions};
use symphonia::core::errors::Error as SymphoniaError;
use symphonia::core::formats::probe::Hint;
use symphonia::core::formats::{FormatOptions, TrackType};
use symphonia::core::io::{MediaSource, MediaSourceStream};
use symphonia::core::meta::MetadataOptions;

use crate::constants::{
    DEFAULT_MAX_DURATION_S, MAX_CONSECUTIVE_DECODE_ERRORS, MIN_DURATION_S, SAMPLE_RATE, SILENCE_PEAK,
    TRUNCATION_TOLERANCE_S,
};
use crate::container_bounds;
use crate::mp4_edit::{self, Edit};
use crate::resample::StreamResampler;
use crate::AudioError;

/// What the decoder accepts.
#[derive(Debug, Clone, PartialEq)]
pub struct DecodeLimits {
    /// Decoding stops with [`AudioError::TooLong`] once more than this many seconds are decoded.
    pub max_duration_s: f32,
    /// Shorter audio is refused with [`AudioError::TooShort`].
    pub min_duration_s: f32,
}

impl Default for DecodeLimits {
    fn default() -> Self {
        Self { max_duration_s: DEFAULT_MAX_DURATION_S, min_duration_s: MIN_DURATION_S }
    }
}

/// Decoded, downmixed, resampled audio.
#[derive(Debug, Clone, PartialEq)]
pub struct DecodedAudio {
    /// Mono samples at [`SAMPLE_RATE`] (15,360 Hz), full scale ±1.
    pub samples_15360: Vec<f32>,
    /// `samples_15360.len() / SAMPLE_RATE`, seconds.
    pub duration_s: f64,
    /// What the file was.
    pub source: SourceInfo,
    /// Problems that did not stop decoding (e.g. `truncated: decoded 24.3 s of a declared 48.6 s`).
    pub warnings: Vec<String>,
}

/// The upload's own stream parameters (before downmix and resampling).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SourceInfo {
    /// Codec short name, e.g. `mp3`, `flac`, `vorbis`, `aac`, `pcm_s16le`.
    pub codec: String,
    pub sample_rate: u32,
    /// Channels of the first decoded packet.
    pub channels: usize,
    /// Duration the container/stream header declares, seconds, if it declares one.
    pub declared_duration_s: Option<f64>,
}

/// Why a file on disk could not be decoded (the CLI's entry point).
#[derive(Debug, thiserror::Error)]
pub enum DecodeFileError {
    #[error("cannot read {}: {error}", path.display())]
    Read { path: PathBuf, error: std::io::Error },
    #[error("{}: {error} [{}]", path.display(), error.code())]
    Audio { path: PathBuf, error: AudioError },
}

/// Decodes a file (see [`decode`]). A regular file is streamed to the decoder rather than read
/// into memory first.
pub fn decode_file(path: &Path, limits: &DecodeLimits) -> Result<DecodedAudio, DecodeFileError> {
    let read_error = |error| DecodeFileError::Read { path: path.to_path_buf(), error };
    let file = File::open(path).map_err(read_error)?;
    let metadata = file.metadata().map_err(read_error)?;
    let decoded = if metadata.is_file() {
        if metadata.len() == 0 {
            Err(AudioError::Empty)
        } else {
            decode_source(Box::new(file), limits)
        }
    } else {
        decode(&std::fs::read(path).map_err(read_error)?, limits)
    };
    decoded.map_err(|error| DecodeFileError::Audio { path: path.to_path_buf(), error })
}

/// Decodes a whole upload. Never panics; every failure is an [`AudioError`] with a stable code.
pub fn decode(bytes: &[u8], limits: &DecodeLimits) -> Result<DecodedAudio, AudioError> {
    if bytes.is_empty() {
        return Err(AudioError::Empty);
    }
    decode_source(Box::new(Cursor::new(bytes.to_vec())), limits)
}

/// [`decode`] of a non-empty source.
fn decode_source(mut source: Box<dyn MediaSource>, limits: &DecodeLimits) -> Result<DecodedAudio, AudioError> {
    // A header count that no allocation may follow is refused before the demuxer sizes a table
    // from it (an allocation failure aborts; it cannot be caught).
    container_bounds::check(&mut source)?;
    // Symphonia is the only code here that could panic on hostile input; real checks come first,
    // this is the last line of defence.
    let edit = mp4_edit::edit(&mut source);
    catch_unwind(AssertUnwindSafe(|| decode_checked(source, edit, limits)))
        .unwrap_or_else(|_| Err(AudioError::Corrupt { detail: "the decoder failed on this stream".to_string() }))
}

/// `edit`: the span an MP4's edit list presents. Its start (the encoder priming) and its end (the
/// last packet's padding) are trimmed here unless the demuxer already reports a delay (symphonia
/// does for MP3's LAME tag, not for MP4).
fn decode_checked(
    source: Box<dyn MediaSource>,
    edit: Option<Edit>,
    limits: &DecodeLimits,
) -> Result<DecodedAudio, AudioError> {
    let stream = MediaSourceStream::new(source, Default::default());
    let mut reader = symphonia::default::get_probe()
        .probe(&Hint::new(), stream, FormatOptions::default(), MetadataOptions::default())
        .map_err(|_| AudioError::NotAudio)?;

    let track = reader.first_track_known_codec(TrackType::Audio).ok_or(AudioError::NotAudio)?;
    let params = track.codec_params.as_ref().and_then(|params| params.audio()).ok_or(AudioError::NotAudio)?.clone();
    let (track_id, num_frames, delay) = (track.id, track.num_frames, track.delay);
    let codec = codec_name(params.codec);
    let mut decoder = symphonia::default::get_codecs()
        .make_audio_decoder(&params, &AudioDecoderOptions::default())
        .map_err(|_| AudioError::UnsupportedCodec { codec: codec.clone() })?;

    let declared_duration_s = match (num_frames, params.sample_rate) {
        (Some(frames), Some(rate)) if rate > 0 => Some(frames as f64 / rate as f64),
        _ => None,
    };
    let edit = match (delay, edit, params.sample_rate) {
        (None, Some(edit), Some(rate)) => Some((edit, rate)),
        _ => None,
    };
    let mut stream = StreamState {
        priming_left: edit.map_or(0, |(edit, rate)| edit.priming_frames(rate)),
        presented_left: edit.and_then(|(edit, rate)| edit.presented_frames(rate)),
        ..Default::default()
    };
    let mut warnings = Vec::new();
    loop {
        let packet = match reader.next_packet() {
            Ok(Some(packet)) => packet,
            Ok(None) | Err(SymphoniaError::IoError(_)) | Err(SymphoniaError::ResetRequired) => break,
            Err(SymphoniaError::DecodeError(_)) => {
                if stream.count_error() {
                    break;
                }
                continue;
            }
            Err(error) => return Err(AudioError::Corrupt { detail: error.to_string() }),
        };
        if packet.track_id != track_id {
            continue;
        }
        match decoder.decode(&packet) {
            Ok(buffer) => {
                stream.consecutive_errors = 0;
                if buffer.frames() == 0 {
                    continue;
                }
                stream.push(buffer, limits)?;
            }
            Err(SymphoniaError::DecodeError(_)) | Err(SymphoniaError::IoError(_)) => {
                if stream.count_error() {
                    break;
                }
            }
            Err(SymphoniaError::Unsupported(feature)) => {
                return Err(AudioError::UnsupportedCodec { codec: format!("{codec} ({feature})") })
            }
            Err(error) => return Err(AudioError::Corrupt { detail: error.to_string() }),
        }
    }

    let Some(resampler) = stream.resampler else {
        return Err(if stream.skipped_packets > 0 {
            AudioError::Corrupt { detail: "no packet could be decoded".to_string() }
        } else {
            AudioError::NotAudio
        });
    };
    let native_rate = stream.sample_rate;
    let decoded_native_s = resampler.input_frames() as f64 / native_rate as f64;
    let samples_15360 = resampler.finish()?;
    let duration_s = samples_15360.len() as f64 / SAMPLE_RATE as f64;

    if let Some(declared) = declared_duration_s {
        if declared - decoded_native_s > TRUNCATION_TOLERANCE_S {
            warnings.push(format!("truncated: decoded {decoded_native_s:.1} s of a declared {declared:.1} s"));
        }
    }
    if stream.skipped_packets > 0 {
        warnings.push(format!("damaged: skipped {} undecodable packets", stream.skipped_packets));
    }
    if duration_s < limits.min_duration_s as f64 {
        return Err(AudioError::TooShort { duration_s: duration_s as f32, min_s: limits.min_duration_s });
    }
    if samples_15360.iter().all(|sample| sample.abs() <= SILENCE_PEAK) {
        return Err(AudioError::Silent);
    }
    Ok(DecodedAudio {
        samples_15360,
        duration_s,
        source: SourceInfo { codec, sample_rate: native_rate, channels: stream.channels, declared_duration_s },
        warnings,
    })
}

/// The largest decoded sample magnitude accepted (full scale is 1). Float PCM may exceed full
/// scale a little; a thousand times over is a broken or hostile stream, and squared in the
/// spectra it would still stay far inside f32.
pub const MAX_SAMPLE_MAGNITUDE: f32 = 1_000.0;

/// Decoding progress across packets.
#[derive(Default)]
struct StreamState {
    /// Created at the first decoded packet (its rate is the stream's rate).
    resampler: Option<StreamResampler>,
    sample_rate: u32,
    channels: usize,
    /// Reused per-channel f32 copy of one packet.
    planes: Vec<Vec<f32>>,
    /// Reused downmix buffer of one packet.
    mono: Vec<f32>,
    consecutive_errors: usize,
    skipped_packets: usize,
    /// Leading native-rate frames still to drop: the encoder priming of an MP4 track.
    priming_left: u64,
    /// Native-rate frames still to keep after the priming, when an MP4 edit list says how long
    /// presentation lasts (the rest is the encoder's padding).
    presented_left: Option<u64>,
}

impl StreamState {
    /// Counts an undecodable packet; `true` when there were too many in a row to go on.
    fn count_error(&mut self) -> bool {
        self.consecutive_errors += 1;
        self.skipped_packets += 1;
        self.consecutive_errors > MAX_CONSECUTIVE_DECODE_ERRORS
    }

    fn push(&mut self, buffer: GenericAudioBufferRef<'_>, limits: &DecodeLimits) -> Result<(), AudioError> {
        let rate = buffer.spec().rate();
        let channels = buffer.spec().channels().count();
        if channels == 0 {
            return Err(AudioError::Corrupt { detail: "a packet has no channels".to_string() });
        }
        let resampler = match self.resampler.as_mut() {
            Some(resampler) => {
                if rate != self.sample_rate {
                    return Err(AudioError::Corrupt {
                        detail: format!("sample rate changed mid-stream from {} to {rate} Hz", self.sample_rate),
                    });
                }
                resampler
            }
            None => {
                self.sample_rate = rate;
                self.channels = channels;
                self.resampler.insert(StreamResampler::new(rate)?)
            }
        };
        buffer.copy_to_vecs_planar::<f32>(&mut self.planes);
        downmix(&self.planes, &mut self.mono);
        // Checked here, at the native rate, so the rule holds whether or not the stream is
        // resampled: features of NaN, infinite or absurdly loud samples are meaningless.
        if let Some(bad) = self.mono.iter().find(|sample| !(sample.abs() <= MAX_SAMPLE_MAGNITUDE)) {
            return Err(AudioError::Corrupt {
                detail: format!(
                    "a sample is {bad}; samples must be finite and within ±{MAX_SAMPLE_MAGNITUDE} of full scale"
                ),
            });
        }
        let priming = self.priming_left.min(self.mono.len() as u64);
        self.priming_left -= priming;
        let mut presented = &self.mono[priming as usize..];
        if let Some(left) = self.presented_left.as_mut() {
            let kept = (*left).min(presented.len() as u64);
            *left -= kept;
            presented = &presented[..kept as usize];
        }
        resampler.push(presented)?;
        let decoded_s = resampler.input_frames() as f64 / self.sample_rate as f64;
        if decoded_s > limits.max_duration_s as f64 {
            return Err(AudioError::TooLong { max_s: limits.max_duration_s });
        }
        Ok(())
    }
}

/// `mono` = the mean of the channel `planes` (already converted to f32 by symphonia). Channels are
/// added in order onto −0.0 (the neutral element of f32 `Sum`), exactly the per-frame
/// `Σ channels / count`.
fn downmix(planes: &[Vec<f32>], mono: &mut Vec<f32>) {
    mono.clear();
    mono.resize(planes.first().map_or(0, Vec::len), -0.0);
    for plane in planes {
        for (sum, &sample) in mono.iter_mut().zip(plane.iter()) {
            *sum += sample;
        }
    }
    let count = planes.len() as f32;
    for sum in mono.iter_mut() {
        *sum /= count;
    }
}

/// A short, stable name for a codec, also for codecs symphonia knows but cannot decode (so that
/// an Opus upload is refused as `unsupported_codec: opus`).
fn codec_name(codec: AudioCodecId) -> String {
    if let Some(registered) = symphonia::default::get_codecs().get_audio_decoder(codec) {
        return registered.codec.info.short_name.to_string();
    }
    let known_undecodable = [
        (codec_ids::CODEC_ID_OPUS, "opus"),
        (codec_ids::CODEC_ID_SPEEX, "speex"),
        (codec_ids::CODEC_ID_MUSEPACK, "musepack"),
        (codec_ids::CODEC_ID_AC4, "ac4"),
        (codec_ids::CODEC_ID_EAC3, "eac3"),
        (codec_ids::CODEC_ID_DCA, "dts"),
        (codec_ids::CODEC_ID_WMA, "wma"),
        (codec_ids::CODEC_ID_WAVPACK, "wavpack"),
        (codec_ids::CODEC_ID_MONKEYS_AUDIO, "monkeys_audio"),
        (codec_ids::CODEC_ID_TTA, "tta"),
        (codec_ids::CODEC_ID_ATRAC1, "atrac1"),
        (codec_ids::CODEC_ID_ATRAC3, "atrac3"),
        (codec_ids::CODEC_ID_ATRAC3PLUS, "atrac3plus"),
        (codec_ids::CODEC_ID_ATRAC9, "atrac9"),
    ];
    known_undecodable
        .iter()
        .find(|(known, _)| *known == codec)
        .map_or_else(|| format!("unknown codec {codec}"), |(_, name)| name.to_string())
}
