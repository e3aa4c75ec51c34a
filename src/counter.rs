//! Exact integer histograms filled in parallel: each worker counts into its own array, the
//! arrays are summed at the end, so counts are exact whatever the number of threads.

use rayon::prelude::*;

/// An integer counter of a per-worker histogram (`u32` while no worker can overflow it).
pub trait Counter: Copy + Send + Sync + Default + Into<u64> {
    /// Adds `n`.
    fn add(&mut self, n: u64);
}

impl Counter for u32 {
    #[inline(always)]
    fn add(&mut self, n: u64) {
        *self += n as u32;
    }
}

impl Counter for u64 {
    #[inline(always)]
    fn add(&mut self, n: u64) {
        *self += n;
    }
}

/// Runs `work(task, hist)` for `task in 0..tasks` across the rayon pool, each worker with its
/// own zeroed histogram of `bins` counters, and returns the exact sum of all of them.
///
/// The caller picks `C = u32` only when the total count stays below 2^32.
pub fn parallel_counts<C: Counter, F>(tasks: u64, bins: usize, work: F) -> Vec<u64>
where
    F: Fn(u64, &mut [C]) + Sync,
{
    (0..tasks)
        .into_par_iter()
        .fold(
            || vec![C::default(); bins],
            |mut hist, t| {
                work(t, &mut hist);
                hist
            },
        )
        .map(|h| h.into_iter().map(Into::into).collect::<Vec<u64>>())
        .reduce(
            || vec![0u64; bins],
            |mut a, b| {
                a.iter_mut().zip(&b).for_each(|(x, y)| *x += y);
                a
            },
        )
}
