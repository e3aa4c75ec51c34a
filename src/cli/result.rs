//! What every computing command shares: loading the spec, recording configuration counts and
//! provenance, and writing a result directory ([`write_result`]).

use super::SpecArg;
use anyhow::Context;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use wsdensity::histogram::Histogram;
use wsdensity::manipulator::Count;
use wsdensity::output::{AtomicFiles, Metadata, prepare_dir, write_density, write_metadata};
use wsdensity::spec::Spec;

/// Loads the spec named on the command line, or the built-in paper manipulator.
pub fn load_spec(arg: &SpecArg) -> anyhow::Result<Spec> {
    Ok(match &arg.spec {
        Some(p) => Spec::from_file(p)?,
        None => Spec::paper(),
    })
}

/// A configuration count as result files record it: exact as a decimal string (when it fits
/// 128 bits) and its `log10`. The one conversion between [`Count`] and its record.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct CountRecord {
    /// Exact count, decimal.
    pub configurations: Option<String>,
    /// `log10` of the count.
    pub log10_configurations: Option<f64>,
}

impl CountRecord {
    /// The record of `count` (`None`: both fields null).
    pub fn of(count: Option<Count>) -> CountRecord {
        match count {
            Some(c) => {
                CountRecord { configurations: c.exact.map(|n| n.to_string()), log10_configurations: Some(c.log10()) }
            }
            None => CountRecord::default(),
        }
    }

    /// The count recorded, if its `log10` is.
    pub fn count(&self) -> Option<Count> {
        let log10 = self.log10_configurations?;
        let exact = self.configurations.as_deref().and_then(|s| s.parse::<u128>().ok());
        Some(Count { exact, ln: log10 * std::f64::consts::LN_10 })
    }

    /// The count a result's `density.json` records.
    pub fn of_metadata(meta: &Metadata) -> Count {
        CountRecord {
            configurations: meta.configurations.clone(),
            log10_configurations: Some(meta.log10_configurations),
        }
        .count()
        .expect("log10 present")
    }
}

/// What produced a series file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "operation")]
pub enum SeriesOperation {
    /// `wsdensity fit`.
    #[serde(rename = "fit-frames")]
    Fit {
        /// Terms per axis.
        order: usize,
        /// The resolved scale L.
        scale: f64,
    },
    /// `wsdensity convolve` of two series files.
    #[serde(rename = "convolve")]
    Convolve {
        /// Base-side factor.
        a: PathBuf,
        /// Distal factor.
        b: PathBuf,
        /// `--truncate`.
        truncate: Option<usize>,
    },
    /// `wsdensity power` of a series file.
    #[serde(rename = "power")]
    Power {
        /// The factor.
        a: PathBuf,
        /// `--times`.
        times: usize,
        /// `--truncate`.
        truncate: Option<usize>,
    },
}

/// The provenance object written into a series file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SeriesProvenance {
    /// The operation and its settings.
    #[serde(flatten)]
    pub operation: SeriesOperation,
    /// The spec's name (or an expression of names for products).
    pub spec: String,
    /// The configuration count, when known.
    #[serde(flatten)]
    pub count: CountRecord,
    /// Wall-clock seconds.
    pub seconds: f64,
    /// `wsdensity` version.
    pub tool_version: String,
}

impl SeriesProvenance {
    /// Provenance of `operation`, stamped with this tool's version.
    pub fn new(operation: SeriesOperation, spec: String, count: Option<Count>, seconds: f64) -> SeriesProvenance {
        SeriesProvenance {
            operation,
            spec,
            count: CountRecord::of(count),
            seconds,
            tool_version: env!("CARGO_PKG_VERSION").to_string(),
        }
    }

    /// As the JSON object [`wsdensity::hermite::write_series`] takes.
    pub fn to_json(&self) -> serde_json::Value {
        serde_json::to_value(self).expect("provenance serialises")
    }
}

/// What any series file's (free-form) provenance is read for: its spec name and count.
#[derive(Debug, Default, Deserialize)]
pub struct ProvenanceSummary {
    /// The spec's name, if recorded.
    pub spec: Option<String>,
    /// The configuration count, if recorded.
    #[serde(flatten)]
    pub count: CountRecord,
}

impl ProvenanceSummary {
    /// Reads the fields it knows; a provenance that records them with other types has none.
    pub fn of(provenance: &serde_json::Value) -> ProvenanceSummary {
        let field = |k: &str| provenance.get(k).cloned().unwrap_or(serde_json::Value::Null);
        ProvenanceSummary {
            spec: serde_json::from_value(field("spec")).unwrap_or_default(),
            count: CountRecord {
                configurations: serde_json::from_value(field("configurations")).unwrap_or_default(),
                log10_configurations: serde_json::from_value(field("log10_configurations")).unwrap_or_default(),
            },
        }
    }
}

/// What a computing command hands to [`write_result`].
pub struct Outcome<'a> {
    /// Name recorded as `spec`.
    pub name: String,
    /// Configuration count.
    pub count: Count,
    /// The density.
    pub hist: &'a Histogram,
    /// Method name recorded as `method`.
    pub method: &'a str,
    /// Method settings recorded as `settings`.
    pub settings: serde_json::Value,
    /// Monte Carlo samples, if sampled.
    pub samples: Option<u64>,
    /// Expected relative L1 noise (3-D, xy), if sampled.
    pub noise: Option<(f64, f64)>,
    /// The result's error estimate, if it carries one.
    pub error_estimate: Option<wsdensity::error_estimate::ErrorEstimate>,
    /// Wall-clock seconds.
    pub seconds: f64,
}

/// Settings recorded by `convolve` and `power` of histograms.
#[derive(Debug, Serialize)]
#[serde(untagged)]
pub enum ProductSettings<'a> {
    /// `convolve A B`.
    Convolve {
        /// Splatting kernel.
        kernel: &'static str,
        /// Base-side factor.
        a: &'a Path,
        /// Distal factor.
        b: &'a Path,
    },
    /// `power A --times B`.
    Power {
        /// Splatting kernel.
        kernel: &'static str,
        /// `--times`.
        times: usize,
        /// The factor.
        a: &'a Path,
    },
}

/// Settings recorded by `evaluate`.
#[derive(Debug, Serialize)]
pub struct EvaluateSettings<'a> {
    /// The series file.
    pub series: &'a Path,
    /// Its provenance, verbatim.
    pub provenance: &'a serde_json::Value,
}

/// Any settings record as the free-form JSON value `density.json` holds.
pub fn settings_json(settings: &impl Serialize) -> serde_json::Value {
    serde_json::to_value(settings).expect("settings serialise")
}

/// Writes density.npy, density.json and the pictures into `dir`, all or nothing.
pub fn write_result(dir: &Path, o: &Outcome) -> anyhow::Result<()> {
    prepare_dir(dir).with_context(|| format!("cannot use output directory {}", dir.display()))?;
    let mut hist = o.hist.clone();
    hist.absorb_factor();
    let count = o.count;
    let meta = Metadata {
        grid: hist.grid.into(),
        configurations: count.exact.map(|n| n.to_string()),
        log10_configurations: count.log10(),
        method: o.method.to_string(),
        settings: o.settings.clone(),
        samples: o.samples,
        noise_l1: o.noise.map(|n| n.0),
        noise_l1_xy: o.noise.map(|n| n.1),
        error_estimate: o.error_estimate.clone(),
        mass: hist.value_mass(),
        log_factor: hist.log_factor,
        seconds: o.seconds,
        spec: o.name.clone(),
        tool_version: env!("CARGO_PKG_VERSION").to_string(),
    };
    let mut files = AtomicFiles::new();
    write_density(&mut files, dir, &hist)?;
    write_metadata(&mut files, dir, &meta)?;
    wsdensity::output::write_pictures(&mut files, dir, &hist, &format!("{} — {}", o.name, o.method))?;
    files.commit()?;
    Ok(())
}

/// A markdown link from a report written in `out_dir` to `page#anchor` of this repository's
/// `docs/` (relative, so it resolves in a clone and on GitHub when the report is written into
/// the repository, as `docs/compare-paper.md` and `docs/paper/report.md` are); the plain
/// citation `docs/page#anchor` when the docs are not on this machine.
pub fn doc_link(out_dir: &Path, text: &str, page_anchor: &str) -> String {
    let page = page_anchor.split('#').next().unwrap_or(page_anchor);
    let docs = Path::new(env!("CARGO_MANIFEST_DIR")).join("docs");
    let relative = std::fs::canonicalize(out_dir)
        .ok()
        .zip(std::fs::canonicalize(docs.join(page)).ok())
        .and_then(|(from, to)| relative_path(&from, to.parent()?))
        .filter(|_| docs.join(page).is_file());
    match relative {
        Some(dir) => {
            let prefix = if dir.as_os_str().is_empty() { String::new() } else { format!("{}/", dir.display()) };
            format!("[{text}]({prefix}{page_anchor})")
        }
        None => format!("{text} (docs/{page_anchor} in the wsdensity repository)"),
    }
}

/// The path from directory `from` to directory `to`, both absolute and canonical.
fn relative_path(from: &Path, to: &Path) -> Option<PathBuf> {
    let (f, t): (Vec<_>, Vec<_>) = (from.components().collect(), to.components().collect());
    let common = f.iter().zip(&t).take_while(|(a, b)| a == b).count();
    if common == 0 {
        return None;
    }
    let mut out = PathBuf::new();
    for _ in common..f.len() {
        out.push("..");
    }
    for c in &t[common..] {
        out.push(c);
    }
    Some(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn relative_paths_between_directories() {
        let r = |a: &str, b: &str| relative_path(Path::new(a), Path::new(b)).unwrap();
        assert_eq!(r("/repo/docs/paper", "/repo/docs"), PathBuf::from(".."));
        assert_eq!(r("/repo/docs", "/repo/docs"), PathBuf::new());
        assert_eq!(r("/tmp/out", "/repo/docs"), PathBuf::from("../../repo/docs"));
    }

    #[test]
    fn doc_links_from_inside_the_repository_are_relative() {
        let docs = Path::new(env!("CARGO_MANIFEST_DIR")).join("docs");
        assert_eq!(
            doc_link(&docs.join("paper"), "conventions", "conventions.md#accuracy-measures"),
            "[conventions](../conventions.md#accuracy-measures)"
        );
        assert_eq!(
            doc_link(&docs, "conventions", "conventions.md#accuracy-measures"),
            "[conventions](conventions.md#accuracy-measures)"
        );
    }
}
