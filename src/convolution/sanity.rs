//! Is a discrete convolution result trustworthy? Checked against what is known exactly.
//!
//! Repeated squaring amplifies the negative weights of [`super::Kernel::MomentCorrected`]
//! when the grid is coarse for the segments (a 1024-module chain at `dx = 4` ended with
//! positive and negative parts each `2.5·10^11` times the net mass), and any splatting kernel
//! collapses segments narrower than a bin into one bin. Both are detected from the result:
//! the mass in negative bins, and the mean squared distance from the origin `E|t|²` against the
//! chain's exact value ([`crate::manipulator::Chain::moments`], `O(states)`).

use crate::error::{Error, Result};
use crate::histogram::Histogram;
use crate::moments::Moments;

/// Largest accepted ratio of the mass in negative bins to the net mass.
pub const MAX_NEGATIVE_MASS: f64 = 0.01;

/// Largest accepted relative error of `E|t|²` beyond the blur the kernels add (one bin's
/// variance, `(Δx² + Δy²)/12`, per convolution and once for the binning).
pub const MAX_SECOND_MOMENT_ERROR: f64 = 0.25;

/// Refuses a discrete-convolution result whose negative mass or spread shows that the grid is
/// too coarse for the chain: `exact` are the chain's exact moments, `convolutions` the number
/// of convolutions performed.
///
/// # Errors
/// [`Error::InvalidValue`] (field `grid`) saying what was measured and what to do instead.
pub fn check_result(h: &Histogram, exact: &Moments, convolutions: usize) -> Result<()> {
    let s = h.grid.spacing;
    let advice = format!(
        "the grid (dx = {}, dy = {}) is too coarse for the chain's segments; use a finer [grid], \
         --refine, or --method sample or hermite",
        s.dx, s.dy
    );
    let net = h.value_mass();
    let neg = h.negative_value_mass();
    if !(net > 0.0 && net.is_finite()) || neg > MAX_NEGATIVE_MASS * net {
        return Err(Error::invalid(
            "discrete convolution",
            "grid",
            format!(
                "gave a result whose negative bins carry {:.3e} times its net mass {net:.3e} \
                 (more than {MAX_NEGATIVE_MASS}): {advice}",
                neg / net.abs().max(f64::MIN_POSITIVE)
            ),
        ));
    }
    let got = Moments::of_histogram(h).second;
    let blur = (s.dx * s.dx + s.dy * s.dy) / 12.0 * (convolutions as f64 + 1.0);
    let want = exact.second;
    let within = (got - want).abs() <= MAX_SECOND_MOMENT_ERROR * want + blur; // false for NaN
    if !within {
        return Err(Error::invalid(
            "discrete convolution",
            "grid",
            format!(
                "gave a mean squared reach E|t|² = {got:.4e}, but the chain's exact value is {want:.4e} \
                 (off by more than {MAX_SECOND_MOMENT_ERROR} of it plus the kernels' blur {blur:.3e}): {advice}"
            ),
        ));
    }
    Ok(())
}
