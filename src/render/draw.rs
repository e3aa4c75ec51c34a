//! Drawing primitives: fonts, the in-memory bitmap and PNG encoding, frames, axes, bins, colour bars.

use super::*;

/// The text style of the given size.
pub(super) fn text(size: u32) -> TextStyle<'static> {
    (FONT, size).into_font().color(&BLACK)
}

/// Registers DejaVu Sans as "sans-serif" for plotters, once per process.
pub(super) fn register_fonts() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        // A failure here (impossible for the embedded font) shows later as a font error.
        let _ = plotters::style::register_font(FONT, FontStyle::Normal, dejavu::sans::regular());
    });
}

/// Draws a picture of `size` px in memory with `draw` and returns it encoded as PNG (the one
/// place where pictures are rasterised and encoded; `ik` and `design` pictures use it too).
pub(crate) fn render_png(size: (u32, u32), draw: impl FnOnce(&Area) -> DrawResult) -> Result<Vec<u8>> {
    register_fonts();
    let (w, h) = size;
    let mut buf = vec![255u8; w as usize * h as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| render_error(e.to_string()))?;
        draw(&root).map_err(|e| render_error(e.to_string()))?;
        root.present().map_err(|e| render_error(e.to_string()))?;
    }
    encode_png(&buf, size)
}

/// Encodes an RGB buffer as PNG.
pub(super) fn encode_png(rgb: &[u8], (w, h): (u32, u32)) -> Result<Vec<u8>> {
    let mut out = Vec::new();
    image::codecs::png::PngEncoder::new(&mut out)
        .write_image(rgb, w, h, image::ColorType::Rgb8)
        .map_err(|e| render_error(format!("PNG encoding failed: {e}")))?;
    Ok(out)
}

/// A plot area in picture pixels and the data ranges it shows; y grows upwards.
pub(super) struct Frame {
    /// Left edge (px).
    pub(super) px: i32,
    /// Top edge (px).
    pub(super) py: i32,
    /// Width (px).
    pub(super) w: i32,
    /// Height (px).
    pub(super) h: i32,
    /// Shown x range.
    pub(super) x: (f64, f64),
    /// Shown y range.
    pub(super) y: (f64, f64),
}

impl Frame {
    /// The plot area of `layout` with its top left corner at `(left, top)`.
    pub(super) fn new((left, top): (u32, u32), layout: &Layout) -> Frame {
        Frame { px: left as i32, py: top as i32, w: layout.pw as i32, h: layout.ph as i32, x: layout.x, y: layout.y }
    }

    /// Pixel of the data point `(x, y)`.
    pub(super) fn to_px(&self, x: f64, y: f64) -> (i32, i32) {
        let fx = (x - self.x.0) / (self.x.1 - self.x.0);
        let fy = (y - self.y.0) / (self.y.1 - self.y.0);
        (self.px + (fx * self.w as f64).round() as i32, self.py + self.h - (fy * self.h as f64).round() as i32)
    }

    /// Centre pixel.
    pub(super) fn centre(&self) -> (i32, i32) {
        (self.px + self.w / 2, self.py + self.h / 2)
    }
}

/// Draws `title` centred at `at` (its top edge).
pub(super) fn draw_title(root: &Area, title: &str, size: u32, at: (i32, i32)) -> DrawResult {
    root.draw_text(title, &text(size).pos(Pos::new(HPos::Center, VPos::Top)), at)?;
    Ok(())
}

/// Axes for an xy-marginal: ticks at one 1-2-5 step in x and y, about [`TICK_SPACING`] px
/// apart; x and y named; y tick labels only when `y_labels` (panels right of the first share
/// the first one's).
pub(super) fn draw_xy_axes(root: &Area, plot: &Frame, y_labels: bool) -> DrawResult {
    draw_plane_axes(root, plot, y_labels, ("x", "y"))
}

/// [`draw_xy_axes`] with other axis names (`names.0` horizontal, `names.1` vertical).
pub(super) fn draw_plane_axes(root: &Area, plot: &Frame, y_labels: bool, names: (&str, &str)) -> DrawResult {
    let px_per_unit = plot.w as f64 / (plot.x.1 - plot.x.0);
    let step = nice_step(TICK_SPACING / px_per_unit);
    let (x_ticks, x_dec) = ticks_every(plot.x.0, plot.x.1, step);
    let (y_ticks, y_dec) = ticks_every(plot.y.0, plot.y.1, step);
    let x_ticks: Vec<(f64, String)> = x_ticks.into_iter().map(|v| (v, format_tick(v, x_dec))).collect();
    let y_ticks: Vec<(f64, String)> =
        y_ticks.into_iter().map(|v| (v, if y_labels { format_tick(v, y_dec) } else { String::new() })).collect();
    draw_axes(root, plot, &x_ticks, &y_ticks, names.0, y_labels.then_some(names.1))
}

/// Draws the frame around `plot`, outward ticks with labels on the bottom and left edges, and
/// the axis names (`y_desc` rotated, when given).
pub(super) fn draw_axes(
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

/// Colour of the workspace border (edges between drawn and empty bins).
const BORDER: RGBColor = RGBColor(70, 70, 70);

/// Fills each non-zero bin's rectangle `[x_i ± Δx/2] × [y_j ± Δy/2]` with its colour, then
/// draws the workspace border: every bin edge between a drawn bin and an empty one (or the
/// grid's edge).
pub(super) fn draw_bins(
    root: &Area,
    plot: &Frame,
    values: &Array2<f64>,
    grid: &Grid,
    scale: &ColourScale,
) -> DrawResult {
    // Bin edges from one formula per edge index, so neighbouring bins share their pixel edge
    // exactly (centre ± half a bin rounds differently on the two sides and left 1-px seams).
    let edge_x = |i: usize| (grid.i0 as f64 + i as f64 - 0.5) * grid.spacing.dx;
    let edge_y = |j: usize| (grid.j0 as f64 + j as f64 - 0.5) * grid.spacing.dy;
    for ((i, j), v) in values.indexed_iter() {
        if let Some(c) = scale.colour(*v) {
            let (x0, y0) = plot.to_px(edge_x(i), edge_y(j + 1));
            let (x1, y1) = plot.to_px(edge_x(i + 1), edge_y(j));
            root.draw(&Rectangle::new([(x0, y0), (x1, y1)], c.filled()))?;
        }
    }
    let (nx, ny) = values.dim();
    let empty = |i: isize, j: isize| {
        i < 0 || j < 0 || i >= nx as isize || j >= ny as isize || values[[i as usize, j as usize]] == 0.0
    };
    let style = BORDER.stroke_width(1);
    for ((i, j), v) in values.indexed_iter() {
        if *v == 0.0 {
            continue;
        }
        let (x0, y1) = plot.to_px(edge_x(i), edge_y(j)); // left, bottom
        let (x1, y0) = plot.to_px(edge_x(i + 1), edge_y(j + 1)); // right, top
        let (ii, jj) = (i as isize, j as isize);
        for (outside, a, b) in [
            (empty(ii - 1, jj), (x0, y0), (x0, y1)),
            (empty(ii + 1, jj), (x1, y0), (x1, y1)),
            (empty(ii, jj - 1), (x0, y1), (x1, y1)),
            (empty(ii, jj + 1), (x0, y0), (x1, y0)),
        ] {
            if outside {
                root.draw(&PathElement::new(vec![a, b], style))?;
            }
        }
    }
    Ok(())
}

/// Writes "all bins are zero" centred at `at`.
pub(super) fn note_all_zero(root: &Area, at: (i32, i32)) -> DrawResult {
    let grey = RGBColor(110, 110, 110);
    let style = text(DESC_SIZE).color(&grey).pos(Pos::new(HPos::Center, VPos::Center));
    root.draw_text("all bins are zero", &style, at)?;
    Ok(())
}

/// Draws the colour bar filling `area`'s height: the strip, ticks with labels and the rotated
/// `label`. With negative values the strip has a red segment at the bottom on its own scale.
pub(super) fn colour_bar(area: &Area, scale: &ColourScale, label: &str) -> DrawResult {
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
    let mut ticks: Vec<(f64, String)> = pos_ticks.into_iter().map(|v| (v, format_value_tick(v, pos_dec))).collect();
    if neg_h > 0 {
        area.draw(&PathElement::new(vec![(0, pos_h), (CBAR_STRIP, pos_h)], BLACK.stroke_width(1)))?;
        let (neg_ticks, neg_dec) = nice_ticks(scale.lo, 0.0, (neg_h / 45).max(2) as usize);
        let below: Vec<f64> = neg_ticks.into_iter().filter(|v| *v < 0.0).collect();
        if below.is_empty() {
            // Too narrow for a round tick: label the most negative value itself.
            let dec = (2.0 - (-scale.lo).log10().floor()).max(0.0) as usize;
            ticks.push((scale.lo, format_value_tick(scale.lo, dec)));
        } else {
            ticks.extend(below.into_iter().map(|v| (v, format_value_tick(v, neg_dec))));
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
