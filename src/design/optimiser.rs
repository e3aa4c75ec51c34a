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
//! The caller implements [`Search`]: [`Search::cost`] gives the cost of a point (lower is
//! better; infeasible points get a finite penalty above every feasible cost), and
//! [`Search::proceed`], asked before every generation, says whether the budget allows one more.
//! With [`OptimiserOptions::parallel`] the points of a generation are evaluated concurrently on
//! rayon's pool (each evaluation may itself be parallel; rayon shares the cores between them):
//! CMA-ES draws a generation's points before evaluating any, so the points, the costs and the
//! run are the same as serially — only the order in which the caller sees the points of one
//! generation differs, which a caller that records them must make deterministic itself.

use cmaes::{CMAESOptions, DVector};
use rand::{RngExt, SeedableRng};
use std::sync::Mutex;

/// What the optimiser asks of the problem.
pub trait Search: Sync {
    /// The cost at `u` (a point of the unit box), asked by CMA-ES run `run` (0, 1, ...). May be
    /// called from several threads at once.
    fn cost(&self, u: &[f64], run: usize) -> f64;
    /// Whether to evaluate one more generation of `population` points.
    fn proceed(&self, population: usize) -> bool;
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
    /// Evaluate the points of a generation concurrently.
    pub parallel: bool,
}

impl Default for OptimiserOptions {
    fn default() -> Self {
        OptimiserOptions { seed: 1, sigma: 0.25, restarts: true, parallel: false }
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

/// Minimises `search`'s cost over `[0, 1]^n` from `start` (`n = start.len() ≥ 1`); the cost
/// sees folded points.
///
/// # Panics
/// When `start` is empty or `sigma` is not positive.
pub fn minimise(start: &[f64], opts: &OptimiserOptions, search: &impl Search) -> Outcome {
    assert!(!start.is_empty() && opts.sigma > 0.0, "expected a start point and a positive sigma");
    let n = start.len();
    let best: Mutex<(Vec<f64>, f64)> = Mutex::new((start.to_vec(), f64::INFINITY));
    let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(opts.seed ^ 0x5eed_de51_9000_0001);
    let mut mean: Vec<f64> = start.to_vec();
    let mut population = 4 + (3.0 * (n as f64).ln()).floor() as usize;
    let mut runs = 0;
    let termination;
    'runs: loop {
        let run = runs;
        runs += 1;
        let objective = |x: &DVector<f64>| -> f64 {
            let u: Vec<f64> = x.iter().map(|&v| fold(v)).collect();
            let c = search.cost(&u, run);
            let mut b = best.lock().expect("no evaluation panicked");
            // Ties go to the lexicographically smaller point: the same in any evaluation order.
            if c < b.1 || (c == b.1 && u < b.0) {
                *b = (u, c);
            }
            c
        };
        let mut cma = CMAESOptions::new(mean.clone(), opts.sigma)
            .population_size(population)
            .seed(opts.seed.wrapping_add(run as u64))
            .build(objective)
            .expect("valid CMA-ES options: n ≥ 1, sigma > 0, population ≥ 4");
        let data = loop {
            if !search.proceed(population) {
                termination = "budget spent (evaluations or time limit)".to_string();
                break 'runs;
            }
            let step = if opts.parallel { cma.next_parallel() } else { cma.next() };
            if let Some(data) = step {
                break data;
            }
        };
        if !opts.restarts {
            termination = format!("converged: {:?}", data.reasons);
            break;
        }
        mean = (0..n).map(|_| rng.random::<f64>()).collect();
        population *= 2;
    }
    let (best, cost) = best.into_inner().expect("no evaluation panicked");
    Outcome { best, cost, runs, termination }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A cost function with a budget of calls that records every point asked for (with its
    /// run and cost) and every population offered.
    struct Recorder<F> {
        f: F,
        points: Mutex<Vec<(usize, Vec<f64>, f64)>>,
        populations: Mutex<Vec<usize>>,
        max: usize,
    }

    impl<F: Fn(&[f64]) -> f64 + Sync> Search for Recorder<F> {
        fn cost(&self, u: &[f64], run: usize) -> f64 {
            let c = (self.f)(u);
            self.points.lock().unwrap().push((run, u.to_vec(), c));
            c
        }
        fn proceed(&self, population: usize) -> bool {
            self.populations.lock().unwrap().push(population);
            self.points.lock().unwrap().len() + population <= self.max
        }
    }

    fn recorder<F: Fn(&[f64]) -> f64 + Sync>(f: F, max: usize) -> Recorder<F> {
        Recorder { f, points: Mutex::new(Vec::new()), populations: Mutex::new(Vec::new()), max }
    }

    #[test]
    fn fold_reflects_into_the_box() {
        for (x, u) in [(0.3, 0.3), (1.2, 0.8), (-0.25, 0.25), (2.1, 0.1), (-1.5, 0.5), (1.0, 1.0)] {
            assert!((fold(x) - u).abs() < 1e-12, "{x}");
        }
    }

    #[test]
    fn finds_a_quadratic_minimum_seeded_within_budget_serial_or_parallel() {
        let target = [0.83, 0.12, 0.5];
        let run = |seed, parallel| {
            let b = recorder(|u: &[f64]| u.iter().zip(&target).map(|(a, b)| (a - b).powi(2)).sum(), 600);
            let out = minimise(&[0.5, 0.5, 0.5], &OptimiserOptions { seed, parallel, ..Default::default() }, &b);
            (out, b.points.into_inner().unwrap().len())
        };
        let (a, calls) = run(7, false);
        assert!(calls <= 600);
        for (x, t) in a.best.iter().zip(&target) {
            assert!((x - t).abs() < 1e-3, "{:?}", a.best);
        }
        assert_eq!(run(7, false).0, a, "seeded runs repeat");
        // The parallel path draws the same points and reaches the same result.
        let (p, pcalls) = run(7, true);
        assert_eq!((p, pcalls), (a, calls), "parallel evaluation changes nothing but the order");
    }

    #[test]
    fn population_is_the_cma_es_default_and_doubles_at_each_restart() {
        // λ = 4 + ⌊3 ln n⌋ (Hansen's default): 4, 7, 10 for n = 1, 3, 10. A flat cost converges
        // at once, so the budget sees several restarts.
        for (n, lambda) in [(1, 4), (3, 7), (10, 10)] {
            let r = recorder(|_: &[f64]| 1.0, 40 * lambda);
            let out = minimise(&vec![0.5; n], &OptimiserOptions::default(), &r);
            let pops = r.populations.into_inner().unwrap();
            assert_eq!(pops[0], lambda, "n = {n}");
            let mut distinct = pops.clone();
            distinct.dedup();
            assert!(distinct.len() >= 2 && out.runs == distinct.len(), "n = {n}: {pops:?}, {} runs", out.runs);
            for w in distinct.windows(2) {
                assert_eq!(w[1], 2 * w[0], "n = {n}: {pops:?}");
            }
        }
    }

    #[test]
    fn restart_points_depend_on_the_seed() {
        // With a tiny step the points of run 1 sit on its restart point. Seeds that differ in
        // any bit restart elsewhere (0/1 and 0/2 differ in the bits a careless mix of the seed
        // with a constant would drop).
        let restart = |seed| {
            let r = recorder(|_: &[f64]| 1.0, 200);
            minimise(&[0.5, 0.5], &OptimiserOptions { seed, sigma: 1e-9, ..Default::default() }, &r);
            let points = r.points.into_inner().unwrap();
            points.iter().find(|p| p.0 == 1).expect("a restart within the budget").1.clone()
        };
        let base = restart(0);
        for seed in [1, 2, 3, 1 << 40] {
            let other = restart(seed);
            let moved = base.iter().zip(&other).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
            assert!(moved > 1e-3, "seed {seed} restarts at {other:?}, seed 0 at {base:?}");
        }
        assert_eq!(restart(5), restart(5));
    }

    #[test]
    fn ties_go_to_the_lexicographically_smallest_point() {
        // A staircase: every point with u₀ < 0.25 costs the same.
        let stair = |u: &[f64]| (4.0 * u[0]).floor();
        for parallel in [false, true] {
            let r = recorder(stair, 150);
            let out = minimise(&[0.3, 0.6], &OptimiserOptions { seed: 3, parallel, ..Default::default() }, &r);
            let points = r.points.into_inner().unwrap();
            let (_, u, c) =
                points.iter().min_by(|a, b| a.2.total_cmp(&b.2).then(a.1.partial_cmp(&b.1).unwrap())).unwrap();
            let ties = points.iter().filter(|p| p.2 == *c).count();
            assert!(ties > 10, "{ties} ties only");
            assert_eq!((&out.best, out.cost), (u, *c), "parallel = {parallel}");
        }
    }

    #[test]
    fn restarts_escape_a_local_minimum() {
        // A deep narrow well at 0.9 and a broad shallow one at 0.2 where the search starts.
        let f = |u: &[f64]| -> f64 { (0.5 * (u[0] - 0.2).powi(2)).min(-1.0 + 200.0 * (u[0] - 0.9).powi(2)) + 1.0 };
        let b = recorder(f, 2000);
        let out = minimise(&[0.2], &OptimiserOptions { sigma: 0.05, ..Default::default() }, &b);
        assert!((out.best[0] - 0.9).abs() < 1e-3 && out.runs > 1, "{out:?}");
    }
}
