//! A picture of a solution in the paper's Fig. 1 look: the solved manipulator — every truss
//! module's three legs and top bar, every link — drawn over the chain's xy-marginal density,
//! with the target marked (position and a short stroke along its +y direction).

use super::plan::Plan;
use crate::error::Result;
use crate::manipulator::ModuleKind;
use crate::render::{Area, DrawResult, render_png};
use crate::se2::{Frame, Pose};
use plotters::prelude::*;

/// A drawn line: its ends and whether it is a leg or link (else a truss bar).
type Segment = ((f64, f64), (f64, f64), bool);

/// Draws `states` of `plan`'s chain over the chain's xy-marginal density; returns PNG bytes
/// (write them with [`crate::output::AtomicFiles::write_picture`]).
///
/// # Errors
/// [`crate::error::Error::Render`] when drawing fails.
pub fn draw(plan: &Plan, states: &[usize], target: &Pose, title: &str) -> Result<Vec<u8>> {
    let chain = plan.chain();
    let field = plan.field(chain.len());
    let g = field.grid;
    // Joint positions of every module.
    let mut segments: Vec<Segment> = Vec::new();
    let mut frame = Frame::IDENTITY;
    let at = |f: &Frame, x: f64, y: f64| (f.x + f.c * x - f.s * y, f.y + f.s * x + f.c * y);
    for (m, &s) in chain.modules.iter().zip(states) {
        let top = frame.compose(&Frame::from_pose(&m.states[s]));
        match m.kind {
            ModuleKind::Truss { width, mirrored } => {
                let h = width / 2.0;
                let (bl, br, tl, tr) = (at(&frame, -h, 0.0), at(&frame, h, 0.0), at(&top, -h, 0.0), at(&top, h, 0.0));
                segments.extend([
                    (bl, tl, true),
                    (br, tr, true),
                    if mirrored { (br, tl, true) } else { (bl, tr, true) },
                    (tl, tr, false),
                ]);
                if segments.len() == 4 {
                    segments.push((bl, br, false));
                }
            }
            _ => segments.push(((frame.x, frame.y), (top.x, top.y), true)),
        }
        frame = top;
    }
    let (x0, x1) = (g.x_centre(0) - g.spacing.dx / 2.0, g.x_centre(g.nx - 1) + g.spacing.dx / 2.0);
    let (y0, y1) = (g.y_centre(0) - g.spacing.dy / 2.0, g.y_centre(g.ny - 1) + g.spacing.dy / 2.0);
    let (x0, x1) = (x0.min(target.x - 0.1), x1.max(target.x + 0.1));
    let (y0, y1) = (y0.min(target.y - 0.1), y1.max(target.y + 0.1));
    let side = 800u32;
    let aspect = (y1 - y0) / (x1 - x0);
    let (w, h) = if aspect > 1.0 {
        ((side as f64 / aspect) as u32 + 80, side + 60)
    } else {
        (side + 80, (side as f64 * aspect) as u32 + 60)
    };
    render_png((w.max(300), h.max(300)), |root: &Area| -> DrawResult {
        let mut chart = ChartBuilder::on(root)
            .caption(title, ("sans-serif", 18))
            .margin(10)
            .x_label_area_size(30)
            .y_label_area_size(40)
            .build_cartesian_2d(x0..x1, y0..y1)?;
        chart.configure_mesh().disable_mesh().label_style(("sans-serif", 13)).draw()?;
        let vals: Vec<f32> = field.log_density_xy.iter().copied().filter(|v| v.is_finite()).collect();
        let (lo, hi) = vals.iter().fold((f32::INFINITY, f32::NEG_INFINITY), |(a, b), v| (a.min(*v), b.max(*v)));
        let span = (hi - lo).max(1e-6);
        let (dx, dy) = (g.spacing.dx / 2.0, g.spacing.dy / 2.0);
        chart.draw_series((0..g.nx).flat_map(|i| (0..g.ny).map(move |j| (i, j))).filter_map(|(i, j)| {
            let v = field.log_density_xy[i * g.ny + j];
            if !v.is_finite() {
                return None;
            }
            let t = ((v - lo) / span) as f64;
            let c = plotters::style::colors::colormaps::ViridisRGB::get_color(t);
            let (cx, cy) = (g.x_centre(i), g.y_centre(j));
            Some(Rectangle::new([(cx - dx, cy - dy), (cx + dx, cy + dy)], c.mix(0.55).filled()))
        }))?;
        for (a, b, leg) in &segments {
            let style = if *leg { BLACK.stroke_width(2) } else { RGBColor(200, 30, 30).stroke_width(2) };
            chart.draw_series(std::iter::once(PathElement::new(vec![*a, *b], style)))?;
        }
        let r = 0.04 * (x1 - x0).max(y1 - y0);
        let tip = (target.x - r * target.theta.sin(), target.y + r * target.theta.cos());
        chart.draw_series([
            PathElement::new(vec![(target.x, target.y), tip], RED.stroke_width(3)),
            PathElement::new(vec![(target.x - r / 2.0, target.y), (target.x + r / 2.0, target.y)], RED.stroke_width(3)),
        ])?;
        chart.draw_series(std::iter::once(Circle::new((target.x, target.y), 5, RED.stroke_width(2))))?;
        Ok(())
    })
}
