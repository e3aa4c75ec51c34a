//! The hot-loop form of the bin rule, shared by every kernel that bins frames.
//!
//! `i = floor(x·(1/Δx) + 1/2) − i0`, with the reciprocal precomputed (this is the rule of
//! [`crate::grid::bin_index`], which uses the same arithmetic). Angles: the caller supplies
//! θ in `[−16π, 16π)` (a sum of up to sixteen wrapped angles); `k = floor(θ/Δθ + 1/2) mod Nθ`
//! is found by truncating the positive `θ/Δθ + 1/2 + 8Nθ` and a small lookup table for the `mod`.

use crate::grid::Grid;

/// Precomputed constants turning a frame into a flat bin index on one grid.
#[derive(Debug, Clone)]
pub struct Binner {
    inv_dx: f64,
    inv_dy: f64,
    inv_dt: f64,
    off_x: f64,
    off_y: f64,
    off_t: f64,
    nx: usize,
    ny: usize,
    nt: usize,
    wrap: Vec<u32>,
}

impl Binner {
    /// The binner of a grid.
    pub fn new(grid: &Grid) -> Binner {
        let nt = grid.spacing.angles;
        Binner {
            inv_dx: 1.0 / grid.spacing.dx,
            inv_dy: 1.0 / grid.spacing.dy,
            inv_dt: nt as f64 / (2.0 * std::f64::consts::PI),
            off_x: 0.5 - grid.i0 as f64,
            off_y: 0.5 - grid.j0 as f64,
            off_t: 0.5 + 8.0 * nt as f64,
            nx: grid.nx,
            ny: grid.ny,
            nt,
            wrap: (0..16 * nt + 2).map(|k| (k % nt) as u32).collect(),
        }
    }

    /// The flat index of `(x, y, θ)`, θ in `[−16π, 16π)`, for a position known to lie inside
    /// the grid (positions outside are clamped to the border bins, never out of bounds).
    #[inline(always)]
    pub fn index(&self, x: f64, y: f64, theta: f64) -> usize {
        let i = ((x * self.inv_dx + self.off_x) as usize).min(self.nx - 1);
        let j = ((y * self.inv_dy + self.off_y) as usize).min(self.ny - 1);
        let t = ((theta * self.inv_dt + self.off_t) as usize).min(self.wrap.len() - 1);
        (i * self.ny + j) * self.nt + self.wrap[t] as usize
    }
}
