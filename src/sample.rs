//! Monte Carlo sampling of uniformly random configurations into an SE(2) histogram.
//!
//! The chain is cut into *pieces* of consecutive modules, each with at most [`PIECE_MAX`]
//! frames, and every piece's frames are tabulated once (a half-chain table generalised so
//! each table stays in cache). A sample draws one frame from each table, uniformly and
//! independently — which is exactly a uniform configuration of the whole chain — and composes
//! them: for two pieces a sample costs one composition. Indices are drawn by Lemire's
//! multiply-shift from 64 random bits (bias below `n/2^64`).
//!
//! Reproducible: samples are drawn in fixed blocks of [`BLOCK`], block `b` from a
//! xoshiro256++ generator seeded with `seed` and `b`, so the result depends on the seed and the
//! sample count only, not on the number of threads.
//!
//! The density is scaled to the true configuration count: a bin's value is
//! `count · (configurations / samples) / bin volume`.

use crate::binning::Binner;
use crate::counter::Counter;
use crate::error::{Error, Result};
use crate::grid::Spacing;
use crate::histogram::Histogram;
use crate::manipulator::Chain;
use crate::progress::{Progress, cancelled, tick};
use crate::se2::Frame;
use ndarray::{Array3, Axis};
use rand::{Rng, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;
use std::f64::consts::PI;

/// Largest frame table of one piece (2^15 frames, 1.3 MB: fits a core's L2 cache).
pub const PIECE_MAX: usize = 1 << 15;

/// Samples drawn from one generator.
pub const BLOCK: u64 = 1 << 20;

/// Options of [`sample`].
#[derive(Debug, Clone, Copy)]
pub struct SampleOptions<'a> {
    /// Number of random configurations.
    pub samples: u64,
    /// Seed of the generator.
    pub seed: u64,
    /// Refuse grids whose arrays would exceed this many bytes.
    pub memory_limit: u64,
    /// Advanced by the number of samples drawn.
    pub progress: Option<&'a Progress>,
}

impl Default for SampleOptions<'_> {
    fn default() -> Self {
        SampleOptions { samples: 10_000_000, seed: 0, memory_limit: crate::grid::DEFAULT_MEMORY_LIMIT, progress: None }
    }
}

/// A Monte Carlo estimate and its expected error.
#[derive(Debug, Clone)]
pub struct Sampled {
    /// The density estimate (scaled to the configuration count).
    pub histogram: Histogram,
    /// Samples drawn.
    pub samples: u64,
    /// Expected relative L1 error (3-D) from sampling noise: `Σ_b sqrt(2 n_b / π) / N`, the
    /// mean absolute deviation of Poisson counts `n_b` summed over bins, over `N` samples.
    pub noise_l1: f64,
    /// The same for the xy-marginal (counts summed over θ first).
    pub noise_l1_xy: f64,
}

/// Expected relative L1 error of counts from sampling noise (see [`Sampled::noise_l1`]).
pub fn expected_noise_l1<'a>(counts: impl IntoIterator<Item = &'a u64>, samples: u64) -> f64 {
    let s: f64 = counts.into_iter().map(|&n| (2.0 * n as f64 / PI).sqrt()).sum();
    s / samples as f64
}

/// One piece's frames for the hot loop: positions and rotations in 32-byte aligned entries (one
/// per half cache line, so a random lookup touches one line) and the angles apart.
struct Table {
    e: Vec<Entry>,
    t: Vec<f64>,
}

/// `(x, y, cos θ, sin θ)` of one frame.
#[derive(Debug, Clone, Copy)]
#[repr(C, align(32))]
struct Entry {
    x: f64,
    y: f64,
    c: f64,
    s: f64,
}

impl Table {
    fn new(frames: &[Frame]) -> Table {
        Table {
            e: frames.iter().map(|f| Entry { x: f.x, y: f.y, c: f.c, s: f.s }).collect(),
            t: frames.iter().map(|f| f.theta).collect(),
        }
    }

    fn len(&self) -> usize {
        self.t.len()
    }
}

/// Cuts a chain into pieces of at most [`PIECE_MAX`] frames each (a single module with more
/// states forms a piece alone).
fn pieces(chain: &Chain) -> Vec<Table> {
    let mut out = Vec::new();
    let mut start = 0;
    while start < chain.len() {
        let mut end = start + 1;
        let mut size = chain.modules[start].len();
        while end < chain.len() && size.saturating_mul(chain.modules[end].len()) <= PIECE_MAX {
            size *= chain.modules[end].len();
            end += 1;
        }
        out.push(Table::new(&chain.slice(start..end).frames()));
        start = end;
    }
    out
}

/// A uniform index below `n` from 32 random bits by multiply-shift: exact when `n` is a power
/// of two, otherwise each index's probability is off by less than `n/2^32` relative
/// (below 10^-5 for the largest piece), far under any sampling noise.
#[inline(always)]
fn index32(r: u32, n: usize) -> usize {
    ((r as u64 * n as u64) >> 32) as usize
}

/// Random bits one index into a table of `n` frames consumes: `log2 n` when `n` is a power of
/// two (the index is those bits, exactly uniform), else 32 (multiply-shift, [`index32`]).
fn index_bits(n: usize) -> u32 {
    if n.is_power_of_two() { n.trailing_zeros() } else { 32 }
}

/// Fills `idx[p][..m]` with uniform indices into `tables[p]`, consuming the generator's 64-bit
/// words bit by bit (a word serves several power-of-two tables: the paper's four 4096-frame
/// pieces take 48 bits a sample).
#[inline(always)]
fn draw_indices(rng: &mut Xoshiro256PlusPlus, widths: &[u32], tables: &[Table], idx: &mut [[usize; BATCH]], m: usize) {
    let total: u32 = widths.iter().sum();
    if total <= 64 && tables.iter().all(|t| t.len().is_power_of_two()) {
        // Common case: one word a sample holds every index; fields split off in vector loops.
        let mut words = [0u64; BATCH];
        for w in &mut words[..m] {
            *w = rng.next_u64();
        }
        let mut shift = 0;
        for (p, &w) in widths.iter().enumerate() {
            let mask = (1u64 << w) - 1;
            for (slot, &word) in idx[p][..m].iter_mut().zip(&words[..m]) {
                *slot = ((word >> shift) & mask) as usize;
            }
            shift += w;
        }
        return;
    }
    let (mut word, mut avail) = (0u64, 0u32);
    #[allow(clippy::needless_range_loop)] // sample-major order: each word serves one sample's pieces
    for s in 0..m {
        for (p, (&w, table)) in widths.iter().zip(tables).enumerate() {
            if avail < w {
                word = rng.next_u64();
                avail = 64;
            }
            let bits = if w == 0 { 0 } else { word & (u64::MAX >> (64 - w)) };
            word = if w >= 64 { 0 } else { word >> w };
            avail -= w;
            idx[p][s] = if w == 32 && !table.len().is_power_of_two() {
                index32(bits as u32, table.len())
            } else {
                bits as usize
            };
        }
    }
}

/// Samples are processed in batches of this many: draw all indices, compose, bin, count.
const BATCH: usize = 512;

/// Draws `opts.samples` uniformly random configurations of `chain` and bins their end frames
/// on [`Chain::grid`]`(spacing)`.
///
/// # Errors
/// [`Error::InvalidValue`] for zero samples, [`Error::TooMuchMemory`] past the memory limit,
/// [`Error::GridTooLarge`] as [`Chain::grid`].
///
/// # Panics
/// Never: the count array has the grid's shape by construction.
pub fn sample(chain: &Chain, spacing: Spacing, opts: &SampleOptions) -> Result<Sampled> {
    if opts.samples == 0 {
        return Err(Error::invalid("sample", "samples", "must be at least 1, got 0"));
    }
    let grid = chain.grid(spacing)?;
    let threads = rayon::current_num_threads() as u64;
    grid.check_memory(threads + 2, opts.memory_limit, "Monte Carlo sampling")?;
    let tables = pieces(chain);
    let binner = Binner::new(&grid);
    if let Some(p) = opts.progress {
        p.start(opts.samples);
    }
    let counts = if opts.samples < u32::MAX as u64 {
        sample_counts::<u32>(&tables, &binner, grid.len(), opts)
    } else {
        sample_counts::<u64>(&tables, &binner, grid.len(), opts)
    };
    if cancelled(opts.progress) {
        return Err(Error::Cancelled);
    }
    let counts = Array3::from_shape_vec(grid.shape(), counts).expect("grid shape");
    let noise_l1 = expected_noise_l1(counts.iter(), opts.samples);
    let noise_l1_xy = expected_noise_l1(counts.sum_axis(Axis(2)).iter(), opts.samples);
    let configurations = chain.configurations();
    let direct = configurations.as_f64() / opts.samples as f64 / grid.bin_volume();
    let histogram = if direct.is_finite() && direct < 1e300 {
        Histogram { grid, values: counts.mapv(|c| c as f64 * direct), log_factor: 0.0, counts: None }
    } else {
        let ln_scale = configurations.ln - (opts.samples as f64).ln() - grid.bin_volume().ln();
        Histogram { grid, values: counts.mapv(|c| c as f64), log_factor: ln_scale, counts: None }
    };
    Ok(Sampled { histogram, samples: opts.samples, noise_l1, noise_l1_xy })
}

fn sample_counts<C: Counter>(tables: &[Table], binner: &Binner, bins: usize, opts: &SampleOptions) -> Vec<u64> {
    crate::counter::parallel_counts::<C, _>(opts.samples.div_ceil(BLOCK), bins, |b, hist| {
        if cancelled(opts.progress) {
            return;
        }
        let n = BLOCK.min(opts.samples - b * BLOCK);
        let seed = opts.seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ b.wrapping_mul(0xD1B5_4A32_D192_ED03);
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
        sample_block(&mut rng, tables, binner, n, hist);
        tick(opts.progress, n);
    })
}

/// Positions and angles of a batch of partial frames (structure of arrays, for vector code).
struct Batch {
    x: [f64; BATCH],
    y: [f64; BATCH],
    t: [f64; BATCH],
}

fn sample_block<C: Counter>(rng: &mut Xoshiro256PlusPlus, tables: &[Table], binner: &Binner, n: u64, hist: &mut [C]) {
    let Some((last, rest)) = tables.split_last() else {
        hist[binner.index(0.0, 0.0, 0.0)].add(n);
        return;
    };
    let mut idx = vec![[0usize; BATCH]; tables.len()];
    let widths: Vec<u32> = tables.iter().map(|t| index_bits(t.len())).collect();
    let mut acc = Box::new(Batch { x: [0.0; BATCH], y: [0.0; BATCH], t: [0.0; BATCH] });
    let mut bins = [0usize; BATCH];
    let mut left = n as usize;
    while left > 0 {
        let m = left.min(BATCH);
        left -= m;
        draw_indices(rng, &widths, tables, &mut idx, m);
        // Compose from the distal end: the position of `a · b` needs only a's rotation, which
        // the table holds, so no rotation is ever multiplied.
        compose_dispatch::<true>(&mut acc, m, last, &idx[tables.len() - 1][..m]);
        // Angles are summed unwrapped; the binner folds them by whole turns.
        for (p, table) in rest.iter().enumerate().rev() {
            compose_dispatch::<false>(&mut acc, m, table, &idx[p][..m]);
        }
        bin_dispatch(&acc, m, binner, &mut bins[..m]);
        for &b in &bins[..m] {
            hist[b].add(1);
        }
    }
}

/// `acc[s] ← table[idx[s]] · acc[s]` (angles summed unwrapped; see the caller), or with
/// `LOAD` simply `acc[s] ← table[idx[s]]` (the first, distal piece).
#[inline(always)]
fn compose_into<const LOAD: bool>(acc: &mut Batch, m: usize, table: &Table, idx: &[usize]) {
    compose_tail::<LOAD>(acc, 0, m, table, idx)
}

/// [`compose_into`] for `s in from..m`.
#[inline(always)]
fn compose_tail<const LOAD: bool>(acc: &mut Batch, from: usize, m: usize, table: &Table, idx: &[usize]) {
    for (s, &i) in idx.iter().enumerate().take(m).skip(from) {
        let q = &table.e[i];
        if LOAD {
            (acc.x[s], acc.y[s], acc.t[s]) = (q.x, q.y, table.t[i]);
        } else {
            let (u, v) = (acc.x[s], acc.y[s]);
            acc.x[s] = q.x + q.c * u - q.s * v;
            acc.y[s] = q.y + q.s * u + q.c * v;
            acc.t[s] += table.t[i];
        }
    }
}

#[inline(always)]
fn bin_into(acc: &Batch, m: usize, binner: &Binner, bins: &mut [usize]) {
    for (s, b) in bins[..m].iter_mut().enumerate() {
        *b = binner.index(acc.x[s], acc.y[s], acc.t[s]);
    }
}

fn compose_dispatch<const LOAD: bool>(acc: &mut Batch, m: usize, table: &Table, idx: &[usize]) {
    #[cfg(target_arch = "x86_64")]
    if std::is_x86_feature_detected!("avx2") && table.len() < (1 << 61) {
        // SAFETY: AVX2 was just detected. Every index comes from `draw_indices`, which makes
        // them below the table length by construction (a mask of log2(len) bits for a
        // power-of-two length, multiply-shift `(r·len) >> 32 < len` otherwise).
        return unsafe { compose_avx2::<LOAD>(acc, m, table, idx) };
    }
    compose_into::<LOAD>(acc, m, table, idx)
}

fn bin_dispatch(acc: &Batch, m: usize, binner: &Binner, bins: &mut [usize]) {
    #[cfg(target_arch = "x86_64")]
    if std::is_x86_feature_detected!("avx2") {
        // SAFETY: AVX2 was just detected on this processor.
        return unsafe { bin_avx2(acc, m, binner, bins) };
    }
    bin_into(acc, m, binner, bins)
}

/// [`compose_into`] with AVX2 gathers (four samples at a time; the same operations in the same
/// order, no FMA, so results are bit-identical to the scalar loop).
///
/// # Safety
/// AVX2 must be available, every `idx[s]` must be below `table.len()`, and `table.len()` below
/// 2^61.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn compose_avx2<const LOAD: bool>(acc: &mut Batch, m: usize, table: &Table, idx: &[usize]) {
    use std::arch::x86_64::*;
    debug_assert!(idx[..m].iter().all(|&i| i < table.len()));
    let base = table.e.as_ptr() as *const f64;
    let angles = table.t.as_ptr();
    let mut s = 0;
    // SAFETY: `Entry` is `repr(C)` with four f64 fields (32 bytes), so field f of entry i is the
    // f64 at `base + 4i + f` and angle i at `angles + i`; the caller guarantees
    // i < table.len(), so every gathered address is in the table. Loads and stores of `acc`
    // and `idx` stay below m ≤ BATCH.
    unsafe {
        while s + 4 <= m {
            let iv = _mm256_loadu_si256(idx.as_ptr().add(s) as *const __m256i);
            let off = _mm256_slli_epi64::<2>(iv);
            let qx = _mm256_i64gather_pd::<8>(base, off);
            let qy = _mm256_i64gather_pd::<8>(base.add(1), off);
            let qt = _mm256_i64gather_pd::<8>(angles, iv);
            if LOAD {
                _mm256_storeu_pd(acc.x.as_mut_ptr().add(s), qx);
                _mm256_storeu_pd(acc.y.as_mut_ptr().add(s), qy);
                _mm256_storeu_pd(acc.t.as_mut_ptr().add(s), qt);
                s += 4;
                continue;
            }
            let qc = _mm256_i64gather_pd::<8>(base.add(2), off);
            let qs = _mm256_i64gather_pd::<8>(base.add(3), off);
            let u = _mm256_loadu_pd(acc.x.as_ptr().add(s));
            let v = _mm256_loadu_pd(acc.y.as_ptr().add(s));
            let t = _mm256_loadu_pd(acc.t.as_ptr().add(s));
            let x = _mm256_sub_pd(_mm256_add_pd(qx, _mm256_mul_pd(qc, u)), _mm256_mul_pd(qs, v));
            let y = _mm256_add_pd(_mm256_add_pd(qy, _mm256_mul_pd(qs, u)), _mm256_mul_pd(qc, v));
            _mm256_storeu_pd(acc.x.as_mut_ptr().add(s), x);
            _mm256_storeu_pd(acc.y.as_mut_ptr().add(s), y);
            _mm256_storeu_pd(acc.t.as_mut_ptr().add(s), _mm256_add_pd(t, qt));
            s += 4;
        }
    }
    compose_tail::<LOAD>(acc, s, m, table, idx);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn bin_avx2(acc: &Batch, m: usize, binner: &Binner, bins: &mut [usize]) {
    bin_into(acc, m, binner, bins)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::enumerate::{EnumerateOptions, enumerate};
    use crate::manipulator::{Module, linspace};
    use std::sync::Arc;

    fn truss(states: usize) -> Arc<Module> {
        let l = linspace(states, 0.15, 0.25);
        Arc::new(Module::truss("vgt", 0.2, &l, &l, &l, false).unwrap())
    }

    #[test]
    fn pieces_group_the_longest_runs_that_fit_a_table() {
        // The paper's arm: 64-state trusses, 64² = 4096 ≤ PIECE_MAX < 64³, so four pieces of two.
        let paper = Chain::new(vec![truss(4); 8]);
        assert_eq!(pieces(&paper).iter().map(Table::len).collect::<Vec<_>>(), vec![4096; 4]);
        // Mixed sizes: 181² = 32761 ≤ 2^15 (a 1-state module still fits), the 2-state module
        // does not fit next to them, a module larger than PIECE_MAX stands alone, and so does
        // the last one after it.
        let rev = |n: usize| Arc::new(Module::revolute("r", 0.1, &linspace(n, -1.0, 1.0)).unwrap());
        let chain = Chain::new(vec![rev(181), rev(181), rev(1), rev(2), rev(40_000), rev(3)]);
        let lens: Vec<usize> = pieces(&chain).iter().map(Table::len).collect();
        assert_eq!(lens, vec![32_761, 2, 40_000, 3]);
        assert_eq!(lens.iter().product::<usize>() as f64, chain.configurations().as_f64());
    }

    #[test]
    fn agrees_with_enumeration_within_reported_noise() {
        // Six pieces' worth of modules exercises the general loop; a 3-module chain the 2-piece one.
        let r = Arc::new(Module::revolute("r", 0.1, &linspace(40, -0.8, 0.8)).unwrap());
        for chain in [
            Chain::new(vec![truss(4), truss(3), truss(4)]),
            Chain::new(vec![truss(2), r.clone(), truss(2), r.clone(), truss(2), r]),
        ] {
            let spacing = Spacing { dx: 0.05, dy: 0.05, angles: 30 };
            let exact = enumerate(&chain, spacing, &EnumerateOptions::default()).unwrap();
            let mc =
                sample(&chain, spacing, &SampleOptions { samples: 4_000_000, seed: 7, ..Default::default() }).unwrap();
            assert!((mc.histogram.mass() / exact.mass() - 1.0).abs() < 1e-12);
            let l1 = mc.histogram.relative_l1(&exact);
            let l1_xy = mc.histogram.relative_l1_xy(&exact);
            // The reported noise is the expected L1 error: the actual one lies close to it.
            assert!(l1 < 1.3 * mc.noise_l1 && l1 > 0.7 * mc.noise_l1, "l1 {l1} vs noise {}", mc.noise_l1);
            assert!(l1_xy < 1.3 * mc.noise_l1_xy && l1_xy > 0.5 * mc.noise_l1_xy, "{l1_xy} vs {}", mc.noise_l1_xy);
        }
    }

    #[test]
    fn fast_path_agrees_with_enumeration_on_different_links() {
        // Every table a power of two (the one-word path): 256² > PIECE_MAX, so pieces of 256
        // and 256·4 frames, 8 + 10 bits a sample. The links differ, so reading the same bits
        // for both pieces or composing them in the wrong order moves the density.
        let r = |l: f64, n: usize, a: f64, b: f64| Arc::new(Module::revolute("r", l, &linspace(n, a, b)).unwrap());
        let chain = Chain::new(vec![r(0.3, 256, -1.2, 1.0), r(0.2, 256, -0.9, 1.4), r(0.12, 4, -1.5, 1.5)]);
        assert_eq!(pieces(&chain).iter().map(Table::len).collect::<Vec<_>>(), vec![256, 1024]);
        let spacing = Spacing { dx: 0.04, dy: 0.04, angles: 24 };
        let exact = enumerate(&chain, spacing, &EnumerateOptions::default()).unwrap();
        let mc = sample(&chain, spacing, &SampleOptions { samples: 2_000_000, seed: 5, ..Default::default() }).unwrap();
        let (l1, l1_xy) = (mc.histogram.relative_l1(&exact), mc.histogram.relative_l1_xy(&exact));
        assert!(l1 < 1.3 * mc.noise_l1 && l1 > 0.7 * mc.noise_l1, "l1 {l1} vs noise {}", mc.noise_l1);
        assert!(l1_xy < 1.3 * mc.noise_l1_xy && l1_xy > 0.5 * mc.noise_l1_xy, "{l1_xy} vs {}", mc.noise_l1_xy);
    }

    #[test]
    fn general_draw_consumes_bits_as_documented() {
        // Twin of the general path of `draw_indices`: a bit position in the current word; a
        // field never straddles two words (a fresh word when fewer than w bits are left); a
        // power-of-two table takes its log2(len) bits as the index, any other table 32 bits
        // by multiply-shift; a 1-frame table takes no bits.
        let table = |n: usize| Table { e: vec![Entry { x: 0.0, y: 0.0, c: 1.0, s: 0.0 }; n], t: vec![0.0; n] };
        let tables: Vec<Table> = [3, 32, 2, 1, 40_000, 1 << 15, 2, 5].into_iter().map(table).collect();
        let widths: Vec<u32> = tables.iter().map(|t| index_bits(t.len())).collect();
        assert_eq!(widths, [32, 5, 1, 0, 32, 15, 1, 32]);
        let m = 300;
        let mut idx = vec![[0usize; BATCH]; tables.len()];
        draw_indices(&mut Xoshiro256PlusPlus::seed_from_u64(17), &widths, &tables, &mut idx, m);
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(17);
        let (mut word, mut pos) = (0u64, 64u32);
        #[allow(clippy::needless_range_loop)] // sample-major, as the generator's words are consumed
        for s in 0..m {
            for (p, t) in tables.iter().enumerate() {
                let w = widths[p];
                if 64 - pos < w {
                    (word, pos) = (rng.next_u64(), 0);
                }
                let bits = if w == 0 { 0 } else { (word >> pos) & (u64::MAX >> (64 - w)) };
                pos += w;
                let want =
                    if t.len().is_power_of_two() { bits as usize } else { ((bits * t.len() as u64) >> 32) as usize };
                assert_eq!(idx[p][s], want, "sample {s}, table {p}");
                assert!(idx[p][s] < t.len());
            }
        }
    }

    #[test]
    fn vector_and_scalar_compose_agree_bitwise() {
        let m = Module::revolute("r", 0.3, &linspace(37, -2.0, 2.0)).unwrap();
        let frames: Vec<Frame> = m.states.iter().map(Frame::from_pose).collect();
        let table = Table::new(&frames);
        let n = 203;
        let idx: Vec<usize> = (0..n).map(|i| (i * 7919) % table.len()).collect();
        let mut a = Box::new(Batch { x: [0.0; BATCH], y: [0.0; BATCH], t: [0.0; BATCH] });
        for s in 0..n {
            (a.x[s], a.y[s], a.t[s]) = (s as f64 * 0.01, 1.0 - s as f64 * 0.003, s as f64 * 0.02 - 2.0);
        }
        let mut b = Box::new(Batch { x: a.x, y: a.y, t: a.t });
        let (mut c, mut d) = (Box::new(Batch { x: a.x, y: a.y, t: a.t }), Box::new(Batch { x: a.x, y: a.y, t: a.t }));
        compose_into::<false>(&mut a, n, &table, &idx);
        compose_dispatch::<false>(&mut b, n, &table, &idx);
        compose_into::<true>(&mut c, n, &table, &idx);
        compose_dispatch::<true>(&mut d, n, &table, &idx);
        for (p, q) in [(&a, &b), (&c, &d)] {
            assert_eq!(p.x[..n], q.x[..n]);
            assert_eq!(p.y[..n], q.y[..n]);
            assert_eq!(p.t[..n], q.t[..n]);
        }
        assert_eq!(c.x[5], table.e[idx[5]].x);
    }

    #[test]
    fn many_pieces_wrap_angles_correctly() {
        // 17 pure rotations with 182 states each: every module is a piece of its own, so the
        // unwrapped angle sum leaves [−16π, 16π) and the binner must fold it. Compare the
        // θ-marginal with a direct simulation (independent generator) within both noises.
        let m = Arc::new(Module::revolute("r", 0.0, &linspace(182, 2.9, 3.1)).unwrap());
        let chain = Chain::new(vec![m.clone(); 17]);
        assert_eq!(pieces(&chain).len(), 17);
        let spacing = Spacing { dx: 0.05, dy: 0.05, angles: 20 };
        let n = 2_000_000u64;
        let mc = sample(&chain, spacing, &SampleOptions { samples: n, seed: 11, ..Default::default() }).unwrap();
        let got = mc.histogram.theta_marginal();
        let mut direct = vec![0u64; 20];
        let mut state = 99u64;
        for _ in 0..n {
            let mut t = 0.0;
            for _ in 0..17 {
                state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                t += m.states[((state >> 33) % 182) as usize].theta;
            }
            direct[crate::grid::angle_index(crate::se2::wrap_angle(t), 20)] += 1;
        }
        let total: f64 = got.sum();
        let l1: f64 = got.iter().zip(&direct).map(|(g, d)| (g / total - *d as f64 / n as f64).abs()).sum();
        let noise = expected_noise_l1(direct.iter(), n) * 2f64.sqrt();
        assert!(l1 < 3.0 * noise, "θ-marginal differs: {l1} vs noise {noise}");
    }

    #[test]
    fn blocks_draw_different_streams_for_every_seed() {
        // Were two blocks seeded alike, the 2-block histogram would be exactly twice the
        // 1-block counts, i.e. the same density (the scale halves exactly). Seed 0 (the default)
        // and the seed whose scrambled value is all ones are the seeds where a weaker mix of
        // seed and block number (`&` or `|` for `^`) gives every block the same stream.
        const K: u64 = 0x9E37_79B9_7F4A_7C15;
        let mut inv = K; // K⁻¹ mod 2^64 by Newton's iteration (each step doubles the bits)
        for _ in 0..6 {
            inv = inv.wrapping_mul(2u64.wrapping_sub(K.wrapping_mul(inv)));
        }
        let all_ones = inv.wrapping_mul(u64::MAX);
        assert_eq!(all_ones.wrapping_mul(K), u64::MAX);
        let chain = Chain::new(vec![truss(2), truss(2)]);
        for seed in [0, all_ones] {
            let run =
                |samples| sample(&chain, Spacing::default(), &SampleOptions { samples, seed, ..Default::default() });
            let (one, two) = (run(BLOCK).unwrap(), run(2 * BLOCK).unwrap());
            assert_ne!(one.histogram.values, two.histogram.values, "seed {seed}: the second block repeats the first");
        }
    }

    #[test]
    fn memory_limit_counts_one_array_per_thread_and_two_more() {
        // In a 1-thread pool the sampler needs 1 + 2 grid-sized arrays (per-thread counts, the
        // sum and the result): exactly that much is allowed, one byte less is refused. (In the
        // 2-thread pool of the tests, 2 + 2 = 2·2 would hide a product for the sum.)
        let chain = Chain::new(vec![truss(2), truss(2)]);
        let spacing = Spacing::default();
        let need = chain.grid(spacing).unwrap().bytes_f64() * 3;
        let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
        let run = |memory_limit| {
            pool.install(|| {
                sample(&chain, spacing, &SampleOptions { samples: 1000, memory_limit, ..Default::default() })
            })
        };
        assert!(run(need).is_ok());
        assert!(matches!(run(need - 1), Err(Error::TooMuchMemory { .. })));
    }

    #[test]
    fn scale_is_direct_when_it_fits_and_logarithmic_beyond() {
        // A bin's value is count · configurations / samples / bin volume, with no log factor…
        let chain = Chain::new(vec![truss(2), truss(2)]);
        let samples = 10_000;
        let h = sample(&chain, Spacing::default(), &SampleOptions { samples, ..Default::default() }).unwrap().histogram;
        let direct = 64.0 / samples as f64 / h.grid.bin_volume();
        assert_eq!(h.log_factor, 0.0);
        assert!(h.values.iter().all(|v| (v / direct - (v / direct).round()).abs() < 1e-9));
        assert!((h.mass() / 64.0 - 1.0).abs() < 1e-12);
        // …unless that scale passes 10^300: 16^251 ≈ 10^302 configurations (a finite f64, so
        // the scale ≈ 10^306 is finite too) keep the counts as values and the scale in the log
        // factor, so the mass stays finite in log form. (Few states a module keep the chain's
        // hull bounds cheap.)
        let r = Arc::new(Module::revolute("r", 0.001, &linspace(16, -1.0, 1.0)).unwrap());
        let chain = Chain::new(vec![r; 251]);
        assert!(chain.configurations().as_f64().is_finite());
        let h = sample(&chain, Spacing::default(), &SampleOptions { samples: 1000, ..Default::default() })
            .unwrap()
            .histogram;
        assert_eq!(h.values.sum(), 1000.0);
        assert!(h.values.iter().all(|v| v.fract() == 0.0));
        let ln_configurations = 251.0 * 16f64.ln();
        assert!((h.log_mass() / ln_configurations - 1.0).abs() < 1e-12, "{} vs {ln_configurations}", h.log_mass());
    }

    #[test]
    fn reproducible_and_seed_dependent() {
        let chain = Chain::new(vec![truss(3), truss(3)]);
        let o = SampleOptions { samples: 3 * BLOCK + 5, seed: 3, ..Default::default() };
        let a = sample(&chain, Spacing::default(), &o).unwrap();
        let b = sample(&chain, Spacing::default(), &o).unwrap();
        assert_eq!(a.histogram.values, b.histogram.values);
        let c = sample(&chain, Spacing::default(), &SampleOptions { seed: 4, ..o }).unwrap();
        assert_ne!(a.histogram.values, c.histogram.values);
        assert!(sample(&chain, Spacing::default(), &SampleOptions { samples: 0, ..o }).is_err());
    }
}
