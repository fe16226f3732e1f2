//! Comparison metrics of the parity tests.

/// `max |got − want| / max |want|`, the parity metric of `tests/fixtures/golden/README.md`
/// (computed in f64).
///
/// # Panics
/// If the slices differ in length.
pub fn relative_error(got: &[f32], want: &[f32]) -> f64 {
    assert_eq!(got.len(), want.len(), "length mismatch");
    let max_diff = got.iter().zip(want).map(|(a, b)| (f64::from(*a) - f64::from(*b)).abs()).fold(0.0, f64::max);
    let max_want = want.iter().map(|v| f64::from(*v).abs()).fold(0.0, f64::max);
    max_diff / max_want
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn relative_error_is_the_largest_difference_over_the_largest_reference() {
        assert_eq!(relative_error(&[1.0, -2.0], &[1.0, -2.0]), 0.0);
        assert_eq!(relative_error(&[1.5, -4.0], &[1.0, -4.0]), 0.125);
    }
}
