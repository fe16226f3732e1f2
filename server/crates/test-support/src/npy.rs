//! Reading the goldens' `.npy` files (written by numpy in model-export's tools), with `npyz`.

use std::path::Path;

use npyz::{DType, NpyFile, Order, TypeChar};

/// A C-order `.npy` file: its shape and its values converted to f32.
///
/// Reads the dtypes the goldens use: `<f4` (sampler goldens, motion fixtures), `<f2` (the
/// librosa references, stored as float16 to stay small) and `|i1` (recorded noise, stored as
/// int8 and scaled by the caller). Values are in file order (row-major).
///
/// # Panics
/// If the file cannot be read, is not `.npy`, is Fortran-ordered or has another dtype.
pub fn read_npy(path: &Path) -> (Vec<usize>, Vec<f32>) {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let file = NpyFile::new(&bytes[..]).unwrap_or_else(|e| panic!("{} is not .npy: {e}", path.display()));
    assert_eq!(file.order(), Order::C, "{}: not C order", path.display());
    let shape = file.shape().iter().map(|&n| usize::try_from(n).expect("shape fits usize")).collect();
    let dtype = file.dtype();
    let kind = match &dtype {
        DType::Plain(type_str) => Some((type_str.type_char(), type_str.size_field())),
        _ => None,
    };
    let values = match kind {
        Some((TypeChar::Float, 4)) => file.into_vec::<f32>(),
        Some((TypeChar::Float, 2)) => {
            file.into_vec::<npyz::half::f16>().map(|v| v.into_iter().map(npyz::half::f16::to_f32).collect())
        }
        Some((TypeChar::Int, 1)) => file.into_vec::<i8>().map(|v| v.into_iter().map(f32::from).collect()),
        _ => panic!("{}: unsupported dtype {}", path.display(), dtype.descr()),
    };
    let values = values.unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    (shape, values)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fixtures;

    #[test]
    fn reads_the_three_dtypes_of_the_goldens() {
        // `<f4`: CMU take 12, 300 frames of the 524-value duet representation.
        let (shape, motion) = read_npy(&fixtures().join("motion/take12_10s.npy"));
        assert_eq!(shape, [300, 524]);
        assert_eq!(motion.len(), 300 * 524);
        assert!(motion.iter().all(|v| v.is_finite()) && motion.iter().any(|&v| v != 0.0));
        // `|i1`: int8 noise, integral values in −128…127, not all equal.
        let (shape, noise) = read_npy(&fixtures().join("golden/single_window/noise_i8.npy"));
        assert_eq!(shape, [1, 150, 524]);
        assert!(noise.iter().all(|v| v.fract() == 0.0 && (-128.0..=127.0).contains(v)));
        assert!(noise.iter().any(|&v| v != noise[0]));
        // `<f2`: librosa's mel dB, 80 bands; a float16 has at most 11 significant bits.
        let dir = fixtures().join("audio/librosa/short_6s_22k_mono_chromium-bsu_music-game");
        let (shape, mel) = read_npy(&dir.join("mel.npy"));
        assert_eq!(shape, [66, 80]);
        assert!(mel.iter().all(|v| v.is_finite() && (-100.0..=100.0).contains(v)), "not dB");
        assert!(mel.iter().all(|&v| npyz::half::f16::from_f32(v).to_f32() == v));
        let (shape, onset) = read_npy(&dir.join("onset_env.npy"));
        assert_eq!((shape, onset.len()), (vec![196], 196));
    }
}
