//! Checks of the values to draw and their scaling for display.

use super::*;

/// The error for a picture that cannot be drawn; its path is empty until the writer that
/// stores the picture names it ([`crate::output::AtomicFiles::write_picture`]).
pub(super) fn render_error(message: impl Into<String>) -> Error {
    Error::Render { path: PathBuf::new(), message: message.into() }
}

/// Largest `|log_factor|` drawn: beyond it the decimal exponent of the labels loses its
/// precision in `f64` (an ulp of `10^13` is `0.002`).
pub(super) const MAX_DRAWN_LOG_FACTOR: f64 = 1e13;

/// Refuses a non-finite log factor or one beyond [`MAX_DRAWN_LOG_FACTOR`].
pub(super) fn check_log_factor(log_factor: f64) -> Result<()> {
    if !log_factor.is_finite() {
        return Err(render_error(format!("log factor is {log_factor}; it must be finite")));
    }
    if log_factor.abs() > MAX_DRAWN_LOG_FACTOR {
        return Err(render_error(format!(
            "log factor {log_factor:e} is beyond ±{MAX_DRAWN_LOG_FACTOR:e}: the values cannot be labelled"
        )));
    }
    Ok(())
}

/// Checks an xy-marginal against its grid (shape: panic; values, spacing: errors).
pub(super) fn check_xy(xy: &Array2<f64>, grid: &Grid, log_factor: f64) -> Result<()> {
    assert_eq!(
        xy.dim(),
        (grid.nx, grid.ny),
        "expected an xy-marginal of shape (nx, ny) = ({}, {}), got {:?}",
        grid.nx,
        grid.ny,
        xy.dim()
    );
    grid.spacing.validate("grid")?;
    check_log_factor(log_factor)?;
    if let Some(((i, j), v)) = xy.indexed_iter().find(|(_, v)| !v.is_finite()) {
        return Err(render_error(format!("bin ({i}, {j}) holds {v}; only finite values can be drawn")));
    }
    Ok(())
}

/// The planar pictures' artefact ratio: the largest ratio of the most negative value's
/// magnitude to the peak magnitude at which the negative values are taken for artefacts of the
/// method (module docs, "Empty bins"). [`xy_heatmap`] and [`side_by_side`] use it.
pub const ARTEFACT_RATIO: f64 = 1e-6;

/// The magnitude at or below which the values of one result are drawn as empty: the most
/// negative value's magnitude when it is at most `artefact_ratio` of the peak, else 0 (only
/// exact zeros are empty). See the module docs, "Empty bins".
pub(super) fn negligible_floor(values: &Array2<f64>, artefact_ratio: f64) -> f64 {
    let (negative, ratio) = negative_extent(values);
    if negative > 0.0 && ratio <= artefact_ratio { negative } else { 0.0 }
}

/// The most negative value's magnitude and its ratio to the peak magnitude (0 and 0 without
/// negative values): what the heatmap's negligible-value floor compares with the artefact ratio. Callers that
/// draw several marginals of one result decide with it whether the result's negative values
/// are artefacts as a whole (the spatial projections).
pub fn negative_extent(values: &Array2<f64>) -> (f64, f64) {
    let peak = values.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    let negative = values.iter().fold(0.0f64, |m, x| m.max(-x));
    (negative, if negative > 0.0 { negative / peak } else { 0.0 })
}

/// The values `v · e^λ / 10^P` of each input for one shared decimal exponent `P`, chosen so
/// the largest shown magnitude lies in `[1, 10)` — or `P = 0` when the largest true magnitude
/// lies in `[10⁻², 10⁴)`; each input's values at or below its [`negligible_floor`] (for
/// `artefact_ratio`) become 0. Works in the log domain, so `v · e^λ` may overflow `f64`.
pub(super) fn display_values(inputs: &[(&Array2<f64>, f64)], artefact_ratio: f64) -> (Vec<Array2<f64>>, i64) {
    let log10_max = inputs
        .iter()
        .filter_map(|(v, lf)| {
            let m = v.iter().fold(0.0f64, |m, x| m.max(x.abs()));
            (m > 0.0).then(|| m.log10() + lf / LN_10)
        })
        .fold(f64::NEG_INFINITY, f64::max);
    let exponent =
        if !log10_max.is_finite() || (-2.0..4.0).contains(&log10_max) { 0 } else { log10_max.floor() as i64 };
    let shown = inputs
        .iter()
        .map(|(v, lf)| {
            let shift = lf - exponent as f64 * LN_10;
            let floor = negligible_floor(v, artefact_ratio);
            v.mapv(|x| if x.abs() <= floor { 0.0 } else { x.signum() * (x.abs().ln() + shift).exp() })
        })
        .collect();
    (shown, exponent)
}

/// The decimal exponent `e` in superscript digits (`⁻⁸`).
pub(super) fn superscript(e: i64) -> String {
    e.to_string()
        .chars()
        .map(|c| match c {
            '-' => '⁻',
            d => ['⁰', '¹', '²', '³', '⁴', '⁵', '⁶', '⁷', '⁸', '⁹'][d.to_digit(10).unwrap_or(0) as usize],
        })
        .collect()
}

/// `label`, followed by ` × 10^P` in superscript digits when `P ≠ 0`.
pub(super) fn with_exponent(label: &str, exponent: i64) -> String {
    if exponent == 0 {
        return label.to_string();
    }
    format!("{label}  × 10{}", superscript(exponent))
}
