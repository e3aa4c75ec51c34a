//! Design for a prescribed workspace density: the inverse problem the paper's conclusion leaves
//! open ("to numerically solve the mathematical inverse problem of manipulator design for
//! desired density").
//!
//! Given a spec, the numeric module fields that may change with their bounds ([`Vary`],
//! [`parameter`]) and an [`Objective`] (match a target density, or make a region dense),
//! [`design`] searches the bounded parameter box with CMA-ES ([`optimiser`]), evaluating each
//! candidate by the fast density method ([`evaluation_method`]), and re-evaluates the start and the best
//! design at the default `workspace` settings. A candidate whose truss cannot close (or that
//! breaks any other rule of a spec, or cannot be computed within the limits) is an infeasible
//! point: the optimiser sees a penalty above every feasible cost, the run records why, and such a
//! point is never the answer. [`write()`] writes `design.toml`, `design.json`, `density.npy` /
//! `density.json` and `design.png`.
//!
//! ```no_run
//! use wsdensity::design::{Objective, Options, Problem, Vary, design};
//! use std::path::Path;
//!
//! let vary = [Vary::parse("vgt.legs.min=0.10..0.30")?, Vary::parse("vgt.legs.max=0.10..0.30")?];
//! let problem = Problem::from_file(Path::new("examples/paper-section-4.toml"), &vary)?;
//! let objective = Objective::match_dir(Path::new("target-dir"), false)?;
//! let d = design(&problem, &objective, &Options::default())?;
//! println!("{:?} → relative L1 {}", d.best.values, d.best.score.value);
//! # Ok::<(), wsdensity::Error>(())
//! ```

mod evaluate;
pub mod objective;
pub mod optimiser;
pub mod parameter;
#[cfg(feature = "plots")]
mod picture;
mod problem;
mod report;
#[cfg(test)]
mod tests;

pub use evaluate::{SEARCH_SEGMENT_CONFIGURATIONS, evaluation_method};
pub use objective::{Aggregate, Objective, Region, RegionBox, Score};
pub use parameter::{Parameter, Vary};
pub use problem::Problem;
pub use report::{design_json, write};

use crate::error::{Error, Result};
use crate::spec::Spec;
use crate::workspace::{Limits, Method, Workspace, choose, workspace};
use evaluate::Outcome;
use optimiser::{OptimiserOptions, Search, minimise};
use std::collections::HashMap;
use std::sync::Mutex;
use std::time::Instant;

/// Cost given to infeasible points: above every feasible cost (plus the distance from the start
/// in normalised coordinates, which leads the search back to feasible ground).
pub const INFEASIBLE_COST: f64 = 1e30;

/// Design settings.
#[derive(Debug, Clone, Copy)]
pub struct Options<'a> {
    /// The most density evaluations of the search, the start's included (cached repeats of a
    /// point are free). A CMA-ES generation is evaluated whole or not at all, so the search may
    /// end up to one generation short of it.
    pub evaluations: usize,
    /// Stop searching after this many seconds (the final re-evaluation comes after).
    pub time_limit: Option<f64>,
    /// Seed of the optimiser.
    pub seed: u64,
    /// Initial CMA-ES step size, as a fraction of each parameter's range.
    pub sigma: f64,
    /// Method of the search's evaluations (`None`: [`evaluation_method`]).
    pub method: Option<Method>,
    /// Method of the final re-evaluation (`None`: [`choose`], the `workspace` default).
    pub final_method: Option<Method>,
    /// Limits of every density computation.
    pub limits: Limits<'a>,
    /// Evaluate the points of one CMA-ES generation concurrently (the same points and result
    /// as serially; see [`optimiser`]). Off by default: every evaluation is parallel on its own,
    /// and on the shared 2-core machine generations in parallel measured no faster.
    pub parallel: bool,
}

impl Default for Options<'_> {
    fn default() -> Self {
        Options {
            evaluations: 300,
            time_limit: None,
            seed: 1,
            sigma: 0.25,
            method: None,
            final_method: None,
            limits: Limits::default(),
            parallel: false,
        }
    }
}

/// One evaluation of the search.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Evaluation {
    /// 0 is the start.
    pub index: usize,
    /// Which CMA-ES run (0, then restarts) proposed it.
    pub run: usize,
    /// Parameter values, in the order of the parameters.
    pub values: Vec<f64>,
    /// The score, when feasible.
    pub score: Option<Score>,
    /// Why the point is infeasible, when it is.
    pub infeasible: Option<String>,
    /// Seconds since the design started, at the end of this evaluation.
    pub seconds: f64,
}

/// A design (start or best) evaluated at the end.
#[derive(Debug, Clone)]
pub struct Evaluated {
    /// Parameter values.
    pub values: Vec<f64>,
    /// The spec with these values.
    pub spec: Spec,
    /// The spec's TOML (what `design.toml` holds for the best design).
    pub table: toml::Table,
    /// Its score by the search's evaluation method.
    pub search_score: Score,
    /// Its score at the final settings (the reported figure).
    pub score: Score,
    /// Its density at the final settings.
    pub workspace: Workspace,
}

/// The result of [`design`].
#[derive(Debug, Clone)]
pub struct Design {
    /// The parameters.
    pub parameters: Vec<Parameter>,
    /// The start (the spec as given).
    pub start: Evaluated,
    /// The best feasible design found.
    pub best: Evaluated,
    /// Every evaluation of the search, in order.
    pub evaluations: Vec<Evaluation>,
    /// Points proposed again and answered from the cache (integer fields round many points to
    /// one design).
    pub repeats: usize,
    /// Seconds of the search (without the final re-evaluation).
    pub search_seconds: f64,
    /// Seconds in all.
    pub seconds: f64,
    /// The optimiser's seed.
    pub seed: u64,
    /// CMA-ES runs (1 + restarts).
    pub runs: usize,
    /// Why the search ended.
    pub termination: String,
    /// The search's evaluation method for the start design.
    pub search_method: Method,
}

impl Design {
    /// Number of infeasible evaluations.
    pub fn infeasible(&self) -> usize {
        self.evaluations.iter().filter(|e| e.score.is_none()).count()
    }
}

fn key(values: &[f64]) -> Vec<u64> {
    values.iter().map(|v| v.to_bits()).collect()
}

/// An evaluation of the current generation, not yet numbered.
struct Pending {
    run: usize,
    values: Vec<f64>,
    score: Option<Score>,
    infeasible: Option<String>,
    seconds: f64,
}

/// What the search has seen (behind a mutex: a generation is evaluated concurrently).
struct SearchState {
    evaluations: Vec<Evaluation>,
    pending: Vec<Pending>,
    cache: HashMap<Vec<u64>, f64>,
    /// Points asked for, the start excepted (cached ones included).
    calls: usize,
    best: (Vec<f64>, Score),
}

impl SearchState {
    /// Numbers the finished generation's evaluations in a fixed order (by their values, not by
    /// which thread finished first), one record per distinct point, and updates the best.
    fn flush(&mut self) {
        let mut pending = std::mem::take(&mut self.pending);
        pending.sort_by_key(|a| key(&a.values));
        pending.dedup_by(|a, b| a.values == b.values);
        for p in pending {
            if let Some(s) = p.score {
                if s.cost < self.best.1.cost {
                    self.best = (p.values.clone(), s);
                }
            }
            let index = self.evaluations.len();
            self.evaluations.push(Evaluation {
                index,
                run: p.run,
                values: p.values,
                score: p.score,
                infeasible: p.infeasible,
                seconds: p.seconds,
            });
        }
    }
}

/// The design problem as the optimiser sees it.
struct DesignSearch<'a, E> {
    problem: &'a Problem,
    opts: &'a Options<'a>,
    t0: Instant,
    u_start: Vec<f64>,
    evaluate_at: &'a E,
    state: Mutex<SearchState>,
}

impl<E: Fn(&[f64]) -> (Option<Score>, Option<String>) + Sync> Search for DesignSearch<'_, E> {
    fn cost(&self, u: &[f64], run: usize) -> f64 {
        let values: Vec<f64> = self.problem.parameters.iter().zip(u).map(|(p, &x)| p.value_at(x)).collect();
        let k = key(&values);
        {
            let mut s = self.state.lock().expect("no evaluation panicked");
            s.calls += 1;
            if let Some(&c) = s.cache.get(&k) {
                return c;
            }
        }
        let (score, infeasible) = (self.evaluate_at)(&values);
        let cost = match score {
            Some(s) => s.cost,
            None => {
                let d: f64 = u.iter().zip(&self.u_start).map(|(a, b)| (a - b).powi(2)).sum::<f64>().sqrt();
                INFEASIBLE_COST * (1.0 + d)
            }
        };
        let mut s = self.state.lock().expect("no evaluation panicked");
        s.cache.insert(k, cost);
        s.pending.push(Pending { run, values, score, infeasible, seconds: self.t0.elapsed().as_secs_f64() });
        cost
    }

    fn proceed(&self, population: usize) -> bool {
        let mut s = self.state.lock().expect("no evaluation panicked");
        s.flush();
        let over_time = self.opts.time_limit.is_some_and(|t| self.t0.elapsed().as_secs_f64() >= t);
        // Points answered from the cache cost nothing, but a search that only repeats itself
        // (integer parameters) must end too.
        let max_calls = 20 * self.opts.evaluations + 100;
        s.evaluations.len() + population <= self.opts.evaluations && !over_time && s.calls + population <= max_calls
    }
}

/// Searches for the parameter values that optimise `objective` (see the module docs).
///
/// # Errors
/// The objective does not fit the spec's grid (another angle count, spacing) or its region is
/// empty; the start design itself is infeasible; zero evaluations; the final re-evaluation
/// fails (limits).
///
/// # Panics
/// If an evaluation panicked on another thread (a bug: evaluations return errors).
pub fn design(problem: &Problem, objective: &Objective, opts: &Options) -> Result<Design> {
    let t0 = Instant::now();
    if opts.evaluations == 0 {
        return Err(Error::invalid("design", "evaluations", "must be at least 1, got 0"));
    }
    if let Some(t) = opts.time_limit {
        if !(t > 0.0 && t.is_finite()) {
            return Err(Error::invalid(
                "design",
                "time-limit",
                format!("must be a positive number of seconds, got {t}"),
            ));
        }
    }
    if !(opts.sigma > 0.0 && opts.sigma.is_finite()) {
        return Err(Error::invalid("design", "sigma", format!("must be positive, got {}", opts.sigma)));
    }
    let spacing = problem.start.spacing;
    let prepared = objective.prepare(spacing, &problem.source)?;
    let params = &problem.parameters;
    let start_values = problem.start_values();
    let evaluate_at = |values: &[f64]| -> (Option<Score>, Option<String>) {
        let outcome = match problem.spec_at(values) {
            Err(e) => Outcome::Infeasible(e.to_string()),
            Ok(spec) => evaluate::evaluate(&spec, opts.method, objective, &prepared, &opts.limits),
        };
        match outcome {
            Outcome::Scored(s) => (Some(s), None),
            Outcome::Infeasible(r) => (None, Some(r)),
        }
    };
    // The start: must be feasible.
    let (start_score, why) = evaluate_at(&start_values);
    let Some(start_score) = start_score else {
        let why = why.unwrap_or_default();
        return Err(Error::invalid(&problem.source, "design", format!("the start design is infeasible: {why}")));
    };
    let u_start: Vec<f64> = params.iter().map(|p| p.coordinate_of(p.start)).collect();
    let search = DesignSearch {
        problem,
        opts,
        t0,
        u_start: u_start.clone(),
        evaluate_at: &evaluate_at,
        state: Mutex::new(SearchState {
            evaluations: vec![Evaluation {
                index: 0,
                run: 0,
                values: start_values.clone(),
                score: Some(start_score),
                infeasible: None,
                seconds: t0.elapsed().as_secs_f64(),
            }],
            pending: Vec::new(),
            cache: HashMap::from([(key(&start_values), start_score.cost)]),
            calls: 0,
            best: (start_values.clone(), start_score),
        }),
    };
    let outcome = minimise(
        &u_start,
        &OptimiserOptions { seed: opts.seed, sigma: opts.sigma, restarts: true, parallel: opts.parallel },
        &search,
    );
    let mut state = search.state.into_inner().expect("no evaluation panicked");
    state.flush();
    let repeats = state.calls - (state.evaluations.len() - 1);
    let evaluations = state.evaluations;
    let (best_values, best_score) = state.best;
    let search_seconds = t0.elapsed().as_secs_f64();
    let final_eval = |values: &[f64], search_score: Score| -> Result<Evaluated> {
        let spec = problem.spec_at(values)?;
        let method = opts.final_method.unwrap_or_else(|| choose(&spec.chain));
        let ws = workspace(&spec.chain, spec.spacing, method, &opts.limits)?;
        let score = objective.score(&prepared, &ws.histogram);
        Ok(Evaluated {
            values: values.to_vec(),
            table: problem.table_at(values),
            spec,
            search_score,
            score,
            workspace: ws,
        })
    };
    let start = final_eval(&start_values, start_score)?;
    let best = if best_values == start_values { start.clone() } else { final_eval(&best_values, best_score)? };
    Ok(Design {
        parameters: params.clone(),
        start,
        best,
        evaluations,
        repeats,
        search_seconds,
        seconds: t0.elapsed().as_secs_f64(),
        seed: opts.seed,
        runs: outcome.runs,
        termination: outcome.termination,
        search_method: opts.method.unwrap_or_else(|| evaluation_method(&problem.start.chain)),
    })
}
