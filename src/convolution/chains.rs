//! Chains of convolutions: different segments in turn, or binary powers of one segment.

use super::{Options, convolve, discrete::memory_needed, output_grid};
use crate::error::{Error, Result};
use crate::grid::Grid;
use crate::histogram::Histogram;
use crate::powers::{binary_power, binary_power_cow};
use rayon::prelude::*;
use std::borrow::Cow;

/// The same density with values summing to one and the scale moved into the log factor
/// (unchanged when the values sum to zero or less).
pub fn normalised(h: &Histogram) -> Histogram {
    let s: f64 = h.values.sum();
    if !(s > 0.0 && s.is_finite()) {
        return h.clone();
    }
    Histogram { grid: h.grid, values: h.values.mapv(|v| v / s), log_factor: h.log_factor + s.ln(), counts: None }
}

/// [`normalised`], borrowing `h` when it already is (values summing to one to rounding, as
/// [`crate::enumerate::enumerate_normalised`] makes the segments of a convolution).
fn normalised_cow(h: &Histogram) -> Cow<'_, Histogram> {
    let s: f64 = h.values.sum();
    if (s - 1.0).abs() <= 1e-12 { Cow::Borrowed(h) } else { Cow::Owned(normalised(h)) }
}

/// [`normalised`] in place (no copy of a grid that may hold 10^7–10^8 bins).
fn normalise_owned(mut h: Histogram) -> Histogram {
    let s: f64 = h.values_sum();
    if s > 0.0 && s.is_finite() {
        match h.values.as_slice_mut() {
            Some(flat) => flat.par_chunks_mut(1 << 16).for_each(|c| c.iter_mut().for_each(|v| *v /= s)),
            None => h.values.mapv_inplace(|v| v / s),
        }
        h.log_factor += s.ln();
        h.counts = None;
    }
    h
}

fn threads(opts: &Options) -> usize {
    if opts.threads == 0 { rayon::current_num_threads() } else { opts.threads }
}

/// Refuses before any work when a convolution onto `out` would exceed the memory limit.
fn check(out: &Grid, opts: &Options, step: &str) -> Result<()> {
    let need = memory_needed(out, threads(opts));
    if need > opts.memory_limit {
        return Err(Error::TooMuchMemory {
            what: format!("{step}: a discrete convolution onto a {}×{}×{} grid", out.nx, out.ny, out.n_theta()),
            needed_mib: need as f64 / 1048576.0,
            limit_mib: opts.memory_limit as f64 / 1048576.0,
            hint: "; use a coarser grid or fewer segments, or raise the memory limit".into(),
        });
    }
    Ok(())
}

/// The density of `b` identical segments, `h * h * … * h`, in at most `2·⌊log2 b⌋`
/// convolutions ([`binary_power`]: squares are reused). Values come out normalised (summing to
/// one) with the scale in the log factor, so long chains do not overflow.
///
/// The grids of every step are computed first, and the call fails before any work when one
/// step would exceed `opts.memory_limit`.
///
/// # Errors
/// [`Error::InvalidValue`] for `b = 0`; [`Error::TooMuchMemory`].
pub fn power(h: &Histogram, b: usize, opts: &Options) -> Result<Histogram> {
    if b == 0 {
        return Err(Error::invalid("power", "segments", "must be at least 1, got 0"));
    }
    // Dry run on grids only.
    binary_power(&h.grid, b as u64, |x, y| {
        let g = output_grid(x, y, opts.kernel)?;
        check(&g, opts, "power")?;
        Ok(g)
    })?;
    binary_power(&normalised_cow(h), b as u64, |x, y| Ok(normalise_owned(convolve(x, y, opts)?)))
}

/// The density of the segments in order, base first: `((h1 * h2) * h3) * …`, normalised after
/// every convolution (values summing to one, scale in the log factor).
///
/// # Errors
/// [`Error::InvalidValue`] for an empty list; [`Error::Mismatch`] for different spacings;
/// [`Error::TooMuchMemory`] (checked for every step before any work).
pub fn chain(segments: &[Histogram], opts: &Options) -> Result<Histogram> {
    let Some((first, rest)) = segments.split_first() else {
        return Err(Error::invalid("chain", "segments", "must hold at least one histogram, got none"));
    };
    let mut g = first.grid;
    for (i, s) in rest.iter().enumerate() {
        g = output_grid(&g, &s.grid, opts.kernel)?;
        check(&g, opts, &format!("chain step {}", i + 1))?;
    }
    let mut acc = normalised(first);
    for s in rest {
        acc = normalise_owned(convolve(&acc, &normalised(s), opts)?);
    }
    Ok(acc)
}

/// The density of runs of identical segments, base first — each `(h, count)` is `h` to the
/// power `count` ([`power`]) and the runs are chained ([`chain`]) — coarsened in θ by the odd
/// factor `r`. The last convolution coarsens on the fly
/// ([`super::convolve_theta_coarsened`], `r` times cheaper); with no convolution at all the
/// single histogram is coarsened. Values normalised, scale in the log factor.
///
/// # Errors
/// [`Error::InvalidValue`] for no runs, a zero count or an even `r`; as [`power`] and
/// [`chain`] otherwise.
///
/// # Panics
/// Never: the empty case is refused first (the `expect` restates that).
pub fn runs_coarsened(runs: &[(Histogram, usize)], r: usize, opts: &Options) -> Result<Histogram> {
    if runs.is_empty() {
        return Err(Error::invalid("chain", "segments", "must hold at least one histogram, got none"));
    }
    if let Some((_, c)) = runs.iter().find(|(_, c)| *c == 0) {
        return Err(Error::invalid("power", "segments", format!("must be at least 1, got {c}")));
    }
    let n = runs[0].0.grid.n_theta();
    if r == 0 || r % 2 == 0 || n % r != 0 {
        return Err(Error::invalid(
            "discrete convolution",
            "theta coarsening",
            format!("must be odd and divide Nθ = {n}, got {r}"),
        ));
    }
    // Dry run on grids: memory of every step, and the number of convolutions.
    let mut total = 0usize;
    let mut acc: Option<Grid> = None;
    for (h, count) in runs {
        let p = binary_power(&h.grid, *count as u64, |x, y| {
            total += 1;
            let g = output_grid(x, y, opts.kernel)?;
            check(&g, opts, "power")?;
            Ok(g)
        })?;
        acc = Some(match acc {
            None => p,
            Some(a) => {
                total += 1;
                let g = output_grid(&a, &p, opts.kernel)?;
                check(&g, opts, "chain")?;
                g
            }
        });
    }
    let mut done = 0usize;
    let mut mul = |x: &Histogram, y: &Histogram| -> Result<Histogram> {
        done += 1;
        if done == total && r != 1 {
            Ok(normalise_owned(super::convolve_theta_coarsened(x, y, r, opts)?.0))
        } else {
            Ok(normalise_owned(convolve(x, y, opts)?))
        }
    };
    let mut result: Option<Cow<'_, Histogram>> = None;
    let bases: Vec<Cow<'_, Histogram>> = runs.iter().map(|(h, _)| normalised_cow(h)).collect();
    for ((_, count), h) in runs.iter().zip(&bases) {
        let p = binary_power_cow(h.as_ref(), *count as u64, &mut mul)?;
        result = Some(match result {
            None => p,
            Some(a) => Cow::Owned(mul(&a, &p)?),
        });
    }
    let result = result.expect("at least one run");
    if total == 0 && r != 1 { super::coarsen_axes(&result, 1, 1, r) } else { Ok(result.into_owned()) }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::convolution::Kernel;
    use crate::grid::Spacing;

    /// `normalise_owned` is [`normalised`] in place, in either memory layout, and leaves a
    /// density without a positive finite sum alone (cargo-mutants `31:10`, `31:16`: an empty
    /// density divided by 0; `34:49`: the layout the convolutions never produce).
    #[test]
    fn normalise_owned_is_normalised_in_place_in_any_layout() {
        let g = Grid { spacing: Spacing { dx: 0.1, dy: 0.1, angles: 3 }, i0: 0, nx: 4, j0: 0, ny: 5 };
        let mut h = Histogram::zeros(g);
        for (n, v) in h.values.iter_mut().enumerate() {
            *v = (n % 7) as f64 + 0.5;
        }
        h.log_factor = 1.5;
        let want = normalised(&h);
        let mut f = h.clone();
        f.values = ndarray::Array3::zeros(ndarray::ShapeBuilder::f((4, 5, 3)));
        f.values.assign(&h.values);
        assert!(f.values.as_slice().is_none(), "the twin must take the other path");
        for x in [h.clone(), f] {
            let got = normalise_owned(x);
            assert!((got.log_factor - want.log_factor).abs() < 1e-14, "{} {}", got.log_factor, want.log_factor);
            for (a, b) in got.values.iter().zip(want.values.iter()) {
                assert!((a - b).abs() <= 1e-15 * b.abs(), "{a} {b}");
            }
        }
        let mut infinite = h.clone();
        infinite.values[[1, 1, 1]] = f64::INFINITY;
        for d in [Histogram::zeros(g), infinite] {
            let got = normalise_owned(d.clone());
            assert!(got.values == d.values && got.log_factor == d.log_factor, "{:?}", got.values);
        }
    }

    /// An even θ factor, one that does not divide `Nθ`, or 0 is refused up front, also for a
    /// single run, which would otherwise go straight to coarsening (cargo-mutants `124:15`,
    /// `124:20`, `124:29`).
    #[test]
    fn runs_coarsened_refuses_theta_factors_that_are_even_zero_or_do_not_divide() {
        let g = Grid { spacing: Spacing { dx: 0.1, dy: 0.1, angles: 6 }, i0: 0, nx: 3, j0: 0, ny: 3 };
        let mut h = Histogram::zeros(g);
        h.values.fill(1.0);
        for r in [0, 2, 4, 6, 5] {
            let e = runs_coarsened(&[(h.clone(), 1)], r, &Options::default()).unwrap_err().to_string();
            assert!(e.contains("must be odd and divide Nθ = 6") && e.contains(&format!("got {r}")), "{r}: {e}");
        }
        assert_eq!(runs_coarsened(&[(h.clone(), 1)], 3, &Options::default()).unwrap().grid.n_theta(), 2);
    }

    /// A power's and a chain's memory limit is inclusive, and the refusal names the step and
    /// both sizes in MiB (cargo-mutants `49:13`, `52:37`, `53:49`).
    #[test]
    fn power_and_chain_memory_limits_are_inclusive() {
        let g = Grid { spacing: Spacing { dx: 0.1, dy: 0.1, angles: 4 }, i0: 0, nx: 6, j0: 0, ny: 5 };
        let mut h = Histogram::zeros(g);
        h.values.fill(1.0);
        let opts = |memory_limit| Options { memory_limit, threads: 1, ..Options::default() };
        let need = memory_needed(&output_grid(&g, &g, Kernel::Bilinear).unwrap(), 1);
        assert!(power(&h, 2, &opts(need)).is_ok() && chain(&[h.clone(), h.clone()], &opts(need)).is_ok());
        for (e, step) in [
            (power(&h, 2, &opts(need - 1)).unwrap_err(), "power: "),
            (chain(&[h.clone(), h.clone()], &opts(need - 1)).unwrap_err(), "chain step 1: "),
        ] {
            match e {
                Error::TooMuchMemory { what, needed_mib, limit_mib, .. } => {
                    assert!(what.starts_with(step), "{what}");
                    assert_eq!((needed_mib, limit_mib), (need as f64 / 1048576.0, (need - 1) as f64 / 1048576.0));
                }
                other => panic!("expected TooMuchMemory, got {other:?}"),
            }
        }
        // `threads: 0` counts the workers of the pool it runs in (`43:5`, `43:21`).
        let pool = rayon::ThreadPoolBuilder::new().num_threads(3).build().unwrap();
        let need3 = memory_needed(&output_grid(&g, &g, Kernel::Bilinear).unwrap(), 3);
        let e = pool.install(|| power(&h, 2, &Options { threads: 0, ..opts(need3 - 1) })).unwrap_err().to_string();
        assert!(e.starts_with("power: "), "{e}");
        assert!(pool.install(|| power(&h, 2, &Options { threads: 0, ..opts(need3) })).is_ok());
    }
}
