//! The colour scale: reversed viridis for positive values, a red ramp for negative ones.

use super::*;

/// Maps shown values to colours: reversed viridis on `(0, hi]`, a red ramp on `[lo, 0)`.
pub(super) struct ColourScale {
    /// Least value (≤ 0).
    pub(super) lo: f64,
    /// Greatest value (> 0; 1 when there are no positive values).
    pub(super) hi: f64,
    /// True when every value is zero.
    pub(super) all_zero: bool,
}

impl ColourScale {
    /// The scale covering all of `values`.
    pub(super) fn of(values: &[Array2<f64>]) -> ColourScale {
        let lo = values.iter().flat_map(|v| v.iter()).fold(0.0f64, |m, x| m.min(*x));
        let hi = values.iter().flat_map(|v| v.iter()).fold(0.0f64, |m, x| m.max(*x));
        ColourScale { lo, hi: if hi > 0.0 { hi } else { 1.0 }, all_zero: lo == 0.0 && hi == 0.0 }
    }

    /// The colour of a value; `None` for zero (left as background).
    pub(super) fn colour(&self, v: f64) -> Option<RGBColor> {
        if v > 0.0 {
            Some(ViridisRGB::get_color(1.0 - (v / self.hi).clamp(0.0, 1.0)))
        } else if v < 0.0 {
            Some(negative_colour((v / self.lo).clamp(0.0, 1.0)))
        } else {
            None
        }
    }

    /// Share of the colour bar's height given to negative values.
    pub(super) fn negative_share(&self) -> f64 {
        if self.lo >= 0.0 { 0.0 } else { (-self.lo / (self.hi - self.lo)).clamp(NEG_SHARE_MIN, 0.5) }
    }
}

/// Red ramp for negative values: `t = 0` light salmon (tiny), `t = 1` dark red (most negative).
pub(super) fn negative_colour(t: f64) -> RGBColor {
    let (a, b) = ((252.0, 174.0, 145.0), (153.0, 0.0, 13.0));
    let mix = |p: f64, q: f64| (p + (q - p) * t).round() as u8;
    RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}
