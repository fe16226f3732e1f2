//! Audio front end: decode any upload, compute the model's features, find the beat.
//!
//! This crate is the single implementation of the audio features used by training (through the
//! `duodance features` CLI) and by serving; it is also the only crate that knows symphonia,
//! rubato and the FFT libraries.
//!
//! # Layout
//! - [`constants`]: every number of the contract and of the librosa definitions.
//! - [`container_bounds`]: MP4/CAF header counts checked against their boxes before decoding.
//! - [`decode`](mod@decode): bytes → mono 15,360 Hz samples (symphonia, streaming, capped), typed errors.
//! - [`isolated`]: decoding in a child process bounded by the upload's size (the service's decoder).
//! - [`mp4_edit`]: the span an MP4's edit list presents (its encoder priming and padding are trimmed by [`decode`](fn@decode)).
//! - [`resample`]: streaming, delay-compensated rubato resampling to 15,360 Hz.
//! - [`spectrum`], [`mel`], [`mfcc`], [`constant_q`], [`chroma`], [`onset`]: librosa 0.11's definitions
//!   ([`constant_q`] is the transform, [`chroma`] folds it into chroma CENS).
//! - [`beats`]: tempo, per-window tempo and the dynamic-programming beat tracker.
//! - [`rhythm`]: the continuous beat/count phase features.
//! - [`features`]: feature sets (`baseline`, `mel`, `rhythm`, `mel+rhythm`, …) and their assembly.
//! - [`npy`]: writing `.npy` files.
//!
//! ```no_run
//! use duodance_audio::{compute_features, decode, track_beats, DecodeLimits, FeatureSet};
//! let bytes = std::fs::read("song.mp3").unwrap();
//! let audio = decode(&bytes, &DecodeLimits::default()).unwrap();
//! let features = compute_features(&audio.samples_15360, &FeatureSet::parse("mel+rhythm").unwrap());
//! assert_eq!(features.dims, 88);
//! let beats = track_beats(&audio.samples_15360);
//! println!("{} BPM, {} beats", beats.tempo_bpm, beats.beats_s.len());
//! ```

pub mod beats;
pub mod chroma;
pub mod constant_q;
pub mod constants;
pub mod container_bounds;
pub mod decode;
pub mod error;
pub mod features;
pub mod isolated;
pub mod mel;
pub mod mfcc;
pub mod mp4_edit;
pub mod npy;
pub mod onset;
mod parallel;
pub mod resample;
pub mod rhythm;
pub mod spectrum;

pub use beats::{BeatInfo, WindowTempo};
pub use decode::{decode, decode_file, DecodeFileError, DecodeLimits, DecodedAudio, SourceInfo};
pub use error::AudioError;
pub use features::{compute_features, track_beats, Analysis, FeatureBlock, FeatureSet, FeatureSetError, Features};
pub use isolated::{ChildDecoder, Decoder};
