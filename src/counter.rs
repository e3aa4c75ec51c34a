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
    // At most one histogram per worker: rayon does not split the task range below an even
    // share, so large histograms are allocated, zeroed and summed `threads` times, not once per
    // split (tasks cost the same, so the static shares balance).
    let share = tasks.div_ceil(rayon::current_num_threads().max(1) as u64).max(1) as usize;
    (0..tasks as usize)
        .into_par_iter()
        .with_min_len(share)
        .fold(
            || vec![C::default(); bins],
            |mut hist, t| {
                work(t as u64, &mut hist);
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

/// Splits `0..weights.len()` into at most about `parts` contiguous ranges of near-equal weight
/// sums.
pub fn balanced_ranges(weights: &[usize], parts: usize) -> Vec<std::ops::Range<usize>> {
    let total: usize = weights.iter().sum();
    let per = total.div_ceil(parts.max(1)).max(1);
    let mut out = Vec::new();
    let (mut start, mut acc) = (0, 0);
    for (i, w) in weights.iter().enumerate() {
        acc += w;
        if acc >= per {
            out.push(start..i + 1);
            start = i + 1;
            acc = 0;
        }
    }
    if start < weights.len() {
        out.push(start..weights.len());
    }
    out
}

/// Runs `work(range, out)` for every range across the rayon pool, each with its own zeroed
/// `f64` array of `len` values, and sums the arrays in range order (so the result depends only
/// on the ranges, not on the scheduling).
pub fn sum_parts(
    ranges: Vec<std::ops::Range<usize>>,
    len: usize,
    work: impl Fn(std::ops::Range<usize>, &mut [f64]) + Sync,
) -> Vec<f64> {
    let parts: Vec<Vec<f64>> = ranges
        .into_par_iter()
        .map(|r| {
            let mut out = vec![0.0; len];
            work(r, &mut out);
            out
        })
        .collect();
    let mut it = parts.into_iter();
    let mut total = it.next().unwrap_or_else(|| vec![0.0; len]);
    for p in it {
        total.iter_mut().zip(&p).for_each(|(a, b)| *a += b);
    }
    total
}
