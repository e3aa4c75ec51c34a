//! Sparse spatial histograms: frame counts per (voxel, orientation cell), occupied bins only
//! ([docs/se3.md](../../docs/se3.md), "Histograms").
//!
//! A full dense array over voxels × cells grows fast (a 40×40×20 grid at 576 cells is 1.8·10^7
//! bins); reachable frames occupy a small part of it, so bins are kept as a sorted list of
//! occupied keys `voxel · n_cells + cell` with their mass (frames in the bin, times
//! `e^log_factor`). The density of a bin is `mass / (Δx Δy Δz · 8π²/n_cells)`; the position
//! marginal `P(p) = ∫ ρ dR` of a voxel is its summed mass over `Δx Δy Δz`.

use super::orientation::OrientationGrid;
use super::voxel::VoxelGrid;
use ndarray::Array3;

/// Length of a frame's statistics vector ([`frame_stats`]): the 12 entries of
/// `z = (p, R)` and their 78 products `z_i z_j` (`i ≤ j`).
pub const STATS: usize = 90;

/// Where [`frame_stats`] keeps `z_i z_j` (either order).
#[inline(always)]
pub const fn pair_index(i: usize, j: usize) -> usize {
    let (i, j) = if i <= j { (i, j) } else { (j, i) };
    12 + 12 * i - i * i.saturating_sub(1) / 2 + (j - i)
}

/// The statistics of one frame `(p, R)` that bins record: `z = [p_x, p_y, p_z, R_00, R_01, …,
/// R_22]` and the products `z_i z_j` (`i ≤ j`, row-major upper triangle, [`pair_index`]) —
/// what the mean and the full covariance of `p + R q` need for any `q` ([`covariance`]).
#[inline(always)]
pub fn frame_stats(p: &[f64; 3], r: &[[f64; 3]; 3]) -> [f64; STATS] {
    let mut s = [0.0; STATS];
    s[..3].copy_from_slice(p);
    for e in 0..9 {
        s[3 + e] = r[e / 3][e % 3];
    }
    let z: [f64; 12] = std::array::from_fn(|i| s[i]);
    let mut n = 12;
    for (i, zi) in z.iter().enumerate() {
        for zj in &z[i..] {
            s[n] = zi * zj;
            n += 1;
        }
    }
    s
}

/// The 4×4 covariance blocks of a bin's frames that [`covariance`] reads: block `(a, b)`
/// (`a ≤ b`, in the order (0,0), (0,1), (0,2), (1,1), (1,2), (2,2)) is the covariance of
/// `(p_a, R_a0, R_a1, R_a2)` with `(p_b, R_b0, R_b1, R_b2)` over the frames whose mean
/// [`frame_stats`] are `s`.
pub fn covariance_blocks(s: &[f64; STATS]) -> [[[f64; 4]; 4]; 6] {
    let set = |a: usize| [a, 3 + 3 * a, 4 + 3 * a, 5 + 3 * a];
    let mut out = [[[0.0; 4]; 4]; 6];
    let mut n = 0;
    for a in 0..3 {
        for b in a..3 {
            let (sa, sb) = (set(a), set(b));
            for (row, &i) in out[n].iter_mut().zip(&sa) {
                for (e, &k) in row.iter_mut().zip(&sb) {
                    *e = s[pair_index(i, k)] - s[i] * s[k];
                }
            }
            n += 1;
        }
    }
    out
}

/// The covariance matrix of `p + R q` over the frames of a bin, for a fixed `q`, from its
/// [`covariance_blocks`] (diagonal clamped at 0 against rounding).
#[inline(always)]
pub fn covariance(blocks: &[[[f64; 4]; 4]; 6], q: &[f64; 3]) -> [[f64; 3]; 3] {
    let c = [1.0, q[0], q[1], q[2]];
    let mut v = [0.0; 6];
    for (vn, blk) in v.iter_mut().zip(blocks) {
        *vn = blk.iter().zip(&c).map(|(row, ci)| ci * row.iter().zip(&c).map(|(b, ck)| b * ck).sum::<f64>()).sum();
    }
    [[v[0].max(0.0), v[1], v[2]], [v[1], v[3].max(0.0), v[4]], [v[2], v[4], v[5].max(0.0)]]
}

/// The variance along axis `a` of `p_a + R_a· q` over the frames whose mean [`frame_stats`]
/// are `s`, for a fixed `q` (a diagonal entry of [`covariance`]).
pub fn spread_along(s: &[f64; STATS], a: usize, q: &[f64; 3]) -> f64 {
    covariance(&covariance_blocks(s), q)[a][a]
}

/// A density on voxels × orientation cells, sparse.
#[derive(Debug, Clone, PartialEq)]
pub struct SpatialHistogram {
    /// The voxels.
    pub voxels: VoxelGrid,
    /// The orientation cells.
    pub orientation: OrientationGrid,
    /// Occupied bins `voxel · n_cells + cell`, increasing.
    pub keys: Vec<u64>,
    /// Mass of each occupied bin (frames, times `e^log_factor`).
    pub mass: Vec<f64>,
    /// Natural log of the factor multiplying `mass`.
    pub log_factor: f64,
    /// True when `mass` holds exact integer frame counts (enumeration).
    pub exact: bool,
    /// Per occupied bin, the mass-weighted means of [`frame_stats`] over its frames: the mean
    /// frame (the mean rotation matrix is not projected back onto SO(3)) and the second
    /// moments that give the bin's spread. Present for
    /// [`crate::spatial::enumerate::enumerate_with_means`] and the products of
    /// [`crate::spatial::convolution`] under the bin-mean model.
    pub means: Option<Vec<[f64; STATS]>>,
}

impl SpatialHistogram {
    /// From dense counts over voxels × cells (voxel-major), keeping the non-zero bins.
    ///
    /// # Panics
    /// When `counts.len()` is not `voxels.len() · orientation.len()`.
    pub fn from_dense(voxels: VoxelGrid, orientation: OrientationGrid, counts: &[u64], exact: bool) -> Self {
        assert_eq!(counts.len(), voxels.len() * orientation.len(), "expected a voxels × cells array");
        let mut keys = Vec::new();
        let mut mass = Vec::new();
        for (k, &c) in counts.iter().enumerate() {
            if c != 0 {
                keys.push(k as u64);
                mass.push(c as f64);
            }
        }
        SpatialHistogram { voxels, orientation, keys, mass, log_factor: 0.0, exact, means: None }
    }

    /// From unsorted `(key, mass)` pairs (equal keys summed).
    ///
    /// # Panics
    /// Never: every mass is added to an entry pushed just before.
    pub fn from_pairs(voxels: VoxelGrid, orientation: OrientationGrid, mut pairs: Vec<(u64, f64)>) -> Self {
        pairs.sort_unstable_by_key(|p| p.0);
        let mut keys: Vec<u64> = Vec::with_capacity(pairs.len());
        let mut mass: Vec<f64> = Vec::with_capacity(pairs.len());
        for (k, m) in pairs {
            if keys.last() == Some(&k) {
                *mass.last_mut().expect("same length") += m;
            } else {
                keys.push(k);
                mass.push(m);
            }
        }
        SpatialHistogram { voxels, orientation, keys, mass, log_factor: 0.0, exact: false, means: None }
    }

    /// Number of occupied bins.
    pub fn occupied(&self) -> usize {
        self.keys.len()
    }

    /// `(voxel, cell)` of a key.
    pub fn split_key(&self, key: u64) -> (usize, usize) {
        let n = self.orientation.len() as u64;
        ((key / n) as usize, (key % n) as usize)
    }

    /// Total mass `∫ ρ dμ` (times `e^log_factor`: the number of frames).
    pub fn total(&self) -> f64 {
        self.mass.iter().sum::<f64>() * self.log_factor.exp()
    }

    /// Volume of one bin, `Δx Δy Δz · 8π²/n_cells`.
    pub fn bin_volume(&self) -> f64 {
        self.voxels.spacing.volume() * self.orientation.cell_volume()
    }

    /// Summed mass per voxel (without the log factor), shape `(nx, ny, nz)`.
    ///
    /// # Panics
    /// Never: the arrays are allocated in standard layout.
    pub fn voxel_mass(&self) -> Array3<f64> {
        let mut out = Array3::zeros(self.voxels.shape());
        let flat = out.as_slice_mut().expect("standard layout");
        for (&k, &m) in self.keys.iter().zip(&self.mass) {
            flat[self.split_key(k).0] += m;
        }
        out
    }

    /// The position marginal as a [`PositionMarginal`] (mass per voxel, same log factor).
    /// With bin means, the voxels carry the mass-weighted mean position of their frames.
    ///
    /// # Panics
    /// Never: the arrays are allocated in standard layout.
    pub fn position(&self) -> PositionMarginal {
        let mass = self.voxel_mass();
        let centroids = self.means.as_ref().map(|means| {
            let mut c = vec![[0.0f64; CENTROID]; self.voxels.len()];
            for ((&k, &m), mean) in self.keys.iter().zip(&self.mass).zip(means) {
                let v = self.split_key(k).0;
                (0..3).for_each(|a| c[v][a] += m * mean[a]);
                for (n, (a, b)) in CENTROID_PAIRS.iter().enumerate() {
                    c[v][3 + n] += m * mean[pair_index(*a, *b)];
                }
            }
            let flat = mass.as_slice().expect("standard layout");
            for (v, c) in c.iter_mut().enumerate() {
                if flat[v] != 0.0 {
                    c.iter_mut().for_each(|x| *x /= flat[v]);
                }
            }
            c
        });
        PositionMarginal { voxels: self.voxels, mass, log_factor: self.log_factor, centroids }
    }

    /// The position marginal `P(p) = ∫ ρ dR` in frames per length³, shape `(nx, ny, nz)`.
    pub fn position_density(&self) -> Array3<f64> {
        let f = self.log_factor.exp() / self.voxels.spacing.volume();
        self.voxel_mass().mapv(|m| m * f)
    }

    /// Reachability index per voxel: the fraction of orientation cells holding at least one frame.
    ///
    /// # Panics
    /// Never: the arrays are allocated in standard layout.
    pub fn reachability(&self) -> Array3<f64> {
        let mut out = Array3::zeros(self.voxels.shape());
        let flat = out.as_slice_mut().expect("standard layout");
        let inv = 1.0 / self.orientation.len() as f64;
        for (&k, &m) in self.keys.iter().zip(&self.mass) {
            if m > 0.0 {
                flat[self.split_key(k).0] += inv;
            }
        }
        out
    }

    /// Mass per tool-axis pixel (summed over voxels and the angle about the axis), length
    /// `n_pixels`, without the log factor.
    pub fn axis_mass(&self) -> Vec<f64> {
        let mut out = vec![0.0; self.orientation.n_pixels()];
        let npsi = self.orientation.n_psi();
        for (&k, &m) in self.keys.iter().zip(&self.mass) {
            out[self.split_key(k).1 / npsi] += m;
        }
        out
    }

    /// The same histogram on the smallest voxel grid holding its occupied voxels.
    pub fn cropped(&self) -> SpatialHistogram {
        if self.keys.is_empty() {
            return self.clone();
        }
        let n = self.orientation.len() as u64;
        let (mut lo, mut hi) = ([usize::MAX; 3], [0usize; 3]);
        for &k in &self.keys {
            let (i, j, l) = self.voxels.unravel((k / n) as usize);
            for (a, v) in [i, j, l].into_iter().enumerate() {
                lo[a] = lo[a].min(v);
                hi[a] = hi[a].max(v);
            }
        }
        let voxels = self.voxels.sub_grid(lo, hi);
        self.moved_to(&voxels)
    }

    /// The same bins on another grid of the same spacing (bins outside it are dropped).
    ///
    /// # Panics
    /// When the spacings differ.
    pub fn moved_to(&self, target: &VoxelGrid) -> SpatialHistogram {
        assert_eq!(self.voxels.spacing, target.spacing, "expected equal voxel spacings");
        let n = self.orientation.len() as u64;
        let g = self.voxels;
        let mut keys = Vec::with_capacity(self.keys.len());
        let mut mass = Vec::with_capacity(self.keys.len());
        let mut means = self.means.as_ref().map(|_| Vec::with_capacity(self.keys.len()));
        for (b, (&k, &m)) in self.keys.iter().zip(&self.mass).enumerate() {
            let (i, j, l) = g.unravel((k / n) as usize);
            let (ti, tj, tl) = (g.i0 + i as i64 - target.i0, g.j0 + j as i64 - target.j0, g.k0 + l as i64 - target.k0);
            if ti < 0 || tj < 0 || tl < 0 || ti >= target.nx as i64 || tj >= target.ny as i64 || tl >= target.nz as i64
            {
                continue;
            }
            let v = (ti as u64 * target.ny as u64 + tj as u64) * target.nz as u64 + tl as u64;
            keys.push(v * n + k % n);
            mass.push(m);
            if let (Some(out), Some(src)) = (means.as_mut(), self.means.as_ref()) {
                out.push(src[b]);
            }
        }
        // Voxel-major order is preserved by a translation of the index ranges.
        SpatialHistogram {
            voxels: *target,
            orientation: self.orientation,
            keys,
            mass,
            log_factor: self.log_factor,
            exact: self.exact,
            means,
        }
    }

    /// `Σ |mass_a − mass_b|` over the bins of two histograms on the same grids (no log factor).
    ///
    /// # Panics
    /// When the grids differ.
    pub fn l1_bins(&self, other: &SpatialHistogram) -> f64 {
        assert!(self.voxels == other.voxels && self.orientation == other.orientation, "expected equal grids");
        let (mut i, mut j, mut d) = (0, 0, 0.0);
        while i < self.keys.len() || j < other.keys.len() {
            let (a, b) =
                (self.keys.get(i).copied().unwrap_or(u64::MAX), other.keys.get(j).copied().unwrap_or(u64::MAX));
            if a == b {
                d += (self.mass[i] - other.mass[j]).abs();
                i += 1;
                j += 1;
            } else if a < b {
                d += self.mass[i].abs();
                i += 1;
            } else {
                d += other.mass[j].abs();
                j += 1;
            }
        }
        d
    }

    /// Relative L1 distance `Σ|P_est − P_ref| / Σ|P_ref|` of the position marginals over the
    /// union of both grids; `self` is the estimate.
    ///
    /// # Panics
    /// When the voxel spacings differ.
    pub fn relative_l1_position(&self, reference: &SpatialHistogram) -> f64 {
        let g = self.voxels.union(&reference.voxels);
        let a = self.moved_to(&g).position_density();
        let b = reference.moved_to(&g).position_density();
        crate::histogram::relative_l1(a.view().into_dyn(), b.view().into_dyn())
    }
}

/// Entries of a voxel centroid: the mean position and the 6 second moments `E[p_a p_b]`.
pub const CENTROID: usize = 9;

/// The `(a, b)` of the second moments a centroid holds after its mean.
pub const CENTROID_PAIRS: [(usize, usize); 6] = [(0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2)];

/// A position marginal on voxels: frames per voxel (times `e^log_factor`). What the spatial
/// convolution's final product computes (it needs no orientation cells), and what every
/// spatial result writes as `position.npy`.
#[derive(Debug, Clone, PartialEq)]
pub struct PositionMarginal {
    /// The voxels.
    pub voxels: VoxelGrid,
    /// Frames per voxel (times `e^log_factor`), shape `(nx, ny, nz)`.
    pub mass: Array3<f64>,
    /// Natural log of the factor multiplying `mass`.
    pub log_factor: f64,
    /// Mass-weighted mean position of each voxel's frames and their second moments
    /// `E[p_a p_b]` in [`CENTROID_PAIRS`] order (flat C order), where known.
    pub centroids: Option<Vec<[f64; CENTROID]>>,
}

impl PositionMarginal {
    /// Frames per length³ (without the log factor), shape `(nx, ny, nz)`.
    pub fn density_values(&self) -> Array3<f64> {
        let inv = 1.0 / self.voxels.spacing.volume();
        self.mass.mapv(|m| m * inv)
    }

    /// `Σ mass` (without the log factor).
    pub fn mass_sum(&self) -> f64 {
        self.mass.sum()
    }

    /// Natural log of the total mass `Σ mass · e^log_factor` (finite past `f64`).
    pub fn log_total(&self) -> f64 {
        self.mass_sum().ln() + self.log_factor
    }

    /// The same masses on another grid of the same spacing (voxels outside it dropped).
    ///
    /// # Panics
    /// When the spacings differ.
    pub fn moved_to(&self, target: &VoxelGrid) -> PositionMarginal {
        assert_eq!(self.voxels.spacing, target.spacing, "expected equal voxel spacings");
        let g = self.voxels;
        let mut out = Array3::zeros(target.shape());
        let mut centroids = self.centroids.as_ref().map(|_| vec![[0.0; CENTROID]; target.len()]);
        for (v, ((i, j, k), &m)) in self.mass.indexed_iter().enumerate() {
            let (ti, tj, tk) = (g.i0 + i as i64 - target.i0, g.j0 + j as i64 - target.j0, g.k0 + k as i64 - target.k0);
            if ti >= 0 && tj >= 0 && tk >= 0 && ti < target.nx as i64 && tj < target.ny as i64 && tk < target.nz as i64
            {
                let (ti, tj, tk) = (ti as usize, tj as usize, tk as usize);
                out[[ti, tj, tk]] += m;
                if let (Some(c), Some(src)) = (centroids.as_mut(), self.centroids.as_ref()) {
                    c[(ti * target.ny + tj) * target.nz + tk] = src[v];
                }
            }
        }
        PositionMarginal { voxels: *target, mass: out, log_factor: self.log_factor, centroids }
    }

    /// Relative L1 distance `Σ|P_est − P_ref| / Σ|P_ref|` over the union of both grids, in the
    /// reference's scale (log factors reconciled); `self` is the estimate.
    ///
    /// # Panics
    /// When the voxel spacings differ.
    pub fn relative_l1(&self, reference: &PositionMarginal) -> f64 {
        let g = self.voxels.union(&reference.voxels);
        let f = (self.log_factor - reference.log_factor).exp();
        let a = self.moved_to(&g).mass.mapv(|m| m * f);
        let b = reference.moved_to(&g).mass;
        crate::histogram::relative_l1(a.view().into_dyn(), b.view().into_dyn())
    }

    /// The same marginal on the smallest grid holding its non-zero voxels.
    pub fn cropped(&self) -> PositionMarginal {
        let (mut lo, mut hi) = ([usize::MAX; 3], [0usize; 3]);
        for ((i, j, k), &m) in self.mass.indexed_iter() {
            if m != 0.0 {
                for (a, v) in [i, j, k].into_iter().enumerate() {
                    lo[a] = lo[a].min(v);
                    hi[a] = hi[a].max(v);
                }
            }
        }
        if lo[0] == usize::MAX {
            return self.clone();
        }
        let voxels = self.voxels.sub_grid(lo, hi);
        self.moved_to(&voxels)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::spatial::voxel::VoxelSpacing;

    #[test]
    fn marginals_crop_and_l1() {
        let g = VoxelGrid { spacing: VoxelSpacing::cubic(0.5), i0: -1, nx: 3, j0: 0, ny: 2, k0: 0, nz: 2 };
        let o = OrientationGrid::new(0);
        let mut c = vec![0u64; g.len() * o.len()];
        c[(g.len() - 1) * 72 + 5] = 4;
        c[(g.len() - 1) * 72 + 6] = 2;
        let h = SpatialHistogram::from_dense(g, o, &c, true);
        assert_eq!(h.occupied(), 2);
        assert!((h.total() - 6.0).abs() < 1e-12);
        assert!((h.position_density().sum() * 0.125 - 6.0).abs() < 1e-12);
        assert!((h.reachability()[[2, 1, 1]] - 2.0 / 72.0).abs() < 1e-15);
        let c2 = h.cropped();
        assert_eq!((c2.voxels.nx, c2.voxels.i0, c2.voxels.j0, c2.voxels.k0), (1, 1, 1, 1));
        assert!((c2.position_density()[[0, 0, 0]] - 48.0).abs() < 1e-12);
        assert_eq!(c2.relative_l1_position(&h), 0.0);
        assert_eq!(h.axis_mass()[0], 4.0);
        assert_eq!(h.axis_mass()[1], 2.0);
    }
}
