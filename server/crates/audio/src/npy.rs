//! Writing NumPy `.npy` files (format version 1.0, little-endian float32, C order): the on-disk form
//! of features that training reads with `numpy.load`.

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

#[cfg(test)]
mod tests {
    use super::*;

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
