//! The crate's only concurrency: a computation split in two, one half on the calling thread and the
//! other on one scoped helper thread.
//!
//! Features run on the server's worker threads (and in the `duodance features` CLI). Each call
//! adds at most one short-lived thread, never a pool, so `W` concurrent generations use at most
//! `2·W` threads for their features, and only while a stage runs (a few milliseconds each). Splits
//! are by frames, and every frame is computed exactly as a single thread would: results are
//! bit-identical to a sequential run.

/// Runs `a` on a helper thread and `b` on this one; returns both results. A panic in either is
/// propagated to the caller.
pub(crate) fn join<A, B>(a: impl FnOnce() -> A + Send, b: impl FnOnce() -> B) -> (A, B)
where
    A: Send,
{
    std::thread::scope(|scope| {
        let helper = scope.spawn(a);
        let b = b();
        let a = helper.join().unwrap_or_else(|panic| std::panic::resume_unwind(panic));
        (a, b)
    })
}

/// Calls `work(first_row, rows)` on the two halves of `data`, rows of `row_len` values each
/// (`data.len()` is a multiple of `row_len`), the first half on the helper thread.
pub(crate) fn for_two_halves<T: Send>(data: &mut [T], row_len: usize, work: impl Fn(usize, &mut [T]) + Sync) {
    let rows = data.len() / row_len.max(1);
    let middle = rows / 2;
    let (first, second) = data.split_at_mut(middle * row_len);
    let work = &work;
    join(|| work(0, first), || work(middle, second));
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn both_halves_are_processed_with_their_row_offsets() {
        for rows in [0usize, 1, 2, 7] {
            let mut data = vec![0usize; rows * 3];
            for_two_halves(&mut data, 3, |first_row, part| {
                for (i, value) in part.iter_mut().enumerate() {
                    *value = first_row * 3 + i;
                }
            });
            assert_eq!(data, (0..rows * 3).collect::<Vec<_>>(), "{rows} rows");
        }
    }

    #[test]
    fn a_panic_on_the_helper_reaches_the_caller() {
        let result = std::panic::catch_unwind(|| join(|| panic!("helper"), || 1));
        assert!(result.is_err());
    }
}
