//! Exact outer bounds of what a sub-chain can reach: the convex hull of the end positions of the
//! modules `k..B`, for every `k` ([docs/ik.md](../../docs/ik.md), "Bounds"). The distance from a
//! residual target's position to this hull is a lower bound of the `d` any completion reaches
//! (`d ≥ position error ≥ distance to the hull`), which the exact solver prunes with.

use crate::manipulator::{Chain, convex_hull};

/// Hulls of the end positions of the modules `k..B`, `k = 0..=B` (`k = B`: the origin).
#[derive(Debug, Clone, PartialEq)]
pub struct Reach {
    hulls: Vec<Vec<[f64; 2]>>,
    /// Per hull: its support values `h_i = max_v v·u_i` in [`DIRECTIONS`] fixed directions
    /// `u_i`, the half-planes `p·u_i ≤ h_i` whose intersection holds the hull.
    support: Vec<[f64; DIRECTIONS]>,
    /// Per hull: a disc `(cx, cy, r)` inside every support half-plane (centre the mean of the
    /// hull's vertices, radius the least distance from it to a half-plane's line; `r < 0` when
    /// the centre is not strictly inside), so points in it have [`Reach::lower_bound`] 0 without
    /// the `DIRECTIONS` products.
    inner: Vec<(f64, f64, f64)>,
}

/// Directions of the support half-planes ([`Reach::lower_bound`]).
pub const DIRECTIONS: usize = 32;

fn direction(i: usize) -> (f64, f64) {
    let a = std::f64::consts::TAU * i as f64 / DIRECTIONS as f64;
    (a.cos(), a.sin())
}

impl Reach {
    /// The hulls of every suffix of `chain` (a few hundred operations a module:
    /// `hull_k = hull(∪_s t_s + R(θ_s) hull_{k+1})`).
    ///
    /// # Panics
    /// Never: each hull after the first extends the one before.
    pub fn new(chain: &Chain) -> Reach {
        let mut hulls = vec![vec![[0.0, 0.0]]];
        for m in chain.modules.iter().rev() {
            let prev = hulls.last().expect("non-empty");
            let mut pts = Vec::with_capacity(prev.len() * m.len());
            for s in &m.states {
                let (sn, c) = s.theta.sin_cos();
                for p in prev {
                    pts.push([s.x + c * p[0] - sn * p[1], s.y + sn * p[0] + c * p[1]]);
                }
            }
            hulls.push(convex_hull(pts));
        }
        hulls.reverse();
        let support = hulls
            .iter()
            .map(|h| {
                let mut s = [f64::NEG_INFINITY; DIRECTIONS];
                for (i, si) in s.iter_mut().enumerate() {
                    let (c, sn) = direction(i);
                    *si = h.iter().map(|v| v[0] * c + v[1] * sn).fold(f64::NEG_INFINITY, f64::max);
                }
                s
            })
            .collect::<Vec<[f64; DIRECTIONS]>>();
        let inner = hulls
            .iter()
            .zip(&support)
            .map(|(h, sup)| {
                let n = h.len() as f64;
                let (cx, cy) = (h.iter().map(|v| v[0]).sum::<f64>() / n, h.iter().map(|v| v[1]).sum::<f64>() / n);
                let r = (0..DIRECTIONS)
                    .map(|i| {
                        let (c, sn) = direction_table()[i];
                        sup[i] - (cx * c + cy * sn)
                    })
                    .fold(f64::INFINITY, f64::min);
                // A hair smaller, against the rounding of the products in `lower_bound`.
                (cx, cy, r - 1e-12 * (1.0 + cx.abs() + cy.abs() + r.abs()))
            })
            .collect();
        Reach { hulls, support, inner }
    }

    /// A lower bound of [`Reach::distance`] in `DIRECTIONS` multiply-adds, whatever the hull's
    /// size: the largest distance from `(x, y)` past one of the support half-planes that hold
    /// the hull (0 inside all). Within a factor `cos(π/DIRECTIONS)` of the distance far away.
    #[inline]
    pub fn lower_bound(&self, k: usize, x: f64, y: f64) -> f64 {
        let (cx, cy, r) = self.inner[k];
        let (dx, dy) = (x - cx, y - cy);
        if r > 0.0 && dx * dx + dy * dy <= r * r {
            return 0.0; // inside the inner disc, so inside every half-plane
        }
        self.lower_bound_scan(k, x, y)
    }

    /// [`Reach::lower_bound`] without the inner disc: every half-plane (its slow twin).
    #[inline]
    pub fn lower_bound_scan(&self, k: usize, x: f64, y: f64) -> f64 {
        // Four independent maxima (no NaN can arise from finite inputs), merged at the end.
        let table = direction_table();
        let sup = &self.support[k];
        let mut m = [0.0f64; 4];
        for i in (0..DIRECTIONS).step_by(4) {
            for j in 0..4 {
                let (c, s) = table[i + j];
                let v = x * c + y * s - sup[i + j];
                if v > m[j] {
                    m[j] = v;
                }
            }
        }
        let a = if m[0] > m[1] { m[0] } else { m[1] };
        let b = if m[2] > m[3] { m[2] } else { m[3] };
        if a > b { a } else { b }
    }

    /// Distance from `(x, y)` to the hull of the modules `k..B` (0 inside).
    pub fn distance(&self, k: usize, x: f64, y: f64) -> f64 {
        polygon_distance(&self.hulls[k], x, y)
    }
}

/// The directions `u_i = (cos, sin)(2π i / DIRECTIONS)`, computed once.
fn direction_table() -> &'static [(f64, f64); DIRECTIONS] {
    static TABLE: std::sync::OnceLock<[(f64, f64); DIRECTIONS]> = std::sync::OnceLock::new();
    TABLE.get_or_init(|| std::array::from_fn(direction))
}

/// Distance from a point to a convex polygon given counter-clockwise (0 inside); also right for
/// the degenerate hulls of one or two points.
pub fn polygon_distance(hull: &[[f64; 2]], x: f64, y: f64) -> f64 {
    let seg = |a: [f64; 2], b: [f64; 2]| {
        let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
        let len2 = dx * dx + dy * dy;
        let t = if len2 > 0.0 { (((x - a[0]) * dx + (y - a[1]) * dy) / len2).clamp(0.0, 1.0) } else { 0.0 };
        (x - a[0] - t * dx).hypot(y - a[1] - t * dy)
    };
    match hull.len() {
        0 => f64::INFINITY,
        1 => (x - hull[0][0]).hypot(y - hull[0][1]),
        2 => seg(hull[0], hull[1]),
        n => {
            let mut inside = true;
            let mut best = f64::INFINITY;
            for i in 0..n {
                let (a, b) = (hull[i], hull[(i + 1) % n]);
                if (b[0] - a[0]) * (y - a[1]) - (b[1] - a[1]) * (x - a[0]) < 0.0 {
                    inside = false;
                }
                best = best.min(seg(a, b));
            }
            if inside { 0.0 } else { best }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::manipulator::{Module, linspace};

    #[test]
    fn bound_holds_for_every_frame() {
        let l = linspace(2, 0.15, 0.25);
        let chain = Chain::repeat(Module::truss("t", 0.2, &l, &l, &l, false).unwrap(), 3);
        let reach = Reach::new(&chain);
        let frames = chain.frames();
        for (x, y) in [(0.0, 0.5), (0.3, 0.2), (2.0, 0.0), (-1.0, -1.0)] {
            let exact = frames.iter().map(|f| (f.x - x).hypot(f.y - y)).fold(f64::INFINITY, f64::min);
            let lb = reach.distance(0, x, y);
            assert!(lb <= exact + 1e-12, "({x}, {y}): bound {lb} > nearest {exact}");
        }
        assert!(reach.distance(0, 5.0, 0.0) > 4.0);
        // The quick bound never exceeds the distance, and is close to it far away.
        let cos = (std::f64::consts::PI / DIRECTIONS as f64).cos();
        for k in 0..=3 {
            for i in -30..=30 {
                for j in -30..=30 {
                    let (x, y) = (i as f64 * 0.05, j as f64 * 0.05);
                    let (lb, d) = (reach.lower_bound(k, x, y), reach.distance(k, x, y));
                    assert!(lb <= d + 1e-12, "k {k} at ({x}, {y}): {lb} > {d}");
                    assert!(d == 0.0 || lb >= 0.0);
                    assert_eq!(
                        lb,
                        reach.lower_bound_scan(k, x, y),
                        "k {k} at ({x}, {y}): the inner disc changed the bound"
                    );
                }
            }
            let d = reach.distance(k, 9.0, 4.0);
            assert!(reach.lower_bound(k, 9.0, 4.0) >= cos * d - 1e-9 * d, "k {k}");
            // Far away in every direction the bound is close to the distance (the half-planes'
            // normals go all the way round).
            for a in 0..64 {
                let (s, c) = (std::f64::consts::TAU * (a as f64 + 0.3) / 64.0).sin_cos();
                let (x, y) = (20.0 * c, 20.0 * s);
                let d = reach.distance(k, x, y);
                assert!(reach.lower_bound(k, x, y) >= 0.98 * d, "k {k} towards {a}/64 of a turn");
            }
        }
        assert_eq!(reach.distance(3, 0.0, 0.0), 0.0);
        // The inner discs are real (else the fast path above was never taken) for the hulls
        // with an interior.
        assert!((0..3).all(|k| reach.inner[k].2 > 0.0), "{:?}", reach.inner);
        assert!((polygon_distance(&[[0.0, 0.0], [1.0, 0.0]], 0.5, 2.0) - 2.0).abs() < 1e-12);
    }

    /// A chain whose suffixes differ (a truss, a revolute, a prismatic, an offset revolute):
    /// composing in the wrong order or rotating the wrong way moves the hulls.
    fn mixed() -> Chain {
        let l = linspace(2, 0.15, 0.25);
        Chain::new(vec![
            std::sync::Arc::new(Module::truss("t", 0.2, &l, &l, &l, false).unwrap()),
            std::sync::Arc::new(Module::revolute("r", 0.3, &linspace(4, -1.0, 1.3)).unwrap()),
            std::sync::Arc::new(Module::prismatic("p", &[0.05, 0.2]).unwrap()),
            std::sync::Arc::new(Module::revolute("q", 0.1, &linspace(3, 0.2, 2.0)).unwrap()),
        ])
    }

    #[test]
    fn hulls_are_those_of_every_suffix_end_position() {
        let chain = mixed();
        let reach = Reach::new(&chain);
        assert_eq!(reach.hulls.len(), chain.len() + 1);
        for k in 0..=chain.len() {
            let ends: Vec<[f64; 2]> = chain.slice(k..chain.len()).frames().iter().map(|f| [f.x, f.y]).collect();
            // Every vertex is an end position, every end position lies in the hull.
            for v in &reach.hulls[k] {
                assert!(ends.iter().any(|e| (e[0] - v[0]).hypot(e[1] - v[1]) < 1e-12), "k {k}: vertex {v:?}");
            }
            for e in &ends {
                assert!(reach.distance(k, e[0], e[1]) < 1e-12, "k {k}: end {e:?} outside");
            }
            let hull = convex_hull(ends);
            assert_eq!(reach.hulls[k].len(), hull.len(), "k {k}");
            for (a, b) in reach.hulls[k].iter().zip(&hull) {
                assert!((a[0] - b[0]).hypot(a[1] - b[1]) < 1e-12, "k {k}: {a:?} vs {b:?}");
            }
        }
        assert_eq!(reach.hulls[chain.len()], vec![[0.0, 0.0]]);
    }

    /// The distance to a convex set is `max(0, max_u (p·u − h(u)))` over unit vectors `u`
    /// (`h` the support function). Outside, the gap `p·u − h(u) = min_v (p − v)·u` is a minimum
    /// of terms `|p − v| cos(φ − φ_v)` concave near its maximum, so the slow twin takes the best
    /// of 720 directions and refines it by ternary search.
    fn support_twin(hull: &[[f64; 2]], x: f64, y: f64) -> f64 {
        let gap = |phi: f64| {
            let (s, c) = phi.sin_cos();
            x * c + y * s - hull.iter().map(|v| v[0] * c + v[1] * s).fold(f64::NEG_INFINITY, f64::max)
        };
        let step = std::f64::consts::TAU / 720.0;
        let best = (0..720).map(|i| i as f64 * step).max_by(|a, b| gap(*a).total_cmp(&gap(*b))).unwrap();
        let (mut lo, mut hi) = (best - step, best + step);
        for _ in 0..200 {
            let (a, b) = (lo + (hi - lo) / 3.0, hi - (hi - lo) / 3.0);
            if gap(a) < gap(b) { lo = a } else { hi = b }
        }
        gap(0.5 * (lo + hi)).max(gap(best)).max(0.0)
    }

    #[test]
    fn distances_and_bounds_equal_the_support_function_twin() {
        let chain = mixed();
        let reach = Reach::new(&chain);
        let square = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]];
        let polygons: Vec<Vec<[f64; 2]>> = (0..chain.len())
            .map(|k| reach.hulls[k].clone())
            .chain([square.to_vec(), vec![[0.2, 0.1], [1.0, -0.4]], vec![[0.3, -0.2]]])
            .collect();
        let mut outside = 0;
        for (n, hull) in polygons.iter().enumerate() {
            for i in -12..=12 {
                for j in -12..=12 {
                    let (x, y) = (0.61 + 0.13 * i as f64, 0.07 + 0.11 * j as f64);
                    let (d, want) = (polygon_distance(hull, x, y), support_twin(hull, x, y));
                    assert!((d - want).abs() < 1e-9, "polygon {n} at ({x}, {y}): {d} vs {want}");
                    outside += usize::from(d > 0.0);
                    if n < chain.len() {
                        assert_eq!(reach.distance(n, x, y), d);
                        // The quick bound is the same maximum over 32 directions.
                        let lb = reach.lower_bound(n, x, y);
                        let coarse = (0..DIRECTIONS)
                            .map(|i| {
                                let (c, s) = direction(i);
                                x * c + y * s - reach.support[n][i]
                            })
                            .fold(0.0, f64::max);
                        assert!((lb - coarse).abs() < 1e-12, "k {n} at ({x}, {y}): {lb} vs {coarse}");
                    }
                }
            }
        }
        // Both sides of every polygon were met.
        assert!(outside > 1000 && outside < polygons.len() * 625 - 100, "{outside}");
        assert_eq!(polygon_distance(&[], 0.0, 0.0), f64::INFINITY);
    }
}
