//! `wsdensity.IkPlan`, `Solution` and `Solutions`: inverse kinematics (library:
//! `wsdensity::ik`, definitions in `docs/ik.md`).

use crate::array::view;
use crate::blocking;
use crate::manipulator::Manipulator;
use crate::settings;
use ndarray::{Array1, Array2};
use numpy::{PyArray1, PyArray2, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use std::path::PathBuf;
use wsdensity::ik::plan::{DEFAULT_BEAM, DEFAULT_MAX_EXACT_QUERIES, DEFAULT_MAX_TAIL_FRAMES};
use wsdensity::ik::{Plan, PlanOptions, Solution as LibSolution, SolveOptions, Solver};
use wsdensity::se2::Pose;

/// The CLI's default `--memory-limit` (MiB).
const DEFAULT_MEMORY_MIB: i128 = 4096;

/// Targets solved between two looks at Ctrl-C in `solve_many`.
const CHUNK: usize = 256;

/// A solver plan of a manipulator: tail densities, the exact tail's k-d tree and the suffix
/// hulls, built once (the CLI's `ik-plan`); queries then take milliseconds.
#[pyclass(frozen, module = "wsdensity", name = "IkPlan")]
pub struct IkPlan {
    plan: Plan,
    name: String,
}

/// One solved IK target: the module states found and how near their end frame comes.
#[pyclass(frozen, module = "wsdensity", name = "Solution")]
pub struct Solution {
    s: LibSolution,
}

/// Solved targets, one row each, as numpy arrays (read-only views, no copies).
#[pyclass(frozen, module = "wsdensity", name = "Solutions")]
pub struct Solutions {
    solutions: Vec<LibSolution>,
    states: Array2<i64>,
    reached: Array2<f64>,
    position_error: Array1<f64>,
    angle_error: Array1<f64>,
    distance: Array1<f64>,
    outside: Array1<bool>,
    changes: Option<Array1<i64>>,
}

impl Solutions {
    fn new(solutions: Vec<LibSolution>, changes: Option<Vec<usize>>, modules: usize) -> Solutions {
        let n = solutions.len();
        let states = Array2::from_shape_fn((n, modules), |(i, k)| solutions[i].states[k] as i64);
        let reached = Array2::from_shape_fn((n, 3), |(i, c)| {
            let r = &solutions[i].reached;
            [r.x, r.y, r.theta][c]
        });
        let col = |f: fn(&LibSolution) -> f64| solutions.iter().map(f).collect::<Array1<f64>>();
        Solutions {
            states,
            reached,
            position_error: col(|s| s.position_error),
            angle_error: col(|s| s.angle_error),
            distance: col(|s| s.distance),
            outside: solutions.iter().map(|s| s.outside).collect(),
            changes: changes.map(|c| c.into_iter().map(|v| v as i64).collect()),
            solutions,
        }
    }
}

/// The query settings shared by `solve`, `solve_many` and `solve_path`.
fn solve_options(solver: &str, beam: i128, position_only: bool, max_exact_queries: f64) -> PyResult<SolveOptions> {
    let solver = match solver {
        "beam" => Solver::Beam,
        "exact" => Solver::Exact,
        "greedy" => Solver::Greedy,
        other => {
            return Err(PyValueError::new_err(format!(
                "`solver` must be \"beam\", \"exact\" or \"greedy\", got {other:?}"
            )));
        }
    };
    if max_exact_queries.is_nan() || max_exact_queries <= 0.0 {
        return Err(PyValueError::new_err(format!("`max_exact_queries` must be positive, got {max_exact_queries}")));
    }
    Ok(SolveOptions {
        solver,
        beam: settings::count("beam", beam, 1)? as usize,
        position_only,
        max_exact_queries,
        ..SolveOptions::default()
    })
}

/// One target `(x, y, theta)` (or `(x, y)` when `position_only`).
fn target(t: &Bound<'_, PyAny>, position_only: bool) -> PyResult<Pose> {
    let v: Vec<f64> = t.extract().map_err(|_| {
        PyValueError::new_err(format!(
            "`target` must be a sequence (x, y, theta) of numbers, got {}",
            t.repr().map_or_else(|_| "?".into(), |r| r.to_string())
        ))
    })?;
    match (v.len(), position_only) {
        (3, _) => Ok(Pose::new(v[0], v[1], if position_only { 0.0 } else { v[2] })),
        (2, true) => Ok(Pose::new(v[0], v[1], 0.0)),
        (n, _) => Err(PyValueError::new_err(format!(
            "`target` must hold 3 numbers (x, y, theta){}, got {n}",
            if position_only { " or 2 (x, y)" } else { " (2, x and y, only with position_only=True)" }
        ))),
    }
}

/// Targets from anything numpy reads as an `(n, 3)` (or, position-only, `(n, 2)`) array.
fn targets(py: Python<'_>, t: &Bound<'_, PyAny>, position_only: bool) -> PyResult<Vec<Pose>> {
    let np = py.import("numpy")?;
    let arr = np.call_method1("asarray", (t, "float64")).map_err(|e| {
        PyValueError::new_err(format!("`targets` must be an (n, 3) array of numbers (x, y, theta): {e}"))
    })?;
    let arr = arr.cast_into::<PyArray2<f64>>().map_err(|_| {
        let nd = np.call_method1("ndim", (t,)).and_then(|n| n.extract::<usize>()).unwrap_or(0);
        PyValueError::new_err(format!(
            "`targets` must be a 2-dimensional (n, 3) array (x, y, theta), got {nd} dimension(s)"
        ))
    })?;
    let shape = arr.shape();
    let cols_ok = shape[1] == 3 || (position_only && shape[1] == 2);
    if !cols_ok || shape[0] == 0 {
        return Err(PyValueError::new_err(format!(
            "`targets` must have shape (n, 3) with n ≥ 1{}, got ({}, {})",
            if position_only { " or (n, 2)" } else { "" },
            shape[0],
            shape[1]
        )));
    }
    let a = arr.readonly();
    let a = a.as_array();
    Ok(a.rows()
        .into_iter()
        .map(|r| Pose::new(r[0], r[1], if position_only || r.len() < 3 { 0.0 } else { r[2] }))
        .collect())
}

/// The error of the first failed target, naming its row.
fn first_error(results: Vec<wsdensity::Result<LibSolution>>, offset: usize) -> wsdensity::Result<Vec<LibSolution>> {
    results
        .into_iter()
        .enumerate()
        .map(|(i, r)| {
            r.map_err(|e| match e {
                wsdensity::Error::InvalidValue { context, field, reason } => wsdensity::Error::InvalidValue {
                    context: format!("{context} (targets row {})", offset + i),
                    field,
                    reason,
                },
                other => other,
            })
        })
        .collect()
}

#[pymethods]
impl IkPlan {
    /// Builds the plan of `m` (the CLI's `ik-plan` flags): `angle_weight` ℓ of
    /// `d = sqrt(|Δp|² + (ℓ·Δθ)²)` (default: the mean reach of a module), `exact_tail` modules
    /// solved exactly against a k-d tree (default: the largest tail with at most
    /// `max_tail_frames` frames), `memory_limit` in MiB. Releases the GIL (Ctrl-C takes effect
    /// when the build ends).
    #[new]
    #[pyo3(signature = (m, *, angle_weight = None, exact_tail = None, memory_limit = DEFAULT_MEMORY_MIB, max_tail_frames = DEFAULT_MAX_TAIL_FRAMES as i128))]
    fn new(
        py: Python<'_>,
        m: &Manipulator,
        angle_weight: Option<f64>,
        exact_tail: Option<i128>,
        memory_limit: i128,
        max_tail_frames: i128,
    ) -> PyResult<IkPlan> {
        let options = PlanOptions {
            angle_weight,
            spacing: m.spec.spacing,
            exact_tail: exact_tail.map(|e| settings::count("exact_tail", e, 1)).transpose()?.map(|e| e as usize),
            max_tail_frames: settings::count("max_tail_frames", max_tail_frames, 1)?,
            memory_limit: settings::memory_limit(memory_limit)?,
            ..PlanOptions::default()
        };
        let chain = &m.spec.chain;
        let plan = blocking::run(py, |_| Plan::build(chain, &options))?;
        Ok(IkPlan { plan, name: m.spec.name.clone() })
    }

    /// Reads a plan written by `IkPlan.save` or `wsdensity ik-plan` for the manipulator `m`
    /// (refused when it was built for another chain).
    #[staticmethod]
    #[pyo3(signature = (path, m, *, memory_limit = DEFAULT_MEMORY_MIB))]
    fn load(py: Python<'_>, path: PathBuf, m: &Manipulator, memory_limit: i128) -> PyResult<IkPlan> {
        let limit = settings::memory_limit(memory_limit)?;
        let chain = &m.spec.chain;
        let plan = blocking::run(py, |_| Plan::load(&path, chain, limit))?;
        Ok(IkPlan { plan, name: m.spec.name.clone() })
    }

    /// Writes the plan into the directory `path` (`plan.json`, `fields.f32`: what
    /// `wsdensity ik --plan` reads).
    fn save(&self, py: Python<'_>, path: PathBuf) -> PyResult<()> {
        blocking::run(py, |_| self.plan.save(&path))
    }

    /// The angle weight ℓ (length per radian).
    #[getter]
    fn angle_weight(&self) -> f64 {
        self.plan.angle_weight()
    }

    /// Modules in the exact tail.
    #[getter]
    fn exact_tail(&self) -> usize {
        self.plan.exact_tail()
    }

    /// Modules in the chain (the length of every state vector).
    #[getter]
    fn modules(&self) -> usize {
        self.plan.chain().len()
    }

    /// The chain's fingerprint, as `plan.json` records it (16 hex digits).
    #[getter]
    fn fingerprint(&self) -> String {
        format!("{:016x}", self.plan.fingerprint())
    }

    /// Seconds the build (or load) took.
    #[getter]
    fn build_seconds(&self) -> f64 {
        self.plan.build_seconds()
    }

    /// Solves one target `(x, y, theta)` (theta in radians; `(x, y)` with `position_only`) by
    /// `solver` (`"beam"`, `"exact"`, `"greedy"`; the CLI's `ik --target`).
    #[pyo3(signature = (target, solver = "beam", *, beam = DEFAULT_BEAM as i128, position_only = false, max_exact_queries = DEFAULT_MAX_EXACT_QUERIES))]
    fn solve(
        &self,
        py: Python<'_>,
        target: &Bound<'_, PyAny>,
        solver: &str,
        beam: i128,
        position_only: bool,
        max_exact_queries: f64,
    ) -> PyResult<Solution> {
        let opts = solve_options(solver, beam, position_only, max_exact_queries)?;
        let t = self::target(target, position_only)?;
        let s = blocking::run(py, |_| self.plan.solve(&t, &opts))?;
        Ok(Solution { s })
    }

    /// Solves every row `(x, y, theta)` of an `(n, 3)` array (`(n, 2)` with `position_only`)
    /// in parallel (the CLI's `ik --targets`). Releases the GIL; Ctrl-C stops it within a
    /// few hundred targets.
    #[pyo3(signature = (targets, solver = "beam", *, beam = DEFAULT_BEAM as i128, position_only = false, max_exact_queries = DEFAULT_MAX_EXACT_QUERIES))]
    fn solve_many(
        &self,
        py: Python<'_>,
        targets: &Bound<'_, PyAny>,
        solver: &str,
        beam: i128,
        position_only: bool,
        max_exact_queries: f64,
    ) -> PyResult<Solutions> {
        let opts = solve_options(solver, beam, position_only, max_exact_queries)?;
        let ts = self::targets(py, targets, position_only)?;
        let solved = blocking::run(py, |p| {
            let mut out = Vec::with_capacity(ts.len());
            for (c, chunk) in ts.chunks(CHUNK).enumerate() {
                if p.is_cancelled() {
                    return Err(wsdensity::Error::Cancelled);
                }
                out.extend(first_error(self.plan.solve_batch(chunk, &opts), c * CHUNK)?);
            }
            Ok(out)
        })?;
        Ok(Solutions::new(solved, None, self.plan.chain().len()))
    }

    /// Solves consecutive targets of a motion (the CLI's `ik --targets --path`): among
    /// solutions within `tolerance` of the best found, the one that changes the fewest module
    /// states from the previous solution; `Solutions.changes` counts them.
    #[pyo3(signature = (targets, solver = "beam", *, tolerance = 0.005, beam = DEFAULT_BEAM as i128, position_only = false, max_exact_queries = DEFAULT_MAX_EXACT_QUERIES))]
    #[allow(clippy::too_many_arguments)]
    fn solve_path(
        &self,
        py: Python<'_>,
        targets: &Bound<'_, PyAny>,
        solver: &str,
        tolerance: f64,
        beam: i128,
        position_only: bool,
        max_exact_queries: f64,
    ) -> PyResult<Solutions> {
        let opts = solve_options(solver, beam, position_only, max_exact_queries)?;
        if !(tolerance.is_finite() && tolerance >= 0.0) {
            return Err(PyValueError::new_err(format!("`tolerance` must be finite and ≥ 0, got {tolerance}")));
        }
        let ts = self::targets(py, targets, position_only)?;
        let solved = blocking::run(py, |_| self.plan.solve_path(&ts, &opts, tolerance))?;
        let (s, c): (Vec<_>, Vec<_>) = solved.into_iter().unzip();
        Ok(Solutions::new(s, Some(c), self.plan.chain().len()))
    }

    fn __repr__(&self) -> String {
        format!(
            "IkPlan({:?}: {} modules, angle_weight={}, exact_tail={})",
            self.name,
            self.plan.chain().len(),
            self.plan.angle_weight(),
            self.plan.exact_tail()
        )
    }
}

#[pymethods]
impl Solution {
    /// One state index per module, base first (the state order of `docs/conventions.md`).
    #[getter]
    fn states(&self) -> Vec<usize> {
        self.s.states.clone()
    }

    /// The end frame `(x, y, theta)` the states reach (theta in `[−π, π)`).
    #[getter]
    fn reached(&self) -> (f64, f64, f64) {
        (self.s.reached.x, self.s.reached.y, self.s.reached.theta)
    }

    /// `d = sqrt(position_error² + (ℓ·angle_error)²)`.
    #[getter]
    fn distance(&self) -> f64 {
        self.s.distance
    }

    /// `|p_reached − p_target|`.
    #[getter]
    fn position_error(&self) -> f64 {
        self.s.position_error
    }

    /// `|Δθ|` in radians (0 for position-only queries).
    #[getter]
    fn angle_error(&self) -> f64 {
        self.s.angle_error
    }

    /// True when the target's position lies outside the chain's exact position hull (the
    /// solution is then the nearest reachable frame found).
    #[getter]
    fn outside(&self) -> bool {
        self.s.outside
    }

    fn __repr__(&self) -> String {
        let r = &self.s.reached;
        format!(
            "Solution(states={:?}, reached=({:.6}, {:.6}, {:.6}), distance={:.3e}{})",
            self.s.states,
            r.x,
            r.y,
            r.theta,
            self.s.distance,
            if self.s.outside { ", outside" } else { "" }
        )
    }
}

#[pymethods]
impl Solutions {
    /// States, int64, shape `(n, modules)`.
    #[getter]
    fn states<'py>(slf: Bound<'py, Self>) -> PyResult<Bound<'py, PyArray2<i64>>> {
        view(slf.clone().into_any(), &slf.get().states)
    }

    /// Reached frames `(x, y, theta)`, float64, shape `(n, 3)`.
    #[getter]
    fn reached<'py>(slf: Bound<'py, Self>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        view(slf.clone().into_any(), &slf.get().reached)
    }

    /// `d` per target, shape `(n,)`.
    #[getter]
    fn distance<'py>(slf: Bound<'py, Self>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        view(slf.clone().into_any(), &slf.get().distance)
    }

    /// Position error per target, shape `(n,)`.
    #[getter]
    fn position_error<'py>(slf: Bound<'py, Self>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        view(slf.clone().into_any(), &slf.get().position_error)
    }

    /// Angle error per target (radians), shape `(n,)`.
    #[getter]
    fn angle_error<'py>(slf: Bound<'py, Self>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        view(slf.clone().into_any(), &slf.get().angle_error)
    }

    /// Targets outside the chain's exact position hull, bool, shape `(n,)`.
    #[getter]
    fn outside<'py>(slf: Bound<'py, Self>) -> PyResult<Bound<'py, PyArray1<bool>>> {
        view(slf.clone().into_any(), &slf.get().outside)
    }

    /// `solve_path` only: module states changed from the previous solution, int64, shape
    /// `(n,)` (0 for the first); `None` for `solve_many`.
    #[getter]
    fn changes<'py>(slf: Bound<'py, Self>) -> PyResult<Option<Bound<'py, PyArray1<i64>>>> {
        match &slf.get().changes {
            Some(c) => Ok(Some(view(slf.clone().into_any(), c)?)),
            None => Ok(None),
        }
    }

    fn __len__(&self) -> usize {
        self.solutions.len()
    }

    fn __getitem__(&self, i: isize) -> PyResult<Solution> {
        let n = self.solutions.len() as isize;
        let j = if i < 0 { i + n } else { i };
        if !(0..n).contains(&j) {
            return Err(pyo3::exceptions::PyIndexError::new_err(format!(
                "solution index {i} out of range for {n} solutions"
            )));
        }
        Ok(Solution { s: self.solutions[j as usize].clone() })
    }

    fn __repr__(&self) -> String {
        let max = self.distance.iter().copied().fold(0.0, f64::max);
        format!("Solutions({} targets, max distance {:.3e})", self.solutions.len(), max)
    }
}
