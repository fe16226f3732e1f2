//! Header counts checked against the bytes that must hold them, before any decoder sees a file.
//!
//! Demuxers size their tables from header counts (MP4 sample tables, the CAF packet table). A
//! count that claims more entries than its box or chunk has bytes for is a lie, and a decoder that
//! preallocates from it can ask for tens of GB: an allocation failure aborts the whole process,
//! which `catch_unwind` cannot stop. symphonia caps these preallocations itself; this check is the
//! second, independent line: a table's count must fit in its own box, so every allocation a table
//! can drive is bounded by the upload's size.
//!
//! Only MP4/M4A (ISO BMFF) and CAF are checked here, the containers whose demuxers keep whole
//! tables; other containers are read packet by packet. The walk reads box and chunk headers,
//! loads `moov`/`moof` payloads of at most [`MAX_TABLES_BYTES`], and never panics.

use std::io::{Read, Seek, SeekFrom};

use crate::mp4_edit::{children, read_header, StreamBox};
use crate::AudioError;

/// A `moov` or `moof` box larger than this is refused: the sample tables of a 10-minute AAC track
/// take ≈ 0.2 MB, so 16 MB of tables would describe hours of audio, past every duration limit.
pub const MAX_TABLES_BYTES: u64 = 16 << 20;

/// `Ok` unless `source` is an MP4 or CAF file whose headers claim more than the file holds. The
/// source is rewound to its start before returning, whatever happens.
pub fn check<R: Read + Seek>(source: &mut R) -> Result<(), AudioError> {
    let checked = check_from_start(source);
    source.seek(SeekFrom::Start(0)).map_err(|_| corrupt("the upload cannot be re-read"))?;
    checked
}

fn check_from_start<R: Read + Seek>(source: &mut R) -> Result<(), AudioError> {
    let Ok(len) = source.seek(SeekFrom::End(0)) else { return Ok(()) };
    let mut magic = [0u8; 8];
    if source.seek(SeekFrom::Start(0)).is_err() || source.read_exact(&mut magic).is_err() {
        return Ok(());
    }
    if &magic[..4] == b"caff" {
        check_caf(source, len)
    } else if &magic[4..] == b"ftyp" {
        check_mp4(source, len)
    } else {
        Ok(())
    }
}

fn corrupt(detail: impl Into<String>) -> AudioError {
    AudioError::Corrupt { detail: detail.into() }
}

/// Boxes whose children are boxes (ISO/IEC 14496-12): descended into.
const MP4_CONTAINERS: [&[u8; 4]; 10] =
    [b"moov", b"trak", b"mdia", b"minf", b"stbl", b"edts", b"mvex", b"moof", b"traf", b"dinf"];

/// Walks the top-level boxes; `moov` and `moof` are loaded and their tables checked. A top-level
/// box that runs past the end of the file ends the walk (a truncated upload is decoded as far as
/// it goes, and reported as truncated by the decoder).
fn check_mp4<R: Read + Seek>(source: &mut R, len: u64) -> Result<(), AudioError> {
    let mut position = 0;
    while position < len {
        source.seek(SeekFrom::Start(position)).map_err(|_| corrupt("the upload cannot be re-read"))?;
        let Some(top) = read_header(source, len) else { return Ok(()) };
        if &top.kind == b"moov" || &top.kind == b"moof" {
            check_tables_box(source, top)?;
        }
        position = top.end;
    }
    Ok(())
}

fn check_tables_box<R: Read + Seek>(source: &mut R, top: StreamBox) -> Result<(), AudioError> {
    let payload_len = top.end - top.payload;
    let kind = String::from_utf8_lossy(&top.kind).into_owned();
    if payload_len > MAX_TABLES_BYTES {
        return Err(corrupt(format!("the `{kind}` box holds {payload_len} bytes, more than {MAX_TABLES_BYTES}")));
    }
    source.seek(SeekFrom::Start(top.payload)).map_err(|_| corrupt("the upload cannot be re-read"))?;
    let mut payload = vec![0; payload_len as usize];
    source.read_exact(&mut payload).map_err(|_| corrupt(format!("the `{kind}` box is cut short")))?;
    check_children(&payload, 0)
}

/// Nested containers deeper than this are refused (real files nest 5 levels under `moov`).
const MAX_BOX_DEPTH: usize = 16;

fn check_children(payload: &[u8], depth: usize) -> Result<(), AudioError> {
    if depth > MAX_BOX_DEPTH {
        return Err(corrupt("boxes nested too deeply"));
    }
    for (kind, child) in children(payload) {
        if MP4_CONTAINERS.contains(&&kind) {
            check_children(child, depth + 1)?;
        } else if let Some(needed) = table_bytes(&kind, child) {
            let held = child.len() as u64;
            if needed > held {
                let kind = String::from_utf8_lossy(&kind);
                return Err(corrupt(format!(
                    "the `{kind}` table claims {needed} bytes of entries; its box holds {held}"
                )));
            }
        }
    }
    Ok(())
}

/// The bytes a sample-table box's header claims for itself (its fixed fields and `count`
/// entries), `None` for boxes without a table. A payload too short for its count is reported as
/// needing more than it has.
fn table_bytes(kind: &[u8; 4], payload: &[u8]) -> Option<u64> {
    let u32_at = |offset: usize| -> u64 {
        payload.get(offset..offset + 4).map_or(u64::MAX, |b| u32::from_be_bytes(b.try_into().unwrap_or([0; 4])) as u64)
    };
    let version = payload.first().copied().unwrap_or(0);
    // (header bytes before the entries including version/flags and the count, count, entry bytes)
    let (header, count, entry): (u64, u64, u64) = match kind {
        b"stts" | b"ctts" => (8, u32_at(4), 8),
        b"stsc" => (8, u32_at(4), 12),
        b"stco" | b"stss" => (8, u32_at(4), 4),
        b"co64" => (8, u32_at(4), 8),
        b"elst" => (8, u32_at(4), if version == 1 { 20 } else { 12 }),
        // Entries are boxes of at least 8 bytes.
        b"stsd" => (8, u32_at(4), 8),
        // A fixed sample size (non-zero) means no per-sample entries.
        b"stsz" => (12, u32_at(8), if u32_at(4) == 0 { 4 } else { 0 }),
        b"stz2" => {
            let field_bits = payload.get(7).copied().unwrap_or(0) as u64;
            let count = u32_at(8);
            return Some(12 + (count.saturating_mul(field_bits)).div_ceil(8));
        }
        b"sbgp" => (if version == 1 { 16 } else { 12 }, u32_at(if version == 1 { 12 } else { 8 }), 8),
        b"trun" => {
            let flags = u32_at(0) & 0x00ff_ffff;
            let optional = [0x1, 0x4].iter().filter(|&&bit| flags & bit != 0).count() as u64 * 4;
            let per_sample = [0x100, 0x200, 0x400, 0x800].iter().filter(|&&bit| flags & bit != 0).count() as u64 * 4;
            (8 + optional, u32_at(4), per_sample)
        }
        _ => return None,
    };
    Some(header.saturating_add(count.saturating_mul(entry)))
}

/// CAF: every chunk must fit in the file (the audio data chunk may be cut short or of unknown
/// size, −1, which the decoder reads to the end), and the packet table's count must fit in its
/// chunk (each entry is a variable-length integer of at least one byte).
fn check_caf<R: Read + Seek>(source: &mut R, len: u64) -> Result<(), AudioError> {
    let mut position = 8; // 'caff', version, flags
    while position < len {
        source.seek(SeekFrom::Start(position)).map_err(|_| corrupt("the upload cannot be re-read"))?;
        let mut header = [0u8; 12];
        if source.read_exact(&mut header).is_err() {
            return Ok(());
        }
        let kind: [u8; 4] = header[..4].try_into().unwrap_or([0; 4]);
        let size = i64::from_be_bytes(header[4..].try_into().unwrap_or([0; 8]));
        let data_start = position + 12;
        let left = len - data_start.min(len);
        if &kind == b"data" {
            return Ok(());
        }
        let name = String::from_utf8_lossy(&kind).into_owned();
        let size = u64::try_from(size).map_err(|_| corrupt(format!("the CAF `{name}` chunk has a negative size")))?;
        if size > left {
            return Err(corrupt(format!("the CAF `{name}` chunk claims {size} bytes; {left} follow")));
        }
        if &kind == b"pakt" {
            let mut counts = [0u8; 8];
            source.read_exact(&mut counts).map_err(|_| corrupt("the CAF packet table is cut short"))?;
            let packets = i64::from_be_bytes(counts);
            let room = size.saturating_sub(24);
            if packets < 0 || packets as u64 > room {
                return Err(corrupt(format!("the CAF packet table claims {packets} packets in {room} bytes")));
            }
        }
        position = data_start + size;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mp4_edit::mp4_box;
    use duodance_error_code::ErrorCode;
    use std::io::Cursor;

    fn m4a_with_stbl(stbl_children: &[Vec<u8>]) -> Vec<u8> {
        let stbl = mp4_box(b"stbl", &stbl_children.concat());
        let trak = mp4_box(b"trak", &mp4_box(b"mdia", &mp4_box(b"minf", &stbl)));
        [mp4_box(b"ftyp", b"M4A \0\0\0\0"), mp4_box(b"moov", &trak), mp4_box(b"mdat", &[0; 64])].concat()
    }

    fn table(kind: &[u8; 4], count: u32, entry_bytes: usize, entries: usize) -> Vec<u8> {
        let mut payload = vec![0, 0, 0, 0];
        payload.extend_from_slice(&count.to_be_bytes());
        payload.extend(std::iter::repeat_n(0u8, entry_bytes * entries));
        mp4_box(kind, &payload)
    }

    #[test]
    fn tables_that_fit_their_boxes_pass_and_the_source_is_rewound() {
        let file = m4a_with_stbl(&[table(b"stts", 2, 8, 2), table(b"stsc", 1, 12, 1), table(b"stco", 3, 4, 3)]);
        let mut cursor = Cursor::new(file);
        assert_eq!(check(&mut cursor), Ok(()));
        assert_eq!(cursor.position(), 0);
    }

    #[test]
    fn a_count_larger_than_its_box_is_corrupt() {
        for (kind, entry) in [(b"stts", 8), (b"stsc", 12), (b"stco", 4), (b"co64", 8), (b"ctts", 8), (b"stss", 4)] {
            let file = m4a_with_stbl(&[table(kind, u32::MAX, entry, 2)]);
            let error = check(&mut Cursor::new(file)).unwrap_err();
            assert_eq!(error.code(), ErrorCode::Corrupt, "{}", String::from_utf8_lossy(kind));
        }
        // stsz: per-sample sizes only when the fixed size is 0.
        let stsz = |fixed: u32| {
            let mut payload = vec![0; 4];
            payload.extend_from_slice(&fixed.to_be_bytes());
            payload.extend_from_slice(&u32::MAX.to_be_bytes());
            mp4_box(b"stsz", &payload)
        };
        assert_eq!(check(&mut Cursor::new(m4a_with_stbl(&[stsz(417)]))), Ok(()));
        assert!(check(&mut Cursor::new(m4a_with_stbl(&[stsz(0)]))).is_err());
    }

    #[test]
    fn a_huge_moov_is_refused_and_files_of_other_kinds_pass() {
        let mut header = 1u32.to_be_bytes().to_vec();
        header.extend_from_slice(b"moov");
        header.extend_from_slice(&(MAX_TABLES_BYTES + 17).to_be_bytes());
        let mut file = mp4_box(b"ftyp", b"M4A \0\0\0\0");
        file.extend_from_slice(&header);
        file.resize(file.len() + MAX_TABLES_BYTES as usize + 1, 0);
        assert_eq!(check(&mut Cursor::new(file)).unwrap_err().code(), ErrorCode::Corrupt);
        for other in [b"RIFF\x24\0\0\0WAVEfmt ".to_vec(), b"fLaC".to_vec(), Vec::new()] {
            assert_eq!(check(&mut Cursor::new(other)), Ok(()));
        }
    }

    fn caf(pakt_packets: i64, pakt_entries: usize, kuki_size: i64) -> Vec<u8> {
        let chunk = |kind: &[u8; 4], size: i64, body: &[u8]| [kind.as_slice(), &size.to_be_bytes(), body].concat();
        let mut pakt = pakt_packets.to_be_bytes().to_vec();
        pakt.extend_from_slice(&[0; 16]);
        pakt.extend(std::iter::repeat_n(1u8, pakt_entries));
        [
            b"caff\x00\x01\x00\x00".to_vec(),
            chunk(b"desc", 32, &[0; 32]),
            chunk(b"kuki", kuki_size, &[0; 4]),
            chunk(b"pakt", pakt.len() as i64, &pakt),
            chunk(b"data", -1, &[0; 100]),
        ]
        .concat()
    }

    #[test]
    fn caf_chunks_and_packet_tables_must_fit_the_file() {
        assert_eq!(check(&mut Cursor::new(caf(10, 10, 4))), Ok(()));
        assert_eq!(check(&mut Cursor::new(caf(1 << 36, 10, 4))).unwrap_err().code(), ErrorCode::Corrupt);
        assert_eq!(check(&mut Cursor::new(caf(-1, 10, 4))).unwrap_err().code(), ErrorCode::Corrupt);
        assert_eq!(check(&mut Cursor::new(caf(10, 10, 1 << 40))).unwrap_err().code(), ErrorCode::Corrupt);
    }

    #[test]
    fn every_truncation_is_checked_without_a_panic() {
        let file = m4a_with_stbl(&[table(b"stts", 2, 8, 2), table(b"stsz", 0, 4, 0)]);
        for cut in 0..file.len() {
            let _ = check(&mut Cursor::new(&file[..cut]));
        }
        let file = caf(10, 10, 4);
        for cut in 0..file.len() {
            let _ = check(&mut Cursor::new(&file[..cut]));
        }
    }
}
