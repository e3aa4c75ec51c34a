//! The hot-loop form of the bin rule, shared by every kernel that bins frames.
//!
//! `i = floor(x·(1/Δx) + 1/2) − i0`, with the reciprocal precomputed (this is the rule of
//! [`crate::grid::bin_index`], which uses the same arithmetic). Angles: the caller supplies
//! any finite θ, folded by whole turns first ([`Binner::index`]), or θ in `[−2π, 2π)` as is
//! ([`Binner::index_near`]); `k = floor(θ/Δθ + 1/2) mod Nθ` is found by truncating the positive
//! `θ/Δθ + 1/2 + 8Nθ` and folding once.

use crate::grid::Grid;
use std::f64::consts::TAU;

/// Precomputed constants turning a frame into a flat bin index on one grid.
#[derive(Debug, Clone)]
pub struct Binner {
    inv_dx: f64,
    inv_dy: f64,
    inv_dt: f64,
    off_x: f64,
    off_y: f64,
    off_t: f64,
    max_i: i32,
    max_j: i32,
    ny: i32,
    nt: i32,
}

impl Binner {
    /// The binner of a grid.
    ///
    /// # Panics
    /// When the grid has more than 2^31 bins (callers check memory long before).
    pub fn new(grid: &Grid) -> Binner {
        let nt = grid.spacing.angles;
        assert!(grid.len() < i32::MAX as usize, "expected fewer than 2^31 bins, got {}", grid.len());
        Binner {
            inv_dx: 1.0 / grid.spacing.dx,
            inv_dy: 1.0 / grid.spacing.dy,
            inv_dt: nt as f64 / (2.0 * std::f64::consts::PI),
            off_x: 0.5 - grid.i0 as f64,
            off_y: 0.5 - grid.j0 as f64,
            off_t: 0.5 + 8.0 * nt as f64,
            max_i: grid.nx as i32 - 1,
            max_j: grid.ny as i32 - 1,
            ny: grid.ny as i32,
            nt: nt as i32,
        }
    }

    /// The flat index of `(x, y, θ)` for any finite θ (e.g. an unwrapped sum of many angles),
    /// for a position known to lie inside the grid. Positions outside are clamped to the border
    /// bins: the result is never out of bounds. θ is first folded by whole turns to within
    /// `[−π, π]` (rounding there only matters for frames on a bin edge), then binned as by
    /// [`Binner::index_near`]. Written without branches or tables so that loops vectorise.
    #[inline(always)]
    pub fn index(&self, x: f64, y: f64, theta: f64) -> usize {
        let t = theta - TAU * (theta * (1.0 / TAU) + 0.5).floor();
        self.index_near(x, y, t)
    }

    /// [`Binner::index`] for θ in `[−2π, 2π)` only (a sum of two wrapped angles), a little
    /// cheaper: the reduction modulo Nθ is two folds.
    #[inline(always)]
    pub fn index_near(&self, x: f64, y: f64, theta: f64) -> usize {
        let (i, j, raw) = self.raw(x, y, theta);
        self.flat(i, j, raw - 8 * self.nt)
    }

    /// Clamped x and y indices and the truncated, offset angle coordinate.
    #[inline(always)]
    fn raw(&self, x: f64, y: f64, theta: f64) -> (i32, i32, i32) {
        // The offsets make every in-grid value positive, so truncation is the floor. Clamping
        // in floating point first (NaN becomes 0 through `max`) makes the unchecked conversion
        // sound and lets the compiler use vector conversions.
        let fi = (x * self.inv_dx + self.off_x).max(0.0).min(self.max_i as f64);
        let fj = (y * self.inv_dy + self.off_y).max(0.0).min(self.max_j as f64);
        let ft = (theta * self.inv_dt + self.off_t).max(0.0).min(16.0 * self.nt as f64);
        // SAFETY: each value is finite and within [0, i32::MAX] after the clamps above.
        unsafe { (fi.to_int_unchecked::<i32>(), fj.to_int_unchecked::<i32>(), ft.to_int_unchecked::<i32>()) }
    }

    /// The flat index from x, y indices and an angle index within one turn of `0..Nθ`.
    #[inline(always)]
    fn flat(&self, i: i32, j: i32, mut k: i32) -> usize {
        k += if k < 0 { self.nt } else { 0 };
        k -= if k >= self.nt { self.nt } else { 0 };
        let k = k.clamp(0, self.nt - 1);
        ((i * self.ny + j) * self.nt + k) as usize
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::Spacing;

    #[test]
    fn agrees_with_grid_locate() {
        let g = Grid { spacing: Spacing { dx: 0.05, dy: 0.07, angles: 50 }, i0: -30, nx: 61, j0: -5, ny: 40 };
        let b = Binner::new(&g);
        let mut state = 12345u64;
        let mut next = || {
            state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        for _ in 0..100_000 {
            let x = -1.45 + 2.9 * next();
            let y = -0.3 + 2.6 * next();
            let t = -16.0 * std::f64::consts::PI + 32.0 * std::f64::consts::PI * next();
            assert_eq!(Some(b.index(x, y, t)), g.locate(x, y, t), "{x} {y} {t}");
            let t2 = t / 8.0;
            assert_eq!(Some(b.index_near(x, y, t2)), g.locate(x, y, t2), "{x} {y} {t2}");
        }
    }
}
