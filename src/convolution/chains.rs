//! Chains of convolutions: different segments in turn, or binary powers of one segment.

use super::{Options, convolve, discrete::memory_needed, output_grid};
use crate::error::{Error, Result};
use crate::grid::Grid;
use crate::histogram::Histogram;
use crate::powers::binary_power;

/// The same density with values summing to one and the scale moved into the log factor
/// (unchanged when the values sum to zero or less).
pub fn normalised(h: &Histogram) -> Histogram {
    let s: f64 = h.values.sum();
    if !(s > 0.0 && s.is_finite()) {
        return h.clone();
    }
    Histogram { grid: h.grid, values: h.values.mapv(|v| v / s), log_factor: h.log_factor + s.ln(), counts: None }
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
    binary_power(&normalised(h), b as u64, |x, y| Ok(normalised(&convolve(x, y, opts)?)))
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
        acc = normalised(&convolve(&acc, &normalised(s), opts)?);
    }
    Ok(acc)
}
