//! Exact brute-force enumeration of every end frame into an SE(2) histogram.
//!
//! The chain is split into a *prefix* (base side) and a *leaf block* (the last modules, at most
//! [`LEAF_BLOCK`] frames). Both are enumerated with prefix sharing (each level's frames computed
//! once from the level before), then every leaf is one composition `prefix · leaf` and one
//! increment: no frame is ever recomputed. Prefixes are spread over the cores with rayon; each
//! worker bins into its own integer histogram and the histograms are summed at the end, so the
//! counts are exact integers whatever the thread count.

use crate::binning::Binner;
use crate::counter::{Counter, parallel_counts, parallel_counts_scaled};
use crate::error::{Error, Result};
use crate::grid::{Grid, Spacing};
use crate::histogram::Histogram;
use crate::manipulator::Chain;
use crate::progress::{Progress, cancelled, tick};
use crate::se2::Frame;

/// Default limit on the configuration count for exact enumeration: 2^34 ≈ 1.7·10^10 (about
/// 30 s on two cores). Override with [`EnumerateOptions::max_configurations`].
pub const DEFAULT_MAX_CONFIGURATIONS: f64 = 17_179_869_184.0;

/// The leaf block holds the largest run of final modules whose frame count is at most this.
pub const LEAF_BLOCK: usize = 1 << 13;

/// Options of [`enumerate`].
#[derive(Debug, Clone, Copy)]
pub struct EnumerateOptions<'a> {
    /// Refuse chains with more configurations than this.
    pub max_configurations: f64,
    /// Refuse grids whose arrays would exceed this many bytes.
    pub memory_limit: u64,
    /// Advanced by the number of frames binned.
    pub progress: Option<&'a Progress>,
}

impl Default for EnumerateOptions<'_> {
    fn default() -> Self {
        EnumerateOptions {
            max_configurations: DEFAULT_MAX_CONFIGURATIONS,
            memory_limit: crate::grid::DEFAULT_MEMORY_LIMIT,
            progress: None,
        }
    }
}

/// Checks the configuration count against a limit.
///
/// # Errors
/// [`Error::TooManyConfigurations`], suggesting the other methods.
pub fn check_enumerable(chain: &Chain, limit: f64) -> Result<()> {
    let n = chain.configurations();
    if n.as_f64() > limit {
        return Err(Error::TooManyConfigurations { configurations: n.to_string(), limit });
    }
    Ok(())
}

/// Splits a chain into (prefix, leaf block) with the leaf block as large as allowed.
fn split_point(chain: &Chain) -> usize {
    let mut size = 1usize;
    let mut split = chain.len();
    while split > 0 {
        let s = size.saturating_mul(chain.modules[split - 1].len());
        if s > LEAF_BLOCK && split < chain.len() {
            break;
        }
        size = s;
        split -= 1;
    }
    split
}

/// Reorders frames by a fixed pseudo-random permutation. Neighbouring states land in the same
/// bin; spreading them apart keeps consecutive increments from waiting on each other's stores.
fn scatter_order(frames: &mut [Frame]) {
    let mut state = 0x2545_F491_4F6C_DD1Du64;
    for i in (1..frames.len()).rev() {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        frames.swap(i, (state % (i as u64 + 1)) as usize);
    }
}

/// Leaf frames stored as arrays (x, y, θ) for the inner loop.
struct Leaves {
    x: Vec<f64>,
    y: Vec<f64>,
    t: Vec<f64>,
}

/// Exact histogram of every end frame of `chain` on [`Chain::grid`]`(spacing)`, with
/// exact integer counts kept in [`Histogram::counts`].
///
/// # Errors
/// [`Error::TooManyConfigurations`] past `opts.max_configurations`, [`Error::TooMuchMemory`]
/// when the per-thread histograms would not fit in `opts.memory_limit`.
pub fn enumerate(chain: &Chain, spacing: Spacing, opts: &EnumerateOptions) -> Result<Histogram> {
    check_enumerable(chain, opts.max_configurations)?;
    let grid = chain.grid(spacing)?;
    let threads = rayon::current_num_threads() as u64;
    // Per-thread u32 or u64 counters plus the f64 result (8 bytes a bin each at most).
    grid.check_memory(threads + 2, opts.memory_limit, "exact enumeration")?;
    let counts = enumerate_counts(chain, &grid, opts.progress);
    if cancelled(opts.progress) {
        return Err(Error::Cancelled);
    }
    Ok(Histogram::from_counts(grid, counts))
}

/// Exact enumeration as a convolution segment: the values are `count / N` (summing to one, `N`
/// the configuration count), the scale `ln(N / ΔV)` is in the log factor, and no integer
/// counts are kept. The same density as [`crate::convolution::normalised`]`(`[`enumerate`]`)`
/// to rounding, without the `u64` count array and its `f64` copy: a segment on a refined grid
/// can have 10^7 bins, and those arrays were a fifth of a refined convolution's time.
///
/// A segment with far fewer frames than bins ([`SPARSE_FRAMES_PER_BIN`]) has its frames' bins
/// listed and added into the values directly, with no per-worker count arrays at all.
///
/// ```
/// use wsdensity::enumerate::{EnumerateOptions, enumerate, enumerate_normalised};
/// use wsdensity::grid::Spacing;
/// use wsdensity::manipulator::{Chain, Module, linspace};
///
/// let l = linspace(3, 0.15, 0.25);
/// let chain = Chain::repeat(Module::truss("vgt", 0.2, &l, &l, &l, false).unwrap(), 2);
/// let spacing = Spacing { dx: 0.05, dy: 0.05, angles: 36 };
/// let opts = EnumerateOptions::default();
/// let (n, e) = (enumerate_normalised(&chain, spacing, &opts).unwrap(), enumerate(&chain, spacing, &opts).unwrap());
/// assert!((n.values.sum() - 1.0).abs() < 1e-12);
/// assert!((n.log_mass() - e.log_mass()).abs() < 1e-12);
/// ```
///
/// # Errors
/// As [`enumerate`].
///
/// # Panics
/// Never: one value is made for every bin of the grid (the `expect` restates that).
pub fn enumerate_normalised(chain: &Chain, spacing: Spacing, opts: &EnumerateOptions) -> Result<Histogram> {
    check_enumerable(chain, opts.max_configurations)?;
    let grid = chain.grid(spacing)?;
    let threads = rayon::current_num_threads() as u64;
    grid.check_memory(threads + 2, opts.memory_limit, "exact enumeration")?;
    let (prefixes, leaves) = blocks(chain);
    let total = prefixes.len() as f64 * leaves.x.len() as f64;
    let binner = Binner::new(&grid);
    if let Some(p) = opts.progress {
        p.start(total as u64);
    }
    let scale = 1.0 / total;
    let values = if total * SPARSE_FRAMES_PER_BIN <= grid.len() as f64 {
        let mut values = crate::zeroed::written_zeros(grid.len(), 0.0);
        let mut idx = vec![0u32; leaves.x.len()];
        for p in &prefixes {
            leaf_indices_dispatch(p, &leaves, &binner, &mut idx);
            for &k in &idx {
                values[k as usize] += scale;
            }
        }
        tick(opts.progress, total as u64);
        values
    } else if total < u32::MAX as f64 {
        bin_all_scaled::<u32>(&prefixes, &leaves, &binner, grid.len(), scale, opts.progress)
    } else {
        bin_all_scaled::<u64>(&prefixes, &leaves, &binner, grid.len(), scale, opts.progress)
    };
    if cancelled(opts.progress) {
        return Err(Error::Cancelled);
    }
    let values = ndarray::Array3::from_shape_vec(grid.shape(), values).expect("one value a bin");
    Ok(Histogram { grid, values, log_factor: (total / grid.bin_volume()).ln(), counts: None })
}

/// [`enumerate_normalised`] adds frames one by one into the values, without count arrays, when
/// the segment has at most this many frames a bin (its frames are then few enough that the
/// single pass costs less than zeroing and summing a count array per worker).
pub const SPARSE_FRAMES_PER_BIN: f64 = 0.25;

/// The prefixes and the (scattered) leaf block of `chain`, as [`enumerate_counts`] bins them.
fn blocks(chain: &Chain) -> (Vec<Frame>, Leaves) {
    let split = split_point(chain);
    let prefixes = chain.slice(0..split).frames();
    let mut leaf_frames = chain.slice(split..chain.len()).frames();
    scatter_order(&mut leaf_frames);
    let leaves = Leaves {
        x: leaf_frames.iter().map(|f| f.x).collect(),
        y: leaf_frames.iter().map(|f| f.y).collect(),
        t: leaf_frames.iter().map(|f| f.theta).collect(),
    };
    (prefixes, leaves)
}

/// Exact counts of every end frame of `chain` on `grid` (which must hold every frame; frames
/// outside are clamped to the border bins).
pub fn enumerate_counts(chain: &Chain, grid: &Grid, progress: Option<&Progress>) -> Vec<u64> {
    let (prefixes, leaves) = blocks(chain);
    let binner = Binner::new(grid);
    let total = prefixes.len() as u64 * leaves.x.len() as u64;
    if let Some(p) = progress {
        p.start(total);
    }
    // u32 counters suffice while no worker can see 2^32 frames.
    if total < u32::MAX as u64 {
        bin_all::<u32>(&prefixes, &leaves, &binner, grid.len(), progress)
    } else {
        bin_all::<u64>(&prefixes, &leaves, &binner, grid.len(), progress)
    }
}

/// Calls `f` with every end frame of `chain`, in chunks of about `chunk` frames (prefix
/// sharing as in [`enumerate`]; each frame is one composition). For exact computations over all
/// frames that do not bin them, such as fitting a series.
pub fn for_each_frame_chunk(chain: &Chain, chunk: usize, progress: Option<&Progress>, mut f: impl FnMut(&[Frame])) {
    let split = split_point(chain);
    let prefixes = chain.slice(0..split).frames();
    let leaves = chain.slice(split..chain.len()).frames();
    if let Some(p) = progress {
        p.start(prefixes.len() as u64 * leaves.len() as u64);
    }
    let per = (chunk / leaves.len()).max(1);
    let mut buf = Vec::with_capacity(per * leaves.len());
    for part in prefixes.chunks(per) {
        if cancelled(progress) {
            return;
        }
        buf.clear();
        for p in part {
            buf.extend(leaves.iter().map(|l| p.compose(l)));
        }
        f(&buf);
        tick(progress, buf.len() as u64);
    }
}

fn bin_all<C: Counter>(
    prefixes: &[Frame],
    leaves: &Leaves,
    binner: &Binner,
    bins: usize,
    progress: Option<&Progress>,
) -> Vec<u64> {
    let (tasks, chunk) = tasks(prefixes.len(), leaves.x.len());
    parallel_counts::<C, _>(tasks, bins, |task, hist: &mut [C]| {
        bin_task(task, chunk, prefixes, leaves, binner, progress, hist)
    })
}

/// [`bin_all`] as densities `scale · count` ([`parallel_counts_scaled`]).
fn bin_all_scaled<C: Counter>(
    prefixes: &[Frame],
    leaves: &Leaves,
    binner: &Binner,
    bins: usize,
    scale: f64,
    progress: Option<&Progress>,
) -> Vec<f64> {
    let (tasks, chunk) = tasks(prefixes.len(), leaves.x.len());
    parallel_counts_scaled::<C, _>(tasks, bins, scale, |task, hist: &mut [C]| {
        bin_task(task, chunk, prefixes, leaves, binner, progress, hist)
    })
}

/// The tasks of [`bin_all`] and the prefixes in each: enough to balance two or more cores, each
/// at least ~1M frames.
fn tasks(prefixes: usize, leaves: usize) -> (u64, usize) {
    let chunk = (1usize << 20).div_ceil(leaves).max(1);
    (prefixes.div_ceil(chunk) as u64, chunk)
}

/// Bins the frames of task `task` (prefixes `task·chunk ..`, every leaf) into `hist`.
fn bin_task<C: Counter>(
    task: u64,
    chunk: usize,
    prefixes: &[Frame],
    leaves: &Leaves,
    binner: &Binner,
    progress: Option<&Progress>,
    hist: &mut [C],
) {
    if cancelled(progress) {
        return;
    }
    let n_leaf = leaves.x.len();
    let start = task as usize * chunk;
    let part = &prefixes[start..(start + chunk).min(prefixes.len())];
    let mut idx = vec![0u32; n_leaf];
    for p in part {
        leaf_indices_dispatch(p, leaves, binner, &mut idx);
        for &k in &idx {
            hist[k as usize].add(1);
        }
    }
    tick(progress, (part.len() * n_leaf) as u64);
}

/// [`leaf_indices`] compiled for AVX2 where the processor has it (same arithmetic, no FMA
/// contraction, so both paths give identical bins).
fn leaf_indices_dispatch(p: &Frame, leaves: &Leaves, binner: &Binner, idx: &mut [u32]) {
    #[cfg(target_arch = "x86_64")]
    if std::is_x86_feature_detected!("avx2") {
        // SAFETY: AVX2 was just detected on this processor.
        return unsafe { leaf_indices_avx2(p, leaves, binner, idx) };
    }
    leaf_indices(p, leaves, binner, idx)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn leaf_indices_avx2(p: &Frame, leaves: &Leaves, binner: &Binner, idx: &mut [u32]) {
    leaf_indices(p, leaves, binner, idx)
}

/// Bin indices of `p · leaf` for every leaf (a separate loop so it vectorises).
#[inline(always)]
fn leaf_indices(p: &Frame, leaves: &Leaves, binner: &Binner, idx: &mut [u32]) {
    let (px, py, c, s, pt) = (p.x, p.y, p.c, p.s, p.theta);
    for (((k, &u), &v), &t) in idx.iter_mut().zip(&leaves.x).zip(&leaves.y).zip(&leaves.t) {
        let x = px + c * u - s * v;
        let y = py + s * u + c * v;
        *k = binner.index_near(x, y, pt + t) as u32;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::manipulator::{Module, linspace};
    use std::sync::Arc;

    fn paper_module(states: usize) -> Module {
        let l = linspace(states, 0.15, 0.25);
        Module::truss("vgt", 0.2, &l, &l, &l, false).unwrap()
    }

    /// Reference: bin every frame of `Chain::frames` with `Grid::locate`.
    fn reference(chain: &Chain, grid: &Grid) -> Vec<u64> {
        let mut c = vec![0u64; grid.len()];
        for f in chain.frames() {
            c[grid.locate(f.x, f.y, f.theta).expect("frame inside the grid")] += 1;
        }
        c
    }

    /// Both paths of [`enumerate_normalised`] (frames listed one by one for a sparse segment,
    /// per-worker counts for a dense one) give `normalised(enumerate(..))` bin for bin.
    #[test]
    fn normalised_enumeration_matches_enumeration_on_both_paths() {
        let r = Module::revolute("r", 0.13, &linspace(7, -1.2, 1.2)).unwrap();
        let chain = Chain::new(vec![Arc::new(paper_module(3)), Arc::new(r), Arc::new(paper_module(4))]);
        // 27 · 7 · 64 = 12096 frames: on the fine grid far fewer than bins, on the coarse more.
        for (spacing, sparse) in
            [(Spacing { dx: 0.01, dy: 0.01, angles: 72 }, true), (Spacing { dx: 0.2, dy: 0.2, angles: 8 }, false)]
        {
            let opts = EnumerateOptions::default();
            let n = enumerate_normalised(&chain, spacing, &opts).unwrap();
            let e = crate::convolution::normalised(&enumerate(&chain, spacing, &opts).unwrap());
            let frames = chain.configurations().as_f64();
            assert_eq!(frames * SPARSE_FRAMES_PER_BIN <= n.grid.len() as f64, sparse, "{spacing:?}");
            assert_eq!(n.grid, e.grid);
            assert!(n.counts.is_none());
            assert!((n.log_factor - e.log_factor).abs() < 1e-12, "{} vs {}", n.log_factor, e.log_factor);
            for (a, b) in n.values.iter().zip(&e.values) {
                assert!((a - b).abs() <= 1e-12 * b.abs().max(1.0 / frames), "{a} vs {b}");
            }
        }
    }

    #[test]
    fn matches_direct_binning_and_sums_to_count() {
        let r = Module::revolute("r", 0.13, &linspace(7, -1.2, 1.2)).unwrap();
        let chain = Chain::new(vec![
            Arc::new(paper_module(3)),
            Arc::new(r),
            Arc::new(paper_module(4)),
            Arc::new(paper_module(2)),
        ]);
        let spacing = Spacing { dx: 0.03, dy: 0.04, angles: 36 };
        let h = enumerate(&chain, spacing, &EnumerateOptions::default()).unwrap();
        let counts = h.counts.as_ref().unwrap();
        assert_eq!(counts.sum() as u128, chain.configurations().exact.unwrap());
        let r = reference(&chain, &h.grid);
        let differing: u64 = counts.iter().zip(&r).map(|(a, b)| a.abs_diff(*b)).sum();
        // Identical up to frames within rounding of a bin edge (none expected here).
        assert!(differing <= 2, "{differing} frames binned differently");
        // The padding bins are empty: the exact bounds hold every frame.
        let g = h.grid;
        for i in 0..g.nx {
            for j in 0..g.ny {
                if i == 0 || j == 0 || i == g.nx - 1 || j == g.ny - 1 {
                    assert!(counts.slice(ndarray::s![i, j, ..]).iter().all(|&c| c == 0));
                }
            }
        }
    }

    #[test]
    fn revolute_chain_closed_form() {
        // Two revolute links with angles {−π/2, 0, π/2}: the end positions are the nine sums
        // of two unit vectors, the angles the sums of the joint angles; bins of width 1 centred
        // on integers hold them exactly.
        let h = std::f64::consts::FRAC_PI_2;
        let m = Module::revolute("r", 1.0, &[-h, 0.0, h]).unwrap();
        let chain = Chain::repeat(m, 2);
        let hist = enumerate(&chain, Spacing { dx: 1.0, dy: 1.0, angles: 4 }, &EnumerateOptions::default()).unwrap();
        let g = hist.grid;
        let counts = hist.counts.unwrap();
        let at = |x: i64, y: i64, k: usize| counts[[(x - g.i0) as usize, (y - g.j0) as usize, k]];
        // φ1 = 0: (0,1,0)·(H(φ2)) = (−sin φ2, 1 + cos φ2, φ2).
        assert_eq!(at(0, 2, 0), 1); // (0,0)
        assert_eq!(at(1, 1, 3), 1); // φ = (0, −π/2) → (1, 1, −π/2) → k = 3
        assert_eq!(at(-1, 1, 1), 1); // (0, π/2)
        // φ1 = π/2: (−1, 0, π/2)·(−sin φ2, cos φ2, φ2) = (−1 − cos φ2, −sin φ2, π/2 + φ2).
        assert_eq!(at(-2, 0, 1), 1); // (π/2, 0)
        assert_eq!(at(-1, 1, 0), 1); // (π/2, −π/2) → (−1, 1, 0)
        assert_eq!(at(-1, -1, 2), 1); // (π/2, π/2) → (−1, −1, π) → k = 2
        // φ1 = −π/2: (1, 0, −π/2)·(...) = (1 + cos φ2, sin φ2, −π/2 + φ2).
        assert_eq!(at(2, 0, 3), 1);
        assert_eq!(at(1, -1, 2), 1); // (−π/2, −π/2) → (1, −1, −π) → k = 2
        assert_eq!(at(1, 1, 0), 1);
        assert_eq!(counts.sum(), 9);
    }

    #[test]
    fn refuses_too_many() {
        let chain = Chain::repeat(paper_module(4), 8);
        let e = enumerate(&chain, Spacing::default(), &EnumerateOptions::default()).unwrap_err().to_string();
        assert!(e.contains("sample") && e.contains("281474976710656"), "{e}");
    }

    #[test]
    fn split_point_takes_the_largest_leaf_block_that_fits() {
        // 64² = 4096 ≤ LEAF_BLOCK = 8192 < 64³: the paper's arm ends in a two-module leaf block.
        let paper = Chain::repeat(paper_module(4), 8);
        assert_eq!(split_point(&paper), 6);
        // 8·27·8 = 1728 frames: the whole chain is the leaf block, the prefix empty.
        let small = Chain::new(vec![Arc::new(paper_module(2)), Arc::new(paper_module(3)), Arc::new(paper_module(2))]);
        assert_eq!(split_point(&small), 0);
        // "At most": 2·4096 = LEAF_BLOCK exactly fits, 3·2·4096 does not.
        let rev = |n: usize| Arc::new(Module::revolute("r", 0.1, &linspace(n, -1.0, 1.0)).unwrap());
        assert_eq!(split_point(&Chain::new(vec![rev(3), rev(2), rev(4096)])), 1);
        // A last module larger than LEAF_BLOCK still forms the leaf block alone.
        let big = Module::revolute("r", 0.1, &linspace(9000, -1.0, 1.0)).unwrap();
        let chain = Chain::new(vec![Arc::new(paper_module(2)), Arc::new(big)]);
        assert_eq!(split_point(&chain), 1);
    }

    #[test]
    fn progress_counts_every_frame() {
        let chain = Chain::new(vec![Arc::new(paper_module(4)), Arc::new(paper_module(4)), Arc::new(paper_module(4))]);
        let n = chain.configurations().exact.unwrap() as u64;
        assert!(split_point(&chain) > 0, "the test needs a prefix");
        let p = Progress::new();
        enumerate(&chain, Spacing::default(), &EnumerateOptions { progress: Some(&p), ..Default::default() }).unwrap();
        assert_eq!(p.get(), (n, n));
    }

    #[test]
    fn frame_chunks_hold_every_frame_in_chunks_of_about_the_size_asked() {
        let chain = Chain::new(vec![Arc::new(paper_module(4)), Arc::new(paper_module(4)), Arc::new(paper_module(4))]);
        let all = chain.frames();
        let leaves = chain.slice(split_point(&chain)..chain.len()).configurations().exact.unwrap() as usize;
        let chunk = 10 * leaves + 7;
        let (p, mut got, mut sizes) = (Progress::new(), Vec::new(), Vec::new());
        for_each_frame_chunk(&chain, chunk, Some(&p), |f| {
            sizes.push(f.len());
            got.extend_from_slice(f);
        });
        // The same frames as `Chain::frames`, in the same order (prefix-major).
        assert_eq!(got.len(), all.len());
        for (a, b) in got.iter().zip(&all) {
            assert!(
                (a.x - b.x).abs() < 1e-12
                    && (a.y - b.y).abs() < 1e-12
                    && crate::se2::wrap_angle(a.theta - b.theta).abs() < 1e-12
            );
        }
        // Whole prefixes per chunk, at most `chunk` frames, all but the last full.
        assert!(sizes.iter().all(|&s| s <= chunk && s % leaves == 0), "{sizes:?}");
        assert!(sizes[..sizes.len() - 1].iter().all(|&s| s > chunk - leaves), "{sizes:?}");
        assert_eq!(p.get(), (all.len() as u64, all.len() as u64));
    }

    #[test]
    fn memory_limit_counts_one_array_per_thread_and_two_more() {
        // 1 + 2 grid-sized arrays in a 1-thread pool: exactly that much is allowed, one byte
        // less refused (in a 2-thread pool 2 + 2 = 2·2 would hide a product for the sum).
        let chain = Chain::new(vec![Arc::new(paper_module(2)), Arc::new(paper_module(2))]);
        let spacing = Spacing::default();
        let need = chain.grid(spacing).unwrap().bytes_f64() * 3;
        let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
        let run = |memory_limit| {
            pool.install(|| enumerate(&chain, spacing, &EnumerateOptions { memory_limit, ..Default::default() }))
        };
        assert!(run(need).is_ok());
        assert!(matches!(run(need - 1), Err(Error::TooMuchMemory { .. })));
    }

    #[test]
    fn the_configuration_limit_is_inclusive() {
        let chain = Chain::new(vec![Arc::new(paper_module(2)), Arc::new(paper_module(3))]);
        assert!(check_enumerable(&chain, 216.0).is_ok());
        assert!(matches!(check_enumerable(&chain, 215.0), Err(Error::TooManyConfigurations { .. })));
    }

    /// A chain of more than 2^20 frames, enumerated in several parallel tasks of prefixes
    /// (2187-frame leaf blocks, 480 prefixes a task, the last task short), bins exactly as
    /// the direct binning of `Chain::frames`. cargo-mutants: every task starting at the first
    /// prefix (`task / chunk`) passed every earlier test: only single-task chains were compared
    /// with the reference, and the paper's arm splits evenly, so its count stays right.
    #[test]
    fn many_task_enumeration_matches_direct_binning() {
        let r = Module::revolute("r", 0.13, &linspace(3, -1.2, 1.2)).unwrap();
        let m = Arc::new(paper_module(3));
        let chain = Chain::new(vec![m.clone(), m.clone(), m.clone(), m, Arc::new(r)]);
        assert_eq!(split_point(&chain), 2, "two prefix modules, 2187-frame leaf blocks");
        let h = enumerate(&chain, Spacing { dx: 0.05, dy: 0.05, angles: 36 }, &EnumerateOptions::default()).unwrap();
        let counts = h.counts.as_ref().unwrap();
        assert_eq!(counts.sum(), 27u64.pow(4) * 3);
        let r = reference(&chain, &h.grid);
        // Frames within rounding of a bin edge may land on either side (measured: 4, two
        // frames of 1594323 moved); a wrong split moves hundreds of thousands.
        let differing: u64 = counts.iter().zip(&r).map(|(a, b)| a.abs_diff(*b)).sum();
        assert!(differing <= 10, "{differing} frames binned differently");
    }

    #[test]
    fn paper_half_exact() {
        let chain = Chain::repeat(paper_module(4), 4);
        let h = enumerate(&chain, Spacing::default(), &EnumerateOptions::default()).unwrap();
        let counts = h.counts.as_ref().unwrap();
        assert_eq!(counts.sum(), 16_777_216);
        assert!((h.mass() - 16_777_216.0).abs() < 1e-6);
        // The xy bounds hold every frame: borders empty.
        let g = h.grid;
        let xy = counts.sum_axis(ndarray::Axis(2));
        assert_eq!(xy.row(0).sum() + xy.row(g.nx - 1).sum() + xy.column(0).sum() + xy.column(g.ny - 1).sum(), 0);
    }
}
