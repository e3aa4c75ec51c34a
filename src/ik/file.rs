//! Plan directories: `plan.json` (format version, the chain's fingerprint, the settings, each
//! tail field's grid) and `fields.f32` (every tail field's `ln ρ_m`, cost, xy `ln ρ` and xy cost,
//! little-endian `f32`, in the order `plan.json` lists them). The exact tail's k-d tree is
//! rebuilt from the chain on load (its frames are a deterministic function of the chain, which
//! the fingerprint pins), so a plan file stays small ([docs/ik.md](../../docs/ik.md), "Plans").

use super::density::TailField;
use super::plan::{Plan, fingerprint};
use super::reach::Reach;
use super::tree::FrameTree;
use crate::error::{Error, Result};
use crate::grid::{Grid, Spacing};
use crate::manipulator::Chain;
use crate::output::GridJson;
use serde::{Deserialize, Serialize};
use std::path::Path;
use std::sync::OnceLock;
use std::time::Instant;

/// The plan format this build writes and reads.
pub const FORMAT_VERSION: u32 = 1;

#[derive(Debug, Serialize, Deserialize)]
struct FieldJson {
    modules: usize,
    method: String,
    grid: GridJson,
}

#[derive(Debug, Serialize, Deserialize)]
struct PlanJson {
    format_version: u32,
    fingerprint: String,
    modules: usize,
    angle_weight: f64,
    spacing: Spacing,
    exact_tail: usize,
    enumerate_limit: f64,
    build_seconds: f64,
    tool_version: String,
    fields: Vec<FieldJson>,
}

fn put(out: &mut Vec<u8>, v: &[f32]) {
    for x in v {
        out.extend_from_slice(&x.to_le_bytes());
    }
}

impl Plan {
    /// Writes the plan into directory `dir` (created if missing; `fields.f32` first, then
    /// `plan.json`, each through a temporary name, so a plan is only ever read complete).
    ///
    /// # Errors
    /// [`Error::Io`] naming the file.
    pub fn save(&self, dir: &Path) -> Result<()> {
        std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
        let mut bytes = Vec::new();
        for f in &self.fields {
            put(&mut bytes, &f.log_density);
            put(&mut bytes, &f.cost);
            put(&mut bytes, &f.log_density_xy);
            put(&mut bytes, &f.cost_xy);
        }
        let meta = PlanJson {
            format_version: FORMAT_VERSION,
            fingerprint: format!("{:016x}", self.fingerprint),
            modules: self.chain.len(),
            angle_weight: self.angle_weight,
            spacing: self.spacing,
            exact_tail: self.exact_tail,
            enumerate_limit: self.enumerate_limit,
            build_seconds: self.build_seconds,
            tool_version: env!("CARGO_PKG_VERSION").into(),
            fields: self
                .fields
                .iter()
                .map(|f| FieldJson { modules: f.modules, method: f.method.clone(), grid: f.grid.into() })
                .collect(),
        };
        let json = serde_json::to_string_pretty(&meta).expect("plain data");
        // plan.json is removed first so that a crash between the two writes leaves no plan at all.
        let pj = dir.join("plan.json");
        if pj.exists() {
            std::fs::remove_file(&pj).map_err(|e| Error::io(&pj, e))?;
        }
        write_atomic(&dir.join("fields.f32"), &bytes)?;
        write_atomic(&pj, json.as_bytes())
    }

    /// Reads a plan written by [`Plan::save`] for `chain`, rebuilding the tail tree.
    ///
    /// # Errors
    /// [`Error::Io`] / [`Error::Parse`] for a missing or malformed file; [`Error::PlanMismatch`]
    /// for a plan of another format version or of a different chain.
    pub fn load(dir: &Path, chain: &Chain, memory_limit: u64) -> Result<Plan> {
        let start = Instant::now();
        let pj = dir.join("plan.json");
        let text = std::fs::read_to_string(&pj).map_err(|e| Error::io(&pj, e))?;
        let version: serde_json::Value =
            serde_json::from_str(&text).map_err(|e| Error::Parse { path: pj.clone(), message: e.to_string() })?;
        let found = version.get("format_version").and_then(|v| v.as_u64());
        if found != Some(FORMAT_VERSION as u64) {
            return Err(Error::PlanMismatch {
                path: dir.into(),
                reason: format!(
                    "it has format version {}, this wsdensity reads version {FORMAT_VERSION}",
                    found.map(|v| v.to_string()).unwrap_or_else(|| "(none)".into())
                ),
            });
        }
        let meta: PlanJson =
            serde_json::from_value(version).map_err(|e| Error::Parse { path: pj.clone(), message: e.to_string() })?;
        let fp = format!("{:016x}", fingerprint(chain));
        if meta.fingerprint != fp || meta.modules != chain.len() {
            return Err(Error::PlanMismatch {
                path: dir.into(),
                reason: format!(
                    "it was built for a different manipulator ({} modules, fingerprint {}; this spec: {} modules, {fp})",
                    meta.modules,
                    meta.fingerprint,
                    chain.len()
                ),
            });
        }
        let b = chain.len();
        let bad = |m: String| Error::Parse { path: pj.clone(), message: m };
        if meta.exact_tail == 0 || meta.exact_tail > b || meta.fields.len() != b {
            return Err(bad(format!(
                "exact_tail {} or {} fields do not fit {b} modules",
                meta.exact_tail,
                meta.fields.len()
            )));
        }
        let fpath = dir.join("fields.f32");
        let bytes = std::fs::read(&fpath).map_err(|e| Error::io(&fpath, e))?;
        let mut grids: Vec<Grid> = Vec::new();
        let mut need = 0usize;
        for f in &meta.fields {
            let g = f.grid.to_grid(&format!("{}: fields", pj.display()))?;
            need += 4 * (2 * g.len() + 2 * g.nx * g.ny);
            grids.push(g);
        }
        if bytes.len() != need {
            return Err(Error::Parse { path: fpath, message: format!("expected {need} bytes, found {}", bytes.len()) });
        }
        let mut at = 0usize;
        let mut take = |n: usize| {
            let v: Vec<f32> =
                bytes[at..at + 4 * n].chunks_exact(4).map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect();
            at += 4 * n;
            v
        };
        let mut fields = Vec::with_capacity(grids.len());
        for (f, g) in meta.fields.iter().zip(&grids) {
            let (n3, n2) = (g.len(), g.nx * g.ny);
            fields.push(TailField {
                modules: f.modules,
                method: f.method.clone(),
                grid: *g,
                log_density: take(n3),
                cost: take(n3),
                log_density_xy: take(n2),
                cost_xy: take(n2),
            });
        }
        let tree = FrameTree::build(&chain.slice(b - meta.exact_tail..b), meta.angle_weight, memory_limit)?;
        Ok(Plan {
            chain: chain.clone(),
            fingerprint: fingerprint(chain),
            angle_weight: meta.angle_weight,
            spacing: meta.spacing,
            exact_tail: meta.exact_tail,
            enumerate_limit: meta.enumerate_limit,
            memory_limit,
            fields,
            tree,
            tree_xy: OnceLock::new(),
            reach: Reach::new(chain),
            build_seconds: start.elapsed().as_secs_f64(),
        })
    }
}

fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let tmp = path.with_extension("tmp");
    std::fs::write(&tmp, bytes).map_err(|e| Error::io(&tmp, e))?;
    std::fs::rename(&tmp, path).map_err(|e| Error::io(path, e))
}
