//! Exact enumeration of every end frame of a spatial chain into voxels × orientation cells.
//!
//! The same scheme as the planar [`crate::enumerate`]: the chain is cut into a prefix and a leaf
//! block of at most [`LEAF_BLOCK`] frames, both enumerated with prefix sharing, and every end
//! frame is one product `prefix · leaf` computed in a vectorisable loop over the leaves
//! (only the entries the bin rule reads are formed: the position, the tool axis and four
//! entries of the rotation). Prefixes are spread over the cores with rayon, each worker counts
//! into its own integer array ([`crate::counter::parallel_counts`]), so counts are exact.

use super::cell_binner::CellBinner;
use super::histogram::SpatialHistogram;
use super::module::SpatialChain;
use super::orientation::OrientationGrid;
use super::orientation::offset;
use super::se3::{Pose3, mat_mul};
use super::voxel::{VoxelGrid, VoxelSpacing};
use crate::counter::{Counter, parallel_counts};
use crate::error::Result;
use crate::progress::{Progress, tick};

pub use super::counting::{chain_voxels, check_counting_memory, counting_bytes};
pub use super::voxel::VoxelBinner;

/// The leaf block holds the largest run of final modules whose frame count is at most this.
pub const LEAF_BLOCK: usize = 1 << 13;

/// Options of [`enumerate`].
#[derive(Debug, Clone, Copy)]
pub struct SpatialEnumerateOptions<'a> {
    /// Refuse chains with more configurations than this.
    pub max_configurations: f64,
    /// Refuse when the counting arrays would exceed this many bytes.
    pub memory_limit: u64,
    /// Advanced by the number of frames binned.
    pub progress: Option<&'a Progress>,
}

impl Default for SpatialEnumerateOptions<'_> {
    fn default() -> Self {
        SpatialEnumerateOptions {
            max_configurations: crate::enumerate::DEFAULT_MAX_CONFIGURATIONS,
            memory_limit: crate::grid::DEFAULT_MEMORY_LIMIT,
            progress: None,
        }
    }
}

/// The grid an enumeration of `chain` counts on, after the configuration limit and the memory
/// check (counting arrays plus `extra` bytes).
fn checked_voxels(
    chain: &SpatialChain,
    spacing: VoxelSpacing,
    orientation: &OrientationGrid,
    opts: &SpatialEnumerateOptions,
    extra: u64,
    what: &str,
) -> Result<VoxelGrid> {
    let count = chain.configurations();
    if count.as_f64() > opts.max_configurations {
        return Err(crate::Error::TooManyConfigurations {
            configurations: count.to_string(),
            limit: opts.max_configurations,
        });
    }
    let voxels = chain_voxels(chain, spacing);
    let wide = count.as_f64() >= u32::MAX as f64;
    check_counting_memory(&voxels, orientation, wide, opts.memory_limit.saturating_sub(extra), what)?;
    Ok(voxels)
}

/// True when [`enumerate`] (or, `with_means`, [`enumerate_with_means`]) of `chain` on these
/// grids passes its configuration limit and memory check: what the convolution's default
/// factor level is chosen by.
pub fn enumeration_fits(
    chain: &SpatialChain,
    spacing: VoxelSpacing,
    orientation: &OrientationGrid,
    opts: &SpatialEnumerateOptions,
    with_means: bool,
) -> bool {
    let extra = if with_means { (chain_voxels(chain, spacing).len() * orientation.len() * 4) as u64 } else { 0 };
    checked_voxels(chain, spacing, orientation, opts, extra, "exact enumeration").is_ok()
}

/// Exact histogram of every end frame of `chain`, cropped to the occupied voxels.
///
/// # Errors
/// [`crate::Error::TooManyConfigurations`] past `opts.max_configurations` (the planar check),
/// [`crate::Error::TooMuchMemory`] when the counting arrays would not fit `opts.memory_limit`.
pub fn enumerate(
    chain: &SpatialChain,
    spacing: VoxelSpacing,
    orientation: OrientationGrid,
    opts: &SpatialEnumerateOptions,
) -> Result<SpatialHistogram> {
    let voxels = checked_voxels(chain, spacing, &orientation, opts, 0, "exact enumeration")?;
    let counts = enumerate_counts(chain, &voxels, &orientation, opts.progress);
    Ok(SpatialHistogram::from_dense(voxels, orientation, &counts, true).cropped())
}

/// [`enumerate`] that also records, per occupied bin, the mass-weighted mean frame of its
/// frames ([`SpatialHistogram::means`]): the representatives of the bin-mean convolution model
/// ([`super::convolution`]). A second pass over every frame with the same binning kernel (so
/// every frame finds its bin), summing positions and rotation matrices per occupied bin.
///
/// # Errors
/// As [`enumerate`]; the memory check adds a bin-index map (4 bytes a bin).
pub fn enumerate_with_means(
    chain: &SpatialChain,
    spacing: VoxelSpacing,
    orientation: OrientationGrid,
    opts: &SpatialEnumerateOptions,
) -> Result<SpatialHistogram> {
    let extra = (chain_voxels(chain, spacing).len() * orientation.len() * 4) as u64;
    let voxels = checked_voxels(chain, spacing, &orientation, opts, extra, "exact enumeration with bin means")?;
    let counts = enumerate_counts(chain, &voxels, &orientation, opts.progress);
    let mut slot = vec![u32::MAX; counts.len()];
    let (mut keys, mut mass) = (Vec::new(), Vec::new());
    for (k, &c) in counts.iter().enumerate() {
        if c != 0 {
            slot[k] = keys.len() as u32;
            keys.push(k as u64);
            mass.push(c as f64);
        }
    }
    drop(counts);
    let split = split_point(chain);
    let prefixes = chain.slice(0..split).frames();
    let leaf_frames = chain.slice(split..chain.len()).frames();
    let leaves = Leaves::new(&leaf_frames);
    let (vb, cb) = (VoxelBinner::new(&voxels), CellBinner::new(&orientation));
    let ncell = orientation.len() as f64;
    let ranges = crate::counter::balanced_ranges(&vec![1; prefixes.len()], 4 * rayon::current_num_threads());
    const N: usize = super::histogram::STATS;
    let sums = crate::counter::sum_parts(ranges, keys.len() * N, |range, out| {
        let mut idx = vec![0u32; leaf_frames.len()];
        for p in &prefixes[range] {
            leaf_indices_dispatch(p, &leaves, &vb, &cb, ncell, &mut idx);
            for (&k, leaf) in idx.iter().zip(&leaf_frames) {
                let f = p.compose(leaf);
                let s = slot[k as usize] as usize * N;
                let st = super::histogram::frame_stats(&f.p, &f.r);
                out[s..s + N].iter_mut().zip(&st).for_each(|(a, b)| *a += b);
            }
        }
    });
    let means = sums.chunks_exact(N).zip(&mass).map(|(s, &m)| std::array::from_fn(|e| s[e] / m)).collect();
    let h = SpatialHistogram { voxels, orientation, keys, mass, log_factor: 0.0, exact: true, means: Some(means) };
    Ok(h.cropped())
}

/// Splits a chain into (prefix, leaf block) with the leaf block as large as allowed.
fn split_point(chain: &SpatialChain) -> usize {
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

/// Leaf frames as arrays: position `q` and the three rotation columns.
pub(crate) struct Leaves {
    q: [Vec<f64>; 3],
    col: [[Vec<f64>; 3]; 3],
}

impl Leaves {
    pub(crate) fn new(frames: &[Pose3]) -> Leaves {
        let get = |f: &dyn Fn(&Pose3) -> f64| frames.iter().map(f).collect::<Vec<f64>>();
        Leaves {
            q: [get(&|p| p.p[0]), get(&|p| p.p[1]), get(&|p| p.p[2])],
            col: std::array::from_fn(|c| std::array::from_fn(|r| get(&|p: &Pose3| p.r[r][c]))),
        }
    }

    pub(crate) fn len(&self) -> usize {
        self.q[0].len()
    }
}

/// Exact counts over `voxels × cells` (voxel-major) of every end frame of `chain`.
pub fn enumerate_counts(
    chain: &SpatialChain,
    voxels: &VoxelGrid,
    orientation: &OrientationGrid,
    progress: Option<&Progress>,
) -> Vec<u64> {
    let split = split_point(chain);
    let prefixes = chain.slice(0..split).frames();
    let leaves = Leaves::new(&chain.slice(split..chain.len()).frames());
    let total = prefixes.len() as u64 * leaves.len() as u64;
    if let Some(p) = progress {
        p.start(total);
    }
    let bins = voxels.len() * orientation.len();
    let binner = VoxelBinner::new(voxels);
    if total < u32::MAX as u64 {
        bin_all::<u32>(&prefixes, &leaves, &binner, orientation, bins, progress)
    } else {
        bin_all::<u64>(&prefixes, &leaves, &binner, orientation, bins, progress)
    }
}

fn bin_all<C: Counter>(
    prefixes: &[Pose3],
    leaves: &Leaves,
    binner: &VoxelBinner,
    orientation: &OrientationGrid,
    bins: usize,
    progress: Option<&Progress>,
) -> Vec<u64> {
    assert!(bins < i32::MAX as usize, "expected fewer than 2^31 bins, got {bins}");
    let n_leaf = leaves.len();
    let chunk = (1usize << 20).div_ceil(n_leaf).max(1);
    let tasks = prefixes.len().div_ceil(chunk) as u64;
    let cells = CellBinner::new(orientation);
    let ncell = orientation.len() as f64;
    parallel_counts::<C, _>(tasks, bins, |task, hist: &mut [C]| {
        let start = task as usize * chunk;
        let part = &prefixes[start..(start + chunk).min(prefixes.len())];
        let mut idx = vec![0u32; n_leaf];
        for p in part {
            leaf_indices_dispatch(p, leaves, binner, &cells, ncell, &mut idx);
            for &k in &idx {
                hist[k as usize].add(1);
            }
        }
        tick(progress, (part.len() * n_leaf) as u64);
    })
}

/// [`leaf_indices`] compiled for AVX-512 or AVX2 where the processor has them (same operations,
/// no FMA contraction, so every path gives identical keys).
pub(crate) fn leaf_indices_dispatch(
    p: &Pose3,
    leaves: &Leaves,
    vb: &VoxelBinner,
    cb: &CellBinner,
    ncell: f64,
    idx: &mut [u32],
) {
    #[cfg(target_arch = "x86_64")]
    {
        if std::is_x86_feature_detected!("avx512f")
            && std::is_x86_feature_detected!("avx512dq")
            && std::is_x86_feature_detected!("avx512vl")
        {
            // SAFETY: the AVX-512 features were just detected on this processor.
            return unsafe { leaf_indices_avx512(p, leaves, vb, cb, ncell, idx) };
        }
        if std::is_x86_feature_detected!("avx2") {
            // SAFETY: AVX2 was just detected on this processor.
            return unsafe { leaf_indices_avx2(p, leaves, vb, cb, ncell, idx) };
        }
    }
    leaf_indices(p, leaves, vb, cb, ncell, idx)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512dq,avx512vl")]
fn leaf_indices_avx512(p: &Pose3, leaves: &Leaves, vb: &VoxelBinner, cb: &CellBinner, ncell: f64, idx: &mut [u32]) {
    leaf_indices(p, leaves, vb, cb, ncell, idx)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn leaf_indices_avx2(p: &Pose3, leaves: &Leaves, vb: &VoxelBinner, cb: &CellBinner, ncell: f64, idx: &mut [u32]) {
    leaf_indices(p, leaves, vb, cb, ncell, idx)
}

/// Bin keys `voxel · n_cells + cell` of `p · leaf` for every leaf, all in `f64` (exact below
/// 2^31) so that the loop vectorises.
#[inline(always)]
fn leaf_indices(p: &Pose3, leaves: &Leaves, vb: &VoxelBinner, cb: &CellBinner, ncell: f64, idx: &mut [u32]) {
    let r = &p.r;
    // The cell rule reads `Q·R` (super::orientation::offset); Q is folded into the prefix.
    let m = &mat_mul(&offset(), r);
    let [qx, qy, qz] = &leaves.q;
    let [c0, c1, c2] = &leaves.col;
    let n = idx.len();
    let (qx, qy, qz) = (&qx[..n], &qy[..n], &qz[..n]);
    let (c0, c1, c2) = (
        [&c0[0][..n], &c0[1][..n], &c0[2][..n]],
        [&c1[0][..n], &c1[1][..n], &c1[2][..n]],
        [&c2[0][..n], &c2[1][..n], &c2[2][..n]],
    );
    for s in 0..n {
        let (u, v, w) = (qx[s], qy[s], qz[s]);
        let x = p.p[0] + r[0][0] * u + r[0][1] * v + r[0][2] * w;
        let y = p.p[1] + r[1][0] * u + r[1][1] * v + r[1][2] * w;
        let z = p.p[2] + r[2][0] * u + r[2][1] * v + r[2][2] * w;
        let dot = |row: &[f64; 3], c: &[&[f64]; 3]| row[0] * c[0][s] + row[1] * c[1][s] + row[2] * c[2][s];
        let axis = [dot(&m[0], &c2), dot(&m[1], &c2), dot(&m[2], &c2)];
        let cell = cb.cell(axis, dot(&m[2], &c0), dot(&m[2], &c1), dot(&m[1], &c0), dot(&m[1], &c1));
        let key = vb.index_f64(x, y, z) * ncell + cell;
        // SAFETY: `key` is finite (finite frames; `cell` and the clamped voxel index are
        // bounded) and below 2^31 (callers bin on fewer than 2^31 bins), so it fits an i32;
        // the unchecked conversion is what lets the loop vectorise.
        idx[s] = unsafe { key.to_int_unchecked::<i32>() } as u32;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::manipulator::linspace;
    use crate::spatial::module::SpatialModule;
    use crate::spatial::module::tests::twisted_truss;
    use std::f64::consts::FRAC_PI_2;
    use std::sync::Arc;

    /// Independent count: every frame of `SpatialChain::frames` located with `VoxelGrid::locate`
    /// and `OrientationGrid::cell`.
    fn brute_force(chain: &SpatialChain, h: &SpatialHistogram) -> Vec<(u64, f64)> {
        let n = h.orientation.len() as u64;
        let mut pairs: Vec<(u64, f64)> = chain
            .frames()
            .iter()
            .map(|f| {
                (h.voxels.locate(&f.p).expect("inside the grid") as u64 * n + h.orientation.cell(&f.r) as u64, 1.0)
            })
            .collect();
        pairs.sort_by_key(|p| p.0);
        pairs
    }

    #[test]
    fn matches_brute_force() {
        let r = SpatialModule::revolute3("r", [1.0, 0.0, 1.0], [0.0, 0.1, 0.05], &linspace(7, -1.2, 1.2)).unwrap();
        let p = SpatialModule::prismatic3("p", [0.0, 1.0, 1.0], &[0.0, 0.07, 0.15]).unwrap();
        let chain = SpatialChain::new(vec![
            Arc::new(twisted_truss(3, FRAC_PI_2)),
            Arc::new(r),
            Arc::new(twisted_truss(4, FRAC_PI_2)),
            Arc::new(p),
            Arc::new(twisted_truss(2, 0.3)),
        ]);
        let h = enumerate(
            &chain,
            VoxelSpacing { dx: 0.0313, dy: 0.0419, dz: 0.0527 },
            OrientationGrid::new(1),
            &Default::default(),
        )
        .unwrap();
        assert!((h.total() - chain.configurations().as_f64()).abs() < 0.5);
        let reference = SpatialHistogram::from_pairs(h.voxels, h.orientation, brute_force(&chain, &h));
        // Only frames within rounding of a cell or voxel face may differ (the fast kernel's
        // atan2 is within 1e-16 of the library's).
        let l1 = h.moved_to(&reference.voxels).l1_bins(&reference);
        assert!(l1 <= 2.0, "{l1} frames binned differently of {}", h.total());
        assert!(h.relative_l1_position(&reference) < 1e-5);
    }

    /// Issue check 1: 4 twisted paper modules (16.7M frames): the position marginal equals an
    /// independent count of every frame's voxel.
    #[test]
    fn paper_four_twisted_position_marginal() {
        let chain = SpatialChain::repeat(twisted_truss(4, FRAC_PI_2), 4);
        let h = enumerate(&chain, VoxelSpacing::cubic(0.05), OrientationGrid::new(1), &Default::default()).unwrap();
        assert_eq!(h.total(), 16_777_216.0);
        // Independent: every position `a.p + a.R b.p` of the 4096 × 4096 pairs of two-module
        // frames, with nalgebra matrices, located with `VoxelGrid::locate`.
        let two: Vec<(nalgebra::Vector3<f64>, nalgebra::Matrix3<f64>)> = chain
            .slice(0..2)
            .frames()
            .iter()
            .map(|f| (nalgebra::Vector3::from(f.p), nalgebra::Matrix3::from_fn(|i, j| f.r[i][j])))
            .collect();
        let g = h.voxels;
        use rayon::prelude::*;
        let counts = two
            .par_iter()
            .fold(
                || vec![0.0f64; g.len()],
                |mut c, (pa, ra)| {
                    for (pb, _) in &two {
                        let t = pa + ra * pb;
                        c[g.locate(&[t.x, t.y, t.z]).expect("inside")] += 1.0;
                    }
                    c
                },
            )
            .reduce(
                || vec![0.0; g.len()],
                |mut a, b| {
                    a.iter_mut().zip(&b).for_each(|(x, y)| *x += y);
                    a
                },
            );
        let vm = h.voxel_mass();
        let diff: f64 = vm.iter().zip(counts.iter()).map(|(a, b)| (a - b).abs()).sum();
        // Only frames within rounding (1e-15) of a voxel face can differ.
        assert!(diff <= 4.0, "{diff} frames in different voxels");
    }
}
