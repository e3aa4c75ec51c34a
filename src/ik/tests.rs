//! The solvers against their slow twin: brute force over every configuration.

use super::distance::errors;
use super::*;
use crate::manipulator::{Chain, Module, linspace};
use crate::se2::Pose;
use rand::{RngExt, SeedableRng};
use std::f64::consts::PI;
use std::sync::Arc;

fn truss_chain(n: usize) -> Chain {
    let l = linspace(2, 0.15, 0.25);
    Chain::repeat(Module::truss("vgt", 0.2, &l, &l, &l, false).unwrap(), n)
}

/// A mixed chain: truss, revolute, truss, prismatic, revolute.
fn mixed_chain() -> Chain {
    let l = linspace(2, 0.15, 0.25);
    let t = Arc::new(Module::truss("vgt", 0.2, &l, &l, &l, false).unwrap());
    let r = Arc::new(Module::revolute("r", 0.15, &linspace(5, -1.2, 1.2)).unwrap());
    let p = Arc::new(Module::prismatic("p", &[0.05, 0.1, 0.2]).unwrap());
    Chain::new(vec![t.clone(), r.clone(), t, p, r])
}

/// Least d over every configuration.
fn brute(chain: &Chain, t: &Pose, l: f64, po: bool) -> f64 {
    chain.frames().iter().map(|f| errors(&f.pose(), t, l, po).distance).fold(f64::INFINITY, f64::min)
}

fn targets(chain: &Chain, n: usize, seed: u64) -> Vec<Pose> {
    let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(seed);
    let b = chain.position_bounds();
    let frames = chain.frames();
    (0..n)
        .map(|i| match i % 3 {
            // reachable frames, slightly perturbed frames, and uniform in (and beyond) the box
            0 => frames[rng.random_range(0..frames.len())].pose(),
            1 => {
                let f = frames[rng.random_range(0..frames.len())].pose();
                Pose::new(
                    f.x + rng.random_range(-0.03..0.03),
                    f.y + rng.random_range(-0.03..0.03),
                    f.theta + rng.random_range(-0.2..0.2),
                )
            }
            _ => Pose::new(
                rng.random_range(b.x_min - 0.3..b.x_max + 0.3),
                rng.random_range(b.y_min - 0.3..b.y_max + 0.3),
                rng.random_range(-PI..PI),
            ),
        })
        .collect()
}

fn check_all(chain: &Chain, exact_tail: Option<usize>, l: f64) {
    let plan =
        Plan::build(chain, &PlanOptions { angle_weight: Some(l), exact_tail, ..PlanOptions::default() }).unwrap();
    let solve = |t: &Pose, solver, po, beam| {
        plan.solve(t, &SolveOptions { solver, position_only: po, beam, ..SolveOptions::default() }).unwrap()
    };
    for po in [false, true] {
        for t in targets(chain, 90, 7 + exact_tail.unwrap_or(0) as u64) {
            let want = brute(chain, &t, l, po);
            let exact = solve(&t, Solver::Exact, po, 1);
            assert!(
                (exact.distance - want).abs() < 1e-12,
                "exact {} vs brute force {want} at {t:?} (po {po})",
                exact.distance
            );
            let (g, e) = plan.evaluate(&exact.states, &t, po);
            assert_eq!((g, e.distance), (exact.reached, exact.distance));
            for w in [1, 4, 64] {
                let beam = solve(&t, Solver::Beam, po, w);
                assert!(beam.distance >= exact.distance - 1e-12, "beam {w} beat the optimum at {t:?}");
                assert_eq!(beam.states.len(), chain.len());
            }
            let greedy = solve(&t, Solver::Greedy, po, 1);
            assert!(greedy.distance >= exact.distance - 1e-12);
        }
    }
}

#[test]
fn exact_equals_brute_force_on_a_truss_chain() {
    for m in [1, 2, 3, 5] {
        check_all(&truss_chain(5), Some(m), 0.2);
    }
}

#[test]
fn exact_equals_brute_force_on_a_mixed_chain() {
    check_all(&mixed_chain(), Some(2), 0.3);
    check_all(&mixed_chain(), None, 1.0);
}

#[test]
fn beam_wide_enough_is_exact_and_reachable_targets_are_hit() {
    let chain = truss_chain(5);
    let plan =
        Plan::build(&chain, &PlanOptions { angle_weight: Some(0.2), exact_tail: Some(2), ..PlanOptions::default() })
            .unwrap();
    let frames = chain.frames();
    for t in targets(&chain, 60, 3) {
        let o = |c| SolveOptions { beam: 512, completions: Some(c), ..SolveOptions::default() };
        let beam = plan.solve(&t, &o(usize::MAX)).unwrap();
        assert!((beam.distance - brute(&chain, &t, 0.2, false)).abs() < 1e-12);
        // Completing a longer prefix of the same cost-ordered children never does worse (up to
        // the rounding of d recomputed from the states: reachable targets end at ~1e-16).
        let mut last = f64::INFINITY;
        for c in [1, 8, 64, 512, 4096] {
            let d = plan.solve(&t, &o(c)).unwrap().distance;
            assert!(d <= last + 1e-12, "{c} completions: {d} > {last}");
            last = d;
        }
        assert_eq!(last, beam.distance, "4096 completions are all the children");
    }
    let t = frames[1234].pose();
    let s = plan.solve(&t, &SolveOptions { solver: Solver::Exact, ..SolveOptions::default() }).unwrap();
    assert!(s.distance < 1e-9 && !s.outside);
    let far = plan.solve(&Pose::new(5.0, 0.0, 0.0), &SolveOptions::default()).unwrap();
    assert!(far.outside && far.distance > 3.0);
}

#[test]
fn beam_keeps_one_entry_of_coinciding_residuals() {
    // The binary truss's 4 pure translations (q_left = q_right) commute, so the same frame is
    // reached in several orders; without the spread rule the beam holds such copies, with it
    // (the default) no two entries of any level are closer than the spread, and a beam as wide
    // as the head is still exact (every dropped copy had the copy's completions).
    let chain = truss_chain(6);
    let plan =
        Plan::build(&chain, &PlanOptions { angle_weight: Some(0.2), exact_tail: Some(2), ..PlanOptions::default() })
            .unwrap();
    let spread = plan.spread(&SolveOptions::default());
    assert_eq!(spread, plan::DEFAULT_SPREAD_PER_REACH * distance::default_angle_weight(&chain));
    let settings = |spread| beam::Settings { width: 16, completions: 128, spread };
    let min_gap = |t: &beam::Trace| {
        let mut m = f64::INFINITY;
        for level in &t.levels {
            for (i, a) in level.iter().enumerate() {
                for b in &level[i + 1..] {
                    m = m.min(errors(&a.0, &b.0, 0.2, false).distance);
                }
            }
        }
        m
    };
    let mut copies = 0;
    for t in targets(&chain, 30, 9) {
        let (_, off) = beam::trace(&plan, &t, false, &settings(0.0)).unwrap();
        copies += usize::from(min_gap(&off) < 1e-12);
        let (states, on) = beam::trace(&plan, &t, false, &settings(spread)).unwrap();
        assert!(min_gap(&on) >= spread, "entries closer than the spread at {t:?}");
        assert_eq!(
            states,
            plan.solve(&t, &SolveOptions { beam: 16, completions: Some(128), ..SolveOptions::default() })
                .unwrap()
                .states
        );
        let wide =
            plan.solve(&t, &SolveOptions { beam: 4096, completions: Some(usize::MAX), ..SolveOptions::default() });
        assert!((wide.unwrap().distance - brute(&chain, &t, 0.2, false)).abs() < 1e-12);
    }
    assert!(copies > 0, "no beam without the rule held two entries of one residual");
}

#[test]
fn default_completions_grow_with_the_head() {
    // 192 per head module: the paper arm's head of 4 gets the 768 measured there.
    assert_eq!(plan::default_completions(4), 768);
    assert_eq!(plan::default_completions(12), 12 * plan::DEFAULT_COMPLETIONS_PER_HEAD_MODULE);
    let chain = truss_chain(5);
    let plan =
        Plan::build(&chain, &PlanOptions { angle_weight: Some(0.2), exact_tail: Some(2), ..PlanOptions::default() })
            .unwrap();
    assert_eq!((plan.head(), plan.exact_tail(), plan.angle_weight()), (3, 2, 0.2));
    assert_eq!(plan.completions(&SolveOptions::default()), 576);
    assert_eq!(plan.completions(&SolveOptions { completions: Some(5), ..SolveOptions::default() }), 5);
    // A narrow beam (W = 2: 16 children at the last head level) so that few completions differ.
    let narrow = |c| SolveOptions { beam: 2, completions: c, ..SolveOptions::default() };
    let mut fewer_is_worse = 0;
    for t in targets(&chain, 40, 5) {
        let d = plan.solve(&t, &narrow(None)).unwrap().distance;
        assert_eq!(d, plan.solve(&t, &narrow(Some(576))).unwrap().distance);
        let one = plan.solve(&t, &narrow(Some(1))).unwrap().distance;
        assert!(d <= one + 1e-12);
        fewer_is_worse += usize::from(d < one - 1e-12);
    }
    assert!(fewer_is_worse > 0, "one completion was as good as the default on every target");
}

#[test]
fn bad_queries_are_refused() {
    let chain = truss_chain(3);
    let plan = Plan::build(&chain, &PlanOptions { exact_tail: Some(1), ..PlanOptions::default() }).unwrap();
    let e = plan.solve(&Pose::new(f64::NAN, 0.0, 0.0), &SolveOptions::default()).unwrap_err();
    assert!(e.to_string().contains("`x`"), "{e}");
    let po = SolveOptions { position_only: true, ..SolveOptions::default() };
    assert!(plan.solve(&Pose::new(0.0, 0.5, f64::NAN), &po).is_ok());
    // Position only: θ is free (NaN allowed, answered as θ = 0), x and y are not.
    for solver in [Solver::Exact, Solver::Greedy, Solver::Beam] {
        let o = SolveOptions { solver, ..po };
        let free = plan.solve(&Pose::new(0.1, 0.4, f64::NAN), &o).unwrap();
        assert_eq!(free, plan.solve(&Pose::new(0.1, 0.4, 0.0), &o).unwrap(), "{solver:?}");
        assert!(free.distance.is_finite() && free.angle_error == 0.0);
        let e = plan.solve(&Pose::new(f64::NAN, 0.4, 0.0), &o).unwrap_err();
        assert!(e.to_string().contains("`x`"), "{e}");
    }
    let e = plan
        .solve(
            &Pose::new(0.0, 0.5, 0.0),
            &SolveOptions { solver: Solver::Exact, max_exact_queries: 10.0, ..SolveOptions::default() },
        )
        .unwrap_err();
    assert!(e.to_string().contains("64 configurations") && e.to_string().contains("--solver beam"), "{e}");
    // The limit is inclusive: a head of exactly `max_exact_queries` configurations is solved.
    let at = |limit| SolveOptions { solver: Solver::Exact, max_exact_queries: limit, ..SolveOptions::default() };
    assert!(plan.solve(&Pose::new(0.0, 0.5, 0.0), &at(64.0)).is_ok());
    assert!(plan.solve(&Pose::new(0.0, 0.5, 0.0), &at(63.0)).is_err());
    assert!(plan.solve(&Pose::new(0.0, 0.5, 0.0), &SolveOptions { beam: 0, ..SolveOptions::default() }).is_err());
    let e = plan.solve(&Pose::new(0.0, 0.5, 0.0), &SolveOptions { completions: Some(0), ..SolveOptions::default() });
    assert!(e.unwrap_err().to_string().contains("completions"));
    for bad in [f64::NAN, -1e-3, f64::INFINITY] {
        let e = plan.solve(&Pose::new(0.0, 0.5, 0.0), &SolveOptions { spread: Some(bad), ..SolveOptions::default() });
        assert!(e.unwrap_err().to_string().contains("spread"), "{bad}");
    }
    assert!(Plan::build(&chain, &PlanOptions { exact_tail: Some(4), ..PlanOptions::default() }).is_err());
    for bad in [-1.0, f64::NAN, f64::INFINITY] {
        let e = Plan::build(&chain, &PlanOptions { angle_weight: Some(bad), ..PlanOptions::default() }).unwrap_err();
        assert!(e.to_string().contains("angle-weight"), "{bad}: {e}");
    }
}

#[test]
fn plans_round_trip_and_refuse_other_chains() {
    let chain = mixed_chain();
    let plan = Plan::build(&chain, &PlanOptions { exact_tail: Some(3), ..PlanOptions::default() }).unwrap();
    let dir = tempfile::tempdir().unwrap();
    plan.save(dir.path()).unwrap();
    let back = Plan::load(dir.path(), &chain, 1 << 30).unwrap();
    assert!(back.tree.is_mapped(), "a loaded plan maps its tree instead of rebuilding it");
    assert_eq!(back.fields, plan.fields);
    assert_eq!((back.angle_weight(), back.exact_tail()), (plan.angle_weight(), plan.exact_tail()));
    // The loaded plan answers every solver, with and without θ, exactly as the built one.
    for t in targets(&chain, 60, 11) {
        for solver in [Solver::Beam, Solver::Exact, Solver::Greedy] {
            for position_only in [false, true] {
                let o = SolveOptions { solver, position_only, beam: 4, ..SolveOptions::default() };
                let (a, b) = (back.solve(&t, &o).unwrap(), plan.solve(&t, &o).unwrap());
                if solver == Solver::Exact {
                    // The parallel exact walk may return either of two tied optima.
                    assert_eq!(a.distance, b.distance, "exact at {t:?}");
                } else {
                    assert_eq!(a, b, "{solver:?} at {t:?}");
                }
            }
        }
    }
    // A loaded plan saves again to the same files.
    let again = tempfile::tempdir().unwrap();
    back.save(again.path()).unwrap();
    for f in ["fields.f32", file::TREE_FILE] {
        assert_eq!(std::fs::read(again.path().join(f)).unwrap(), std::fs::read(dir.path().join(f)).unwrap(), "{f}");
    }
    let other = truss_chain(5);
    let e = Plan::load(dir.path(), &other, 1 << 30).unwrap_err();
    assert!(e.to_string().contains("different manipulator") && e.to_string().contains("ik-plan"), "{e}");
    // A tree file that does not match plan.json, or is missing: refused, naming the file.
    let tp = dir.path().join(file::TREE_FILE);
    let tree = std::fs::read(&tp).unwrap();
    std::fs::write(&tp, &tree[..tree.len() - 8]).unwrap();
    let e = Plan::load(dir.path(), &chain, 1 << 30).unwrap_err().to_string();
    assert!(e.contains(file::TREE_FILE) && e.contains("bytes"), "{e}");
    std::fs::remove_file(&tp).unwrap();
    assert!(Plan::load(dir.path(), &chain, 1 << 30).unwrap_err().to_string().contains(file::TREE_FILE));
    std::fs::write(&tp, &tree).unwrap();
    assert!(Plan::load(dir.path(), &chain, 1 << 30).is_ok());
    // Older formats are refused with a message.
    let pj = dir.path().join("plan.json");
    let text = std::fs::read_to_string(&pj)
        .unwrap()
        .replace(&format!("\"format_version\": {FORMAT_VERSION}"), "\"format_version\": 1");
    std::fs::write(&pj, text).unwrap();
    let e = Plan::load(dir.path(), &chain, 1 << 30).unwrap_err().to_string();
    assert!(
        e.contains("format version 1")
            && e.contains(&format!("reads version {FORMAT_VERSION}"))
            && e.contains("ik-plan"),
        "{e}"
    );
    std::fs::write(dir.path().join("fields.f32"), b"xx").unwrap();
    assert!(Plan::load(dir.path(), &chain, 1 << 30).is_err());
}

#[test]
fn a_plan_json_whose_tail_or_fields_do_not_fit_the_chain_is_refused() {
    // An exact tail of the whole chain is a plan like any other.
    let whole = truss_chain(3);
    let plan = Plan::build(&whole, &PlanOptions { exact_tail: Some(3), ..PlanOptions::default() }).unwrap();
    let dir = tempfile::tempdir().unwrap();
    plan.save(dir.path()).unwrap();
    let back = Plan::load(dir.path(), &whole, 1 << 30).unwrap();
    assert_eq!((back.exact_tail(), back.fields.len()), (3, 3));
    // Edited plan.json: a tail of none or of more modules than the chain, a field missing.
    let pj = dir.path().join("plan.json");
    let good: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&pj).unwrap()).unwrap();
    type Edit = fn(&mut serde_json::Value);
    let edits: [(&str, Edit); 3] = [
        ("exact_tail 0", |j| j["exact_tail"] = 0.into()),
        ("exact_tail 4", |j| j["exact_tail"] = 4.into()),
        ("2 fields", |j| {
            j["fields"].as_array_mut().unwrap().pop();
        }),
    ];
    for (what, edit) in edits {
        let mut j = good.clone();
        edit(&mut j);
        std::fs::write(&pj, serde_json::to_string(&j).unwrap()).unwrap();
        let e = Plan::load(dir.path(), &whole, 1 << 30).unwrap_err().to_string();
        assert!(e.contains("plan.json") && e.contains("do not fit 3 modules"), "{what}: {e}");
    }
}

#[test]
fn paths_prefer_few_changes() {
    let chain = truss_chain(5);
    let plan =
        Plan::build(&chain, &PlanOptions { angle_weight: Some(0.2), exact_tail: Some(3), ..PlanOptions::default() })
            .unwrap();
    let start = crate::ik::distance::end_frame(&chain, &[1, 2, 3, 4, 5]);
    // Steps of 0.02: with no tolerance the path changes 17 module states, with 0.03 it
    // changes 10 (measured on this chain).
    let path: Vec<Pose> = (0..10).map(|i| Pose::new(start.x + 0.02 * i as f64, start.y, start.theta)).collect();
    let loose = plan.solve_path(&path, &SolveOptions::default(), 0.03).unwrap();
    let tight = plan.solve_path(&path, &SolveOptions::default(), 0.0).unwrap();
    let total = |p: &[(Solution, usize)]| p.iter().map(|s| s.1).sum::<usize>();
    assert!(total(&loose) < total(&tight), "{} vs {}", total(&loose), total(&tight));
    assert_eq!((loose.len(), tight.len()), (10, 10));
    for p in [&loose, &tight] {
        assert_eq!(p[0].1, 0);
        for w in p.windows(2) {
            let changed = w[1].0.states.iter().zip(&w[0].0.states).filter(|(a, b)| a != b).count();
            assert_eq!(w[1].1, changed);
        }
    }
    for (((a, _), (b, _)), t) in loose.iter().zip(&tight).zip(&path) {
        let best = plan.solve(t, &SolveOptions::default()).unwrap();
        assert!(a.distance <= best.distance + 0.03 + 1e-12);
        // No tolerance: at least as good as the (beam) answer, which another candidate may beat.
        assert!(b.distance <= best.distance, "{} vs {}", b.distance, best.distance);
    }
    // A batch answers like one query at a time, in order.
    let batch = plan.solve_batch(&path, &SolveOptions::default());
    assert_eq!(batch.len(), path.len());
    for (r, t) in batch.into_iter().zip(&path) {
        assert_eq!(r.unwrap(), plan.solve(t, &SolveOptions::default()).unwrap());
    }
}

/// Every state tuple of modules with these state counts, the last module fastest.
fn configurations(counts: &[usize]) -> Vec<Vec<usize>> {
    let mut out = vec![vec![]];
    for &n in counts {
        out = out.into_iter().flat_map(|c| (0..n).map(move |s| [c.clone(), vec![s]].concat())).collect();
    }
    out
}

/// The rule of [`Plan::solve_path`] the slow way: the tail re-solved by brute force over every
/// tail configuration (in the query's own metric), then the candidate with the fewest changes
/// among those within `tolerance` of the best, the first on ties.
fn path_twin(plan: &Plan, targets: &[Pose], opts: &SolveOptions, tolerance: f64) -> Vec<Vec<usize>> {
    let chain = &plan.chain;
    let h = chain.len() - plan.exact_tail;
    let tails = configurations(&chain.modules[h..].iter().map(|m| m.states.len()).collect::<Vec<_>>());
    let mut out: Vec<Vec<usize>> = vec![];
    for t in targets {
        let best = plan.solve(t, opts).unwrap();
        let Some(prev) = out.last() else {
            out.push(best.states);
            continue;
        };
        let d = |s: &[usize]| plan.evaluate(s, t, opts.position_only).1.distance;
        let resolved =
            tails.iter().map(|tail| [&prev[..h], &tail[..]].concat()).min_by(|a, b| d(a).total_cmp(&d(b))).unwrap();
        let changes = |s: &[usize]| s.iter().zip(prev).filter(|(a, b)| a != b).count();
        let mut chosen: Option<Vec<usize>> = None;
        for c in [best.states.clone(), prev.clone(), resolved] {
            if d(&c) > best.distance + tolerance {
                continue;
            }
            let better = match &chosen {
                None => true,
                Some(o) => (changes(&c), d(&c)) < (changes(o), d(o)),
            };
            if better {
                chosen = Some(c);
            }
        }
        out.push(chosen.unwrap_or(best.states));
    }
    out
}

/// The plan of the path and beam twins: angle weight 0.3, an exact tail of 2 modules.
fn mixed_plan(chain: &Chain) -> Plan {
    Plan::build(chain, &PlanOptions { angle_weight: Some(0.3), exact_tail: Some(2), ..PlanOptions::default() }).unwrap()
}

#[test]
fn paths_follow_their_rule_against_a_brute_force_twin() {
    // A random walk of small steps (position and angle) through the mixed chain's workspace:
    // the re-solved tail is often the candidate chosen, and the position-only tail (nearest in
    // position) differs from the full one (nearest in the weighted distance).
    let chain = mixed_chain();
    let plan = mixed_plan(&chain);
    let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(11);
    let mut at = crate::ik::distance::end_frame(&chain, &[3, 1, 5, 2, 4]);
    let walk: Vec<Pose> = (0..60)
        .map(|_| {
            at = Pose::new(
                at.x + rng.random_range(-0.04..0.04),
                at.y + rng.random_range(-0.04..0.04),
                at.theta + rng.random_range(-0.3..0.3),
            );
            at
        })
        .collect();
    for position_only in [false, true] {
        let opts = SolveOptions { position_only, ..SolveOptions::default() };
        for tolerance in [0.0, 0.02, 0.1] {
            let path = plan.solve_path(&walk, &opts, tolerance).unwrap();
            let twin = path_twin(&plan, &walk, &opts, tolerance);
            for (i, ((s, n), want)) in path.iter().zip(&twin).enumerate() {
                assert_eq!(&s.states, want, "step {i}, position only {position_only}, tolerance {tolerance}");
                let prev = if i == 0 { want } else { &twin[i - 1] };
                assert_eq!(*n, s.states.iter().zip(prev).filter(|(a, b)| a != b).count());
            }
        }
    }
}

/// The beam level by level against its definition: each level keeps the `width` cheapest
/// children of the one before, a child's cost the cost field of the modules still to come at
/// its residual target `f⁻¹·r`, at least the hull bound of those modules; the last head level
/// lists every child in cost order.
#[test]
fn beam_levels_rank_children_by_the_remaining_tails_cost() {
    let chain = mixed_chain();
    let plan = mixed_plan(&chain);
    let (b, h, width) = (chain.len(), 3, 4);
    let settings = beam::Settings { width, completions: 1000, spread: 0.0 };
    for (n, t) in targets(&chain, 12, 21).into_iter().enumerate() {
        let po = n % 2 == 1;
        let (_, trace) = beam::trace(&plan, &t, po, &settings).unwrap();
        assert_eq!(trace.levels.len(), h - 1);
        let mut beam: Vec<(Pose, Vec<usize>)> = vec![(t, vec![])];
        for k in 0..h {
            let m = b - k - 1;
            let mut children: Vec<(f64, Pose, Vec<usize>)> = Vec::new();
            for (r, states) in &beam {
                for (s, pose) in chain.modules[k].states.iter().enumerate() {
                    let next = pose.inverse().compose(r);
                    let cost = plan.field(m).cost_at(&next, po).max(plan.reach.lower_bound(k + 1, next.x, next.y));
                    children.push((cost, next, [&states[..], &[s]].concat()));
                }
            }
            children.sort_by(|a, c| a.0.total_cmp(&c.0));
            if k + 1 == h {
                assert_eq!(trace.last.len(), children.len());
                for ((cost, r, _, _), (want, wr, _)) in trace.last.iter().zip(&children) {
                    assert!((cost - want).abs() < 1e-9 && (r.x - wr.x).abs() < 1e-12, "target {n}: last level");
                }
                break;
            }
            children.truncate(width);
            let mut got = trace.levels[k].clone();
            got.sort_by(|a, c| a.2.total_cmp(&c.2));
            assert_eq!(got.len(), width);
            for ((r, states, cost), (want, wr, ws)) in got.iter().zip(&children) {
                assert_eq!(states, ws, "target {n}, level {k}");
                assert!((cost - want).abs() < 1e-9 && (r.y - wr.y).abs() < 1e-12, "target {n}, level {k}");
            }
            beam = children.into_iter().map(|(_, r, s)| (r, s)).collect();
        }
    }
}

#[test]
fn default_exact_tail_is_the_longest_that_fits() {
    // 8 states a module: 8^m frames for a tail of m.
    let long = truss_chain(10);
    assert_eq!(plan::default_exact_tail(&long, plan::DEFAULT_MAX_TAIL_FRAMES), 8, "2^24 frames: 8 modules");
    assert_eq!(plan::default_exact_tail(&long, 64), 2);
    assert_eq!(plan::default_exact_tail(&long, 511), 2);
    assert_eq!(plan::default_exact_tail(&long, 512), 3);
    assert_eq!(plan::default_exact_tail(&long, 1), 1, "at least one module");
    assert_eq!(plan::default_exact_tail(&truss_chain(3), u64::MAX), 3, "at most the chain");
    // Mixed radix (truss 8, revolute 5, truss 8, prismatic 3, revolute 5): tails of 1 to 5
    // modules have 5, 15, 120, 600 and 4800 frames.
    let mixed = mixed_chain();
    let tails: Vec<usize> =
        [4, 5, 14, 15, 119, 120, 599, 600, 4800].iter().map(|&n| plan::default_exact_tail(&mixed, n)).collect();
    assert_eq!(tails, [1, 1, 1, 2, 2, 3, 3, 4, 5]);
}

#[test]
fn solver_names_and_plan_debug() {
    let names: Vec<&str> = [Solver::Exact, Solver::Greedy, Solver::Beam].iter().map(|s| s.name()).collect();
    assert_eq!(names, ["exact", "greedy", "beam"]);
    let chain = truss_chain(3);
    let plan = Plan::build(&chain, &PlanOptions { exact_tail: Some(2), ..PlanOptions::default() }).unwrap();
    assert_eq!(plan.fingerprint(), plan::fingerprint(&chain));
    for m in 1..=3 {
        assert_eq!(plan.field(m).modules, m);
    }
    let t0 = std::time::Instant::now();
    let again = Plan::build(&chain, &PlanOptions { exact_tail: Some(2), ..PlanOptions::default() }).unwrap();
    let wall = t0.elapsed().as_secs_f64();
    assert!(again.build_seconds() > 0.0 && again.build_seconds() <= wall, "{} of {wall}", again.build_seconds());
    let debug = format!("{plan:?}");
    let fp = format!("{:016x}", plan::fingerprint(&chain));
    assert!(debug.contains("modules: 3") && debug.contains(&fp) && debug.contains("exact_tail: 2"), "{debug}");
}

#[test]
fn fingerprint_is_fnv_1a_of_the_counts_and_state_bits() {
    // The twin: FNV-1a 64 written out over the byte stream, checked on the standard vectors.
    fn fnv1a(bytes: &[u8]) -> u64 {
        bytes.iter().fold(0xcbf2_9ce4_8422_2325u64, |h, &b| (h ^ u64::from(b)).wrapping_mul(0x100_0000_01b3))
    }
    assert_eq!(fnv1a(b""), 0xcbf2_9ce4_8422_2325);
    assert_eq!(fnv1a(b"a"), 0xaf63_dc4c_8601_ec8c);
    assert_eq!(fnv1a(b"foobar"), 0x8594_4171_f739_67e8);
    let chain = mixed_chain();
    let mut bytes = (chain.len() as u64).to_le_bytes().to_vec();
    for m in &chain.modules {
        bytes.extend((m.len() as u64).to_le_bytes());
        for s in &m.states {
            for v in [s.x, s.y, s.theta] {
                bytes.extend(v.to_bits().to_le_bytes());
            }
        }
    }
    assert_eq!(plan::fingerprint(&chain), fnv1a(&bytes));
}
