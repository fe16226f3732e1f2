//! The encoder priming of an MP4/M4A audio track, read from its edit list.
//!
//! An AAC encoder emits `media_time` samples of priming before the first sample of the song
//! (1,024 for the shared M4A; iTunes writes 2,112), and the MP4 edit list (`moov/trak/edts/elst`)
//! says where presentation starts. symphonia 0.5 does not read the edit list, so without this the
//! decoded audio — and every beat the model is conditioned on — is 21–44 ms late.
//!
//! This is a bounded box walker, not an MP4 parser: it reads box headers, skips payloads with
//! seeks, and gives up (returns `None`) on anything it does not expect. It never panics.

use std::io::{Read, Seek, SeekFrom};

/// A `moov` box larger than this is not read (the whole song's sample tables of a 10-minute AAC
/// track are ≈ 0.2 MB).
const MAX_MOOV_BYTES: u64 = 16 << 20;

/// Where presentation starts in the first audio track that has an edit list: `media_time` in the
/// track's media timescale (units per second, from `mdhd`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct EditStart {
    pub media_time: u64,
    pub timescale: u32,
}

impl EditStart {
    /// The priming in samples at `sample_rate` (the decoded stream's rate), rounded.
    pub fn frames_at(&self, sample_rate: u32) -> u64 {
        if self.timescale == 0 {
            return 0;
        }
        ((self.media_time as u128 * sample_rate as u128 + self.timescale as u128 / 2)
            / self.timescale as u128) as u64
    }
}

/// The edit start of `source` if it is an MP4 file with an audio track whose first non-empty edit
/// starts past 0. The source is rewound to its start before returning, whatever happens.
pub fn edit_start<R: Read + Seek>(source: &mut R) -> Option<EditStart> {
    let found = find_edit_start(source);
    source.seek(SeekFrom::Start(0)).ok()?;
    found
}

fn find_edit_start<R: Read + Seek>(source: &mut R) -> Option<EditStart> {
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
    let start = children(&bytes)
        .filter(|(kind, _)| kind == b"trak")
        .find_map(|(_, trak)| audio_track_edit_start(trak));
    start
}

/// A box found in the stream: its type, where its payload starts and where it ends.
#[derive(Clone, Copy)]
struct StreamBox {
    kind: [u8; 4],
    payload: u64,
    end: u64,
}

/// The header of the box at the current position, if it fits in `[position, limit)`.
fn read_header<R: Read + Seek>(source: &mut R, limit: u64) -> Option<StreamBox> {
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
    (size >= header_len && end <= limit).then_some(StreamBox {
        kind,
        payload: start + header_len,
        end,
    })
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
fn children(mut bytes: &[u8]) -> impl Iterator<Item = ([u8; 4], &[u8])> {
    std::iter::from_fn(move || {
        let size = u32::from_be_bytes(bytes.get(..4)?.try_into().ok()?) as usize;
        let kind: [u8; 4] = bytes.get(4..8)?.try_into().ok()?;
        let (header_len, size) = match size {
            1 => (
                16,
                usize::try_from(u64::from_be_bytes(bytes.get(8..16)?.try_into().ok()?)).ok()?,
            ),
            0 => (8, bytes.len()),
            size => (8, size),
        };
        let payload = bytes.get(header_len..size)?;
        bytes = &bytes[size..];
        Some((kind, payload))
    })
}

fn child<'a>(bytes: &'a [u8], kind: &[u8; 4]) -> Option<&'a [u8]> {
    children(bytes)
        .find(|(k, _)| k == kind)
        .map(|(_, payload)| payload)
}

/// `trak` → its edit start, if it is a sound track (`mdia/hdlr` handler `soun`) with an edit list.
fn audio_track_edit_start(trak: &[u8]) -> Option<EditStart> {
    let mdia = child(trak, b"mdia")?;
    let handler = child(mdia, b"hdlr")?.get(8..12)?; // version/flags, pre_defined, handler_type
    if handler != b"soun" {
        return None;
    }
    let timescale = mdhd_timescale(child(mdia, b"mdhd")?)?;
    let media_time = first_edit_media_time(child(child(trak, b"edts")?, b"elst")?)?;
    (media_time > 0).then_some(EditStart {
        media_time,
        timescale,
    })
}

/// `mdhd` payload → the media timescale (version 0: 32-bit times, version 1: 64-bit).
fn mdhd_timescale(mdhd: &[u8]) -> Option<u32> {
    let offset = match *mdhd.first()? {
        0 => 12, // version/flags 4, creation 4, modification 4
        1 => 20, // version/flags 4, creation 8, modification 8
        _ => return None,
    };
    Some(u32::from_be_bytes(
        mdhd.get(offset..offset + 4)?.try_into().ok()?,
    ))
}

/// `elst` payload → the media time of its first edit that is not an empty edit (media_time −1,
/// a delay before the track starts, which does not trim samples).
fn first_edit_media_time(elst: &[u8]) -> Option<u64> {
    let version = *elst.first()?;
    let count = u32::from_be_bytes(elst.get(4..8)?.try_into().ok()?) as usize;
    let entry_len = if version == 1 { 20 } else { 12 };
    (0..count).find_map(|i| {
        let entry = elst.get(8 + i * entry_len..8 + (i + 1) * entry_len)?;
        let media_time = if version == 1 {
            i64::from_be_bytes(entry[8..16].try_into().ok()?)
        } else {
            i32::from_be_bytes(entry[4..8].try_into().ok()?) as i64
        };
        u64::try_from(media_time).ok() // −1 (empty edit) → skipped
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Cursor;

    fn mp4_box(kind: &[u8; 4], payload: &[u8]) -> Vec<u8> {
        let mut out = ((payload.len() + 8) as u32).to_be_bytes().to_vec();
        out.extend_from_slice(kind);
        out.extend_from_slice(payload);
        out
    }

    /// ftyp, a big mdat, then moov with one sound track whose edit list is `edits`
    /// ((segment duration, media time) pairs, version 0) at media timescale 48,000.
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
        let trak = [
            mp4_box(b"tkhd", &[0; 84]),
            mp4_box(b"edts", &mp4_box(b"elst", &elst)),
            mp4_box(b"mdia", &mdia),
        ]
        .concat();
        [
            mp4_box(b"ftyp", b"M4A \0\0\0\0"),
            mp4_box(b"mdat", &[7; 5000]),
            mp4_box(
                b"moov",
                &[mp4_box(b"mvhd", &[0; 100]), mp4_box(b"trak", &trak)].concat(),
            ),
        ]
        .concat()
    }

    #[test]
    fn the_first_non_empty_edit_of_the_sound_track_is_the_priming() {
        let file = m4a_with_edits(&[(500, -1), (30_000, 2112)], b"soun");
        let mut cursor = Cursor::new(file);
        let start = edit_start(&mut cursor).unwrap();
        assert_eq!(
            start,
            EditStart {
                media_time: 2112,
                timescale: 48_000
            }
        );
        assert_eq!(cursor.position(), 0, "rewound for the decoder");
        assert_eq!(start.frames_at(48_000), 2112);
        assert_eq!(start.frames_at(24_000), 1056);
    }

    #[test]
    fn no_priming_without_a_sound_track_an_edit_past_zero_or_an_mp4() {
        for file in [
            m4a_with_edits(&[(30_000, 0)], b"soun"),
            m4a_with_edits(&[(30_000, 1024)], b"vide"),
            b"RIFF\x24\0\0\0WAVEfmt ".to_vec(),
            Vec::new(),
        ] {
            assert_eq!(edit_start(&mut Cursor::new(file)), None);
        }
    }

    #[test]
    fn every_truncation_of_an_m4a_is_refused_without_a_panic() {
        let file = m4a_with_edits(&[(30_000, 1024)], b"soun");
        for cut in 0..file.len() {
            let _ = edit_start(&mut Cursor::new(&file[..cut]));
        }
        let mut huge = file.clone();
        huge[..4].copy_from_slice(&1u32.to_be_bytes()); // a 64-bit size past the end of the file
        assert_eq!(edit_start(&mut Cursor::new(huge)), None);
    }
}
