//! Discrete convolution of histograms on SE(2) (Chirikjian & Ebert-Uphoff 1998; paper eq. 1).
//!
//! `(ρ1 * ρ2)(g) = ∫ ρ1(h) ρ2(h⁻¹g) dμ(h)`: `ρ1` is the base-side factor.
//!
//! ## Bin-centre model
//! Each bin is a point mass `m = value · ΔxΔyΔθ` at its centre. The product of two centres,
//! `(ξ, α)·(u, φ) = (ξ + R(α)u, α + φ)`, carries mass `m1·m2`. Its angle is again a bin centre
//! (centred bins: angle index `(k + l) mod Nθ`), so θ needs no splatting; its position is spread
//! onto the surrounding xy bins by a [`Kernel`] whose weights sum to one (mass is conserved
//! exactly). The output value is the collected mass divided by the bin volume.
//!
//! ## Output grid
//! [`output_grid`]: ρ1's index box widened on every side by `⌈r2/Δ⌉ + 1` bins, where `r2` is the
//! largest distance from the origin of a bin centre of ρ2's grid (the extent of ρ2 rotated by any
//! angle) and the extra bin holds the kernel's reach. Every product lands inside.
//!
//! ## Fast path and slow twin
//! [`convolve`] (FFT, `discrete.rs`) and [`convolve_direct`] (a plain double loop over non-empty
//! bin pairs, `direct.rs`) compute the same sum; tests hold them equal to 1e-10.
//!
//! ## Round-off
//! The FFT path adds absolute errors of order `ε·log2(P)·‖a‖₂‖b‖₂` per 2-D convolution
//! (`P` the FFT size). Per output angle the bound `τ_n = 8·ε·log2(P)·Σ_k ‖ρ1_k‖₂‖S_{k,n−k}‖₂` is
//! accumulated (`S` the splatted, rotated slices of ρ2); values with `|v| < τ_n` are set to 0
//! (they are indistinguishable from zero, and this keeps empty regions exactly empty and no
//! density negative). Values below `−τ_n` are *not* touched: they would be a real error and
//! show up in [`Histogram::negative_value_mass`]. The mass so removed is reported in
//! [`RoundOff`] and is at round-off level (tests assert `< 1e-13` relative), so the mass stays the
//! product of the masses to 1e-12 without any renormalisation.
//!
//! ## Accuracy
//! The bin-centre model blurs: in the weak sense each discretisation adds variance (Sheppard):
//! `Δ²/12` per axis for each factor's positions, `(Δθ·|u|)²/12` along the tangent for ρ1's
//! angles acting on ρ2's lever `u`, and bilinear splatting `Δ²/6` where a histogram bin only
//! holds `Δ²/12`. The error is second order in the bin size. Two cures:
//! - refinement: convolve histograms on [`Spacing::refined`] grids and [`coarsen`] the result
//!   (error falls ~4× per halving, cost grows ~16×);
//! - [`Kernel::MomentCorrected`]: a 3×3 splat whose first and second moments cancel the
//!   model's excess variance and the `−(Δθ²/24)·R(α)u` radial bias of ρ1's angle bins, at no
//!   extra cost (it has negative weights; see its docs).
//!
//! On the paper's example (8-module truss from the 4-module histogram, [BENCHMARKS-discrete.md](../../docs/BENCHMARKS-discrete.md))
//! bilinear splatting gives 3.0% (relative L1 of the xy-marginal) on the paper grid, 0.80% with
//! R = 2 and 0.22% with R = 4; the moment-corrected kernel 0.28% on the paper grid itself.
//!
//! ## Example
//! ```
//! use approx::assert_relative_eq;
//! use wsdensity::convolution::{Options, convolve};
//! use wsdensity::grid::{Grid, Spacing};
//! use wsdensity::histogram::Histogram;
//!
//! let grid = Grid { spacing: Spacing { dx: 0.05, dy: 0.05, angles: 8 }, i0: -2, nx: 5, j0: 0, ny: 3 };
//! let mut h = Histogram::zeros(grid);
//! h.values[[1, 2, 3]] = 2.0;
//! h.values[[4, 0, 7]] = 1.0;
//! let hh = convolve(&h, &h, &Options::default()).unwrap();
//! assert_relative_eq!(hh.mass(), h.mass() * h.mass(), max_relative = 1e-12);
//! assert_eq!(hh.negative_value_mass(), 0.0);
//! ```
//!
//! [`Spacing::refined`]: crate::grid::Spacing::refined

mod chains;
mod coarsening;
mod direct;
pub(crate) mod discrete;
pub mod exact_angles;
pub(crate) mod splat;

pub use chains::{chain, normalised, power, runs_coarsened};
pub use coarsening::{coarsen, coarsen_axes};
pub use direct::convolve_direct;
pub use discrete::{FftPlan, Scratch, convolve, convolve_theta_coarsened, convolve_with_report};
pub use splat::Kernel;

use crate::error::{Error, Result};
use crate::grid::{DEFAULT_MEMORY_LIMIT, Grid};
#[cfg(doc)]
use crate::histogram::Histogram;

/// Options for one convolution.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Options {
    /// How a product position is spread onto xy bins.
    pub kernel: Kernel,
    /// Memory limit in bytes for the output and the FFT work arrays together.
    pub memory_limit: u64,
    /// Worker threads for the FFT path (0: rayon's current pool size).
    pub threads: usize,
}

impl Default for Options {
    fn default() -> Self {
        Options { kernel: Kernel::Bilinear, memory_limit: DEFAULT_MEMORY_LIMIT, threads: 0 }
    }
}

/// What the round-off clamp did in one FFT convolution.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RoundOff {
    /// Largest round-off bound `τ_n` over the output angles (in value units).
    pub bound: f64,
    /// `Σ |v|·ΔxΔyΔθ` over the values set to zero, relative to the output mass.
    pub clamped_mass: f64,
    /// Number of bins set to zero that were not exactly zero.
    pub clamped_bins: usize,
}

/// Checks that two histograms can be convolved: equal `Δx`, `Δy` and `Nθ`.
///
/// # Errors
/// [`Error::Mismatch`] naming both spacings.
pub fn check_compatible(a: &Grid, b: &Grid) -> Result<()> {
    let (s, t) = (a.spacing, b.spacing);
    if s.dx != t.dx || s.dy != t.dy || s.angles != t.angles {
        return Err(Error::Mismatch(format!(
            "convolution needs equal bin spacings, but the base-side factor has Δx = {}, Δy = {}, Nθ = {} \
             and the distal factor has Δx = {}, Δy = {}, Nθ = {}",
            s.dx, s.dy, s.angles, t.dx, t.dy, t.angles
        )));
    }
    Ok(())
}

/// The reach `(Ox, Oy)` in bins of ρ2 rotated by any angle, plus one bin for the kernel.
pub(crate) fn reach(b: &Grid, kernel: Kernel) -> (i64, i64) {
    let s = b.spacing;
    let g = kernel.mean_scale(s.dtheta());
    let xs = [b.i0 as f64 * s.dx, (b.i0 + b.nx as i64 - 1) as f64 * s.dx];
    let ys = [b.j0 as f64 * s.dy, (b.j0 + b.ny as i64 - 1) as f64 * s.dy];
    let r2 = g * xs.iter().flat_map(|x| ys.iter().map(move |y| x * x + y * y)).fold(0.0f64, f64::max).sqrt();
    let ox = (r2 / s.dx * (1.0 + 1e-12)).ceil() as i64 + 1;
    let oy = (r2 / s.dy * (1.0 + 1e-12)).ceil() as i64 + 1;
    (ox, oy)
}

/// The grid of `a * b`: `a`'s index box widened by the reach of `b` rotated by any angle
/// (`⌈r2/Δ⌉ + 1` bins each side, `r2` the largest radius of `b`'s bin centres, times
/// `1 + Δθ²/24` for [`Kernel::MomentCorrected`]).
///
/// # Errors
/// [`Error::Mismatch`] when the spacings differ, [`Error::GridTooLarge`] when the widened
/// grid exceeds the index range or [`crate::grid::MAX_BINS`].
pub fn output_grid(a: &Grid, b: &Grid, kernel: Kernel) -> Result<Grid> {
    check_compatible(a, b)?;
    let (ox, oy) = reach(b, kernel);
    let grow = |first: i64, n: usize, o: i64| -> Option<(i64, usize)> {
        let o = o.clamp(0, crate::grid::MAX_INDEX);
        Some((first.checked_sub(o)?, n.checked_add(2 * o as usize)?))
    };
    let too_large = || crate::Error::GridTooLarge {
        context: "convolution output grid".into(),
        reason: format!("{a:?} widened by ({ox}, {oy}) bins overflows"),
    };
    let (i0, nx) = grow(a.i0, a.nx, ox).ok_or_else(too_large)?;
    let (j0, ny) = grow(a.j0, a.ny, oy).ok_or_else(too_large)?;
    Grid::new(a.spacing, i0, nx, j0, ny)
}

pub mod sanity;
#[cfg(test)]
mod tests;
