use std::time::Instant;
fn main() {
    let bytes = std::fs::read("/tmp/clip180.wav").unwrap();
    let t = Instant::now();
    let a = duodance_audio::decode(&bytes, &Default::default()).unwrap();
    println!("decode {:?}", t.elapsed());
    let y = &a.samples_15360;
    let t = Instant::now(); let p = duodance_audio::spectrum::power_spectrogram(y); println!("stft {:?}", t.elapsed());
    let t = Instant::now(); let m = duodance_audio::mel::MelFilterbank::new(128).apply(&p); println!("mel128 {:?} {}", t.elapsed(), m.frames);
    let t = Instant::now(); let c = duodance_audio::chroma::constant_q_magnitude(y); println!("cqt {:?} {}", t.elapsed(), c.frames);
    let t = Instant::now(); let _ = duodance_audio::chroma::chroma_cens(y); println!("cens total {:?}", t.elapsed());
    let mut md = m.clone(); duodance_audio::mel::power_to_db(&mut md.data, Some(80.0));
    let t = Instant::now(); let e = duodance_audio::onset::onset_strength(&md, duodance_audio::onset::BandAggregate::Median); println!("onset median {:?}", t.elapsed());
    let t = Instant::now(); let b = duodance_audio::beats::track_beats_from_envelope(&e); println!("beats {:?} {}", t.elapsed(), b.beat_frames.len());
    let t = Instant::now(); let _ = duodance_audio::mfcc::mfcc(&md, 20); println!("mfcc {:?}", t.elapsed());
}
