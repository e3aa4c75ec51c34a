//! The optimiser: CMA-ES (the `cmaes` crate) on the unit box with restarts.
//!
//! Parameters are searched in normalised coordinates `u ∈ [0, 1]^n`. CMA-ES itself is
//! unbounded, so every point it proposes is folded into the box by reflection at the faces
//! (`u = |((x mod 2) + 2) mod 2 − …|`, continuous, the identity inside the box) — the usual way
//! to bound an evolution strategy without distorting it near the optimum. The first run starts
//! at the caller's start point with step size `sigma`; when a run converges before the budget is
//! spent, CMA-ES restarts from a seeded uniformly random point with twice the population
//! (IPOP-CMA-ES, Auger & Hansen 2005), which makes the search global. Everything is seeded:
//! the same seed and the same objective give the same run.
//!
//! The caller's function returns [`Step::Cost`] (lower is better; infeasible points get a finite
//! penalty above every feasible cost) or [`Step::Stop`] when its budget is spent.

use cmaes::{CMAESOptions, DVector};
use rand::{RngExt, SeedableRng};
use std::cell::{Cell, RefCell};

/// What the objective says about a point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Step {
    /// The cost at the point.
    Cost(f64),
    /// The budget is spent: stop.
    Stop,
}

/// Optimiser settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OptimiserOptions {
    /// Seed of CMA-ES's sampling and of the restart points.
    pub seed: u64,
    /// Initial step size in normalised coordinates.
    pub sigma: f64,
    /// Restarts after convergence (with doubled population) while the budget lasts.
    pub restarts: bool,
}

impl Default for OptimiserOptions {
    fn default() -> Self {
        OptimiserOptions { seed: 1, sigma: 0.25, restarts: true }
    }
}

/// The result of [`minimise`].
#[derive(Debug, Clone, PartialEq)]
pub struct Outcome {
    /// The best point found (normalised coordinates).
    pub best: Vec<f64>,
    /// Its cost.
    pub cost: f64,
    /// Runs of CMA-ES (1 + restarts).
    pub runs: usize,
    /// Why the last run ended.
    pub termination: String,
}

/// Folds `x` into `[0, 1]` by reflection at 0 and 1.
pub fn fold(x: f64) -> f64 {
    let y = x.rem_euclid(2.0);
    if y <= 1.0 { y } else { 2.0 - y }
}

/// Minimises `f` over `[0, 1]^n` from `start` (`n = start.len() ≥ 1`); `f` sees folded
/// points and is told which run (0, 1, ...) is asking.
///
/// # Panics
/// When `start` is empty or `sigma` is not positive.
pub fn minimise(start: &[f64], opts: &OptimiserOptions, mut f: impl FnMut(&[f64], usize) -> Step) -> Outcome {
    assert!(!start.is_empty() && opts.sigma > 0.0, "expected a start point and a positive sigma");
    let n = start.len();
    let stopped = Cell::new(false);
    let best: RefCell<(Vec<f64>, f64)> = RefCell::new((start.to_vec(), f64::INFINITY));
    let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(opts.seed ^ 0x5eed_de51_9000_0001);
    let mut mean: Vec<f64> = start.to_vec();
    let mut population = 4 + (3.0 * (n as f64).ln()).floor() as usize;
    let mut runs = 0;
    let termination;
    loop {
        let run = runs;
        runs += 1;
        let objective = |x: &DVector<f64>| -> f64 {
            if stopped.get() {
                return f64::MAX;
            }
            let u: Vec<f64> = x.iter().map(|&v| fold(v)).collect();
            match f(&u, run) {
                Step::Stop => {
                    stopped.set(true);
                    f64::MAX
                }
                Step::Cost(c) => {
                    let mut b = best.borrow_mut();
                    if c < b.1 {
                        *b = (u, c);
                    }
                    c
                }
            }
        };
        let mut cma = CMAESOptions::new(mean.clone(), opts.sigma)
            .population_size(population)
            .seed(opts.seed.wrapping_add(run as u64))
            .build(objective)
            .expect("valid CMA-ES options: n ≥ 1, sigma > 0, population ≥ 4");
        let end = loop {
            if let Some(data) = cma.next() {
                break Some(data);
            }
            if stopped.get() {
                break None;
            }
        };
        drop(cma);
        match end {
            None => {
                termination = "budget spent (evaluations or time limit)".to_string();
                break;
            }
            Some(data) if stopped.get() || !opts.restarts => {
                termination = if stopped.get() {
                    "budget spent (evaluations or time limit)".to_string()
                } else {
                    format!("converged: {:?}", data.reasons)
                };
                break;
            }
            Some(_) => {
                mean = (0..n).map(|_| rng.random::<f64>()).collect();
                population *= 2;
            }
        }
    }
    let (best, cost) = best.into_inner();
    Outcome { best, cost, runs, termination }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fold_reflects_into_the_box() {
        for (x, u) in [(0.3, 0.3), (1.2, 0.8), (-0.25, 0.25), (2.1, 0.1), (-1.5, 0.5), (1.0, 1.0)] {
            assert!((fold(x) - u).abs() < 1e-12, "{x}");
        }
    }

    #[test]
    fn finds_a_quadratic_minimum_seeded_and_within_budget() {
        let target = [0.83, 0.12, 0.5];
        let run = |seed| {
            let mut calls = 0;
            let out = minimise(&[0.5, 0.5, 0.5], &OptimiserOptions { seed, ..Default::default() }, |u, _| {
                calls += 1;
                if calls > 600 {
                    return Step::Stop;
                }
                Step::Cost(u.iter().zip(&target).map(|(a, b)| (a - b).powi(2)).sum())
            });
            (out, calls)
        };
        let (a, calls) = run(7);
        assert!(calls <= 601);
        for (x, t) in a.best.iter().zip(&target) {
            assert!((x - t).abs() < 1e-3, "{:?}", a.best);
        }
        assert_eq!(run(7).0, a, "seeded runs repeat");
    }

    #[test]
    fn restarts_escape_a_local_minimum() {
        // A deep narrow well at 0.9 and a broad shallow one at 0.2 where the search starts.
        let f = |u: f64| -> f64 { (0.5 * (u - 0.2).powi(2)).min(-1.0 + 200.0 * (u - 0.9).powi(2)) + 1.0 };
        let mut calls = 0;
        let out = minimise(&[0.2], &OptimiserOptions { sigma: 0.05, ..Default::default() }, |u, _| {
            calls += 1;
            if calls > 2000 { Step::Stop } else { Step::Cost(f(u[0])) }
        });
        assert!((out.best[0] - 0.9).abs() < 1e-3 && out.runs > 1, "{out:?}");
    }
}
