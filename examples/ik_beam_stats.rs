//! Where does the beam's error grow with the chain's length? Measures, on `B` paper modules, the
//! diversity of the beam's last level and where the winning completion ranked
//! (docs/ik.md, "Long chains"):
//!
//! ```text
//! cargo run --release --example ik_beam_stats -- B PLAN TARGETS.csv N [B2 PLAN2]
//! ```
//!
//! Per target: `d`; the last beam's residuals grouped within ε (ε = 1e-3, 1e-2 in `(x, y, ℓθ)`);
//! how many distinct parents the last beam has; the levels since the beam last had one common
//! ancestor; the cost rank of the child whose completion won. With `B2 PLAN2` (a plan of the
//! last `B2` modules), each target's residual with `B2` modules left on the beam's solution is
//! solved again by `PLAN2`'s beam, and `ln ρ_{B2}` there is set against `ln ρ_{B2}` at `B2`'s own
//! targets (does the head leave the rest in a worse place than a fresh target?).

use rayon::prelude::*;
use wsdensity::ik::distance::end_frame;
use wsdensity::ik::{Plan, SolveOptions, beam};
use wsdensity::manipulator::Chain;
use wsdensity::se2::Pose;
use wsdensity::spec::{Spec, read_states_csv};

fn q(v: &[f64], p: f64) -> f64 {
    let mut s: Vec<f64> = v.iter().copied().filter(|x| !x.is_nan()).collect();
    s.sort_by(f64::total_cmp);
    s[((p * (s.len() - 1) as f64).round() as usize).min(s.len() - 1)]
}

fn paper(b: usize) -> Chain {
    Chain::new(vec![Spec::paper().chain.modules[0].clone(); b])
}

/// One target's figures.
struct Row {
    d: f64,
    copies: usize,
    c9: usize,
    c3: usize,
    c2: usize,
    np: usize,
    since: usize,
    rank: usize,
    near2: usize,
    ld: f64,
    states: Vec<usize>,
}

/// Greedy clusters of `r` within `eps` (each point joins the first representative that near).
fn clusters(r: &[Pose], eps: f64, l: f64) -> usize {
    let mut reps: Vec<Pose> = Vec::new();
    for p in r {
        let near = reps.iter().any(|c| {
            let dt = wsdensity::ik::distance::angle_difference(p.theta, c.theta);
            ((p.x - c.x).powi(2) + (p.y - c.y).powi(2) + (l * dt).powi(2)).sqrt() < eps
        });
        if !near {
            reps.push(*p);
        }
    }
    reps.len()
}

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let b: usize = a[1].parse().unwrap();
    let chain = paper(b);
    let plan = Plan::load(std::path::Path::new(&a[2]), &chain, 8 << 30).unwrap();
    let n: usize = a[4].parse().unwrap();
    // The target sets are `x,y,theta` CSV files, the format of module state files.
    let targets: Vec<Pose> = read_states_csv(std::path::Path::new(&a[3])).unwrap().into_iter().take(n).collect();
    // BEAM_SPREAD=D in the environment: the spread (default: the plan's).
    let o = SolveOptions {
        spread: std::env::var("BEAM_SPREAD").ok().map(|s| s.parse().unwrap()),
        ..SolveOptions::default()
    };
    let spread = plan.spread(&o);
    let (w, c) = (o.beam, plan.completions(&o));
    let settings = beam::Settings { width: w, completions: c, spread };
    let l = plan.angle_weight();
    let h = plan.head();
    // Pairs of the module's states that commute (s·t = t·s up to round-off): two modules in
    // such states reach the same frame in either order.
    let states = &chain.modules[0].states;
    let mut commuting = 0;
    for (i, u) in states.iter().enumerate() {
        for v in &states[i + 1..] {
            if u.compose(v).distance(&v.compose(u)) < 1e-12 {
                commuting += 1;
            }
        }
    }
    let translations = states.iter().filter(|s| s.theta.abs() < 1e-12).count();
    println!("module: {} states, {translations} pure translations, {commuting} commuting pairs", states.len());
    let rows: Vec<_> = targets
        .par_iter()
        .map(|t| {
            let (s, tr) = beam::trace(&plan, t, false, &settings).unwrap();
            let d = plan.evaluate(&s, t, false).1.distance;
            let lastbeam = tr.levels.last().unwrap();
            let res: Vec<Pose> = lastbeam.iter().map(|e| e.0).collect();
            let c9 = clusters(&res, 1e-9, l);
            let c3 = clusters(&res, 1e-3, l);
            let c2 = clusters(&res, 1e-2, l);
            let mut parents: Vec<&[usize]> = lastbeam.iter().map(|e| &e.1[..e.1.len() - 1]).collect();
            parents.sort();
            parents.dedup();
            let np = parents.len();
            // Common prefix of all entries of the last beam.
            let first = &lastbeam[0].1;
            let common = (0..first.len()).take_while(|&i| lastbeam.iter().all(|e| e.1[i] == first[i])).count();
            let since = first.len() - common;
            let best = tr.last.iter().map(|x| x.3).fold(f64::INFINITY, f64::min);
            let rank = tr.last.iter().position(|x| x.3 == best).unwrap();
            let near2 = tr.last.iter().filter(|x| x.3 <= 2.0 * best).count();
            // Distinct residuals among the last level's children (sorted by x, then scanned).
            let mut xs: Vec<Pose> = tr.last.iter().map(|x| x.1).collect();
            xs.sort_by(|a, b| a.x.total_cmp(&b.x));
            let mut copies = 0;
            for i in 0..xs.len() {
                let mut j = i + 1;
                while j < xs.len() && xs[j].x - xs[i].x < 1e-9 {
                    let dt = wsdensity::ik::distance::angle_difference(xs[i].theta, xs[j].theta);
                    if (xs[j].y - xs[i].y).abs() < 1e-9 && dt.abs() < 1e-9 {
                        copies += 1;
                        break;
                    }
                    j += 1;
                }
            }
            let ld = plan.field(b).log_density_at(t, false);
            Row { d, copies, c9, c3, c2, np, since, rank, near2, ld, states: s }
        })
        .collect();
    let col = |f: &dyn Fn(&Row) -> f64| -> Vec<f64> { rows.iter().map(f).collect() };
    let d = col(&|r| r.d);
    let show = |name: &str, v: &[f64]| {
        println!("{name:<34} p10 {:>10.4e} med {:>10.4e} p90 {:>10.4e}", q(v, 0.1), q(v, 0.5), q(v, 0.9));
    };
    println!("B = {b}, head {h}, W = {w}, C = {c}, spread {spread:e}, n = {}", rows.len());
    show("d", &d);
    let fails = d.iter().filter(|x| !x.is_finite() || **x > 0.2).count();
    println!("d: max {:.4e}, failures (NaN or > 0.2, the module width) {fails}", q(&d, 1.0));
    show("last beam: distinct within 1e-9", &col(&|r| r.c9 as f64));
    show("last beam: clusters within 1e-3", &col(&|r| r.c3 as f64));
    show("last beam: clusters within 1e-2", &col(&|r| r.c2 as f64));
    show("last beam: distinct parents", &col(&|r| r.np as f64));
    show("levels since one common ancestor", &col(&|r| r.since as f64));
    show("last children that copy a later one", &col(&|r| r.copies as f64));
    show("cost rank of the winning child", &col(&|r| r.rank as f64));
    show("children within 2x the best d", &col(&|r| r.near2 as f64));
    // d against the target's density in rho_B (rim targets have low density).
    let ld = col(&|r| r.ld);
    show("ln rho_B at the target", &ld);
    let (lo, hi) = (q(&ld, 0.25), q(&ld, 0.75));
    for (name, f) in [
        ("d, targets of the lowest ln rho_B quarter", &(|x: f64| x <= lo) as &dyn Fn(f64) -> bool),
        ("d, targets of the middle half", &|x: f64| x > lo && x < hi),
        ("d, targets of the highest quarter", &|x: f64| x >= hi),
    ] {
        let v: Vec<f64> = rows.iter().filter(|r| f(r.ld)).map(|r| r.d).collect();
        show(name, &v);
    }
    // RESOLVE=K: each solution's last K modules solved again exactly (the benchmark's reference).
    if let Ok(k) = std::env::var("RESOLVE") {
        let k: usize = k.parse().unwrap();
        let sub = Plan::build(
            &paper(k),
            &wsdensity::ik::PlanOptions { angle_weight: Some(l), ..wsdensity::ik::PlanOptions::default() },
        )
        .unwrap();
        let pre = paper(b - k);
        let ex = SolveOptions { solver: wsdensity::ik::Solver::Exact, ..SolveOptions::default() };
        let gap: Vec<f64> = rows
            .par_iter()
            .zip(&targets)
            .map(|(r, t)| {
                let res = end_frame(&pre, &r.states[..b - k]).inverse().compose(t);
                r.d - sub.solve(&res, &ex).unwrap().distance
            })
            .collect();
        show(&format!("gap to re-solving the last {k}"), &gap);
        println!(
            "  p99 {:.4e}, zero (< 1e-12) {:.1}%",
            q(&gap, 0.99),
            100.0 * gap.iter().filter(|g| **g < 1e-12).count() as f64 / gap.len() as f64
        );
    }
    if let (Some(b2), Some(p2)) = (a.get(5), a.get(6)) {
        let b2: usize = b2.parse().unwrap();
        let plan2 = Plan::load(std::path::Path::new(p2), &paper(b2), 8 << 30).unwrap();
        let f2 = plan.field(b2);
        let pre = paper(b - b2);
        let res: Vec<Pose> =
            rows.iter().zip(&targets).map(|(r, t)| end_frame(&pre, &r.states[..b - b2]).inverse().compose(t)).collect();
        let ld2: Vec<f64> = res.iter().map(|r| f2.log_density_at(r, false)).collect();
        let d2: Vec<f64> = res.par_iter().map(|r| plan2.solve(r, &o).unwrap().distance).collect();
        show(&format!("ln rho_{b2} at the residual, {b2} left"), &ld2);
        show("d of PLAN2's beam from that residual", &d2);
    }
}
