//! Centred position voxels ([docs/se3.md](../../docs/se3.md), "Grids"): voxel `(i, j, k)` is
//! centred at `(i·Δx, j·Δy, k·Δz)` and holds the positions with `i = floor(x/Δx + 1/2)`, same
//! for y and z (the planar rule of [`crate::grid::bin_index`], per axis). A grid covers
//! `i0..i0+nx`, `j0..j0+ny`, `k0..k0+nz`; arrays over it are `(nx, ny, nz)` in C order.

use crate::error::{Error, Result};
use crate::grid::bin_index;

/// Voxel edge lengths: the `dx, dy, dz` of a spatial spec's `[grid]`.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct VoxelSpacing {
    /// Edge along x.
    pub dx: f64,
    /// Edge along y.
    pub dy: f64,
    /// Edge along z.
    pub dz: f64,
}

impl Default for VoxelSpacing {
    /// `Δx = Δy = Δz = 0.1`.
    fn default() -> Self {
        VoxelSpacing { dx: 0.1, dy: 0.1, dz: 0.1 }
    }
}

impl VoxelSpacing {
    /// The same edge on all three axes.
    pub fn cubic(d: f64) -> VoxelSpacing {
        VoxelSpacing { dx: d, dy: d, dz: d }
    }

    /// Checks that every edge is finite and positive.
    ///
    /// # Errors
    /// [`Error::InvalidValue`] naming the edge.
    pub fn validate(&self, context: &str) -> Result<()> {
        for (name, v) in [("dx", self.dx), ("dy", self.dy), ("dz", self.dz)] {
            if !(v.is_finite() && v > 0.0) {
                return Err(Error::invalid(context, name, format!("must be a finite positive length, got {v}")));
            }
        }
        Ok(())
    }

    /// The volume of one voxel.
    pub fn volume(&self) -> f64 {
        self.dx * self.dy * self.dz
    }
}

/// An axis-aligned box of positions, `lo[a] ≤ x_a ≤ hi[a]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Box3 {
    /// Least coordinates.
    pub lo: [f64; 3],
    /// Greatest coordinates.
    pub hi: [f64; 3],
}

impl Box3 {
    /// The empty box (every union with it is the other box).
    pub const EMPTY: Box3 = Box3 { lo: [f64::INFINITY; 3], hi: [f64::NEG_INFINITY; 3] };

    /// The smallest box holding both.
    pub fn union(&self, o: &Box3) -> Box3 {
        let mut b = *self;
        for a in 0..3 {
            b.lo[a] = b.lo[a].min(o.lo[a]);
            b.hi[a] = b.hi[a].max(o.hi[a]);
        }
        b
    }

    /// The box holding both the point and this box.
    pub fn with(&self, p: &[f64; 3]) -> Box3 {
        self.union(&Box3 { lo: *p, hi: *p })
    }

    /// The overlap of two boxes (both bound the same set, so it bounds it too).
    pub fn intersect(&self, o: &Box3) -> Box3 {
        let mut b = *self;
        for a in 0..3 {
            b.lo[a] = b.lo[a].max(o.lo[a]);
            b.hi[a] = b.hi[a].min(o.hi[a]);
        }
        b
    }
}

/// A finite voxel grid.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct VoxelGrid {
    /// Edges.
    pub spacing: VoxelSpacing,
    /// First x index.
    pub i0: i64,
    /// Voxels along x.
    pub nx: usize,
    /// First y index.
    pub j0: i64,
    /// Voxels along y.
    pub ny: usize,
    /// First z index.
    pub k0: i64,
    /// Voxels along z.
    pub nz: usize,
}

impl VoxelGrid {
    /// The grid whose voxels hold every position in `b`, padded by `pad` voxels a side.
    pub fn covering(spacing: VoxelSpacing, b: &Box3, pad: i64) -> VoxelGrid {
        let d = [spacing.dx, spacing.dy, spacing.dz];
        let lo: Vec<i64> = (0..3).map(|a| bin_index(b.lo[a], d[a]) - pad).collect();
        let hi: Vec<i64> = (0..3).map(|a| bin_index(b.hi[a], d[a]) + pad).collect();
        let n = |a: usize| (hi[a] - lo[a] + 1).max(0) as usize;
        VoxelGrid { spacing, i0: lo[0], nx: n(0), j0: lo[1], ny: n(1), k0: lo[2], nz: n(2) }
    }

    /// Number of voxels.
    pub fn len(&self) -> usize {
        self.nx * self.ny * self.nz
    }

    /// True without voxels.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// `(nx, ny, nz)`.
    pub fn shape(&self) -> (usize, usize, usize) {
        (self.nx, self.ny, self.nz)
    }

    /// The flat C-order index of the voxel holding `p`, or `None` outside.
    pub fn locate(&self, p: &[f64; 3]) -> Option<usize> {
        let i = bin_index(p[0], self.spacing.dx) - self.i0;
        let j = bin_index(p[1], self.spacing.dy) - self.j0;
        let k = bin_index(p[2], self.spacing.dz) - self.k0;
        if i < 0 || j < 0 || k < 0 || i >= self.nx as i64 || j >= self.ny as i64 || k >= self.nz as i64 {
            return None;
        }
        Some((i as usize * self.ny + j as usize) * self.nz + k as usize)
    }

    /// `(i, j, k)` relative indices of a flat voxel index.
    pub fn unravel(&self, v: usize) -> (usize, usize, usize) {
        (v / (self.ny * self.nz), (v / self.nz) % self.ny, v % self.nz)
    }

    /// The centre of flat voxel `v`.
    pub fn centre(&self, v: usize) -> [f64; 3] {
        let (i, j, k) = self.unravel(v);
        [
            (self.i0 + i as i64) as f64 * self.spacing.dx,
            (self.j0 + j as i64) as f64 * self.spacing.dy,
            (self.k0 + k as i64) as f64 * self.spacing.dz,
        ]
    }

    /// The part of this grid from relative index `lo` to `hi` (inclusive, per axis).
    pub fn sub_grid(&self, lo: [usize; 3], hi: [usize; 3]) -> VoxelGrid {
        VoxelGrid {
            spacing: self.spacing,
            i0: self.i0 + lo[0] as i64,
            nx: hi[0] - lo[0] + 1,
            j0: self.j0 + lo[1] as i64,
            ny: hi[1] - lo[1] + 1,
            k0: self.k0 + lo[2] as i64,
            nz: hi[2] - lo[2] + 1,
        }
    }

    /// The smallest grid holding both (equal spacings).
    ///
    /// # Panics
    /// When the spacings differ.
    pub fn union(&self, o: &VoxelGrid) -> VoxelGrid {
        assert_eq!(self.spacing, o.spacing, "expected equal voxel spacings");
        let (i0, j0, k0) = (self.i0.min(o.i0), self.j0.min(o.j0), self.k0.min(o.k0));
        let e = |a0: i64, n: usize, b0: i64, m: usize| (a0 + n as i64).max(b0 + m as i64);
        VoxelGrid {
            spacing: self.spacing,
            i0,
            nx: (e(self.i0, self.nx, o.i0, o.nx) - i0) as usize,
            j0,
            ny: (e(self.j0, self.ny, o.j0, o.ny) - j0) as usize,
            k0,
            nz: (e(self.k0, self.nz, o.k0, o.nz) - k0) as usize,
        }
    }

    /// Refuses with [`Error::TooMuchMemory`] when `bytes_per_voxel` bytes for each voxel (times
    /// `copies`) exceed `limit`.
    ///
    /// # Errors
    /// [`Error::TooMuchMemory`] naming the shape and the estimate.
    pub fn check_memory(&self, bytes_per_voxel: u64, copies: u64, limit: u64, what: &str) -> Result<()> {
        let need = (self.len() as u64).saturating_mul(bytes_per_voxel).saturating_mul(copies);
        if need > limit {
            return Err(Error::TooMuchMemory {
                what: format!("{what} on a {}×{}×{} voxel grid ({copies} cop(ies))", self.nx, self.ny, self.nz),
                needed_mib: need as f64 / 1048576.0,
                limit_mib: limit as f64 / 1048576.0,
                hint: "; use larger dx, dy, dz or a lower orientation_level in [grid], or raise --memory-limit".into(),
            });
        }
        Ok(())
    }
}

/// The bin rule in hot-loop form: reciprocals and offsets precomputed, positions outside the
/// grid clamped to the border voxels (callers pass grids that hold every frame). The one voxel
/// rule of every spatial binning loop (enumeration, bin means, the convolution's products, the
/// sampler).
///
/// Every quantity is an `f64` and the clamp is written `max(0.0).min(n − 1)`, not
/// `f64::clamp`: `clamp` asserts `min <= max` inside the loop, and that panic path alone keeps
/// LLVM from vectorising the binning kernels (docs/BENCHMARKS-se3.md, section 1).
#[derive(Debug, Clone, Copy)]
pub struct VoxelBinner {
    inv: [f64; 3],
    off: [f64; 3],
    max: [f64; 3],
    ny: f64,
    nz: f64,
}

impl VoxelBinner {
    /// The binner of a grid.
    pub fn new(g: &VoxelGrid) -> VoxelBinner {
        VoxelBinner {
            inv: [1.0 / g.spacing.dx, 1.0 / g.spacing.dy, 1.0 / g.spacing.dz],
            off: [0.5 - g.i0 as f64, 0.5 - g.j0 as f64, 0.5 - g.k0 as f64],
            max: [g.nx as f64 - 1.0, g.ny as f64 - 1.0, g.nz as f64 - 1.0],
            ny: g.ny as f64,
            nz: g.nz as f64,
        }
    }

    /// The flat voxel index of `(x, y, z)` as an exact `f64` ([`VoxelGrid::locate`]'s rule,
    /// clamped to the grid; a NaN coordinate lands in index 0 of its axis).
    #[inline(always)]
    pub fn index_f64(&self, x: f64, y: f64, z: f64) -> f64 {
        let i = (x * self.inv[0] + self.off[0]).floor().max(0.0).min(self.max[0]);
        let j = (y * self.inv[1] + self.off[1]).floor().max(0.0).min(self.max[1]);
        let k = (z * self.inv[2] + self.off[2]).floor().max(0.0).min(self.max[2]);
        (i * self.ny + j) * self.nz + k
    }

    /// [`VoxelBinner::index_f64`] as an integer (exact: flat indices stay far below 2^53).
    #[inline(always)]
    pub fn index(&self, x: f64, y: f64, z: f64) -> u64 {
        self.index_f64(x, y, z) as u64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn covering_and_locate() {
        let b = Box3 { lo: [-0.31, 0.0, 0.04], hi: [0.49, 1.0, 0.06] };
        let g = VoxelGrid::covering(VoxelSpacing::cubic(0.05), &b, 0);
        assert_eq!((g.i0, g.nx, g.k0, g.nz), (-6, 17, 1, 1));
        assert!(g.locate(&[-0.31, 0.0, 0.05]).is_some());
        assert!(g.locate(&[0.53, 0.0, 0.05]).is_none());
        let v = g.locate(&[0.1, 0.52, 0.06]).unwrap();
        let c = g.centre(v);
        assert!((c[0] - 0.1).abs() < 1e-12 && (c[1] - 0.5).abs() < 1e-12 && (c[2] - 0.05).abs() < 1e-12);
        assert!(g.check_memory(8, 1, 1 << 20, "x").is_ok());
        assert!(g.check_memory(8, 1, 10, "x").unwrap_err().to_string().contains("17×21×1"));
        assert!(VoxelSpacing { dx: 0.1, dy: 0.0, dz: 0.1 }.validate("t").unwrap_err().to_string().contains("dy"));
    }

    /// The hot-loop rule against the slow obvious twin: `locate` inside the grid, the border
    /// voxel of each axis (integer clamp) outside it.
    #[test]
    fn binner_matches_locate_and_clamps() {
        let g = VoxelGrid {
            spacing: VoxelSpacing { dx: 0.1, dy: 0.05, dz: 0.2 },
            i0: -3,
            nx: 7,
            j0: 2,
            ny: 5,
            k0: -1,
            nz: 4,
        };
        let b = VoxelBinner::new(&g);
        let mut s = 0x9e3779b97f4a7c15u64;
        let mut u = || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s >> 11) as f64 / (1u64 << 53) as f64
        };
        for _ in 0..20000 {
            let p = [u() * 1.4 - 0.8, u() * 0.5 - 0.05, u() * 1.6 - 0.6];
            let twin = |a: f64, d: f64, o: i64, n: usize| (bin_index(a, d) - o).clamp(0, n as i64 - 1) as u64;
            let (i, j, k) = (twin(p[0], 0.1, -3, 7), twin(p[1], 0.05, 2, 5), twin(p[2], 0.2, -1, 4));
            let want = (i * 5 + j) * 4 + k;
            assert_eq!(b.index(p[0], p[1], p[2]), want, "{p:?}");
            assert_eq!(b.index_f64(p[0], p[1], p[2]), want as f64);
            if let Some(v) = g.locate(&p) {
                assert_eq!(v as u64, want);
            }
        }
        assert_eq!(b.index(f64::NAN, -1e300, 1e300), 3);
    }
}
