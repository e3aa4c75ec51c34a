//! Writing a design's result directory (a public interface).
//!
//! * `design.toml` — the input spec with the found values: a spec `wsdensity workspace` runs
//!   as is (keys in alphabetical order; a truss with one leg varied is written with `left`,
//!   `right`, `diagonal`; `file` paths absolute).
//! * `design.json` — `spec`, `objective` (kind, target or region, figure, direction),
//!   `parameters` (`path`, `lo`, `hi`, `integer`, `start`, `best`), `start` and `best` (`values`,
//!   `objective` at the final settings, `search_objective` by the search's method, `xy_l1` for a
//!   match, `unreached` region bins, and `search`: `objective`, `xy_l1`, `unreached` by the
//!   search's method), `search_method`, `final_method`, `evaluations` (every one:
//!   `index`, `run`, `values`, `score` or `infeasible` with the reason, `seconds`),
//!   `infeasible`, `repeats`, `runs`, `termination`, `search_seconds`, `seconds`, `seed`,
//!   `tool_version`.
//! * `density.npy`, `density.json`, `xy.png`, `theta.png` — the best design's density at the
//!   final settings, like every result ([`crate::output`]).
//! * `design.png` — the objective history and the xy-marginals of target (or region), start and
//!   result ([`super::picture`]).
//!
//! All files are moved into place together ([`AtomicFiles`]).

use super::{Design, Objective};
use crate::error::Result;
#[cfg(feature = "plots")]
use crate::output::write_pictures;
use crate::output::{AtomicFiles, Metadata, prepare_dir, write_density, write_metadata};
use serde_json::json;
use std::path::Path;

fn score_json(s: &super::Score) -> serde_json::Value {
    json!({ "objective": s.value, "xy_l1": s.xy_l1, "unreached": s.unreached })
}

/// `design.json` as a value.
pub fn design_json(d: &Design, objective: &Objective, spec_source: &str) -> serde_json::Value {
    let side = |e: &super::Evaluated| {
        json!({
            "values": e.values,
            "objective": e.score.value,
            "xy_l1": e.score.xy_l1,
            "unreached": e.score.unreached,
            "search_objective": e.search_score.value,
            "search": score_json(&e.search_score),
        })
    };
    json!({
        "spec": spec_source,
        "objective": objective.describe(),
        "parameters": d.parameters.iter().zip(&d.best.values).map(|(p, b)| json!({
            "path": p.path, "lo": p.lo, "hi": p.hi, "integer": p.is_integer(), "domain": p.domain,
            "start": p.start, "best": b,
        })).collect::<Vec<_>>(),
        "start": side(&d.start),
        "best": side(&d.best),
        "search_method": { "method": d.search_method.name(), "settings": d.search_method.settings(), "describe": d.search_method.describe() },
        "final_method": { "method": d.best.workspace.method.name(), "settings": d.best.workspace.method.settings(), "describe": d.best.workspace.method.describe() },
        "evaluations": d.evaluations,
        "evaluation_count": d.evaluations.len(),
        "infeasible": d.infeasible(),
        "repeats": d.repeats,
        "runs": d.runs,
        "termination": d.termination,
        "search_seconds": d.search_seconds,
        "seconds": d.seconds,
        "seed": d.seed,
        "tool_version": env!("CARGO_PKG_VERSION"),
    })
}

/// Writes the result directory `dir` (see the module docs).
///
/// # Errors
/// An unwritable directory; drawing failures.
///
/// # Panics
/// Never: a TOML table always serialises.
pub fn write(dir: &Path, d: &Design, objective: &Objective, spec_source: &str) -> Result<()> {
    prepare_dir(dir)?;
    let mut files = AtomicFiles::new();
    let toml_text = toml::to_string(&d.best.table).expect("a TOML table serialises");
    let header = format!(
        "# Written by `wsdensity design` from {spec_source}: {}.\n# Run it with `wsdensity workspace <this file>`.\n",
        d.parameters
            .iter()
            .zip(&d.best.values)
            .map(|(p, v)| format!("{} = {v}", p.path))
            .collect::<Vec<_>>()
            .join(", ")
    );
    files.write(&dir.join("design.toml"), format!("{header}{toml_text}").as_bytes())?;
    let j = design_json(d, objective, spec_source);
    files.write(
        &dir.join("design.json"),
        format!("{}\n", serde_json::to_string_pretty(&j).expect("serialises")).as_bytes(),
    )?;
    let ws = &d.best.workspace;
    let mut hist = ws.histogram.clone();
    hist.absorb_factor();
    let count = d.best.spec.chain.configurations();
    let meta = Metadata {
        grid: hist.grid.into(),
        configurations: count.exact.map(|n| n.to_string()),
        log10_configurations: count.log10(),
        method: ws.method.name().to_string(),
        settings: ws.method.settings(),
        samples: None,
        noise_l1: ws.noise.map(|n| n.0),
        noise_l1_xy: ws.noise.map(|n| n.1),
        error_estimate: ws.error_estimate.clone(),
        mass: hist.mass(),
        log_factor: hist.log_factor,
        seconds: ws.seconds,
        spec: d.best.spec.name.clone(),
        tool_version: env!("CARGO_PKG_VERSION").to_string(),
    };
    write_density(&mut files, dir, &hist)?;
    write_metadata(&mut files, dir, &meta)?;
    #[cfg(feature = "plots")]
    {
        write_pictures(&mut files, dir, &hist, &format!("{} (design) — {}", d.best.spec.name, ws.method.name()))?;
        let prepared = objective.prepare(d.best.spec.spacing, spec_source)?;
        let png_path = dir.join("design.png");
        files.write_picture(&png_path, super::picture::draw(d, objective, &prepared, &png_path))?;
    }
    files.commit()
}
