//! Memory estimates for series work, checked before anything is allocated.
//!
//! Series grow with every untruncated convolution (`N → N + D2` per axis, so a binary power
//! of `B` factors reaches `≈ B·N` terms per axis and `B²N²·K` coefficients), and a
//! convolution plan holds Laguerre–Gauss blocks of `O(D³)` entries for total degree `D`.
//! These functions estimate the bytes from the sizes alone (saturating, never overflowing)
//! so that callers can refuse with [`Error::TooMuchMemory`] instead of aborting.

use super::convolver::convolution_sizes;
use super::series::Sizes;
use crate::error::{Error, Result};

/// Bytes of one series of `sizes` (its `a` and `b` arrays of `f64`).
pub fn series_bytes(sizes: Sizes) -> u64 {
    (sizes.nx as u64).saturating_mul(sizes.ny as u64).saturating_mul(sizes.nk as u64).saturating_mul(16)
}

/// Estimated peak bytes of one convolution of series of sizes `s1` and `s2` (plan and
/// result): the Laguerre–Gauss blocks and their output parts (`32·Σ_{d≤D}(d+1)²` bytes for
/// total degree `D = D1 + D2`), the radial tables (`≈ 32·nr·(D+1)²` bytes, `nr = D/2 + 1`
/// nodes) and four result-sized arrays.
pub fn convolution_bytes(s1: Sizes, s2: Sizes) -> u64 {
    let deg = |s: Sizes| (s.nx as u64).saturating_add(s.ny as u64).saturating_sub(2);
    let dt = deg(s1).saturating_add(deg(s2));
    let d1 = dt.saturating_add(1);
    let sum_sq = d1.saturating_mul(d1.saturating_add(1)).saturating_mul(d1.saturating_mul(2).saturating_add(1)) / 6;
    let nr = dt / 2 + 1;
    let blocks = sum_sq.saturating_mul(32);
    let radial = nr.saturating_mul(d1).saturating_mul(d1).saturating_mul(32);
    let out = series_bytes(convolution_sizes_saturating(s1, s2)).saturating_mul(4);
    blocks.saturating_add(radial).saturating_add(out).saturating_add(series_bytes(s1)).saturating_add(series_bytes(s2))
}

/// [`convolution_sizes`] without overflow.
fn convolution_sizes_saturating(s1: Sizes, s2: Sizes) -> Sizes {
    let big = usize::MAX / 4;
    if [s1.nx, s1.ny, s1.nk, s2.nx, s2.ny, s2.nk].iter().any(|&n| n > big) {
        return Sizes::new(big, big, big);
    }
    convolution_sizes(s1, s2)
}

/// Estimated peak bytes of fitting a series of `sizes` with `threads` worker threads: per
/// thread an accumulator of `nx·ny × (2K − 1)` values, the pending sums of its summation tree
/// (one a level: six, for at most 64 leaves) and a chunk of 256 frames' basis values;
/// and the result.
pub fn fit_bytes(sizes: Sizes, threads: u64) -> u64 {
    let np = (sizes.nx as u64).saturating_mul(sizes.ny as u64);
    let nt = (sizes.nk as u64).saturating_mul(2);
    let sums = 1 + super::fit::FIT_TREE_LEVELS as u64;
    let per_thread = np
        .saturating_mul(nt)
        .saturating_mul(sums)
        .saturating_add(np.saturating_mul(256))
        .saturating_add(nt.saturating_mul(256));
    per_thread.saturating_mul(8).saturating_mul(threads.max(1)).saturating_add(series_bytes(sizes))
}

/// Refuses `bytes` past `limit` with [`Error::TooMuchMemory`] naming `what`.
///
/// # Errors
/// [`Error::TooMuchMemory`] with advice to use fewer terms or `--truncate`.
pub fn check(bytes: u64, limit: u64, what: &str) -> Result<()> {
    if bytes > limit {
        return Err(Error::TooMuchMemory {
            what: what.to_string(),
            needed_mib: bytes as f64 / 1048576.0,
            limit_mib: limit as f64 / 1048576.0,
            hint: "; use fewer terms (--order), cut every product with --truncate N, or raise --memory-limit".into(),
        });
    }
    Ok(())
}

/// Checks every convolution of `series^{*b}` by repeated squaring (sizes as after each step,
/// cut to `truncate` when given) and the result against `limit`, before any work.
///
/// # Errors
/// [`Error::TooMuchMemory`] naming the step that would not fit; [`Error::InvalidValue`] for a
/// zero truncation size.
pub fn check_power(sizes: Sizes, b: u64, truncate: Option<Sizes>, limit: u64) -> Result<()> {
    if let Some(t) = truncate {
        t.validate("--truncate")?;
    }
    let cut = |s: Sizes| match truncate {
        Some(t) => t,
        None => s,
    };
    let mut base = cut(sizes);
    let mut acc: Option<Sizes> = None;
    let mut rest = b;
    loop {
        if rest & 1 == 1 {
            acc = Some(match acc {
                None => base,
                Some(a) => {
                    check(
                        convolution_bytes(a, base),
                        limit,
                        &format!("a Hermite convolution of {a} and {base} terms"),
                    )?;
                    cut(convolution_sizes_saturating(a, base))
                }
            });
        }
        rest >>= 1;
        if rest == 0 {
            break;
        }
        check(
            convolution_bytes(base, base),
            limit,
            &format!("squaring a Hermite series of {base} terms (power {b} without enough truncation)"),
        )?;
        base = cut(convolution_sizes_saturating(base, base));
    }
    Ok(())
}

/// Sizes of `series^{*b}` by repeated squaring, each product cut to `cut` when given (the
/// first factor uncut, as the pipeline's power does).
fn power_sizes(s: Sizes, b: u64, cut: Option<Sizes>) -> Sizes {
    if let Some(c) = cut {
        return if b == 1 { s } else { c };
    }
    let mut base = s;
    let mut acc: Option<Sizes> = None;
    let mut rest = b;
    loop {
        if rest & 1 == 1 {
            acc = Some(acc.map_or(base, |a| convolution_sizes_saturating(a, base)));
        }
        rest >>= 1;
        if rest == 0 {
            break;
        }
        base = convolution_sizes_saturating(base, base);
    }
    acc.unwrap_or(s)
}

/// Checks a whole Hermite pipeline before any work: a fit of `sizes` terms, a power per run of
/// `counts` identical segments, and the products of the runs, base first, each cut to `cut`
/// when given.
///
/// # Errors
/// [`Error::TooMuchMemory`] naming the first step past `limit`; [`Error::InvalidValue`] for a
/// zero size or truncation.
pub fn check_chain(sizes: Sizes, counts: &[u64], cut: Option<Sizes>, limit: u64) -> Result<()> {
    sizes.validate("--order")?;
    check(fit_bytes(sizes, rayon::current_num_threads() as u64), limit, &format!("a Hermite fit of {sizes} terms"))?;
    let mut whole: Option<Sizes> = None;
    for &b in counts {
        check_power(sizes, b, cut, limit)?;
        if b > 1 {
            check(convolution_bytes(sizes, sizes), limit, &format!("squaring a Hermite series of {sizes} terms"))?;
        }
        let p = power_sizes(sizes, b, cut);
        whole = Some(match whole {
            None => p,
            Some(w) => {
                check(convolution_bytes(w, p), limit, &format!("a Hermite convolution of {w} and {p} terms"))?;
                cut.unwrap_or_else(|| convolution_sizes_saturating(w, p))
            }
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Issue 8, defects 5 and 6: huge orders and untruncated powers are refused up front.
    #[test]
    fn estimates_refuse_huge_series() {
        let limit = crate::grid::DEFAULT_MEMORY_LIMIT;
        assert!(check(fit_bytes(Sizes::cube(1_000_000), 2), limit, "fit").is_err());
        assert!(check(fit_bytes(Sizes::cube(1000), 2), limit, "fit").is_err());
        assert!(check(fit_bytes(Sizes::cube(usize::MAX), 2), limit, "fit").is_err());
        assert!(check(fit_bytes(Sizes::cube(60), 2), limit, "fit").is_ok());
        // Worked example: nx·ny = 200, 2K = 10, 7 sums a thread (6 tree levels), 3 threads:
        // 8·3·(200·10·7 + 200·256 + 10·256) bytes, and the 10·20·5 series at 16 bytes a term.
        assert_eq!(fit_bytes(Sizes::new(10, 20, 5), 3), 8 * 3 * (14_000 + 51_200 + 2_560) + 16_000);
        assert!(check(convolution_bytes(Sizes::cube(200), Sizes::cube(200)), limit, "c").is_err());
        assert!(check(convolution_bytes(Sizes::cube(60), Sizes::cube(60)), limit, "c").is_ok());
        // One-module binary truss, N = 10, 1024 factors untruncated: refused; truncated: fine.
        let e = check_power(Sizes::cube(10), 1024, None, limit).unwrap_err().to_string();
        assert!(e.contains("truncate"), "{e}");
        check_power(Sizes::cube(10), 1024, Some(Sizes::cube(10)), limit).unwrap();
        check_power(Sizes::cube(10), 1 << 40, Some(Sizes::cube(10)), limit).unwrap();
        assert!(check_power(Sizes::cube(10), 4, Some(Sizes::cube(0)), limit).is_err());
        assert!(check_power(Sizes::cube(usize::MAX / 2), 3, None, limit).is_err());
        // A 1024-module chain cut into 4-module segments, untruncated, N = 10: refused.
        assert!(check_chain(Sizes::cube(10), &[256], None, limit).is_err());
        check_chain(Sizes::cube(10), &[256, 1], Some(Sizes::cube(10)), limit).unwrap();
        assert!(check_chain(Sizes::cube(10), &[2], Some(Sizes::cube(0)), limit).is_err());
        // The estimate is an upper bound on what a small convolution holds.
        assert!(convolution_bytes(Sizes::cube(4), Sizes::cube(4)) > series_bytes(Sizes::cube(10)));
    }
}
