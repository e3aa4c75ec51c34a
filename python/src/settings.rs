//! Keyword settings, named and defaulted as the CLI's flags, into library types.

use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use wsdensity::convolution::Kernel;
use wsdensity::hermite::{Scale, Truncation};

/// A count that must be at least `min`, from a Python int (negative values are a
/// `ValueError` naming the setting, not an `OverflowError`).
pub fn count(name: &str, v: i128, min: i128) -> PyResult<u64> {
    if v < min || v > u64::MAX as i128 {
        return Err(PyValueError::new_err(format!("`{name}` must be an integer of at least {min}, got {v}")));
    }
    Ok(v as u64)
}

/// `kernel=`: `"bilinear"` or `"moment-corrected"` (also `"moment_corrected"`).
pub fn kernel(s: &str) -> PyResult<Kernel> {
    match s {
        "bilinear" => Ok(Kernel::Bilinear),
        "moment-corrected" | "moment_corrected" => Ok(Kernel::MomentCorrected),
        _ => Err(PyValueError::new_err(format!("`kernel` must be \"bilinear\" or \"moment-corrected\", got {s:?}"))),
    }
}

/// `truncation=`: `"project"` or `"plain"`.
pub fn truncation(s: &str) -> PyResult<Truncation> {
    match s {
        "project" => Ok(Truncation::Project),
        "plain" => Ok(Truncation::Plain),
        _ => Err(PyValueError::new_err(format!("`truncation` must be \"project\" or \"plain\", got {s:?}"))),
    }
}

/// `scale=`: a positive length or `"auto"`.
pub fn scale(v: &Bound<'_, PyAny>) -> PyResult<Scale> {
    if let Ok(s) = v.extract::<String>() {
        if s.eq_ignore_ascii_case("auto") {
            return Ok(Scale::Auto);
        }
        return Err(PyValueError::new_err(format!("`scale` must be a positive length or \"auto\", got {s:?}")));
    }
    let l: f64 = v.extract().map_err(|_| {
        PyValueError::new_err(format!(
            "`scale` must be a positive length or \"auto\", got {}",
            v.repr().map_or_else(|_| "?".into(), |r| r.to_string())
        ))
    })?;
    if l.is_finite() && l > 0.0 {
        Ok(Scale::Fixed(l))
    } else {
        Err(PyValueError::new_err(format!("`scale` must be a positive length or \"auto\", got {l}")))
    }
}

/// `memory_limit=` in MiB (as the CLI's `--memory-limit`) into bytes.
pub fn memory_limit(mib: i128) -> PyResult<u64> {
    let m = count("memory_limit", mib, 1)?;
    m.checked_mul(1 << 20)
        .ok_or_else(|| PyValueError::new_err(format!("`memory_limit` is in MiB and must stay below 2^44, got {mib}")))
}

/// `max_configurations=`: a positive number.
pub fn max_configurations(v: f64) -> PyResult<f64> {
    if v > 0.0 && !v.is_nan() {
        Ok(v)
    } else {
        Err(PyValueError::new_err(format!("`max_configurations` must be positive, got {v}")))
    }
}
