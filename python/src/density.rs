//! `wsdensity.Density` and the functions that make one: `workspace`, `enumerate`, `sample`,
//! `load`, `convolve`, `power`.

use crate::array::view;
use crate::blocking;
use crate::errors::IntoPy;
use crate::manipulator::{Manipulator, count_to_py, grid_dict};
use crate::settings;
use numpy::{PyArray1, PyArray2, PyArray3};
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict, PyList};
use std::path::{Path, PathBuf};
use wsdensity::enumerate::DEFAULT_MAX_CONFIGURATIONS;
use wsdensity::histogram::Histogram;
use wsdensity::manipulator::Count;
use wsdensity::output::{
    AtomicFiles, Metadata, prepare_dir, read_histogram, write_density, write_metadata, write_pictures,
};
use wsdensity::workspace::{Limits, Method, kernel_name};

/// The CLI's default `--memory-limit` (MiB).
const DEFAULT_MEMORY_MIB: i128 = 4096;

/// A workspace density on an SE(2) grid with the metadata of its `density.json`.
///
/// `values[i, j, k]` is the density (frames per unit `dx dy dθ`, times `e^log_factor`) in the
/// bin centred at `(x[i], y[j], theta[k])`; the same array the CLI writes to `density.npy`.
#[pyclass(frozen, module = "wsdensity")]
pub struct Density {
    /// The density (its log factor already absorbed where the values stay finite).
    pub hist: Histogram,
    /// What `density.json` records.
    pub meta: Metadata,
}

/// What a computation hands to [`Density::new`] (the CLI's `Outcome`).
pub struct Outcome {
    /// Recorded as `spec`.
    pub name: String,
    /// Configuration count.
    pub count: Count,
    /// Method name.
    pub method: String,
    /// Method settings.
    pub settings: serde_json::Value,
    /// Monte Carlo samples.
    pub samples: Option<u64>,
    /// Expected relative L1 noise (3-D, xy).
    pub noise: Option<(f64, f64)>,
    /// The result's error estimate, if it carries one.
    pub error_estimate: Option<wsdensity::error_estimate::ErrorEstimate>,
    /// Wall-clock seconds.
    pub seconds: f64,
}

impl Density {
    /// A result as the CLI writes it: the log factor absorbed, the metadata filled in.
    pub fn new(mut hist: Histogram, o: Outcome) -> Density {
        hist.absorb_factor();
        let meta = Metadata {
            grid: hist.grid.into(),
            configurations: o.count.exact.map(|n| n.to_string()),
            log10_configurations: o.count.log10(),
            method: o.method,
            settings: o.settings,
            samples: o.samples,
            noise_l1: o.noise.map(|n| n.0),
            noise_l1_xy: o.noise.map(|n| n.1),
            error_estimate: o.error_estimate,
            mass: hist.mass(),
            log_factor: hist.log_factor,
            seconds: o.seconds,
            spec: o.name,
            tool_version: env!("CARGO_PKG_VERSION").to_string(),
        };
        Density { hist, meta }
    }

    /// The configuration count the metadata records.
    fn count(&self) -> Count {
        let exact = self.meta.configurations.as_ref().and_then(|s| s.parse::<u128>().ok());
        Count { exact, ln: self.meta.log10_configurations * std::f64::consts::LN_10 }
    }
}

/// A JSON value as Python objects (dict, list, str, int, float, bool, None).
pub fn json_to_py<'py>(py: Python<'py>, v: &serde_json::Value) -> PyResult<Bound<'py, PyAny>> {
    use serde_json::Value;
    Ok(match v {
        Value::Null => py.None().into_bound(py),
        Value::Bool(b) => b.into_pyobject(py)?.to_owned().into_any(),
        Value::Number(n) => match (n.as_i64(), n.as_u64()) {
            (Some(i), _) => i.into_pyobject(py)?.into_any(),
            (_, Some(u)) => u.into_pyobject(py)?.into_any(),
            _ => n.as_f64().unwrap_or(f64::NAN).into_pyobject(py)?.into_any(),
        },
        Value::String(s) => s.into_pyobject(py)?.into_any(),
        Value::Array(a) => {
            let l = PyList::empty(py);
            for x in a {
                l.append(json_to_py(py, x)?)?;
            }
            l.into_any()
        }
        Value::Object(o) => {
            let d = PyDict::new(py);
            for (k, x) in o {
                d.set_item(k, json_to_py(py, x)?)?;
            }
            d.into_any()
        }
    })
}

/// Writes a result directory as the CLI does (`density.npy`, `density.json`, `xy.png`,
/// `theta.png`), all or nothing; nothing lands when `progress` was cancelled.
pub fn write_result(dir: &Path, d: &Density, progress: &wsdensity::progress::Progress) -> wsdensity::Result<()> {
    prepare_dir(dir)?;
    let mut files = AtomicFiles::new();
    write_density(&mut files, dir, &d.hist)?;
    write_metadata(&mut files, dir, &d.meta)?;
    write_pictures(&mut files, dir, &d.hist, &format!("{} — {}", d.meta.spec, d.meta.method))?;
    if progress.is_cancelled() {
        return Err(wsdensity::Error::Cancelled); // dropping `files` removes the temporaries
    }
    files.commit()
}

/// A PNG of the xy-marginal (the CLI's `xy.png`), rendered in memory.
fn xy_png(d: &Density) -> wsdensity::Result<Vec<u8>> {
    let title = format!("{} — {}: xy-marginal", d.meta.spec, d.meta.method);
    wsdensity::render::xy_heatmap(&d.hist.xy_marginal(), &d.hist.grid, d.hist.log_factor, &title)
}

#[pymethods]
impl Density {
    /// The density values, float64, shape `(nx, ny, nθ)`, C order — `density.npy`. A read-only
    /// view of the result's memory (no copy); `.copy()` it to modify.
    #[getter]
    fn values<'py>(slf: Bound<'py, Self>) -> PyResult<Bound<'py, PyArray3<f64>>> {
        let owner = slf.clone().into_any();
        view(owner, &slf.get().hist.values)
    }

    /// The x bin centres, length `nx`: `(i0 + i)·dx`.
    #[getter]
    fn x<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        let g = &self.hist.grid;
        PyArray1::from_vec(py, (0..g.nx).map(|i| g.x_centre(i)).collect())
    }

    /// The y bin centres, length `ny`: `(j0 + j)·dy`.
    #[getter]
    fn y<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        let g = &self.hist.grid;
        PyArray1::from_vec(py, (0..g.ny).map(|j| g.y_centre(j)).collect())
    }

    /// The angle bin centres, length `nθ`: `k·2π/nθ` wrapped to `[−π, π)` (so not sorted:
    /// bin 0 is θ = 0).
    #[getter]
    fn theta<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        let g = &self.hist.grid;
        PyArray1::from_vec(py, (0..g.n_theta()).map(|k| g.theta_centre(k)).collect())
    }

    /// The grid, as `density.json`'s `grid`: `i0, nx, j0, ny, angles, dx, dy`.
    #[getter]
    fn grid<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        grid_dict(py, &self.hist.grid)
    }

    /// Everything `density.json` holds, as a dict with the same keys.
    #[getter]
    fn metadata<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        json_to_py(py, &serde_json::to_value(&self.meta).expect("metadata serialises"))
    }

    /// The result's estimated error, as `density.json`'s `error_estimate`: a dict with `xy`
    /// and `3d` (relative L1 fractions), `how` and `seconds`; zeros with `how = "exact"` for
    /// enumeration; `None` for results that carry none (products, evaluated series).
    #[getter]
    fn error_estimate<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        json_to_py(py, &serde_json::to_value(&self.meta.error_estimate).expect("estimate serialises"))
    }

    /// `∫ ρ dμ`: the configuration count for an exact result (may be `inf` past 1.8e308).
    #[getter]
    fn mass(&self) -> f64 {
        self.hist.mass()
    }

    /// Natural log of the factor multiplying `values` (0 unless the density overflows f64).
    #[getter]
    fn log_factor(&self) -> f64 {
        self.hist.log_factor
    }

    /// The method that computed it (`density.json`'s `method`).
    #[getter]
    fn method(&self) -> &str {
        &self.meta.method
    }

    /// The configuration count recorded (an int when exact, else a float).
    #[getter]
    fn configurations<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        count_to_py(py, self.count())
    }

    /// The xy-marginal `∫ values dθ`, shape `(nx, ny)` (times `e^log_factor` for the density).
    fn xy_marginal<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        PyArray2::from_owned_array(py, self.hist.xy_marginal())
    }

    /// The θ-marginal `∫∫ values dx dy`, length `nθ`.
    fn theta_marginal<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_owned_array(py, self.hist.theta_marginal())
    }

    /// Relative L1 distance `Σ|self − ref| / Σ|ref|` over the union of both grids (3-D), as
    /// `wsdensity diff`; `xy=True` compares the xy-marginals.
    ///
    /// Raises `ValueError` when the spacings differ.
    #[pyo3(signature = (reference, xy = false))]
    fn relative_l1(&self, py: Python<'_>, reference: &Density, xy: bool) -> PyResult<f64> {
        wsdensity::convolution::check_compatible(&self.hist.grid, &reference.hist.grid).py_err(py)?;
        Ok(if xy { self.hist.relative_l1_xy(&reference.hist) } else { self.hist.relative_l1(&reference.hist) })
    }

    /// Writes the CLI's result files into `dir` (created if missing): `density.npy`,
    /// `density.json`, `xy.png`, `theta.png` — all or nothing (also when interrupted).
    fn save(&self, py: Python<'_>, dir: PathBuf) -> PyResult<()> {
        blocking::run(py, |p| write_result(&dir, self, p))
    }

    /// The xy-marginal as PNG bytes (what Jupyter displays for a `Density`).
    fn _repr_png_<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyBytes>> {
        let bytes = blocking::run(py, |_| xy_png(self))?;
        Ok(PyBytes::new(py, &bytes))
    }

    fn __repr__(&self) -> String {
        let g = &self.hist.grid;
        format!(
            "Density({:?}, method={:?}, grid {}×{}×{}, mass {:.6e})",
            self.meta.spec,
            self.meta.method,
            g.nx,
            g.ny,
            g.n_theta(),
            self.hist.mass()
        )
    }
}

fn limits(max_configurations: f64, memory_limit: i128) -> PyResult<Limits<'static>> {
    Ok(Limits {
        max_configurations: settings::max_configurations(max_configurations)?,
        memory_limit: settings::memory_limit(memory_limit)?,
        progress: None,
        estimate_error: true,
    })
}

/// Runs the library's workspace pipeline as the CLI's `run_method` does.
fn run_method(py: Python<'_>, m: &Manipulator, method: Method, limits: Limits<'static>) -> PyResult<Density> {
    let spec = &m.spec;
    let ws = blocking::run(py, |p| {
        wsdensity::workspace::workspace(&spec.chain, spec.spacing, method, &Limits { progress: Some(p), ..limits })
    })?;
    let o = Outcome {
        name: spec.name.clone(),
        count: spec.chain.configurations(),
        method: ws.method.name().to_string(),
        settings: ws.settings(), // the library's record, as the CLI writes it
        samples: match ws.method {
            Method::Sample { samples, .. } => Some(samples),
            _ => None,
        },
        noise: ws.noise,
        error_estimate: ws.error_estimate,
        seconds: ws.seconds,
    };
    Ok(Density::new(ws.histogram, o))
}

/// The workspace density of `m` by `method` (`"auto"`, `"enumerate"`, `"sample"`,
/// `"discrete"`, `"hermite"`); the settings are the CLI's `workspace` flags with their
/// defaults (`time_budget` picks the setting for `"auto"` and for `"discrete"` without
/// `refine`/`refine_theta`, as `--time-budget` does). Releases the GIL; Ctrl-C interrupts it.
#[pyfunction]
#[pyo3(signature = (
    m, method = "auto", *, samples = 100_000_000, seed = 1, segment = None, refine = None,
    refine_theta = None, time_budget = 1.0, kernel = "moment-corrected", order = 60, scale = None, truncate = None,
    truncation = "project", exact_frames = false, max_configurations = DEFAULT_MAX_CONFIGURATIONS,
    memory_limit = DEFAULT_MEMORY_MIB
))]
#[allow(clippy::too_many_arguments)]
pub fn workspace(
    py: Python<'_>,
    m: &Manipulator,
    method: &str,
    samples: i128,
    seed: i128,
    segment: Option<i128>,
    refine: Option<i128>,
    refine_theta: Option<i128>,
    time_budget: f64,
    kernel: &str,
    order: i128,
    scale: Option<&Bound<'_, PyAny>>,
    truncate: Option<i128>,
    truncation: &str,
    exact_frames: bool,
    max_configurations: f64,
    memory_limit: i128,
) -> PyResult<Density> {
    let segment = segment.map(|s| settings::count("segment", s, 1).map(|s| s as usize)).transpose()?;
    let chain = &m.spec.chain;
    let within = |ladder: Vec<Method>| -> PyResult<Method> {
        let threads = wsdensity::cost::default_threads();
        let cal = wsdensity::cost::Calibration::MEASURED;
        wsdensity::cost::choose_within(chain, m.spec.spacing, &ladder, time_budget, threads, &cal)
            .map(|c| c.chosen.method)
            .py_err(py)
    };
    let method = match method {
        "auto" => within(wsdensity::cost::candidates(chain, max_configurations))?,
        "discrete" if refine.is_none() && refine_theta.is_none() => {
            within(wsdensity::cost::discrete_ladder(chain, segment, settings::kernel(kernel)?))?
        }
        "enumerate" => Method::Enumerate,
        "sample" => {
            Method::Sample { samples: settings::count("samples", samples, 1)?, seed: settings::count("seed", seed, 0)? }
        }
        "discrete" => Method::Discrete {
            segment,
            refine: settings::count("refine", refine.unwrap_or(1), 1)? as usize,
            refine_theta: refine_theta
                .map(|r| settings::count("refine_theta", r, 1).map(|r| r as usize))
                .transpose()?,
            kernel: settings::kernel(kernel)?,
        },
        "hermite" => Method::Hermite {
            segment,
            order: settings::count("order", order, 1)? as usize,
            scale: match scale {
                Some(s) => settings::scale(s)?,
                None => wsdensity::hermite::Scale::Auto,
            },
            truncate: truncate.map(|t| settings::count("truncate", t, 1)).transpose()?.map(|t| t as usize),
            truncation: settings::truncation(truncation)?,
            exact_frames,
        },
        other => {
            return Err(pyo3::exceptions::PyValueError::new_err(format!(
                "`method` must be one of \"auto\", \"enumerate\", \"sample\", \"discrete\", \"hermite\", got {other:?}"
            )));
        }
    };
    run_method(py, m, method, limits(max_configurations, memory_limit)?)
}

/// The exact histogram of every configuration of `m` (the CLI's `enumerate`). Refuses chains
/// past `max_configurations` (`ValueError`) and grids past `memory_limit` MiB (`MemoryError`).
#[pyfunction]
#[pyo3(signature = (m, *, max_configurations = DEFAULT_MAX_CONFIGURATIONS, memory_limit = DEFAULT_MEMORY_MIB))]
pub fn enumerate(py: Python<'_>, m: &Manipulator, max_configurations: f64, memory_limit: i128) -> PyResult<Density> {
    run_method(py, m, Method::Enumerate, limits(max_configurations, memory_limit)?)
}

/// A Monte Carlo histogram of `samples` seeded random configurations, scaled to the
/// configuration count (the CLI's `sample`); `metadata["noise_l1"]` is its expected error.
#[pyfunction]
#[pyo3(signature = (m, samples = 100_000_000, seed = 1, *, memory_limit = DEFAULT_MEMORY_MIB))]
pub fn sample(py: Python<'_>, m: &Manipulator, samples: i128, seed: i128, memory_limit: i128) -> PyResult<Density> {
    let method =
        Method::Sample { samples: settings::count("samples", samples, 1)?, seed: settings::count("seed", seed, 0)? };
    run_method(py, m, method, limits(DEFAULT_MAX_CONFIGURATIONS, memory_limit)?)
}

/// Reads a result directory (or its `density.json` / `density.npy`) written by the CLI or
/// `Density.save`.
#[pyfunction]
pub fn load(py: Python<'_>, path: PathBuf) -> PyResult<Density> {
    let (hist, meta) = blocking::run(py, |_| read_histogram(&path))?;
    Ok(Density { hist, meta })
}

fn product_options(kernel: &str, memory_limit: i128) -> PyResult<wsdensity::convolution::Options> {
    Ok(wsdensity::convolution::Options {
        kernel: settings::kernel(kernel)?,
        memory_limit: settings::memory_limit(memory_limit)?,
        threads: 0,
    })
}

/// Discrete SE(2) convolution `a * b` of two densities on the same spacing, `a` on the base
/// side (the CLI's `convolve` of two result directories).
#[pyfunction]
#[pyo3(signature = (a, b, *, kernel = "bilinear", memory_limit = DEFAULT_MEMORY_MIB))]
pub fn convolve(py: Python<'_>, a: &Density, b: &Density, kernel: &str, memory_limit: i128) -> PyResult<Density> {
    let opts = product_options(kernel, memory_limit)?;
    let start = std::time::Instant::now();
    let h = blocking::run(py, |_| wsdensity::convolution::convolve(&a.hist, &b.hist, &opts))?;
    let o = Outcome {
        name: format!("({}) * ({})", a.meta.spec, b.meta.spec),
        count: a.count().times(&b.count()),
        method: "discrete-convolve".into(),
        settings: serde_json::json!({ "kernel": kernel_name(opts.kernel) }),
        samples: None,
        noise: None,
        error_estimate: None,
        seconds: start.elapsed().as_secs_f64(),
    };
    Ok(Density::new(h, o))
}

/// `a * a * … * a` (`times` copies) by binary powers (the CLI's `power` of a result directory).
#[pyfunction]
#[pyo3(signature = (a, times, *, kernel = "bilinear", memory_limit = DEFAULT_MEMORY_MIB))]
pub fn power(py: Python<'_>, a: &Density, times: i128, kernel: &str, memory_limit: i128) -> PyResult<Density> {
    let times = settings::count("times", times, 1)? as usize;
    let opts = product_options(kernel, memory_limit)?;
    let start = std::time::Instant::now();
    let h = blocking::run(py, |_| wsdensity::convolution::power(&a.hist, times, &opts))?;
    let o = Outcome {
        name: format!("({})^{}", a.meta.spec, times),
        count: a.count().pow(times),
        method: "discrete-power".into(),
        settings: serde_json::json!({ "kernel": kernel_name(opts.kernel), "times": times }),
        samples: None,
        noise: None,
        error_estimate: None,
        seconds: start.elapsed().as_secs_f64(),
    };
    Ok(Density::new(h, o))
}
