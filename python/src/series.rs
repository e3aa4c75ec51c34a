//! `wsdensity.Series` (Hermite–Fourier series) and `wsdensity.fit`.

use crate::blocking;
use crate::density::{Density, Outcome, json_to_py};
use crate::manipulator::Manipulator;
use crate::settings;
use numpy::PyArray3;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use serde_json::{Value, json};
use std::path::PathBuf;
use wsdensity::enumerate::DEFAULT_MAX_CONFIGURATIONS;
use wsdensity::enumerate::EnumerateOptions;
use wsdensity::grid::{Bounds, Grid, Spacing};
use wsdensity::hermite::{Sizes, fit_chain, read_series_file, resolve_scale, write_series};
use wsdensity::manipulator::Count;

/// A Hermite–Fourier series on SE(2):
/// `ρ = e^log_factor Σ h_i(x/L) h_j(y/L) [a_ijk cos kθ + b_ijk sin kθ]`, with the provenance
/// its series file records.
#[pyclass(frozen, module = "wsdensity")]
pub struct Series {
    series: wsdensity::hermite::Series,
    provenance: Value,
}

/// The configuration count a provenance records, if any (as the CLI reads it).
fn count_of(prov: &Value) -> Option<Count> {
    let log10 = prov.get("log10_configurations")?.as_f64()?;
    let exact = prov.get("configurations").and_then(|c| c.as_str()).and_then(|s| s.parse::<u128>().ok());
    Some(Count { exact, ln: log10 * std::f64::consts::LN_10 })
}

fn count_json(c: Option<Count>) -> (Value, Value) {
    match c {
        Some(c) => (json!(c.exact.map(|n| n.to_string())), json!(c.log10())),
        None => (Value::Null, Value::Null),
    }
}

fn spec_of(prov: &Value) -> &str {
    prov.get("spec").and_then(|s| s.as_str()).unwrap_or("?")
}

fn cut(truncate: Option<i128>) -> PyResult<Option<Sizes>> {
    truncate.map(|n| Ok(Sizes::cube(settings::count("truncate", n, 1)? as usize))).transpose()
}

/// The CLI's default evaluation grid: centred on the origin, `(sqrt(2N + 1) + 3)·L` each side.
fn default_grid(series: &wsdensity::hermite::Series, dx: f64, angles: usize) -> wsdensity::Result<Grid> {
    let spacing = Spacing { dx, dy: dx, angles };
    spacing.validate("evaluate")?;
    let n = series.sizes().nx.max(series.sizes().ny) as f64;
    let half = ((2.0 * n + 1.0).sqrt() + 3.0) * series.scale();
    let b = Bounds { x_min: -half, x_max: half, y_min: -half, y_max: half };
    Grid::covering(spacing, &b, 0)
}

#[pymethods]
impl Series {
    /// The cosine coefficients `a[i, j, k]`, float64, read-only view (no copy).
    #[getter]
    fn a<'py>(slf: Bound<'py, Self>) -> PyResult<Bound<'py, PyArray3<f64>>> {
        coefficients(slf, true)
    }

    /// The sine coefficients `b[i, j, k]` (`b[:, :, 0] == 0`), float64, read-only view.
    #[getter]
    fn b<'py>(slf: Bound<'py, Self>) -> PyResult<Bound<'py, PyArray3<f64>>> {
        coefficients(slf, false)
    }

    /// The scale `L`.
    #[getter]
    fn scale(&self) -> f64 {
        self.series.scale()
    }

    /// The log factor multiplying the coefficients.
    #[getter]
    fn log_factor(&self) -> f64 {
        self.series.log_factor()
    }

    /// Terms per axis `(nx, ny, nk)`.
    #[getter]
    fn sizes(&self) -> (usize, usize, usize) {
        self.series.sizes().shape()
    }

    /// `∫ ρ dμ` (may be `inf` for astronomically long chains; see `log_mass`).
    #[getter]
    fn mass(&self) -> f64 {
        self.series.mass()
    }

    /// `ln ∫ ρ dμ`.
    #[getter]
    fn log_mass(&self) -> f64 {
        self.series.log_mass()
    }

    /// The provenance recorded in the series file (a dict).
    #[getter]
    fn provenance<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        json_to_py(py, &self.provenance)
    }

    /// The density `ρ(x, y, θ)` at one point.
    fn value(&self, x: f64, y: f64, theta: f64) -> f64 {
        self.series.value(x, y, theta)
    }

    /// The closed-form convolution `self * other` (`self` on the base side), truncated to
    /// `truncate` terms per axis when given (the CLI's `convolve` of two series files).
    #[pyo3(signature = (other, truncate = None))]
    fn convolve(&self, py: Python<'_>, other: &Series, truncate: Option<i128>) -> PyResult<Series> {
        let cut = cut(truncate)?;
        let start = std::time::Instant::now();
        let c = blocking::run(py, |_| {
            let c = wsdensity::hermite::convolve(&self.series, &other.series);
            Ok(match cut {
                Some(s) => c.truncate(s),
                None => c,
            })
        })?;
        let count = count_of(&self.provenance).zip(count_of(&other.provenance)).map(|(x, y)| x.times(&y));
        let (cc, l10) = count_json(count);
        let provenance = json!({
            "operation": "convolve", "truncate": truncate.map(|t| t as u64),
            "spec": format!("({}) * ({})", spec_of(&self.provenance), spec_of(&other.provenance)),
            "configurations": cc, "log10_configurations": l10, "seconds": start.elapsed().as_secs_f64(),
            "tool_version": env!("CARGO_PKG_VERSION"),
        });
        Ok(Series { series: c, provenance })
    }

    /// `self * self * … * self` (`b` copies) by binary powers, each product truncated to
    /// `truncate` terms per axis when given (the CLI's `power` of a series file).
    #[pyo3(signature = (b, truncate = None))]
    fn power(&self, py: Python<'_>, b: i128, truncate: Option<i128>) -> PyResult<Series> {
        let times = settings::count("b", b, 1)?;
        let cut = cut(truncate)?;
        let start = std::time::Instant::now();
        let c = blocking::run(py, |_| wsdensity::hermite::power(&self.series, times, cut))?;
        let (cc, l10) = count_json(count_of(&self.provenance).map(|x| x.pow(times as usize)));
        let provenance = json!({
            "operation": "power", "times": times, "truncate": truncate.map(|t| t as u64),
            "spec": format!("({})^{}", spec_of(&self.provenance), times),
            "configurations": cc, "log10_configurations": l10, "seconds": start.elapsed().as_secs_f64(),
            "tool_version": env!("CARGO_PKG_VERSION"),
        });
        Ok(Series { series: c, provenance })
    }

    /// Bin averages of the series on the grid of `like` (a `Density`), or on the CLI's default
    /// grid of spacing `dx` and `angles` bins centred on the origin (the CLI's `evaluate`).
    #[pyo3(signature = (like = None, *, dx = 0.05, angles = 50, memory_limit = 4096))]
    fn evaluate(
        &self,
        py: Python<'_>,
        like: Option<&Density>,
        dx: f64,
        angles: i128,
        memory_limit: i128,
    ) -> PyResult<Density> {
        let angles = settings::count("angles", angles, 1)? as usize;
        let limit = settings::memory_limit(memory_limit)?;
        let start = std::time::Instant::now();
        let hist = blocking::run(py, |_| {
            let grid = match like {
                Some(d) => d.hist.grid,
                None => default_grid(&self.series, dx, angles)?,
            };
            grid.check_memory(2, limit, "series evaluation")?;
            Ok(self.series.bin_averages(&grid))
        })?;
        let count = count_of(&self.provenance).unwrap_or(Count { exact: None, ln: self.series.log_mass() });
        let name = self.provenance.get("spec").and_then(|s| s.as_str()).unwrap_or("series").to_string();
        let o = Outcome {
            name,
            count,
            method: "hermite-evaluate".into(),
            settings: json!({ "provenance": self.provenance }),
            samples: None,
            noise: None,
            error_estimate: None,
            seconds: start.elapsed().as_secs_f64(),
        };
        Ok(Density::new(hist, o))
    }

    /// Writes the series file (JSON, the CLI's format) atomically.
    fn save(&self, py: Python<'_>, path: PathBuf) -> PyResult<()> {
        blocking::run(py, |p| {
            if p.is_cancelled() {
                return Err(wsdensity::Error::Cancelled);
            }
            write_series(&path, &self.series, &self.provenance)
        })
    }

    /// Reads and validates a series file written by the CLI or `Series.save`.
    #[staticmethod]
    fn load(py: Python<'_>, path: PathBuf) -> PyResult<Series> {
        let f = blocking::run(py, |_| read_series_file(&path))?;
        Ok(Series { series: f.series, provenance: f.provenance })
    }

    fn __repr__(&self) -> String {
        let s = self.series.sizes();
        format!(
            "Series({}×{}×{} terms, L = {}, mass {:.6e})",
            s.nx,
            s.ny,
            s.nk,
            self.series.scale(),
            self.series.mass()
        )
    }
}

fn coefficients<'py>(slf: Bound<'py, Series>, cosine: bool) -> PyResult<Bound<'py, PyArray3<f64>>> {
    let py = slf.py();
    let s = &slf.get().series;
    let array = if cosine { s.a() } else { s.b() };
    // SAFETY: the coefficients live inside the frozen `Series`, are never modified after
    // construction, and the view holds a reference to it.
    let arr = unsafe { PyArray3::borrow_from_array(array, slf.clone().into_any()) };
    let kw = PyDict::new(py);
    kw.set_item("write", false)?;
    arr.call_method("setflags", (), Some(&kw))?;
    Ok(arr)
}

/// The exact Hermite–Fourier fit of every end frame of `m` with `order` terms per axis at
/// `scale` (a length or `"auto"`; the CLI's `fit`). Releases the GIL; Ctrl-C interrupts it.
#[pyfunction]
#[pyo3(signature = (m, order = 10, scale = None, *, max_configurations = DEFAULT_MAX_CONFIGURATIONS))]
pub fn fit(
    py: Python<'_>,
    m: &Manipulator,
    order: i128,
    scale: Option<&Bound<'_, PyAny>>,
    max_configurations: f64,
) -> PyResult<Series> {
    let order = settings::count("order", order, 1)? as usize;
    let scale = match scale {
        Some(s) => settings::scale(s)?,
        None => wsdensity::hermite::Scale::Auto,
    };
    let max_configurations = settings::max_configurations(max_configurations)?;
    let sizes = Sizes::cube(order);
    let spec = &m.spec;
    let start = std::time::Instant::now();
    let (series, l) = blocking::run(py, |p| {
        sizes.validate("order")?;
        let l = resolve_scale(scale, sizes, || spec.chain.moments(), "scale")?;
        let opts = EnumerateOptions { max_configurations, progress: Some(p), ..EnumerateOptions::default() };
        let s = fit_chain(&spec.chain, sizes, scale, &opts)?;
        if p.is_cancelled() {
            return Err(wsdensity::Error::Cancelled);
        }
        Ok((s, l))
    })?;
    let count = spec.chain.configurations();
    let (c, l10) = count_json(Some(count));
    let provenance = json!({
        "operation": "fit-frames", "spec": spec.name, "order": order, "scale": l,
        "configurations": c, "log10_configurations": l10, "seconds": start.elapsed().as_secs_f64(),
        "tool_version": env!("CARGO_PKG_VERSION"),
    });
    Ok(Series { series, provenance })
}
