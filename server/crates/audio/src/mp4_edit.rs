//! The presented span of an MP4/M4A audio track, read from its edit list.
//!
//! An AAC encoder emits `media_time` samples of priming before the first sample of the song
//! (1,024 for the shared M4A; iTunes writes 2,112) and pads the last packet past its end; the MP4
//! edit list (`moov/trak/edts/elst`) says where presentation starts and how long it lasts.
//! symphonia (0.5 and 0.6) does not read the edit list, so without this the decoded audio — and every beat
//! the model is conditioned on — is 21–44 ms late, and the song a packet's padding too long.
//!
//! This is a bounded box walker, not an MP4 parser: it reads box headers, skips payloads with
//! seeks, and gives up (returns `None`) on anything it does not expect. It never panics.

use std::io::{Read, Seek, SeekFrom};

/// A `moov` box larger than this is not read (the whole song's sample tables of a 10-minute AAC
/// track are ≈ 0.2 MB).
const MAX_MOOV_BYTES: u64 = 16 << 20;

/// The presented span of the first sound track that has an edit list.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Edit {
    /// Where presentation starts (the encoder priming), in the track's media timescale.
    pub media_time: u64,
    /// The media timescale (units per second, from `mdhd`).
    pub media_timescale: u32,
    /// How long presentation lasts, in the movie timescale; `None` when the track has more than
    /// one non-empty edit (a cut-up presentation this decoder does not reassemble) or a zero
    /// duration (some writers' "to the end").
    pub duration: Option<u64>,
    /// The movie timescale (from `mvhd`); the edit durations are in it.
    pub movie_timescale: u32,
}

impl Edit {
    /// The priming in samples at `sample_rate` (the decoded stream's rate), rounded.
    pub fn priming_frames(&self, sample_rate: u32) -> u64 {
        rescale(self.media_time, self.media_timescale, sample_rate).unwrap_or(0)
    }

    /// How many samples at `sample_rate` are presented after the priming (the rest is the last
    /// packet's padding), rounded; `None` when the edit list does not say.
    pub fn presented_frames(&self, sample_rate: u32) -> Option<u64> {
        rescale(self.duration?, self.movie_timescale, sample_rate)
    }
}

/// `value` units of 1/`from` s in units of 1/`to` s, rounded; `None` for a zero timescale.
fn rescale(value: u64, from: u32, to: u32) -> Option<u64> {
    (from > 0).then(|| ((value as u128 * to as u128 + from as u128 / 2) / from as u128) as u64)
}

/// The edit of `source` if it is an MP4 file with a sound track whose edit list trims something
/// (a start past 0 or a duration). The source is rewound to its start before returning, whatever
/// happens.
pub fn edit<R: Read + Seek>(source: &mut R) -> Option<Edit> {
    let found = find_edit(source);
    source.seek(SeekFrom::Start(0)).ok()?;
    found
}

fn find_edit<R: Read + Seek>(source: &mut R) -> Option<Edit> {
    let end = source.seek(SeekFrom::End(0)).ok()?;
    source.seek(SeekFrom::Start(0)).ok()?;
    let first = read_header(source, end)?;
    if &first.kind != b"ftyp" {
        return None;
    }
    let moov = find_child(source, first, end, b"moov")?;
    let moov_len = moov.end - moov.payload;
    if moov_len > MAX_MOOV_BYTES {
        return None;
    }
    source.seek(SeekFrom::Start(moov.payload)).ok()?;
    let mut bytes = vec![0; moov_len as usize];
    source.read_exact(&mut bytes).ok()?;
    let movie_timescale = header_timescale(child(&bytes, b"mvhd")?)?;
    let edit = children(&bytes)
        .filter(|(kind, _)| kind == b"trak")
        .find_map(|(_, trak)| sound_track_edit(trak, movie_timescale));
    edit
}

/// A box found in the stream: its type, where its payload starts and where it ends.
#[derive(Clone, Copy)]
pub(crate) struct StreamBox {
    pub(crate) kind: [u8; 4],
    pub(crate) payload: u64,
    pub(crate) end: u64,
}

/// The header of the box at the current position, if it fits in `[position, limit)`.
pub(crate) fn read_header<R: Read + Seek>(source: &mut R, limit: u64) -> Option<StreamBox> {
    let start = source.stream_position().ok()?;
    let mut header = [0u8; 8];
    source.read_exact(&mut header).ok()?;
    let size32 = u32::from_be_bytes(header[..4].try_into().ok()?) as u64;
    let kind: [u8; 4] = header[4..].try_into().ok()?;
    let (size, header_len) = match size32 {
        0 => (limit - start, 8), // to the end of the file
        1 => {
            let mut large = [0u8; 8];
            source.read_exact(&mut large).ok()?;
            (u64::from_be_bytes(large), 16)
        }
        size => (size, 8),
    };
    let end = start.checked_add(size)?;
    (size >= header_len && end <= limit).then_some(StreamBox { kind, payload: start + header_len, end })
}

/// The first top-level box of type `kind` after `previous`.
fn find_child<R: Read + Seek>(
    source: &mut R,
    mut previous: StreamBox,
    limit: u64,
    kind: &[u8; 4],
) -> Option<StreamBox> {
    loop {
        source.seek(SeekFrom::Start(previous.end)).ok()?;
        let next = read_header(source, limit)?;
        if &next.kind == kind {
            return Some(next);
        }
        previous = next;
    }
}

/// The child boxes of a payload held in memory: (type, payload). Stops at the first malformed one.
pub(crate) fn children(mut bytes: &[u8]) -> impl Iterator<Item = ([u8; 4], &[u8])> {
    std::iter::from_fn(move || {
        let size = u32::from_be_bytes(bytes.get(..4)?.try_into().ok()?) as usize;
        let kind: [u8; 4] = bytes.get(4..8)?.try_into().ok()?;
        let (header_len, size) = match size {
            1 => (16, usize::try_from(u64::from_be_bytes(bytes.get(8..16)?.try_into().ok()?)).ok()?),
            0 => (8, bytes.len()),
            size => (8, size),
        };
        let payload = bytes.get(header_len..size)?;
        bytes = &bytes[size..];
        Some((kind, payload))
    })
}

fn child<'a>(bytes: &'a [u8], kind: &[u8; 4]) -> Option<&'a [u8]> {
    children(bytes).find(|(k, _)| k == kind).map(|(_, payload)| payload)
}

/// `trak` → its edit, if it is a sound track (`mdia/hdlr` handler `soun`) with an edit list that
/// trims something.
fn sound_track_edit(trak: &[u8], movie_timescale: u32) -> Option<Edit> {
    let mdia = child(trak, b"mdia")?;
    let handler = child(mdia, b"hdlr")?.get(8..12)?; // version/flags, pre_defined, handler_type
    if handler != b"soun" {
        return None;
    }
    let media_timescale = header_timescale(child(mdia, b"mdhd")?)?;
    let edits = non_empty_edits(child(child(trak, b"edts")?, b"elst")?)?;
    let &(first_duration, media_time) = edits.first()?;
    let duration = (edits.len() == 1 && first_duration > 0).then_some(first_duration);
    (media_time > 0 || duration.is_some()).then_some(Edit { media_time, media_timescale, duration, movie_timescale })
}

/// `mvhd` or `mdhd` payload → its timescale (version 0: 32-bit times before it, version 1: 64-bit).
fn header_timescale(header: &[u8]) -> Option<u32> {
    let offset = match *header.first()? {
        0 => 12, // version/flags 4, creation 4, modification 4
        1 => 20, // version/flags 4, creation 8, modification 8
        _ => return None,
    };
    Some(u32::from_be_bytes(header.get(offset..offset + 4)?.try_into().ok()?))
}

/// `elst` payload → its (segment duration, media time) entries that are not empty edits (media
/// time −1: a delay before the track starts, which trims no samples). `None` if an entry the count
/// declares is missing.
fn non_empty_edits(elst: &[u8]) -> Option<Vec<(u64, u64)>> {
    let version = *elst.first()?;
    let count = u32::from_be_bytes(elst.get(4..8)?.try_into().ok()?) as usize;
    let entry_len = if version == 1 { 20 } else { 12 };
    let mut edits = Vec::new();
    for i in 0..count {
        let entry = elst.get(8 + i * entry_len..8 + (i + 1) * entry_len)?;
        let (duration, media_time) = if version == 1 {
            (u64::from_be_bytes(entry[..8].try_into().ok()?), i64::from_be_bytes(entry[8..16].try_into().ok()?))
        } else {
            (
                u32::from_be_bytes(entry[..4].try_into().ok()?) as u64,
                i32::from_be_bytes(entry[4..8].try_into().ok()?) as i64,
            )
        };
        if let Ok(media_time) = u64::try_from(media_time) {
            edits.push((duration, media_time));
        }
    }
    Some(edits)
}

/// The bytes of a box of type `kind` around `payload` (the tests build MP4 files with it).
#[cfg(test)]
pub(crate) fn mp4_box(kind: &[u8; 4], payload: &[u8]) -> Vec<u8> {
    let mut out = ((payload.len() + 8) as u32).to_be_bytes().to_vec();
    out.extend_from_slice(kind);
    out.extend_from_slice(payload);
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Cursor;

    /// ftyp, a big mdat, then moov (movie timescale 1,000) with one sound track whose edit list is
    /// `edits` ((segment duration, media time) pairs, version 0) at media timescale 48,000.
    fn m4a_with_edits(edits: &[(u32, i32)], handler: &[u8; 4]) -> Vec<u8> {
        let mut elst = vec![0, 0, 0, 0];
        elst.extend_from_slice(&(edits.len() as u32).to_be_bytes());
        for (duration, media_time) in edits {
            elst.extend_from_slice(&duration.to_be_bytes());
            elst.extend_from_slice(&media_time.to_be_bytes());
            elst.extend_from_slice(&[0, 1, 0, 0]); // rate 1.0
        }
        let mut mdhd = vec![0; 12];
        mdhd.extend_from_slice(&48_000u32.to_be_bytes());
        mdhd.extend_from_slice(&[0; 8]);
        let mut hdlr = vec![0; 8];
        hdlr.extend_from_slice(handler);
        hdlr.extend_from_slice(&[0; 13]);
        let mdia = [mp4_box(b"mdhd", &mdhd), mp4_box(b"hdlr", &hdlr)].concat();
        let mut mvhd = vec![0; 12];
        mvhd.extend_from_slice(&1_000u32.to_be_bytes());
        mvhd.extend_from_slice(&[0; 84]);
        let trak =
            [mp4_box(b"tkhd", &[0; 84]), mp4_box(b"edts", &mp4_box(b"elst", &elst)), mp4_box(b"mdia", &mdia)].concat();
        [
            mp4_box(b"ftyp", b"M4A \0\0\0\0"),
            mp4_box(b"mdat", &[7; 5000]),
            mp4_box(b"moov", &[mp4_box(b"mvhd", &mvhd), mp4_box(b"trak", &trak)].concat()),
        ]
        .concat()
    }

    #[test]
    fn the_first_non_empty_edit_of_the_sound_track_is_the_presented_span() {
        let file = m4a_with_edits(&[(500, -1), (30_000, 2112)], b"soun");
        let mut cursor = Cursor::new(file);
        let found = edit(&mut cursor).unwrap();
        assert_eq!(
            found,
            Edit { media_time: 2112, media_timescale: 48_000, duration: Some(30_000), movie_timescale: 1_000 }
        );
        assert_eq!(cursor.position(), 0, "rewound for the decoder");
        assert_eq!(found.priming_frames(48_000), 2112);
        assert_eq!(found.priming_frames(24_000), 1056);
        assert_eq!(found.presented_frames(48_000), Some(1_440_000)); // 30 s
        assert_eq!(found.presented_frames(22_050), Some(661_500));
    }

    #[test]
    fn a_cut_up_presentation_keeps_its_priming_but_not_its_duration() {
        let found = edit(&mut Cursor::new(m4a_with_edits(&[(1_000, 1024), (2_000, 96_000)], b"soun"))).unwrap();
        assert_eq!((found.priming_frames(48_000), found.presented_frames(48_000)), (1024, None));
        let tail_only = edit(&mut Cursor::new(m4a_with_edits(&[(2_500, 0)], b"soun"))).unwrap();
        assert_eq!((tail_only.priming_frames(48_000), tail_only.presented_frames(48_000)), (0, Some(120_000)));
    }

    #[test]
    fn no_edit_without_a_sound_track_a_trimming_edit_list_or_an_mp4() {
        for file in [
            m4a_with_edits(&[(0, 0)], b"soun"),
            m4a_with_edits(&[(500, -1)], b"soun"),
            m4a_with_edits(&[(30_000, 1024)], b"vide"),
            b"RIFF\x24\0\0\0WAVEfmt ".to_vec(),
            Vec::new(),
        ] {
            assert_eq!(edit(&mut Cursor::new(file)), None);
        }
    }

    #[test]
    fn every_truncation_of_an_m4a_is_refused_without_a_panic() {
        let file = m4a_with_edits(&[(30_000, 1024)], b"soun");
        for cut in 0..file.len() {
            let _ = edit(&mut Cursor::new(&file[..cut]));
        }
        let mut huge = file.clone();
        huge[..4].copy_from_slice(&1u32.to_be_bytes()); // a 64-bit size past the end of the file
        assert_eq!(edit(&mut Cursor::new(huge)), None);
    }
}
