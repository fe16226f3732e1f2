//! Parity with librosa 0.11, the reference definition of the features and beats.
//!
//! The goldens in `tests/fixtures/audio/librosa/` are written by
//! `model-export/tools/librosa_reference.py`, which feeds librosa the samples *our* decoder produced
//! (so this compares features, not decoders). Targets: per-dimension Pearson ≥ 0.99 for mel and
//! MFCC, ≥ 0.95 for chroma and the onset envelope; beat F-measure (±70 ms) ≥ 0.9 against
//! librosa on the tracks with clear drums, and a tempo within 2% of the rate of librosa's beats
//! (not of librosa's own tempo, which is whole-frame quantised: see `src/beats.rs`).

mod common;

use std::path::PathBuf;

use duodance_audio::{decode, Analysis, DecodeLimits, FeatureSet, Features};
use duodance_test_support::{fixtures, read_npy, shared_music};

struct Reference {
    dir: PathBuf,
    json: serde_json::Value,
}

impl Reference {
    fn load(stem: &str) -> Self {
        let dir = fixtures().join("audio/librosa").join(stem);
        let text = std::fs::read_to_string(dir.join("reference.json"))
            .unwrap_or_else(|e| panic!("{}: {e} (run model-export/tools/librosa_reference.py)", dir.display()));
        Self { dir, json: serde_json::from_str(&text).unwrap() }
    }

    fn frames(&self, key: &str) -> Vec<usize> {
        self.json[key].as_array().unwrap().iter().map(|v| v.as_u64().unwrap() as usize).collect()
    }

    fn matrix(&self, name: &str) -> (usize, usize, Vec<f32>) {
        let (shape, values) = read_npy(&self.dir.join(format!("{name}.npy")));
        (shape[0], shape.get(1).copied().unwrap_or(1), values)
    }

    /// Decodes the source track with our decoder; checks it is what librosa was given.
    fn samples(&self) -> Vec<f32> {
        let name = self.json["source_file"].as_str().unwrap();
        let bytes = std::fs::read(shared_music().join("tracks").join(name)).unwrap();
        let audio = decode(&bytes, &DecodeLimits::default()).unwrap();
        assert_eq!(audio.samples_15360.len() as u64, self.json["n_samples"].as_u64().unwrap(), "{name}");
        audio.samples_15360
    }
}

/// Minimum over dims of the Pearson correlation between ours (every `stride`-th frame) and
/// librosa's; dims where librosa's values are constant are compared by their value instead.
fn worst_dim_correlation(ours: &Features, stride: usize, reference: &(usize, usize, Vec<f32>)) -> (f64, usize) {
    let (rows, dims, values) = reference;
    assert_eq!(ours.dims, *dims);
    assert_eq!(ours.frames.div_ceil(stride), *rows, "frame counts differ");
    let mut worst = (f64::INFINITY, 0);
    for d in 0..*dims {
        let theirs: Vec<f32> = (0..*rows).map(|r| values[r * dims + d]).collect();
        let mine: Vec<f32> = (0..*rows).map(|r| ours.frame(r * stride)[d]).collect();
        let spread = theirs.iter().fold(f32::NEG_INFINITY, |m, &v| m.max(v))
            - theirs.iter().fold(f32::INFINITY, |m, &v| m.min(v));
        let r = if spread < 1e-3 {
            let same = mine.iter().zip(&theirs).all(|(a, b)| (a - b).abs() < 1e-2);
            if same {
                1.0
            } else {
                0.0
            }
        } else {
            common::pearson(&mine, &theirs)
        };
        if r < worst.0 {
            worst = (r, d);
        }
    }
    worst
}

fn block_of(analysis: &Analysis, set: &str, range: std::ops::Range<usize>) -> Features {
    let all = analysis.features(&FeatureSet::parse(set).unwrap());
    let mut out = Features::zeros(all.frames, range.len());
    for t in 0..all.frames {
        out.frame_mut(t).copy_from_slice(&all.frame(t)[range.clone()]);
    }
    out
}

const SPECTRAL_TRACKS: [&str; 3] = [
    "swing_openmsx_moo-moo-boogie_48k_30s",
    "short_6s_22k_mono_chromium-bsu_music-game",
    "slow_lmms_alf42red-mauiwowi_48k_60s",
];

#[test]
fn spectral_features_correlate_with_librosa_per_dimension() {
    for stem in SPECTRAL_TRACKS {
        let reference = Reference::load(stem);
        let samples = reference.samples();
        let analysis = Analysis::new(&samples);
        let stride = reference.json["frame_stride"].as_u64().unwrap() as usize;
        let checks = [
            ("mel", analysis.log_mel().clone(), 0.99),
            ("mfcc", block_of(&analysis, "baseline", 1..21), 0.99),
            ("chroma_cens", block_of(&analysis, "baseline", 21..33), 0.95),
        ];
        for (name, ours, target) in checks {
            let (r, dim) = worst_dim_correlation(&ours, stride, &reference.matrix(name));
            eprintln!("{stem}: {name} worst per-dim Pearson {r:.4} (dim {dim})");
            assert!(r >= target, "{stem}: {name} dim {dim}: Pearson {r:.4} < {target}");
        }
        let (_, _, envelope) = reference.matrix("onset_env");
        let r = common::pearson(analysis.onset_envelope(), &envelope);
        eprintln!("{stem}: onset envelope Pearson {r:.4}");
        assert!(r >= 0.95, "{stem}: onset envelope Pearson {r:.4}");
    }
}

/// Tracks whose beat is carried by clear drums or percussion (the README's MIDI renders with a kit).
const DRUM_TRACKS: [&str; 4] = [
    "swing_openmsx_moo-moo-boogie_48k_30s",
    "swing_openmsx_moo-moo-boogie_aac_30s",
    "slow_lmms_alf42red-mauiwowi_48k_60s",
    "fast_mono_mu-cade_mcd1",
];

#[test]
fn beats_and_onsets_match_librosa_on_drum_tracks() {
    for stem in DRUM_TRACKS {
        let reference = Reference::load(stem);
        let samples = reference.samples();
        let analysis = Analysis::new(&samples);
        let beats = analysis.beats();
        let to_s = |frames: Vec<usize>| frames.iter().map(|&f| f as f64 / 30.0).collect::<Vec<_>>();
        let theirs = to_s(reference.frames("beat_frames"));
        let f = common::beat_f_measure(&theirs, &beats.beats_s, 0.070);
        let librosa_tempo = reference.json["tempo_bpm"].as_f64().unwrap();
        let beat_rate = beat_rate_bpm(&theirs);
        eprintln!(
            "{stem}: tempo {:.2} (librosa {librosa_tempo:.2}, its beats' rate {beat_rate:.2}), beat F {f:.3}",
            beats.tempo_bpm
        );
        assert!(f >= 0.9, "{stem}: beat F-measure {f:.3}");
        assert!((beats.tempo_bpm / beat_rate - 1.0).abs() < 0.02, "{stem}: tempo {}", beats.tempo_bpm);
    }
}

/// The tempo the beats keep (BPM): 60 over the slope of a least-squares line through beat time
/// against beat index. librosa's own `tempo_bpm` is 1800 / (a whole number of frames) and can be
/// 2–4% off the beats it tracks (100 for beats at 102 BPM); the tempo is checked against this.
fn beat_rate_bpm(beats_s: &[f64]) -> f64 {
    let n = beats_s.len() as f64;
    let mean_index = (n - 1.0) / 2.0;
    let mean_time = beats_s.iter().sum::<f64>() / n;
    let (mut covariance, mut variance) = (0.0, 0.0);
    for (i, &t) in beats_s.iter().enumerate() {
        covariance += (i as f64 - mean_index) * (t - mean_time);
        variance += (i as f64 - mean_index).powi(2);
    }
    60.0 / (covariance / variance)
}

#[test]
fn onset_peaks_match_librosa() {
    for stem in SPECTRAL_TRACKS {
        let reference = Reference::load(stem);
        let samples = reference.samples();
        let analysis = Analysis::new(&samples);
        let peaks = block_of(&analysis, "baseline", 33..34).data;
        let ours: Vec<f64> = (0..peaks.len()).filter(|&t| peaks[t] > 0.5).map(|t| t as f64 / 30.0).collect();
        let theirs: Vec<f64> = reference.frames("onset_frames").iter().map(|&f| f as f64 / 30.0).collect();
        // One frame of tolerance: float16 goldens and float rounding can move a tie by a frame.
        let f = common::beat_f_measure(&theirs, &ours, 0.034);
        eprintln!("{stem}: onset peak F {f:.3} ({} ours, {} librosa)", ours.len(), theirs.len());
        assert!(f >= 0.9, "{stem}: onset F-measure {f:.3}");
    }
}
