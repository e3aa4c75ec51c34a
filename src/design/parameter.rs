//! Design parameters: numeric fields of a spec's modules addressed by path, each with bounds.
//!
//! A [`Vary`] is written `MODULE.FIELD=LO..HI`, e.g. `vgt.legs.min=0.10..0.20`,
//! `elbow.length=0.1..0.3`, `slide.extensions[1]=0.05..0.2`, `vgt.legs.states=2..6`. Paths
//! name a module **definition**: a module used several times in the chain varies in every
//! place at once, two modules defined separately vary separately.
//!
//! | kind | fields |
//! |---|---|
//! | truss | `width`; `legs.min`, `legs.max`, `legs.states` (all three legs), or `left.*`, `right.*`, `diagonal.*` |
//! | revolute | `length`; `angles.min`, `angles.max`, `angles.states` (a range) or `angles[i]` (a list) |
//! | prismatic | `extensions.min`, `.max`, `.states` (a range) or `extensions[i]` (a list) |
//!
//! Varying one leg (`vgt.left.max`) of a truss written with `legs = {..}` first rewrites it as
//! the equivalent `left`, `right`, `diagonal` triple, so the other two keep their values.
//! `states` fields are integers: their bounds must be integers and the optimiser searches over
//! their values. A [`Parameter`] is a [`Vary`] resolved against a spec: its start value (the
//! spec's own), its domain checked.

use crate::error::{Error, Result};
use std::fmt;
use toml::{Table, Value};

/// The most states a varied `states` field may take (a truss of 100-state legs has 10^6 states).
pub const MAX_STATES: i64 = 100;

/// A parameter to vary, as the user wrote it: a path and bounds.
#[derive(Debug, Clone, PartialEq)]
pub struct Vary {
    /// `MODULE.FIELD`, e.g. `vgt.legs.min`.
    pub path: String,
    /// Lower bound.
    pub lo: f64,
    /// Upper bound.
    pub hi: f64,
}

impl Vary {
    /// A parameter from its path and bounds.
    pub fn new(path: impl Into<String>, lo: f64, hi: f64) -> Vary {
        Vary { path: path.into(), lo, hi }
    }

    /// Parses `PATH=LO..HI`.
    ///
    /// # Errors
    /// [`Error::InvalidValue`] naming the text when the `=` or `..` is missing, a bound is not a
    /// finite number, or the bounds are reversed or empty (`LO ≥ HI`).
    pub fn parse(text: &str) -> Result<Vary> {
        let ctx = format!("--vary {text}");
        let (path, bounds) = text
            .split_once('=')
            .ok_or_else(|| Error::invalid(&ctx, "vary", "must be PATH=LO..HI, e.g. vgt.legs.min=0.10..0.20"))?;
        let path = path.trim();
        if path.is_empty() {
            return Err(Error::invalid(&ctx, "vary", "has an empty path (expected MODULE.FIELD)"));
        }
        let (lo, hi) = bounds.split_once("..").ok_or_else(|| {
            Error::invalid(&ctx, path, format!("bounds \"{bounds}\" must be LO..HI, e.g. 0.10..0.20"))
        })?;
        let number = |s: &str, which: &str| -> Result<f64> {
            let v: f64 = s
                .trim()
                .parse()
                .map_err(|_| Error::invalid(&ctx, path, format!("{which} bound \"{}\" is not a number", s.trim())))?;
            if v.is_finite() {
                Ok(v)
            } else {
                Err(Error::invalid(&ctx, path, format!("{which} bound must be finite, got {v}")))
            }
        };
        let v = Vary { path: path.to_string(), lo: number(lo, "lower")?, hi: number(hi, "upper")? };
        v.check_order(&ctx)?;
        Ok(v)
    }

    fn check_order(&self, ctx: &str) -> Result<()> {
        if !(self.lo.is_finite() && self.hi.is_finite()) {
            return Err(Error::invalid(
                ctx,
                &self.path,
                format!("bounds must be finite, got {}..{}", self.lo, self.hi),
            ));
        }
        if self.lo > self.hi {
            return Err(Error::invalid(ctx, &self.path, format!("bounds {}..{} are reversed", self.lo, self.hi)));
        }
        if self.lo == self.hi {
            return Err(Error::invalid(
                ctx,
                &self.path,
                format!(
                    "bounds {}..{} are empty (nothing to vary; fix the value in the spec instead)",
                    self.lo, self.hi
                ),
            ));
        }
        Ok(())
    }
}

impl fmt::Display for Vary {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}={}..{}", self.path, self.lo, self.hi)
    }
}

impl std::str::FromStr for Vary {
    type Err = Error;
    fn from_str(s: &str) -> Result<Vary> {
        Vary::parse(s)
    }
}

/// One step of a path inside a module's table.
#[derive(Debug, Clone, PartialEq)]
enum Key {
    Field(String),
    Index(usize),
}

/// What values a field allows.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Domain {
    /// A length that must be positive (a truss width).
    Positive,
    /// A length that must not be negative (legs, links, extensions).
    NonNegative,
    /// Any finite value (joint angles).
    Any,
    /// A state count, an integer in `1..=MAX_STATES`.
    States,
}

impl Domain {
    fn check(&self, ctx: &str, path: &str, lo: f64, hi: f64) -> Result<()> {
        let bad = |why: String| Err(Error::invalid(ctx, path, why));
        match self {
            Domain::Positive if lo <= 0.0 => {
                bad(format!("is a width and must be positive; the bounds {lo}..{hi} allow {lo}"))
            }
            Domain::NonNegative if lo < 0.0 => {
                bad(format!("is a length and must not be negative; the bounds {lo}..{hi} allow {lo}"))
            }
            Domain::States if lo.fract() != 0.0 || hi.fract() != 0.0 => {
                bad(format!("is an integer field (a state count); the bounds {lo}..{hi} must be integers"))
            }
            Domain::States if lo < 1.0 => {
                bad(format!("is a state count and must be at least 1; the bounds {lo}..{hi} allow {lo}"))
            }
            Domain::States if hi > MAX_STATES as f64 => {
                bad(format!("is a state count; the bounds {lo}..{hi} exceed the design limit of {MAX_STATES}"))
            }
            _ => Ok(()),
        }
    }
}

/// A parameter resolved against a spec.
#[derive(Debug, Clone, PartialEq)]
pub struct Parameter {
    /// The path as written (`vgt.legs.min`).
    pub path: String,
    /// Lower bound.
    pub lo: f64,
    /// Upper bound.
    pub hi: f64,
    /// The spec's value (the optimiser's start).
    pub start: f64,
    /// What the field allows.
    pub domain: Domain,
    module: usize,
    keys: Vec<Key>,
}

impl Parameter {
    /// True for `states` fields (integers).
    pub fn is_integer(&self) -> bool {
        self.domain == Domain::States
    }

    /// The value at the normalised coordinate `u ∈ [0, 1]`: `lo + u·(hi − lo)`, or for an
    /// integer field the value whose equal-width cell of `[0, 1]` holds `u`.
    pub fn value_at(&self, u: f64) -> f64 {
        let u = u.clamp(0.0, 1.0);
        if self.is_integer() {
            let n = self.hi - self.lo + 1.0;
            (self.lo + (u * n).floor()).min(self.hi)
        } else {
            self.lo + u * (self.hi - self.lo)
        }
    }

    /// The normalised coordinate of `value` (the centre of its cell for integer fields).
    pub fn coordinate_of(&self, value: f64) -> f64 {
        if self.is_integer() {
            (value - self.lo + 0.5) / (self.hi - self.lo + 1.0)
        } else {
            (value - self.lo) / (self.hi - self.lo)
        }
    }
}

fn module_tables(spec: &Table) -> Vec<&Table> {
    match spec.get("module") {
        Some(Value::Array(a)) => a.iter().filter_map(Value::as_table).collect(),
        _ => Vec::new(),
    }
}

fn module_name(t: &Table) -> &str {
    t.get("name").and_then(Value::as_str).unwrap_or("")
}

fn number(v: &Value) -> Option<f64> {
    match v {
        Value::Float(f) => Some(*f),
        Value::Integer(i) => Some(*i as f64),
        _ => None,
    }
}

/// The numeric fields a module's table offers, as paths after the module name.
fn fields_of(t: &Table) -> Vec<String> {
    let kind = t.get("kind").and_then(Value::as_str).unwrap_or("");
    let mut out = Vec::new();
    let range_or_list = |out: &mut Vec<String>, key: &str| match t.get(key) {
        Some(Value::Array(a)) => (0..a.len()).for_each(|i| out.push(format!("{key}[{i}]"))),
        Some(Value::Table(_)) => ["min", "max", "states"].iter().for_each(|f| out.push(format!("{key}.{f}"))),
        _ => {}
    };
    match kind {
        "truss" => {
            out.push("width".into());
            for leg in ["legs", "left", "right", "diagonal"] {
                if t.get(leg).is_some() || (leg != "legs" && t.get("legs").is_some()) {
                    ["min", "max", "states"].iter().for_each(|f| out.push(format!("{leg}.{f}")));
                }
            }
        }
        "revolute" => {
            out.push("length".into());
            range_or_list(&mut out, "angles");
        }
        "prismatic" => range_or_list(&mut out, "extensions"),
        _ => {}
    }
    out
}

fn parse_keys(field: &str) -> Option<Vec<Key>> {
    let mut keys = Vec::new();
    for part in field.split('.') {
        let (name, rest) = match part.find('[') {
            Some(p) => (&part[..p], &part[p..]),
            None => (part, ""),
        };
        if name.is_empty() {
            return None;
        }
        keys.push(Key::Field(name.to_string()));
        let mut rest = rest;
        while !rest.is_empty() {
            let close = rest.find(']')?;
            if !rest.starts_with('[') {
                return None;
            }
            keys.push(Key::Index(rest[1..close].trim().parse().ok()?));
            rest = &rest[close + 1..];
        }
    }
    Some(keys)
}

fn domain_of(kind: &str, keys: &[Key]) -> Domain {
    let last = match keys.last() {
        Some(Key::Field(f)) => f.as_str(),
        _ => "",
    };
    let head = match keys.first() {
        Some(Key::Field(f)) => f.as_str(),
        _ => "",
    };
    if last == "states" {
        Domain::States
    } else if kind == "truss" && head == "width" {
        Domain::Positive
    } else if head == "angles" {
        Domain::Any
    } else {
        Domain::NonNegative
    }
}

/// Rewrites every truss in `spec` that is written with `legs = {..}` and has one of its legs
/// varied by `varies` into the equivalent `left`, `right`, `diagonal` triple.
pub(crate) fn split_legs(spec: &mut Table, varies: &[Vary]) {
    let Some(Value::Array(modules)) = spec.get_mut("module") else { return };
    for m in modules.iter_mut().filter_map(Value::as_table_mut) {
        let name = module_name(m).to_string();
        let wants = varies
            .iter()
            .any(|v| ["left", "right", "diagonal"].iter().any(|leg| v.path.starts_with(&format!("{name}.{leg}."))));
        if wants && m.get("kind").and_then(Value::as_str) == Some("truss") {
            if let Some(legs) = m.remove("legs") {
                for leg in ["left", "right", "diagonal"] {
                    m.insert(leg.into(), legs.clone());
                }
            }
        }
    }
}

/// Resolves `vary` against the spec's TOML table (after [`split_legs`]).
///
/// # Errors
/// [`Error::InvalidValue`] for an unknown module (listing the modules), an unknown or
/// non-numeric field (listing the fields the module has), bounds outside what the field
/// allows, or a start value outside the bounds.
pub(crate) fn resolve(spec: &Table, source: &str, vary: &Vary) -> Result<Parameter> {
    let ctx = format!("{source}: --vary {vary}");
    vary.check_order(&ctx)?;
    let modules = module_tables(spec);
    // The longest module name that is a prefix followed by '.' (names may hold dots).
    let found = modules
        .iter()
        .enumerate()
        .filter(|(_, t)| {
            let n = module_name(t);
            vary.path.len() > n.len() + 1 && vary.path.starts_with(n) && vary.path.as_bytes()[n.len()] == b'.'
        })
        .max_by_key(|(_, t)| module_name(t).len());
    let Some((index, table)) = found else {
        let names: Vec<&str> = modules.iter().map(|t| module_name(t)).collect();
        return Err(Error::invalid(
            &ctx,
            &vary.path,
            format!("names no module (the spec defines: {}; write MODULE.FIELD)", names.join(", ")),
        ));
    };
    let name = module_name(table);
    let field = &vary.path[name.len() + 1..];
    let fields = fields_of(table);
    let kind = table.get("kind").and_then(Value::as_str).unwrap_or("");
    let listing = || {
        if fields.is_empty() {
            format!("module \"{name}\" (kind {kind}) has no numeric fields to vary")
        } else {
            format!("module \"{name}\" (kind {kind}) has the numeric fields: {}", fields.join(", "))
        }
    };
    let keys = parse_keys(field)
        .ok_or_else(|| Error::invalid(&ctx, &vary.path, format!("is not a field path; {}", listing())))?;
    // Walk the table.
    let mut at: &Value = &Value::Table((*table).clone());
    for k in &keys {
        let next = match (k, at) {
            (Key::Field(f), Value::Table(t)) => t.get(f),
            (Key::Index(i), Value::Array(a)) => a.get(*i),
            _ => None,
        };
        at =
            next.ok_or_else(|| Error::invalid(&ctx, &vary.path, format!("is not a field of the spec; {}", listing())))?;
    }
    let start = number(at).ok_or_else(|| {
        Error::invalid(&ctx, &vary.path, format!("is not numeric (it holds {}); {}", at.type_str(), listing()))
    })?;
    if !fields.iter().any(|f| f == field) {
        return Err(Error::invalid(&ctx, &vary.path, format!("cannot be varied; {}", listing())));
    }
    let domain = domain_of(kind, &keys);
    domain.check(&ctx, &vary.path, vary.lo, vary.hi)?;
    if start < vary.lo || start > vary.hi {
        return Err(Error::invalid(
            &ctx,
            &vary.path,
            format!("the spec's value {start} (the start) lies outside the bounds {}..{}", vary.lo, vary.hi),
        ));
    }
    Ok(Parameter { path: vary.path.clone(), lo: vary.lo, hi: vary.hi, start, domain, module: index, keys })
}

/// Writes `value` into the field of `p` in `spec` (an integer for `states` fields).
pub(crate) fn assign(spec: &mut Table, p: &Parameter, value: f64) {
    let Some(Value::Array(modules)) = spec.get_mut("module") else { unreachable!("resolved against this spec") };
    let mut at = &mut modules[p.module];
    for k in &p.keys {
        at = match (k, at) {
            (Key::Field(f), Value::Table(t)) => t.get_mut(f).expect("resolved path"),
            (Key::Index(i), Value::Array(a)) => &mut a[*i],
            _ => unreachable!("resolved path"),
        };
    }
    *at = if p.is_integer() { Value::Integer(value as i64) } else { Value::Float(value) };
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec() -> Table {
        toml::from_str(
            r#"
name = "t"
[[module]]
name = "vgt"
kind = "truss"
width = 0.2
legs = { states = 4, min = 0.15, max = 0.25 }
[[module]]
name = "elbow"
kind = "revolute"
length = 0.15
angles = { states = 3, min = -0.3, max = 0.3 }
[[module]]
name = "slide"
kind = "prismatic"
extensions = [0.05, 0.1]
[[module]]
name = "tool"
kind = "table"
states = [[0.0, 0.1, 0.0]]
"#,
        )
        .unwrap()
    }

    fn err(text: &str) -> String {
        let v = match Vary::parse(text) {
            Ok(v) => v,
            Err(e) => return e.to_string(),
        };
        let mut s = spec();
        split_legs(&mut s, std::slice::from_ref(&v));
        resolve(&s, "t.toml", &v).unwrap_err().to_string()
    }

    #[test]
    fn parses_and_resolves_paths() {
        let s = spec();
        for (text, start, domain) in [
            ("vgt.legs.min=0.10..0.20", 0.15, Domain::NonNegative),
            ("vgt.width=0.1..0.3", 0.2, Domain::Positive),
            ("vgt.legs.states=2..6", 4.0, Domain::States),
            ("elbow.length=0..1", 0.15, Domain::NonNegative),
            ("elbow.angles.max=-1..1", 0.3, Domain::Any),
            ("slide.extensions[1]=0.05..0.2", 0.1, Domain::NonNegative),
        ] {
            let v: Vary = text.parse().unwrap();
            let p = resolve(&s, "t.toml", &v).unwrap();
            assert_eq!((p.start, p.domain), (start, domain), "{text}");
            let mut t = s.clone();
            assign(&mut t, &p, p.hi);
            let back = resolve(&t, "t.toml", &Vary::new(&v.path, v.lo, v.hi)).unwrap();
            assert_eq!(back.start, p.hi, "{text}");
        }
    }

    #[test]
    fn one_leg_splits_legs() {
        let v = Vary::parse("vgt.left.max=0.2..0.3").unwrap();
        let mut s = spec();
        split_legs(&mut s, std::slice::from_ref(&v));
        let p = resolve(&s, "t.toml", &v).unwrap();
        assign(&mut s, &p, 0.3);
        let m = s["module"][0].as_table().unwrap();
        assert!(m.get("legs").is_none());
        assert_eq!(number(&m["left"]["max"]), Some(0.3));
        assert_eq!(number(&m["right"]["max"]), Some(0.25));
        assert_eq!(number(&m["diagonal"]["max"]), Some(0.25));
    }

    #[test]
    fn bad_paths_and_bounds_name_the_problem() {
        for (text, needles) in [
            ("vgt.legs.min", &["PATH=LO..HI"][..]),
            ("vgt.legs.min=0.1", &["LO..HI"]),
            ("vgt.legs.min=0.1..x", &["\"x\" is not a number"]),
            ("vgt.legs.min=0.3..0.1", &["reversed"]),
            ("vgt.legs.min=0.1..0.1", &["empty"]),
            ("arm.legs.min=0.1..0.2", &["names no module", "vgt, elbow, slide, tool"]),
            (
                "vgt.colour=0.1..0.2",
                &["not a field", "width, legs.min, legs.max, legs.states, left.min", "diagonal.states"],
            ),
            ("vgt.mirrored=0..1", &["not a field"]),
            ("vgt.name=0..1", &["not numeric", "string"]),
            ("vgt.kind=0..1", &["not numeric"]),
            ("tool.states[0][0]=0..1", &["no numeric fields"]),
            ("slide.extensions[5]=0..1", &["not a field", "extensions[0], extensions[1]"]),
            ("vgt.legs.min=-0.1..0.2", &["must not be negative"]),
            ("vgt.width=0..0.3", &["must be positive"]),
            ("vgt.legs.states=0..4", &["at least 1"]),
            ("vgt.legs.states=2.5..4", &["integers"]),
            ("vgt.legs.states=2..1000", &["limit"]),
            ("vgt.legs.min=0.2..0.3", &["0.15", "outside the bounds"]),
            ("vgt=0.1..0.2", &["names no module", "MODULE.FIELD"]),
            ("vgt.=0.1..0.2", &["names no module"]),
        ] {
            let e = err(text);
            for n in needles {
                assert!(e.contains(n), "{text}: expected {n:?} in {e:?}");
            }
        }
    }

    #[test]
    fn bounds_at_the_limits_and_unchecked_varies() {
        // The start may sit on either bound.
        for text in ["vgt.legs.min=0.15..0.2", "vgt.legs.min=0.1..0.15"] {
            assert_eq!(resolve(&spec(), "t.toml", &Vary::parse(text).unwrap()).unwrap().start, 0.15, "{text}");
        }
        // A state count may range over exactly 1..=MAX_STATES.
        let v = Vary::parse(&format!("vgt.legs.states=1..{MAX_STATES}")).unwrap();
        assert_eq!(v.to_string(), "vgt.legs.states=1..100");
        let p = resolve(&spec(), "t.toml", &v).unwrap();
        assert_eq!((p.lo, p.hi), (1.0, 100.0));
        // `Vary::new` does not check; `resolve` does, naming the vary as written.
        for (lo, hi) in [(f64::NAN, 0.3), (0.1, f64::INFINITY)] {
            let e = resolve(&spec(), "t.toml", &Vary::new("vgt.width", lo, hi)).unwrap_err().to_string();
            assert!(e.contains("must be finite") && e.contains(&format!("--vary vgt.width={lo}..{hi}")), "{e}");
        }
    }

    #[test]
    fn integer_cells_are_equal_width() {
        let v = Vary::parse("vgt.legs.states=2..5").unwrap();
        let p = resolve(&spec(), "t.toml", &v).unwrap();
        let vals: Vec<f64> = [0.0, 0.24, 0.26, 0.49, 0.51, 0.99, 1.0].iter().map(|&u| p.value_at(u)).collect();
        assert_eq!(vals, [2.0, 2.0, 3.0, 3.0, 4.0, 5.0, 5.0]);
        assert_eq!(p.value_at(p.coordinate_of(4.0)), 4.0);
        // Each value sits at the centre of its cell.
        let centres: Vec<f64> = (2..=5).map(|v| p.coordinate_of(v as f64)).collect();
        assert_eq!(centres, [0.125, 0.375, 0.625, 0.875]);
        let q = resolve(&spec(), "t.toml", &Vary::parse("vgt.width=0.1..0.3").unwrap()).unwrap();
        assert!((q.value_at(q.coordinate_of(0.2)) - 0.2).abs() < 1e-15);
    }
}
