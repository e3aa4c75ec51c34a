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
//! Zero bins are not drawn (white background: outside the workspace). Positive values use
//! viridis **reversed** — pale yellow for sparse bins, dark purple for dense ones, like the
//! paper's white → dark grey. Negative values (the ripples of a truncated Hermite–Fourier
//! series) use a separate red ramp with **its own linear scale**: the colour bar then has a red
//! segment below zero, with its own tick labels, at least 15 % of the bar high however small the
//! negative values are, so that they are always visible.
//!
//! ## Magnitudes
//! Values are `v · e^λ` (`λ` = `log_factor`, [`crate::histogram::Histogram`]). Tick labels
//! stay short: when the largest `|v · e^λ|` lies outside `[10⁻², 10⁴)` the labels show the
//! density divided by `10^P`, and the axis label ends in `× 10^P`. This is computed in the log
//! domain, so it works when `v · e^λ` overflows `f64` (the label then says e.g. `× 10⁵³⁶`, i.e.
//! the paper's `× e^λ` written in decimal).
//!
//! ## Files
//! Pictures are drawn in memory, encoded as PNG into `<name>.tmp` next to the target and
//! renamed over it, so a failure never leaves a half-written picture. Errors name the target
//! path: [`Error::Io`] for the file system, [`Error::Render`] for drawing and for values that
//! cannot be drawn (NaN, infinities).
//!
//! Text uses the DejaVu Sans font compiled into the binary (the `dejavu` crate), so no system
//! fonts are needed.

use crate::error::{Error, Result};
use crate::grid::Grid;
use image::ImageEncoder;
use ndarray::{Array1, Array2};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use std::f64::consts::{LN_10, PI};
use std::io::Write;
use std::path::{Path, PathBuf};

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

type DrawResult = std::result::Result<(), Box<dyn std::error::Error>>;
type Area<'a> = DrawingArea<BitMapBackend<'a>, Shift>;

// # Public API

/// Draws an xy-marginal `xy · e^log_factor` (frames per length², integrated over θ) as a
/// heatmap PNG at `path`, with axes in length units, equal aspect, a colour bar and `title`.
///
/// `xy` is what [`Histogram::xy_marginal`](crate::histogram::Histogram::xy_marginal) returns.
/// See the [module docs](self) for colours (negative values in red), magnitudes and files.
///
/// # Errors
/// [`Error::Render`] when a value or `log_factor` is not finite or drawing fails,
/// [`Error::InvalidValue`] for a bad grid spacing, [`Error::Io`] when the file cannot be written.
///
/// # Panics
/// When `xy` is not of shape `(grid.nx, grid.ny)`.
pub fn xy_heatmap(path: &Path, xy: &Array2<f64>, grid: &Grid, log_factor: f64, title: &str) -> Result<()> {
    check_xy(path, xy, grid, log_factor)?;
    let (shown, exponent) = display_values(&[(xy, log_factor)]);
    let shown = &shown[0];
    let scale = ColourScale::of(std::slice::from_ref(shown));
    let layout = Layout::fit(extent(grid), PLOT_MAX, PLOT_MAX);
    let width = Y_AREA + layout.pw + CBAR_GAP + CBAR_W;
    let height = TITLE_H + layout.ph + X_AREA;
    render_png(path, (width, height), |root| {
        let plot = Frame::new((Y_AREA, TITLE_H), &layout);
        draw_title(root, title, TITLE_SIZE, (plot.centre().0, 14))?;
        draw_bins(root, &plot, shown, grid, &scale)?;
        draw_xy_axes(root, &plot, true)?;
        if scale.all_zero {
            note_all_zero(root, plot.centre())?;
        }
        let bar = root.clone().shrink((Y_AREA + layout.pw + CBAR_GAP, TITLE_H), (CBAR_W, layout.ph));
        colour_bar(&bar, &scale, &with_exponent(XY_LABEL, exponent))
    })
}

/// Draws a θ-marginal `theta · e^log_factor` (frames per radian, integrated over x and y) as a
/// line plot PNG over θ ∈ [−π, π] at `path`, with `title`.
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
pub fn theta_plot(path: &Path, theta: &Array1<f64>, grid: &Grid, log_factor: f64, title: &str) -> Result<()> {
    assert_eq!(theta.len(), grid.n_theta(), "expected a θ-marginal of {} angles, got {}", grid.n_theta(), theta.len());
    grid.spacing.validate("grid")?;
    check_log_factor(path, log_factor)?;
    if let Some((k, v)) = theta.iter().enumerate().find(|(_, v)| !v.is_finite()) {
        return Err(render_error(path, format!("angle bin {k} holds {v}; only finite values can be drawn")));
    }
    let as_2d = theta.clone().insert_axis(ndarray::Axis(1));
    let (shown, exponent) = display_values(&[(&as_2d, log_factor)]);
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
    render_png(path, (width, height), |root| {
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
        let y_ticks: Vec<(f64, String)> = y_ticks.into_iter().map(|v| (v, format_tick(v, y_dec))).collect();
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
pub fn side_by_side(path: &Path, panels: &[(String, Array2<f64>, Grid, f64)], title: &str) -> Result<()> {
    if panels.is_empty() {
        return Err(render_error(path, "no panels to draw"));
    }
    for (_, xy, grid, log_factor) in panels {
        check_xy(path, xy, grid, *log_factor)?;
    }
    let inputs: Vec<(&Array2<f64>, f64)> = panels.iter().map(|(_, xy, _, lf)| (xy, *lf)).collect();
    let (shown, exponent) = display_values(&inputs);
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
    render_png(path, (width, height), |root| {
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

// # Checks and scaling

/// The error for a picture that cannot be drawn.
fn render_error(path: &Path, message: impl Into<String>) -> Error {
    Error::Render { path: path.to_path_buf(), message: message.into() }
}

/// Refuses a non-finite log factor.
fn check_log_factor(path: &Path, log_factor: f64) -> Result<()> {
    if !log_factor.is_finite() {
        return Err(render_error(path, format!("log factor is {log_factor}; it must be finite")));
    }
    Ok(())
}

/// Checks an xy-marginal against its grid (shape: panic; values, spacing: errors).
fn check_xy(path: &Path, xy: &Array2<f64>, grid: &Grid, log_factor: f64) -> Result<()> {
    assert_eq!(
        xy.dim(),
        (grid.nx, grid.ny),
        "expected an xy-marginal of shape (nx, ny) = ({}, {}), got {:?}",
        grid.nx,
        grid.ny,
        xy.dim()
    );
    grid.spacing.validate("grid")?;
    check_log_factor(path, log_factor)?;
    if let Some(((i, j), v)) = xy.indexed_iter().find(|(_, v)| !v.is_finite()) {
        return Err(render_error(path, format!("bin ({i}, {j}) holds {v}; only finite values can be drawn")));
    }
    Ok(())
}

/// The values `v · e^λ / 10^P` of each input for one shared decimal exponent `P`, chosen so
/// the largest shown magnitude lies in `[1, 10)` — or `P = 0` when the largest true magnitude
/// lies in `[10⁻², 10⁴)`. Works in the log domain, so `v · e^λ` may overflow `f64`.
fn display_values(inputs: &[(&Array2<f64>, f64)]) -> (Vec<Array2<f64>>, i32) {
    let log10_max = inputs
        .iter()
        .filter_map(|(v, lf)| {
            let m = v.iter().fold(0.0f64, |m, x| m.max(x.abs()));
            (m > 0.0).then(|| m.log10() + lf / LN_10)
        })
        .fold(f64::NEG_INFINITY, f64::max);
    let exponent =
        if !log10_max.is_finite() || (-2.0..4.0).contains(&log10_max) { 0 } else { log10_max.floor() as i32 };
    let shown = inputs
        .iter()
        .map(|(v, lf)| {
            let shift = lf - exponent as f64 * LN_10;
            v.mapv(|x| if x == 0.0 { 0.0 } else { x.signum() * (x.abs().ln() + shift).exp() })
        })
        .collect();
    (shown, exponent)
}

/// `label`, followed by ` × 10^P` in superscript digits when `P ≠ 0`.
fn with_exponent(label: &str, exponent: i32) -> String {
    if exponent == 0 {
        return label.to_string();
    }
    let sup: String = exponent
        .to_string()
        .chars()
        .map(|c| match c {
            '-' => '⁻',
            d => ['⁰', '¹', '²', '³', '⁴', '⁵', '⁶', '⁷', '⁸', '⁹'][d.to_digit(10).unwrap_or(0) as usize],
        })
        .collect();
    format!("{label}  × 10{sup}")
}

// # Colours

/// Maps shown values to colours: reversed viridis on `(0, hi]`, a red ramp on `[lo, 0)`.
struct ColourScale {
    /// Least value (≤ 0).
    lo: f64,
    /// Greatest value (> 0; 1 when there are no positive values).
    hi: f64,
    /// True when every value is zero.
    all_zero: bool,
}

impl ColourScale {
    /// The scale covering all of `values`.
    fn of(values: &[Array2<f64>]) -> ColourScale {
        let lo = values.iter().flat_map(|v| v.iter()).fold(0.0f64, |m, x| m.min(*x));
        let hi = values.iter().flat_map(|v| v.iter()).fold(0.0f64, |m, x| m.max(*x));
        ColourScale { lo, hi: if hi > 0.0 { hi } else { 1.0 }, all_zero: lo == 0.0 && hi == 0.0 }
    }

    /// The colour of a value; `None` for zero (left as background).
    fn colour(&self, v: f64) -> Option<RGBColor> {
        if v > 0.0 {
            Some(ViridisRGB::get_color(1.0 - (v / self.hi).clamp(0.0, 1.0)))
        } else if v < 0.0 {
            Some(negative_colour((v / self.lo).clamp(0.0, 1.0)))
        } else {
            None
        }
    }

    /// Share of the colour bar's height given to negative values.
    fn negative_share(&self) -> f64 {
        if self.lo >= 0.0 { 0.0 } else { (-self.lo / (self.hi - self.lo)).clamp(NEG_SHARE_MIN, 0.5) }
    }
}

/// Red ramp for negative values: `t = 0` light salmon (tiny), `t = 1` dark red (most negative).
fn negative_colour(t: f64) -> RGBColor {
    let (a, b) = ((252.0, 174.0, 145.0), (153.0, 0.0, 13.0));
    let mix = |p: f64, q: f64| (p + (q - p) * t).round() as u8;
    RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

// # Ticks

/// Ticks at multiples of a 1-2-5 step inside `[lo, hi]`, about `target` intervals (the step
/// nearest to `(hi − lo)/target`), and the number of decimals their labels need.
fn nice_ticks(lo: f64, hi: f64, target: usize) -> (Vec<f64>, usize) {
    let span = hi - lo;
    if !(span.is_finite() && span > 0.0) {
        return (vec![lo], 0);
    }
    ticks_every(lo, hi, nice_step(span / target.max(1) as f64))
}

/// The 1-2-5 number nearest to `raw` (> 0).
fn nice_step(raw: f64) -> f64 {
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
fn ticks_every(lo: f64, hi: f64, step: f64) -> (Vec<f64>, usize) {
    let first = (lo / step - 1e-9).ceil() as i64;
    let last = (hi / step + 1e-9).floor() as i64;
    let ticks = (first..=last).map(|k| k as f64 * step).collect();
    let decimals = if step >= 1.0 { 0 } else { (-step.log10() - 1e-9).ceil() as usize };
    (ticks, decimals)
}

/// A tick label with `decimals` decimals and a true minus sign (never "−0").
fn format_tick(v: f64, decimals: usize) -> String {
    let s = format!("{v:.decimals$}");
    match s.strip_prefix('-') {
        Some(rest) if rest.chars().all(|c| c == '0' || c == '.') => rest.to_string(),
        Some(rest) => format!("−{rest}"),
        None => s,
    }
}

/// Label of an angle tick at a multiple of π/2.
fn angle_label(v: f64) -> String {
    match (v / (PI / 2.0)).round() as i64 {
        -2 => "−π".into(),
        -1 => "−π/2".into(),
        0 => "0".into(),
        1 => "π/2".into(),
        2 => "π".into(),
        _ => format_tick(v, 2),
    }
}

// # Layout

/// The (x, y) box a grid's bins cover: `[x_first − Δx/2, x_last + Δx/2]` and likewise in y
/// (one bin's box at the first index when the grid has no bins in x or y).
#[derive(Debug, Clone, Copy)]
struct Extent {
    x: (f64, f64),
    y: (f64, f64),
}

impl Extent {
    /// The smallest box holding both.
    fn union(self, o: Extent) -> Extent {
        Extent { x: (self.x.0.min(o.x.0), self.x.1.max(o.x.1)), y: (self.y.0.min(o.y.0), self.y.1.max(o.y.1)) }
    }
}

/// The box of a grid's bins.
fn extent(grid: &Grid) -> Extent {
    let side = |first: i64, n: usize, d: f64| ((first as f64 - 0.5) * d, ((first + n.max(1) as i64) as f64 - 0.5) * d);
    Extent { x: side(grid.i0, grid.nx, grid.spacing.dx), y: side(grid.j0, grid.ny, grid.spacing.dy) }
}

/// Plot area size and shown ranges with equal aspect.
#[derive(Debug, Clone, Copy)]
struct Layout {
    /// Plot area width (px).
    pw: u32,
    /// Plot area height (px).
    ph: u32,
    /// Shown x range.
    x: (f64, f64),
    /// Shown y range.
    y: (f64, f64),
}

impl Layout {
    /// The largest plot area within `max_w × max_h` px showing `ext` at one scale in x and y;
    /// a side that would be shorter than [`PLOT_MIN`] px is widened and its range extended
    /// around the data, so the scale stays equal.
    fn fit(ext: Extent, max_w: u32, max_h: u32) -> Layout {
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

// # Drawing

/// The text style of the given size.
fn text(size: u32) -> TextStyle<'static> {
    (FONT, size).into_font().color(&BLACK)
}

/// Registers DejaVu Sans as "sans-serif" for plotters, once per process.
fn register_fonts() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        // A failure here (impossible for the embedded font) shows later as a font error.
        let _ = plotters::style::register_font(FONT, FontStyle::Normal, dejavu::sans::regular());
    });
}

/// Draws a picture of `size` px in memory with `draw` and writes it to `path` atomically.
fn render_png(path: &Path, size: (u32, u32), draw: impl FnOnce(&Area) -> DrawResult) -> Result<()> {
    register_fonts();
    let (w, h) = size;
    let mut buf = vec![255u8; w as usize * h as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| render_error(path, e.to_string()))?;
        draw(&root).map_err(|e| render_error(path, e.to_string()))?;
        root.present().map_err(|e| render_error(path, e.to_string()))?;
    }
    write_png_atomic(path, &buf, size)
}

/// Encodes an RGB buffer as PNG into `<file name>.tmp` beside `path`, then renames it to `path`;
/// the temporary file is removed on failure.
fn write_png_atomic(path: &Path, rgb: &[u8], (w, h): (u32, u32)) -> Result<()> {
    let Some(name) = path.file_name() else {
        return Err(render_error(path, "the path names no file"));
    };
    let mut tmp_name = name.to_os_string();
    tmp_name.push(".tmp");
    let tmp: PathBuf = path.with_file_name(tmp_name);
    let write = || -> Result<()> {
        let file = std::fs::File::create(&tmp).map_err(|e| Error::io(path, e))?;
        let mut out = std::io::BufWriter::new(file);
        image::codecs::png::PngEncoder::new(&mut out)
            .write_image(rgb, w, h, image::ColorType::Rgb8)
            .map_err(|e| render_error(path, format!("PNG encoding failed: {e}")))?;
        out.flush().map_err(|e| Error::io(path, e))?;
        let file = out.into_inner().map_err(|e| Error::io(path, e.into_error()))?;
        file.sync_all().map_err(|e| Error::io(path, e))?;
        std::fs::rename(&tmp, path).map_err(|e| Error::io(path, e))
    };
    let result = write();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

/// A plot area in picture pixels and the data ranges it shows; y grows upwards.
struct Frame {
    /// Left edge (px).
    px: i32,
    /// Top edge (px).
    py: i32,
    /// Width (px).
    w: i32,
    /// Height (px).
    h: i32,
    /// Shown x range.
    x: (f64, f64),
    /// Shown y range.
    y: (f64, f64),
}

impl Frame {
    /// The plot area of `layout` with its top left corner at `(left, top)`.
    fn new((left, top): (u32, u32), layout: &Layout) -> Frame {
        Frame { px: left as i32, py: top as i32, w: layout.pw as i32, h: layout.ph as i32, x: layout.x, y: layout.y }
    }

    /// Pixel of the data point `(x, y)`.
    fn to_px(&self, x: f64, y: f64) -> (i32, i32) {
        let fx = (x - self.x.0) / (self.x.1 - self.x.0);
        let fy = (y - self.y.0) / (self.y.1 - self.y.0);
        (self.px + (fx * self.w as f64).round() as i32, self.py + self.h - (fy * self.h as f64).round() as i32)
    }

    /// Centre pixel.
    fn centre(&self) -> (i32, i32) {
        (self.px + self.w / 2, self.py + self.h / 2)
    }
}

/// Draws `title` centred at `at` (its top edge).
fn draw_title(root: &Area, title: &str, size: u32, at: (i32, i32)) -> DrawResult {
    root.draw_text(title, &text(size).pos(Pos::new(HPos::Center, VPos::Top)), at)?;
    Ok(())
}

/// Axes for an xy-marginal: ticks at one 1-2-5 step in x and y, about [`TICK_SPACING`] px
/// apart; x and y named; y tick labels only when `y_labels` (panels right of the first share
/// the first one's).
fn draw_xy_axes(root: &Area, plot: &Frame, y_labels: bool) -> DrawResult {
    let px_per_unit = plot.w as f64 / (plot.x.1 - plot.x.0);
    let step = nice_step(TICK_SPACING / px_per_unit);
    let (x_ticks, x_dec) = ticks_every(plot.x.0, plot.x.1, step);
    let (y_ticks, y_dec) = ticks_every(plot.y.0, plot.y.1, step);
    let x_ticks: Vec<(f64, String)> = x_ticks.into_iter().map(|v| (v, format_tick(v, x_dec))).collect();
    let y_ticks: Vec<(f64, String)> =
        y_ticks.into_iter().map(|v| (v, if y_labels { format_tick(v, y_dec) } else { String::new() })).collect();
    draw_axes(root, plot, &x_ticks, &y_ticks, "x", y_labels.then_some("y"))
}

/// Draws the frame around `plot`, outward ticks with labels on the bottom and left edges, and
/// the axis names (`y_desc` rotated, when given).
fn draw_axes(
    root: &Area,
    plot: &Frame,
    x_ticks: &[(f64, String)],
    y_ticks: &[(f64, String)],
    x_desc: &str,
    y_desc: Option<&str>,
) -> DrawResult {
    let (l, t, r, b) = (plot.px, plot.py, plot.px + plot.w, plot.py + plot.h);
    root.draw(&PathElement::new(vec![(l, t), (r, t), (r, b), (l, b), (l, t)], BLACK.stroke_width(1)))?;
    let x_style = text(TICK_SIZE).pos(Pos::new(HPos::Center, VPos::Top));
    for (v, label) in x_ticks {
        let (x, _) = plot.to_px(*v, plot.y.0);
        root.draw(&PathElement::new(vec![(x, b), (x, b + 5)], BLACK.stroke_width(1)))?;
        root.draw_text(label, &x_style, (x, b + 9))?;
    }
    let y_style = text(TICK_SIZE).pos(Pos::new(HPos::Right, VPos::Center));
    for (v, label) in y_ticks {
        let (_, y) = plot.to_px(plot.x.0, *v);
        root.draw(&PathElement::new(vec![(l - 5, y), (l, y)], BLACK.stroke_width(1)))?;
        root.draw_text(label, &y_style, (l - 8, y))?;
    }
    let desc = text(DESC_SIZE).pos(Pos::new(HPos::Center, VPos::Top));
    root.draw_text(x_desc, &desc, ((l + r) / 2, b + 31))?;
    if let Some(y_desc) = y_desc {
        let style = text(DESC_SIZE).transform(FontTransform::Rotate270).pos(Pos::new(HPos::Center, VPos::Center));
        root.draw_text(y_desc, &style, (l - Y_AREA as i32 + 14, (t + b) / 2))?;
    }
    Ok(())
}

/// Fills each non-zero bin's rectangle `[x_i ± Δx/2] × [y_j ± Δy/2]` with its colour.
fn draw_bins(root: &Area, plot: &Frame, values: &Array2<f64>, grid: &Grid, scale: &ColourScale) -> DrawResult {
    let (hx, hy) = (grid.spacing.dx / 2.0, grid.spacing.dy / 2.0);
    for ((i, j), v) in values.indexed_iter() {
        if let Some(c) = scale.colour(*v) {
            let (x, y) = (grid.x_centre(i), grid.y_centre(j));
            let (x0, y0) = plot.to_px(x - hx, y + hy);
            let (x1, y1) = plot.to_px(x + hx, y - hy);
            root.draw(&Rectangle::new([(x0, y0), (x1, y1)], c.filled()))?;
        }
    }
    Ok(())
}

/// Writes "all bins are zero" centred at `at`.
fn note_all_zero(root: &Area, at: (i32, i32)) -> DrawResult {
    let grey = RGBColor(110, 110, 110);
    let style = text(DESC_SIZE).color(&grey).pos(Pos::new(HPos::Center, VPos::Center));
    root.draw_text("all bins are zero", &style, at)?;
    Ok(())
}

/// Draws the colour bar filling `area`'s height: the strip, ticks with labels and the rotated
/// `label`. With negative values the strip has a red segment at the bottom on its own scale.
fn colour_bar(area: &Area, scale: &ColourScale, label: &str) -> DrawResult {
    let (_, h) = area.dim_in_pixel();
    let h = h as i32;
    let neg_h = (scale.negative_share() * h as f64).round() as i32;
    let pos_h = h - neg_h;
    // Row → value: positive part top (hi) to pos_h (0); negative part pos_h (0) to h (lo).
    let value_at = |row: f64| {
        if row <= pos_h as f64 {
            scale.hi * (1.0 - row / pos_h as f64)
        } else {
            scale.lo * (row - pos_h as f64) / neg_h as f64
        }
    };
    let row_of = |v: f64| {
        if v >= 0.0 {
            (pos_h as f64 * (1.0 - v / scale.hi)).round() as i32
        } else {
            (pos_h as f64 + neg_h as f64 * v / scale.lo).round() as i32
        }
    };
    for row in 0..h {
        let v = value_at(row as f64 + 0.5);
        let c = scale.colour(v).unwrap_or(WHITE);
        area.draw(&Rectangle::new([(0, row), (CBAR_STRIP, row + 1)], c.filled()))?;
    }
    area.draw(&Rectangle::new([(0, 0), (CBAR_STRIP, h - 1)], BLACK.stroke_width(1)))?;
    let (pos_ticks, pos_dec) = nice_ticks(0.0, scale.hi, (pos_h / 80).max(2) as usize);
    let mut ticks: Vec<(f64, String)> = pos_ticks.into_iter().map(|v| (v, format_tick(v, pos_dec))).collect();
    if neg_h > 0 {
        area.draw(&PathElement::new(vec![(0, pos_h), (CBAR_STRIP, pos_h)], BLACK.stroke_width(1)))?;
        let (neg_ticks, neg_dec) = nice_ticks(scale.lo, 0.0, (neg_h / 45).max(2) as usize);
        let below: Vec<f64> = neg_ticks.into_iter().filter(|v| *v < 0.0).collect();
        if below.is_empty() {
            // Too narrow for a round tick: label the most negative value itself.
            let dec = (2.0 - (-scale.lo).log10().floor()).max(0.0) as usize;
            ticks.push((scale.lo, format_tick(scale.lo, dec)));
        } else {
            ticks.extend(below.into_iter().map(|v| (v, format_tick(v, neg_dec))));
        }
    }
    let tick_style = text(TICK_SIZE).pos(Pos::new(HPos::Left, VPos::Center));
    let mut widest = 0;
    for (v, label) in &ticks {
        let row = row_of(*v).clamp(0, h - 1);
        area.draw(&PathElement::new(vec![(CBAR_STRIP, row), (CBAR_STRIP + 6, row)], BLACK.stroke_width(1)))?;
        area.draw_text(label, &tick_style, (CBAR_STRIP + 9, row))?;
        widest = widest.max(area.estimate_text_size(label, &tick_style)?.0 as i32);
    }
    // The label, rotated, beside the tick labels: on one line if it fits the bar's height, else
    // broken before "×" into two, else in a smaller font.
    let lines: Vec<&str> = match label.split_once("  × ") {
        Some((a, _)) if area.estimate_text_size(label, &text(DESC_SIZE))?.0 as i32 > h => {
            vec![a, &label[a.len() + 2..]]
        }
        _ => vec![label],
    };
    let mut size = DESC_SIZE;
    while size > 10 && lines.iter().any(|l| area.estimate_text_size(l, &text(size)).map_or(0, |s| s.0) as i32 > h) {
        size -= 1;
    }
    let style = text(size).transform(FontTransform::Rotate270).pos(Pos::new(HPos::Center, VPos::Center));
    let mut x = CBAR_STRIP + 9 + widest + 10 + size as i32 / 2;
    for line in lines {
        area.draw_text(line, &style, (x, h / 2))?;
        x += size as i32 + 4;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::Spacing;
    use ndarray::{Array3, Axis};

    /// Width and height from a PNG file's IHDR chunk.
    fn png_size(path: &Path) -> (u32, u32) {
        let bytes = std::fs::read(path).expect("picture written");
        assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "not a PNG: {}", path.display());
        assert_eq!(&bytes[12..16], b"IHDR");
        let be = |o: usize| u32::from_be_bytes(bytes[o..o + 4].try_into().unwrap());
        (be(16), be(20))
    }

    /// Where pictures go: `$WSDENSITY_KEEP_PICTURES` if set (to look at them), else a temp dir.
    fn out_dir() -> (Option<tempfile::TempDir>, PathBuf) {
        match std::env::var_os("WSDENSITY_KEEP_PICTURES") {
            Some(d) => {
                std::fs::create_dir_all(&d).unwrap();
                (None, PathBuf::from(d))
            }
            None => {
                let t = tempfile::tempdir().unwrap();
                let p = t.path().to_path_buf();
                (Some(t), p)
            }
        }
    }

    fn paper_grid(i0: i64, nx: usize, j0: i64, ny: usize) -> Grid {
        Grid { spacing: Spacing::default(), i0, nx, j0, ny }
    }

    /// A crescent-shaped density on a 40×30×50 grid (Δx = 0.05): an arc of radius 0.75 about
    /// (−0.025, −0.05), denser at the top, orientations near the arc's tangent; total mass 4^12.
    /// With `ripple`, a small negative ripple around it, like a truncated series.
    fn crescent(ripple: bool) -> (Array3<f64>, Grid) {
        let grid = paper_grid(-20, 40, -6, 30);
        let mut v = Array3::<f64>::zeros(grid.shape());
        for ((i, j, k), val) in v.indexed_iter_mut() {
            let (x, y, t) = (grid.x_centre(i), grid.y_centre(j), grid.theta_centre(k));
            let (dx, dy) = (x + 0.025, y + 0.05);
            let r = (dx * dx + dy * dy).sqrt();
            let phi = dy.atan2(dx);
            let along = if (0.25..PI - 0.25).contains(&phi) {
                1.0
            } else {
                (-((phi - PI / 2.0).abs() - (PI / 2.0 - 0.25)).powi(2) / 0.02).exp()
            };
            let radial = (-(r - 0.75).powi(2) / (2.0 * 0.07f64.powi(2))).exp();
            let tangent = phi - PI / 2.0;
            let orient = ((t - tangent).cos() - 1.0).exp() * 4.0;
            let mut d = along * radial * orient * (1.0 + 1.5 * phi.sin().max(0.0));
            if d < 2e-3 {
                d = 0.0; // outside the workspace
            }
            if ripple && d == 0.0 && r < 1.0 {
                d -= 0.03 * (r * 14.0).sin().max(0.0) * (1.0 - r);
            }
            *val = d;
        }
        let mass = v.sum() * grid.bin_volume();
        v.mapv_inplace(|d| d * 16_777_216.0 / mass);
        (v, grid)
    }

    fn xy_of(v: &Array3<f64>, grid: &Grid) -> Array2<f64> {
        v.sum_axis(Axis(2)) * grid.spacing.dtheta()
    }

    fn assert_png(path: &Path, w: std::ops::RangeInclusive<u32>, h: std::ops::RangeInclusive<u32>) {
        let (pw, ph) = png_size(path);
        assert!(w.contains(&pw) && h.contains(&ph), "{}: {pw}×{ph}, expected {w:?} × {h:?}", path.display());
        let mut tmp = path.as_os_str().to_os_string();
        tmp.push(".tmp");
        assert!(!Path::new(&tmp).exists(), "temporary file left behind");
    }

    #[test]
    fn heatmap_of_a_crescent() {
        let (_keep, dir) = out_dir();
        let (v, grid) = crescent(false);
        let p = dir.join("crescent_xy.png");
        xy_heatmap(&p, &xy_of(&v, &grid), &grid, 0.0, "Crescent (synthetic), 4¹² frames").unwrap();
        assert_png(&p, 800..=1000, 500..=800);
        // The same density carried as values · e^λ with λ large enough to overflow f64.
        let p = dir.join("crescent_xy_huge.png");
        xy_heatmap(&p, &xy_of(&v, &grid), &grid, 1200.0, "Crescent × e¹²⁰⁰").unwrap();
        assert_png(&p, 800..=1000, 500..=800);
        let p = dir.join("crescent_xy_ripple.png");
        let (v, grid) = crescent(true);
        xy_heatmap(&p, &xy_of(&v, &grid), &grid, 0.0, "Crescent with negative ripples").unwrap();
        assert_png(&p, 800..=1000, 500..=800);
    }

    #[test]
    fn theta_of_a_crescent() {
        let (_keep, dir) = out_dir();
        let (v, grid) = crescent(false);
        let theta = v.sum_axis(Axis(0)).sum_axis(Axis(0)) * (grid.spacing.dx * grid.spacing.dy);
        let p = dir.join("crescent_theta.png");
        theta_plot(&p, &theta, &grid, 0.0, "Crescent (synthetic): θ-marginal").unwrap();
        assert_png(&p, 800..=1000, 400..=700);
    }

    #[test]
    fn panels_of_crescents() {
        let (_keep, dir) = out_dir();
        let (a, grid) = crescent(false);
        let (b, _) = crescent(true);
        let small = paper_grid(-10, 20, 0, 20);
        let c = Array2::from_shape_fn((20, 20), |(i, j)| if (i + j) % 5 == 0 { 1e6 } else { 0.0 });
        let panels = vec![
            ("exact enumeration".to_string(), xy_of(&a, &grid), grid, 0.0),
            ("Hermite–Fourier".to_string(), xy_of(&b, &grid), grid, 0.0),
            ("a smaller grid".to_string(), c, small, 0.0),
        ];
        let p = dir.join("panels3.png");
        side_by_side(&p, &panels, "Three methods, one colour scale").unwrap();
        assert_png(&p, 800..=1000, 300..=800);
        let mut four = panels.clone();
        four.push(("all zero".to_string(), Array2::zeros((1, 1)), paper_grid(0, 1, 0, 1), 0.0));
        let p = dir.join("panels4.png");
        side_by_side(&p, &four, "Four panels").unwrap();
        assert_png(&p, 700..=1000, 500..=1200);
    }

    #[test]
    fn bins_land_where_they_belong() {
        let dir = tempfile::tempdir().unwrap();
        let grid = paper_grid(-2, 5, -2, 5); // x, y ∈ [−0.125, 0.125]: 640 px, 128 px a bin
        let mut xy = Array2::zeros((5, 5));
        xy[[2, 2]] = 4.0; // centre
        xy[[4, 0]] = 1.0; // bottom right (y grows upwards)
        xy[[0, 4]] = -1.0; // top left, negative
        let p = dir.path().join("bins.png");
        xy_heatmap(&p, &xy, &grid, 0.0, "bins").unwrap();
        let img = image::open(&p).unwrap().to_rgb8();
        let at = |x: u32, y: u32| img.get_pixel(Y_AREA + x, TITLE_H + y).0;
        let white = [255, 255, 255];
        assert_ne!(at(320, 320), white, "centre bin");
        assert_eq!(at(320 + 100, 320), white, "right of the centre bin");
        assert_ne!(at(640 - 30, 640 - 30), white, "bottom right bin");
        assert_eq!(at(30, 640 - 30), white, "bottom left bin");
        let [r, g, _] = at(30, 30);
        assert!(r as i32 > g as i32 + 60, "top left bin should be red, got {:?}", at(30, 30));
        let (r, g, b) = ViridisRGB::get_color(0.0).rgb();
        assert_eq!(at(320, 320), [r, g, b], "the densest bin is darkest");
    }

    #[test]
    fn degenerate_inputs_do_not_panic() {
        let (_keep, dir) = out_dir();
        let cases: Vec<(&str, Grid)> = vec![
            ("single", paper_grid(0, 1, 0, 1)),
            ("column", paper_grid(3, 1, -4, 60)),
            ("row", paper_grid(-50, 200, 0, 1)),
            ("empty", paper_grid(0, 0, 0, 0)),
        ];
        for (name, grid) in cases {
            for fill in [0.0, 2.5, -1.0] {
                let xy = Array2::from_elem((grid.nx, grid.ny), fill);
                let p = dir.join(format!("degenerate_{name}_{fill}.png"));
                xy_heatmap(&p, &xy, &grid, 0.0, name).unwrap();
                let (w, h) = png_size(&p);
                assert!((300..=1000).contains(&w) && (200..=1000).contains(&h), "{name}: {w}×{h}");
                side_by_side(&p, &[(name.to_string(), xy, grid, 0.0)], name).unwrap();
                png_size(&p);
            }
        }
        let many: Vec<_> = (0..150)
            .map(|k| (format!("{k}"), Array2::from_elem((1, 1), k as f64), paper_grid(k, 1, 0, 1), 0.0))
            .collect();
        let p = dir.join("degenerate_many_panels.png");
        side_by_side(&p, &many, "150 panels").unwrap();
        png_size(&p);
        for n_theta in [1, 2, 7] {
            let grid = Grid { spacing: Spacing { dx: 0.05, dy: 0.05, angles: n_theta }, ..paper_grid(0, 1, 0, 1) };
            for (case, fill) in [0.0, 1e-300, -3.0].into_iter().enumerate() {
                let p = dir.join(format!("degenerate_theta_{n_theta}_{case}.png"));
                theta_plot(&p, &Array1::from_elem(n_theta, fill), &grid, 0.0, "θ").unwrap();
                assert_png(&p, 800..=1000, 400..=700);
            }
        }
    }

    #[test]
    fn bad_values_and_paths_are_errors() {
        let dir = tempfile::tempdir().unwrap();
        let grid = paper_grid(0, 2, 0, 2);
        let mut xy = Array2::ones((2, 2));
        let missing = dir.path().join("no/such/dir/x.png");
        let e = xy_heatmap(&missing, &xy, &grid, 0.0, "t").unwrap_err();
        assert!(matches!(&e, Error::Io { path, .. } if path == &missing), "{e}");
        assert!(e.to_string().contains("x.png"));
        let p = dir.path().join("nan.png");
        xy[[1, 0]] = f64::NAN;
        let e = xy_heatmap(&p, &xy, &grid, 0.0, "t").unwrap_err();
        assert!(matches!(&e, Error::Render { path, .. } if path == &p), "{e}");
        assert!(e.to_string().contains("bin (1, 0)"), "{e}");
        assert!(!p.exists());
        let e = xy_heatmap(&p, &Array2::ones((2, 2)), &grid, f64::INFINITY, "t").unwrap_err();
        assert!(matches!(e, Error::Render { .. }), "{e}");
        let e = side_by_side(&p, &[], "t").unwrap_err();
        assert!(matches!(e, Error::Render { .. }), "{e}");
        // Writing over an existing picture replaces it.
        xy_heatmap(&p, &Array2::ones((2, 2)), &grid, 0.0, "t").unwrap();
        xy_heatmap(&p, &Array2::zeros((2, 2)), &grid, 0.0, "t").unwrap();
        png_size(&p);
    }

    #[test]
    #[should_panic(expected = "expected an xy-marginal of shape")]
    fn wrong_shape_panics() {
        let dir = tempfile::tempdir().unwrap();
        let _ = xy_heatmap(&dir.path().join("x.png"), &Array2::ones((3, 2)), &paper_grid(0, 2, 0, 2), 0.0, "t");
    }

    #[test]
    fn ticks_and_labels() {
        let (t, d) = nice_ticks(-1.025, 0.975, 5);
        assert_eq!(d, 1);
        assert_eq!(t, vec![-1.0, -0.5, 0.0, 0.5]);
        assert_eq!(format_tick(-0.0, 1), "0.0");
        assert_eq!(format_tick(-0.001, 1), "0.0");
        assert_eq!(format_tick(-0.5, 1), "−0.5");
        assert_eq!(angle_label(-PI), "−π");
        assert_eq!(with_exponent("a", -3), "a  × 10⁻³");
        let big = Array2::from_elem((1, 1), 2.0);
        let (shown, p) = display_values(&[(&big, 1000.0)]);
        assert_eq!(p, 434); // 2·e^1000 ≈ 3.9·10^434
        assert!((shown[0][[0, 0]] - 3.94).abs() < 0.01);
    }
}
