//! `design.png`: the objective history next to the xy-marginals of the target (or the region),
//! the start and the result.
//!
//! Left: every feasible evaluation's objective figure (dots) and the best so far (line) against
//! the evaluation index; infeasible evaluations are marked as red ticks on the x axis. Right:
//! three xy-marginal heatmaps (`∫ρ dθ`, reversed viridis, zero bins white) on the same axes. For a
//! match the three share one colour scale of the unit-mass shapes (what is matched by default);
//! for a region they show the densities, the first panel the region's bins in grey, the region's
//! outline drawn on all three.

use super::Design;
use super::objective::{Objective, Prepared};
use crate::error::{Error, Result};
use crate::grid::Grid;
use crate::histogram::Histogram;
use crate::render::{Area, DrawResult, render_png};
use ndarray::Array2;
use plotters::prelude::*;

const FONT: &str = "sans-serif";
const W: u32 = 1800;
const H: u32 = 520;
/// Width of the colour bar with its ticks and label (px).
const BAR: u32 = 120;

/// An xy panel: title, marginal values (already scaled for display) and their grid.
struct Panel {
    title: String,
    xy: Array2<f64>,
    grid: Grid,
    mask: bool,
}

fn shape(h: &Histogram, unit_mass: bool) -> Array2<f64> {
    let xy = h.xy_marginal();
    if unit_mass {
        let m = xy.sum() * h.grid.spacing.dx * h.grid.spacing.dy;
        if m != 0.0 {
            return xy / m;
        }
        return xy;
    }
    xy * h.log_factor.exp()
}

/// The colour bar of the heatmaps: reversed viridis from 0 to `hi`, with ticks and `label`.
fn colour_bar<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    hi: f64,
    label: &str,
) -> std::result::Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    let mut chart = ChartBuilder::on(area)
        .margin_top(40)
        .margin_bottom(46)
        .margin_right(6)
        .y_label_area_size(70)
        .build_cartesian_2d(0.0..1.0, 0.0..hi)?;
    chart
        .configure_mesh()
        .disable_mesh()
        .disable_x_axis()
        .y_desc(label)
        .y_labels(6)
        .y_label_formatter(&|v| if !(1e-2..1e3).contains(&hi) { format!("{v:.1e}") } else { format!("{v:.2}") })
        .label_style((FONT, 13))
        .axis_desc_style((FONT, 13))
        .draw()?;
    let steps = 200;
    chart.draw_series((0..steps).map(|s| {
        let (a, b) = (hi * s as f64 / steps as f64, hi * (s + 1) as f64 / steps as f64);
        let c = ViridisRGB::get_color(1.0 - (s as f64 + 0.5) / steps as f64);
        Rectangle::new([(0.0, a), (1.0, b)], c.filled())
    }))?;
    Ok(())
}

/// Draws `design.png` as PNG bytes.
pub(crate) fn draw(
    d: &Design,
    objective: &Objective,
    prepared: &Prepared,
    path_for_errors: &std::path::Path,
) -> Result<Vec<u8>> {
    let err = |e: String| Error::Render { path: path_for_errors.to_path_buf(), message: e };
    let (unit, first) = match (objective, prepared) {
        (Objective::Match { target, absolute, .. }, _) => {
            (!absolute, Panel { title: "target".into(), xy: shape(target, !absolute), grid: target.grid, mask: false })
        }
        (Objective::Region { .. }, Prepared::Region(bins)) => {
            let g = d.best.workspace.histogram.grid.union(&d.start.workspace.histogram.grid)?;
            let (i0, i1) = bins.iter().fold((i64::MAX, i64::MIN), |(a, b), x| (a.min(x.0), b.max(x.0)));
            let (j0, j1) = bins.iter().fold((i64::MAX, i64::MIN), |(a, b), x| (a.min(x.1), b.max(x.1)));
            let g = Grid {
                i0: g.i0.min(i0),
                nx: (g.i0 + g.nx as i64).max(i1 + 1).saturating_sub(g.i0.min(i0)) as usize,
                j0: g.j0.min(j0),
                ny: (g.j0 + g.ny as i64).max(j1 + 1).saturating_sub(g.j0.min(j0)) as usize,
                ..g
            };
            let mut m = Array2::zeros((g.nx, g.ny));
            for &(i, j, _) in bins {
                m[[(i - g.i0) as usize, (j - g.j0) as usize]] = 1.0;
            }
            (false, Panel { title: format!("region ({} bins)", bins.len()), xy: m, grid: g, mask: true })
        }
        _ => unreachable!("prepared for this objective"),
    };
    let fig = |v: f64| if objective.maximises() { format!("{v:.4e}") } else { format!("{:.3}%", 100.0 * v) };
    let panels = [
        first,
        Panel {
            title: format!("start: {}", fig(d.start.score.value)),
            xy: shape(&d.start.workspace.histogram, unit),
            grid: d.start.workspace.histogram.grid,
            mask: false,
        },
        Panel {
            title: format!("result: {}", fig(d.best.score.value)),
            xy: shape(&d.best.workspace.histogram, unit),
            grid: d.best.workspace.histogram.grid,
            mask: false,
        },
    ];
    for p in &panels {
        if p.xy.iter().any(|v| !v.is_finite()) {
            return Err(err("the xy-marginal holds a non-finite value".into()));
        }
    }
    let hi = panels.iter().filter(|p| !p.mask).flat_map(|p| p.xy.iter()).fold(0.0f64, |m, v| m.max(*v));
    let hi = if hi > 0.0 { hi } else { 1.0 };
    // Shared axes: the union of the panels' extents.
    let ext = panels.iter().fold((f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY), |e, p| {
        let g = p.grid;
        let (hx, hy) = (g.spacing.dx / 2.0, g.spacing.dy / 2.0);
        (
            e.0.min(g.x_centre(0) - hx),
            e.1.max(g.x_centre(g.nx - 1) + hx),
            e.2.min(g.y_centre(0) - hy),
            e.3.max(g.y_centre(g.ny - 1) + hy),
        )
    });
    let boxes: Vec<(f64, f64, f64, f64)> = match objective {
        Objective::Region { region, .. } => region.boxes.iter().map(|b| (b.x.0, b.x.1, b.y.0, b.y.1)).collect(),
        _ => Vec::new(),
    };
    render_png((W, H), |root: &Area| -> DrawResult {
        let (left, right) = root.split_horizontally(560);
        // History.
        // A match figure falls by orders of magnitude: it is drawn on a log10 axis.
        let log = !objective.maximises();
        let to_axis = |v: f64| if log { v.max(1e-12).log10() } else { v };
        let feasible: Vec<(f64, f64)> =
            d.evaluations.iter().filter_map(|e| e.score.map(|s| (e.index as f64, to_axis(s.value)))).collect();
        let mut best_line = Vec::new();
        let mut best: Option<f64> = None;
        for &(i, v) in &feasible {
            let better = match best {
                None => true,
                Some(b) => (objective.maximises() && v > b) || (!objective.maximises() && v < b),
            };
            if better {
                best = Some(v);
            }
            best_line.push((i, best.unwrap_or(v)));
        }
        let (ymin, ymax) =
            feasible.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| (a.min(p.1), b.max(p.1)));
        let pad = ((ymax - ymin) * 0.05).max(ymax.abs() * 1e-6).max(1e-300);
        let n = d.evaluations.len().max(2) as f64;
        let ylabel = match objective {
            Objective::Match { absolute: true, .. } => "relative L1 of the densities (log scale)",
            Objective::Match { .. } => "relative L1 of the unit-mass densities (log scale)",
            Objective::Region { aggregate: super::Aggregate::Min, .. } => "min density over the region",
            Objective::Region { .. } => "mean density over the region",
        };
        {
            let mut chart = ChartBuilder::on(&left)
                .caption("objective per evaluation", (FONT, 22))
                .margin(12)
                .x_label_area_size(44)
                .y_label_area_size(90)
                .build_cartesian_2d(-0.5..(n - 0.5), (ymin - pad)..(ymax + pad))?;
            chart
                .configure_mesh()
                .x_desc("evaluation")
                .y_desc(ylabel)
                .label_style((FONT, 14))
                .y_label_formatter(&|v| {
                    if log {
                        let p = 100.0 * 10f64.powf(*v);
                        if p >= 10.0 {
                            format!("{p:.0}%")
                        } else if p >= 1.0 {
                            format!("{p:.1}%")
                        } else {
                            format!("{p:.2}%")
                        }
                    } else {
                        format!("{v:.2e}")
                    }
                })
                .draw()?;
            chart
                .draw_series(feasible.iter().map(|&p| Circle::new(p, 2, RGBColor(70, 110, 180).filled())))?
                .label("feasible evaluation")
                .legend(|(x, y)| Circle::new((x, y), 3, RGBColor(70, 110, 180).filled()));
            chart
                .draw_series(std::iter::once(PathElement::new(best_line, RGBColor(20, 20, 20).stroke_width(2))))?
                .label("best so far")
                .legend(|(x, y)| PathElement::new(vec![(x - 8, y), (x + 8, y)], BLACK.stroke_width(2)));
            let bad: Vec<(f64, f64)> =
                d.evaluations.iter().filter(|e| e.score.is_none()).map(|e| (e.index as f64, ymin - pad)).collect();
            if !bad.is_empty() {
                chart
                    .draw_series(bad.iter().map(|&p| TriangleMarker::new(p, 5, RED.filled())))?
                    .label(format!("infeasible ({})", bad.len()))
                    .legend(|(x, y)| TriangleMarker::new((x, y), 5, RED.filled()));
            }
            chart
                .configure_series_labels()
                .label_font((FONT, 14))
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK)
                .position(if objective.maximises() {
                    SeriesLabelPosition::LowerRight
                } else {
                    SeriesLabelPosition::UpperRight
                })
                .draw()?;
        }
        // Heatmaps and their shared colour bar.
        let (maps, bar) = right.split_horizontally(right.dim_in_pixel().0 - BAR);
        colour_bar(
            &bar,
            hi,
            if unit { "∫ρ dθ of the unit-mass density (1/length²)" } else { "∫ρ dθ (frames per length²)" },
        )
        .map_err(|e| err(e.to_string()))?;
        let areas = maps.split_evenly((1, 3));
        for (area, p) in areas.iter().zip(&panels) {
            let mut chart = ChartBuilder::on(area)
                .caption(&p.title, (FONT, 20))
                .margin(10)
                .x_label_area_size(36)
                .y_label_area_size(44)
                .build_cartesian_2d(ext.0..ext.1, ext.2..ext.3)?;
            chart.configure_mesh().disable_mesh().x_desc("x").y_desc("y").label_style((FONT, 13)).draw()?;
            let g = p.grid;
            let (hx, hy) = (g.spacing.dx / 2.0, g.spacing.dy / 2.0);
            chart.draw_series(p.xy.indexed_iter().filter(|(_, v)| **v > 0.0).map(|((i, j), v)| {
                let (x, y) = (g.x_centre(i), g.y_centre(j));
                let c = if p.mask {
                    RGBColor(150, 150, 150)
                } else {
                    ViridisRGB::get_color(1.0 - (v / hi).clamp(0.0, 1.0))
                };
                Rectangle::new([(x - hx, y - hy), (x + hx, y + hy)], c.filled())
            }))?;
            for &(x0, x1, y0, y1) in &boxes {
                chart.draw_series(std::iter::once(Rectangle::new([(x0, y0), (x1, y1)], RED.stroke_width(2))))?;
            }
        }
        Ok(())
    })
}
