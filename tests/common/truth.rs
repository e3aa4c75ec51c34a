//! Reference densities for the accuracy benchmarks: exact enumeration, or a 10^10-sample
//! Monte Carlo reference cached under `target/error-estimate-references/`, keyed by the spec's
//! name, the samples, the seed and the code version of the sampler with the spec text
//! ([`super::code_version`]: a changed sampler or spec computes a new one).

use std::path::{Path, PathBuf};
use wsdensity::histogram::Histogram;
use wsdensity::output::{AtomicFiles, Metadata, read_histogram, write_density, write_metadata};
use wsdensity::spec::Spec;
use wsdensity::workspace::{Limits, Method, workspace};

pub const SAMPLES: u64 = 10_000_000_000;
pub const SEED: u64 = 12345;

pub fn example(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("examples").join(name)
}

/// The truth of a case: a histogram and the noise of its own (0 for exact).
pub struct Truth {
    /// The reference density.
    pub histogram: Histogram,
    /// Its own expected relative L1 noise (3-D, xy); zero when exact.
    pub noise: (f64, f64),
    /// What it is, for tables.
    pub what: String,
}

/// Exact enumeration, or the cached 10^10-sample reference (computed under this process when
/// missing: run the benchmark under `nice -n 19`).
pub fn truth(spec_file: &str, exact: bool) -> Truth {
    let spec = Spec::from_file(&example(spec_file)).unwrap();
    if exact {
        let ws = workspace(&spec.chain, spec.spacing, Method::Enumerate, &Limits::default()).unwrap();
        return Truth { histogram: ws.histogram, noise: (0.0, 0.0), what: "exact".into() };
    }
    let text = std::fs::read_to_string(example(spec_file)).unwrap();
    let mut files = super::code_version::SAMPLER.to_vec();
    files.push((spec_file, text.as_str()));
    let key = format!("{}-{SAMPLES}-{SEED}-{}", spec.name, super::code_version::key(&files));
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("target/error-estimate-references").join(&key);
    let what = format!("Monte Carlo 10^10 (seed {SEED})");
    if let Ok((h, m)) = read_histogram(&dir) {
        return Truth { histogram: h, noise: (m.noise_l1.unwrap(), m.noise_l1_xy.unwrap()), what };
    }
    eprintln!("computing the reference {key} (about a minute or more)");
    let ws = workspace(&spec.chain, spec.spacing, Method::Sample { samples: SAMPLES, seed: SEED }, &Limits::default())
        .unwrap();
    let noise = ws.noise.unwrap();
    std::fs::create_dir_all(&dir).unwrap();
    let mut h = ws.histogram.clone();
    h.absorb_factor();
    let count = spec.chain.configurations();
    let meta = Metadata {
        grid: h.grid.into(),
        configurations: count.exact.map(|n| n.to_string()),
        log10_configurations: count.log10(),
        method: "sample".into(),
        settings: ws.settings(),
        samples: Some(SAMPLES),
        noise_l1: Some(noise.0),
        noise_l1_xy: Some(noise.1),
        error_estimate: ws.error_estimate.clone(),
        mass: h.value_mass(),
        log_factor: h.log_factor,
        seconds: ws.seconds,
        spec: spec.name.clone(),
        tool_version: env!("CARGO_PKG_VERSION").into(),
    };
    let mut files = AtomicFiles::new();
    write_density(&mut files, &dir, &h).unwrap();
    write_metadata(&mut files, &dir, &meta).unwrap();
    files.commit().unwrap();
    Truth { histogram: ws.histogram, noise, what }
}
