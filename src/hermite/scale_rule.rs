//! Scale rules for pipelines: moments of SE(2) distributions under composition, and the
//! recommended settings (measured in [ACCURACY-hermite.md](../../docs/ACCURACY-hermite.md), `examples/hermite_accuracy.rs`).
//!
//! For independent `g1 = (t1, θ1)`, `g2 = (t2, θ2)` and `g = g1·g2 = (t1 + R(θ1) t2, θ1 + θ2)`,
//! writing translations as complex numbers, `z = E[e^{iθ}]`, `μ = E[t]`,
//! `v = E[conj(t) e^{iθ}]`, `s = E|t|²`:
//!
//! `z = z1 z2`, `μ = μ1 + z1 μ2`, `v = v1 z2 + v2`, `s = s1 + s2 + 2 Re(v1 μ2)`
//!
//! (`E[t1 · R(θ1) t2] = Re(E[conj(t1) e^{iθ1}] E[t2])`). So the second moment of a power of a
//! segment, which the scale of the result must cover, follows from the segment's moments.

use super::series::Sizes;
use crate::grid::Spacing;
pub use crate::moments::Moments;

/// Scale of a segment's fit for a pipeline that composes `factors` copies of it and wants the
/// result well represented by `sizes` terms at the result's scale `sqrt(factors)·L` (the scale
/// a binary power reaches): `L = `[`super::AUTO_FACTOR`]` · sqrt(E_B[x²+y²] / N) / sqrt(factors)` with
/// `E_B` the second moment of the `factors`-fold product ([`Moments::power`]), `N =
/// max(nx, ny)`. For `factors = 1` this is [`super::auto_scale`].
pub fn auto_scale_for(segment: &Moments, factors: u64, sizes: Sizes) -> f64 {
    let b = factors.max(1);
    super::auto_scale(segment.power(b).second, sizes) / (b as f64).sqrt()
}

/// Scale onto which a series of a composed result is best projected with `sizes` terms:
/// [`super::auto_scale`] of the result's second moment about the origin.
pub fn projection_scale(result: &Moments, sizes: Sizes) -> f64 {
    super::auto_scale(result.second, sizes)
}

/// How a composed result is brought back to fewer terms (the CLI's `--truncate`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Truncation {
    /// The paper's plain truncation at the result's own scale ([`super::Series::truncate`]).
    Plain,
    /// Orthogonal projection onto the sizes at [`projection_scale`] of the result's moments
    /// ([`super::Series::project`]); the default (never worse than [`Truncation::Plain`] in the
    /// study, and independent of the scale the segment was fitted at).
    #[default]
    Project,
}

/// Reduces `series` (a composed result whose distribution has moments `result`, e.g.
/// `segment.power(b)`) to `sizes` terms by `how`.
pub fn reduce(series: &super::Series, sizes: Sizes, how: Truncation, result: &Moments) -> super::Series {
    match how {
        Truncation::Plain => series.truncate(sizes),
        Truncation::Project => series.project(sizes, projection_scale(result, sizes)),
    }
}

/// Recommended number of Hermite terms a position axis (and Fourier terms) for the segment
/// fit in pipelines: on this 2-core machine the paper's 8-module square at N = 60 runs in
/// 0.75–1.2 s end to end with relative L1 (xy) 0.0036 untruncated and 0.0040 reduced back to
/// 60 terms; N = 40 runs in 0.23–0.29 s with 0.0040 untruncated and 0.027 reduced
/// (ACCURACY-hermite.md). The convolution costs `O(N^4)`: N = 60 is 0.6 s a product.
pub const RECOMMENDED_ORDER: usize = 60;

/// Recommended scale rule for a segment of which `count` copies are composed:
/// [`super::Scale::AutoFor`]` { factors: count }` (for the paper's square, `count = 2`).
pub fn recommended_scale(count: u64) -> super::Scale {
    super::Scale::AutoFor { factors: count.max(1) }
}

/// Recommended spacing of the fine exact histogram a segment is fitted from
/// ([`super::Series::fit_histogram`], bin centres): enumerating the paper's 16.7M-frame
/// segment on it takes about 0.1 s and the fit (N = 20) is within 5·10^-3 (relative L2 of the
/// coefficients) of the exact frame fit; its error is below the series' own truncation error
/// for every N measured (the 8-module square reaches 0.0036 at N = 60).
pub const RECOMMENDED_FIT_SPACING: Spacing = Spacing { dx: 0.02, dy: 0.02, angles: 200 };

#[cfg(test)]
mod tests {
    use super::*;
    use crate::spec::Spec;

    #[test]
    fn composed_moments_match_the_frames_of_the_chain() {
        let chain = Spec::paper().chain;
        let m1 = Moments::of_frames(&chain.slice(0..1).frames());
        let exact = Moments::of_frames(&chain.slice(0..3).frames());
        let composed = m1.power(3);
        assert!((composed.second - exact.second).abs() < 1e-12 * exact.second, "{composed:?} vs {exact:?}");
        assert!((composed.mean - exact.mean).norm() < 1e-12);
        assert!((composed.cross - exact.cross).norm() < 1e-12);
        assert!((composed.rotation - exact.rotation).norm() < 1e-12);
        // The histogram moments approach the exact ones.
        let h = crate::enumerate::enumerate(
            &chain.slice(0..3),
            Spacing { dx: 0.01, dy: 0.01, angles: 100 },
            &Default::default(),
        )
        .unwrap();
        let mh = Moments::of_histogram(&h);
        assert!((mh.second - exact.second).abs() < 1e-4 * exact.second, "{} vs {}", mh.second, exact.second);
        assert!((mh.mean - exact.mean).norm() < 1e-3);
        let sizes = Sizes::cube(20);
        assert!((auto_scale_for(&m1, 1, sizes) - super::super::auto_scale(m1.second, sizes)).abs() < 1e-15);
    }

    #[test]
    fn auto_for_one_factor_is_auto_and_plain_reduction_is_truncation() {
        let fr = Spec::paper().chain.slice(0..2).frames();
        let sizes = Sizes::cube(6);
        let a = super::super::Series::fit_frames(&fr, sizes, super::super::Scale::Auto).unwrap();
        let b = super::super::Series::fit_frames(&fr, sizes, recommended_scale(1)).unwrap();
        assert_eq!(a.scale(), b.scale());
        let c = super::super::Series::fit_frames(&fr, sizes, recommended_scale(2)).unwrap();
        let m = Moments::of_frames(&fr);
        assert!((c.scale() - auto_scale_for(&m, 2, sizes)).abs() < 1e-12);
        let sq = super::super::convolve(&c, &c);
        let small = Sizes::cube(4);
        assert_eq!(reduce(&sq, small, Truncation::Plain, &m.power(2)), sq.truncate(small));
        let p = reduce(&sq, small, Truncation::Project, &m.power(2));
        assert!((p.scale() - projection_scale(&m.power(2), small)).abs() < 1e-15);
    }
}
