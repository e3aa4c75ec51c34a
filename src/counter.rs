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
    sum_counts(&worker_counts(tasks, bins, work), bins, |c| c)
}

/// [`parallel_counts`] scaled: `scale · count` of every bin as `f64` (the density of the
/// counts), without the intermediate `u64` array (for the segments of a convolution, whose
/// exact counts are not kept).
pub fn parallel_counts_scaled<C: Counter, F>(tasks: u64, bins: usize, scale: f64, work: F) -> Vec<f64>
where
    F: Fn(u64, &mut [C]) + Sync,
{
    sum_counts(&worker_counts(tasks, bins, work), bins, |c| c as f64 * scale)
}

/// The per-worker histograms of [`parallel_counts`], at most one a worker: rayon does not split
/// the task range below an even share, so large histograms are allocated and zeroed `threads`
/// times, not once per split (tasks cost the same, so the static shares balance).
fn worker_counts<C: Counter, F>(tasks: u64, bins: usize, work: F) -> Vec<Vec<C>>
where
    F: Fn(u64, &mut [C]) + Sync,
{
    let share = tasks.div_ceil(rayon::current_num_threads().max(1) as u64).max(1) as usize;
    (0..tasks as usize)
        .into_par_iter()
        .with_min_len(share)
        .fold(
            || crate::zeroed::written_zeros(bins, C::default()),
            |mut hist, t| {
                work(t as u64, &mut hist);
                hist
            },
        )
        .collect()
}

/// `f(Σ_w parts[w][k])` for every bin `k < bins`, in parallel over blocks of bins, into one
/// fresh array (the sum of each bin is exact in `u64` before `f`; no parts: every bin `f(0)`).
fn sum_counts<C: Counter, T: Send + Copy>(parts: &[Vec<C>], bins: usize, f: impl Fn(u64) -> T + Sync) -> Vec<T> {
    let mut out = vec![f(0); bins];
    const BLOCK: usize = 1 << 14;
    out.par_chunks_mut(BLOCK).enumerate().for_each(|(b, chunk)| {
        let base = b * BLOCK;
        for (k, o) in chunk.iter_mut().enumerate() {
            *o = f(parts.iter().map(|p| p[base + k].into()).sum());
        }
    });
    out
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
            let mut out = crate::zeroed::written_zeros(len, 0.0);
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
