//! Criterion bench of the stages after the sampler on real motion: CMU salsa take 12 (the 10 s
//! motion fixture, both dancers), looped to a 30 s song (901 frames) and to a 10-minute one
//! (18,000 frames): beat sync onto 120-bpm beats, and the contact clean-up. A generation of 30 s
//! takes 6.5–12 s on the reference machine (BENCHMARKS.md), so each stage's share is its time
//! over that.
//!
//! `cargo bench -p duodance-motion --bench cleanup`

use criterion::{criterion_group, criterion_main, BatchSize, Criterion};
use duodance_motion::representation::{decode_dancer, DANCER_DIMS, PAIR_DIMS};
use duodance_motion::{Dance, DancerMotion, DuetSkeleton, GenerationInfo, MusicInfo, RotationSource};
use duodance_test_support::{fixtures, read_npy};

/// The fixture take, looped (there and back, so the loop has no jump) to `frames` frames.
fn duet(frames: usize) -> Dance {
    let dir = fixtures().join("motion");
    let (_, take) = read_npy(&dir.join("take12_10s.npy"));
    let skeletons = DuetSkeleton::load(&dir.join("skeleton.json")).expect("fixture skeleton");
    let take_frames = take.len() / PAIR_DIMS;
    let looped: Vec<f32> = (0..frames)
        .flat_map(|f| {
            let cycle = f % (2 * take_frames - 2);
            let source = if cycle < take_frames { cycle } else { 2 * take_frames - 2 - cycle };
            take[source * PAIR_DIMS..(source + 1) * PAIR_DIMS].to_vec()
        })
        .collect();
    let dancer = |offset: usize, skeleton| -> DancerMotion {
        decode_dancer(&looped, PAIR_DIMS, offset, skeleton, RotationSource::SixD).expect("fixture decodes")
    };
    Dance {
        fps: 30.0,
        lead: dancer(0, &skeletons.lead),
        follow: dancer(DANCER_DIMS, &skeletons.follow),
        music: MusicInfo { tempo_bpm: 120.0, beats_s: Vec::new(), duration_s: frames as f32 / 30.0 },
        generation: GenerationInfo::default(),
        warnings: Vec::new(),
    }
}

fn cleanup(c: &mut Criterion) {
    for (name, frames) in [("30 s song (901 frames)", 901), ("10 min song (18,000 frames)", 18_000)] {
        let dance = duet(frames);
        c.bench_function(&format!("cleanup {name}"), |b| {
            b.iter_batched(
                || dance.clone(),
                |mut dance| duodance_motion::cleanup::clean(&mut dance, false, 0),
                BatchSize::LargeInput,
            )
        });
    }
}

fn beat_sync(c: &mut Criterion) {
    for (name, frames) in [("30 s song (901 frames)", 901), ("10 min song (18,000 frames)", 18_000)] {
        let dance = duet(frames);
        let beats: Vec<f64> = (0..).map(|k| 0.5 * f64::from(k)).take_while(|&b| b < frames as f64 / 30.0).collect();
        c.bench_function(&format!("beat sync {name}"), |b| {
            b.iter_batched(
                || dance.clone(),
                |mut dance| duodance_motion::beat_sync::sync_to_beats(&mut dance, &beats, 0),
                BatchSize::LargeInput,
            )
        });
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(10);
    targets = beat_sync, cleanup
}
criterion_main!(benches);
