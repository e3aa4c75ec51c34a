//! Plan directories ([docs/ik.md](../../docs/ik.md), "Plans"): `plan.json` (format version, the
//! chain's fingerprint, the settings, each tail field's grid, the tree file's size),
//! `fields.f32` (every tail field's `ln ρ_m`, cost, xy `ln ρ` and xy cost, little-endian `f32`,
//! in the order `plan.json` lists them) and `tail-tree.rkyv` (the exact tail's k-d tree as
//! kiddo's `rkyv` archive, [`super::tree::FrameTree::write`]). Loading maps the tree file instead
//! of rebuilding the tree, so a plan loads in milliseconds whatever the tail's size.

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

/// The plan format this build writes and reads (1: fields only, the tree rebuilt on load;
/// 2: the tree archived in `tail-tree.rkyv`; 3: convolved tails with the bilinear kernel,
/// [`super::density::TAIL_KERNEL`] — older plans hold the moment-corrected tails' holes).
pub const FORMAT_VERSION: u32 = 3;

/// The tree file's name inside a plan directory.
pub const TREE_FILE: &str = "tail-tree.rkyv";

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
    tree: TreeJson,
}

#[derive(Debug, Serialize, Deserialize)]
struct TreeJson {
    file: String,
    frames: u64,
    bytes: u64,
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
    ///
    /// # Panics
    /// Never: the plan's metadata is plain data.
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
            tree: TreeJson { file: String::new(), frames: 0, bytes: 0 },
        };
        // plan.json is removed first so that a crash between the writes leaves no plan at all.
        let pj = dir.join("plan.json");
        if pj.exists() {
            std::fs::remove_file(&pj).map_err(|e| Error::io(&pj, e))?;
        }
        crate::output::write_file(&dir.join("fields.f32"), &bytes)?;
        let tree_bytes = self.tree.write(&dir.join(TREE_FILE))?;
        let meta =
            PlanJson { tree: TreeJson { file: TREE_FILE.into(), frames: self.tree.len(), bytes: tree_bytes }, ..meta };
        let json = serde_json::to_string_pretty(&meta).expect("plain data");
        crate::output::write_file(&pj, json.as_bytes())
    }

    /// Reads a plan written by [`Plan::save`] for `chain`. The tail tree is memory-mapped from
    /// `tail-tree.rkyv`, not rebuilt ([`FrameTree::open`]); `memory_limit` bounds the trees
    /// built later (the position-only tree, on first use).
    ///
    /// # Errors
    /// [`Error::Io`] / [`Error::Parse`] for a missing, malformed or truncated file;
    /// [`Error::PlanMismatch`] for a plan of another format version or of a different chain.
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
                    "it has format version {}, this wsdensity reads version {FORMAT_VERSION}{}",
                    found.map(|v| v.to_string()).unwrap_or_else(|| "(none)".into()),
                    if found == Some(1) { " (version 1 plans did not store the tail tree)" } else { "" }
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
        if meta.tree.file != TREE_FILE {
            return Err(bad(format!("tree file `{}`, expected `{TREE_FILE}`", meta.tree.file)));
        }
        let tpath = dir.join(TREE_FILE);
        let on_disk = std::fs::metadata(&tpath).map_err(|e| Error::io(&tpath, e))?.len();
        if on_disk != meta.tree.bytes {
            return Err(Error::Parse {
                path: tpath,
                message: format!("{on_disk} bytes, plan.json records {}", meta.tree.bytes),
            });
        }
        let tree = FrameTree::open(&tpath, &chain.slice(b - meta.exact_tail..b), meta.angle_weight)?;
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
            module_reach: super::distance::default_angle_weight(chain),
            reach: Reach::new(chain),
            build_seconds: start.elapsed().as_secs_f64(),
        })
    }
}
