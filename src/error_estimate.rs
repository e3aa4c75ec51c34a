//! An estimate of how wrong an approximate workspace density is, carried by every
//! [`crate::workspace::Workspace`] and written as `error_estimate` into `density.json`.
//!
//! The figures are fractions in the measures of
//! [conventions, "Accuracy measures"](../docs/conventions.md#accuracy-measures): the relative L1
//! distance of the xy-marginal (`xy`) and of the 3-D density (`3d`) from the truth. How each
//! method's estimate is obtained, why, and how honest it is on the committed cases:
//! [docs/error-estimate.md](../docs/error-estimate.md).
//!
//! * exact enumeration: zero, `how = "exact"`;
//! * Monte Carlo: the expected sampling noise ([`crate::sample::Sampled::noise_l1`]);
//! * discrete convolution: the distance to a cheap *companion* run at a coarser setting, times a
//!   factor for the assumed convergence ([`discrete_factor`]);
//! * Hermite series: the distance to a cheap discrete convolution ([`HERMITE_COMPANION`]).

use crate::convolution::Kernel;
use crate::error::Result;
use crate::grid::Spacing;
use crate::histogram::Histogram;
use crate::manipulator::Chain;
use crate::workspace::{Computed, Limits, Method, by_discrete_convolution};
use serde::{Deserialize, Serialize};

/// An error estimate: relative L1 fractions of the xy-marginal and of the 3-D density, how
/// they were obtained, and the seconds the estimate added to the computation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ErrorEstimate {
    /// Estimated relative L1 distance of the xy-marginal from the truth.
    pub xy: f64,
    /// Estimated relative L1 distance of the 3-D density from the truth.
    #[serde(rename = "3d")]
    pub three_d: f64,
    /// How the estimate was obtained, in words.
    pub how: String,
    /// Wall-clock seconds spent on the estimate (companion runs), included in the result's
    /// `seconds`.
    #[serde(default)]
    pub seconds: f64,
}

impl ErrorEstimate {
    /// The estimate of an exact result: zero.
    pub fn exact() -> ErrorEstimate {
        ErrorEstimate { xy: 0.0, three_d: 0.0, how: "exact".into(), seconds: 0.0 }
    }

    /// The estimate of a Monte Carlo result: its expected sampling noise (3-D, xy).
    pub fn sampling(noise: (f64, f64)) -> ErrorEstimate {
        ErrorEstimate {
            xy: noise.1,
            three_d: noise.0,
            how: "expected sampling noise (noise_l1_xy, noise_l1)".into(),
            seconds: 0.0,
        }
    }

    /// `factor` times the distance between a result and its companion, both on one spacing
    /// (xy-marginal and 3-D). `how` describes the companion and the factor.
    ///
    /// # Panics
    /// When the two histograms' spacings differ.
    pub fn from_companion(result: &Histogram, companion: &Histogram, factor: Factor, how: String) -> ErrorEstimate {
        ErrorEstimate {
            xy: factor.xy * result.relative_l1_xy(companion),
            three_d: factor.three_d * result.relative_l1(companion),
            how,
            seconds: 0.0,
        }
    }
}

/// What a companion distance is multiplied by, for the xy-marginal and the 3-D density.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Factor {
    /// Factor of the xy distance.
    pub xy: f64,
    /// Factor of the 3-D distance.
    pub three_d: f64,
}

impl Factor {
    /// The same factor for both measures.
    pub fn both(f: f64) -> Factor {
        Factor { xy: f, three_d: f }
    }
}

/// Which cheaper run a discrete-convolution result is compared with.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DiscreteCompanion {
    /// The main run refines (R > 1 or Rθ > 1): the same kernel and segments at R = Rθ = 1 on the
    /// same grid.
    Unrefined,
    /// The main run is already at R = Rθ = 1: the same kernel on a grid [`COARSE_RATIO`] times
    /// coarser in x and y (its segment histograms are the main run's, merged exactly), compared
    /// with the main result merged the same way.
    Coarser,
    /// The main run is at R = Rθ = 1 and its segments are point-like
    /// ([`POINT_LIKE_FRAMES_PER_BIN`]): the same kernel at the more accurate
    /// [`REFINED_COMPANION`] on the same grid. On the coarser grid such segments' bin-scale
    /// errors merge away (the mixed chain at R = 1: a 0.46% estimate for a 10.4% error).
    Refined,
}

/// The refinement `(R, Rθ)` of the [`DiscreteCompanion::Refined`] run.
pub const REFINED_COMPANION: (usize, usize) = (2, 3);

/// The refined companion runs when predicted ([`crate::cost`]) to take at most this many
/// seconds, or [`REFINED_MAX_RATIO`] times the main run if that is more; otherwise point-like
/// segments at R = 1 fall back to the coarser grid, whose estimate may understate (the `how`
/// says so). The refined run costs 5–10 times the R = 1 run: a second is the default time
/// budget, and a 20-module binary arm's refined companion would take 18 s.
pub const REFINED_MAX_SECONDS: f64 = 1.0;

/// See [`REFINED_MAX_SECONDS`].
pub const REFINED_MAX_RATIO: f64 = 4.0;

/// Whether a refined companion predicted to take `refined` seconds is run beside a main run
/// predicted to take `main` ([`REFINED_MAX_SECONDS`]).
pub fn refined_affordable(main: f64, refined: f64) -> bool {
    refined <= REFINED_MAX_SECONDS.max(REFINED_MAX_RATIO * main)
}

/// The ratio of the [`DiscreteCompanion::Coarser`] grid's x and y bins to the result's: odd, so
/// fine bins nest in coarse ones exactly.
pub const COARSE_RATIO: usize = 3;

/// The companion of a discrete convolution at refinement `refine` in x and y and `refine_theta`
/// in θ; `refined`: its angle-binned segments are point-like ([`binned_order`]) and the
/// refined run is affordable ([`refined_affordable`]).
pub fn discrete_companion(refine: usize, refine_theta: usize, refined: bool) -> DiscreteCompanion {
    if refine > 1 || refine_theta > 1 {
        DiscreteCompanion::Unrefined
    } else if refined {
        DiscreteCompanion::Refined
    } else {
        DiscreteCompanion::Coarser
    }
}

/// The convolution order assumed for angle-binned discrete convolution of smooth segments: the
/// error falls as `h^ORDER` with the fine bin size `h` (the bin-centre blur is second order; the
/// [docs](../docs/error-estimate.md#discrete-convolution) give the measured orders).
pub const BINNED_ORDER: f64 = 2.0;

/// The order assumed when a segment is point-like ([`POINT_LIKE_FRAMES_PER_BIN`]): each of its
/// few frames is displaced within its bin and spread by the kernel, an error of the first order
/// in the bin size that does not cancel (measured: a smooth four-truss head convolved with a
/// single elbow, slide or tool module converges as `1/R`, docs/error-estimate.md).
pub const POINT_LIKE_ORDER: f64 = 1.0;

/// A segment histogram with fewer frames than this per non-empty fine bin is point-like: its
/// density is a set of isolated spikes at the bin scale rather than a smooth function (measured:
/// the paper arm's 3- and 4-module segments hold 130–2900 frames a bin, the mixed chain's
/// segments 1.0–2.5).
pub const POINT_LIKE_FRAMES_PER_BIN: f64 = 8.0;

/// Frames per non-empty bin of a segment histogram (its mass over its non-empty bin count).
pub fn frames_per_bin(segment: &Histogram) -> f64 {
    let occupied = segment.values.iter().filter(|v| **v > 0.0).count();
    if occupied == 0 { f64::INFINITY } else { segment.mass() / occupied as f64 }
}

/// The convergence order of angle-binned discrete convolution of these segment histograms:
/// [`POINT_LIKE_ORDER`] when any is point-like, else [`BINNED_ORDER`].
pub fn binned_order(segments: &[(Histogram, usize)]) -> f64 {
    if segments.iter().any(|(h, _)| frames_per_bin(h) < POINT_LIKE_FRAMES_PER_BIN) {
        POINT_LIKE_ORDER
    } else {
        BINNED_ORDER
    }
}

/// The factor of a discrete companion distance.
///
/// * Angle bins ([`crate::workspace::Workspace::exact_angles`] false): the error converges as
///   `h^p`, so the companion's error is `r^p` times the result's and their distance
///   `(r^p − 1)` times it (Richardson): the factor is `1 / (r^p − 1)`. Against the unrefined
///   run `r = sqrt(R·Rθ)` (the geometric mean of the refinements), against the coarser grid
///   `r` = [`COARSE_RATIO`]; `p = order`: [`binned_order`] of the segments against the
///   unrefined run, [`BINNED_ORDER`] against the coarser grid.
/// * Against the [`DiscreteCompanion::Refined`] run (point-like segments at R = 1, first
///   order): the companion is the more accurate, its error `1/r` of the result's with
///   `r = sqrt(2·3)`, so the distance is `(1 − 1/r)` times the result's error and the factor
///   `1 / (1 − r^−p)` (1.69). Convergence faster than first order only shrinks the
///   companion's error, so the estimate stays between the error and 1.69 times it plus the
///   companion's.
/// * Exact angles (spiky densities): the error is the placement of isolated peaks at the bin
///   scale, which refinement reduces slowly and does not keep in shape; the companion's and
///   the result's errors are alike in size and uncorrelated, so the distance is about the
///   error itself: factor 1.
pub fn discrete_factor(
    companion: DiscreteCompanion,
    refine: usize,
    refine_theta: usize,
    exact_angles: bool,
    order: f64,
) -> Factor {
    if exact_angles {
        return Factor::both(1.0);
    }
    let (r, p) = match companion {
        DiscreteCompanion::Unrefined => (((refine * refine_theta) as f64).sqrt(), order),
        DiscreteCompanion::Coarser => (COARSE_RATIO as f64, order),
        DiscreteCompanion::Refined => {
            let r = ((REFINED_COMPANION.0 * REFINED_COMPANION.1) as f64).sqrt();
            return Factor::both(1.0 / (1.0 - r.powf(-order)));
        }
    };
    Factor::both(1.0 / (r.powf(p) - 1.0))
}

/// The description written as `how` for a discrete estimate.
pub fn discrete_how(companion: DiscreteCompanion, kernel: Kernel, factor: Factor) -> String {
    let k = crate::workspace::kernel_name(kernel);
    match companion {
        DiscreteCompanion::Unrefined => {
            format!("{:.3} × distance to the {k} run at R = 1, θ 1 on the same grid", factor.xy)
        }
        DiscreteCompanion::Refined => format!(
            "{:.3} × distance to the {k} run at R = {}, θ {} on the same grid",
            factor.xy, REFINED_COMPANION.0, REFINED_COMPANION.1
        ),
        DiscreteCompanion::Coarser => format!(
            "{:.3} × distance to the {k} run on a grid {COARSE_RATIO}× coarser in x and y (and θ if it divides; both merged to it)",
            factor.xy
        ),
    }
}

/// The companion of a Hermite series result: discrete convolution of the same segments at
/// R = 1 with the moment-corrected kernel (cheap, and on the paper's arm several times more
/// accurate than any series short of N ≈ 40). The estimate is the distance to it, factor 1.
pub const HERMITE_COMPANION: (usize, Kernel) = (1, Kernel::MomentCorrected);

/// The estimate for what [`crate::workspace::workspace`] computed by one method, running the
/// companion it needs (without progress reports).
///
/// # Errors
/// Whatever the companion run returns (memory limits; its grid cannot be too coarse, since it
/// reuses the result's segment histograms or refines less on the same grid).
pub(crate) fn estimate(chain: &Chain, spacing: Spacing, c: &Computed, limits: &Limits) -> Result<ErrorEstimate> {
    let quiet = Limits { progress: None, estimate_error: false, ..*limits };
    match c.method {
        Method::Enumerate => Ok(ErrorEstimate::exact()),
        Method::Sample { .. } => Ok(ErrorEstimate::sampling(c.noise.expect("Monte Carlo reports its noise"))),
        Method::Discrete { segment, refine, refine_theta, kernel } => {
            let rt = crate::workspace::theta_factor(refine, refine_theta);
            let point_like = !c.exact_angles && binned_order(&c.segments) == POINT_LIKE_ORDER;
            let refined_ok = point_like
                && refine == 1
                && rt == 1
                && crate::cost::refined_companion_fits(
                    chain,
                    spacing,
                    segment,
                    kernel,
                    rayon::current_num_threads(),
                    &crate::cost::Calibration::MEASURED,
                )?;
            let companion = discrete_companion(refine, rt, refined_ok);
            // First order for point-like segments against the unrefined or the refined run;
            // against the coarser grid (smooth segments only) second: there the segments are
            // merged 27-fold and the second-order factor held on the chains measured.
            let order =
                if point_like && companion != DiscreteCompanion::Coarser { POINT_LIKE_ORDER } else { BINNED_ORDER };
            let factor = discrete_factor(companion, refine, rt, c.exact_angles, order);
            let mut how = discrete_how(companion, kernel, factor);
            if order == POINT_LIKE_ORDER {
                how.push_str(" (first order: point-like segments)");
            } else if point_like {
                how.push_str(" (point-like segments, the refined run too costly: may understate)");
            }
            match companion {
                DiscreteCompanion::Unrefined => {
                    let other = by_discrete_convolution(chain, spacing, segment, 1, Some(1), kernel, &quiet)?;
                    Ok(ErrorEstimate::from_companion(&c.histogram, &other.histogram, factor, how))
                }
                DiscreteCompanion::Refined => {
                    let (r, rt) = REFINED_COMPANION;
                    let other = by_discrete_convolution(chain, spacing, segment, r, Some(rt), kernel, &quiet)?;
                    Ok(ErrorEstimate::from_companion(&c.histogram, &other.histogram, factor, how))
                }
                DiscreteCompanion::Coarser => {
                    let other = coarser_companion(chain, spacing, c, segment, kernel, &quiet)?;
                    Ok(ErrorEstimate::from_companion(&merged(&c.histogram)?, &other, factor, how))
                }
            }
        }
        Method::Hermite { segment, .. } => {
            let (refine, kernel) = HERMITE_COMPANION;
            let other = by_discrete_convolution(chain, spacing, segment, refine, Some(refine), kernel, &quiet)?;
            let how = format!(
                "distance to discrete convolution at R = {refine} ({} kernel)",
                crate::workspace::kernel_name(kernel)
            );
            Ok(ErrorEstimate::from_companion(&c.histogram, &other.histogram, Factor::both(1.0), how))
        }
    }
}

/// The [`DiscreteCompanion::Coarser`] run: the angle-binned result's own segment histograms
/// merged [`COARSE_RATIO`]× in x and y and convolved again; for exact angles the segments
/// enumerated again on the coarse grid (their frames are few: that is why angles are exact).
fn coarser_companion(
    chain: &Chain,
    spacing: Spacing,
    c: &Computed,
    segment: Option<usize>,
    kernel: Kernel,
    limits: &Limits,
) -> Result<Histogram> {
    let r = COARSE_RATIO as f64;
    let angles = if spacing.angles % COARSE_RATIO == 0 { spacing.angles / COARSE_RATIO } else { spacing.angles };
    let coarse = Spacing { dx: spacing.dx * r, dy: spacing.dy * r, angles };
    let copts = crate::convolution::Options { kernel, memory_limit: limits.memory_limit, threads: 0 };
    if c.exact_angles || c.segments.is_empty() {
        // The segments again on the coarse grid, exact angles as in the result; no sanity check
        // of the coarse bins (a companion too coarse for its segments gives a large distance,
        // which is what the estimate should then say).
        let segment = segment.unwrap_or_else(|| crate::segment::default_segment_length(chain));
        let runs: Vec<_> =
            crate::segment::segment_runs(chain, segment).into_iter().map(|r| (r.segment, r.count)).collect();
        let xy = Spacing { angles: 1, ..coarse };
        let cap = crate::convolution::exact_angles::angle_cap(spacing.angles);
        let mut h = match crate::convolution::exact_angles::runs_exact_angles(&runs, xy, coarse.angles, cap, &copts)? {
            Some((h, _)) => h,
            None => by_discrete_convolution(chain, coarse, Some(segment), 1, Some(1), kernel, limits)?.histogram,
        };
        h.grid.spacing = merged(&c.histogram)?.grid.spacing;
        h.counts = None;
        return Ok(h);
    }
    let parts = c.segments.iter().map(|(h, n)| Ok((merged(h)?, *n))).collect::<Result<Vec<_>>>()?;
    let mut h = crate::convolution::runs_coarsened(&parts, 1, &copts)?;
    h.grid.spacing = merged(&c.histogram)?.grid.spacing;
    h.counts = None;
    Ok(h)
}

/// `histogram` merged [`COARSE_RATIO`] times in x and y, and in θ when its angle count is a
/// multiple of it (exactly: the bins nest).
///
/// # Errors
/// As [`crate::convolution::coarsen_axes`].
pub fn merged(histogram: &Histogram) -> Result<Histogram> {
    let rt = if histogram.grid.n_theta() % COARSE_RATIO == 0 { COARSE_RATIO } else { 1 };
    crate::convolution::coarsen_axes(histogram, COARSE_RATIO, COARSE_RATIO, rt)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn richardson_factors() {
        let f = discrete_factor(DiscreteCompanion::Unrefined, 2, 2, false, BINNED_ORDER);
        assert!((f.xy - 1.0 / 3.0).abs() < 1e-12);
        let f = discrete_factor(DiscreteCompanion::Coarser, 1, 1, false, BINNED_ORDER);
        assert!((f.three_d - 1.0 / 8.0).abs() < 1e-12);
        let f = discrete_factor(DiscreteCompanion::Unrefined, 2, 3, false, BINNED_ORDER);
        assert!((f.xy - 0.2).abs() < 1e-12);
        // First order: 1 / (r − 1).
        let f = discrete_factor(DiscreteCompanion::Unrefined, 4, 4, false, POINT_LIKE_ORDER);
        assert!((f.xy - 1.0 / 3.0).abs() < 1e-12);
        let f = discrete_factor(DiscreteCompanion::Coarser, 1, 1, false, POINT_LIKE_ORDER);
        assert!((f.xy - 0.5).abs() < 1e-12);
        assert_eq!(discrete_factor(DiscreteCompanion::Coarser, 1, 1, true, BINNED_ORDER), Factor::both(1.0));
        // Against the more accurate refined run (r = √6, first order): 1 / (1 − 1/√6).
        let f = discrete_factor(DiscreteCompanion::Refined, 1, 1, false, POINT_LIKE_ORDER);
        assert!((f.xy - 1.0 / (1.0 - 1.0 / 6f64.sqrt())).abs() < 1e-12);
        assert_eq!(discrete_companion(1, 1, false), DiscreteCompanion::Coarser);
        assert_eq!(discrete_companion(1, 1, true), DiscreteCompanion::Refined);
        assert_eq!(discrete_companion(1, 3, false), DiscreteCompanion::Unrefined);
        assert_eq!(discrete_companion(2, 1, true), DiscreteCompanion::Unrefined);
    }

    #[test]
    fn point_like_segments_are_first_order() {
        use crate::grid::Grid;
        let grid = Grid::new(Spacing { dx: 0.1, dy: 0.1, angles: 4 }, 0, 4, 0, 4).unwrap();
        // 40 frames in 4 bins (10 a bin) is smooth; the same frames in 8 bins (5 a bin) are not.
        let counts = |bins: usize| {
            Histogram::from_counts(
                grid,
                (0..grid.len() as u64).map(|n| if (n as usize) < bins { 40 / bins as u64 } else { 0 }).collect(),
            )
        };
        assert!((frames_per_bin(&counts(4)) - 10.0).abs() < 1e-9);
        assert!((frames_per_bin(&counts(8)) - 5.0).abs() < 1e-9);
        assert_eq!(binned_order(&[(counts(4), 3)]), BINNED_ORDER);
        assert_eq!(binned_order(&[(counts(4), 1), (counts(8), 1)]), POINT_LIKE_ORDER);
        assert_eq!(binned_order(&[]), BINNED_ORDER);
    }

    #[test]
    fn json_names_the_3d_field() {
        let e = ErrorEstimate::sampling((0.02, 0.01));
        let v = serde_json::to_value(&e).unwrap();
        assert_eq!(v["3d"], 0.02);
        assert_eq!(v["xy"], 0.01);
        assert_eq!(serde_json::from_value::<ErrorEstimate>(v).unwrap(), e);
    }
}
