//! Spec files: a manipulator described in TOML (a public interface; every key documented).
//!
//! ```toml
//! name = "paper-section-4"       # required: names the outputs
//! [grid]                          # optional; defaults dx = dy = 0.05, angles = 50
//! dx = 0.05                       # bin width in x (length units, > 0)
//! dy = 0.05                       # bin width in y (length units, > 0)
//! angles = 50                     # angle bins over the full turn (≥ 1)
//!
//! [[module]]                      # one table per module definition
//! name = "vgt"                    # required, unique
//! kind = "truss"                  # truss | revolute | prismatic | table
//! width = 0.2                     # truss: base and top width (> 0)
//! legs = { states = 4, min = 0.15, max = 0.25 }   # truss: all three legs alike, or
//! # left = {..}, right = {..}, diagonal = {..}    # one setting per leg (all three required)
//! # mirrored = false              # truss: diagonal |TL − BR| instead of |TR − BL|
//!
//! [[module]]
//! name = "elbow"
//! kind = "revolute"
//! length = 0.15                   # revolute: link length (≥ 0)
//! angles = [-0.3, 0.0, 0.3]       # revolute: joint angles in radians, or {states, min, max}
//!
//! [[module]]
//! name = "slide"
//! kind = "prismatic"
//! extensions = [0.05, 0.1]        # prismatic: extensions (≥ 0), or {states, min, max}
//!
//! [[module]]
//! name = "custom"
//! kind = "table"
//! states = [[0.0, 0.1, 0.0]]      # table: (x, y, theta) rows, or
//! # file = "states.csv"           # a CSV file (x,y,theta per line, relative to the spec;
//!                                 # blank lines and lines starting with # are skipped)
//!
//! [[chain]]                       # the chain, base first; optional: without it every
//! module = "vgt"                  # module is used once, in the order defined
//! count = 8                       # repetitions (≥ 1, default 1)
//! ```
//!
//! A value range `{ states = K, min = a, max = b }` means the K values `a + s·(b − a)/(K − 1)`.

use crate::error::{Error, Result};
use crate::grid::Spacing;
use crate::manipulator::{Chain, Module, linspace};
use crate::se2::Pose;
use serde::Deserialize;
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// Most modules a chain may have in all (over every `[[chain]]` entry): position bounds cost
/// up to `states × 1024` operations a module ([`Chain::position_bounds`]), so this keeps
/// `info` within seconds.
pub const MAX_CHAIN_MODULES: usize = 10_000;

/// Most states one module may have (a truss has `left × right × diagonal` states).
pub const MAX_MODULE_STATES: usize = 1 << 20;

/// Largest spec file read, in bytes (16 MiB).
pub const MAX_SPEC_BYTES: u64 = 16 << 20;

/// Largest CSV state table read, in bytes (256 MiB).
pub const MAX_TABLE_BYTES: u64 = 256 << 20;

/// The spec of the paper's Section 4 manipulator, built into the binary.
pub const PAPER_SECTION_4: &str = include_str!("../examples/paper-section-4.toml");

/// A parsed, validated spec.
#[derive(Debug, Clone)]
pub struct Spec {
    /// The spec's name.
    pub name: String,
    /// The bin spacing.
    pub spacing: Spacing,
    /// The module definitions, in order.
    pub modules: Vec<Arc<Module>>,
    /// The chain, base first.
    pub chain: Chain,
    /// Where the spec came from (a path, or `<built-in ...>`).
    pub source: String,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSpec {
    name: String,
    /// Checked by [`crate::spatial::spec::space_of`] before parsing.
    #[serde(default, rename = "space")]
    _space: Option<String>,
    grid: Option<RawGrid>,
    #[serde(default)]
    module: Vec<RawModule>,
    #[serde(default)]
    chain: Vec<RawChain>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawGrid {
    dx: Option<f64>,
    dy: Option<f64>,
    angles: Option<i64>,
}

#[derive(Deserialize, Clone, Copy)]
#[serde(deny_unknown_fields)]
struct RawRange {
    states: i64,
    min: f64,
    max: f64,
}

#[derive(Deserialize, Clone)]
#[serde(untagged)]
enum RawValues {
    List(Vec<f64>),
    Range(RawRange),
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawModule {
    name: String,
    kind: String,
    width: Option<f64>,
    legs: Option<RawRange>,
    left: Option<RawRange>,
    right: Option<RawRange>,
    diagonal: Option<RawRange>,
    mirrored: Option<bool>,
    length: Option<f64>,
    angles: Option<RawValues>,
    extensions: Option<RawValues>,
    states: Option<Vec<Vec<f64>>>,
    file: Option<PathBuf>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawChain {
    module: String,
    count: Option<i64>,
}

fn finite(ctx: &str, field: &str, v: f64) -> Result<f64> {
    if v.is_finite() { Ok(v) } else { Err(Error::invalid(ctx, field, format!("must be finite, got {v}"))) }
}

fn positive(ctx: &str, field: &str, v: f64) -> Result<f64> {
    finite(ctx, field, v)?;
    if v > 0.0 { Ok(v) } else { Err(Error::invalid(ctx, field, format!("must be positive, got {v}"))) }
}

fn range_values(ctx: &str, field: &str, r: RawRange, nonneg: bool) -> Result<Vec<f64>> {
    if r.states < 1 {
        return Err(Error::invalid(ctx, format!("{field}.states"), format!("must be at least 1, got {}", r.states)));
    }
    finite(ctx, &format!("{field}.min"), r.min)?;
    finite(ctx, &format!("{field}.max"), r.max)?;
    if r.min > r.max {
        return Err(Error::invalid(ctx, field, format!("has min = {} > max = {}", r.min, r.max)));
    }
    if nonneg && r.min < 0.0 {
        return Err(Error::invalid(
            ctx,
            format!("{field}.min"),
            format!("is a length and must not be negative, got {}", r.min),
        ));
    }
    if r.states > 1_000_000 {
        return Err(Error::invalid(
            ctx,
            format!("{field}.states"),
            format!("{} states is more than the limit of 1000000", r.states),
        ));
    }
    Ok(linspace(r.states as usize, r.min, r.max))
}

fn values(ctx: &str, field: &str, v: RawValues, nonneg: bool) -> Result<Vec<f64>> {
    match v {
        RawValues::Range(r) => range_values(ctx, field, r, nonneg),
        RawValues::List(list) => {
            if list.is_empty() {
                return Err(Error::invalid(ctx, field, "must hold at least one value (zero states)"));
            }
            for (i, &x) in list.iter().enumerate() {
                finite(ctx, &format!("{field}[{i}]"), x)?;
                if nonneg && x < 0.0 {
                    return Err(Error::invalid(
                        ctx,
                        format!("{field}[{i}]"),
                        format!("is a length and must not be negative, got {x}"),
                    ));
                }
            }
            if list.len() > MAX_MODULE_STATES {
                return Err(Error::invalid(
                    ctx,
                    field,
                    format!("holds {} values, more than the limit of {MAX_MODULE_STATES}", list.len()),
                ));
            }
            Ok(list)
        }
    }
}

/// The spec field that sets a module's geometry, for messages.
fn geometry_field(kind: &crate::manipulator::ModuleKind) -> &'static str {
    match kind {
        crate::manipulator::ModuleKind::Truss { .. } => "legs",
        crate::manipulator::ModuleKind::Revolute { .. } => "length",
        crate::manipulator::ModuleKind::Prismatic => "extensions",
        crate::manipulator::ModuleKind::Table => "states",
    }
}

/// Refuses chains reaching beyond [`crate::grid::MAX_INDEX`] bins (modules' reaches summed, over
/// `min(dx, dy)`), naming the module (and field) reaching farthest, the first on a tie. `O(states)`.
fn check_reach(source: &str, spacing: Spacing, chain: &Chain) -> Result<()> {
    let reach = |m: &Module| m.states.iter().map(|p| p.x.hypot(p.y)).fold(0.0f64, f64::max);
    let mut total = 0.0f64;
    let mut worst: Option<(&Module, f64)> = None;
    for m in &chain.modules {
        let r = reach(m);
        total += r;
        if worst.is_none_or(|(_, w)| r > w) {
            worst = Some((m, r));
        }
    }
    let d = spacing.dx.min(spacing.dy);
    let bins = total / d;
    let fits = bins <= crate::grid::MAX_INDEX as f64; // false for NaN
    if !fits {
        let (m, r) = worst.expect("a chain that reaches anywhere has a module");
        return Err(Error::invalid(
            format!("{source}: module \"{}\"", m.name),
            geometry_field(&m.kind),
            format!(
                "reaches {r:e} from the module's base; the chain of {} modules reaches up to {total:e}, \
                 {bins:.3e} bins of {d} from the origin, beyond the supported 2^40 bins \
                 (use smaller values or a coarser [grid])",
                chain.len()
            ),
        ));
    }
    Ok(())
}

/// Keys each kind accepts (besides `name` and `kind`).
fn allowed_keys(kind: &str) -> Option<&'static [&'static str]> {
    Some(match kind {
        "truss" => &["width", "legs", "left", "right", "diagonal", "mirrored"],
        "revolute" => &["length", "angles"],
        "prismatic" => &["extensions"],
        "table" => &["states", "file"],
        _ => return None,
    })
}

impl RawModule {
    fn present_keys(&self) -> Vec<&'static str> {
        let mut k = Vec::new();
        let mut add = |b: bool, name| {
            if b {
                k.push(name)
            }
        };
        add(self.width.is_some(), "width");
        add(self.legs.is_some(), "legs");
        add(self.left.is_some(), "left");
        add(self.right.is_some(), "right");
        add(self.diagonal.is_some(), "diagonal");
        add(self.mirrored.is_some(), "mirrored");
        add(self.length.is_some(), "length");
        add(self.angles.is_some(), "angles");
        add(self.extensions.is_some(), "extensions");
        add(self.states.is_some(), "states");
        add(self.file.is_some(), "file");
        k
    }

    fn build(self, file_ctx: &str, base_dir: &Path) -> Result<Module> {
        let ctx = format!("{file_ctx}: module \"{}\"", self.name);
        let Some(allowed) = allowed_keys(&self.kind) else {
            return Err(Error::invalid(
                &ctx,
                "kind",
                format!("unknown kind \"{}\" (expected truss, revolute, prismatic or table)", self.kind),
            ));
        };
        if let Some(bad) = self.present_keys().into_iter().find(|k| !allowed.contains(k)) {
            return Err(Error::invalid(
                &ctx,
                bad,
                format!("is not a key of kind \"{}\" (its keys: {})", self.kind, allowed.join(", ")),
            ));
        }
        let missing = |field: &str| Error::invalid(&ctx, field, format!("is required for kind \"{}\"", self.kind));
        match self.kind.as_str() {
            "truss" => {
                let width = positive(&ctx, "width", self.width.ok_or_else(|| missing("width"))?)?;
                let (l, r, d) = match (self.legs, self.left, self.right, self.diagonal) {
                    (Some(all), None, None, None) => {
                        let v = range_values(&ctx, "legs", all, true)?;
                        (v.clone(), v.clone(), v)
                    }
                    (None, Some(l), Some(r), Some(d)) => (
                        range_values(&ctx, "left", l, true)?,
                        range_values(&ctx, "right", r, true)?,
                        range_values(&ctx, "diagonal", d, true)?,
                    ),
                    (Some(_), ..) => {
                        return Err(Error::invalid(&ctx, "legs", "cannot be combined with left/right/diagonal"));
                    }
                    _ => {
                        return Err(Error::invalid(
                            &ctx,
                            "legs",
                            "is required for kind \"truss\" (or all three of left, right, diagonal)",
                        ));
                    }
                };
                let n = l.len() as u128 * r.len() as u128 * d.len() as u128;
                if n > MAX_MODULE_STATES as u128 {
                    return Err(Error::invalid(
                        &ctx,
                        "legs",
                        format!(
                            "give {n} states (left × right × diagonal), more than the limit of {MAX_MODULE_STATES}"
                        ),
                    ));
                }
                Module::truss(self.name.clone(), width, &l, &r, &d, self.mirrored.unwrap_or(false)).map_err(|e| match e
                {
                    Error::InfeasibleTruss { module, left, right, diagonal, width, reason, .. } => {
                        Error::InfeasibleTruss {
                            context: format!("{file_ctx}: "),
                            module,
                            left,
                            right,
                            diagonal,
                            width,
                            reason,
                        }
                    }
                    e => e,
                })
            }
            "revolute" => {
                let length = finite(&ctx, "length", self.length.ok_or_else(|| missing("length"))?)?;
                if length < 0.0 {
                    return Err(Error::invalid(&ctx, "length", format!("must not be negative, got {length}")));
                }
                let angles = values(&ctx, "angles", self.angles.ok_or_else(|| missing("angles"))?, false)?;
                Module::revolute(self.name, length, &angles)
            }
            "prismatic" => {
                let ext = values(&ctx, "extensions", self.extensions.ok_or_else(|| missing("extensions"))?, true)?;
                Module::prismatic(self.name, &ext)
            }
            _ => {
                let states = match (self.states, self.file) {
                    (Some(rows), None) => table_rows(&ctx, rows)?,
                    (None, Some(file)) => read_states_csv(&base_dir.join(file))
                        .map_err(|e| Error::invalid(&ctx, "file", e.to_string()))?,
                    (Some(_), Some(_)) => return Err(Error::invalid(&ctx, "states", "cannot be combined with file")),
                    (None, None) => {
                        return Err(Error::invalid(&ctx, "states", "is required for kind \"table\" (or file)"));
                    }
                };
                Module::new(self.name, crate::manipulator::ModuleKind::Table, states)
            }
        }
    }
}

fn table_rows(ctx: &str, rows: Vec<Vec<f64>>) -> Result<Vec<Pose>> {
    if rows.is_empty() {
        return Err(Error::invalid(ctx, "states", "must hold at least one state (zero states)"));
    }
    rows.iter()
        .enumerate()
        .map(|(i, r)| {
            if r.len() != 3 {
                return Err(Error::invalid(
                    ctx,
                    format!("states[{i}]"),
                    format!("must be [x, y, theta], got {} values", r.len()),
                ));
            }
            for (name, v) in ["x", "y", "theta"].iter().zip(r) {
                finite(ctx, &format!("states[{i}].{name}"), *v)?;
            }
            Ok(Pose::new(r[0], r[1], r[2]))
        })
        .collect()
}

/// True for the one header line a state table may start with: the names `x, y, theta`
/// (any case, `θ` for theta), comma separated.
fn is_header(fields: &[&str]) -> bool {
    let names: Vec<String> = fields.iter().map(|f| f.to_lowercase()).collect();
    names.len() == 3 && names[0] == "x" && names[1] == "y" && (names[2] == "theta" || names[2] == "θ")
}

/// Reads a CSV table of states: `x,y,theta` per line; blank lines and lines starting with `#`
/// are skipped, a UTF-8 byte order mark is ignored, and the first line may be the header
/// `x,y,theta` (recognised by its names, never guessed from a failed parse: any other line
/// that is not three numbers is an error).
///
/// # Errors
/// [`Error::Io`] when the file cannot be read, exceeds [`MAX_TABLE_BYTES`] or is not UTF-8;
/// [`Error::Parse`] with the path and line number of the first bad line.
pub fn read_states_csv(path: &Path) -> Result<Vec<Pose>> {
    let text = crate::input::read_text(path, MAX_TABLE_BYTES)?;
    let text = text.strip_prefix('\u{feff}').unwrap_or(&text);
    let mut out = Vec::new();
    let mut first = true;
    for (n, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let fields: Vec<&str> = line.split(',').map(str::trim).collect();
        let parsed: Option<Vec<f64>> = fields.iter().map(|f| f.parse().ok()).collect();
        let bad =
            |reason: String| Error::Parse { path: path.to_path_buf(), message: format!("line {}: {reason}", n + 1) };
        let is_first = std::mem::replace(&mut first, false);
        if out.len() >= MAX_MODULE_STATES {
            return Err(bad(format!("more than the limit of {MAX_MODULE_STATES} states")));
        }
        match parsed {
            None if is_first && is_header(&fields) => continue,
            None => {
                return Err(bad(format!(
                    "expected three numbers x,y,theta (or the header x,y,theta on the first line), got \"{line}\""
                )));
            }
            Some(v) if v.len() != 3 => return Err(bad(format!("expected 3 fields x,y,theta, got {}", v.len()))),
            Some(v) if v.iter().any(|x| !x.is_finite()) => {
                return Err(bad(format!("values must be finite, got \"{line}\"")));
            }
            Some(v) => out.push(Pose::new(v[0], v[1], v[2])),
        }
    }
    if out.is_empty() {
        return Err(Error::Parse { path: path.to_path_buf(), message: "holds no states (zero states)".into() });
    }
    Ok(out)
}

impl Spec {
    /// Reads and validates a spec file (at most [`MAX_SPEC_BYTES`]).
    ///
    /// # Errors
    /// As [`Spec::parse`], plus [`Error::Io`] when the file cannot be read, is larger than
    /// [`MAX_SPEC_BYTES`] or is not UTF-8.
    pub fn from_file(path: &Path) -> Result<Spec> {
        let text = crate::input::read_text(path, MAX_SPEC_BYTES)?;
        let base = path.parent().unwrap_or(Path::new("."));
        Spec::parse(&text, &path.display().to_string(), base)
    }

    /// The paper's Section 4 manipulator (8 truss modules, 4^24 configurations).
    ///
    /// # Panics
    /// Never: the built-in spec is valid (a unit test parses it).
    pub fn paper() -> Spec {
        Spec::parse(PAPER_SECTION_4, "<built-in paper-section-4>", Path::new(".")).expect("the built-in spec is valid")
    }

    /// Parses a spec from text; `source` names it in messages, `base_dir` resolves `file` keys.
    ///
    /// # Errors
    /// [`Error::Parse`] for bad TOML, unknown or missing keys and wrong types (with the line);
    /// [`Error::InvalidValue`] naming the module and field for values out of their domain
    /// (including coordinates too far for the grid's index range, more than
    /// [`MAX_MODULE_STATES`] states or [`MAX_CHAIN_MODULES`] modules); [`Error::UnknownModule`]
    /// and [`Error::InfeasibleTruss`].
    pub fn parse(text: &str, source: &str, base_dir: &Path) -> Result<Spec> {
        use crate::spatial::spec::{Space, space_of};
        if space_of(text, source)? == Space::Se3 {
            return Err(Error::invalid(
                source,
                "space",
                "is \"SE3\": a spatial spec, which this command does not take (spatial specs go to info, enumerate, sample, workspace and compare; spatial results to diff)",
            ));
        }
        let raw: RawSpec = toml::from_str(text)
            .map_err(|e| Error::Parse { path: PathBuf::from(source), message: e.to_string().trim_end().to_string() })?;
        let spacing = match raw.grid {
            None => Spacing::default(),
            Some(g) => {
                let d = Spacing::default();
                let angles = g.angles.unwrap_or(d.angles as i64);
                if !(1..=100_000).contains(&angles) {
                    return Err(Error::invalid(
                        format!("{source}: [grid]"),
                        "angles",
                        format!("must be in 1..=100000, got {angles}"),
                    ));
                }
                Spacing { dx: g.dx.unwrap_or(d.dx), dy: g.dy.unwrap_or(d.dy), angles: angles as usize }
            }
        };
        spacing.validate(&format!("{source}: [grid]"))?;
        let mut modules = Vec::new();
        let mut by_name: HashMap<String, Arc<Module>> = HashMap::new();
        for m in raw.module {
            if by_name.contains_key(&m.name) {
                return Err(Error::invalid(format!("{source}: module \"{}\"", m.name), "name", "is defined twice"));
            }
            let built = Arc::new(m.build(source, base_dir)?);
            by_name.insert(built.name.clone(), built.clone());
            modules.push(built);
        }
        if modules.is_empty() {
            return Err(Error::Parse { path: PathBuf::from(source), message: "defines no [[module]]".into() });
        }
        let chain = if raw.chain.is_empty() {
            Chain::new(modules.clone())
        } else {
            let mut list = Vec::new();
            for (idx, c) in raw.chain.iter().enumerate() {
                let m = by_name.get(&c.module).ok_or_else(|| Error::UnknownModule {
                    context: source.to_string(),
                    index: idx + 1,
                    module: c.module.clone(),
                    defined: modules.iter().map(|m| m.name.as_str()).collect::<Vec<_>>().join(", "),
                })?;
                let count = c.count.unwrap_or(1);
                if !(1..=1_000_000).contains(&count) {
                    return Err(Error::invalid(
                        format!("{source}: chain entry {}", idx + 1),
                        "count",
                        format!("must be in 1..=1000000, got {count}"),
                    ));
                }
                if list.len() + count as usize > MAX_CHAIN_MODULES {
                    return Err(Error::invalid(
                        format!("{source}: chain entry {}", idx + 1),
                        "count",
                        format!("brings the chain past the limit of {MAX_CHAIN_MODULES} modules in all"),
                    ));
                }
                list.extend(std::iter::repeat_n(m.clone(), count as usize));
            }
            Chain::new(list)
        };
        check_reach(source, spacing, &chain)?;
        Ok(Spec { name: raw.name, spacing, modules, chain, source: source.to_string() })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<Spec> {
        Spec::parse(text, "t.toml", Path::new("."))
    }

    /// Every limit of a value range or list at its boundary: the last accepted value and the
    /// first refused one (cargo-mutants found `<` / `<=` and `>` / `>=` swaps here that no test
    /// saw, docs/mutants.md).
    #[test]
    fn value_limits_hold_at_their_boundaries() {
        let range = |states, min, max| RawRange { states, min, max };
        // States: 1 and 1000000 accepted, 0 and 1000001 refused.
        assert_eq!(range_values("m", "legs", range(1, 0.2, 0.2), true).unwrap(), vec![0.2]);
        assert_eq!(range_values("m", "legs", range(1_000_000, 0.0, 1.0), true).unwrap().len(), 1_000_000);
        assert!(range_values("m", "legs", range(0, 0.2, 0.3), true).is_err());
        assert!(range_values("m", "legs", range(1_000_001, 0.2, 0.3), true).is_err());
        // min = max accepted, min > max refused; a length of exactly 0 accepted, below refused.
        assert_eq!(range_values("m", "legs", range(3, 0.5, 0.5), true).unwrap(), vec![0.5; 3]);
        assert!(range_values("m", "legs", range(3, 0.5, 0.4), true).is_err());
        assert_eq!(range_values("m", "legs", range(2, 0.0, 1.0), true).unwrap(), vec![0.0, 1.0]);
        assert!(range_values("m", "legs", range(2, -1e-12, 1.0), true).is_err());
        assert_eq!(range_values("m", "angles", range(2, -1.0, 1.0), false).unwrap(), vec![-1.0, 1.0]);
        // Lists: exactly MAX_MODULE_STATES values accepted, one more refused; 0 is a length.
        assert_eq!(
            values("m", "e", RawValues::List(vec![0.0; MAX_MODULE_STATES]), true).unwrap().len(),
            MAX_MODULE_STATES
        );
        assert!(values("m", "e", RawValues::List(vec![0.0; MAX_MODULE_STATES + 1]), true).is_err());
        // Positive: the smallest positive value accepted, 0 refused.
        assert_eq!(positive("grid", "dx", f64::MIN_POSITIVE).unwrap(), f64::MIN_POSITIVE);
        assert!(positive("grid", "dx", 0.0).is_err());
    }

    #[test]
    fn paper_spec() {
        let s = Spec::paper();
        assert_eq!(s.chain.len(), 8);
        assert_eq!(s.chain.configurations().exact, Some(1u128 << 48));
        assert_eq!(s.modules[0].len(), 64);
    }

    #[test]
    fn errors_name_the_problem() {
        let base = "name = \"x\"\n[[module]]\nname = \"m\"\nkind = \"revolute\"\n";
        let cases = [
            (format!("{base}length = 0.1\nangles = [0.0]\ncolour = 1\n"), "colour"),
            (format!("{base}angles = [0.0]\n"), "length"),
            (format!("{base}length = -0.1\nangles = [0.0]\n"), "negative"),
            (format!("{base}length = nan\nangles = [0.0]\n"), "finite"),
            (format!("{base}length = 0.1\nangles = []\n"), "zero states"),
            (format!("{base}length = 0.1\nangles = {{ states = 3, min = 1.0, max = 0.0 }}\n"), "min = 1 > max = 0"),
            (format!("{base}length = 0.1\nangles = {{ states = 0, min = 0.0, max = 1.0 }}\n"), "states"),
            (format!("{base}length = \"long\"\nangles = [0.0]\n"), "length"),
            (format!("{base}length = 0.1\nangles = [0.0]\n[[chain]]\nmodule = \"q\"\n"), "unknown module \"q\""),
            (format!("{base}length = 0.1\nwidth = 0.2\nangles = [0.0]\n"), "width"),
        ];
        for (text, needle) in cases {
            let e = parse(&text).unwrap_err().to_string();
            assert!(e.contains(needle), "expected {needle:?} in {e:?}");
        }
        // Unknown keys report the line.
        let e = parse(&format!("{base}length = 0.1\nangles = [0.0]\ncolour = 1\n")).unwrap_err().to_string();
        assert!(e.contains("line 7"), "{e}");
    }

    /// Issue 8, defect 1: coordinates whose bin index overflows are refused naming the field.
    #[test]
    fn far_reaching_modules_are_refused_with_the_field() {
        let cases = [
            ("kind = \"prismatic\"\nextensions = [0.0, 1e19]", "extensions"),
            ("kind = \"prismatic\"\nextensions = [0.0, 1e18]", "extensions"),
            ("kind = \"table\"\nstates = [[1e300, -1e300, 0.0], [0.0, 0.0, 0.0]]", "states"),
            ("kind = \"table\"\nstates = [[1e300, 0, 0], [-1e300, 0, 0]]", "states"),
            ("kind = \"revolute\"\nlength = 1e300\nangles = [0.0, 1.0]", "length"),
        ];
        for (module, field) in cases {
            let e = parse(&format!("name = \"x\"\n[[module]]\nname = \"m\"\n{module}\n")).unwrap_err().to_string();
            assert!(e.contains(&format!("`{field}`")) && e.contains("2^40"), "{module}: {e}");
        }
        // Issue 8, defect 2: a tiny dx (NaN bin volume) is refused at the spec.
        let e = parse(
            "name = \"x\"\n[grid]\ndx = 1e-300\n[[module]]\nname = \"m\"\nkind = \"prismatic\"\nextensions = [0.1]\n",
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("dx"), "{e}");
        // Chains and modules past their size limits.
        let e = parse("name = \"x\"\n[[module]]\nname = \"m\"\nkind = \"prismatic\"\nextensions = [0.1]\n[[chain]]\nmodule = \"m\"\ncount = 1000000\n[[chain]]\nmodule = \"m\"\ncount = 1\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("chain entry 1") && e.contains("10000 modules"), "{e}");
        let e = parse("name = \"x\"\n[[module]]\nname = \"m\"\nkind = \"truss\"\nwidth = 0.2\nlegs = { states = 1000, min = 0.15, max = 0.25 }\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("`legs`") && e.contains("1000000000 states"), "{e}");
    }

    /// The reach check at its limit: a chain reaching exactly `MAX_INDEX` bins of the smaller
    /// width passes, a little farther is refused, and the error names the module reaching
    /// farthest, the first of two equal ones (cargo-mutants: `r > w` made `==`, `<`, `>=`, and
    /// `total / d` made `total * d`, passed every earlier test, docs/mutants.md).
    #[test]
    fn reach_limit_holds_at_its_boundary_and_names_the_farthest_module() {
        let limit = crate::grid::MAX_INDEX as f64;
        let spacing = Spacing { dx: 0.5, dy: 0.25, angles: 36 };
        let prismatic = |name: &str, reach: f64| Arc::new(Module::prismatic(name, &[0.0, reach]).unwrap());
        // Reaches of 1, 3, 3 and 1 units of `0.25 · limit / 8` (powers of two, so exact): exactly
        // `limit` bins of 0.25 in all.
        let unit = 0.25 * limit / 8.0;
        let chain = |scale: f64| {
            Chain::new(vec![
                prismatic("a", unit * scale),
                prismatic("b", 3.0 * unit * scale),
                prismatic("c", 3.0 * unit * scale),
                prismatic("d", unit * scale),
            ])
        };
        check_reach("t.toml", spacing, &chain(1.0)).unwrap();
        let e = check_reach("t.toml", spacing, &chain(1.0 + 1e-9)).unwrap_err().to_string();
        assert!(e.contains("t.toml: module \"b\"") && e.contains("`extensions`") && e.contains("2^40"), "{e}");
        // Three times the reach on a grid four times coarser fits.
        check_reach("t.toml", Spacing { dx: 1.0, dy: 1.0, angles: 36 }, &chain(3.0)).unwrap();
    }

    /// A truss takes `legs` or all three of `left`, `right`, `diagonal`: both together are
    /// refused as such, not as a missing `legs` (cargo-mutants: the arm that says so could
    /// be deleted unseen, docs/mutants.md).
    #[test]
    fn truss_legs_and_per_leg_ranges_do_not_mix() {
        let truss = "name = \"x\"\n[[module]]\nname = \"m\"\nkind = \"truss\"\nwidth = 0.2\n";
        let range = "{ states = 2, min = 0.15, max = 0.25 }";
        let e = parse(&format!("{truss}legs = {range}\nleft = {range}\n")).unwrap_err().to_string();
        assert!(e.contains("`legs`") && e.contains("cannot be combined with left/right/diagonal"), "{e}");
        let e = parse(&format!("{truss}left = {range}\nright = {range}\n")).unwrap_err().to_string();
        assert!(e.contains("`legs`") && e.contains("is required"), "{e}");
    }

    /// Module limits at their boundary: a truss of exactly `MAX_MODULE_STATES` states (1024 ×
    /// 1024 × 1) and a revolute link of length exactly 0 are accepted (cargo-mutants: `>=` and
    /// `<=` there passed every earlier test, docs/mutants.md).
    #[test]
    fn module_limits_hold_at_their_boundaries() {
        let truss = "name = \"x\"\n[[module]]\nname = \"m\"\nkind = \"truss\"\nwidth = 0.2\n";
        let legs = |n: usize| format!("{{ states = {n}, min = 0.15, max = 0.25 }}");
        let text = format!(
            "{truss}left = {}\nright = {}\ndiagonal = {{ states = 1, min = 0.25, max = 0.25 }}\n",
            legs(1024),
            legs(1024)
        );
        assert_eq!(parse(&text).unwrap().modules[0].len(), MAX_MODULE_STATES);
        let text = format!(
            "{truss}left = {}\nright = {}\ndiagonal = {{ states = 2, min = 0.24, max = 0.25 }}\n",
            legs(1024),
            legs(1024)
        );
        assert!(parse(&text).unwrap_err().to_string().contains("more than the limit"));
        let link = "name = \"x\"\n[[module]]\nname = \"m\"\nkind = \"revolute\"\nangles = [0.0, 1.0]\n";
        assert_eq!(parse(&format!("{link}length = 0.0\n")).unwrap().modules[0].states[1].x, 0.0);
        assert!(parse(&format!("{link}length = -1e-300\n")).is_err());
    }

    /// cargo-mutants (issue 14, `442:24`, `443:24`): a row of other than three fields, or with a
    /// non-finite value, is refused by its own message on its own line (a short row used to be
    /// one guard away from an index panic; a non-finite one from `Module::new`'s message).
    #[test]
    fn csv_rows_of_the_wrong_width_or_with_non_finite_values_are_refused_by_name() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("s.csv");
        for (text, want) in [
            ("0.1,0,0\n0.2,0\n", "line 2: expected 3 fields x,y,theta, got 2"),
            ("0.1,0,0\n0.2,0,0,0\n", "line 2: expected 3 fields x,y,theta, got 4"),
            ("0.1,0,0\n0.2,inf,0\n", "line 2: values must be finite"),
            ("0.1,0,NaN\n", "line 1: values must be finite"),
        ] {
            std::fs::write(&p, text).unwrap();
            let e = read_states_csv(&p).unwrap_err().to_string();
            assert!(e.contains("s.csv") && e.contains(want), "{text:?}: {e}");
        }
    }

    /// cargo-mutants (issue 14, `530:32`, `542:48`): a chain of exactly [`MAX_CHAIN_MODULES`]
    /// modules is accepted and one more refused; an unknown module's chain entry is numbered
    /// from 1, as the file's reader counts.
    #[test]
    fn chain_limit_holds_at_its_boundary_and_entries_are_numbered_from_one() {
        let link = "name = \"x\"\n[[module]]\nname = \"m\"\nkind = \"revolute\"\nlength = 0.0\nangles = [0.0, 1.0]\n";
        let entry = |module: &str, count: usize| format!("[[chain]]\nmodule = \"{module}\"\ncount = {count}\n");
        let two = |a: usize, b: usize| format!("{link}{}{}", entry("m", a), entry("m", b));
        assert_eq!(parse(&two(MAX_CHAIN_MODULES - 1, 1)).unwrap().chain.len(), MAX_CHAIN_MODULES);
        let e = parse(&two(MAX_CHAIN_MODULES, 1)).unwrap_err().to_string();
        assert!(e.contains("chain entry 2") && e.contains("past the limit"), "{e}");
        match parse(&format!("{link}{}{}", entry("m", 1), entry("n", 1))) {
            Err(Error::UnknownModule { index, module, .. }) => assert_eq!((index, module.as_str()), (2, "n")),
            other => panic!("expected UnknownModule, got {other:?}"),
        }
    }

    /// Issue 8, defect 12: a BOM or a typo in the first row is not taken for a header.
    #[test]
    fn csv_headers_are_recognised_explicitly() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("s.csv");
        std::fs::write(&p, "\u{feff}0.1,0,0\n0.2,0,0\n").unwrap();
        assert_eq!(read_states_csv(&p).unwrap().len(), 2, "a BOM is skipped, the row kept");
        std::fs::write(&p, "\u{feff}x, y, theta\n0.1,0,0\n0.2,0,0\n").unwrap();
        assert_eq!(read_states_csv(&p).unwrap().len(), 2);
        std::fs::write(&p, "0.1,0,0o\n0.2,0,0\n").unwrap();
        let e = read_states_csv(&p).unwrap_err().to_string();
        assert!(e.contains("s.csv") && e.contains("line 1"), "{e}");
        std::fs::write(&p, "x,y,z\n0.2,0,0\n").unwrap();
        assert!(read_states_csv(&p).unwrap_err().to_string().contains("line 1"));
    }

    #[test]
    fn infeasible_truss_in_spec() {
        let t = "name = \"x\"\n[[module]]\nname = \"bad\"\nkind = \"truss\"\nwidth = 0.2\nlegs = { states = 2, min = 0.01, max = 0.02 }\n";
        let e = parse(t).unwrap_err().to_string();
        assert!(e.contains("bad") && e.contains("0.01"), "{e}");
    }
}
