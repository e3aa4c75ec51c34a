//! `wsdensity.design` and `wsdensity.Design`: module parameters for a prescribed density
//! (library: `wsdensity::design`).

use crate::blocking;
use crate::density::{Density, Outcome, json_to_py};
use crate::manipulator::Manipulator;
use crate::settings;
use numpy::{PyArray2, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList, PyString};
use std::path::PathBuf;
use wsdensity::design::{self as lib, Aggregate, Objective, Options, Problem, Region, RegionBox, Vary};
use wsdensity::enumerate::DEFAULT_MAX_CONFIGURATIONS;
use wsdensity::se2::Pose;
use wsdensity::workspace::Limits;

/// The CLI's default `--memory-limit` (MiB).
const DEFAULT_MEMORY_MIB: i128 = 4096;

/// The result of `wsdensity.design`: the parameters, the start and best designs at the final
/// (the `workspace` default) settings, and every evaluation of the search.
#[pyclass(frozen, module = "wsdensity", name = "Design")]
pub struct Design {
    d: lib::Design,
    objective: Objective,
    source: String,
}

fn repr(v: &Bound<'_, PyAny>) -> String {
    v.repr().map_or_else(|_| "?".into(), |r| r.to_string())
}

/// `vary=`: a dict `{path: (lo, hi)}`, or a list of `"PATH=LO..HI"` strings (the CLI's
/// `--vary`) or `(path, lo, hi)` tuples; parsed by the library's `Vary::parse` either way.
fn vary_list(vary: &Bound<'_, PyAny>) -> PyResult<Vec<Vary>> {
    let bad = || {
        PyValueError::new_err(format!(
            "`vary` must be a dict {{\"module.field\": (lo, hi)}} or a list of \"module.field=lo..hi\" strings, got {}",
            repr(vary)
        ))
    };
    let texts: Vec<String> = if let Ok(d) = vary.cast::<PyDict>() {
        d.iter()
            .map(|(k, v)| {
                let path: String = k.extract().map_err(|_| bad())?;
                let (lo, hi): (f64, f64) = v.extract().map_err(|_| {
                    PyValueError::new_err(format!(
                        "`vary[{path:?}]` must be a pair (lo, hi) of numbers, got {}",
                        repr(&v)
                    ))
                })?;
                Ok(Vary::new(path, lo, hi).to_string())
            })
            .collect::<PyResult<_>>()?
    } else if vary.is_instance_of::<PyString>() {
        vec![vary.extract()?]
    } else {
        let items: Vec<Bound<'_, PyAny>> = vary.extract().map_err(|_| bad())?;
        items
            .iter()
            .map(|it| {
                if let Ok(s) = it.extract::<String>() {
                    Ok(s)
                } else if let Ok((p, lo, hi)) = it.extract::<(String, f64, f64)>() {
                    Ok(Vary::new(p, lo, hi).to_string())
                } else {
                    Err(bad())
                }
            })
            .collect::<PyResult<_>>()?
    };
    // f64 Display round-trips exactly, so formatted bounds parse back to the same values.
    texts.iter().map(|t| Vary::parse(t).map_err(|e| PyValueError::new_err(e.to_string()))).collect()
}

/// `regions=`: boxes as `"X0..X1,Y0..Y1[,T0..T1]"` strings (the CLI's `--region`) or tuples
/// `((x0, x1), (y0, y1)[, (t0, t1)])`.
fn region_boxes(regions: &Bound<'_, PyAny>) -> PyResult<Vec<RegionBox>> {
    let items: Vec<Bound<'_, PyAny>> = if regions.is_instance_of::<PyString>() {
        vec![regions.clone()]
    } else {
        regions
            .extract()
            .map_err(|_| PyValueError::new_err(format!("`regions` must be a list of boxes, got {}", repr(regions))))?
    };
    items
        .iter()
        .map(|it| {
            let text = if let Ok(s) = it.extract::<String>() {
                s
            } else if let Ok(parts) = it.extract::<Vec<(f64, f64)>>() {
                parts.iter().map(|(a, b)| format!("{a}..{b}")).collect::<Vec<_>>().join(",")
            } else {
                return Err(PyValueError::new_err(format!(
                    "a region box must be \"X0..X1,Y0..Y1[,T0..T1]\" or ((x0, x1), (y0, y1)[, (t0, t1)]), got {}",
                    repr(it)
                )));
            };
            RegionBox::parse(&text).map_err(|e| PyValueError::new_err(e.to_string()))
        })
        .collect()
}

/// `frames=`: a CSV file (the CLI's `--frames`) or an `(n, 3)` array of `(x, y, theta)`.
fn add_frames(py: Python<'_>, region: &mut Region, frames: &Bound<'_, PyAny>) -> PyResult<()> {
    if let Ok(path) = frames.extract::<PathBuf>() {
        return blocking::run(py, |_| region.add_frames_csv(&path));
    }
    let np = py.import("numpy")?;
    let arr = np
        .call_method1("asarray", (frames, "float64"))
        .ok()
        .and_then(|a| a.cast_into::<PyArray2<f64>>().ok())
        .filter(|a| a.shape()[1] == 3)
        .ok_or_else(|| {
            PyValueError::new_err(format!(
                "`frames` must be a CSV path or an (n, 3) array of frames (x, y, theta), got {}",
                repr(frames)
            ))
        })?;
    let a = arr.readonly();
    for (i, r) in a.as_array().rows().into_iter().enumerate() {
        if !r.iter().all(|v| v.is_finite()) {
            return Err(PyValueError::new_err(format!("`frames` row {i}: must be finite, got {r}")));
        }
        region.frames.push(Pose::new(r[0], r[1], r[2]));
    }
    Ok(())
}

/// The objective from the keyword arguments, refusing mixed ones as the CLI does.
#[allow(clippy::too_many_arguments)]
fn objective(
    py: Python<'_>,
    kind: &str,
    target: Option<&Bound<'_, PyAny>>,
    absolute: bool,
    regions: Option<&Bound<'_, PyAny>>,
    frames: Option<&Bound<'_, PyAny>>,
    aggregate: &str,
    require_reach: bool,
) -> PyResult<Objective> {
    let err = |m: &str| Err(PyValueError::new_err(m.to_string()));
    match kind {
        "match" => {
            if regions.is_some() || frames.is_some() || require_reach {
                return err("`regions`, `frames` and `require_reach` belong to objective=\"region\", not \"match\"");
            }
            let Some(t) = target else {
                return err(
                    "objective=\"match\" needs `target`: a Density or a result directory (density.npy + density.json)",
                );
            };
            if let Ok(d) = t.cast::<Density>() {
                let d = d.get();
                let source = format!("<Density {:?} — {}>", d.meta.spec, d.meta.method);
                let hist = d.hist.clone();
                return blocking::run(py, |_| Objective::match_histogram(hist, absolute, source));
            }
            let dir: PathBuf = t.extract().map_err(|_| {
                PyValueError::new_err(format!("`target` must be a Density or a result directory, got {}", repr(t)))
            })?;
            blocking::run(py, |_| Objective::match_dir(&dir, absolute))
        }
        "region" => {
            if target.is_some() || absolute {
                return err("`target` and `absolute` belong to objective=\"match\", not \"region\"");
            }
            if regions.is_none() && frames.is_none() {
                return err("objective=\"region\" needs `regions` (boxes X0..X1,Y0..Y1[,T0..T1]) or `frames`");
            }
            let mut region =
                Region { boxes: regions.map(region_boxes).transpose()?.unwrap_or_default(), frames: vec![] };
            if let Some(f) = frames {
                add_frames(py, &mut region, f)?;
            }
            let aggregate = match aggregate {
                "min" => Aggregate::Min,
                "mean" => Aggregate::Mean,
                other => {
                    return Err(PyValueError::new_err(format!(
                        "`aggregate` must be \"min\" or \"mean\", got {other:?}"
                    )));
                }
            };
            Ok(Objective::Region { region, aggregate, require_reach })
        }
        other => Err(PyValueError::new_err(format!("`objective` must be \"match\" or \"region\", got {other:?}"))),
    }
}

/// Searches module parameters of `m` for a prescribed density (the CLI's `design`):
/// `vary` names the fields that may change with their bounds, `objective="match"` minimises
/// the relative L1 distance to `target` (a `Density` or a result directory; unit-mass shapes
/// unless `absolute`), `objective="region"` maximises the `aggregate` ("min" or "mean") density
/// over `regions` boxes and/or `frames`. CMA-ES with restarts, at most `evaluations` density
/// evaluations or `time_limit` seconds; the start and best designs are re-evaluated at the
/// `workspace` default settings. Releases the GIL; Ctrl-C interrupts it.
#[pyfunction]
#[pyo3(signature = (
    m, vary, objective = "match", *, target = None, absolute = false, regions = None, frames = None,
    aggregate = "min", require_reach = false, evaluations = 300, time_limit = None, seed = 1,
    sigma = 0.25, max_configurations = DEFAULT_MAX_CONFIGURATIONS, memory_limit = DEFAULT_MEMORY_MIB
))]
#[allow(clippy::too_many_arguments)]
pub fn design(
    py: Python<'_>,
    m: &Manipulator,
    vary: &Bound<'_, PyAny>,
    objective: &str,
    target: Option<&Bound<'_, PyAny>>,
    absolute: bool,
    regions: Option<&Bound<'_, PyAny>>,
    frames: Option<&Bound<'_, PyAny>>,
    aggregate: &str,
    require_reach: bool,
    evaluations: i128,
    time_limit: Option<f64>,
    seed: i128,
    sigma: f64,
    max_configurations: f64,
    memory_limit: i128,
) -> PyResult<Design> {
    let vary = vary_list(vary)?;
    let objective = self::objective(py, objective, target, absolute, regions, frames, aggregate, require_reach)?;
    let evaluations = settings::count("evaluations", evaluations, 1)? as usize;
    let seed = settings::count("seed", seed, 0)?;
    let max_configurations = settings::max_configurations(max_configurations)?;
    let memory_limit = settings::memory_limit(memory_limit)?;
    let source = m.spec.source.clone();
    let (text, base) = (&m.text, &m.base_dir);
    let obj = &objective;
    let d = blocking::run(py, |p| {
        let problem = Problem::new(text, &source, base, &vary)?;
        let opts = Options {
            evaluations,
            time_limit,
            seed,
            sigma,
            limits: Limits { max_configurations, memory_limit, progress: Some(p), estimate_error: true },
            ..Options::default()
        };
        let d = lib::design(&problem, obj, &opts)?;
        if p.is_cancelled() {
            return Err(wsdensity::Error::Cancelled);
        }
        Ok(d)
    })?;
    Ok(Design { d, objective, source })
}

impl Design {
    fn density_of(e: &lib::Evaluated) -> Density {
        let ws = &e.workspace;
        let o = Outcome {
            name: e.spec.name.clone(),
            count: e.spec.chain.configurations(),
            method: ws.method.name().to_string(),
            settings: ws.settings(),
            samples: None,
            noise: ws.noise,
            error_estimate: ws.error_estimate.clone(),
            seconds: ws.seconds,
        };
        Density::new(ws.histogram.clone(), o)
    }

    fn manipulator_of(&self, py: Python<'_>, e: &lib::Evaluated) -> PyResult<Manipulator> {
        let text = toml::to_string(&e.table).expect("a TOML table serialises");
        Manipulator::parse(py, text, &self.source, PathBuf::from("."))
    }
}

#[pymethods]
impl Design {
    /// The varied parameters, in the order given: dicts with `path`, `lo`, `hi`, `integer`,
    /// `domain`, `start`, `best` (as `design.json`'s `parameters`).
    #[getter]
    fn parameters<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        json_to_py(py, &lib::design_json(&self.d, &self.objective, &self.source)["parameters"])
    }

    /// The best parameter values found (in the order of `parameters`).
    #[getter]
    fn best_values(&self) -> Vec<f64> {
        self.d.best.values.clone()
    }

    /// The start values (the spec's own).
    #[getter]
    fn start_values(&self) -> Vec<f64> {
        self.d.start.values.clone()
    }

    /// The objective's figure for the best design at the final settings: the relative L1
    /// distance (match) or the aggregate density (region).
    #[getter]
    fn best_objective(&self) -> f64 {
        self.d.best.score.value
    }

    /// The objective's figure for the start design at the final settings.
    #[getter]
    fn start_objective(&self) -> f64 {
        self.d.start.score.value
    }

    /// True when a higher objective figure is better (region objectives).
    #[getter]
    fn maximises(&self) -> bool {
        self.objective.maximises()
    }

    /// The best design as a manipulator (the spec `design.toml` holds).
    #[getter]
    fn best<'py>(&self, py: Python<'py>) -> PyResult<Manipulator> {
        self.manipulator_of(py, &self.d.best)
    }

    /// The start design as a manipulator.
    #[getter]
    fn start<'py>(&self, py: Python<'py>) -> PyResult<Manipulator> {
        self.manipulator_of(py, &self.d.start)
    }

    /// The best design's density at the final settings (`density.npy` of the result directory).
    #[getter]
    fn density(&self) -> Density {
        Design::density_of(&self.d.best)
    }

    /// The start design's density at the final settings.
    #[getter]
    fn start_density(&self) -> Density {
        Design::density_of(&self.d.start)
    }

    /// Every evaluation of the search, in order: dicts with `index`, `run`, `values`, `score`
    /// (`value`, `xy_l1`, `unreached`, `cost`) or `infeasible` (the reason), `seconds`.
    #[getter]
    fn evaluations<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        let l = PyList::empty(py);
        for e in &self.d.evaluations {
            l.append(json_to_py(py, &serde_json::to_value(e).expect("an evaluation serialises"))?)?;
        }
        Ok(l)
    }

    /// Why the search ended.
    #[getter]
    fn termination(&self) -> &str {
        &self.d.termination
    }

    /// Everything `design.json` holds, as a dict with the same keys.
    #[getter]
    fn json<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        json_to_py(py, &lib::design_json(&self.d, &self.objective, &self.source))
    }

    /// Writes the CLI's result directory: `design.toml`, `design.json`, `density.npy`,
    /// `density.json`, `design.png`, `xy.png`, `theta.png` — all or nothing.
    fn save(&self, py: Python<'_>, dir: PathBuf) -> PyResult<()> {
        blocking::run(py, |_| lib::write(&dir, &self.d, &self.objective, &self.source))
    }

    fn __repr__(&self) -> String {
        format!(
            "Design({:?}: {} parameter(s), {} evaluations, objective {} → {})",
            self.d.best.spec.name,
            self.d.parameters.len(),
            self.d.evaluations.len(),
            self.d.start.score.value,
            self.d.best.score.value
        )
    }
}
