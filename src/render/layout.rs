//! Picture layout: the box a grid covers and plot sizes with equal aspect.

use super::*;

/// The (x, y) box a grid's bins cover: `[x_first − Δx/2, x_last + Δx/2]` and likewise in y
/// (one bin's box at the first index when the grid has no bins in x or y).
#[derive(Debug, Clone, Copy)]
pub(super) struct Extent {
    pub(super) x: (f64, f64),
    pub(super) y: (f64, f64),
}

impl Extent {
    /// The smallest box holding both.
    pub(super) fn union(self, o: Extent) -> Extent {
        Extent { x: (self.x.0.min(o.x.0), self.x.1.max(o.x.1)), y: (self.y.0.min(o.y.0), self.y.1.max(o.y.1)) }
    }
}

/// The box of a grid's bins.
pub(super) fn extent(grid: &Grid) -> Extent {
    let side = |first: i64, n: usize, d: f64| ((first as f64 - 0.5) * d, ((first + n.max(1) as i64) as f64 - 0.5) * d);
    Extent { x: side(grid.i0, grid.nx, grid.spacing.dx), y: side(grid.j0, grid.ny, grid.spacing.dy) }
}

/// Plot area size and shown ranges with equal aspect.
#[derive(Debug, Clone, Copy)]
pub(super) struct Layout {
    /// Plot area width (px).
    pub(super) pw: u32,
    /// Plot area height (px).
    pub(super) ph: u32,
    /// Shown x range.
    pub(super) x: (f64, f64),
    /// Shown y range.
    pub(super) y: (f64, f64),
}

impl Layout {
    /// The largest plot area within `max_w × max_h` px showing `ext` at one scale in x and y;
    /// a side that would be shorter than [`PLOT_MIN`] px is widened and its range extended
    /// around the data, so the scale stays equal.
    pub(super) fn fit(ext: Extent, max_w: u32, max_h: u32) -> Layout {
        let (w, h) = (ext.x.1 - ext.x.0, ext.y.1 - ext.y.0);
        let px_per_unit = (max_w as f64 / w).min(max_h as f64 / h);
        let side = |len: f64, range: (f64, f64), max: u32| {
            let px = ((len * px_per_unit).round() as u32).clamp(PLOT_MIN.min(max), max);
            let shown = px as f64 / px_per_unit;
            let mid = 0.5 * (range.0 + range.1);
            (px, (mid - shown / 2.0, mid + shown / 2.0))
        };
        let (pw, x) = side(w, ext.x, max_w);
        let (ph, y) = side(h, ext.y, max_h);
        Layout { pw, ph, x, y }
    }
}
