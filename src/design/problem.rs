//! A design problem: a spec as an editable TOML table plus the parameters that may change.
//!
//! Candidates are made by writing values into the table and parsing it again with
//! [`Spec::parse`], so a candidate is validated exactly like a spec file. Relative `file` keys
//! (table modules read from CSV) are made absolute first, so `design.toml` runs from anywhere.

use super::parameter::{Parameter, Vary, assign, resolve, split_legs};
use crate::error::{Error, Result};
use crate::spec::Spec;
use std::path::{Path, PathBuf};
use toml::{Table, Value};

/// A spec and the parameters to vary in it.
#[derive(Debug, Clone)]
pub struct Problem {
    /// The spec's TOML with legs split where one leg varies and `file` paths absolute.
    table: Table,
    /// Where the spec came from.
    pub source: String,
    /// The resolved parameters, in the order given.
    pub parameters: Vec<Parameter>,
    /// The start design (the spec as given).
    pub start: Spec,
}

impl Problem {
    /// Reads the spec file and resolves `vary` against it.
    ///
    /// # Errors
    /// The spec's own errors; see [`Problem::new`].
    pub fn from_file(path: &Path, vary: &[Vary]) -> Result<Problem> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        Problem::new(&text, &path.display().to_string(), path.parent().unwrap_or(Path::new(".")), vary)
    }

    /// A problem from spec text (`source` names it in messages, `base_dir` resolves `file` keys).
    ///
    /// # Errors
    /// The spec's own errors; no parameters; a parameter named twice; each parameter's errors
    /// ([`Vary`]: unknown module or field, listing what exists; non-numeric field; bounds
    /// outside the field's domain; a start outside the bounds).
    pub fn new(text: &str, source: &str, base_dir: &Path, vary: &[Vary]) -> Result<Problem> {
        let start = Spec::parse(text, source, base_dir)?;
        let mut table: Table = toml::from_str(text)
            .map_err(|e| Error::Parse { path: PathBuf::from(source), message: e.to_string().trim_end().to_string() })?;
        absolute_files(&mut table, base_dir);
        if vary.is_empty() {
            return Err(Error::invalid(
                source,
                "vary",
                "no parameters to vary: give at least one --vary MODULE.FIELD=LO..HI",
            ));
        }
        for (i, v) in vary.iter().enumerate() {
            if vary[..i].iter().any(|w| w.path == v.path) {
                return Err(Error::invalid(source, &v.path, "is varied twice"));
            }
        }
        split_legs(&mut table, vary);
        let parameters = vary.iter().map(|v| resolve(&table, source, v)).collect::<Result<Vec<_>>>()?;
        Ok(Problem { table, source: source.to_string(), parameters, start })
    }

    /// The start values of the parameters.
    pub fn start_values(&self) -> Vec<f64> {
        self.parameters.iter().map(|p| p.start).collect()
    }

    /// The spec's TOML table with `values` written into the parameters' fields.
    ///
    /// # Panics
    /// When `values.len()` differs from the number of parameters.
    pub fn table_at(&self, values: &[f64]) -> Table {
        assert_eq!(values.len(), self.parameters.len(), "one value per parameter");
        let mut t = self.table.clone();
        for (p, &v) in self.parameters.iter().zip(values) {
            assign(&mut t, p, v);
        }
        t
    }

    /// The spec with `values` (parsed and validated like a spec file).
    ///
    /// # Errors
    /// Whatever [`Spec::parse`] finds: an infeasible truss, `min > max`, ... — for the design
    /// these make the point infeasible.
    ///
    /// # Panics
    /// Never: a TOML table always serialises.
    pub fn spec_at(&self, values: &[f64]) -> Result<Spec> {
        let text = toml::to_string(&self.table_at(values)).expect("a TOML table serialises");
        Spec::parse(&text, &self.source, Path::new("."))
    }
}

fn absolute_files(table: &mut Table, base: &Path) {
    let Some(Value::Array(modules)) = table.get_mut("module") else { return };
    for m in modules.iter_mut().filter_map(Value::as_table_mut) {
        if let Some(Value::String(f)) = m.get_mut("file") {
            let p = base.join(&*f);
            let p = std::fs::canonicalize(&p).unwrap_or(p);
            *f = p.display().to_string();
        }
    }
}
