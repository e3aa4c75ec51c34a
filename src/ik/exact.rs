//! The exact solver: meet in the middle ([docs/ik.md](../../docs/ik.md), "Why meet in the
//! middle is exact").
//!
//! The chain is split into a head (the first `B − M` modules) and the exact tail (the last `M`,
//! whose frames are in the plan's k-d tree). Because `d(a·b, t) = d(b, a⁻¹·t)`, the optimum is
//! the least, over head configurations `a`, of the nearest tail frame to `a⁻¹·t`: one tree query
//! per head configuration instead of `|A|·|B|` evaluations. The head is walked depth first,
//! children in order of their tail cost so that a good bound is found early; each query only
//! searches within the best distance so far, and a whole subtree is skipped when its residual
//! target is farther from the suffix's position hull ([`super::reach`]) than that — both are
//! bounds, so the result is the true optimum. The distance is the same on every run; when two
//! configurations tie exactly, which one is returned depends on which thread's prefix tightened
//! the shared bound first (each walk only accepts a strictly better frame).

use super::beam::step_residual;
use super::plan::Plan;
use crate::error::{Error, Result};
use crate::se2::Pose;
use std::sync::atomic::{AtomicU64, Ordering};

/// The best `(d², states)` below a head prefix.
struct Best {
    d2: f64,
    states: Vec<usize>,
}

/// What every step of the walk shares.
struct Search<'a> {
    plan: &'a Plan,
    position_only: bool,
    shared: &'a AtomicU64,
}

/// Walks the head below a prefix of `k` modules whose residual target is `r = P⁻¹·t`.
fn walk(cx: &Search, k: usize, r: Pose, states: &mut Vec<usize>, best: &mut Best) -> Result<()> {
    let Search { plan, position_only, shared } = *cx;
    let h = plan.chain.len() - plan.exact_tail;
    let bound = best.d2.min(f64::from_bits(shared.load(Ordering::Relaxed)));
    if k == h {
        let tree = plan.tail_tree(position_only)?;
        if let Some(hit) = tree.nearest_within(&r, bound) {
            best.d2 = hit.distance2;
            best.states = states.clone();
            best.states.extend(tree.states(hit.index));
            shared.fetch_min(hit.distance2.to_bits(), Ordering::Relaxed); // non-negative f64 bits order like the values
        }
        return Ok(());
    }
    let lb = plan.reach.distance(k, r.x, r.y);
    if lb * lb >= bound {
        return Ok(());
    }
    let mut children: Vec<(f64, usize, Pose)> = plan
        .module_frames(k)
        .iter()
        .enumerate()
        .map(|(s, f)| {
            let c = step_residual(f, &r);
            let m = plan.chain.len() - k - 1;
            let score = if m >= 1 { plan.field(m).cost_at(&c, position_only) } else { 0.0 };
            (score, s, c)
        })
        .collect();
    children.sort_by(|a, b| a.0.total_cmp(&b.0));
    for (_, s, c) in children {
        states.push(s);
        walk(cx, k + 1, c, states, best)?;
        states.pop();
    }
    Ok(())
}

/// The optimal configuration for `target` (see the module docs).
///
/// # Errors
/// [`Error::ExactTooLarge`] when the head has more than `max_queries` configurations.
pub fn solve(plan: &Plan, target: &Pose, position_only: bool, max_queries: f64) -> Result<Vec<usize>> {
    let b = plan.chain.len();
    let h = b - plan.exact_tail;
    let head = plan.chain.slice(0..h).configurations();
    if head.as_f64() > max_queries {
        return Err(Error::ExactTooLarge {
            head: format!("{} modules, {head} configurations", h),
            tail: format!("{} modules, {} frames", plan.exact_tail, plan.tree.len()),
            limit: max_queries,
        });
    }
    // Split the first levels into at least 64 independent prefixes for the threads.
    let mut prefixes: Vec<(Vec<usize>, Pose)> = vec![(Vec::new(), target.wrapped())];
    let mut depth = 0;
    while depth < h && prefixes.len() < 64 {
        let frames = plan.module_frames(depth);
        prefixes = prefixes
            .into_iter()
            .flat_map(|(s, f)| {
                frames.iter().enumerate().map(move |(i, m)| {
                    let mut s2 = s.clone();
                    s2.push(i);
                    (s2, step_residual(m, &f))
                })
            })
            .collect();
        depth += 1;
    }
    // Good prefixes first, so the shared bound tightens early.
    if depth < b {
        let m = b - depth;
        if m < b && m >= 1 {
            prefixes.sort_by_cached_key(|(_, r)| ordered(plan.field(m).cost_at(r, position_only)));
        }
    }
    let shared = AtomicU64::new(f64::INFINITY.to_bits());
    let cx = Search { plan, position_only, shared: &shared };
    use rayon::prelude::*;
    let results: Vec<Result<Best>> = prefixes
        .into_par_iter()
        .map(|(mut s, f)| {
            let mut best = Best { d2: f64::INFINITY, states: Vec::new() };
            walk(&cx, depth, f, &mut s, &mut best)?;
            Ok(best)
        })
        .collect();
    let mut best = Best { d2: f64::INFINITY, states: Vec::new() };
    for r in results {
        let r = r?;
        if r.d2 < best.d2 {
            best = r;
        }
    }
    debug_assert_eq!(best.states.len(), b);
    Ok(best.states)
}

/// A sort key for non-negative finite or infinite costs.
fn ordered(v: f64) -> u64 {
    if v.is_nan() { u64::MAX } else { v.max(0.0).to_bits() }
}
