//! The Hermite steps of the workspace pipeline ([`crate::workspace`]): fitting a segment,
//! powers of it reduced after every product, and the series of a whole chain of segment runs.

use super::scale_rule::{Moments, RECOMMENDED_FIT_SPACING, Truncation, reduce};
use super::series::{Series, Sizes};
use super::{Scale, resolve_scale};
use crate::enumerate::{EnumerateOptions, check_enumerable, enumerate, for_each_frame_chunk};
use crate::error::{Error, Result};
use crate::manipulator::Chain;
use crate::powers::binary_power;

/// The exact Hermite–Fourier fit of every end frame of `chain` (no binning), chunk by chunk;
/// `opts.memory_limit` is not used (no grid is held).
///
/// # Errors
/// Too many configurations to enumerate; a bad scale or sizes.
///
/// # Panics
/// Never: a chain has at least one frame, so a partial fit always exists.
pub fn fit_chain(chain: &Chain, sizes: Sizes, scale: Scale, opts: &EnumerateOptions) -> Result<Series> {
    check_enumerable(chain, opts.max_configurations)?;
    let l = resolve_scale(scale, sizes, || chain.moments(), "Hermite fit")?;
    let mut total: Option<Series> = None;
    let mut err = None;
    for_each_frame_chunk(chain, 1 << 21, opts.progress, |frames| {
        if err.is_some() {
            return;
        }
        match Series::fit_frames(frames, sizes, Scale::Fixed(l)) {
            Ok(s) => match &mut total {
                None => total = Some(s),
                Some(t) => {
                    *t.a_mut() += s.a();
                    *t.b_mut() += s.b();
                }
            },
            Err(e) => err = Some(e),
        }
    });
    if let Some(e) = err {
        return Err(e);
    }
    Ok(total.expect("a chain has at least one frame"))
}

/// The fit of `segment` used by the pipeline: to its exact frames ([`fit_chain`]), or by
/// bin-centre quadrature to its exact histogram on [`RECOMMENDED_FIT_SPACING`] (about 100×
/// faster at N = 60, within 0.3–0.5% of the frame fit in coefficients;
/// [the accuracy study](../../docs/ACCURACY-hermite.md)).
///
/// # Errors
/// Too many configurations to enumerate; the memory limit; a bad scale or sizes.
pub fn fit_segment(
    segment: &Chain,
    sizes: Sizes,
    scale: Scale,
    exact_frames: bool,
    opts: &EnumerateOptions,
) -> Result<Series> {
    if exact_frames {
        return fit_chain(segment, sizes, scale, opts);
    }
    let l = resolve_scale(scale, sizes, || segment.moments(), "Hermite fit")?;
    let h = enumerate(segment, RECOMMENDED_FIT_SPACING, opts)?;
    Series::fit_histogram(&h, sizes, Scale::Fixed(l))
}

/// `s^b` by [`binary_power`] (≤ 2·log2 b convolutions), each product reduced to `cut` terms
/// (when given) with `how`, using the exact moments `m` of that partial product for the
/// projection scale.
///
/// # Errors
/// [`Error::InvalidValue`] for `b = 0`.
pub fn power_reduced(s: &Series, m: &Moments, b: u64, cut: Option<Sizes>, how: Truncation) -> Result<Series> {
    if b == 0 {
        return Err(Error::invalid("Hermite power", "times", "must be at least 1, got 0"));
    }
    let product = |x: &(Series, Moments), y: &(Series, Moments)| -> Result<(Series, Moments)> {
        Ok(reduced_product(x, y, cut, how))
    };
    Ok(binary_power(&(s.clone(), *m), b, product)?.0)
}

/// `x * y` with its exact moments, reduced to `cut` terms (when given) with `how`.
pub(crate) fn reduced_product(
    x: &(Series, Moments),
    y: &(Series, Moments),
    cut: Option<Sizes>,
    how: Truncation,
) -> (Series, Moments) {
    let mut c = super::convolve(&x.0, &y.0).normalised();
    let moments = x.1.compose(&y.1);
    if let Some(sizes) = cut {
        c = reduce(&c, sizes, how, &moments);
    }
    (c, moments)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::{Grid, Spacing};
    use crate::manipulator::{Module, linspace};

    fn truss_chain(states: usize, n: usize) -> Chain {
        let l = linspace(states, 0.15, 0.25);
        Chain::repeat(Module::truss("vgt", 0.2, &l, &l, &l, false).unwrap(), n)
    }

    #[test]
    fn power_reduced_matches_hermite_power() {
        let chain = truss_chain(2, 2);
        let sizes = Sizes::cube(6);
        let s = fit_chain(&chain, sizes, Scale::Auto, &EnumerateOptions::default()).unwrap();
        let m = chain.moments();
        for b in [1u64, 2, 3, 5] {
            let ours = power_reduced(&s, &m, b, None, Truncation::Project).unwrap();
            let theirs = crate::hermite::power(&s, b, None).unwrap();
            let g = Grid { spacing: Spacing { dx: 0.1, dy: 0.1, angles: 8 }, i0: -10, nx: 21, j0: -5, ny: 21 };
            let (a, c) = (ours.bin_averages(&g), theirs.bin_averages(&g));
            assert!(a.relative_l1(&c) < 1e-10, "b = {b}");
            assert!((ours.log_mass() - theirs.log_mass()).abs() < 1e-10);
        }
        // With a cut, every result has the cut sizes.
        let r = power_reduced(&s, &m, 4, Some(Sizes::cube(6)), Truncation::Project).unwrap();
        assert_eq!(r.sizes(), Sizes::cube(6));
        assert!(power_reduced(&s, &m, 0, None, Truncation::Project).is_err());
    }
}
