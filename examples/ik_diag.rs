//! Where does the beam lose on `B` paper modules? What docs/ik.md ("Why the bilinear kernel")
//! quotes was measured with this:
//!
//! ```text
//! cargo run --release --example ik_diag -- B PLAN TARGETS.csv N
//! ```
//!
//! Loads the plan directory `PLAN` of `B` paper modules (ℓ = 0.2; built and saved there when
//! missing), prints each tail's grid, its occupied bins and its *holes* (empty bins whose six
//! neighbours are occupied), solves the first `N` targets of `TARGETS.csv` with the default
//! beam, prints the distribution of `d`, and for the three worst targets the solution of a
//! beam of 256 completing all its children and both solutions' path level by level: the
//! residual target's cost, hull bound and `ln ρ` of the tail still to come.

use std::time::Instant;
use wsdensity::ik::reach::Reach;
use wsdensity::ik::{Plan, PlanOptions, SolveOptions};
use wsdensity::manipulator::Chain;
use wsdensity::se2::Pose;
use wsdensity::spec::{Spec, read_states_csv};

fn holes(plan: &Plan, m: usize) -> (usize, usize) {
    let f = plan.field(m);
    let (nx, ny, nt) = f.grid.shape();
    let at = |i: usize, j: usize, k: usize| f.log_density[(i * ny + j) * nt + k];
    let (mut holes, mut occupied) = (0, 0);
    for i in 1..nx - 1 {
        for j in 1..ny - 1 {
            for k in 0..nt {
                if at(i, j, k).is_finite() {
                    occupied += 1;
                    continue;
                }
                let nb = [
                    at(i + 1, j, k),
                    at(i - 1, j, k),
                    at(i, j + 1, k),
                    at(i, j - 1, k),
                    at(i, j, (k + 1) % nt),
                    at(i, j, (k + nt - 1) % nt),
                ];
                if nb.iter().all(|v| v.is_finite()) {
                    holes += 1;
                }
            }
        }
    }
    (occupied, holes)
}

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let b: usize = a[1].parse().unwrap();
    let module = Spec::paper().chain.modules[0].clone();
    let chain = Chain::new(vec![module; b]);
    let dir = std::path::Path::new(&a[2]);
    let t0 = Instant::now();
    let plan = Plan::load(dir, &chain, 8 << 30).unwrap_or_else(|e| {
        eprintln!("{e}; building");
        let p = Plan::build(&chain, &PlanOptions { angle_weight: Some(0.2), ..PlanOptions::default() }).unwrap();
        p.save(dir).unwrap();
        p
    });
    println!("plan ready in {:.1} s", t0.elapsed().as_secs_f64());
    let mut total = 0;
    for m in 1..=b {
        let f = plan.field(m);
        let (nx, ny, nt) = f.grid.shape();
        total += nx * ny * nt;
        if m <= 6 || m % 8 == 0 || m == b - 1 {
            let (occupied, holes) = holes(&plan, m);
            println!("m {m}: {} {nx}×{ny}×{nt}, {occupied} occupied, {holes} holes", f.method);
        }
    }
    println!("bins over all tails: {total}");
    let n: usize = a[4].parse().unwrap();
    // The target sets are `x,y,theta` CSV files, the format of module state files.
    let targets: Vec<Pose> = read_states_csv(std::path::Path::new(&a[3])).unwrap().into_iter().take(n).collect();
    let o = SolveOptions::default();
    let t = Instant::now();
    let sols: Vec<_> = plan.solve_batch(&targets, &o).into_iter().map(|s| s.unwrap()).collect();
    println!("beam: {:.3} ms a query (batch)", 1e3 * t.elapsed().as_secs_f64() / targets.len() as f64);
    let mut ds: Vec<f64> = sols.iter().map(|s| s.distance).collect();
    ds.sort_by(f64::total_cmp);
    let q = |p: f64| ds[(p * (ds.len() - 1) as f64).round() as usize];
    println!("d median {:.3e} p90 {:.3e} p99 {:.3e} max {:.3e}", q(0.5), q(0.9), q(0.99), q(1.0));
    let mut worst: Vec<usize> = (0..sols.len()).collect();
    worst.sort_by(|&i, &j| sols[j].distance.total_cmp(&sols[i].distance));
    let wide = SolveOptions { beam: 256, completions: Some(256 * 64), ..o };
    let reach = Reach::new(&chain);
    let head = b - plan.exact_tail();
    for &i in worst.iter().take(3) {
        let w = plan.solve(&targets[i], &wide).unwrap();
        println!("target {i} {:?}: d {:.3e}, beam of 256: {:.3e}", targets[i], sols[i].distance, w.distance);
        for (name, states) in [("default", &sols[i].states), ("wide", &w.states)] {
            let mut r = targets[i];
            let mut line = format!("  {name}:");
            for (k, &s) in states.iter().enumerate().take(head) {
                r = chain.modules[k].states[s].inverse().compose(&r);
                let m = b - k - 1;
                let f = plan.field(m);
                line += &format!(
                    " [{m}: cost {:.1e} hull {:.1e} ln ρ {:.1}]",
                    f.cost_at(&r, false),
                    reach.lower_bound(k + 1, r.x, r.y),
                    f.log_density_at(&r, false)
                );
            }
            println!("{line}");
        }
    }
}
