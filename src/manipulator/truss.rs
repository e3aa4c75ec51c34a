//! The planar three-leg variable-geometry truss ([conventions, "The planar truss module"](../../docs/conventions.md#the-planar-truss-module)).
//!
//! Base nodes `BL = (−w/2, 0)`, `BR = (w/2, 0)`; top nodes `TL`, `TR` with `|TR − TL| = w`.
//! Legs: left `|TL − BL|`, right `|TR − BR|`, diagonal `|TR − BL|`. `TR` is the intersection
//! of the circles (BL, q_diag) and (BR, q_right) with `y > 0`; `TL` the intersection of
//! (BL, q_left) and (TR, w) on the left of the directed line BL → TR. The top frame sits at
//! the midpoint of TL and TR with `θ = atan2(TR − TL)`. A mirrored module (diagonal
//! `|TL − BR|`) is the reflection `x → −x` of the plain one.

use crate::error::{Error, Result};
use crate::se2::Pose;

/// Leg lengths of one truss state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Legs {
    /// Left leg `|TL − BL|` (for a mirrored module also `|TL − BL|`).
    pub left: f64,
    /// Right leg `|TR − BR|`.
    pub right: f64,
    /// Diagonal leg: `|TR − BL|`, or `|TL − BR|` when mirrored.
    pub diagonal: f64,
}

/// Intersection of the circles `(p0, r0)` and `(p1, r1)` on the left of the directed line
/// `p0 → p1`; `None` when they do not meet in two points.
fn circle_intersection_left(p0: [f64; 2], r0: f64, p1: [f64; 2], r1: f64) -> Option<[f64; 2]> {
    let (dx, dy) = (p1[0] - p0[0], p1[1] - p0[1]);
    let d = (dx * dx + dy * dy).sqrt();
    if d == 0.0 {
        return None;
    }
    let a = (r0 * r0 - r1 * r1 + d * d) / (2.0 * d);
    let h2 = r0 * r0 - a * a;
    // NaN (from non-finite input) fails this test too.
    if h2.is_nan() || h2 <= 0.0 {
        return None;
    }
    let h = h2.sqrt();
    let (ux, uy) = (dx / d, dy / d);
    Some([p0[0] + a * ux - h * uy, p0[1] + a * uy + h * ux])
}

/// The top frame of a plain (not mirrored) truss of width `w` with the given legs.
fn plain_pose(module: &str, w: f64, legs: Legs, reported: Legs) -> Result<Pose> {
    let infeasible = |reason: &str| Error::InfeasibleTruss {
        context: String::new(),
        module: module.to_string(),
        left: reported.left,
        right: reported.right,
        diagonal: reported.diagonal,
        width: w,
        reason: reason.to_string(),
    };
    let bl = [-w / 2.0, 0.0];
    let br = [w / 2.0, 0.0];
    // Left of BL → BR is +y.
    let tr = circle_intersection_left(bl, legs.diagonal, br, legs.right)
        .ok_or_else(|| infeasible("the diagonal and right legs cannot meet above the base"))?;
    let tl = circle_intersection_left(bl, legs.left, tr, w)
        .ok_or_else(|| infeasible("the left leg cannot reach a point at distance w from the top right node"))?;
    Ok(Pose::new((tl[0] + tr[0]) / 2.0, (tl[1] + tr[1]) / 2.0, (tr[1] - tl[1]).atan2(tr[0] - tl[0])))
}

/// The top frame of a truss module of width `w` in the given state.
///
/// ```
/// use wsdensity::manipulator::truss::{truss_pose, Legs};
/// // Left = right = 0.15 and diagonal = sqrt(0.2² + 0.15²) = 0.25: a rectangle.
/// let p = truss_pose("m", 0.2, Legs { left: 0.15, right: 0.15, diagonal: 0.25 }, false).unwrap();
/// assert!(p.x.abs() < 1e-12 && (p.y - 0.15).abs() < 1e-12 && p.theta.abs() < 1e-12);
/// ```
///
/// # Errors
/// [`Error::InfeasibleTruss`] naming the module and the three lengths when the legs cannot
/// be assembled.
pub fn truss_pose(module: &str, w: f64, legs: Legs, mirrored: bool) -> Result<Pose> {
    if mirrored {
        // Reflecting x → −x swaps the left and right legs and maps the diagonal BR–TL onto BL–TR.
        let swapped = Legs { left: legs.right, right: legs.left, diagonal: legs.diagonal };
        let p = plain_pose(module, w, swapped, legs)?;
        Ok(Pose::new(-p.x, p.y, -p.theta))
    } else {
        plain_pose(module, w, legs, legs)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Off the x-axis, in every direction (the trusses only call it from `BL`, on the axis:
    /// cargo-mutants `27:42`, `p1.y + p0.y`, passed every truss test).
    #[test]
    fn circles_meet_on_the_left_of_the_directed_line() {
        let r = 2f64.sqrt();
        for (p0, p1, want) in [
            ([1.0, 2.0], [1.0, 4.0], [0.0, 3.0]),
            ([1.0, 4.0], [1.0, 2.0], [2.0, 3.0]),
            ([-1.0, -2.0], [1.0, -2.0], [0.0, -1.0]),
            ([1.0, -2.0], [-1.0, -2.0], [0.0, -3.0]),
        ] {
            let q = circle_intersection_left(p0, r, p1, r).unwrap();
            assert!((q[0] - want[0]).abs() < 1e-12 && (q[1] - want[1]).abs() < 1e-12, "{p0:?} {p1:?}: {q:?}");
        }
        assert_eq!(circle_intersection_left([1.0, 2.0], 1.0, [1.0, 4.0], 1.0), None, "tangent");
        assert_eq!(circle_intersection_left([1.0, 2.0], 1.0, [1.0, 2.0], 1.0), None, "concentric");
    }

    fn pose(l: f64, r: f64, d: f64) -> Pose {
        truss_pose("t", 0.2, Legs { left: l, right: r, diagonal: d }, false).unwrap()
    }

    #[test]
    fn all_legs_equal_width_is_equilateral() {
        // TR = (0, w√3/2); TL = BL + R(60°)(TR − BL) = (−w, w√3/2): the top is level.
        let w: f64 = 0.2;
        let p = pose(w, w, w);
        let h = w * 3f64.sqrt() / 2.0;
        assert!((p.x + w / 2.0).abs() < 1e-12, "{p:?}");
        assert!((p.y - h).abs() < 1e-12);
        assert!(p.theta.abs() < 1e-12);
    }

    #[test]
    fn rectangle_and_paper_extremes() {
        // Rectangles: left = right = q, diagonal = sqrt(w² + q²).
        for q in [0.15, 0.2, 0.25] {
            let p = pose(q, q, (0.04f64 + q * q).sqrt());
            assert!(p.x.abs() < 1e-12 && (p.y - q).abs() < 1e-12 && p.theta.abs() < 1e-12);
        }
        // Paper extreme (0.15, 0.25, 0.15): right leg long, diagonal short: the top tilts left.
        let p = pose(0.15, 0.25, 0.15);
        assert!(p.theta > 0.3, "{p:?}");
        // Hand computation: TR from circles (BL, .15) and (BR, .25): a = (.0225 − .0625 + .04)/.4 = 0,
        // so TR = (−0.1, 0.15).
        let tr = [-0.1, 0.15];
        let tl = [p.x - 0.1 * p.theta.cos(), p.y - 0.1 * p.theta.sin()];
        assert!(((tl[0] - tr[0]).hypot(tl[1] - tr[1]) - 0.2).abs() < 1e-12);
        assert!(((tl[0] + 0.1).hypot(tl[1]) - 0.15).abs() < 1e-12);
        assert!((p.x + 0.1 * p.theta.cos() - tr[0]).abs() < 1e-12);
    }

    #[test]
    fn mirrored_is_reflection() {
        let legs = Legs { left: 0.17, right: 0.22, diagonal: 0.19 };
        let m = truss_pose("t", 0.2, legs, true).unwrap();
        let p = pose(0.22, 0.17, 0.19);
        assert!((m.x + p.x).abs() < 1e-15 && m.y == p.y && (m.theta + p.theta).abs() < 1e-15);
        // Check the mirrored module's own legs: diagonal |TL − BR|, left |TL − BL|, right |TR − BR|.
        let (c, s) = (m.theta.cos(), m.theta.sin());
        let tl = [m.x - 0.1 * c, m.y - 0.1 * s];
        let tr = [m.x + 0.1 * c, m.y + 0.1 * s];
        assert!(((tl[0] - 0.1).hypot(tl[1]) - 0.19).abs() < 1e-12);
        assert!(((tl[0] + 0.1).hypot(tl[1]) - 0.17).abs() < 1e-12);
        assert!(((tr[0] - 0.1).hypot(tr[1]) - 0.22).abs() < 1e-12);
    }

    #[test]
    fn infeasible_names_module_and_lengths() {
        let e = truss_pose("vgt", 0.2, Legs { left: 0.15, right: 0.05, diagonal: 0.05 }, false).unwrap_err();
        let msg = e.to_string();
        assert!(msg.contains("vgt") && msg.contains("0.05") && msg.contains("0.15"), "{msg}");
        assert!(truss_pose("vgt", 0.2, Legs { left: 0.5, right: 0.2, diagonal: 0.2 }, false).is_err());
    }

    /// Circles meeting in one point (tangent) or sharing a centre give no intersection: the
    /// truss is then infeasible, not a degenerate pose.
    #[test]
    fn tangent_and_concentric_circles_do_not_intersect() {
        assert_eq!(circle_intersection_left([0.0, 0.0], 1.0, [2.0, 0.0], 1.0), None);
        assert_eq!(circle_intersection_left([0.0, 0.0], 1.0, [0.0, 0.0], 1.0), None);
        let p = circle_intersection_left([0.0, 0.0], 1.0, [1.0, 0.0], 1.0).unwrap();
        assert!((p[0] - 0.5).abs() < 1e-15 && (p[1] - 0.75f64.sqrt()).abs() < 1e-15, "{p:?}");
        // The diagonal and right legs exactly long enough to meet on the base line: refused.
        assert!(truss_pose("t", 0.2, Legs { left: 0.15, right: 0.1, diagonal: 0.1 }, false).is_err());
    }
}
