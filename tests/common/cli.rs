//! Running the `wsdensity` binary in tests and reading what it writes.
#![allow(dead_code)]

use assert_cmd::Command;
use std::path::{Path, PathBuf};

/// The `wsdensity` binary of this build.
pub fn wsd() -> Command {
    Command::cargo_bin("wsdensity").unwrap()
}

/// A file under `examples/`.
pub fn example(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("examples").join(name)
}

/// The longest a test command may run before it counts as a hang.
pub const TIMEOUT: std::time::Duration = std::time::Duration::from_secs(120);

/// Runs `wsdensity args` expecting a failure that is an exit (not a signal or an abort), within
/// [`TIMEOUT`], without a panic; returns stderr.
pub fn fails(args: &[&str]) -> String {
    let out = wsd().args(args).timeout(TIMEOUT).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr).to_string();
    assert!(!out.status.success(), "expected failure for {args:?}; stderr: {err}");
    assert!(out.status.code().is_some(), "{args:?} ended by a signal or timed out ({:?}): {err}", out.status);
    assert!(!err.contains("panicked"), "panic for {args:?}: {err}");
    err
}

/// As [`fails`], and the exit status is 1: an error the library reported (not a usage error,
/// which exits with 2); returns stderr.
pub fn errors(args: &[&str]) -> String {
    let out = wsd().args(args).timeout(TIMEOUT).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr).to_string();
    assert_eq!(out.status.code(), Some(1), "expected exit 1 (not a signal or abort) for {args:?}: {err}");
    assert!(!err.contains("panicked"), "panic for {args:?}: {err}");
    err
}

/// Runs `wsdensity args` expecting success within [`TIMEOUT`]; returns stdout.
pub fn succeeds(args: &[&str]) -> String {
    let out = wsd().args(args).timeout(TIMEOUT).output().unwrap();
    assert!(out.status.success(), "{args:?} failed: {}", String::from_utf8_lossy(&out.stderr));
    String::from_utf8_lossy(&out.stdout).to_string()
}

/// As [`succeeds`], returning stdout followed by stderr (for messages a command prints to
/// either).
pub fn succeeds_all(args: &[&str]) -> String {
    let out = wsd().args(args).timeout(TIMEOUT).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr).to_string();
    assert!(out.status.success(), "expected success for {args:?}: {err}");
    String::from_utf8_lossy(&out.stdout).to_string() + &err
}

/// Writes `text` to `dir/spec.toml` and returns its path.
pub fn write_spec(dir: &Path, text: &str) -> PathBuf {
    let p = dir.join("spec.toml");
    std::fs::write(&p, text).unwrap();
    p
}

/// A small chain: four binary-leg trusses (4096 configurations) on a coarse grid, written to
/// `dir/small.toml`.
pub fn small_spec(dir: &Path) -> PathBuf {
    let p = dir.join("small.toml");
    std::fs::write(
        &p,
        "name = \"small\"\n[grid]\ndx = 0.05\ndy = 0.05\nangles = 24\n[[module]]\nname = \"vgt\"\nkind = \"truss\"\nwidth = 0.2\n\
         legs = { states = 2, min = 0.15, max = 0.25 }\n[[chain]]\nmodule = \"vgt\"\ncount = 4\n",
    )
    .unwrap();
    p
}

/// A JSON file.
pub fn read_json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// Parses a little-endian f64 .npy file: (shape, data).
pub fn read_npy(path: &Path) -> (Vec<usize>, Vec<f64>) {
    let bytes = std::fs::read(path).unwrap();
    assert_eq!(&bytes[..6], b"\x93NUMPY");
    let hlen = u16::from_le_bytes([bytes[8], bytes[9]]) as usize;
    let header = std::str::from_utf8(&bytes[10..10 + hlen]).unwrap();
    assert!(header.contains("'descr': '<f8'") && header.contains("'fortran_order': False"), "{header}");
    let shape_str = header.split("'shape': (").nth(1).unwrap().split(')').next().unwrap();
    let shape: Vec<usize> =
        shape_str.split(',').filter(|s| !s.trim().is_empty()).map(|s| s.trim().parse().unwrap()).collect();
    let data = bytes[10 + hlen..].chunks_exact(8).map(|c| f64::from_le_bytes(c.try_into().unwrap())).collect();
    (shape, data)
}

/// The `relative L1, xy` (or `relative L1, 3-D`) figure in percent from `wsdensity diff`.
pub fn diff_percent(estimate: &Path, reference: &Path, which: &str) -> f64 {
    let out = wsd().arg("diff").arg(estimate).arg(reference).output().unwrap();
    assert!(out.status.success(), "diff failed: {}", String::from_utf8_lossy(&out.stderr));
    let text = String::from_utf8_lossy(&out.stdout);
    let prefix = format!("relative L1, {which}");
    text.lines()
        .find(|l| l.starts_with(&prefix))
        .unwrap_or_else(|| panic!("no {prefix:?} line in {text}"))
        .split(':')
        .nth(1)
        .unwrap()
        .trim()
        .trim_end_matches('%')
        .parse()
        .unwrap()
}
