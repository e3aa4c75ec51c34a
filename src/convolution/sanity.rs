//! Is a discrete convolution result trustworthy? Checked against what is known exactly.
//!
//! Repeated squaring amplifies the negative weights of [`super::Kernel::MomentCorrected`]
//! when the grid is coarse for the segments (a 1024-module chain at `dx = 4` ended with
//! positive and negative parts each `2.5·10^11` times the net mass), and any splatting kernel
//! collapses segments narrower than a bin into one bin. Both are detected from the result:
//! the mass in negative bins, and the mean squared distance from the origin `E|t|²` against the
//! chain's exact value ([`crate::manipulator::Chain::moments`], `O(states)`).
//!
//! Before any work, [`check_segments`] refuses segments that the grid cannot resolve: a
//! segment whose root-mean-square reach `sqrt(E|t|²)` is less than one bin (`max(Δx, Δy)`) is
//! binned into one or a few bins around the origin and its geometry is lost (the
//! 1024-module chain at `dx = 4` has 8-module segments of RMS reach 1.5: bilinear splatting put
//! all its mass into one bin).

use crate::error::{Error, Result};
use crate::histogram::Histogram;
use crate::manipulator::Chain;
use crate::moments::Moments;

/// Largest accepted ratio of the mass in negative bins to the net mass. Resolved grids give
/// `10^-6` or less (docs/BENCHMARKS-discrete.md); the moment-corrected kernel on a sparse,
/// spiky density gives a few percent (0.086 for a 3-truss binary chain in 1-module segments
/// at `dx = 0.05`); amplified garbage gives 2.6 (64 modules at `dx = 4`) and more.
pub const MAX_NEGATIVE_MASS: f64 = 0.25;

/// Largest accepted relative error of `E|t|²` beyond the blur the kernels add (one bin's
/// variance, `(Δx² + Δy²)/12`, per convolution and once for the binning).
pub const MAX_SECOND_MOMENT_ERROR: f64 = 0.25;

/// Smallest accepted ratio of a segment's RMS reach `sqrt(E|t|²)` to the bin size `max(Δx, Δy)`.
pub const MIN_SEGMENT_REACH_BINS: f64 = 1.0;

/// Refuses, before any work, segments that are too small for the grid: each segment's RMS
/// reach `sqrt(E|t|²)` (exact, from its moments) must be at least [`MIN_SEGMENT_REACH_BINS`]
/// bins of `spacing` (the grid the segments are enumerated on).
///
/// # Errors
/// [`Error::InvalidValue`] (field `grid`) naming the segment length, its reach and the bin size.
pub fn check_segments<'a>(segments: impl IntoIterator<Item = &'a Chain>, spacing: crate::grid::Spacing) -> Result<()> {
    let bin = spacing.dx.max(spacing.dy);
    for seg in segments {
        let reach = seg.moments().second.max(0.0).sqrt();
        if reach < MIN_SEGMENT_REACH_BINS * bin {
            return Err(Error::invalid(
                "discrete convolution",
                "grid",
                format!(
                    "is too coarse for the chain: its {}-module segments reach only {reach:.4} (RMS) on bins of \
                     {bin} (at least {MIN_SEGMENT_REACH_BINS} bin needed), so binning would lose their shape; use a \
                     finer [grid], longer segments (--segment), --refine, or --method sample or hermite",
                    seg.len()
                ),
            ));
        }
    }
    Ok(())
}

/// The value mass, the mass of the negative values and the mean squared reach `E|t|²` (as
/// [`Moments::of_histogram`]`(h).second`) of `h`, in one pass over the values, in parallel
/// over x rows whose sums are added in order (the three were five passes, a tenth of a
/// refined run).
fn mass_negative_second(h: &Histogram) -> (f64, f64, f64) {
    use rayon::prelude::*;
    let g = &h.grid;
    let values = h.values.as_standard_layout();
    let flat = values.as_slice().expect("standard layout");
    let plane = g.ny * g.n_theta();
    let parts: Vec<(f64, f64, f64)> = if plane == 0 {
        Vec::new()
    } else {
        flat.par_chunks(plane)
            .enumerate()
            .map(|(i, p)| {
                let x = g.x_centre(i);
                p.chunks_exact(g.n_theta()).enumerate().fold((0.0, 0.0, 0.0), |(t, n, s), (j, row)| {
                    let y = g.y_centre(j);
                    let (rt, rn) = row.iter().fold((0.0, 0.0), |(a, b), &v| (a + v, b + v.min(0.0)));
                    (t + rt, n + rn, s + rt * (x * x + y * y))
                })
            })
            .collect()
    };
    let (tot, neg, second) = parts.iter().fold((0.0, 0.0, 0.0), |a, b| (a.0 + b.0, a.1 + b.1, a.2 + b.2));
    let vol = g.bin_volume();
    (tot * vol, -neg * vol, second / tot)
}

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
    let (net, neg, got) = mass_negative_second(h);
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::{Grid, Spacing};

    /// The one-pass mass, negative mass and `E|t|²` equal the histogram's own measures (and
    /// the moments' second moment) on a grid off the origin with negative values, in the
    /// standard layout and in another one.
    #[test]
    fn one_pass_matches_the_separate_measures() {
        let g = Grid { spacing: Spacing { dx: 0.05, dy: 0.04, angles: 12 }, i0: -5, nx: 9, j0: 2, ny: 7 };
        let mut h = Histogram::zeros(g);
        for (n, v) in h.values.iter_mut().enumerate() {
            let k = (n as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15) >> 50;
            *v = (k % 17) as f64 - 4.0;
        }
        let check = |h: &Histogram| {
            let (net, neg, second) = mass_negative_second(h);
            assert!((net - h.value_mass()).abs() < 1e-12 * h.value_mass().abs());
            assert!((neg - h.negative_value_mass()).abs() < 1e-12 * h.negative_value_mass());
            let want = Moments::of_histogram(h).second;
            assert!((second - want).abs() < 1e-12 * want.abs(), "{second} vs {want}");
        };
        check(&h);
        // The same values in θ-major memory order.
        let mut t = ndarray::Array3::<f64>::zeros(ndarray::ShapeBuilder::f((g.nx, g.ny, g.n_theta())));
        t.assign(&h.values);
        check(&Histogram { values: t, ..h.clone() });
    }

    /// A segment reaching exactly one bin is accepted, one reaching less is refused with its
    /// length, reach and the bin size; the first segment that fails is named (cargo-mutants
    /// `41:5`, `44:18`: only the CLI tests refused a coarse grid).
    #[test]
    fn segments_must_reach_one_bin() {
        // One state at (0, 0.5): E|t|² = 0.25 exactly, an RMS reach of 0.5.
        let one = Chain::repeat(crate::manipulator::Module::revolute("r", 0.5, &[0.0]).unwrap(), 1);
        let two = Chain::repeat(crate::manipulator::Module::revolute("r", 0.5, &[0.0]).unwrap(), 2);
        let spacing = |dx: f64| Spacing { dx, dy: 0.25, angles: 8 };
        assert!(check_segments([&one], spacing(0.5)).is_ok());
        let msg = check_segments([&two, &one], spacing(0.6)).unwrap_err().to_string();
        for part in ["grid", "1-module segments", "0.5000", "bins of 0.6"] {
            assert!(msg.contains(part), "{part:?} missing from: {msg}");
        }
        assert!(check_segments([&two], spacing(0.6)).is_ok(), "two modules reach 1.0");
    }

    /// Three bins at x = −0.1, 0, 0.1: a result is accepted when its negative mass is below
    /// [`MAX_NEGATIVE_MASS`] of the net and its `E|t|²` near the exact one; each failure is
    /// refused with its own message, an infinite or zero mass as a mass problem (cargo-mutants
    /// `97:5`, `104:*`: only the CLI tests saw a refusal).
    #[test]
    fn results_are_refused_for_negative_mass_spread_or_a_bad_total() {
        let g = Grid { spacing: Spacing { dx: 0.1, dy: 0.1, angles: 1 }, i0: -1, nx: 3, j0: 0, ny: 1 };
        let hist = |v: [f64; 3]| Histogram {
            values: ndarray::Array3::from_shape_vec((3, 1, 1), v.to_vec()).unwrap(),
            ..Histogram::zeros(g)
        };
        let exact = |second: f64| Moments { second, ..Moments::identity() };
        // E|t|² = 0.02/3 here; the blur allowance of one convolution is 2·(0.02/12).
        assert!(check_result(&hist([1.0, 1.0, 1.0]), &exact(0.02 / 3.0), 1).is_ok());
        let msg = |v, second| check_result(&hist(v), &exact(second), 1).unwrap_err().to_string();
        // Negative bins: 0.3 of a net 1 (second moment right), and 0.2 of it accepted.
        let second = 0.013; // (1·0.01 − 0.3·0 + 0.3·0.01) / 1
        assert!(
            msg([1.0, -0.3, 0.3], second).contains("negative bins carry 3.000e-1"),
            "{}",
            msg([1.0, -0.3, 0.3], second)
        );
        assert!(check_result(&hist([1.0, -0.2, 0.2]), &exact(0.012), 1).is_ok());
        // Exactly MAX_NEGATIVE_MASS of the net is still accepted (0.25 is exact in binary).
        assert!(check_result(&hist([1.0, -0.25, 0.25]), &exact(0.0125), 1).is_ok());
        // An infinite or non-positive total is a mass problem, not a spread one.
        assert!(msg([f64::INFINITY, 1.0, 1.0], 0.01).contains("net mass"));
        assert!(msg([-1.0, 0.0, 0.0], 0.01).contains("net mass"));
        assert!(msg([0.0, 0.0, 0.0], 0.01).contains("net mass"));
        // The spread: E|t|² = 0.00667 against an exact 0.02 is off by far more than 25% + blur.
        assert!(msg([1.0, 1.0, 1.0], 0.02).contains("mean squared reach"));
        // The spread's allowance at its edge: |E|t|² − want| ≤ 0.25·want + blur, the blur
        // (Δx² + Δy²)/12 per convolution and once for the binning. With 3 convolutions the
        // blur is 4·0.02/12 = 0.00667, so want ≤ (0.00667 + 0.00667)/0.75 = 0.01778 passes
        // (cargo-mutants `115:*`, the blur's arithmetic).
        let three = |second| check_result(&hist([1.0, 1.0, 1.0]), &exact(second), 3);
        assert!(three(0.0176).is_ok());
        assert!(three(0.0180).unwrap_err().to_string().contains("blur 6.667e-3"));
    }
}
