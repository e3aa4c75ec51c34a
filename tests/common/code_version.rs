//! Code-version keys for references cached between runs (Monte Carlo histograms, IK optima).
//!
//! A cached reference is only as good as the code that computed it: a key holds the crate
//! version and a hash of the source files that determine the result, read at compile time
//! (`include_str!`), so editing any of them names a different cache entry and the reference is
//! computed afresh. The hash is FNV-1a (64 bit) over each file's path and contents, stable across
//! Rust versions and platforms.
#![allow(dead_code)]

macro_rules! sources {
    ($($path:literal),* $(,)?) => {
        &[$(($path, include_str!(concat!(env!("CARGO_MANIFEST_DIR"), "/", $path)))),*]
    };
}

/// What a Monte Carlo histogram of a chain depends on: the sampler, binning and counting, the
/// grid's bin rule, frame composition, the modules' state tables and the spec reader.
pub const SAMPLER: &[(&str, &str)] = sources!(
    "src/sample.rs",
    "src/binning.rs",
    "src/counter.rs",
    "src/grid.rs",
    "src/histogram.rs",
    "src/se2.rs",
    "src/manipulator/mod.rs",
    "src/manipulator/truss.rs",
    "src/spec.rs",
);

/// The sampler's files plus the command line's `sample` path and the files it writes
/// (`wsdensity sample` produces the cached design targets).
pub const SAMPLE_COMMAND: &[(&str, &str)] = sources!(
    "src/sample.rs",
    "src/binning.rs",
    "src/counter.rs",
    "src/grid.rs",
    "src/histogram.rs",
    "src/se2.rs",
    "src/manipulator/mod.rs",
    "src/manipulator/truss.rs",
    "src/spec.rs",
    "src/output.rs",
    "src/cli/commands.rs",
    "src/cli/result.rs",
);

/// What an IK plan and the exact optimum depend on: the IK solvers and plans, plus exact
/// enumeration and the chain's frames.
pub const IK: &[(&str, &str)] = sources!(
    "src/ik/mod.rs",
    "src/ik/plan.rs",
    "src/ik/exact.rs",
    "src/ik/tree.rs",
    "src/ik/distance.rs",
    "src/ik/density.rs",
    "src/ik/reach.rs",
    "src/ik/file.rs",
    "src/enumerate.rs",
    "src/grid.rs",
    "src/se2.rs",
    "src/manipulator/mod.rs",
    "src/manipulator/truss.rs",
);

/// FNV-1a, 64 bit.
fn fnv1a(hash: u64, bytes: &[u8]) -> u64 {
    bytes.iter().fold(hash, |h, &b| (h ^ b as u64).wrapping_mul(0x0000_0100_0000_01b3))
}

/// `v<crate version>-<16 hex digits>` of the given sources.
pub fn key(files: &[(&str, &str)]) -> String {
    let mut h = 0xcbf2_9ce4_8422_2325;
    for (path, text) in files {
        h = fnv1a(h, path.as_bytes());
        h = fnv1a(h, &[0]);
        h = fnv1a(h, text.as_bytes());
        h = fnv1a(h, &[0]);
    }
    format!("v{}-{h:016x}", env!("CARGO_PKG_VERSION"))
}
