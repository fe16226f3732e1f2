//! Feature sets and their computation: `baseline`, `mel`, `rhythm` and compositions such as
//! `mel+rhythm` (docs/contracts.md §1), all `[frames, dims]` at 30 fps with
//! `frames = 1 + samples / 512`, frame `i` centred at `i / 30` s.

use std::cell::OnceCell;
use std::fmt;

use crate::beats::{track_beats_from_envelope, BeatInfo};
use crate::chroma::chroma_cens;
use crate::constants::{
    BASELINE_DIMS, BASELINE_TOP_DB, MEL_DIMS, N_MELS_FEATURE, N_MELS_LIBROSA_DEFAULT, N_MFCC, RHYTHM_DIMS,
};
use crate::mel::{clip_below_peak, log_mel_spectrograms, MelFilterbank};
use crate::mfcc::mfcc;
use crate::onset::{onset_peaks, onset_strength, BandAggregate};
use crate::rhythm::rhythm_features;
use crate::spectrum::frame_count;

/// Per-frame values, row-major `[frames, dims]` (float32, as written to `.npy`).
#[derive(Debug, Clone, PartialEq)]
pub struct Features {
    pub frames: usize,
    pub dims: usize,
    pub data: Vec<f32>,
}

impl Features {
    pub fn zeros(frames: usize, dims: usize) -> Self {
        Self { frames, dims, data: vec![0.0; frames * dims] }
    }

    /// The `dims` values of frame `t`.
    pub fn frame(&self, t: usize) -> &[f32] {
        &self.data[t * self.dims..(t + 1) * self.dims]
    }

    pub fn frame_mut(&mut self, t: usize) -> &mut [f32] {
        &mut self.data[t * self.dims..(t + 1) * self.dims]
    }

    /// Column `d` over all frames.
    pub fn column(&self, d: usize) -> Vec<f32> {
        self.data.iter().skip(d).step_by(self.dims).copied().collect()
    }

    /// Concatenates feature blocks of the same frame count along dims, in order.
    fn concat(blocks: &[Features]) -> Features {
        let frames = blocks.first().map_or(0, |b| b.frames);
        let dims = blocks.iter().map(|b| b.dims).sum();
        let mut out = Features::zeros(frames, dims);
        for t in 0..frames {
            let mut offset = 0;
            for block in blocks {
                out.frame_mut(t)[offset..offset + block.dims].copy_from_slice(block.frame(t));
                offset += block.dims;
            }
        }
        out
    }

    /// Writes `[frames, dims]` float32 `.npy` (version 1.0, little endian, C order).
    pub fn write_npy<W: std::io::Write>(&self, out: W) -> std::io::Result<()> {
        crate::npy::write_f32(out, &[self.frames, self.dims], &self.data)
    }
}

/// One named block of features.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum FeatureBlock {
    /// 35: onset envelope (1), MFCC (20), chroma CENS (12), onset peak (1), beat (1) — EDGE's.
    Baseline,
    /// 80: log-mel power spectrogram, dB, no clipping.
    Mel,
    /// 8: beat / 4-count / 8-count phases as sin-cos pairs, local tempo, onset envelope.
    Rhythm,
}

impl FeatureBlock {
    pub fn name(self) -> &'static str {
        match self {
            FeatureBlock::Baseline => "baseline",
            FeatureBlock::Mel => "mel",
            FeatureBlock::Rhythm => "rhythm",
        }
    }

    pub fn dims(self) -> usize {
        match self {
            FeatureBlock::Baseline => BASELINE_DIMS,
            FeatureBlock::Mel => MEL_DIMS,
            FeatureBlock::Rhythm => RHYTHM_DIMS,
        }
    }

    const ALL: [FeatureBlock; 3] = [FeatureBlock::Baseline, FeatureBlock::Mel, FeatureBlock::Rhythm];
}

/// Blocks concatenated along dims in the order written (`mel+rhythm`: mel's 80 first).
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct FeatureSet {
    blocks: Vec<FeatureBlock>,
}

/// A feature-set name that does not parse.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum FeatureSetError {
    #[error("unknown feature block `{0}` (known: baseline, mel, rhythm)")]
    UnknownBlock(String),
    #[error("feature block `{0}` appears twice")]
    Repeated(&'static str),
    #[error("empty feature set name")]
    Empty,
}

impl FeatureSet {
    /// Parses `baseline`, `mel`, `rhythm` or `+`-compositions such as `mel+rhythm`.
    pub fn parse(name: &str) -> Result<Self, FeatureSetError> {
        if name.trim().is_empty() {
            return Err(FeatureSetError::Empty);
        }
        let mut blocks = Vec::new();
        for part in name.split('+') {
            let part = part.trim();
            let block = FeatureBlock::ALL
                .into_iter()
                .find(|b| b.name() == part)
                .ok_or_else(|| FeatureSetError::UnknownBlock(part.to_string()))?;
            if blocks.contains(&block) {
                return Err(FeatureSetError::Repeated(block.name()));
            }
            blocks.push(block);
        }
        Ok(Self { blocks })
    }

    pub fn blocks(&self) -> &[FeatureBlock] {
        &self.blocks
    }

    /// Total dims (`mel+rhythm` = 88).
    pub fn dims(&self) -> usize {
        self.blocks.iter().map(|b| b.dims()).sum()
    }
}

impl fmt::Display for FeatureSet {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let names: Vec<&str> = self.blocks.iter().map(|b| b.name()).collect();
        f.write_str(&names.join("+"))
    }
}

impl std::str::FromStr for FeatureSet {
    type Err = FeatureSetError;
    fn from_str(name: &str) -> Result<Self, Self::Err> {
        Self::parse(name)
    }
}

/// Features of mono samples at 15,360 Hz: `[1 + samples / 512, set.dims()]`.
pub fn compute_features(samples: &[f32], set: &FeatureSet) -> Features {
    Analysis::new(samples).features(set)
}

/// Beat tracking of mono samples at 15,360 Hz (librosa `beat_track`).
pub fn track_beats(samples: &[f32]) -> BeatInfo {
    Analysis::new(samples).beats().clone()
}

/// One song's intermediate results, each computed at most once and shared by the blocks that
/// need it (one STFT pass feeds both mel spectrograms, which feed the mel set, MFCC, both onset
/// envelopes and the beats).
pub struct Analysis<'a> {
    samples: &'a [f32],
    /// The `mel` block: 80-band log-mel, unclipped.
    mel80_db: OnceCell<Features>,
    /// 128-band log-mel, clipped 80 dB below the song's maximum (librosa's default).
    mel128_db: OnceCell<Features>,
    onset_mean: OnceCell<Vec<f32>>,
    beats: OnceCell<BeatInfo>,
}

impl<'a> Analysis<'a> {
    pub fn new(samples: &'a [f32]) -> Self {
        Self {
            samples,
            mel80_db: OnceCell::new(),
            mel128_db: OnceCell::new(),
            onset_mean: OnceCell::new(),
            beats: OnceCell::new(),
        }
    }

    pub fn frames(&self) -> usize {
        frame_count(self.samples.len())
    }

    pub fn features(&self, set: &FeatureSet) -> Features {
        let blocks = set.blocks();
        // Every block but `mel` reads the 128-band spectrogram (MFCC, onsets, beats).
        self.compute_mels(blocks.contains(&FeatureBlock::Mel), blocks.iter().any(|&b| b != FeatureBlock::Mel));
        let blocks: Vec<Features> = blocks
            .iter()
            .map(|block| match block {
                FeatureBlock::Baseline => self.baseline(),
                FeatureBlock::Mel => self.log_mel().clone(),
                FeatureBlock::Rhythm => rhythm_features(self.beats(), self.onset_envelope()),
            })
            .collect();
        Features::concat(&blocks)
    }

    /// Computes whichever of the wanted mel spectrograms are not cached yet, in one STFT pass.
    fn compute_mels(&self, want80: bool, want128: bool) {
        let need80 = want80 && self.mel80_db.get().is_none();
        let need128 = want128 && self.mel128_db.get().is_none();
        let bank80 = need80.then(|| MelFilterbank::new(N_MELS_FEATURE));
        let bank128 = need128.then(|| MelFilterbank::new(N_MELS_LIBROSA_DEFAULT));
        let banks: Vec<&MelFilterbank> = bank80.iter().chain(&bank128).collect();
        if banks.is_empty() {
            return;
        }
        let mut spectrograms = log_mel_spectrograms(self.samples, &banks).into_iter();
        if need80 {
            let mel = spectrograms.next().expect("one per bank");
            self.mel80_db.get_or_init(|| mel);
        }
        if need128 {
            let mut mel = spectrograms.next().expect("one per bank");
            clip_below_peak(&mut mel.data, BASELINE_TOP_DB);
            self.mel128_db.get_or_init(|| mel);
        }
    }

    /// The `mel` block: 80-band log-mel, `10·log10(max(S, 1e-10))`, unclipped.
    pub fn log_mel(&self) -> &Features {
        self.compute_mels(true, false);
        self.mel80_db.get().expect("just computed")
    }

    fn mel128_db(&self) -> &Features {
        self.compute_mels(false, true);
        self.mel128_db.get().expect("just computed")
    }

    /// Onset strength with librosa's default mean over bands (the `baseline` and `rhythm` value).
    pub fn onset_envelope(&self) -> &[f32] {
        self.onset_mean.get_or_init(|| onset_strength(self.mel128_db(), BandAggregate::Mean))
    }

    pub fn beats(&self) -> &BeatInfo {
        self.beats.get_or_init(|| track_beats_from_envelope(&onset_strength(self.mel128_db(), BandAggregate::Median)))
    }

    /// EDGE's 35 dims: envelope, MFCC, chroma CENS, onset peak one-hot, beat one-hot.
    fn baseline(&self) -> Features {
        let frames = self.frames();
        let envelope = self.onset_envelope();
        let mut envelope_block = Features::zeros(frames, 1);
        envelope_block.data.copy_from_slice(envelope);
        let mut peaks = Features::zeros(frames, 1);
        for frame in onset_peaks(envelope) {
            peaks.data[frame] = 1.0;
        }
        let mut beat = Features::zeros(frames, 1);
        for &frame in &self.beats().beat_frames {
            beat.data[frame] = 1.0;
        }
        let mfcc = mfcc(self.mel128_db(), N_MFCC);
        let chroma = chroma_cens(self.samples);
        Features::concat(&[envelope_block, mfcc, chroma, peaks, beat])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sets_parse_compose_and_report_dims() {
        assert_eq!(FeatureSet::parse("baseline").unwrap().dims(), 35);
        assert_eq!(FeatureSet::parse("mel").unwrap().dims(), 80);
        assert_eq!(FeatureSet::parse("rhythm").unwrap().dims(), 8);
        let composed = FeatureSet::parse("mel+rhythm").unwrap();
        assert_eq!(composed.dims(), 88);
        assert_eq!(composed.blocks(), &[FeatureBlock::Mel, FeatureBlock::Rhythm]);
        assert_eq!(composed.to_string(), "mel+rhythm");
    }

    #[test]
    fn bad_set_names_are_typed_errors() {
        assert_eq!(FeatureSet::parse(""), Err(FeatureSetError::Empty));
        assert_eq!(FeatureSet::parse("mfcc"), Err(FeatureSetError::UnknownBlock("mfcc".into())));
        assert_eq!(FeatureSet::parse("mel+mel"), Err(FeatureSetError::Repeated("mel")));
        assert!(FeatureSet::parse("mel+").is_err());
    }

    #[test]
    fn every_set_has_the_contract_frame_count() {
        let samples: Vec<f32> = (0..15_360 * 2 + 300).map(|i| ((i % 97) as f32 / 97.0) - 0.5).collect();
        let expected_frames = 1 + samples.len() / 512;
        for name in ["baseline", "mel", "rhythm", "mel+rhythm", "baseline+mel+rhythm"] {
            let set = FeatureSet::parse(name).unwrap();
            let features = compute_features(&samples, &set);
            assert_eq!((features.frames, features.dims), (expected_frames, set.dims()), "{name}");
            assert!(features.data.iter().all(|v| v.is_finite()), "{name}");
        }
    }

    #[test]
    fn composition_is_concatenation_in_order() {
        let samples: Vec<f32> = (0..20_000).map(|i| (i as f32 * 0.37).sin()).collect();
        let analysis = Analysis::new(&samples);
        let mel = analysis.features(&FeatureSet::parse("mel").unwrap());
        let rhythm = analysis.features(&FeatureSet::parse("rhythm").unwrap());
        let both = analysis.features(&FeatureSet::parse("rhythm+mel").unwrap());
        for t in 0..both.frames {
            assert_eq!(&both.frame(t)[..8], rhythm.frame(t));
            assert_eq!(&both.frame(t)[8..], mel.frame(t));
        }
    }
}
