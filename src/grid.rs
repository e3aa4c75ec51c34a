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

/// Largest magnitude of a bin index (`2^40`): every grid's indices `i0..i0+nx` lie within
/// `±MAX_INDEX`, so index sums never overflow `i64` and bin centres `i·Δx` are exact in `f64`.
/// Coordinates farther than `MAX_INDEX` bins from the origin are refused, naming the value.
pub const MAX_INDEX: i64 = 1 << 40;

/// Most bins a grid may have (`2^31 − 1`, 16 GiB of `f64`): the binning kernels use 32-bit
/// flat indices. Larger grids are refused by [`Grid::new`] whatever the memory limit.
pub const MAX_BINS: usize = i32::MAX as usize;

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
    /// Checks that the spacing is finite and positive, that there is at least one angle and
    /// that the bin volume `Δx·Δy·Δθ` and the reciprocals `1/Δx`, `1/Δy` are finite and
    /// positive (`dx = 1e-300` is refused here, not as a NaN density later).
    ///
    /// # Errors
    /// [`Error::InvalidValue`] naming `context` and the field.
    pub fn validate(&self, context: &str) -> Result<()> {
        for (name, v) in [("dx", self.dx), ("dy", self.dy)] {
            if !(v.is_finite() && v > 0.0) {
                return Err(Error::invalid(context, name, format!("must be a finite positive length, got {v}")));
            }
            if !(1.0 / v).is_finite() || !(1e-150..=1e150).contains(&v) {
                return Err(Error::invalid(context, name, format!("must lie within 1e-150..=1e150, got {v}")));
            }
        }
        if self.angles == 0 {
            return Err(Error::invalid(context, "angles", "must be at least 1, got 0"));
        }
        if self.angles > MAX_BINS {
            return Err(Error::invalid(context, "angles", format!("must be at most {MAX_BINS}, got {}", self.angles)));
        }
        let v = self.dx * self.dy * self.dtheta();
        if !(v.is_normal() && v > 0.0) {
            return Err(Error::invalid(
                context,
                "dx",
                format!("gives a bin volume dx·dy·dθ = {v:e}, which is not a normal positive number"),
            ));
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
///
/// Saturates at `i64::MIN`/`i64::MAX` (NaN gives 0) for coordinates beyond `i64`; use
/// [`checked_bin_index`] where the coordinate is not known to lie on a valid grid.
///
/// Bins are centred on multiples of the spacing ([conventions, "Grids and bins"](../docs/conventions.md#grids-and-bins)):
///
/// ```
/// use wsdensity::grid::{angle_index, bin_index};
/// assert_eq!([-0.026, -0.024, 0.0, 0.024, 0.026, 0.074, 0.076].map(|x| bin_index(x, 0.05)), [-1, 0, 0, 0, 1, 1, 2]);
/// // 50 angles of 7.2°: bin 0 holds [−3.6°, 3.6°), angles wrap.
/// let deg = std::f64::consts::PI / 180.0;
/// assert_eq!([-3.5 * deg, 3.7 * deg, -3.7 * deg, 180.0 * deg].map(|t| angle_index(t, 50)), [0, 1, 49, 25]);
/// ```
pub fn bin_index(v: f64, d: f64) -> i64 {
    (v * (1.0 / d) + 0.5).floor() as i64
}

/// [`bin_index`], or an error naming `what` when the index is not finite or lies beyond
/// [`MAX_INDEX`] (for example `x = 1e19` at `Δx = 0.05`).
///
/// # Errors
/// [`Error::GridTooLarge`].
pub fn checked_bin_index(v: f64, d: f64, what: &str) -> Result<i64> {
    let f = (v * (1.0 / d) + 0.5).floor();
    if !(f.is_finite() && f.abs() <= MAX_INDEX as f64) {
        return Err(Error::GridTooLarge {
            context: what.to_string(),
            reason: format!(
                "coordinate {v:e} is {:.3e} bins of {d} from the origin, beyond the supported {MAX_INDEX} (2^40) bins",
                v / d
            ),
        });
    }
    Ok(f as i64)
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
    /// A grid, checked: the spacing is valid ([`Spacing::validate`]), `nx, ny ≥ 1`, every index
    /// lies within `±`[`MAX_INDEX`] and the bin count `nx·ny·Nθ` is at most [`MAX_BINS`]. All
    /// grid arithmetic of the library goes through here, so no later product or sum overflows.
    ///
    /// # Errors
    /// [`Error::InvalidValue`] for a bad spacing or an empty extent, [`Error::GridTooLarge`]
    /// for indices or bin counts out of range.
    pub fn new(spacing: Spacing, i0: i64, nx: usize, j0: i64, ny: usize) -> Result<Grid> {
        spacing.validate("grid")?;
        if nx == 0 || ny == 0 {
            return Err(Error::invalid("grid", "nx", format!("has an empty extent nx = {nx}, ny = {ny}")));
        }
        let too_large = |reason: String| Error::GridTooLarge { context: "grid".into(), reason };
        for (name, first, n) in [("x", i0, nx), ("y", j0, ny)] {
            let last = i64::try_from(n).ok().and_then(|n| first.checked_add(n - 1));
            match last {
                Some(last) if first.abs() <= MAX_INDEX && last.abs() <= MAX_INDEX => {}
                _ => {
                    return Err(too_large(format!(
                        "{name} bins {first} + 0..{n} reach beyond the supported index range ±{MAX_INDEX} (2^40)"
                    )));
                }
            }
        }
        let bins = nx.checked_mul(ny).and_then(|b| b.checked_mul(spacing.angles));
        match bins {
            Some(b) if b <= MAX_BINS => Ok(Grid { spacing, i0, nx, j0, ny }),
            _ => Err(too_large(format!(
                "{nx}×{ny}×{} = {:.3e} bins ({:.1} MiB of f64) exceeds the fixed limit of {MAX_BINS} (2^31 − 1) \
                 bins per grid, which --memory-limit does not raise; use a coarser [grid] (larger dx, dy or \
                 fewer angles)",
                spacing.angles,
                nx as f64 * ny as f64 * spacing.angles as f64,
                nx as f64 * ny as f64 * spacing.angles as f64 * 8.0 / 1048576.0
            ))),
        }
    }

    /// The grid whose bins hold every position in `bounds`, padded by `pad` bins on each side
    /// (one bin of padding absorbs rounding differences between kernels).
    ///
    /// # Errors
    /// [`Error::GridTooLarge`] when a bound is not finite, lies beyond [`MAX_INDEX`] bins or
    /// the grid would have more than [`MAX_BINS`] bins; as [`Grid::new`] otherwise.
    pub fn covering(spacing: Spacing, bounds: &Bounds, pad: i64) -> Result<Grid> {
        spacing.validate("grid")?;
        let pad = pad.clamp(0, 1 << 20);
        let i0 = checked_bin_index(bounds.x_min, spacing.dx, "positions (x_min)")? - pad;
        let i1 = checked_bin_index(bounds.x_max, spacing.dx, "positions (x_max)")? + pad;
        let j0 = checked_bin_index(bounds.y_min, spacing.dy, "positions (y_min)")? - pad;
        let j1 = checked_bin_index(bounds.y_max, spacing.dy, "positions (y_max)")? + pad;
        if i1 < i0 || j1 < j0 {
            return Err(Error::invalid("grid", "bounds", format!("are empty: {bounds:?}")));
        }
        Grid::new(spacing, i0, (i1 - i0 + 1) as usize, j0, (j1 - j0 + 1) as usize)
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

    /// Bytes taken by one `f64` array over this grid (saturating: never overflows).
    pub fn bytes_f64(&self) -> u64 {
        (self.nx as u64).saturating_mul(self.ny as u64).saturating_mul(self.spacing.angles as u64).saturating_mul(8)
    }

    /// Refuses with [`Error::TooMuchMemory`] when `copies` f64 arrays over this grid would
    /// exceed `limit` bytes.
    ///
    /// # Errors
    /// [`Error::TooMuchMemory`], naming `what` and the grid's shape.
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
    /// # Errors
    /// [`Error::GridTooLarge`] when the union has more than [`MAX_BINS`] bins or an extent
    /// beyond [`MAX_INDEX`] (both grids must come from [`Grid::new`]).
    ///
    /// # Panics
    /// When the spacings differ.
    pub fn union(&self, other: &Grid) -> Result<Grid> {
        assert!(self.same_spacing(other), "expected equal spacings, got {:?} and {:?}", self.spacing, other.spacing);
        let end = |g: &Grid, first: i64, n: usize| {
            i64::try_from(n).ok().and_then(|n| first.checked_add(n)).ok_or_else(|| Error::GridTooLarge {
                context: "grid".into(),
                reason: format!("extent {first} + {n} overflows ({:?})", g),
            })
        };
        let i0 = self.i0.min(other.i0);
        let j0 = self.j0.min(other.j0);
        let i1 = end(self, self.i0, self.nx)?.max(end(other, other.i0, other.nx)?);
        let j1 = end(self, self.j0, self.ny)?.max(end(other, other.j0, other.ny)?);
        let span = |a: i64, b: i64| {
            b.checked_sub(a).and_then(|d| usize::try_from(d).ok()).ok_or_else(|| Error::GridTooLarge {
                context: "grid".into(),
                reason: format!("index span {a}..{b} overflows"),
            })
        };
        Grid::new(self.spacing, i0, span(i0, i1)?, j0, span(j0, j1)?)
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
        let g = Grid::covering(Spacing::default(), &b, 0).unwrap();
        assert_eq!(g.i0, -6);
        assert_eq!(g.nx, 6 + 10 + 1);
        assert!(g.locate(-0.31, 0.0, 0.0).is_some());
        assert!(g.locate(0.49, 1.0, 3.0).is_some());
        assert!(g.locate(0.53, 1.0, 3.0).is_none());
        assert!(g.check_memory(1, 1 << 20, "x").is_ok());
        assert!(g.check_memory(1, 100, "x").is_err());
    }

    /// Issue 8, defects 1–3: coordinates whose bin index overflows, saturating indices, a tiny
    /// dx with a NaN bin volume and grids past 2^31 bins are refused, not panics or garbage.
    #[test]
    fn grid_arithmetic_is_checked() {
        let s = Spacing::default();
        for (lo, hi) in [(0.0, 1e19), (-1e300, 1e300), (0.0, f64::INFINITY), (f64::NAN, 0.0), (0.0, 1e18)] {
            let b = Bounds { x_min: lo, x_max: hi, y_min: 0.0, y_max: 1.0 };
            let e = Grid::covering(s, &b, 1).unwrap_err();
            assert!(matches!(e, Error::GridTooLarge { .. }), "{lo} {hi}: {e}");
        }
        // 2e5 × 2e5 × 50 bins: indices fine, count past 2^31.
        let b = Bounds { x_min: -5000.0, x_max: 5000.0, y_min: -5000.0, y_max: 5000.0 };
        let e = Grid::covering(s, &b, 1).unwrap_err().to_string();
        assert!(e.contains("2^31"), "{e}");
        assert!(Grid::new(s, i64::MAX - 1, 3, 0, 1).is_err());
        assert!(Grid::new(s, 0, usize::MAX, 0, usize::MAX).is_err());
        assert!(Grid::new(s, 0, 0, 0, 1).is_err());
        for dx in [1e-300, 1e-160, 5e-324, 1e300] {
            assert!(Spacing { dx, ..s }.validate("t").is_err(), "{dx}");
        }
        let g = Grid::new(s, -3, 7, 2, 4).unwrap();
        assert_eq!(g.union(&Grid::new(s, 10, 2, -1, 1).unwrap()).unwrap(), Grid::new(s, -3, 15, -1, 7).unwrap());
    }
}
