//! Chains of segments: powers by repeated squaring, and products of different segments.
//!
//! A chain of B identical modules has the density `ρ^{*B}` (paper §3.1): binary powers need at
//! most `2·⌊log2 B⌋` convolutions (squares `ρ, ρ², ρ⁴, …` reused). Powers of one series commute,
//! so their order does not matter; a chain of different segments is multiplied left to right,
//! base first: `((ρ1 * ρ2) * ρ3) * …`. With `truncate = Some(sizes)` every product is cut back
//! to `sizes` (the paper cuts to `N×N×N` after each convolution), otherwise sizes grow by
//! `D2` per convolution. Every product is renormalised, so `B = 1024` (`64^{3072}`-ish counts)
//! stays finite: the count lives in the log factor.

use super::convolver::Convolver;
use super::series::{Series, Sizes};
use crate::error::{Error, Result};
use crate::powers::binary_power;

/// `series^{*b}` with the process-wide plan cache.
///
/// # Errors
/// [`Error::InvalidValue`] when `b == 0` (the identity, a delta, is not a series), a
/// truncation size is zero or the result is degenerate ([`Series::check_density`]);
/// [`Error::TooMuchMemory`] when a step would exceed [`crate::grid::DEFAULT_MEMORY_LIMIT`]
/// ([`super::budget::check_power`], checked before any work: untruncated powers grow
/// `≈ b·N` terms per axis).
pub fn power(series: &Series, b: u64, truncate: Option<Sizes>) -> Result<Series> {
    power_with(super::convolver::global_convolver(), series, b, truncate)
}

/// [`power`] with an explicit plan cache; also returns nothing else (see [`power_counted`]).
///
/// # Errors
/// As [`power`].
pub fn power_with(conv: &Convolver, series: &Series, b: u64, truncate: Option<Sizes>) -> Result<Series> {
    power_counted(conv, series, b, truncate).map(|(s, _)| s)
}

/// [`power`] returning also the number of convolutions performed.
///
/// # Errors
/// As [`power`].
pub fn power_counted(conv: &Convolver, series: &Series, b: u64, truncate: Option<Sizes>) -> Result<(Series, usize)> {
    if b == 0 {
        return Err(Error::invalid("Hermite power", "modules", "must be at least 1, got 0"));
    }
    super::budget::check_power(series.sizes(), b, truncate, crate::grid::DEFAULT_MEMORY_LIMIT)?;
    let cut = |s: Series| match truncate {
        Some(z) => s.truncate(z),
        None => s,
    };
    let mut count = 0;
    let p = binary_power(&cut(series.clone()), b, |x, y| -> Result<Series> {
        count += 1;
        Ok(cut(conv.convolve(x, y)))
    })?;
    p.check_density(&format!("Hermite power {b}"))?;
    Ok((p, count))
}

/// The density of a chain of segments, base first: `((s1 * s2) * s3) * …`.
///
/// # Errors
/// [`Error::InvalidValue`] when `segments` is empty.
pub fn chain(segments: &[Series], truncate: Option<Sizes>) -> Result<Series> {
    let conv = super::convolver::global_convolver();
    let (first, rest) = segments
        .split_first()
        .ok_or_else(|| Error::invalid("Hermite chain", "segments", "must hold at least one series"))?;
    let cut = |s: Series| match truncate {
        Some(z) => s.truncate(z),
        None => s,
    };
    let mut acc = cut(first.clone());
    for s in rest {
        acc = cut(conv.convolve(&acc, s));
    }
    Ok(acc)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::hermite::convolve;
    use crate::hermite::test_support::random_series;

    #[test]
    fn power_equals_repeated_convolution() {
        let mut f = random_series(Sizes::new(3, 2, 2), 0.2, 21);
        f.a_mut()[[0, 0, 0]] += 2.0;
        for b in [1u64, 2, 3, 5] {
            let p = power(&f, b, None).unwrap();
            let mut r = f.clone();
            for _ in 1..b {
                r = convolve(&r, &f);
            }
            assert!((p.scale() - r.scale()).abs() < 1e-14);
            for &(x, y, t) in &[(0.0, 0.1, 0.0), (0.3, -0.2, 1.0), (-0.4, 0.5, -2.5)] {
                let (u, v) = (p.value(x, y, t), r.value(x, y, t));
                assert!((u - v).abs() < 1e-10 * r.max_abs_coefficient() * r.log_factor().exp(), "b={b}: {u} vs {v}");
            }
            assert!(((p.mass() - r.mass()) / r.mass()).abs() < 1e-11);
        }
    }

    #[test]
    fn long_powers_stay_finite_in_few_convolutions() {
        let mut f = random_series(Sizes::cube(5), 0.25, 22);
        f.a_mut()[[0, 0, 0]] += 3.0;
        f.set_log_factor(64f64.ln() * 4.0);
        let conv = Convolver::new();
        let (p, count) = power_counted(&conv, &f, 1024, Some(Sizes::cube(5))).unwrap();
        assert_eq!(count, 10);
        let m = p.max_abs_coefficient();
        assert!(p.log_factor().is_finite() && m > 1e-3 && m <= 1.0, "{m} {}", p.log_factor());
        assert!((p.scale() - 0.25 * 32.0).abs() < 1e-12);
        let (_, count) = power_counted(&conv, &f, 1023, Some(Sizes::cube(5))).unwrap();
        assert!(count <= 2 * 9, "{count}");
        assert!(power(&f, 0, None).is_err());
    }

    #[test]
    fn chain_is_left_to_right() {
        let f = random_series(Sizes::new(2, 3, 2), 0.2, 23);
        let g = random_series(Sizes::new(3, 2, 3), 0.3, 24);
        let h = random_series(Sizes::new(2, 2, 2), 0.25, 25);
        let c = chain(&[f.clone(), g.clone(), h.clone()], None).unwrap();
        let e = convolve(&convolve(&f, &g), &h);
        assert_eq!(c, e);
        assert!(chain(&[], None).is_err());
    }
}
