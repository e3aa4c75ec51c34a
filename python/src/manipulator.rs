//! `wsdensity.Manipulator`: a parsed, validated spec.

use crate::errors::IntoPy;
use numpy::PyArray2;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use std::path::{Path, PathBuf};
use wsdensity::Error;
use wsdensity::enumerate::{DEFAULT_MAX_CONFIGURATIONS, check_enumerable};
use wsdensity::grid::Spacing;
use wsdensity::manipulator::{Count, ModuleKind};
use wsdensity::spec::{PAPER_SECTION_4, Spec};

/// A discretely actuated manipulator: a chain of modules (base first) and the bin spacing of
/// its workspace grid, from a spec file (TOML), spec text, or the paper's built-in example.
#[pyclass(frozen, module = "wsdensity")]
pub struct Manipulator {
    /// The spec.
    pub spec: Spec,
    /// Its TOML text (with the grid in force), what `design` edits.
    pub text: String,
    /// Where its `file` keys are resolved.
    pub base_dir: PathBuf,
}

impl Manipulator {
    /// Parses `text` as the library's spec reader does.
    pub fn parse(py: Python<'_>, text: String, source: &str, base_dir: PathBuf) -> PyResult<Manipulator> {
        let spec = Spec::parse(&text, source, &base_dir).py_err(py)?;
        Ok(Manipulator { spec, text, base_dir })
    }
}

/// `text` with its `[grid]` table set to `spacing`.
fn with_spacing(text: &str, spacing: Spacing) -> Result<String, String> {
    let mut table: toml::Table = text.parse().map_err(|e: toml::de::Error| e.to_string())?;
    let mut grid = toml::Table::new();
    grid.insert("dx".into(), spacing.dx.into());
    grid.insert("dy".into(), spacing.dy.into());
    grid.insert("angles".into(), (spacing.angles as i64).into());
    table.insert("grid".into(), grid.into());
    toml::to_string(&table).map_err(|e| e.to_string())
}

/// A configuration count as a Python int when exact, else a float (possibly `inf`).
pub fn count_to_py<'py>(py: Python<'py>, c: Count) -> PyResult<Bound<'py, PyAny>> {
    Ok(match c.exact {
        Some(n) => n.into_pyobject(py)?.into_any(),
        None => c.as_f64().into_pyobject(py)?.into_any(),
    })
}

/// A grid as the `grid` dict of `density.json`.
pub fn grid_dict<'py>(py: Python<'py>, g: &wsdensity::grid::Grid) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("i0", g.i0)?;
    d.set_item("nx", g.nx)?;
    d.set_item("j0", g.j0)?;
    d.set_item("ny", g.ny)?;
    d.set_item("angles", g.spacing.angles)?;
    d.set_item("dx", g.spacing.dx)?;
    d.set_item("dy", g.spacing.dy)?;
    Ok(d)
}

#[pymethods]
impl Manipulator {
    /// Reads and validates a spec file (TOML).
    #[staticmethod]
    fn from_file(py: Python<'_>, path: PathBuf) -> PyResult<Manipulator> {
        // As `Spec::from_file`, keeping the text.
        let text = std::fs::read_to_string(&path).map_err(|e| Error::io(&path, e)).py_err(py)?;
        let base = path.parent().unwrap_or(Path::new(".")).to_path_buf();
        Manipulator::parse(py, text, &path.display().to_string(), base)
    }

    /// Parses spec text (TOML); `source` names it in error messages, `base_dir` resolves the
    /// `file` keys of table modules.
    #[staticmethod]
    #[pyo3(signature = (text, source = "<string>", base_dir = None))]
    fn from_toml(py: Python<'_>, text: &str, source: &str, base_dir: Option<PathBuf>) -> PyResult<Manipulator> {
        let base = base_dir.unwrap_or_else(|| PathBuf::from("."));
        Manipulator::parse(py, text.to_string(), source, base)
    }

    /// The paper's Section 4 manipulator (8 truss modules, 4^24 configurations), the CLI's
    /// default.
    #[staticmethod]
    fn paper() -> Manipulator {
        Manipulator { spec: Spec::paper(), text: PAPER_SECTION_4.to_string(), base_dir: PathBuf::from(".") }
    }

    /// The same manipulator on another bin spacing (`None` keeps a value).
    #[pyo3(signature = (dx = None, dy = None, angles = None))]
    fn with_grid(
        &self,
        py: Python<'_>,
        dx: Option<f64>,
        dy: Option<f64>,
        angles: Option<usize>,
    ) -> PyResult<Manipulator> {
        let s = self.spec.spacing;
        let spacing = Spacing { dx: dx.unwrap_or(s.dx), dy: dy.unwrap_or(s.dy), angles: angles.unwrap_or(s.angles) };
        spacing.validate(&format!("{}: grid", self.spec.source)).py_err(py)?;
        let mut spec = self.spec.clone();
        spec.spacing = spacing;
        let text = if spacing == s {
            self.text.clone()
        } else {
            with_spacing(&self.text, spacing)
                .map_err(|e| pyo3::exceptions::PyValueError::new_err(format!("{}: {e}", self.spec.source)))?
        };
        Ok(Manipulator { spec, text, base_dir: self.base_dir.clone() })
    }

    /// The spec's TOML text (with the grid set by `with_grid`): `Manipulator.from_toml(m.toml)`
    /// is the same manipulator when it has no `file` keys.
    #[getter]
    fn toml(&self) -> &str {
        &self.text
    }

    /// The spec's name.
    #[getter]
    fn name(&self) -> &str {
        &self.spec.name
    }

    /// Where the spec came from (a path, `<string>`, or `<built-in paper-section-4>`).
    #[getter]
    fn source(&self) -> &str {
        &self.spec.source
    }

    /// The number of configurations: an int when exact (below 2^128), else a float.
    #[getter]
    fn configurations<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        count_to_py(py, self.spec.chain.configurations())
    }

    /// `log10` of the configuration count.
    #[getter]
    fn log10_configurations(&self) -> f64 {
        self.spec.chain.configurations().log10()
    }

    /// The bin spacing: `{"dx", "dy", "angles"}`.
    #[getter]
    fn spacing<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        d.set_item("dx", self.spec.spacing.dx)?;
        d.set_item("dy", self.spec.spacing.dy)?;
        d.set_item("angles", self.spec.spacing.angles)?;
        Ok(d)
    }

    /// The chain's modules, base first, one dict per module (a repeated module appears once
    /// per repetition): `name`, `kind` (`truss`, `revolute`, `prismatic`, `table`), `states`
    /// (float64 array of shape `(k, 3)`: one `(x, y, θ)` transform per state) and the kind's
    /// parameters (`width`, `mirrored` for trusses, `length` for revolute links).
    #[getter]
    fn modules<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        let list = PyList::empty(py);
        for m in &self.spec.chain.modules {
            let d = PyDict::new(py);
            d.set_item("name", &m.name)?;
            d.set_item("kind", m.kind.name())?;
            match &m.kind {
                ModuleKind::Truss { width, mirrored } => {
                    d.set_item("width", width)?;
                    d.set_item("mirrored", mirrored)?;
                }
                ModuleKind::Revolute { length } => d.set_item("length", length)?,
                _ => {}
            }
            let rows: Vec<Vec<f64>> = m.states.iter().map(|p| vec![p.x, p.y, p.theta]).collect();
            d.set_item("states", PyArray2::from_vec2(py, &rows).expect("rows of 3"))?;
            list.append(d)?;
        }
        Ok(list)
    }

    /// What `wsdensity info` reports, as a dict: `name`, `source`, `modules` (count),
    /// `configurations`, `log10_configurations`, `grid` (the chain's exact extent, the
    /// `density.json` keys), `bytes_per_array`, `enumerable` (within the default limit) and
    /// `auto_method` (what `workspace(m)` would do within the default 1 s budget) and
    /// `predicted_seconds` (the cost model's prediction for each candidate setting).
    fn info<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let chain = &self.spec.chain;
        let grid = chain.grid(self.spec.spacing).py_err(py)?;
        let d = PyDict::new(py);
        d.set_item("name", &self.spec.name)?;
        d.set_item("source", &self.spec.source)?;
        d.set_item("modules", chain.len())?;
        d.set_item("configurations", count_to_py(py, chain.configurations())?)?;
        d.set_item("log10_configurations", chain.configurations().log10())?;
        d.set_item("grid", grid_dict(py, &grid)?)?;
        d.set_item("bytes_per_array", grid.bytes_f64())?;
        d.set_item("enumerable", check_enumerable(chain, DEFAULT_MAX_CONFIGURATIONS).is_ok())?;
        let ladder = wsdensity::cost::candidates(chain, DEFAULT_MAX_CONFIGURATIONS);
        let threads = wsdensity::cost::default_threads();
        let c = wsdensity::cost::choose_within(
            chain,
            self.spec.spacing,
            &ladder,
            1.0,
            threads,
            &wsdensity::cost::Calibration::MEASURED,
        )
        .py_err(py)?;
        d.set_item("auto_method", c.chosen.method.describe())?;
        let predictions = PyDict::new(py);
        for p in &c.candidates {
            predictions.set_item(p.method.describe(), p.seconds)?;
        }
        d.set_item("predicted_seconds", predictions)?;
        Ok(d)
    }

    fn __repr__(&self) -> String {
        format!(
            "Manipulator({:?}: {} modules, {} configurations)",
            self.spec.name,
            self.spec.chain.len(),
            self.spec.chain.configurations()
        )
    }
}
