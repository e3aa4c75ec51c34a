//! Scores and times one IK solver on a saved plan over a target CSV (what docs/ik.md and the
//! defaults in `ik::plan::DEFAULT_BEAM` quote):
//!
//! ```text
//! cargo run --release --example ik_probe -- SPEC PLAN TARGETS.csv SOLVER W REPS [EXACT.csv] [N]
//! ```
//!
//! `SPEC`: a spec file, `paper` (the Section 4 arm) or `paperN` (N paper modules); `SOLVER`:
//! `beam`, `exact`, `greedy` or `greedy-first-state` (`ik::greedy::Empty::First`); `W` the beam
//! width (`BEAM_K=C` in the environment sets the completions, `BEAM_SPREAD=ε` the
//! spread); `REPS` timed batch passes after
//! a warm one (wall and process CPU time a query); `EXACT.csv` a `wsdensity ik --solver exact`
//! output over the first rows of the same targets, for the gap to the optimum; `N` the first
//! targets only.

use std::time::Instant;
use wsdensity::ik::{Plan, SolveOptions, Solver};
use wsdensity::manipulator::Chain;
use wsdensity::se2::Pose;
use wsdensity::spec::Spec;

fn read(path: &str, col: usize) -> Vec<Vec<f64>> {
    let text = std::fs::read_to_string(path).unwrap();
    text.lines().skip(1).map(|l| l.split(',').take(col).map(|c| c.parse().unwrap_or(f64::NAN)).collect()).collect()
}

fn q(v: &[f64], p: f64) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    s[((p * (s.len() - 1) as f64).round() as usize).min(s.len() - 1)]
}

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let chain: Chain = if a[1] == "paper" {
        Spec::paper().chain
    } else if let Some(n) = a[1].strip_prefix("paper") {
        let m = Spec::paper().chain.modules[0].clone();
        Chain::new(vec![m; n.parse().unwrap()])
    } else {
        Spec::from_file(std::path::Path::new(&a[1])).unwrap().chain
    };
    let t0 = Instant::now();
    let plan = Plan::load(std::path::Path::new(&a[2]), &chain, 8 << 30).unwrap();
    eprintln!("loaded in {:.3} s", t0.elapsed().as_secs_f64());
    let n: usize = a.get(8).map(|s| s.parse().unwrap()).unwrap_or(usize::MAX);
    let targets: Vec<Pose> = read(&a[3], 3).into_iter().take(n).map(|v| Pose::new(v[0], v[1], v[2])).collect();
    let solver = match a[4].as_str() {
        "exact" => Solver::Exact,
        "greedy" => Solver::Greedy,
        _ => Solver::Beam,
    };
    let mut o = SolveOptions { solver, beam: a[5].parse().unwrap(), ..SolveOptions::default() };
    let reps: usize = a[6].parse().unwrap();
    if a[4] == "greedy-first-state" {
        let d: Vec<f64> = targets
            .iter()
            .map(|t| {
                let s = wsdensity::ik::greedy::solve_with(&plan, t, false, wsdensity::ik::greedy::Empty::First);
                plan.evaluate(&s, t, false).1.distance
            })
            .collect();
        println!(
            "greedy-lc med {:.4} p90 {:.4} max {:.3} within {:.1}%",
            q(&d, 0.5),
            q(&d, 0.9),
            q(&d, 1.0),
            100.0 * d.iter().filter(|&&x| x <= 0.025).count() as f64 / d.len() as f64
        );
        return;
    }
    if let Ok(c) = std::env::var("BEAM_K") {
        o.completions = Some(c.parse().unwrap());
    }
    if let Ok(c) = std::env::var("BEAM_SPREAD") {
        o.spread = Some(c.parse().unwrap());
    }
    // warm
    let sols: Vec<_> = plan.solve_batch(&targets, &o).into_iter().map(|s| s.unwrap()).collect();
    let cpu = || {
        let s = std::fs::read_to_string("/proc/self/stat").unwrap();
        let f: Vec<&str> = s.rsplit(')').next().unwrap().split_whitespace().collect();
        (f[11].parse::<f64>().unwrap() + f[12].parse::<f64>().unwrap()) / 100.0
    };
    let c0 = cpu();
    let t = Instant::now();
    for _ in 0..reps {
        for s in plan.solve_batch(&targets, &o) {
            s.unwrap();
        }
    }
    let batch = t.elapsed().as_secs_f64() / (reps * targets.len()).max(1) as f64;
    let cpu_q = (cpu() - c0) / (reps * targets.len()).max(1) as f64;
    let d: Vec<f64> = sols.iter().map(|s| s.distance).collect();
    let mut line = format!(
        "{} W={} n={} batch {:.3} ms/q cpu {:.3} ms/q med d {:.3e} p90 {:.3e} max {:.3e} within0.025 {:.1}% exact {:.1}%",
        a[4],
        o.beam,
        d.len(),
        batch * 1e3,
        cpu_q * 1e3,
        q(&d, 0.5),
        q(&d, 0.9),
        q(&d, 1.0),
        100.0 * d.iter().filter(|&&x| x <= 0.025).count() as f64 / d.len() as f64,
        100.0 * d.iter().filter(|&&x| x < 1e-9).count() as f64 / d.len() as f64,
    );
    if let Some(ex) = a.get(7).filter(|s| !s.is_empty() && *s != "-") {
        let e: Vec<f64> = read(ex, 9).into_iter().map(|v| v[8]).collect();
        let k = e.len().min(d.len());
        let g: Vec<f64> = (0..k).map(|i| d[i] - e[i]).collect();
        line += &format!(
            "  gap(n={k}) med {:.3e} p90 {:.3e} p99 {:.3e} max {:.3e}",
            q(&g, 0.5),
            q(&g, 0.9),
            q(&g, 0.99),
            q(&g, 1.0)
        );
    }
    if let Ok(p) = std::env::var("PROBE_OUT") {
        let mut s = String::from("d\n");
        for x in &d {
            s += &format!("{x:e}\n");
        }
        std::fs::write(p, s).unwrap();
    }
    println!("{line}");
}
