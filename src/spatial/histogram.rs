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
        SpatialHistogram { voxels, orientation, keys, mass, log_factor: 0.0, exact }
    }

    /// From unsorted `(key, mass)` pairs (equal keys summed).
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
        SpatialHistogram { voxels, orientation, keys, mass, log_factor: 0.0, exact: false }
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
    pub fn voxel_mass(&self) -> Array3<f64> {
        let mut out = Array3::zeros(self.voxels.shape());
        let flat = out.as_slice_mut().expect("standard layout");
        for (&k, &m) in self.keys.iter().zip(&self.mass) {
            flat[self.split_key(k).0] += m;
        }
        out
    }

    /// The position marginal `P(p) = ∫ ρ dR` in frames per length³, shape `(nx, ny, nz)`.
    pub fn position_density(&self) -> Array3<f64> {
        let f = self.log_factor.exp() / self.voxels.spacing.volume();
        self.voxel_mass().mapv(|m| m * f)
    }

    /// Reachability index per voxel: the fraction of orientation cells holding at least one frame.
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
        let g = self.voxels;
        let voxels = VoxelGrid {
            spacing: g.spacing,
            i0: g.i0 + lo[0] as i64,
            nx: hi[0] - lo[0] + 1,
            j0: g.j0 + lo[1] as i64,
            ny: hi[1] - lo[1] + 1,
            k0: g.k0 + lo[2] as i64,
            nz: hi[2] - lo[2] + 1,
        };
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
        for (&k, &m) in self.keys.iter().zip(&self.mass) {
            let (i, j, l) = g.unravel((k / n) as usize);
            let (ti, tj, tl) = (g.i0 + i as i64 - target.i0, g.j0 + j as i64 - target.j0, g.k0 + l as i64 - target.k0);
            if ti < 0 || tj < 0 || tl < 0 || ti >= target.nx as i64 || tj >= target.ny as i64 || tl >= target.nz as i64
            {
                continue;
            }
            let v = (ti as u64 * target.ny as u64 + tj as u64) * target.nz as u64 + tl as u64;
            keys.push(v * n + k % n);
            mass.push(m);
        }
        // Voxel-major order is preserved by a translation of the index ranges.
        SpatialHistogram { voxels: *target, keys, mass, ..self.clone() }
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
