//! Pictures of densities: PNG heatmaps of xy-marginals and line plots of θ-marginals, in the
//! style of the paper's Figs. 6–10.
//!
//! ## What is drawn
//! - [`xy_heatmap`]: `∫ ρ dθ` (frames per length²) over the grid's (x, y) bins, each bin a
//!   rectangle `[x_i ± Δx/2] × [y_j ± Δy/2]`, equal aspect (a unit of x is as long as a unit
//!   of y), tick labels, a colour bar with its own ticks and label, a title.
//! - [`theta_plot`]: `∫∫ ρ dx dy` (frames per radian) over θ ∈ [−π, π], bins sorted by their
//!   wrapped centre angle; the curve is closed periodically at θ = π.
//! - [`side_by_side`]: several xy-marginals in a grid of panels with one shared colour scale
//!   and the same axes in every panel (the union of the panels' extents).
//!
//! ## Colours
//! Empty bins (below) are not drawn (white background: outside the workspace); a thin dark
//! grey line, the **workspace border**, runs along every edge between a drawn bin and an
//! empty one. Positive values use
//! viridis **reversed** — pale yellow for sparse bins, dark purple for dense ones, like the
//! paper's white → dark grey. Negative values (the ripples of a truncated Hermite–Fourier
//! series) use a separate red ramp with **its own linear scale**: the colour bar then has a red
//! segment below zero, with its own tick labels, at least 15 % of the bar high however small the
//! negative values are, so that they are always visible.
//!
//! ## Empty bins
//! A bin is drawn as empty when its value is zero — or, for a result with negative values
//! whose largest magnitude is at most `ARTEFACT_RATIO` = 10⁻⁶ of
//! its peak magnitude, when its magnitude is at most that of the most negative value. Such
//! negative values are artefacts of the method, not of the manipulator: the discrete
//! convolution's moment-corrected kernel has small negative weights (on the paper's arm,
//! `wsdensity workspace`, the xy-marginal's most negative value is 9.7·10⁻⁹ of its peak) and
//! FFT round-off is about 10⁻¹³ of the peak, so the method's own error at a bin is at least
//! that large, and a value no larger is indistinguishable from zero. Drawn, they would put a
//! pale red ring around the whole workspace. The price: bins that do hold a few frames but
//! fewer than the method can resolve are drawn empty too (on the paper's arm 336 of the 3490
//! positive bins, all at the border and in the central hole); an exact or Monte Carlo result
//! draws every one. Counts (enumeration, Monte
//! Carlo) are never negative, so every bin holding a frame is drawn. Negative values above
//! that ratio — the ripples of a truncated Hermite–Fourier series, 10⁻³–10⁻¹ of the peak —
//! are features of the result and are drawn (in red, below). The rule is applied to each
//! result separately, to the marginal that is drawn. The ratio is the method's: [`heatmap`]
//! takes it as an argument, so the spatial pictures share this rule with their own bound
//! (`SPATIAL_ARTEFACT_RATIO` in [`crate::spatial::pictures`]: the spatial convolution's only
//! negative weights are a zero-sum stencil, measured at up to 5·10⁻⁵ of a projection's peak).
//!
//! ## Magnitudes
//! Values are `v · e^λ` (`λ` = `log_factor`, [`crate::histogram::Histogram`]). Tick labels
//! stay short (at most three decimals, else scientific notation such as `−4·10⁻⁸`): when
//! the largest `|v · e^λ|` lies outside `[10⁻², 10⁴)` the labels show the
//! density divided by `10^P`, and the axis label ends in `× 10^P`. This is computed in the log
//! domain, so it works when `v · e^λ` overflows `f64` (the label then says e.g. `× 10⁵³⁶`, i.e.
//! the paper's `× e^λ` written in decimal).
//!
//! ## Files
//! Pictures are drawn in memory and returned as PNG bytes; writing them is the job of
//! [`crate::output`] ([`AtomicFiles::write_picture`](crate::output::AtomicFiles::write_picture)),
//! which stores them with the other files of a result, all or nothing, and names the picture's
//! path in a [`Error::Render`] (drawing failed, or values that cannot be drawn: NaN,
//! infinities).
//!
//! ## Layout of this module
//! The public functions are here; `checks` (values and scaling), `colours`, `ticks`,
//! `layout` and `draw` (primitives, PNG encoding) hold the parts they share (one file each).
//!
//! Text uses the DejaVu Sans font compiled into the binary (the `dejavu` crate), so no system
//! fonts are needed.

use crate::error::{Error, Result};

mod checks;
mod colours;
mod draw;
mod layout;
#[cfg(test)]
mod tests;
mod ticks;

use crate::grid::Grid;
use checks::*;
pub use checks::{ARTEFACT_RATIO, negative_extent};
use colours::*;
use draw::*;
use image::ImageEncoder;
use layout::*;
use ndarray::{Array1, Array2};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use std::f64::consts::{LN_10, PI};
use std::path::PathBuf;
use ticks::*;

/// Font family name under which DejaVu Sans is registered.
const FONT: &str = "sans-serif";
/// Title font size (px).
const TITLE_SIZE: u32 = 22;
/// Panel title font size (px).
const PANEL_TITLE_SIZE: u32 = 17;
/// Axis label font size (px).
const DESC_SIZE: u32 = 18;
/// Tick label font size (px).
const TICK_SIZE: u32 = 15;

/// Height above the plot for the title (px).
const TITLE_H: u32 = 48;
/// Height above each panel for its title (px).
const PANEL_TITLE_H: u32 = 30;
/// Width left of the plot for y tick labels and the axis label (px).
const Y_AREA: u32 = 78;
/// Height below the plot for x tick labels and the axis label (px).
const X_AREA: u32 = 58;
/// Gap between the plot and the colour bar (px).
const CBAR_GAP: u32 = 28;
/// Width of the colour bar with its ticks and label (px).
const CBAR_W: u32 = 135;
/// Width of the coloured strip of the colour bar (px).
const CBAR_STRIP: i32 = 22;
/// Wanted distance between x/y ticks (px).
const TICK_SPACING: f64 = 75.0;
/// Gap between panels (px).
const PANEL_GAP: u32 = 34;
/// Largest plot area side (px).
const PLOT_MAX: u32 = 640;
/// Smallest plot area side (px); data narrower than this get empty margins instead.
const PLOT_MIN: u32 = 140;
/// Least share of the colour bar given to negative values, when there are any.
const NEG_SHARE_MIN: f64 = 0.15;

/// Label of the xy-marginal's colour bar.
const XY_LABEL: &str = "frames per length² (∫ dθ)";
/// Label of the θ-marginal's value axis.
const THETA_LABEL: &str = "frames per radian (∫∫ dx dy)";

/// What a drawing step returns: plotters' errors boxed (turned into [`Error::Render`] by
/// [`render_png`]).
pub(crate) type DrawResult = std::result::Result<(), Box<dyn std::error::Error>>;
/// The in-memory bitmap a picture is drawn on.
pub(crate) type Area<'a> = DrawingArea<BitMapBackend<'a>, Shift>;
pub(crate) use draw::render_png;

/// Draws an xy-marginal `xy · e^log_factor` (frames per length², integrated over θ) as a
/// heatmap PNG (returned as bytes), with axes in length units, equal aspect, a colour bar and `title`.
///
/// `xy` is what [`Histogram::xy_marginal`](crate::histogram::Histogram::xy_marginal) returns.
/// See the [module docs](self) for colours (negative values in red), magnitudes and files.
///
/// # Errors
/// [`Error::Render`] when a value or `log_factor` is not finite or drawing fails,
/// [`Error::InvalidValue`] for a bad grid spacing.
///
/// # Panics
/// When `xy` is not of shape `(grid.nx, grid.ny)`.
pub fn xy_heatmap(xy: &Array2<f64>, grid: &Grid, log_factor: f64, title: &str) -> Result<Vec<u8>> {
    heatmap(xy, grid, log_factor, title, ("x", "y"), XY_LABEL, ARTEFACT_RATIO)
}

/// [`xy_heatmap`] of any plane: `values[(i, j)]` over the bins of `grid` (only its `i0, nx,
/// dx` and `j0, ny, dy` are used), axes named `axes` (horizontal, vertical) and the colour bar
/// labelled `bar_label`. The spatial pictures (projections of a position marginal, the
/// tool-axis map) are drawn with it.
///
/// `artefact_ratio` is the method's bound on its artefacts: negative values whose largest
/// magnitude is at most this fraction of the peak are artefacts, and every value no larger
/// than them is drawn as empty (module docs, "Empty bins"; [`ARTEFACT_RATIO`] for the planar
/// convolution, `crate::spatial::pictures::SPATIAL_ARTEFACT_RATIO` for the spatial one).
///
/// # Errors
/// As [`xy_heatmap`].
///
/// # Panics
/// When `values` is not of shape `(grid.nx, grid.ny)`.
pub fn heatmap(
    xy: &Array2<f64>,
    grid: &Grid,
    log_factor: f64,
    title: &str,
    axes: (&str, &str),
    bar_label: &str,
    artefact_ratio: f64,
) -> Result<Vec<u8>> {
    check_xy(xy, grid, log_factor)?;
    let (shown, exponent) = display_values(&[(xy, log_factor)], artefact_ratio);
    let shown = &shown[0];
    let scale = ColourScale::of(std::slice::from_ref(shown));
    let layout = Layout::fit(extent(grid), PLOT_MAX, PLOT_MAX);
    let width = Y_AREA + layout.pw + CBAR_GAP + CBAR_W;
    let height = TITLE_H + layout.ph + X_AREA;
    render_png((width, height), |root| {
        let plot = Frame::new((Y_AREA, TITLE_H), &layout);
        draw_title(root, title, TITLE_SIZE, (plot.centre().0, 14))?;
        draw_bins(root, &plot, shown, grid, &scale)?;
        draw_plane_axes(root, &plot, true, axes)?;
        if scale.all_zero {
            note_all_zero(root, plot.centre())?;
        }
        let bar = root.clone().shrink((Y_AREA + layout.pw + CBAR_GAP, TITLE_H), (CBAR_W, layout.ph));
        colour_bar(&bar, &scale, &with_exponent(bar_label, exponent))
    })
}

/// Draws a θ-marginal `theta · e^log_factor` (frames per radian, integrated over x and y) as a
/// line plot PNG over θ ∈ [−π, π] (returned as bytes), with `title`.
///
/// `theta` is what [`Histogram::theta_marginal`](crate::histogram::Histogram::theta_marginal)
/// returns; bins are sorted by their centre angle wrapped to `[−π, π)`; when a bin sits at −π
/// (even `Nθ`) the curve is closed at θ = π with its value (the same angle).
///
/// # Errors
/// As [`xy_heatmap`].
///
/// # Panics
/// When `theta.len() != grid.n_theta()`.
pub fn theta_plot(theta: &Array1<f64>, grid: &Grid, log_factor: f64, title: &str) -> Result<Vec<u8>> {
    assert_eq!(theta.len(), grid.n_theta(), "expected a θ-marginal of {} angles, got {}", grid.n_theta(), theta.len());
    grid.spacing.validate("grid")?;
    check_log_factor(log_factor)?;
    if let Some((k, v)) = theta.iter().enumerate().find(|(_, v)| !v.is_finite()) {
        return Err(render_error(format!("angle bin {k} holds {v}; only finite values can be drawn")));
    }
    let as_2d = theta.clone().insert_axis(ndarray::Axis(1));
    let (shown, exponent) = display_values(&[(&as_2d, log_factor)], ARTEFACT_RATIO);
    let mut points: Vec<(f64, f64)> = shown[0].iter().enumerate().map(|(k, v)| (grid.theta_centre(k), *v)).collect();
    points.sort_by(|a, b| a.0.total_cmp(&b.0));
    let all_zero = points.iter().all(|p| p.1 == 0.0);
    let lo = points.iter().fold(0.0f64, |m, p| m.min(p.1));
    let hi = points.iter().fold(0.0f64, |m, p| m.max(p.1));
    let (lo, hi) = if all_zero { (0.0, 1.0) } else { (lo, hi) };
    let pad = 0.06 * (hi - lo);
    let y_range = (if lo < 0.0 { lo - pad } else { 0.0 }, hi + pad);
    let mut line = points.clone();
    if let Some(&(t, v)) = points.first()
        && points.len() > 1
        && (t + PI).abs() < 1e-9
    {
        line.push((PI, v));
    }

    let (pw, ph) = (760u32, 400u32);
    let (width, height) = (Y_AREA + pw + 40, TITLE_H + ph + X_AREA);
    render_png((width, height), |root| {
        let layout = Layout { pw, ph, x: (-PI, PI), y: y_range };
        let plot = Frame::new((Y_AREA, TITLE_H), &layout);
        draw_title(root, title, TITLE_SIZE, (plot.centre().0, 14))?;
        if lo < 0.0 {
            let zero = vec![plot.to_px(-PI, 0.0), plot.to_px(PI, 0.0)];
            root.draw(&PathElement::new(zero, BLACK.mix(0.4).stroke_width(1)))?;
        }
        let colour = ViridisRGB::get_color(0.25);
        let line: Vec<_> = line.iter().map(|&(t, v)| plot.to_px(t, v)).collect();
        root.draw(&PathElement::new(line, colour.stroke_width(2)))?;
        for &(t, v) in &points {
            root.draw(&Circle::new(plot.to_px(t, v), 3, colour.filled()))?;
        }
        let angles = [-PI, -PI / 2.0, 0.0, PI / 2.0, PI];
        let x_ticks: Vec<(f64, String)> = angles.iter().map(|&a| (a, angle_label(a))).collect();
        let (y_ticks, y_dec) = nice_ticks(y_range.0, y_range.1, 6);
        let y_ticks: Vec<(f64, String)> = y_ticks.into_iter().map(|v| (v, format_value_tick(v, y_dec))).collect();
        draw_axes(root, &plot, &x_ticks, &y_ticks, "θ (rad)", Some(&with_exponent(THETA_LABEL, exponent)))?;
        if all_zero {
            note_all_zero(root, plot.centre())?;
        }
        Ok(())
    })
}

/// Draws several xy-marginals side by side (up to three in a row, else a near-square grid of
/// ⌈√n⌉ columns) with one shared colour scale and
/// the same axes in every panel, for comparing methods. Each panel is
/// `(panel title, xy-marginal values, grid, log_factor)`, as for [`xy_heatmap`].
///
/// # Errors
/// As [`xy_heatmap`], and [`Error::Render`] when `panels` is empty.
///
/// # Panics
/// When a panel's array is not of its grid's shape `(nx, ny)`.
pub fn side_by_side(panels: &[(String, Array2<f64>, Grid, f64)], title: &str) -> Result<Vec<u8>> {
    if panels.is_empty() {
        return Err(render_error("no panels to draw"));
    }
    for (_, xy, grid, log_factor) in panels {
        check_xy(xy, grid, *log_factor)?;
    }
    let inputs: Vec<(&Array2<f64>, f64)> = panels.iter().map(|(_, xy, _, lf)| (xy, *lf)).collect();
    let (shown, exponent) = display_values(&inputs, ARTEFACT_RATIO);
    let scale = ColourScale::of(&shown);
    let n = panels.len();
    let cols = if n <= 3 { n } else { (n as f64).sqrt().ceil() as usize };
    let rows = n.div_ceil(cols);
    let ext = panels.iter().map(|p| extent(&p.2)).reduce(Extent::union).expect("panels checked non-empty");
    let gaps = (cols as u32 - 1).saturating_mul(PANEL_GAP);
    let avail_w = ((1000 - Y_AREA - CBAR_GAP - CBAR_W).saturating_sub(gaps) / cols as u32).max(40);
    let avail_h = if rows == 1 { 560 } else { 420 };
    let layout = Layout::fit(ext, avail_w.min(PLOT_MAX), avail_h);
    let cell_w = layout.pw + PANEL_GAP;
    let cell_h = PANEL_TITLE_H + layout.ph + X_AREA;
    let plots_w = cols as u32 * cell_w - PANEL_GAP;
    let width = Y_AREA + plots_w + CBAR_GAP + CBAR_W;
    let height = TITLE_H + rows as u32 * cell_h;
    render_png((width, height), |root| {
        draw_title(root, title, TITLE_SIZE, ((Y_AREA + plots_w / 2) as i32, 12))?;
        for (index, ((name, _, grid, _), values)) in panels.iter().zip(&shown).enumerate() {
            let (r, c) = ((index / cols) as u32, (index % cols) as u32);
            let plot = Frame::new((Y_AREA + c * cell_w, TITLE_H + r * cell_h + PANEL_TITLE_H), &layout);
            draw_title(root, name, PANEL_TITLE_SIZE, (plot.centre().0, plot.py - PANEL_TITLE_H as i32 + 6))?;
            draw_bins(root, &plot, values, grid, &scale)?;
            draw_xy_axes(root, &plot, c == 0)?;
            if values.iter().all(|v| *v == 0.0) {
                note_all_zero(root, plot.centre())?;
            }
        }
        let bar_h = rows as u32 * cell_h - PANEL_TITLE_H - X_AREA;
        let bar = root.clone().shrink((Y_AREA + plots_w + CBAR_GAP, TITLE_H + PANEL_TITLE_H), (CBAR_W, bar_h));
        colour_bar(&bar, &scale, &with_exponent(XY_LABEL, exponent))
    })
}
