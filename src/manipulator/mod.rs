//! Discretely actuated manipulators: modules with finitely many states, and chains of them.
//!
//! Every module kind reduces to a table of rigid transforms, one per state ([`Module::states`]);
//! a [`Chain`] lists modules from the base outwards, and its end frame is `H1·H2·…·HB`.

pub mod truss;

use crate::error::{Error, Result};
use crate::grid::{Bounds, Grid, Spacing};
use crate::se2::{Frame, Pose};
use std::sync::Arc;

/// What a module is, for reports (its states are what matters for computation).
#[derive(Debug, Clone, PartialEq)]
pub enum ModuleKind {
    /// A planar 3-leg variable-geometry truss of the given width.
    Truss {
        /// Base and top width.
        width: f64,
        /// Whether the diagonal runs BR–TL.
        mirrored: bool,
    },
    /// A revolute link `H(φ) = (−l sin φ, l cos φ, φ)`.
    Revolute {
        /// Link length.
        length: f64,
    },
    /// A prismatic link `H(d) = (0, d, 0)`.
    Prismatic,
    /// An explicit table of transforms.
    Table,
}

impl ModuleKind {
    /// The kind's name as written in spec files.
    pub fn name(&self) -> &'static str {
        match self {
            ModuleKind::Truss { .. } => "truss",
            ModuleKind::Revolute { .. } => "revolute",
            ModuleKind::Prismatic => "prismatic",
            ModuleKind::Table => "table",
        }
    }
}

/// A module: a name, a kind and its finite set of states (rigid transforms base → top).
#[derive(Debug, Clone, PartialEq)]
pub struct Module {
    /// The module's name.
    pub name: String,
    /// Its kind.
    pub kind: ModuleKind,
    /// One transform per state, never empty.
    pub states: Vec<Pose>,
}

impl Module {
    /// A module from its states.
    ///
    /// # Errors
    /// [`Error::InvalidValue`] when `states` is empty or holds a non-finite value.
    pub fn new(name: impl Into<String>, kind: ModuleKind, states: Vec<Pose>) -> Result<Module> {
        let name = name.into();
        if states.is_empty() {
            return Err(Error::invalid(format!("module \"{name}\""), "states", "must hold at least one state"));
        }
        if let Some((i, p)) =
            states.iter().enumerate().find(|(_, p)| !(p.x.is_finite() && p.y.is_finite() && p.theta.is_finite()))
        {
            return Err(Error::invalid(
                format!("module \"{name}\""),
                "states",
                format!("state {i} is not finite: {p:?}"),
            ));
        }
        Ok(Module { name, kind, states })
    }

    /// A revolute link of length `length` with the given joint angles.
    ///
    /// # Errors
    /// [`Error::InvalidValue`] for a non-finite length or angle, or no angles (as [`Module::new`]).
    pub fn revolute(name: impl Into<String>, length: f64, angles: &[f64]) -> Result<Module> {
        let states = angles.iter().map(|&phi| Pose::new(-length * phi.sin(), length * phi.cos(), phi)).collect();
        Module::new(name, ModuleKind::Revolute { length }, states)
    }

    /// A prismatic link with the given extensions.
    ///
    /// # Errors
    /// [`Error::InvalidValue`] for a non-finite extension, or none (as [`Module::new`]).
    pub fn prismatic(name: impl Into<String>, extensions: &[f64]) -> Result<Module> {
        Module::new(name, ModuleKind::Prismatic, extensions.iter().map(|&d| Pose::new(0.0, d, 0.0)).collect())
    }

    /// A truss module of width `w` whose legs take the given lengths; state index runs
    /// `q_left` slowest, `q_right`, `q_diag` fastest.
    ///
    /// # Errors
    /// [`Error::InfeasibleTruss`] for the first state that cannot be assembled.
    pub fn truss(
        name: impl Into<String>,
        width: f64,
        left: &[f64],
        right: &[f64],
        diagonal: &[f64],
        mirrored: bool,
    ) -> Result<Module> {
        let name = name.into();
        let mut states = Vec::with_capacity(left.len() * right.len() * diagonal.len());
        for &l in left {
            for &r in right {
                for &d in diagonal {
                    states.push(truss::truss_pose(
                        &name,
                        width,
                        truss::Legs { left: l, right: r, diagonal: d },
                        mirrored,
                    )?);
                }
            }
        }
        Module::new(name, ModuleKind::Truss { width, mirrored }, states)
    }

    /// Number of states.
    pub fn len(&self) -> usize {
        self.states.len()
    }

    /// Whether the module has no states: never for a module built by [`Module::new`] or the
    /// constructors that call it, which refuse that; only a struct literal can be empty.
    pub fn is_empty(&self) -> bool {
        self.states.is_empty()
    }
}

/// `K` equally spaced values `min + s·(max − min)/(K − 1)`, `s = 0..K−1` (`K = 1`: `min`).
pub fn linspace(states: usize, min: f64, max: f64) -> Vec<f64> {
    if states == 1 {
        return vec![min];
    }
    (0..states).map(|s| min + s as f64 * (max - min) / (states - 1) as f64).collect()
}

/// The number of configurations of a chain: exact when it fits `u128`, always as a log.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Count {
    /// The exact count, when it fits.
    pub exact: Option<u128>,
    /// Natural log of the count.
    pub ln: f64,
}

impl Count {
    /// `log10` of the count.
    pub fn log10(&self) -> f64 {
        self.ln / std::f64::consts::LN_10
    }

    /// The count of a chain made of a chain with this count followed by one with `other`.
    ///
    /// Counts multiply along a chain, exactly while they fit `u128` and as logs always:
    ///
    /// ```
    /// use wsdensity::manipulator::Count;
    /// let module = Count { exact: Some(64), ln: 64f64.ln() };
    /// let four = module.pow(4);
    /// assert_eq!(four.exact, Some(16_777_216));
    /// assert_eq!(four.times(&four), module.pow(8));
    /// assert_eq!(module.pow(8).exact, Some(1 << 48));
    /// // 64^30 does not fit 128 bits: the log carries it.
    /// let big = module.pow(30);
    /// assert_eq!(big.exact, None);
    /// assert!((big.log10() - 30.0 * 64f64.log10()).abs() < 1e-12);
    /// ```
    pub fn times(&self, other: &Count) -> Count {
        Count { exact: self.exact.zip(other.exact).and_then(|(a, b)| a.checked_mul(b)), ln: self.ln + other.ln }
    }

    /// The count of `b` copies of a chain with this count in series.
    pub fn pow(&self, b: usize) -> Count {
        let exact = self.exact.and_then(|a| u32::try_from(b).ok().and_then(|b| a.checked_pow(b)));
        Count { exact, ln: self.ln * b as f64 }
    }

    /// The count as `f64` (infinite past 1.8e308).
    pub fn as_f64(&self) -> f64 {
        match self.exact {
            Some(n) => n as f64,
            None => self.ln.exp(),
        }
    }
}

impl std::fmt::Display for Count {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.exact {
            Some(n) if n < 1_000_000_000_000 => write!(f, "{n}"),
            Some(n) => write!(f, "{n} (≈ 10^{:.2})", self.log10()),
            None => write!(f, "≈ 10^{:.2}", self.log10()),
        }
    }
}

/// A serial chain of modules, base first.
#[derive(Debug, Clone, PartialEq)]
pub struct Chain {
    /// The modules, base first (a repeated module appears once per repetition).
    pub modules: Vec<Arc<Module>>,
}

impl Chain {
    /// A chain of the given modules, base first.
    pub fn new(modules: Vec<Arc<Module>>) -> Chain {
        Chain { modules }
    }

    /// `count` copies of one module.
    pub fn repeat(module: Module, count: usize) -> Chain {
        let m = Arc::new(module);
        Chain { modules: vec![m; count] }
    }

    /// Number of modules.
    pub fn len(&self) -> usize {
        self.modules.len()
    }

    /// True for a chain with no modules (its only frame is the identity).
    pub fn is_empty(&self) -> bool {
        self.modules.is_empty()
    }

    /// The modules `range` as a chain of their own.
    pub fn slice(&self, range: std::ops::Range<usize>) -> Chain {
        Chain { modules: self.modules[range].to_vec() }
    }

    /// The number of configurations, the product of the modules' state counts.
    pub fn configurations(&self) -> Count {
        let mut exact = Some(1u128);
        let mut ln = 0.0;
        for m in &self.modules {
            exact = exact.and_then(|e| e.checked_mul(m.len() as u128));
            ln += (m.len() as f64).ln();
        }
        Count { exact, ln }
    }

    /// Every end frame, in state order (the last module's state fastest).
    ///
    /// Meant for small chains; the caller checks the count.
    pub fn frames(&self) -> Vec<Frame> {
        let mut level = vec![Frame::IDENTITY];
        for m in &self.modules {
            let states: Vec<Frame> = m.states.iter().map(Frame::from_pose).collect();
            let mut next = Vec::with_capacity(level.len() * states.len());
            for p in &level {
                for s in &states {
                    next.push(p.compose(s));
                }
            }
            level = next;
        }
        level
    }

    /// Exact moments of the end frame over all configurations, in `O(states)` (module by
    /// module with [`crate::moments::Moments::compose`]), whatever the configuration count.
    pub fn moments(&self) -> crate::moments::Moments {
        let module = |m: &Module| {
            let frames: Vec<Frame> = m.states.iter().map(Frame::from_pose).collect();
            crate::moments::Moments::of_frames(&frames)
        };
        self.modules.iter().fold(crate::moments::Moments::identity(), |acc, m| acc.compose(&module(m)))
    }

    /// The grid with the given spacing that holds every end frame of the chain (one bin of
    /// padding on each side absorbs rounding): the grid every method reports on.
    ///
    /// # Errors
    /// [`Error::GridTooLarge`] when the chain reaches beyond [`crate::grid::MAX_INDEX`] bins or
    /// the grid would exceed [`crate::grid::MAX_BINS`] bins; [`Error::InvalidValue`] for a bad
    /// spacing.
    pub fn grid(&self, spacing: Spacing) -> Result<Grid> {
        Grid::covering(spacing, &self.position_bounds(), 1).map_err(|e| match e {
            Error::GridTooLarge { context, reason } => {
                Error::GridTooLarge { context: format!("the chain's workspace grid, {context}"), reason }
            }
            e => e,
        })
    }

    /// A box holding the position of every end frame (exact up to rounding: the bounding box of
    /// the convex hull of all end positions, computed from the distal end with
    /// `hull_k = hull(∪_s t_s + R(θ_s) hull_{k+1})`, so it costs a few hundred operations a
    /// module whatever the configuration count).
    ///
    /// Hulls of more than [`MAX_HULL_VERTICES`] vertices are simplified by dropping vertices
    /// closest to their neighbours' chord; the largest such distance `e` is carried along
    /// (rotations and translations map the disc of radius `e` to itself, so the errors of
    /// successive modules add, never multiply) and the box is widened by the sum. So the box
    /// always holds every position, and the cost is `O(states · MAX_HULL_VERTICES)` a module.
    pub fn position_bounds(&self) -> Bounds {
        let mut slack = 0.0f64;
        let mut hull: Vec<[f64; 2]> = vec![[0.0, 0.0]];
        // Points are gathered in chunks of at most this many, each folded into the hull so
        // far, so memory stays bounded for modules with millions of states.
        const CHUNK: usize = 1 << 20;
        for m in self.modules.iter().rev() {
            let mut pts = Vec::with_capacity((hull.len().saturating_mul(m.len())).min(CHUNK + hull.len()));
            let mut folded = 0;
            for s in &m.states {
                let (sn, c) = s.theta.sin_cos();
                for p in &hull {
                    pts.push([s.x + c * p[0] - sn * p[1], s.y + sn * p[0] + c * p[1]]);
                }
                if pts.len() - folded > CHUNK {
                    pts = convex_hull(pts);
                    folded = pts.len();
                }
            }
            hull = convex_hull(pts);
            if hull.len() > MAX_HULL_VERTICES {
                let (h, e) = simplify_hull(hull, MAX_HULL_VERTICES);
                hull = h;
                slack += e;
            }
        }
        let b = Bounds::of_points(hull);
        if slack == 0.0 {
            return b;
        }
        let pad = slack * (1.0 + 1e-9);
        Bounds { x_min: b.x_min - pad, x_max: b.x_max + pad, y_min: b.y_min - pad, y_max: b.y_max + pad }
    }
}

/// Largest hull [`Chain::position_bounds`] carries from one module to the next.
pub const MAX_HULL_VERTICES: usize = 1024;

/// Drops vertices of a convex polygon (counter-clockwise) until at most `max` remain, each
/// time a vertex whose distance to the chord of its neighbours is within a tolerance that
/// doubles as needed (never two neighbours in one pass, so each removed triangle lies within
/// that distance of the result). Returns the polygon and the largest distance removed: the
/// original lies within that distance of the result.
fn simplify_hull(mut hull: Vec<[f64; 2]>, max: usize) -> (Vec<[f64; 2]>, f64) {
    let b = Bounds::of_points(hull.iter().copied());
    let size = (b.x_max - b.x_min).max(b.y_max - b.y_min).max(f64::MIN_POSITIVE);
    let mut tol = size * 1e-12;
    let mut slack = 0.0f64;
    let dist = |a: [f64; 2], p: [f64; 2], c: [f64; 2]| {
        let (ux, uy) = (c[0] - a[0], c[1] - a[1]);
        let len = ux.hypot(uy);
        let cross = (p[0] - a[0]) * uy - (p[1] - a[1]) * ux;
        if len > 0.0 { cross.abs() / len } else { (p[0] - a[0]).hypot(p[1] - a[1]) }
    };
    while hull.len() > max {
        let n = hull.len();
        let mut keep = vec![true; n];
        let mut removed = 0;
        let mut pass = 0.0f64;
        for i in 0..n {
            let prev = (i + n - 1) % n;
            let next = (i + 1) % n;
            if !keep[prev] || !keep[next] || n - removed <= max.max(3) {
                continue;
            }
            let d = dist(hull[prev], hull[i], hull[next]);
            if d <= tol {
                keep[i] = false;
                removed += 1;
                pass = pass.max(d);
            }
        }
        if removed == 0 {
            tol *= 2.0;
            continue;
        }
        slack += pass;
        let mut k = 0;
        hull.retain(|_| {
            k += 1;
            keep[k - 1]
        });
    }
    (hull, slack)
}

/// The convex hull of points (Andrew's monotone chain), counter-clockwise, without collinear
/// points, starting from the point of least x (least y among those). Returns the input's unique
/// points, so ordered, when there are fewer than three.
pub fn convex_hull(mut pts: Vec<[f64; 2]>) -> Vec<[f64; 2]> {
    pts.sort_by(|a, b| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])));
    pts.dedup();
    if pts.len() < 3 {
        return pts;
    }
    let cross = |o: [f64; 2], a: [f64; 2], b: [f64; 2]| (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0]);
    let mut hull: Vec<[f64; 2]> = Vec::with_capacity(2 * pts.len());
    for pass in 0..2 {
        let start = hull.len();
        let iter: Box<dyn Iterator<Item = &[f64; 2]>> =
            if pass == 0 { Box::new(pts.iter()) } else { Box::new(pts.iter().rev()) };
        for &p in iter {
            while hull.len() >= start + 2 && cross(hull[hull.len() - 2], hull[hull.len() - 1], p) <= 0.0 {
                hull.pop();
            }
            hull.push(p);
        }
        hull.pop();
    }
    hull
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Issue 8, defect 10 sibling: hulls are simplified soundly (bounds still hold every
    /// frame) so long chains and many-state modules cost `O(states · 1024)` a module.
    #[test]
    fn simplified_hulls_still_bound_every_frame() {
        let circle: Vec<[f64; 2]> =
            (0..5000).map(|i| (i as f64 * std::f64::consts::TAU / 5000.0).sin_cos()).map(|(s, c)| [c, s]).collect();
        let (h, slack) = simplify_hull(convex_hull(circle.clone()), 64);
        // Exactly the allowed vertex count: a pass stops removing at the limit (cargo-mutants
        // `366:43`: without that stop the 79-gon of the last pass fell to 40 vertices).
        assert!(h.len() == 64 && slack > 0.0 && slack < 0.01, "{} {slack}", h.len());
        let b = Bounds::of_points(h);
        assert!(b.x_max + slack >= 1.0 && b.x_min - slack <= -1.0);
        let angles: Vec<f64> = (0..1500).map(|i| -1.5 + 3.0 * i as f64 / 1499.0).collect();
        let m = Module::revolute("r", 0.3, &angles).unwrap();
        let chain = Chain::repeat(m, 2);
        let b = chain.position_bounds();
        let frames = chain.frames();
        for f in &frames {
            assert!(f.x >= b.x_min && f.x <= b.x_max && f.y >= b.y_min && f.y <= b.y_max, "{f:?} outside {b:?}");
        }
        assert!(b.x_max - b.x_min < 1.21 && b.y_max < 0.6 + 1e-3, "{b:?}");
        // The 1500-vertex hull of the first module was simplified, so the box is padded by
        // the slack, at most a few sagittas (cargo-mutants `324:27`: without the
        // simplification the box was the exact one).
        let tight = Bounds::of_points(frames.iter().map(|f| [f.x, f.y]));
        for pad in [b.x_max - tight.x_max, tight.x_min - b.x_min, b.y_max - tight.y_max, tight.y_min - b.y_min] {
            assert!(pad > 1e-9 && pad < 1e-4, "pad {pad}: {b:?} against {tight:?}");
        }
    }

    /// Fewer than three points come back as they are; three collinear points lose the middle
    /// one, and three others come back counter-clockwise (cargo-mutants `395:18`).
    #[test]
    fn hulls_of_one_two_and_three_points() {
        assert_eq!(convex_hull(vec![[0.5, 0.5]]), vec![[0.5, 0.5]]);
        assert_eq!(convex_hull(vec![[1.0, 0.0], [0.0, 0.0], [1.0, 0.0]]), vec![[0.0, 0.0], [1.0, 0.0]]);
        assert_eq!(convex_hull(vec![[0.0, 0.0], [2.0, 0.0], [1.0, 0.0]]), vec![[0.0, 0.0], [2.0, 0.0]]);
        let h = convex_hull(vec![[0.0, 0.0], [0.0, 1.0], [1.0, 0.5]]);
        let area = (h[1][0] - h[0][0]) * (h[2][1] - h[0][1]) - (h[1][1] - h[0][1]) * (h[2][0] - h[0][0]);
        assert!(h.len() == 3 && area > 0.0, "{h:?}");
    }

    #[test]
    fn hull_of_square() {
        let h = convex_hull(vec![[1.0, 1.0], [1.0, 0.0], [0.5, 0.5], [0.0, 0.0], [0.0, 1.0], [0.5, 0.0]]);
        // From the least point, counter-clockwise (cargo-mutants `403:21`: the two chains swapped
        // gave the same square from [1, 1]).
        assert_eq!(h, vec![[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]);
    }

    #[test]
    fn bounds_contain_every_frame() {
        let t = Module::truss(
            "t",
            0.2,
            &linspace(3, 0.15, 0.25),
            &linspace(3, 0.15, 0.25),
            &linspace(3, 0.15, 0.25),
            false,
        )
        .unwrap();
        let r = Module::revolute("r", 0.1, &linspace(5, -1.0, 1.0)).unwrap();
        let chain = Chain::new(vec![Arc::new(t.clone()), Arc::new(r), Arc::new(t)]);
        let b = chain.position_bounds();
        let frames = chain.frames();
        assert_eq!(frames.len() as u128, chain.configurations().exact.unwrap());
        let tight = Bounds::of_points(frames.iter().map(|f| [f.x, f.y]));
        for (a, e) in [(b.x_min, tight.x_min), (b.x_max, tight.x_max), (b.y_min, tight.y_min), (b.y_max, tight.y_max)] {
            assert!((a - e).abs() < 1e-12, "{b:?} vs {tight:?}");
        }
    }

    #[test]
    fn moments_match_enumeration() {
        let t = Module::truss(
            "t",
            0.2,
            &linspace(3, 0.15, 0.25),
            &linspace(2, 0.15, 0.25),
            &linspace(3, 0.15, 0.25),
            false,
        )
        .unwrap();
        let r = Module::revolute("r", 0.1, &linspace(5, -1.0, 1.0)).unwrap();
        let chain = Chain::new(vec![Arc::new(t.clone()), Arc::new(r), Arc::new(t)]);
        let f = chain.frames();
        let n = f.len() as f64;
        let m = chain.moments();
        let mx = f.iter().map(|f| f.x).sum::<f64>() / n;
        let ms = f.iter().map(|f| f.x * f.x + f.y * f.y).sum::<f64>() / n;
        let mc = f.iter().map(|f| f.c).sum::<f64>() / n;
        assert!((m.mean.re - mx).abs() < 1e-12 && (m.second - ms).abs() < 1e-12 && (m.rotation.re - mc).abs() < 1e-12);
    }

    #[test]
    fn counts() {
        let m = Module::prismatic("p", &[0.1, 0.2]).unwrap();
        let c = Chain::repeat(m, 200).configurations();
        assert!(c.exact.is_none());
        assert!((c.log10() - 200.0 * 2f64.log10()).abs() < 1e-9);
        assert!(Module::prismatic("p", &[]).is_err());
        let two = Chain::repeat(Module::prismatic("p", &[0.1, 0.2]).unwrap(), 1).configurations();
        assert_eq!(two.pow(10).exact, Some(1024));
        assert_eq!(two.times(&two.pow(3)).exact, Some(16));
        assert!(two.pow(200).exact.is_none() && (two.pow(200).ln - c.ln).abs() < 1e-9);
    }

    /// The spec file's words for the kinds (error messages name them).
    #[test]
    fn kinds_are_named_as_in_spec_files() {
        let l = linspace(2, 0.15, 0.25);
        let names = [
            Module::truss("t", 0.2, &l, &l, &l, false).unwrap().kind.name(),
            Module::revolute("r", 0.1, &[0.0]).unwrap().kind.name(),
            Module::prismatic("p", &[0.1]).unwrap().kind.name(),
            Module::new("x", ModuleKind::Table, vec![Pose::new(0.0, 0.0, 0.0)]).unwrap().kind.name(),
        ];
        assert_eq!(names, ["truss", "revolute", "prismatic", "table"]);
    }

    /// Counts print exactly below 10^12, with their power of ten from 10^12 on, and only the
    /// power past `u128`; their logs and `f64` values follow the exact count.
    #[test]
    fn counts_print_and_convert_at_their_limits() {
        let exact = |n: u128| Count { exact: Some(n), ln: (n as f64).ln() };
        assert_eq!(exact(999_999_999_999).to_string(), "999999999999");
        assert_eq!(exact(1_000_000_000_000).to_string(), "1000000000000 (≈ 10^12.00)");
        assert_eq!(Count { exact: None, ln: 300.0 * std::f64::consts::LN_10 }.to_string(), "≈ 10^300.00");
        assert!((exact(1000).log10() - 3.0).abs() < 1e-15);
        assert_eq!(exact(1 << 60).as_f64(), 2f64.powi(60));
        let big = Count { exact: None, ln: 2.5 };
        assert_eq!(big.as_f64(), 2.5f64.exp());
        // Logs add along a chain and scale with repetition, also past u128.
        let (a, b) = (Count { exact: None, ln: 3.0 }, Count { exact: None, ln: 0.5 });
        assert_eq!((a.times(&b).ln, a.pow(3).ln), (3.5, 9.0));
        let m = Chain::new(vec![
            Arc::new(Module::prismatic("p", &[0.1, 0.2, 0.3]).unwrap()),
            Arc::new(Module::prismatic("q", &[0.1; 5]).unwrap()),
        ]);
        let c = m.configurations();
        assert_eq!(c.exact, Some(15));
        assert!((c.ln - 15f64.ln()).abs() < 1e-15);
        assert_eq!((m.len(), m.is_empty(), Chain::new(Vec::new()).is_empty()), (2, false, true));
        assert_eq!(m.slice(1..2).modules[0].name, "q");
        // The fields are public, so a struct literal can hold no states (cargo-mutants `133:9`).
        let empty = Module { name: "e".into(), kind: ModuleKind::Prismatic, states: Vec::new() };
        assert!(empty.is_empty());
    }

    /// A revolute link's states are `(−l sin φ, l cos φ, φ)`; `linspace` includes both ends.
    #[test]
    fn revolute_states_and_linspace() {
        let angles = linspace(5, -1.0, 1.0);
        assert_eq!(angles, vec![-1.0, -0.5, 0.0, 0.5, 1.0]);
        assert_eq!(linspace(1, 0.3, 0.7), vec![0.3]);
        assert_eq!(linspace(3, 2.0, 3.0), vec![2.0, 2.5, 3.0]);
        let m = Module::revolute("r", 0.3, &angles).unwrap();
        assert_eq!((m.len(), m.is_empty()), (5, false));
        for (p, phi) in m.states.iter().zip(&angles) {
            assert_eq!((p.x, p.y, p.theta), (-0.3 * phi.sin(), 0.3 * phi.cos(), *phi));
        }
    }
}
