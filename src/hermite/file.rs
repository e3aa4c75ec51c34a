//! Series files (public interface; see the [module docs](super) for the format).

use super::series::Series;
use crate::error::{Error, Result};
use ndarray::Array3;
use serde_json::{Map, Value, json};
use std::path::Path;

/// The format tag written to and required in every series file.
pub const FORMAT: &str = "wsdensity-hermite-series-1";

/// Largest series file read, in bytes (1 GiB; a series of 60³ terms is about 9 MB).
pub const MAX_SERIES_BYTES: u64 = 1 << 30;

/// A series file's contents: the series and its free-form provenance object.
#[derive(Debug, Clone, PartialEq)]
pub struct SeriesFile {
    /// The series.
    pub series: Series,
    /// Where it came from (free JSON object; `{}` when absent).
    pub provenance: Value,
}

/// Writes `series` to `path` atomically ([`crate::output::write_file`]: a temporary file in
/// the same directory, then a rename), with the given provenance (a JSON object; `null` becomes `{}`).
///
/// # Errors
/// [`Error::Io`] when the file cannot be written; [`Error::InvalidValue`] when `provenance` is
/// neither an object nor null, or the series fails [`Series::check_finite`] (nothing is ever
/// written with a NaN or `null`).
///
/// # Panics
/// Never: a JSON value always serialises.
pub fn write_series(path: impl AsRef<Path>, series: &Series, provenance: &Value) -> Result<()> {
    let path = path.as_ref();
    series.check_finite(&format!("{}: refusing to write", path.display()))?;
    let provenance = match provenance {
        Value::Null => Value::Object(Map::new()),
        Value::Object(_) => provenance.clone(),
        other => {
            return Err(Error::invalid(
                path.display().to_string(),
                "provenance",
                format!("must be a JSON object, got {other}"),
            ));
        }
    };
    let sz = series.sizes();
    let doc = json!({
        "format": FORMAT,
        "scale": series.scale(),
        "shape": [sz.nx, sz.ny, sz.nk],
        "log_factor": series.log_factor(),
        "a": series.a().iter().copied().collect::<Vec<f64>>(),
        "b": series.b().iter().copied().collect::<Vec<f64>>(),
        "provenance": provenance,
    });
    let text = serde_json::to_string(&doc).expect("a JSON value serialises");
    crate::output::write_file(path, text.as_bytes())
}

/// Reads a series file (see [`read_series_file`]) and returns the series.
///
/// # Errors
/// As [`read_series_file`].
pub fn read_series(path: impl AsRef<Path>) -> Result<Series> {
    read_series_file(path).map(|f| f.series)
}

/// Reads and validates a series file: the format tag, a finite positive `scale`, a `shape` of
/// three positive integers, `a` and `b` of exactly `nx·ny·nk` finite numbers each, `b_ij0 = 0`,
/// a finite `log_factor` and an object (or absent) `provenance`.
///
/// # Errors
/// [`Error::Io`] when the file cannot be read or exceeds `MAX_SERIES_BYTES` (1 GiB),
/// [`Error::Parse`] for malformed JSON, and [`Error::InvalidValue`] naming the file and the
/// field for everything else (including a shape whose size overflows or disagrees).
///
/// # Panics
/// Never: the array length is checked against the shape first.
pub fn read_series_file(path: impl AsRef<Path>) -> Result<SeriesFile> {
    let path = path.as_ref();
    let ctx = path.display().to_string();
    let text = crate::input::read_text(path, MAX_SERIES_BYTES)?;
    let doc: Value =
        serde_json::from_str(&text).map_err(|e| Error::Parse { path: path.to_path_buf(), message: e.to_string() })?;
    let obj = doc.as_object().ok_or_else(|| Error::invalid(&ctx, "(top level)", "must be a JSON object"))?;
    let field = |name: &str| obj.get(name).ok_or_else(|| Error::invalid(&ctx, name, "is missing"));
    match field("format")?.as_str() {
        Some(FORMAT) => {}
        Some(other) => {
            return Err(Error::invalid(
                &ctx,
                "format",
                format!("is \"{other}\", expected \"{FORMAT}\" (unknown format)"),
            ));
        }
        None => return Err(Error::invalid(&ctx, "format", format!("must be the string \"{FORMAT}\""))),
    }
    let number = |name: &str| -> Result<f64> {
        field(name)?.as_f64().ok_or_else(|| Error::invalid(&ctx, name, format!("must be a number, got {}", obj[name])))
    };
    let scale = number("scale")?;
    if !(scale.is_finite() && scale > 0.0) {
        return Err(Error::invalid(&ctx, "scale", format!("must be a finite positive length, got {scale}")));
    }
    let log_factor = match obj.get("log_factor") {
        None => 0.0,
        Some(_) => number("log_factor")?,
    };
    let shape = field("shape")?
        .as_array()
        .filter(|s| s.len() == 3)
        .ok_or_else(|| Error::invalid(&ctx, "shape", format!("must be [nx, ny, nk], got {}", obj["shape"])))?;
    let mut dims = [0usize; 3];
    for (d, v) in dims.iter_mut().zip(shape) {
        *d = v
            .as_u64()
            .filter(|&n| n > 0)
            .ok_or_else(|| Error::invalid(&ctx, "shape", format!("entries must be positive integers, got {v}")))?
            as usize;
    }
    let len = dims[0]
        .checked_mul(dims[1])
        .and_then(|n| n.checked_mul(dims[2]))
        .ok_or_else(|| Error::invalid(&ctx, "shape", format!("{dims:?} overflows")))?;
    let coefficients = |name: &str| -> Result<Array3<f64>> {
        let arr = field(name)?.as_array().ok_or_else(|| Error::invalid(&ctx, name, "must be an array of numbers"))?;
        if arr.len() != len {
            return Err(Error::invalid(
                &ctx,
                name,
                format!("has {} entries, but shape {:?} needs {len}", arr.len(), dims),
            ));
        }
        let mut v = Vec::with_capacity(len);
        for (p, x) in arr.iter().enumerate() {
            match x.as_f64() {
                Some(f) if f.is_finite() => v.push(f),
                _ => {
                    return Err(Error::invalid(
                        &ctx,
                        format!("{name}[{p}]"),
                        format!("must be a finite number, got {x}"),
                    ));
                }
            }
        }
        Ok(Array3::from_shape_vec((dims[0], dims[1], dims[2]), v).expect("length checked"))
    };
    let a = coefficients("a")?;
    let b = coefficients("b")?;
    if let Some(((i, j, _), v)) = b.indexed_iter().find(|((_, _, k), v)| *k == 0 && **v != 0.0) {
        return Err(Error::invalid(&ctx, "b", format!("b[{i}, {j}, 0] must be 0 (sin 0θ = 0), got {v}")));
    }
    if !log_factor.is_finite() {
        return Err(Error::invalid(&ctx, "log_factor", format!("must be finite, got {log_factor}")));
    }
    let provenance = match obj.get("provenance") {
        None | Some(Value::Null) => Value::Object(Map::new()),
        Some(p @ Value::Object(_)) => p.clone(),
        Some(other) => return Err(Error::invalid(&ctx, "provenance", format!("must be a JSON object, got {other}"))),
    };
    let series = Series::new(a, b, scale, log_factor).map_err(|e| Error::invalid(&ctx, "series", e.to_string()))?;
    Ok(SeriesFile { series, provenance })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::hermite::Sizes;
    use crate::hermite::test_support::random_series;

    #[test]
    fn round_trip() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("s.json");
        let mut s = random_series(Sizes::new(3, 4, 2), 0.27, 1);
        s.set_log_factor(1234.5);
        let prov = json!({"chain": "4 × truss", "n": 10});
        write_series(&p, &s, &prov).unwrap();
        let f = read_series_file(&p).unwrap();
        assert_eq!(f.series, s);
        assert_eq!(f.provenance, prov);
        assert_eq!(read_series(&p).unwrap(), s);
        // no temporary left behind
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    }

    fn refuse(edit: impl Fn(&mut Map<String, Value>), needle: &str) {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("bad.json");
        let s = random_series(Sizes::new(2, 2, 2), 0.3, 2);
        write_series(&p, &s, &Value::Null).unwrap();
        let mut doc: Value = serde_json::from_str(&std::fs::read_to_string(&p).unwrap()).unwrap();
        edit(doc.as_object_mut().unwrap());
        std::fs::write(&p, doc.to_string()).unwrap();
        let e = read_series(&p).unwrap_err().to_string();
        assert!(e.contains("bad.json") && e.contains(needle), "{e}");
    }

    #[test]
    fn bad_files_are_refused_naming_the_field() {
        refuse(|o| drop(o.insert("format".into(), json!("other-2"))), "format");
        refuse(|o| drop(o.insert("scale".into(), json!(-0.5))), "scale");
        refuse(|o| drop(o.insert("scale".into(), json!(0.0))), "scale");
        refuse(|o| drop(o.insert("shape".into(), json!([2, 2]))), "shape");
        refuse(|o| drop(o.insert("shape".into(), json!([2, 3, 2]))), "`a` has 8 entries");
        refuse(|o| drop(o.insert("a".into(), json!(vec![1.0; 7]))), "`a` has 7 entries");
        refuse(|o| o["b"].as_array_mut().unwrap()[3] = Value::Null, "b[3]");
        refuse(|o| o["b"].as_array_mut().unwrap()[0] = json!(1.0), "b[0, 0, 0]");
        refuse(|o| drop(o.remove("a")), "`a` is missing");
        refuse(|o| drop(o.insert("provenance".into(), json!(3))), "provenance");
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("bad.json");
        std::fs::write(&p, "{ not json").unwrap();
        assert!(matches!(read_series(&p), Err(Error::Parse { .. })));
    }
}
