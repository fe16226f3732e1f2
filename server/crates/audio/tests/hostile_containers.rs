//! Crafted containers whose header counts ask a demuxer for huge tables, and structure-aware
//! mutators of each container's size and count fields (found by walking real or crafted files):
//! every case must come back as audio or a typed error. An allocation failure aborts the process (it cannot be caught), so the
//! address space of this test binary is capped ([`ADDRESS_SPACE_LIMIT`]): a preallocation driven
//! by a header count then aborts here even on a host that overcommits memory, and the run fails.
//! Containers: MP4/M4A, CAF, WAV, AIFF, FLAC, Ogg, MP3 and Matroska. Bounded: 64–96 mutated
//! cases per container (`PROPTEST_CASES` overrides), a few seconds.

use std::sync::Once;

use duodance_audio::{decode, DecodeLimits};
use duodance_error_code::ErrorCode;
use duodance_test_support::shared_music;
use proptest::prelude::*;

/// 4 GiB of address space: decoding a 30 s song needs well under 1 GiB; the crafted counts ask
/// for 32 GiB and more.
const ADDRESS_SPACE_LIMIT: u64 = 4 << 30;

fn cap_address_space() {
    static CAP: Once = Once::new();
    CAP.call_once(|| {
        let limit = libc::rlimit { rlim_cur: ADDRESS_SPACE_LIMIT, rlim_max: ADDRESS_SPACE_LIMIT };
        // SAFETY: setrlimit reads the struct it is given and changes only this process's limit.
        let status = unsafe { libc::setrlimit(libc::RLIMIT_AS, &limit) };
        assert_eq!(status, 0, "setrlimit(RLIMIT_AS) failed");
    });
}

fn aac_fixture() -> Vec<u8> {
    std::fs::read(shared_music().join("tracks/swing_openmsx_moo-moo-boogie_aac_30s.m4a")).unwrap()
}

/// Where the entry count of each table box of `kind` sits (the byte offset of the u32), found by
/// walking the real box tree, so mutations hit fields the demuxer reads rather than random bytes.
fn count_fields(file: &[u8]) -> Vec<(String, usize)> {
    const CONTAINERS: [&[u8]; 8] = [b"moov", b"trak", b"mdia", b"minf", b"stbl", b"edts", b"moof", b"traf"];
    fn walk(file: &[u8], mut at: usize, end: usize, found: &mut Vec<(String, usize)>) {
        while at + 8 <= end {
            let size = u32::from_be_bytes(file[at..at + 4].try_into().unwrap()) as usize;
            let kind = &file[at + 4..at + 8];
            if size < 8 || at + size > end {
                return;
            }
            if CONTAINERS.contains(&kind) {
                walk(file, at + 8, at + size, found);
            } else {
                // Count after version/flags; stsz has its fixed sample size first.
                let offset = match kind {
                    b"stts" | b"stsc" | b"stco" | b"co64" | b"ctts" | b"stss" | b"elst" | b"stsd" => Some(at + 12),
                    b"stsz" => Some(at + 16),
                    _ => None,
                };
                if let Some(offset) = offset {
                    found.push((String::from_utf8_lossy(kind).into_owned(), offset));
                }
            }
            at += size;
        }
    }
    let mut found = Vec::new();
    walk(file, 0, file.len(), &mut found);
    found
}

fn with_u32(file: &[u8], offset: usize, value: u32) -> Vec<u8> {
    let mut out = file.to_vec();
    out[offset..offset + 4].copy_from_slice(&value.to_be_bytes());
    out
}

/// A small CAF of 16-bit PCM (1 s of a 440 Hz tone at 8 kHz), with a packet table and a magic
/// cookie whose claimed sizes are the mutator's targets.
fn caf(pakt_packets: i64, kuki_size: i64) -> Vec<u8> {
    let chunk = |kind: &[u8; 4], size: i64, body: &[u8]| [kind.as_slice(), &size.to_be_bytes(), body].concat();
    let mut desc = 8_000f64.to_be_bytes().to_vec();
    desc.extend_from_slice(b"lpcm");
    desc.extend_from_slice(&2u32.to_be_bytes()); // flags: little-endian integers
    for value in [2u32, 1, 1, 16] {
        // bytes per packet, frames per packet, channels, bits per channel
        desc.extend_from_slice(&value.to_be_bytes());
    }
    let samples: Vec<u8> = (0..8_000)
        .flat_map(|i| (((i as f32 * 440.0 / 8_000.0 * std::f32::consts::TAU).sin() * 12_000.0) as i16).to_le_bytes())
        .collect();
    let mut pakt = pakt_packets.to_be_bytes().to_vec();
    pakt.extend_from_slice(&8_000i64.to_be_bytes());
    pakt.extend_from_slice(&[0; 8]);
    // Variable-length sizes of (at most 16 of) the packets it claims.
    pakt.extend(std::iter::repeat_n(2u8, pakt_packets.clamp(0, 16) as usize));
    let mut data = vec![0; 4]; // edit count
    data.extend_from_slice(&samples);
    [
        b"caff\x00\x01\x00\x00".to_vec(),
        chunk(b"desc", desc.len() as i64, &desc),
        chunk(b"kuki", kuki_size, &[0; 8]),
        chunk(b"pakt", pakt.len() as i64, &pakt),
        chunk(b"data", data.len() as i64, &data),
    ]
    .concat()
}

fn limits() -> DecodeLimits {
    DecodeLimits { max_duration_s: 40.0, ..DecodeLimits::default() }
}

/// Decodes: audio with finite samples, or a typed error.
fn check(bytes: &[u8]) -> Result<(), ErrorCode> {
    cap_address_space();
    match decode(bytes, &limits()) {
        Ok(audio) => {
            assert!(audio.samples_15360.iter().all(|s| s.is_finite()));
            Ok(())
        }
        Err(error) => Err(error.code()),
    }
}

#[test]
fn the_real_m4a_and_the_crafted_caf_decode() {
    assert_eq!(check(&aac_fixture()), Ok(()));
    // PCM is constant-rate: its packet table, when present, lists no packets.
    assert_eq!(check(&caf(0, 8)), Ok(()));
    let fields: Vec<String> = count_fields(&aac_fixture()).into_iter().map(|(kind, _)| kind).collect();
    for kind in ["stts", "stsc", "stsz", "stco", "stsd"] {
        assert!(fields.iter().any(|k| k == kind), "no `{kind}` found in the fixture: {fields:?}");
    }
}

#[test]
fn huge_table_counts_are_refused_not_allocated() {
    let file = aac_fixture();
    for (kind, offset) in count_fields(&file) {
        assert_eq!(check(&with_u32(&file, offset, u32::MAX)), Err(ErrorCode::Corrupt), "{kind} count 2^32-1");
    }
    assert_eq!(check(&caf(1 << 36, 8)), Err(ErrorCode::Corrupt), "pakt 2^36 packets");
    assert_eq!(check(&caf(0, 1 << 40)), Err(ErrorCode::Corrupt), "kuki of 1 TiB");
}

/// The demuxer alone (without the crate's header check) survives the same counts: the library's
/// own caps are the first line of defence and must stay in place across upgrades.
#[test]
fn the_demuxer_itself_caps_table_preallocations() {
    use symphonia::core::formats::probe::Hint;
    use symphonia::core::formats::{FormatOptions, TrackType};
    use symphonia::core::io::MediaSourceStream;
    use symphonia::core::meta::MetadataOptions;
    cap_address_space();
    let file = aac_fixture();
    let mut crafted: Vec<Vec<u8>> = count_fields(&file)
        .into_iter()
        .filter(|(kind, _)| kind == "stts" || kind == "stsc")
        .map(|(_, offset)| with_u32(&file, offset, u32::MAX))
        .collect();
    crafted.push(caf(1 << 36, 8));
    for bytes in crafted {
        let stream = MediaSourceStream::new(Box::new(std::io::Cursor::new(bytes)), Default::default());
        if let Ok(mut reader) = symphonia::default::get_probe().probe(
            &Hint::new(),
            stream,
            FormatOptions::default(),
            MetadataOptions::default(),
        ) {
            let _ = reader.first_track(TrackType::Audio);
            while let Ok(Some(_)) = reader.next_packet() {}
        }
    }
}

/// One structural change to a container.
#[derive(Debug, Clone)]
enum Mutation {
    /// Set the count field of the `index`-th table (modulo the number of tables) to `value`.
    Count {
        index: usize,
        value: u32,
    },
    /// Set the size field of the box or chunk header at a random table's start.
    BoxSize {
        index: usize,
        value: u32,
    },
    Truncate {
        keep: usize,
    },
}

fn extreme_u32() -> impl Strategy<Value = u32> {
    prop_oneof![Just(u32::MAX), Just(u32::MAX / 2), Just(1 << 28), Just(0), Just(1), any::<u32>()]
}

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        4 => (any::<usize>(), extreme_u32()).prop_map(|(index, value)| Mutation::Count { index, value }),
        2 => (any::<usize>(), extreme_u32()).prop_map(|(index, value)| Mutation::BoxSize { index, value }),
        1 => any::<usize>().prop_map(|keep| Mutation::Truncate { keep }),
    ]
}

fn apply(mut file: Vec<u8>, fields: &[(String, usize)], mutations: &[Mutation]) -> Vec<u8> {
    for mutation in mutations {
        match *mutation {
            Mutation::Count { index, value } => {
                let offset = fields[index % fields.len()].1;
                if offset + 4 <= file.len() {
                    file = with_u32(&file, offset, value);
                }
            }
            Mutation::BoxSize { index, value } => {
                // The box header sits 12 bytes (size, type, version/flags) before a table's count.
                let offset = fields[index % fields.len()].1.saturating_sub(12);
                if offset + 4 <= file.len() {
                    file = with_u32(&file, offset, value);
                }
            }
            Mutation::Truncate { keep } => file.truncate(keep % (file.len() + 1)),
        }
    }
    file
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 96, ..ProptestConfig::default() })]

    #[test]
    fn mutated_m4a_box_trees_never_abort(mutations in prop::collection::vec(mutation(), 1..6)) {
        let file = aac_fixture();
        let fields = count_fields(&file);
        let _ = check(&apply(file, &fields, &mutations));
    }

    #[test]
    fn mutated_caf_chunks_never_abort(
        packets in prop_oneof![Just(i64::MAX), Just(-1i64), Just(1i64 << 36), 0i64..100_000],
        cookie in prop_oneof![Just(i64::MAX), Just(-1i64), Just(1i64 << 40), 0i64..64],
        keep in any::<usize>(),
    ) {
        let mut file = caf(packets, cookie);
        file.truncate(keep % (file.len() + 1) + file.len() / 2);
        let _ = check(&file);
    }
}

/// NaN, infinite and absurdly loud float samples are refused at every rate, including the feature
/// rate itself, where no resampler stands between the decoder and the features.
#[test]
fn non_finite_or_absurd_samples_are_refused_at_any_rate() {
    use duodance_test_support::{wav_bytes, WavFormat};
    for rate in [15_360, 48_000, 22_050] {
        let tone: Vec<f32> =
            (0..rate * 3).map(|i| (i as f32 * 440.0 / rate as f32 * std::f32::consts::TAU).sin() * 0.5).collect();
        assert_eq!(check(&wav_bytes(WavFormat::F32, rate, 1, &tone)), Ok(()), "{rate} Hz tone");
        let nan = vec![f32::NAN; tone.len()];
        let mut one_infinite = tone.clone();
        one_infinite[rate as usize] = f32::INFINITY;
        let loud: Vec<f32> = tone.iter().map(|s| s * 1e38).collect();
        for (name, samples) in [("all NaN", nan), ("one infinite", one_infinite), ("× 1e38", loud)] {
            // The writer clamps to full scale: the raw floats go into its data chunk (the file's
            // last 4 bytes per sample) unclamped.
            let mut file = wav_bytes(WavFormat::F32, rate, 1, &tone);
            let data = file.len() - 4 * tone.len();
            for (slot, sample) in file[data..].chunks_exact_mut(4).zip(&samples) {
                slot.copy_from_slice(&sample.to_le_bytes());
            }
            assert_eq!(check(&file), Err(ErrorCode::Corrupt), "{rate} Hz, {name}");
        }
    }
}

/// A header field a demuxer sizes or counts something by: `bytes` wide at `offset`.
#[derive(Debug, Clone, Copy)]
struct Field {
    offset: usize,
    bytes: usize,
    big_endian: bool,
}

impl Field {
    fn be(offset: usize, bytes: usize) -> Self {
        Field { offset, bytes, big_endian: true }
    }
    fn le(offset: usize, bytes: usize) -> Self {
        Field { offset, bytes, big_endian: false }
    }
}

/// Writes the low `field.bytes` bytes of `value` into the field.
fn set_field(file: &mut [u8], field: Field, value: u64) {
    let Some(slot) = file.get_mut(field.offset..field.offset + field.bytes) else { return };
    for (i, byte) in slot.iter_mut().enumerate() {
        let shift = if field.big_endian { 8 * (field.bytes - 1 - i) } else { 8 * i };
        *byte = (value >> shift) as u8;
    }
}

/// RIFF/WAVE: every chunk's size, and the `fmt ` fields the decoder sizes buffers by.
fn riff_fields(file: &[u8]) -> Vec<Field> {
    let mut fields = vec![Field::le(4, 4)];
    let mut at = 12;
    while at + 8 <= file.len() {
        let size = u32::from_le_bytes(file[at + 4..at + 8].try_into().unwrap()) as usize;
        fields.push(Field::le(at + 4, 4));
        if &file[at..at + 4] == b"fmt " {
            // channels, sample rate, byte rate, block align, bits per sample
            fields.extend([(10, 2), (12, 4), (16, 4), (20, 2), (22, 2)].map(|(o, b)| Field::le(at + o, b)));
        }
        at = at.saturating_add(8 + size + (size & 1));
    }
    fields
}

/// FLAC: each metadata block's 24-bit length, and STREAMINFO's block and frame sizes.
fn flac_fields(file: &[u8]) -> Vec<Field> {
    let mut fields = Vec::new();
    let mut at = 4;
    while at + 4 <= file.len() {
        let last = file[at] & 0x80 != 0;
        let kind = file[at] & 0x7f;
        let len = u32::from_be_bytes([0, file[at + 1], file[at + 2], file[at + 3]]) as usize;
        fields.push(Field::be(at + 1, 3));
        if kind == 0 {
            fields.extend([(4, 2), (6, 2), (8, 3), (11, 3)].map(|(o, b)| Field::be(at + o, b)));
        }
        at += 4 + len;
        if last {
            break;
        }
    }
    fields
}

/// Ogg: the segment count and the first lacing values of the first pages (they size packets).
fn ogg_fields(file: &[u8]) -> Vec<Field> {
    let pages = file.windows(4).enumerate().filter(|(_, w)| *w == b"OggS").map(|(at, _)| at).take(8);
    pages
        .flat_map(|page| {
            let segments = file.get(page + 26).copied().unwrap_or(0) as usize;
            std::iter::once(Field::le(page + 26, 1))
                .chain((0..segments.min(4)).map(move |i| Field::le(page + 27 + i, 1)))
        })
        .collect()
}

/// MP3: the ID3v2 tag's size and the first frame headers.
fn mp3_fields(file: &[u8]) -> Vec<Field> {
    let mut fields = Vec::new();
    if file.starts_with(b"ID3") {
        fields.push(Field::be(6, 4));
    }
    let frames = (0..file.len().saturating_sub(4)).filter(|&at| file[at] == 0xff && file[at + 1] & 0xe0 == 0xe0);
    fields.extend(frames.take(8).map(|at| Field::be(at, 4)));
    fields
}

/// A seed file of the shared music, cut to `keep` bytes (a cut file still decodes, as far as it
/// goes, and keeps each case fast).
fn seed(relative: &str, keep: usize) -> Vec<u8> {
    let mut bytes = std::fs::read(shared_music().join(relative)).unwrap();
    bytes.truncate(keep);
    bytes
}

/// 1 s of a 440 Hz tone at 8 kHz, 16-bit.
fn tone_8k() -> Vec<i16> {
    (0..8_000).map(|i| ((i as f32 * 440.0 / 8_000.0 * std::f32::consts::TAU).sin() * 12_000.0) as i16).collect()
}

/// A small AIFF of [`tone_8k`] and the fields a demuxer sizes by: the FORM, COMM and SSND sizes,
/// channels, frame count, sample size, and SSND's offset and block size.
fn aiff() -> (Vec<u8>, Vec<Field>) {
    let samples: Vec<u8> = tone_8k().iter().flat_map(|s| s.to_be_bytes()).collect();
    let mut comm = 1u16.to_be_bytes().to_vec(); // channels
    comm.extend_from_slice(&8_000u32.to_be_bytes()); // sample frames
    comm.extend_from_slice(&16u16.to_be_bytes()); // sample size
    comm.extend_from_slice(&[0x40, 0x0b, 0xfa, 0, 0, 0, 0, 0, 0, 0]); // 8,000 Hz, 80-bit extended
    let mut ssnd = vec![0; 8]; // offset, block size
    ssnd.extend_from_slice(&samples);
    let chunk = |kind: &[u8; 4], body: &[u8]| [kind.as_slice(), &(body.len() as u32).to_be_bytes(), body].concat();
    let body = [b"AIFF".to_vec(), chunk(b"COMM", &comm), chunk(b"SSND", &ssnd)].concat();
    let file = [b"FORM".as_slice(), &(body.len() as u32).to_be_bytes(), &body].concat();
    let (comm_at, ssnd_at) = (12, 12 + 8 + comm.len());
    let fields = vec![
        Field::be(4, 4),
        Field::be(comm_at + 4, 4),
        Field::be(comm_at + 8, 2),
        Field::be(comm_at + 10, 4),
        Field::be(comm_at + 14, 2),
        Field::be(ssnd_at + 4, 4),
        Field::be(ssnd_at + 8, 4),
        Field::be(ssnd_at + 12, 4),
    ];
    (file, fields)
}

/// A small Matroska file of [`tone_8k`] as 16-bit PCM blocks, every element size written as an
/// 8-byte EBML integer so the mutator can set any size; the fields are those sizes.
fn mkv() -> (Vec<u8>, Vec<Field>) {
    struct Writer {
        bytes: Vec<u8>,
        sizes: Vec<Field>,
    }
    impl Writer {
        /// Element `id` holding what `body` writes.
        fn element(&mut self, id: &[u8], body: impl FnOnce(&mut Writer)) {
            self.bytes.extend_from_slice(id);
            let size_at = self.bytes.len();
            self.bytes.extend_from_slice(&[0x01, 0, 0, 0, 0, 0, 0, 0]);
            self.sizes.push(Field::be(size_at + 1, 7));
            let start = self.bytes.len();
            body(self);
            let size = (self.bytes.len() - start) as u64;
            self.bytes[size_at + 1..size_at + 8].copy_from_slice(&size.to_be_bytes()[1..]);
        }
        fn data(&mut self, id: &[u8], data: &[u8]) {
            self.element(id, |w| w.bytes.extend_from_slice(data));
        }
    }
    let mut w = Writer { bytes: Vec::new(), sizes: Vec::new() };
    w.element(&[0x1a, 0x45, 0xdf, 0xa3], |w| {
        w.data(&[0x42, 0x86], &[1]);
        w.data(&[0x42, 0xf7], &[1]);
        w.data(&[0x42, 0xf2], &[4]);
        w.data(&[0x42, 0xf3], &[8]);
        w.data(&[0x42, 0x82], b"matroska");
        w.data(&[0x42, 0x87], &[4]);
        w.data(&[0x42, 0x85], &[2]);
    });
    w.element(&[0x18, 0x53, 0x80, 0x67], |w| {
        w.element(&[0x15, 0x49, 0xa9, 0x66], |w| {
            w.data(&[0x2a, 0xd7, 0xb1], &[0x0f, 0x42, 0x40]); // timestamp scale 1 ms
            w.data(&[0x4d, 0x80], b"duodance-test"); // muxing app
            w.data(&[0x57, 0x41], b"duodance-test"); // writing app
        });
        w.element(&[0x16, 0x54, 0xae, 0x6b], |w| {
            w.element(&[0xae], |w| {
                w.data(&[0xd7], &[1]);
                w.data(&[0x73, 0xc5], &[1]);
                w.data(&[0x83], &[2]);
                w.data(&[0x86], b"A_PCM/INT/LIT");
                w.element(&[0xe1], |w| {
                    w.data(&[0xb5], &8_000f64.to_be_bytes());
                    w.data(&[0x9f], &[1]);
                    w.data(&[0x62, 0x64], &[16]);
                });
            });
        });
        w.element(&[0x1f, 0x43, 0xb6, 0x75], |w| {
            w.data(&[0xe7], &[0]);
            for (i, block) in tone_8k().chunks(800).enumerate() {
                let mut simple = vec![0x81];
                simple.extend_from_slice(&((i * 100) as i16).to_be_bytes());
                simple.push(0x80);
                simple.extend(block.iter().flat_map(|s| s.to_le_bytes()));
                w.data(&[0xa3], &simple);
            }
        });
    });
    (w.bytes, w.sizes)
}

fn field_mutations() -> impl Strategy<Value = Vec<(usize, u32)>> {
    prop::collection::vec((any::<usize>(), extreme_u32()), 1..6)
}

fn mutate_fields(mut file: Vec<u8>, fields: &[Field], mutations: &[(usize, u32)]) -> Vec<u8> {
    assert!(!fields.is_empty(), "the seed has no fields to mutate");
    for &(index, value) in mutations {
        set_field(&mut file, fields[index % fields.len()], u64::from(value));
    }
    file
}

#[test]
fn every_seed_has_header_fields_to_mutate() {
    let seeds = [
        ("wav", riff_fields(&seed("tracks/short_7s_u8_11k_mono_pygame_house-lo.wav", 1 << 20)), 7),
        ("flac", flac_fields(&seed("tracks/slow_frozen-bubble_introzik_44k_s24_45s.flac", 256 << 10)), 5),
        ("ogg", ogg_fields(&seed("tracks/short_8s_latin_lmms_latin-guitar03.ogg", 1 << 20)), 8),
        ("mp3", mp3_fields(&seed("tracks/medium_pangzero_UPiPang.mp3", 128 << 10)), 8),
    ];
    for (container, fields, at_least) in seeds {
        assert!(fields.len() >= at_least, "{container}: {fields:?}");
    }
    // The crafted seeds are real files of their containers, not noise the demuxer refuses at once.
    assert_eq!(check(&aiff().0), Ok(()), "the crafted AIFF decodes");
    assert_eq!(check(&mkv().0), Ok(()), "the crafted Matroska file decodes");
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

    #[test]
    fn mutated_wav_headers_never_abort(mutations in field_mutations()) {
        let file = seed("tracks/short_7s_u8_11k_mono_pygame_house-lo.wav", 1 << 20);
        let fields = riff_fields(&file);
        let _ = check(&mutate_fields(file, &fields, &mutations));
    }

    #[test]
    fn mutated_flac_headers_never_abort(mutations in field_mutations()) {
        let file = seed("tracks/slow_frozen-bubble_introzik_44k_s24_45s.flac", 256 << 10);
        let fields = flac_fields(&file);
        let _ = check(&mutate_fields(file, &fields, &mutations));
    }

    #[test]
    fn mutated_ogg_pages_never_abort(mutations in field_mutations()) {
        let file = seed("tracks/short_8s_latin_lmms_latin-guitar03.ogg", 1 << 20);
        let fields = ogg_fields(&file);
        let _ = check(&mutate_fields(file, &fields, &mutations));
    }

    #[test]
    fn mutated_aiff_chunks_never_abort(mutations in field_mutations()) {
        let (file, fields) = aiff();
        let _ = check(&mutate_fields(file, &fields, &mutations));
    }

    #[test]
    fn mutated_mkv_element_sizes_never_abort(mutations in field_mutations()) {
        let (file, fields) = mkv();
        let _ = check(&mutate_fields(file, &fields, &mutations));
    }

    #[test]
    fn mutated_mp3_headers_never_abort(mutations in field_mutations()) {
        for (name, keep) in [("edge/edge_short_0.3s.mp3", 1 << 20), ("tracks/medium_pangzero_UPiPang.mp3", 128 << 10)] {
            let file = seed(name, keep);
            let fields = mp3_fields(&file);
            let _ = check(&mutate_fields(file, &fields, &mutations));
        }
    }
}
