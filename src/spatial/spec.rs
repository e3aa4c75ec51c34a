//! Spatial spec files: `space = "SE3"` at the top ([docs/se3.md](../../docs/se3.md); the planar
//! keys are documented in [`crate::spec`]).
//!
//! ```toml
//! name = "spatial-twisted"
//! space = "SE3"                   # required for a spatial spec ("SE2" or absent: planar)
//! [grid]                          # optional
//! dx = 0.1                        # voxel edges (length units, > 0), default 0.1 each
//! dy = 0.1
//! dz = 0.1
//! orientation_level = 1           # orientation cells 72·8^level (default 1: 576 cells), or
//! # orientation_cells = 576       # the cell count itself (one of 72, 576, 4608, ...)
//!
//! [[module]]                      # planar kinds (truss, revolute, prismatic, table) take
//! name = "vgt"                    # their planar keys plus
//! kind = "truss"
//! twist = 1.5707963267948966      # twist τ about the growth axis y (radians, default 0)
//! width = 0.2
//! legs = { states = 4, min = 0.15, max = 0.25 }
//!
//! [[module]]
//! name = "wrist"
//! kind = "revolute3"
//! axis = [1.0, 0.0, 0.0]          # any non-zero vector (normalised)
//! link = [0.0, 0.1, 0.0]          # link vector (default zero)
//! angles = [-0.5, 0.0, 0.5]       # joint angles, or { states, min, max }
//!
//! [[module]]
//! name = "slide"
//! kind = "prismatic3"
//! axis = [0.0, 0.0, 1.0]
//! extensions = [0.0, 0.05]        # or { states, min, max }
//!
//! [[module]]
//! name = "tool"
//! kind = "table3"
//! states = [[0.0, 0.0, 0.1, 1.0, 0.0, 0.0, 0.0]]   # x, y, z, qw, qx, qy, qz rows, or
//! # file = "tool.csv"             # a CSV of such rows (blank lines and # comments skipped)
//!
//! [[chain]]                       # as in planar specs
//! module = "vgt"
//! count = 8
//! ```
//!
//! Planar modules are validated by the planar parser itself ([`crate::spec::Spec::parse`] on
//! the module's own table), so both spaces share every planar rule and message.

use super::module::{SpatialChain, SpatialModule};
use super::orientation::{MAX_LEVEL, OrientationGrid};
use super::voxel::VoxelSpacing;
use crate::error::{Error, Result};
use crate::manipulator::linspace;
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// A parsed, validated spatial spec.
#[derive(Debug, Clone)]
pub struct SpatialSpec {
    /// The spec's name.
    pub name: String,
    /// Voxel edges.
    pub spacing: VoxelSpacing,
    /// The orientation cells.
    pub orientation: OrientationGrid,
    /// The module definitions, in order.
    pub modules: Vec<Arc<SpatialModule>>,
    /// The chain, base first.
    pub chain: SpatialChain,
    /// Where the spec came from.
    pub source: String,
}

/// Which space a spec's `space` key names.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Space {
    /// Planar (`space` absent or `"SE2"`).
    Se2,
    /// Spatial (`space = "SE3"`).
    Se3,
}

/// Keys only spatial specs accept: in a module, and in `[grid]`.
const SPATIAL_MODULE_KEYS: &[&str] = &["twist", "axis", "link"];
const SPATIAL_GRID_KEYS: &[&str] = &["dz", "orientation_level", "orientation_cells"];
const SPATIAL_KINDS: &[&str] = &["revolute3", "prismatic3", "table3"];
const PLANAR_KINDS: &[&str] = &["truss", "revolute", "prismatic", "table"];

fn parse_err(source: &str, message: impl Into<String>) -> Error {
    Error::Parse { path: PathBuf::from(source), message: message.into() }
}

/// Reads the `space` key of a spec text and checks that no key of the other space is used.
///
/// # Errors
/// [`Error::Parse`] for bad TOML, [`Error::InvalidValue`] for a misspelt `space` (naming the
/// value and the accepted ones) and for a spatial-only key in a planar spec or a planar-only key
/// (`[grid] angles`) in a spatial one.
pub fn space_of(text: &str, source: &str) -> Result<Space> {
    let v: toml::Table = toml::from_str(text).map_err(|e| parse_err(source, e.to_string().trim_end()))?;
    let space = match v.get("space") {
        None => Space::Se2,
        Some(toml::Value::String(s)) if s == "SE2" => Space::Se2,
        Some(toml::Value::String(s)) if s == "SE3" => Space::Se3,
        Some(other) => {
            return Err(Error::invalid(source, "space", format!("must be \"SE2\" or \"SE3\", got {other}")));
        }
    };
    let grid = v.get("grid").and_then(|g| g.as_table());
    let modules: Vec<&toml::Table> = v
        .get("module")
        .and_then(|m| m.as_array())
        .map(|a| a.iter().filter_map(|m| m.as_table()).collect())
        .unwrap_or_default();
    let mod_name = |m: &toml::Table| m.get("name").and_then(|n| n.as_str()).unwrap_or("?").to_string();
    match space {
        Space::Se2 => {
            if let Some(k) = grid.and_then(|g| SPATIAL_GRID_KEYS.iter().find(|k| g.contains_key(**k))) {
                return Err(Error::invalid(
                    format!("{source}: [grid]"),
                    *k,
                    "is a key of spatial specs only; add space = \"SE3\" at the top for a spatial manipulator",
                ));
            }
            for m in &modules {
                if let Some(k) = SPATIAL_MODULE_KEYS.iter().find(|k| m.contains_key(**k)) {
                    return Err(Error::invalid(
                        format!("{source}: module \"{}\"", mod_name(m)),
                        *k,
                        "is a key of spatial specs only; add space = \"SE3\" at the top for a spatial manipulator",
                    ));
                }
                if let Some(kind) = m.get("kind").and_then(|k| k.as_str()).filter(|k| SPATIAL_KINDS.contains(k)) {
                    return Err(Error::invalid(
                        format!("{source}: module \"{}\"", mod_name(m)),
                        "kind",
                        format!(
                            "\"{kind}\" is a spatial kind; add space = \"SE3\" at the top for a spatial manipulator"
                        ),
                    ));
                }
            }
        }
        Space::Se3 => {
            if grid.is_some_and(|g| g.contains_key("angles")) {
                return Err(Error::invalid(
                    format!("{source}: [grid]"),
                    "angles",
                    "is a planar key; spatial specs use orientation_level (or orientation_cells) for orientations",
                ));
            }
        }
    }
    Ok(space)
}

fn values(ctx: &str, field: &str, v: &toml::Value, nonneg: bool) -> Result<Vec<f64>> {
    let num = |x: &toml::Value, f: &str| -> Result<f64> {
        let n = x.as_float().or_else(|| x.as_integer().map(|i| i as f64));
        let n = n.ok_or_else(|| Error::invalid(ctx, f, format!("must be a number, got {x}")))?;
        if !n.is_finite() {
            return Err(Error::invalid(ctx, f, format!("must be finite, got {n}")));
        }
        if nonneg && n < 0.0 {
            return Err(Error::invalid(ctx, f, format!("is a length and must not be negative, got {n}")));
        }
        Ok(n)
    };
    match v {
        toml::Value::Array(a) => {
            if a.is_empty() {
                return Err(Error::invalid(ctx, field, "must hold at least one value (zero states)"));
            }
            a.iter().enumerate().map(|(i, x)| num(x, &format!("{field}[{i}]"))).collect()
        }
        toml::Value::Table(t) => {
            if let Some(k) = t.keys().find(|k| !["states", "min", "max"].contains(&k.as_str())) {
                return Err(Error::invalid(ctx, format!("{field}.{k}"), "is not a key of a range (states, min, max)"));
            }
            let get = |k: &str| t.get(k).ok_or_else(|| Error::invalid(ctx, format!("{field}.{k}"), "is required"));
            let states = get("states")?
                .as_integer()
                .ok_or_else(|| Error::invalid(ctx, format!("{field}.states"), "must be an integer"))?;
            if !(1..=1_000_000).contains(&states) {
                return Err(Error::invalid(
                    ctx,
                    format!("{field}.states"),
                    format!("must be in 1..=1000000, got {states}"),
                ));
            }
            let (lo, hi) = (num(get("min")?, &format!("{field}.min"))?, num(get("max")?, &format!("{field}.max"))?);
            if lo > hi {
                return Err(Error::invalid(ctx, field, format!("has min = {lo} > max = {hi}")));
            }
            Ok(linspace(states as usize, lo, hi))
        }
        other => Err(Error::invalid(ctx, field, format!("must be a list or {{ states, min, max }}, got {other}"))),
    }
}

fn vector(ctx: &str, field: &str, v: Option<&toml::Value>, default: Option<[f64; 3]>) -> Result<[f64; 3]> {
    let Some(v) = v else {
        return default.ok_or_else(|| Error::invalid(ctx, field, "is required"));
    };
    let list = values(ctx, field, v, false)?;
    if !v.is_array() || list.len() != 3 {
        return Err(Error::invalid(ctx, field, format!("must be a vector [x, y, z], got {v}")));
    }
    Ok([list[0], list[1], list[2]])
}

fn check_keys(ctx: &str, kind: &str, m: &toml::Table, allowed: &[&str]) -> Result<()> {
    if let Some(k) = m.keys().find(|k| !["name", "kind"].contains(&k.as_str()) && !allowed.contains(&k.as_str())) {
        return Err(Error::invalid(
            ctx,
            k,
            format!("is not a key of kind \"{kind}\" (its keys: {})", allowed.join(", ")),
        ));
    }
    Ok(())
}

/// Reads a CSV of `table3` rows `x,y,z,qw,qx,qy,qz` (blank lines and `#` lines skipped, and a
/// first line that is not numbers, a header).
///
/// # Errors
/// The path and line of the first bad line.
pub fn read_states3_csv(path: &Path) -> Result<Vec<Vec<f64>>> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    let mut out = Vec::new();
    for (n, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let parsed: Option<Vec<f64>> = line.split(',').map(|f| f.trim().parse().ok()).collect();
        match parsed {
            None if out.is_empty() && n == 0 => continue,
            Some(v) if v.len() == 7 => out.push(v),
            _ => {
                return Err(Error::Parse {
                    path: path.to_path_buf(),
                    message: format!("line {}: expected 7 numbers x,y,z,qw,qx,qy,qz, got \"{line}\"", n + 1),
                });
            }
        }
    }
    Ok(out)
}

fn build_module(source: &str, base_dir: &Path, m: &toml::Table) -> Result<SpatialModule> {
    let name = m.get("name").and_then(|n| n.as_str()).ok_or_else(|| parse_err(source, "a [[module]] has no name"))?;
    let ctx = format!("{source}: module \"{name}\"");
    let kind = m.get("kind").and_then(|k| k.as_str()).ok_or_else(|| Error::invalid(&ctx, "kind", "is required"))?;
    match kind {
        k if PLANAR_KINDS.contains(&k) => {
            let twist = match m.get("twist") {
                None => 0.0,
                Some(t) => values(&ctx, "twist", &toml::Value::Array(vec![t.clone()]), false)?[0],
            };
            if let Some(k) = ["axis", "link"].iter().find(|k| m.contains_key(**k)) {
                return Err(Error::invalid(
                    &ctx,
                    *k,
                    format!("is not a key of kind \"{kind}\" (a planar module; it takes twist)"),
                ));
            }
            let mut planar = m.clone();
            planar.remove("twist");
            let mut doc = toml::Table::new();
            doc.insert("name".into(), toml::Value::String(name.into()));
            doc.insert("module".into(), toml::Value::Array(vec![toml::Value::Table(planar)]));
            let text = toml::to_string(&doc).map_err(|e| parse_err(source, e.to_string()))?;
            let spec = crate::spec::Spec::parse(&text, source, base_dir)?;
            SpatialModule::from_planar(&spec.modules[0], twist)
                .map_err(|_| Error::invalid(&ctx, "twist", format!("must be finite, got {twist}")))
        }
        "revolute3" => {
            check_keys(&ctx, kind, m, &["axis", "link", "angles"])?;
            let axis = vector(&ctx, "axis", m.get("axis"), None)?;
            let link = vector(&ctx, "link", m.get("link"), Some([0.0; 3]))?;
            let angles = values(
                &ctx,
                "angles",
                m.get("angles").ok_or_else(|| Error::invalid(&ctx, "angles", "is required for kind \"revolute3\""))?,
                false,
            )?;
            SpatialModule::revolute3(name, axis, link, &angles).map_err(|e| Error::invalid(&ctx, "axis", strip(e)))
        }
        "prismatic3" => {
            check_keys(&ctx, kind, m, &["axis", "extensions"])?;
            let axis = vector(&ctx, "axis", m.get("axis"), None)?;
            let ext = values(
                &ctx,
                "extensions",
                m.get("extensions")
                    .ok_or_else(|| Error::invalid(&ctx, "extensions", "is required for kind \"prismatic3\""))?,
                true,
            )?;
            SpatialModule::prismatic3(name, axis, &ext).map_err(|e| Error::invalid(&ctx, "axis", strip(e)))
        }
        "table3" => {
            check_keys(&ctx, kind, m, &["states", "file"])?;
            let rows: Vec<Vec<f64>> = match (m.get("states"), m.get("file")) {
                (Some(s), None) => {
                    let a = s.as_array().ok_or_else(|| Error::invalid(&ctx, "states", "must be a list of rows"))?;
                    a.iter()
                        .enumerate()
                        .map(|(i, r)| values(&ctx, &format!("states[{i}]"), r, false))
                        .collect::<Result<_>>()?
                }
                (None, Some(f)) => {
                    let f = f.as_str().ok_or_else(|| Error::invalid(&ctx, "file", "must be a path string"))?;
                    read_states3_csv(&base_dir.join(f)).map_err(|e| Error::invalid(&ctx, "file", e.to_string()))?
                }
                (Some(_), Some(_)) => return Err(Error::invalid(&ctx, "states", "cannot be combined with file")),
                (None, None) => {
                    return Err(Error::invalid(&ctx, "states", "is required for kind \"table3\" (or file)"));
                }
            };
            SpatialModule::table3(name, &format!("{source}: "), &rows)
        }
        other => Err(Error::invalid(
            &ctx,
            "kind",
            format!(
                "unknown kind \"{other}\" (expected truss, revolute, prismatic, table, revolute3, prismatic3 or table3)"
            ),
        )),
    }
}

/// The reason part of an [`Error::InvalidValue`] (to re-attach it to the spec's context).
fn strip(e: Error) -> String {
    match e {
        Error::InvalidValue { reason, .. } => reason,
        e => e.to_string(),
    }
}

impl SpatialSpec {
    /// Reads and validates a spatial spec file.
    ///
    /// # Errors
    /// As [`SpatialSpec::parse`], and [`Error::Io`] when the file cannot be read.
    pub fn from_file(path: &Path) -> Result<SpatialSpec> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        SpatialSpec::parse(&text, &path.display().to_string(), path.parent().unwrap_or(Path::new(".")))
    }

    /// Parses a spatial spec; `source` names it in messages, `base_dir` resolves `file` keys.
    ///
    /// # Errors
    /// [`Error::Parse`] / [`Error::InvalidValue`] naming the file, the field and the reason:
    /// `space` missing or misspelt, planar-only keys, unknown keys or kinds, zero axes, bad
    /// quaternions, orientation levels past [`MAX_LEVEL`], and every planar module error.
    pub fn parse(text: &str, source: &str, base_dir: &Path) -> Result<SpatialSpec> {
        if space_of(text, source)? != Space::Se3 {
            return Err(Error::invalid(
                source,
                "space",
                "must be \"SE3\" for a spatial spec (it is absent or \"SE2\")",
            ));
        }
        let v: toml::Table = toml::from_str(text).map_err(|e| parse_err(source, e.to_string().trim_end()))?;
        if let Some(k) = v.keys().find(|k| !["name", "space", "grid", "module", "chain"].contains(&k.as_str())) {
            return Err(parse_err(
                source,
                format!("unknown top-level key `{k}` (expected name, space, grid, module, chain)"),
            ));
        }
        let name =
            v.get("name").and_then(|n| n.as_str()).ok_or_else(|| parse_err(source, "missing string key `name`"))?;
        let gctx = format!("{source}: [grid]");
        let empty = toml::Table::new();
        let grid = match v.get("grid") {
            None => &empty,
            Some(g) => g.as_table().ok_or_else(|| parse_err(source, "`grid` must be a table"))?,
        };
        if let Some(k) =
            grid.keys().find(|k| !["dx", "dy", "dz", "orientation_level", "orientation_cells"].contains(&k.as_str()))
        {
            return Err(Error::invalid(
                &gctx,
                k,
                "is not a key of a spatial [grid] (dx, dy, dz, orientation_level, orientation_cells)",
            ));
        }
        let edge = |k: &str| -> Result<f64> {
            match grid.get(k) {
                None => Ok(0.1),
                Some(x) => x
                    .as_float()
                    .or_else(|| x.as_integer().map(|i| i as f64))
                    .ok_or_else(|| Error::invalid(&gctx, k, format!("must be a number, got {x}"))),
            }
        };
        let spacing = VoxelSpacing { dx: edge("dx")?, dy: edge("dy")?, dz: edge("dz")? };
        spacing.validate(&gctx)?;
        let level = match (grid.get("orientation_level"), grid.get("orientation_cells")) {
            (Some(_), Some(_)) => {
                return Err(Error::invalid(&gctx, "orientation_cells", "cannot be combined with orientation_level"));
            }
            (None, None) => 1,
            (Some(l), None) => {
                let l = l.as_integer().ok_or_else(|| {
                    Error::invalid(&gctx, "orientation_level", format!("must be an integer, got {l}"))
                })?;
                if l < 0 {
                    return Err(Error::invalid(&gctx, "orientation_level", format!("must not be negative, got {l}")));
                }
                l
            }
            (None, Some(c)) => {
                let c = c.as_integer().ok_or_else(|| {
                    Error::invalid(&gctx, "orientation_cells", format!("must be an integer, got {c}"))
                })?;
                (0..=20).find(|&r| 72i64.checked_mul(8i64.pow(r as u32)) == Some(c)).ok_or_else(|| {
                    Error::invalid(
                        &gctx,
                        "orientation_cells",
                        format!("must be 72·8^r (72, 576, 4608, 36864, ...), got {c}"),
                    )
                })?
            }
        };
        if level > MAX_LEVEL as i64 {
            let cells = 72.0 * 8f64.powi(level.min(60) as i32);
            return Err(Error::invalid(
                &gctx,
                "orientation_level",
                format!(
                    "= {level} means {cells:.3e} orientation cells: {:.1} GiB of counters for a single voxel would not fit in memory (at most {MAX_LEVEL})",
                    cells * 4.0 / 1073741824.0
                ),
            ));
        }
        let orientation = OrientationGrid::new(level as u32);
        let mut modules = Vec::new();
        let mut by_name: HashMap<String, Arc<SpatialModule>> = HashMap::new();
        let raw_modules = v.get("module").and_then(|m| m.as_array()).cloned().unwrap_or_default();
        for m in &raw_modules {
            let m = m.as_table().ok_or_else(|| parse_err(source, "`module` must be an array of tables [[module]]"))?;
            let built = Arc::new(build_module(source, base_dir, m)?);
            if by_name.contains_key(&built.name) {
                return Err(Error::invalid(format!("{source}: module \"{}\"", built.name), "name", "is defined twice"));
            }
            by_name.insert(built.name.clone(), built.clone());
            modules.push(built);
        }
        if modules.is_empty() {
            return Err(parse_err(source, "defines no [[module]]"));
        }
        let raw_chain = v.get("chain").and_then(|m| m.as_array()).cloned().unwrap_or_default();
        let chain = if raw_chain.is_empty() {
            SpatialChain::new(modules.clone())
        } else {
            let mut list = Vec::new();
            for (idx, c) in raw_chain.iter().enumerate() {
                let cctx = format!("{source}: chain entry {}", idx + 1);
                let c =
                    c.as_table().ok_or_else(|| parse_err(source, "`chain` must be an array of tables [[chain]]"))?;
                if let Some(k) = c.keys().find(|k| !["module", "count"].contains(&k.as_str())) {
                    return Err(Error::invalid(&cctx, k, "is not a key of a chain entry (module, count)"));
                }
                let name = c
                    .get("module")
                    .and_then(|m| m.as_str())
                    .ok_or_else(|| Error::invalid(&cctx, "module", "is required"))?;
                let m = by_name.get(name).ok_or_else(|| Error::UnknownModule {
                    context: source.to_string(),
                    index: idx + 1,
                    module: name.to_string(),
                    defined: modules.iter().map(|m| m.name.as_str()).collect::<Vec<_>>().join(", "),
                })?;
                let count = match c.get("count") {
                    None => 1,
                    Some(n) => n
                        .as_integer()
                        .ok_or_else(|| Error::invalid(&cctx, "count", format!("must be an integer, got {n}")))?,
                };
                if !(1..=1_000_000).contains(&count) {
                    return Err(Error::invalid(&cctx, "count", format!("must be in 1..=1000000, got {count}")));
                }
                list.extend(std::iter::repeat_n(m.clone(), count as usize));
            }
            SpatialChain::new(list)
        };
        Ok(SpatialSpec { name: name.to_string(), spacing, orientation, modules, chain, source: source.to_string() })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<SpatialSpec> {
        SpatialSpec::parse(text, "s.toml", Path::new("."))
    }

    const TRUSS: &str = "[[module]]\nname = \"vgt\"\nkind = \"truss\"\ntwist = 1.5707963267948966\nwidth = 0.2\nlegs = { states = 4, min = 0.15, max = 0.25 }\n";

    #[test]
    fn examples_parse() {
        let s = SpatialSpec::from_file(Path::new("examples/spatial-twisted.toml")).unwrap();
        assert_eq!(s.chain.len(), 8);
        assert_eq!(s.chain.configurations().exact, Some(1u128 << 48));
        assert_eq!(s.orientation.len(), 576);
        let j = SpatialSpec::from_file(Path::new("examples/spatial-joints.toml")).unwrap();
        assert!(j.modules.iter().any(|m| m.kind.name() == "revolute3"));
        assert!(j.modules.iter().any(|m| m.kind.name() == "prismatic3"));
        let l = SpatialSpec::from_file(Path::new("examples/spatial-twisted-16.toml")).unwrap();
        assert_eq!(l.chain.configurations().exact, Some(1u128 << 96));
    }

    #[test]
    fn spatial_spec_values() {
        let s = parse(&format!("name = \"x\"\nspace = \"SE3\"\n[grid]\ndx = 0.05\ndz = 0.2\norientation_cells = 4608\n{TRUSS}[[chain]]\nmodule = \"vgt\"\ncount = 3\n")).unwrap();
        assert_eq!((s.spacing.dx, s.spacing.dy, s.spacing.dz, s.orientation.level), (0.05, 0.1, 0.2, 2));
        assert_eq!(s.chain.configurations().exact, Some(64u128.pow(3)));
    }

    #[test]
    fn errors_name_the_problem() {
        let head = "name = \"x\"\nspace = \"SE3\"\n";
        let cases = [
            (format!("name = \"x\"\nspace = \"SE4\"\n{TRUSS}"), "space"),
            (format!("name = \"x\"\nspace = \"se3\"\n{TRUSS}"), "\"SE3\""),
            (format!("{head}[[module]]\nname = \"j\"\nkind = \"revolute3\"\naxis = [0.0, 0.0, 0.0]\nangles = [0.0]\n"), "non-zero"),
            (format!("{head}[[module]]\nname = \"t\"\nkind = \"table3\"\nstates = [[0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0, 1.0, 0.0, 0.0]]\n"), "states[1]"),
            (format!("{head}[grid]\nangles = 50\n{TRUSS}"), "planar key"),
            (format!("name = \"x\"\n{TRUSS}"), "spatial specs only"),
            ("name = \"x\"\n[grid]\ndz = 0.1\n[[module]]\nname = \"p\"\nkind = \"prismatic\"\nextensions = [0.1]\n".to_string(), "dz"),
            ("name = \"x\"\n[[module]]\nname = \"j\"\nkind = \"revolute3\"\naxis = [0.0, 0.0, 1.0]\nangles = [0.0]\n".to_string(), "space = \"SE3\""),
            (format!("{head}[grid]\norientation_level = 9\n{TRUSS}"), "would not fit in memory"),
            (format!("{head}[grid]\norientation_cells = 500\n{TRUSS}"), "72·8^r"),
            (format!("{head}[grid]\ndz = 0.0\n{TRUSS}"), "dz"),
            (format!("{head}[[module]]\nname = \"p\"\nkind = \"prismatic3\"\naxis = [1.0, 0.0]\nextensions = [0.1]\n"), "[x, y, z]"),
            (format!("{head}[[module]]\nname = \"p\"\nkind = \"prismatic3\"\naxis = [1.0, 0.0, 0.0]\nextensions = [0.1]\nlink = [0.0, 0.0, 0.0]\n"), "link"),
            (format!("{head}[[module]]\nname = \"p\"\nkind = \"revolute\"\nlength = -1.0\nangles = [0.0]\n"), "negative"),
            (format!("{head}[[module]]\nname = \"p\"\nkind = \"hinge\"\n"), "unknown kind"),
        ];
        for (text, needle) in cases {
            let e = parse(&text).unwrap_err().to_string();
            assert!(e.contains(needle), "expected {needle:?} in {e:?}");
            assert!(e.contains("s.toml"), "{e}");
        }
        // A planar spec parsed as spatial says so.
        let e =
            parse("name = \"x\"\n[[module]]\nname = \"p\"\nkind = \"prismatic\"\nextensions = [0.1]\n").unwrap_err();
        assert!(e.to_string().contains("SE3"), "{e}");
    }
}
