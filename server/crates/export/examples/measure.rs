//! Encode time and output size of every format for a procedural duet of a given length, for
//! `benchmarks/export.md`.
//!
//! `cargo run --release -p duodance-export --example measure -- [SECONDS] [REPEATS]`
//! (defaults: 180 s, 5 repeats; prints the median and the fastest run of each format).

use std::time::{Duration, Instant};

use duodance_export::synthetic::synthetic_duet;
use duodance_export::{
    encode, render_preview_png, Dancer, ExportError, ExportOptions, Format, PreviewOptions, RootMotion,
};

/// One encoding to time, returning its bytes.
type Encoder<'a> = Box<dyn Fn() -> Result<Vec<u8>, ExportError> + 'a>;

fn main() -> Result<(), ExportError> {
    let mut args = std::env::args().skip(1).map(|a| a.parse::<f64>());
    let seconds = args.next().and_then(Result::ok).unwrap_or(180.0);
    let repeats = args.next().and_then(Result::ok).map_or(5, |r| r.max(1.0) as usize);
    let dance = synthetic_duet((seconds * 30.0).round() as usize);
    println!("{} frames ({seconds} s), {repeats} repeats; median / fastest ms, size", dance.frame_count());
    let world = ExportOptions::default();
    let in_place = ExportOptions { root_motion: RootMotion::InPlace, ..world };
    let cases: [(&str, Encoder); 8] = [
        ("json", Box::new(|| encode(&dance, Format::Json, &world))),
        ("gltf", Box::new(|| encode(&dance, Format::Gltf(None), &world))),
        ("glb", Box::new(|| encode(&dance, Format::Glb(None), &world))),
        ("glb in_place", Box::new(|| encode(&dance, Format::Glb(None), &in_place))),
        ("bvh lead", Box::new(|| encode(&dance, Format::Bvh(Dancer::Lead), &world))),
        ("bvh zip", Box::new(|| encode(&dance, Format::BvhZip, &world))),
        ("png 6×240", Box::new(|| render_preview_png(&dance, &PreviewOptions::default()))),
        ("png 12×512", Box::new(|| render_preview_png(&dance, &PreviewOptions { panels: 12, panel_px: 512 }))),
    ];
    for (name, run) in cases {
        let mut times: Vec<Duration> = Vec::with_capacity(repeats);
        let mut size = 0;
        for _ in 0..repeats {
            let start = Instant::now();
            size = run()?.len();
            times.push(start.elapsed());
        }
        times.sort();
        let ms = |d: Duration| d.as_secs_f64() * 1e3;
        println!("{name:>13}: {:8.1} / {:8.1} ms  {:>10} bytes", ms(times[repeats / 2]), ms(times[0]), size);
    }
    Ok(())
}
