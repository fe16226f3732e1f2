//! NumPy `.npy` files of little-endian float32 in C order: the on-disk form of features that
//! training reads with `numpy.load` (written as format version 1.0), and of the motion arrays the
//! Python evaluation hands to `duodance cleanup` (read strictly: versions 1.0–3.0, `<f4` only).

use std::io::{self, Write};

/// Writes `data` (row-major, `shape` = its dimensions) as a version 1.0 `<f4` array.
pub fn write_f32<W: Write>(mut out: W, shape: &[usize], data: &[f32]) -> io::Result<()> {
    let expected: usize = shape.iter().product();
    if expected != data.len() {
        return Err(io::Error::new(
            io::ErrorKind::InvalidInput,
            format!("shape {shape:?} holds {expected} values, got {}", data.len()),
        ));
    }
    let shape_text = match shape {
        [single] => format!("({single},)"),
        dims => format!("({})", dims.iter().map(usize::to_string).collect::<Vec<_>>().join(", ")),
    };
    let mut header = format!("{{'descr': '<f4', 'fortran_order': False, 'shape': {shape_text}, }}");
    // Magic (6) + version (2) + header length (2) + header, padded with spaces to a multiple of
    // 64 bytes and terminated by a newline.
    let unpadded = 10 + header.len() + 1;
    header.push_str(&" ".repeat((64 - unpadded % 64) % 64));
    header.push('\n');
    let header_len =
        u16::try_from(header.len()).map_err(|_| io::Error::new(io::ErrorKind::InvalidInput, "npy header too long"))?;
    out.write_all(b"\x93NUMPY\x01\x00")?;
    out.write_all(&header_len.to_le_bytes())?;
    out.write_all(header.as_bytes())?;
    let mut bytes = Vec::with_capacity(data.len() * 4);
    for value in data {
        bytes.extend_from_slice(&value.to_le_bytes());
    }
    out.write_all(&bytes)
}

/// Why bytes are not a `<f4` C-order `.npy` array.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum NpyError {
    #[error("not a .npy file (no \\x93NUMPY magic)")]
    NotNpy,
    #[error(".npy format version {0}.{1} (1.0–3.0 are known)")]
    Version(u8, u8),
    #[error(".npy header is cut short or not text")]
    Header,
    #[error(".npy array is {0}; only little-endian float32 ('<f4') in C order is read")]
    Dtype(String),
    #[error(".npy shape {0:?} holds {1} values but the file has {2}")]
    Length(Vec<usize>, usize, usize),
}

/// Reads a `<f4` C-order array: `(shape, values)`. Sizes are checked against the bytes before
/// anything is allocated, so a hostile header cannot ask for more memory than the file holds.
pub fn read_f32(bytes: &[u8]) -> Result<(Vec<usize>, Vec<f32>), NpyError> {
    let rest = bytes.strip_prefix(b"\x93NUMPY").ok_or(NpyError::NotNpy)?;
    let (version, rest) = rest.split_first_chunk::<2>().ok_or(NpyError::Header)?;
    let [major, minor] = *version;
    let (header_len, rest) = match major {
        1 => rest.split_first_chunk::<2>().map(|(n, r)| (usize::from(u16::from_le_bytes(*n)), r)),
        2 | 3 => {
            rest.split_first_chunk::<4>().and_then(|(n, r)| Some((usize::try_from(u32::from_le_bytes(*n)).ok()?, r)))
        }
        _ => return Err(NpyError::Version(major, minor)),
    }
    .ok_or(NpyError::Header)?;
    if minor != 0 {
        return Err(NpyError::Version(major, minor));
    }
    let header = rest.get(..header_len).and_then(|h| std::str::from_utf8(h).ok()).ok_or(NpyError::Header)?;
    let data = &rest[header_len..];
    let field = |key: &str| header.split_once(&format!("'{key}':")).map(|(_, after)| after.trim_start());
    let descr = field("descr").and_then(|v| v.split('\'').nth(1)).ok_or(NpyError::Header)?;
    let fortran = field("fortran_order").ok_or(NpyError::Header)?;
    if descr != "<f4" || !fortran.starts_with("False") {
        return Err(NpyError::Dtype(format!(
            "{descr}{}",
            if fortran.starts_with("False") { "" } else { ", Fortran order" }
        )));
    }
    let shape_text =
        field("shape").and_then(|v| v.strip_prefix('(')).and_then(|v| v.split_once(')')).ok_or(NpyError::Header)?.0;
    let shape = shape_text
        .split(',')
        .map(str::trim)
        .filter(|d| !d.is_empty())
        .map(|d| d.parse::<usize>().map_err(|_| NpyError::Header))
        .collect::<Result<Vec<_>, _>>()?;
    let count = shape.iter().try_fold(1usize, |n, &d| n.checked_mul(d)).ok_or(NpyError::Header)?;
    if count.checked_mul(4) != Some(data.len()) {
        return Err(NpyError::Length(shape, count, data.len() / 4));
    }
    Ok((shape, data.chunks_exact(4).map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]])).collect()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn what_is_written_reads_back_and_bad_files_are_typed_errors() {
        let mut buffer = Vec::new();
        write_f32(&mut buffer, &[2, 3], &[0.0, 1.0, 2.0, 3.0, 4.0, 5.5]).unwrap();
        assert_eq!(read_f32(&buffer), Ok((vec![2, 3], vec![0.0, 1.0, 2.0, 3.0, 4.0, 5.5])));
        assert_eq!(read_f32(b"RIFF...."), Err(NpyError::NotNpy));
        assert_eq!(read_f32(&buffer[..buffer.len() - 4]), Err(NpyError::Length(vec![2, 3], 6, 5)));
        let replaced = |bytes: &[u8], from: &[u8], to: &[u8]| {
            let at = bytes.windows(from.len()).position(|w| w == from).unwrap();
            [&bytes[..at], to, &bytes[at + from.len()..]].concat()
        };
        assert_eq!(read_f32(&replaced(&buffer, b"<f4", b"<f8")), Err(NpyError::Dtype("<f8".into())));
        // a shape whose product overflows, or that the bytes cannot hold, is refused before allocating
        let mut huge = Vec::new();
        write_f32(&mut huge, &[1], &[1.0]).unwrap();
        for shape in [&b"(99999999999, 99999999999, 9)"[..], b"(4096, 4096)"] {
            let mut header = replaced(&huge, b"(1,)", shape);
            let grown = shape.len() - 4;
            let len = u16::from_le_bytes([header[8], header[9]]) as usize + grown;
            header[8..10].copy_from_slice(&(len as u16).to_le_bytes());
            assert!(read_f32(&header).is_err(), "{}", String::from_utf8_lossy(shape));
        }
        let mut v4 = buffer.clone();
        v4[6] = 4;
        assert_eq!(read_f32(&v4), Err(NpyError::Version(4, 0)));
        assert_eq!(read_f32(&buffer[..9]), Err(NpyError::Header));
    }

    #[test]
    fn header_is_aligned_and_describes_the_array() {
        let mut buffer = Vec::new();
        write_f32(&mut buffer, &[2, 3], &[0.0, 1.0, 2.0, 3.0, 4.0, 5.0]).unwrap();
        let header_len = u16::from_le_bytes([buffer[8], buffer[9]]) as usize;
        assert_eq!((10 + header_len) % 64, 0);
        let header = std::str::from_utf8(&buffer[10..10 + header_len]).unwrap();
        assert!(header.contains("'shape': (2, 3)") && header.ends_with('\n'));
        assert_eq!(buffer.len(), 10 + header_len + 24);
        assert_eq!(&buffer[10 + header_len + 4..10 + header_len + 8], &1.0f32.to_le_bytes());
    }

    #[test]
    fn one_dimensional_shapes_use_a_trailing_comma_and_mismatches_are_errors() {
        let mut buffer = Vec::new();
        write_f32(&mut buffer, &[3], &[1.0, 2.0, 3.0]).unwrap();
        assert!(String::from_utf8_lossy(&buffer).contains("'shape': (3,)"));
        assert!(write_f32(Vec::new(), &[2, 2], &[1.0]).is_err());
    }
}
