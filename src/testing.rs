//! Helpers shared by the unit tests (compiled only for them).

/// `a.max(b)` that keeps a NaN. `f64::max` returns the other argument when one is NaN, so a
/// worst error accumulated with it passes a result that went NaN (a mutant of the fit's
/// angle anchors did exactly that: docs/mutants.md).
pub(crate) fn max_nan(a: f64, b: f64) -> f64 {
    if a.is_nan() || b.is_nan() { f64::NAN } else { a.max(b) }
}

/// The largest of `values` (0 for none), NaN if any is NaN.
pub(crate) fn worst(values: impl IntoIterator<Item = f64>) -> f64 {
    values.into_iter().fold(0.0, max_nan)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_nan_anywhere_makes_the_worst_nan() {
        assert_eq!(worst([1.0, 3.0, 2.0]), 3.0);
        assert_eq!(worst([]), 0.0);
        assert!(worst([f64::NAN, 1.0]).is_nan());
        assert!(worst([1.0, f64::NAN]).is_nan());
        assert!(max_nan(f64::NAN, 0.0).is_nan() && max_nan(0.0, f64::NAN).is_nan());
    }
}
