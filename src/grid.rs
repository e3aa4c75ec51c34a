//! Centred SE(2) bins ([conventions, "Grids and bins"](../docs/conventions.md#grids-and-bins)).
//!
//! Bin centres sit on integer multiples of the spacing: `x_i = i·Δx`, `y_j = j·Δy`,
//! `θ_k = k·Δθ` with `Δθ = 2π / Nθ`. A frame goes to bin `i = floor(x/Δx + 1/2)` (same for y)
//! and `k = floor(θ/Δθ + 1/2) mod Nθ`. A grid covers the index ranges `i0..i0+nx`,
//! `j0..j0+ny` and all `Nθ` angles; arrays over it are `(nx, ny, Nθ)` in C order.

use crate::error::{Error, Result};
use std::f64::consts::PI;

/// Default memory limit for one grid-sized array, in bytes (4 GiB). Override per call.
pub const DEFAULT_MEMORY_LIMIT: u64 = 4 << 30;

/// Bin spacing, without an extent: the `[grid]` section of a spec.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Spacing {
    /// Bin width in x (length units).
    pub dx: f64,
    /// Bin width in y (length units).
    pub dy: f64,
    /// Number of angle bins `Nθ` over the full turn.
    pub angles: usize,
}

impl Default for Spacing {
    /// The paper's grid: `Δx = Δy = 0.05`, `Nθ = 50`.
    fn default() -> Self {
        Spacing { dx: 0.05, dy: 0.05, angles: 50 }
    }
}

impl Spacing {
    /// Checks that the spacing is finite and positive and that there is at least one angle.
    pub fn validate(&self, context: &str) -> Result<()> {
        for (name, v) in [("dx", self.dx), ("dy", self.dy)] {
            if !(v.is_finite() && v > 0.0) {
                return Err(Error::invalid(context, name, format!("must be a finite positive length, got {v}")));
            }
        }
        if self.angles == 0 {
            return Err(Error::invalid(context, "angles", "must be at least 1, got 0"));
        }
        Ok(())
    }

    /// The angle bin width `Δθ = 2π/Nθ`.
    pub fn dtheta(&self) -> f64 {
        2.0 * PI / self.angles as f64
    }

    /// A spacing `r` times finer: `Δx/r`, `Δy/r`, `r·Nθ`.
    pub fn refined(&self, r: usize) -> Spacing {
        Spacing { dx: self.dx / r as f64, dy: self.dy / r as f64, angles: self.angles * r }
    }
}

/// Index of the centred bin holding coordinate `v` for spacing `d`: `floor(v·(1/d) + 1/2)`
/// (the reciprocal form is what every kernel uses, so all methods agree to the last bin).
pub fn bin_index(v: f64, d: f64) -> i64 {
    (v * (1.0 / d) + 0.5).floor() as i64
}

/// Index of the angle bin holding `theta` for `n` angles: `floor(θ/Δθ + 1/2) mod n`.
pub fn angle_index(theta: f64, n: usize) -> usize {
    let d = 2.0 * PI / n as f64;
    ((theta / d + 0.5).floor() as i64).rem_euclid(n as i64) as usize
}

/// A finite SE(2) grid: a spacing plus the index ranges it covers.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Grid {
    /// Bin spacing.
    pub spacing: Spacing,
    /// First x index.
    pub i0: i64,
    /// Number of x bins.
    pub nx: usize,
    /// First y index.
    pub j0: i64,
    /// Number of y bins.
    pub ny: usize,
}

/// An axis-aligned box `[x_min, x_max] × [y_min, y_max]` of positions.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bounds {
    /// Least x.
    pub x_min: f64,
    /// Greatest x.
    pub x_max: f64,
    /// Least y.
    pub y_min: f64,
    /// Greatest y.
    pub y_max: f64,
}

impl Bounds {
    /// The bounding box of points.
    pub fn of_points(points: impl IntoIterator<Item = [f64; 2]>) -> Bounds {
        let mut b =
            Bounds { x_min: f64::INFINITY, x_max: f64::NEG_INFINITY, y_min: f64::INFINITY, y_max: f64::NEG_INFINITY };
        for [x, y] in points {
            b.x_min = b.x_min.min(x);
            b.x_max = b.x_max.max(x);
            b.y_min = b.y_min.min(y);
            b.y_max = b.y_max.max(y);
        }
        b
    }
}

impl Grid {
    /// The grid whose bins hold every position in `bounds`, padded by `pad` bins on each side
    /// (one bin of padding absorbs rounding differences between kernels).
    pub fn covering(spacing: Spacing, bounds: &Bounds, pad: i64) -> Grid {
        let i0 = bin_index(bounds.x_min, spacing.dx) - pad;
        let i1 = bin_index(bounds.x_max, spacing.dx) + pad;
        let j0 = bin_index(bounds.y_min, spacing.dy) - pad;
        let j1 = bin_index(bounds.y_max, spacing.dy) + pad;
        Grid { spacing, i0, nx: (i1 - i0 + 1) as usize, j0, ny: (j1 - j0 + 1) as usize }
    }

    /// Number of angle bins.
    pub fn n_theta(&self) -> usize {
        self.spacing.angles
    }

    /// Number of bins in all.
    pub fn len(&self) -> usize {
        self.nx * self.ny * self.spacing.angles
    }

    /// True when the grid has no bins.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Shape `(nx, ny, Nθ)` of arrays over this grid.
    pub fn shape(&self) -> (usize, usize, usize) {
        (self.nx, self.ny, self.spacing.angles)
    }

    /// Volume `Δx·Δy·Δθ` of one bin.
    pub fn bin_volume(&self) -> f64 {
        self.spacing.dx * self.spacing.dy * self.spacing.dtheta()
    }

    /// Centre of x bin `i` (relative index `0..nx`).
    pub fn x_centre(&self, i: usize) -> f64 {
        (self.i0 + i as i64) as f64 * self.spacing.dx
    }

    /// Centre of y bin `j` (relative index `0..ny`).
    pub fn y_centre(&self, j: usize) -> f64 {
        (self.j0 + j as i64) as f64 * self.spacing.dy
    }

    /// Centre of angle bin `k`, wrapped to `[−π, π)`.
    pub fn theta_centre(&self, k: usize) -> f64 {
        crate::se2::wrap_angle(k as f64 * self.spacing.dtheta())
    }

    /// The flat C-order index of the bin holding `(x, y, θ)`, or `None` outside the grid.
    pub fn locate(&self, x: f64, y: f64, theta: f64) -> Option<usize> {
        let i = bin_index(x, self.spacing.dx) - self.i0;
        let j = bin_index(y, self.spacing.dy) - self.j0;
        if i < 0 || j < 0 || i >= self.nx as i64 || j >= self.ny as i64 {
            return None;
        }
        let k = angle_index(theta, self.spacing.angles);
        Some((i as usize * self.ny + j as usize) * self.spacing.angles + k)
    }

    /// Bytes taken by one `f64` array over this grid.
    pub fn bytes_f64(&self) -> u64 {
        (self.nx as u64) * (self.ny as u64) * (self.spacing.angles as u64) * 8
    }

    /// Refuses with [`Error::TooMuchMemory`] when `copies` f64 arrays over this grid would
    /// exceed `limit` bytes.
    pub fn check_memory(&self, copies: u64, limit: u64, what: &str) -> Result<()> {
        let need = self.bytes_f64().saturating_mul(copies);
        if need > limit {
            return Err(Error::TooMuchMemory {
                what: format!(
                    "{what} on a {}×{}×{} grid ({copies} array(s) of f64)",
                    self.nx, self.ny, self.spacing.angles
                ),
                needed_mib: need as f64 / 1048576.0,
                limit_mib: limit as f64 / 1048576.0,
                hint: "; use a coarser [grid] (larger dx, dy or fewer angles) or raise --memory-limit".into(),
            });
        }
        Ok(())
    }

    /// True when both grids have the same spacing (bins line up), whatever their extents.
    pub fn same_spacing(&self, other: &Grid) -> bool {
        self.spacing == other.spacing
    }

    /// The smallest grid holding both.
    ///
    /// # Panics
    /// When the spacings differ.
    pub fn union(&self, other: &Grid) -> Grid {
        assert!(self.same_spacing(other), "expected equal spacings, got {:?} and {:?}", self.spacing, other.spacing);
        let i0 = self.i0.min(other.i0);
        let j0 = self.j0.min(other.j0);
        let i1 = (self.i0 + self.nx as i64).max(other.i0 + other.nx as i64);
        let j1 = (self.j0 + self.ny as i64).max(other.j0 + other.ny as i64);
        Grid { spacing: self.spacing, i0, nx: (i1 - i0) as usize, j0, ny: (j1 - j0) as usize }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn centred_bins() {
        assert_eq!(bin_index(0.0, 0.05), 0);
        assert_eq!(bin_index(0.024, 0.05), 0);
        assert_eq!(bin_index(0.026, 0.05), 1);
        assert_eq!(bin_index(-0.026, 0.05), -1);
        assert_eq!(angle_index(0.0, 50), 0);
        assert_eq!(angle_index(-1e-9, 50), 0);
        assert_eq!(angle_index(-PI, 50), 25);
        assert_eq!(angle_index(-2.0 * PI / 50.0, 50), 49);
    }

    #[test]
    fn covering_holds_bounds() {
        let b = Bounds { x_min: -0.31, x_max: 0.49, y_min: 0.0, y_max: 1.0 };
        let g = Grid::covering(Spacing::default(), &b, 0);
        assert_eq!(g.i0, -6);
        assert_eq!(g.nx, 6 + 10 + 1);
        assert!(g.locate(-0.31, 0.0, 0.0).is_some());
        assert!(g.locate(0.49, 1.0, 3.0).is_some());
        assert!(g.locate(0.53, 1.0, 3.0).is_none());
        assert!(g.check_memory(1, 1 << 20, "x").is_ok());
        assert!(g.check_memory(1, 100, "x").is_err());
    }
}
