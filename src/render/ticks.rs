//! Tick positions and labels.

use super::*;

/// Ticks at multiples of a 1-2-5 step inside `[lo, hi]`, about `target` intervals (the step
/// nearest to `(hi − lo)/target`), and the number of decimals their labels need.
pub(super) fn nice_ticks(lo: f64, hi: f64, target: usize) -> (Vec<f64>, usize) {
    let span = hi - lo;
    if !(span.is_finite() && span > 0.0) {
        return (vec![lo], 0);
    }
    ticks_every(lo, hi, nice_step(span / target.max(1) as f64))
}

/// The 1-2-5 number nearest to `raw` (> 0).
pub(super) fn nice_step(raw: f64) -> f64 {
    let mag = 10f64.powf(raw.log10().floor());
    let norm = raw / mag;
    mag * if norm < 1.5 {
        1.0
    } else if norm < 3.5 {
        2.0
    } else if norm < 7.5 {
        5.0
    } else {
        10.0
    }
}

/// The multiples of `step` inside `[lo, hi]` and the number of decimals their labels need.
pub(super) fn ticks_every(lo: f64, hi: f64, step: f64) -> (Vec<f64>, usize) {
    let first = (lo / step - 1e-9).ceil() as i64;
    let last = (hi / step + 1e-9).floor() as i64;
    let ticks = (first..=last).map(|k| k as f64 * step).collect();
    let decimals = if step >= 1.0 { 0 } else { (-step.log10() - 1e-9).ceil() as usize };
    (ticks, decimals)
}

/// A tick label with `decimals` decimals and a true minus sign (never "−0").
pub(super) fn format_tick(v: f64, decimals: usize) -> String {
    let s = format!("{v:.decimals$}");
    match s.strip_prefix('-') {
        Some(rest) if rest.chars().all(|c| c == '0' || c == '.') => rest.to_string(),
        Some(rest) => format!("−{rest}"),
        None => s,
    }
}

/// Most decimals a value label is written with; finer labels use scientific notation.
pub(super) const MAX_DECIMALS: usize = 3;

/// A value label as [`format_tick`], or in scientific notation (`−4·10⁻⁸`, mantissa to one
/// decimal when needed) when it would need more than [`MAX_DECIMALS`] decimals — short
/// labels at any magnitude, so nothing runs off the picture.
pub(super) fn format_value_tick(v: f64, decimals: usize) -> String {
    if decimals <= MAX_DECIMALS || v == 0.0 {
        return format_tick(v, decimals.min(MAX_DECIMALS));
    }
    let e = v.abs().log10().floor() as i64;
    let m = v / 10f64.powi(e as i32);
    let m = if (m.round() - m).abs() < 1e-6 { format_tick(m, 0) } else { format_tick(m, 1) };
    format!("{m}·10{}", superscript(e))
}

/// Label of an angle tick at a multiple of π/2.
pub(super) fn angle_label(v: f64) -> String {
    match (v / (PI / 2.0)).round() as i64 {
        -2 => "−π".into(),
        -1 => "−π/2".into(),
        0 => "0".into(),
        1 => "π/2".into(),
        2 => "π".into(),
        _ => format_tick(v, 2),
    }
}
