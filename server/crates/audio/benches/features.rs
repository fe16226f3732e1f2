//! Feature extraction time for a 3-minute song (the librosa comparison on the same machine is
//! `model-export/tools/librosa_reference.py --benchmark`; figures in benchmarks/audio.md).
//!
//! `cargo bench -p duodance-audio --bench features`

use criterion::{criterion_group, criterion_main, Criterion};
use duodance_audio::{compute_features, decode, DecodeLimits, FeatureSet};
use duodance_test_support::shared_music;

const WALTZ: &str = "tracks/waltz34_openmsx_boogi-marabi_48k.flac";

/// 180 s at 15,360 Hz: the waltz track (107 s) decoded and repeated.
fn three_minutes() -> Vec<f32> {
    let bytes = std::fs::read(shared_music().join(WALTZ)).expect("the shared music set (../shared/music)");
    let song = decode(&bytes, &DecodeLimits::default()).expect("decodes").samples_15360;
    song.iter().copied().cycle().take(180 * 15_360).collect()
}

fn features(c: &mut Criterion) {
    let samples = three_minutes();
    let mut group = c.benchmark_group("features_180s");
    group.sample_size(10);
    for set in ["mel", "baseline", "rhythm", "baseline+mel+rhythm"] {
        let set_parsed = FeatureSet::parse(set).unwrap();
        group.bench_function(set, |b| b.iter(|| compute_features(&samples, &set_parsed)));
    }
    group.finish();
}

fn decoding(c: &mut Criterion) {
    let bytes = std::fs::read(shared_music().join(WALTZ)).expect("the shared music set (../shared/music)");
    let mut group = c.benchmark_group("decode");
    group.sample_size(10);
    group.bench_function("flac_48k_stereo_107s", |b| b.iter(|| decode(&bytes, &DecodeLimits::default()).unwrap()));
    group.finish();
}

criterion_group!(benches, features, decoding);
criterion_main!(benches);
