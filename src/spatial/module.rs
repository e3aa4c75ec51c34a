//! Spatial modules and chains ([docs/se3.md](../../docs/se3.md), "Spatial modules").
//!
//! Like planar ones, every spatial module reduces to a table of rigid transforms, one per state;
//! a [`SpatialChain`] lists them base first and its end frame is `H1·H2·…·HB`. Planar modules
//! (truss, revolute, prismatic, table) enter a spatial chain through [`SpatialModule::from_planar`]
//! with a fixed twist `τ`: state `H(s)` becomes `embed(H(s))·Ry(τ)`.

use super::se3::{Mat3, Pose3, mat_vec, rot_y, rotation_about};
use super::voxel::Box3;
use crate::error::{Error, Result};
use crate::manipulator::{Count, Module, ModuleKind};
use std::sync::Arc;

/// What a spatial module is, for reports.
#[derive(Debug, Clone, PartialEq)]
pub enum SpatialKind {
    /// A planar module placed in space with a twist about its growth axis y.
    Planar {
        /// The planar kind.
        kind: ModuleKind,
        /// Twist `τ` in radians.
        twist: f64,
    },
    /// `H(φ) = (R(a, φ) l, R(a, φ))`.
    Revolute3 {
        /// Unit axis.
        axis: [f64; 3],
        /// Link vector.
        link: [f64; 3],
    },
    /// `H(d) = (d a, I)`.
    Prismatic3 {
        /// Unit axis.
        axis: [f64; 3],
    },
    /// An explicit table of transforms.
    Table3,
}

impl SpatialKind {
    /// The kind's name as written in spec files.
    pub fn name(&self) -> &'static str {
        match self {
            SpatialKind::Planar { kind, .. } => kind.name(),
            SpatialKind::Revolute3 { .. } => "revolute3",
            SpatialKind::Prismatic3 { .. } => "prismatic3",
            SpatialKind::Table3 => "table3",
        }
    }
}

/// A spatial module: a name, a kind and its finite set of states.
#[derive(Debug, Clone, PartialEq)]
pub struct SpatialModule {
    /// The module's name.
    pub name: String,
    /// Its kind.
    pub kind: SpatialKind,
    /// One transform per state, never empty.
    pub states: Vec<Pose3>,
}

fn unit_axis(name: &str, axis: [f64; 3]) -> Result<[f64; 3]> {
    let n = (axis[0] * axis[0] + axis[1] * axis[1] + axis[2] * axis[2]).sqrt();
    if !(n.is_finite() && n > 0.0) {
        return Err(Error::invalid(
            format!("module \"{name}\""),
            "axis",
            format!("must be a finite non-zero vector, got {axis:?}"),
        ));
    }
    Ok([axis[0] / n, axis[1] / n, axis[2] / n])
}

impl SpatialModule {
    /// A module from its states.
    ///
    /// # Errors
    /// [`Error::InvalidValue`] when `states` is empty or holds a non-finite value.
    pub fn new(name: impl Into<String>, kind: SpatialKind, states: Vec<Pose3>) -> Result<SpatialModule> {
        let name = name.into();
        if states.is_empty() {
            return Err(Error::invalid(format!("module \"{name}\""), "states", "must hold at least one state"));
        }
        if let Some(i) = states.iter().position(|p| !p.is_finite()) {
            return Err(Error::invalid(format!("module \"{name}\""), "states", format!("state {i} is not finite")));
        }
        Ok(SpatialModule { name, kind, states })
    }

    /// A planar module placed in space with twist `twist`: state `(x, y, θ)` becomes
    /// `(p = (x, y, 0), Rz(θ))·Ry(τ)`.
    ///
    /// # Errors
    /// [`Error::InvalidValue`] for a non-finite twist.
    pub fn from_planar(m: &Module, twist: f64) -> Result<SpatialModule> {
        if !twist.is_finite() {
            return Err(Error::invalid(
                format!("module \"{}\"", m.name),
                "twist",
                format!("must be finite, got {twist}"),
            ));
        }
        let t = Pose3::new([0.0; 3], rot_y(twist));
        let states = m.states.iter().map(|s| Pose3::from_planar(s.x, s.y, s.theta).compose(&t)).collect();
        SpatialModule::new(m.name.clone(), SpatialKind::Planar { kind: m.kind.clone(), twist }, states)
    }

    /// A revolute joint about `axis` (any non-zero vector) carrying the link vector `link`.
    ///
    /// # Errors
    /// [`Error::InvalidValue`] for a zero axis or no angles.
    ///
    /// # Panics
    /// Never: the axis is normalised (and a zero axis refused) before any rotation is built.
    pub fn revolute3(name: impl Into<String>, axis: [f64; 3], link: [f64; 3], angles: &[f64]) -> Result<SpatialModule> {
        let name = name.into();
        let a = unit_axis(&name, axis)?;
        let states = angles
            .iter()
            .map(|&phi| {
                let r: Mat3 = rotation_about(a, phi).expect("unit axis");
                Pose3::new(mat_vec(&r, &link), r)
            })
            .collect();
        SpatialModule::new(name, SpatialKind::Revolute3 { axis: a, link }, states)
    }

    /// A prismatic joint along `axis` (any non-zero vector) with the given extensions.
    ///
    /// # Errors
    /// [`Error::InvalidValue`] for a zero axis or no extensions.
    pub fn prismatic3(name: impl Into<String>, axis: [f64; 3], extensions: &[f64]) -> Result<SpatialModule> {
        let name = name.into();
        let a = unit_axis(&name, axis)?;
        let states = extensions.iter().map(|&d| Pose3::new([d * a[0], d * a[1], d * a[2]], super::se3::I3)).collect();
        SpatialModule::new(name, SpatialKind::Prismatic3 { axis: a }, states)
    }

    /// A table of rows `[x, y, z, qw, qx, qy, qz]` (unit quaternion, scalar first).
    ///
    /// # Errors
    /// [`Error::InvalidValue`] naming the row for a wrong length, a non-finite value or a
    /// quaternion whose norm differs from 1 by more than `1e-9`.
    pub fn table3(name: impl Into<String>, context: &str, rows: &[Vec<f64>]) -> Result<SpatialModule> {
        let name = name.into();
        let ctx = format!("{context}module \"{name}\"");
        if rows.is_empty() {
            return Err(Error::invalid(&ctx, "states", "must hold at least one state (zero states)"));
        }
        let mut states = Vec::with_capacity(rows.len());
        for (i, r) in rows.iter().enumerate() {
            if r.len() != 7 {
                return Err(Error::invalid(
                    &ctx,
                    format!("states[{i}]"),
                    format!("must be [x, y, z, qw, qx, qy, qz], got {} values", r.len()),
                ));
            }
            if let Some(v) = r.iter().find(|v| !v.is_finite()) {
                return Err(Error::invalid(&ctx, format!("states[{i}]"), format!("must be finite, got {v}")));
            }
            let norm = (r[3] * r[3] + r[4] * r[4] + r[5] * r[5] + r[6] * r[6]).sqrt();
            if (norm - 1.0).abs() > 1e-9 {
                return Err(Error::invalid(
                    &ctx,
                    format!("states[{i}]"),
                    format!("quaternion ({}, {}, {}, {}) has norm {norm}, not 1 (within 1e-9)", r[3], r[4], r[5], r[6]),
                ));
            }
            states.push(Pose3::from_quaternion([r[0], r[1], r[2]], [r[3], r[4], r[5], r[6]]));
        }
        SpatialModule::new(name, SpatialKind::Table3, states)
    }

    /// Number of states.
    pub fn len(&self) -> usize {
        self.states.len()
    }

    /// Never true (a module has at least one state).
    pub fn is_empty(&self) -> bool {
        self.states.is_empty()
    }
}

/// A serial chain of spatial modules, base first.
#[derive(Debug, Clone, PartialEq)]
pub struct SpatialChain {
    /// The modules, base first (a repeated module appears once per repetition).
    pub modules: Vec<Arc<SpatialModule>>,
}

impl SpatialChain {
    /// A chain of the given modules, base first.
    pub fn new(modules: Vec<Arc<SpatialModule>>) -> SpatialChain {
        SpatialChain { modules }
    }

    /// `count` copies of one module.
    pub fn repeat(module: SpatialModule, count: usize) -> SpatialChain {
        let m = Arc::new(module);
        SpatialChain { modules: vec![m; count] }
    }

    /// Number of modules.
    pub fn len(&self) -> usize {
        self.modules.len()
    }

    /// True without modules.
    pub fn is_empty(&self) -> bool {
        self.modules.is_empty()
    }

    /// Modules `range` as a chain of their own.
    pub fn slice(&self, range: std::ops::Range<usize>) -> SpatialChain {
        SpatialChain { modules: self.modules[range].to_vec() }
    }

    /// The number of configurations (the planar [`Count`]).
    pub fn configurations(&self) -> Count {
        self.modules.iter().fold(Count { exact: Some(1), ln: 0.0 }, |acc, m| {
            acc.times(&Count { exact: Some(m.len() as u128), ln: (m.len() as f64).ln() })
        })
    }

    /// Every end frame, in state order (the last module's state fastest). For small chains.
    pub fn frames(&self) -> Vec<Pose3> {
        let mut level = vec![Pose3::IDENTITY];
        for m in &self.modules {
            let mut next = Vec::with_capacity(level.len() * m.len());
            for p in &level {
                next.extend(m.states.iter().map(|s| p.compose(s)));
            }
            level = next;
        }
        level
    }

    /// A box holding every end position, in `O(states)` whatever the configuration count: the
    /// overlap of two bounds computed from the distal end, a box (each state maps the box of the
    /// rest to the box of its rotated corners) and a ball (centre and radius).
    pub fn position_bounds(&self) -> Box3 {
        let (mut c, mut h) = ([0.0f64; 3], [0.0f64; 3]);
        let (mut bc, mut rho) = ([0.0f64; 3], 0.0f64);
        for m in self.modules.iter().rev() {
            let mut boxes = Box3::EMPTY;
            let mut centres = Box3::EMPTY;
            let images: Vec<[f64; 3]> = m
                .states
                .iter()
                .map(|s| {
                    let q = mat_vec(&s.r, &bc);
                    [s.p[0] + q[0], s.p[1] + q[1], s.p[2] + q[2]]
                })
                .collect();
            for s in &m.states {
                let q = mat_vec(&s.r, &c);
                let half: [f64; 3] = std::array::from_fn(|a| (0..3).map(|j| s.r[a][j].abs() * h[j]).sum());
                let b = Box3 {
                    lo: std::array::from_fn(|a| s.p[a] + q[a] - half[a]),
                    hi: std::array::from_fn(|a| s.p[a] + q[a] + half[a]),
                };
                boxes = boxes.union(&b);
            }
            for p in &images {
                centres = centres.with(p);
            }
            for a in 0..3 {
                c[a] = 0.5 * (boxes.lo[a] + boxes.hi[a]);
                h[a] = 0.5 * (boxes.hi[a] - boxes.lo[a]);
                bc[a] = 0.5 * (centres.lo[a] + centres.hi[a]);
            }
            let spread = images
                .iter()
                .map(|p| ((p[0] - bc[0]).powi(2) + (p[1] - bc[1]).powi(2) + (p[2] - bc[2]).powi(2)).sqrt())
                .fold(0.0, f64::max);
            rho += spread;
        }
        let boxed = Box3 { lo: [c[0] - h[0], c[1] - h[1], c[2] - h[2]], hi: [c[0] + h[0], c[1] + h[1], c[2] + h[2]] };
        let ball = Box3 { lo: [bc[0] - rho, bc[1] - rho, bc[2] - rho], hi: [bc[0] + rho, bc[1] + rho, bc[2] + rho] };
        boxed.intersect(&ball)
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::manipulator::linspace;

    /// The paper's truss with `states` values per leg, twisted by `twist`.
    pub(crate) fn twisted_truss(states: usize, twist: f64) -> SpatialModule {
        let l = linspace(states, 0.15, 0.25);
        SpatialModule::from_planar(&Module::truss("vgt", 0.2, &l, &l, &l, false).unwrap(), twist).unwrap()
    }

    #[test]
    fn bounds_hold_every_frame() {
        let r = SpatialModule::revolute3("r", [1.0, 1.0, 0.0], [0.0, 0.0, 0.2], &linspace(5, -1.0, 1.0)).unwrap();
        let p = SpatialModule::prismatic3("p", [0.0, 0.0, 3.0], &[0.0, 0.1, 0.2]).unwrap();
        let t = twisted_truss(3, std::f64::consts::FRAC_PI_2);
        let chain = SpatialChain::new(vec![Arc::new(t.clone()), Arc::new(r), Arc::new(t), Arc::new(p)]);
        let b = chain.position_bounds();
        let frames = chain.frames();
        assert_eq!(frames.len() as u128, chain.configurations().exact.unwrap());
        let mut tight = Box3::EMPTY;
        for f in &frames {
            tight = tight.with(&f.p);
        }
        for a in 0..3 {
            assert!(b.lo[a] <= tight.lo[a] + 1e-12 && b.hi[a] >= tight.hi[a] - 1e-12, "{b:?} vs {tight:?}");
            // Not absurdly loose either.
            assert!(b.hi[a] - b.lo[a] < 2.0 * (tight.hi[a] - tight.lo[a]) + 0.2, "{b:?} vs {tight:?}");
        }
    }

    #[test]
    fn planar_module_without_twist_is_planar() {
        let l = linspace(2, 0.15, 0.25);
        let m = Module::truss("vgt", 0.2, &l, &l, &l, false).unwrap();
        let s = SpatialModule::from_planar(&m, 0.0).unwrap();
        for (a, b) in m.states.iter().zip(&s.states) {
            assert!(b.distance(&Pose3::from_planar(a.x, a.y, a.theta)) < 1e-15);
        }
        // revolute3 about z with link (0, l, 0) is the planar revolute.
        let angles = linspace(4, -1.0, 1.0);
        let pr = Module::revolute("r", 0.3, &angles).unwrap();
        let sr = SpatialModule::revolute3("r", [0.0, 0.0, 1.0], [0.0, 0.3, 0.0], &angles).unwrap();
        for (a, b) in pr.states.iter().zip(&sr.states) {
            assert!(b.distance(&Pose3::from_planar(a.x, a.y, a.theta)) < 1e-15);
        }
    }

    #[test]
    fn bad_modules_are_named() {
        let e = SpatialModule::revolute3("j", [0.0; 3], [0.0; 3], &[0.0]).unwrap_err().to_string();
        assert!(e.contains("\"j\"") && e.contains("axis") && e.contains("non-zero"), "{e}");
        let e = SpatialModule::table3("t", "s.toml: ", &[vec![0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0], vec![0.0; 7]])
            .unwrap_err()
            .to_string();
        assert!(e.contains("states[1]") && e.contains("norm 0"), "{e}");
        let ok = SpatialModule::table3("t", "", &[vec![0.1, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]]).unwrap();
        assert!(
            ok.states[0].distance(&Pose3::new([0.1, 0.0, 0.0], super::super::se3::rot_z(std::f64::consts::PI))) < 1e-15
        );
    }
}
