//! The beam solver ([docs/ik.md](../../docs/ik.md), "Beam search and its ranking").
//!
//! Base first over the head (the first `B − M` modules) it keeps the `W` best partial
//! configurations. Every child of the beam is ranked by the *cost* field of the tail that must
//! still complete it, at the child's residual target `r = P⁻¹·t` — an estimate of the distance
//! that tail can still reach ([`super::density`]): the density decides inside the tail's
//! workspace (denser is better), and outside it the distance to the nearest occupied bin does,
//! which is what keeps the rule from failing near the workspace boundary (the plain density is
//! zero for every residual outside and ranks them all alike). The rank is at least the distance
//! from the residual's position to the support half-planes holding the exact position hull of
//! the remaining modules ([`super::reach::Reach::lower_bound`], a lower bound of `d`): convolved densities of long tails spread past the true boundary, and
//! without that bound the beam followed them out of reach (B = 32 paper modules: 95 of 10^4
//! targets ended more than a module width off). At the last head module the `C` cheapest
//! children of the beam (`--completions C`) are completed exactly by a nearest-frame query in
//! the exact tail's k-d tree (within the best distance so far, in cost order; a child is skipped
//! when its residual is farther from the tail's position hull than that), so the answer is the
//! optimum over those `C` heads. The queries are most of a solve's time; a wider beam completing
//! fewer children beat a narrower one completing all (measurements at `DEFAULT_BEAM`, plan.rs).
//!
//! A level keeps a child only if its residual lies at least the *spread* from every cheaper
//! kept child's (`keep_spread`): entries with one residual have the same completions, and
//! commuting module states make many of them (the same frame in another order). Without the
//! rule, on 64 paper modules the last level's 48 entries held a median of 6 distinct residuals
//! and the error grew with the chain's length (`ik::plan::DEFAULT_SPREAD_PER_REACH`).

use super::plan::Plan;
use crate::error::Result;
use crate::se2::{Frame, Pose, wrap_angle};
use std::f64::consts::{PI, TAU};

/// A partial configuration: the residual target `P⁻¹·t` its tail must still reach, and its states.
#[derive(Clone)]
struct Partial {
    residual: Pose,
    states: Vec<usize>,
}

/// A child of the beam: its cost, its parent's index in the beam, its state, its residual.
pub(crate) type Child = (f64, u32, u32, Pose);

/// `f⁻¹·r` from `f`'s stored rotation (no trigonometry): the residual target after one more
/// module in state `f`, from the residual `r` before it.
#[inline]
pub(crate) fn step_residual(f: &Frame, r: &Pose) -> Pose {
    let (dx, dy) = (r.x - f.x, r.y - f.y);
    // Both angles are in [−π, π) (frames and residuals are wrapped), so one turn at most.
    let t = r.theta - f.theta;
    let theta = if t >= PI {
        t - TAU
    } else if t < -PI {
        t + TAU
    } else {
        t
    };
    let theta = if (-PI..PI).contains(&theta) { theta } else { wrap_angle(theta) };
    Pose { x: f.c * dx + f.s * dy, y: -f.s * dx + f.c * dy, theta }
}

/// How the beam searches ([`solve`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Settings {
    /// Beam width `W`: partial configurations kept a level.
    pub width: usize,
    /// Children of the last head level completed by an exact tail query, cheapest first.
    pub completions: usize,
    /// Least distance `d` between the residual targets of two kept entries (0: none).
    pub spread: f64,
}

/// `d²` between two residual targets, `ℓ` the angle weight (θ periodic; both in `[−π, π)`).
#[inline]
fn residual_distance2(a: &Pose, b: &Pose, l: f64) -> f64 {
    let t = (a.theta - b.theta).abs();
    let t = if t > PI { TAU - t } else { t };
    let (dx, dy) = (a.x - b.x, a.y - b.y);
    dx * dx + dy * dy + (l * t) * (l * t)
}

/// Keeps the `width` cheapest children whose residuals lie at least `spread` from every cheaper
/// kept child's (`ℓ` the angle weight), in cost order; fewer when not that many are so spread.
/// `spread = 0` keeps the `width` cheapest (ties in any order).
pub(crate) fn keep_spread(children: &mut Vec<Child>, width: usize, spread: f64, l: f64) {
    let cmp = |a: &Child, b: &Child| a.0.total_cmp(&b.0);
    if spread <= 0.0 {
        if children.len() > width {
            children.select_nth_unstable_by(width - 1, cmp);
            children.truncate(width);
        }
        return;
    }
    let s2 = spread * spread;
    // Children are sorted in growing cheapest blocks (most levels fill the beam from the first
    // few widths), each block by one selection and a sort of the block only.
    let mut sorted = 0;
    let mut kept = 0;
    let mut i = 0;
    while i < children.len() && kept < width {
        if i == sorted {
            let end = (sorted + 4 * width.max(sorted)).min(children.len());
            let rest = &mut children[sorted..];
            if end - sorted < rest.len() {
                rest.select_nth_unstable_by(end - sorted - 1, cmp);
            }
            rest[..end - sorted].sort_unstable_by(cmp);
            sorted = end;
        }
        let r = children[i].3;
        if children[..kept].iter().all(|c| residual_distance2(&c.3, &r, l) >= s2) {
            children.swap(kept, i);
            kept += 1;
        }
        i += 1;
    }
    children.truncate(kept);
}

/// What one beam query went through ([`trace`]; diagnostics, docs/ik.md "Long chains").
#[derive(Debug, Clone, Default)]
pub struct Trace {
    /// The beam after each head level but the last: per entry its residual target, its states
    /// and its cost.
    pub levels: Vec<Vec<(Pose, Vec<usize>, f64)>>,
    /// Every child of the last head level in cost order: its cost, residual target, parent
    /// index in the last beam, and the distance of its best completion (an unbounded query).
    pub last: Vec<(f64, Pose, usize, f64)>,
}

/// The beam's configuration for `target` with width `width`, completing the `completions`
/// cheapest children of the last head level by the exact tail.
///
/// # Errors
/// When the position-only tree cannot be built.
///
/// # Panics
/// Never: the first query of a step is unbounded, so it always finds a frame.
pub fn solve(plan: &Plan, target: &Pose, position_only: bool, settings: &Settings) -> Result<Vec<usize>> {
    run(plan, target, position_only, settings, None)
}

/// [`solve`], recording every level's beam and every last-level child's best completion.
///
/// # Errors
/// As [`solve`].
pub fn trace(plan: &Plan, target: &Pose, position_only: bool, settings: &Settings) -> Result<(Vec<usize>, Trace)> {
    let mut t = Trace::default();
    let s = run(plan, target, position_only, settings, Some(&mut t))?;
    Ok((s, t))
}

fn run(
    plan: &Plan,
    target: &Pose,
    position_only: bool,
    settings: &Settings,
    mut trace: Option<&mut Trace>,
) -> Result<Vec<usize>> {
    let Settings { width, completions, spread } = *settings;
    let l = if position_only { 0.0 } else { plan.angle_weight };
    let b = plan.chain.len();
    let h = b - plan.exact_tail;
    let tree = plan.tail_tree(position_only)?;
    let mut beam = vec![Partial { residual: target.wrapped(), states: Vec::with_capacity(b) }];
    for k in 0..h {
        let frames = plan.module_frames(k);
        let m = b - k - 1; // modules left after module k
        let field = plan.field(m);
        let last = k + 1 == h;
        let mut children: Vec<Child> = Vec::with_capacity(beam.len() * frames.len());
        for (p, part) in beam.iter().enumerate() {
            for (s, f) in frames.iter().enumerate() {
                let r = step_residual(f, &part.residual);
                // The cost field estimates; the exact hull bounds from below (a residual outside
                // the remaining modules' hull is at least that far from anything they reach,
                // however a convolved density smeared past the boundary).
                let cost = field.cost_at(&r, position_only).max(plan.reach.lower_bound(k + 1, r.x, r.y));
                children.push((cost, p as u32, s as u32, r));
            }
        }
        if last {
            // The exact tail completes every child, cheapest first (a tight bound early).
            children.sort_by(|a, b| a.0.total_cmp(&b.0));
            if let Some(t) = trace.as_deref_mut() {
                t.last = children
                    .iter()
                    .map(|(c, p, _, r)| (*c, *r, *p as usize, tree.nearest(r).distance2.sqrt()))
                    .collect();
            }
            let mut best = f64::INFINITY;
            let mut chosen: Option<(u32, u32, u64)> = None;
            for (_, p, s, r) in children.iter().take(completions) {
                // The exact tail's hull bounds d from below: no query can beat `best` past it.
                let lb = plan.reach.lower_bound(h, r.x, r.y);
                if lb * lb >= best {
                    continue;
                }
                if let Some(hit) = tree.nearest_within(r, best) {
                    best = hit.distance2;
                    chosen = Some((*p, *s, hit.index));
                }
            }
            let (p, s, idx) = chosen.expect("the first query is unbounded");
            let mut states = beam[p as usize].states.clone();
            states.push(s as usize);
            states.extend(tree.states(idx));
            return Ok(states);
        }
        keep_spread(&mut children, width, spread, l);
        if let Some(t) = trace.as_deref_mut() {
            t.levels.push(
                children
                    .iter()
                    .map(|(c, p, s, r)| {
                        let mut st = beam[*p as usize].states.clone();
                        st.push(*s as usize);
                        (*r, st, *c)
                    })
                    .collect(),
            );
        }
        beam = children
            .into_iter()
            .map(|(_, p, s, r)| {
                let mut states = beam[p as usize].states.clone();
                states.push(s as usize);
                Partial { residual: r, states }
            })
            .collect();
    }
    // No head: the whole chain is the exact tail.
    let hit = tree.nearest(target);
    Ok(tree.states(hit.index))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The slow twin of `keep_spread`: every child sorted by cost, then kept when at least
    /// `spread` from every kept one.
    fn keep_spread_slow(children: &[Child], width: usize, spread: f64, l: f64) -> Vec<Child> {
        let mut all = children.to_vec();
        all.sort_by(|a, b| a.0.total_cmp(&b.0));
        let mut kept: Vec<Child> = Vec::new();
        for c in all {
            if kept.len() < width && kept.iter().all(|k| residual_distance2(&k.3, &c.3, l).sqrt() >= spread) {
                kept.push(c);
            }
        }
        kept
    }

    #[test]
    fn keep_spread_equals_its_slow_twin() {
        use rand::{RngExt, SeedableRng};
        let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(11);
        for case in 0..200 {
            let n = rng.random_range(1..400);
            // Few distinct residuals, many copies (as commuting states make), some nearly equal.
            let distinct: Vec<Pose> = (0..rng.random_range(1..60))
                .map(|_| Pose::new(rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0), rng.random_range(-PI..PI)))
                .collect();
            let children: Vec<Child> = (0..n)
                .map(|i| {
                    let r = distinct[rng.random_range(0..distinct.len())];
                    let jitter = if rng.random_bool(0.3) { rng.random_range(-1e-3..1e-3) } else { 0.0 };
                    (rng.random_range(0.0..1.0), i as u32, 0, Pose::new(r.x + jitter, r.y, r.theta))
                })
                .collect();
            let width = rng.random_range(1..80);
            let spread = [0.0, 1e-9, 5e-4, 0.3][case % 4];
            let l = [0.2, 0.0][case % 2];
            let mut fast = children.clone();
            keep_spread(&mut fast, width, spread, l);
            if spread == 0.0 {
                // The `width` cheapest, in any order.
                let mut want: Vec<f64> = children.iter().map(|c| c.0).collect();
                want.sort_by(f64::total_cmp);
                want.truncate(width);
                let mut got: Vec<f64> = fast.iter().map(|c| c.0).collect();
                got.sort_by(f64::total_cmp);
                assert_eq!(got, want, "case {case}");
                continue;
            }
            let slow = keep_spread_slow(&children, width, spread, l);
            let key = |v: &[Child]| v.iter().map(|c| (c.0, c.1)).collect::<Vec<_>>();
            assert_eq!(key(&fast), key(&slow), "case {case}: n {n}, width {width}, spread {spread}");
            if spread == 1e-9 {
                // Only copies are dropped: as many kept as there are distinct residuals.
                let mut d: Vec<Pose> = Vec::new();
                for c in &children {
                    if !d.iter().any(|p| residual_distance2(p, &c.3, l) == 0.0) {
                        d.push(c.3);
                    }
                }
                assert_eq!(fast.len(), d.len().min(width), "case {case}");
            }
        }
        // Fewer distinct residuals than the width, the cheapest children all of one residual:
        // the first block keeps one entry, and the others come from the later blocks, each
        // selected from the rest (n past 20 widths: a third block).
        for width in 3..=7usize {
            for n in [20 * width + 1, 24 * width, 28 * width, 40 * width] {
                let distinct = width - 1;
                let children: Vec<Child> = (0..n)
                    .map(|i| {
                        let r = i * 7 % distinct;
                        let cost = if r == 0 { rng.random_range(0.0..0.5) } else { rng.random_range(0.5..1.0) };
                        (cost, i as u32, 0, Pose::new(r as f64, -(r as f64), 0.1 * r as f64))
                    })
                    .collect();
                let mut fast = children.clone();
                keep_spread(&mut fast, width, 5e-4, 0.2);
                let slow = keep_spread_slow(&children, width, 5e-4, 0.2);
                let key = |v: &[Child]| v.iter().map(|c| (c.0, c.1)).collect::<Vec<_>>();
                assert_eq!(key(&fast), key(&slow), "n {n}, width {width}");
            }
        }
    }

    #[test]
    fn residual_distance_wraps_the_angle() {
        let a = Pose::new(0.0, 0.0, PI - 0.01);
        let b = Pose::new(0.0, 0.0, -PI + 0.01);
        assert!((residual_distance2(&a, &b, 0.5).sqrt() - 0.5 * 0.02).abs() < 1e-12);
        assert_eq!(residual_distance2(&a, &b, 0.0), 0.0);
        let c = Pose::new(0.3, -0.4, 1.0);
        assert!((residual_distance2(&c, &Pose::new(0.0, 0.0, 1.0), 0.2) - 0.25).abs() < 1e-15);
    }

    #[test]
    fn step_residual_is_the_inverse_composed() {
        for (f, r) in [
            (Pose::new(0.1, 0.2, 3.0), Pose::new(-0.4, 0.7, -3.1)),
            (Pose::new(-1.0, 0.0, -3.1), Pose::new(0.0, 0.0, 0.0)),
            (Pose::new(0.3, -0.2, 0.5), Pose::new(1.2, 0.4, 2.9)),
            (Pose::new(0.3, 0.1, -3.0), Pose::new(0.2, 0.2, 9.0)), // an unwrapped residual
            (Pose::new(0.0, 0.1, -PI), Pose::new(0.2, 0.2, 3.0)),
        ] {
            let want = f.inverse().compose(&r);
            let got = step_residual(&Frame::from_pose(&f), &r);
            assert!((got.x - want.x).abs() < 1e-14 && (got.y - want.y).abs() < 1e-14, "{got:?} vs {want:?}");
            assert!(crate::ik::distance::angle_difference(got.theta, want.theta).abs() < 1e-14, "{got:?} vs {want:?}");
        }
    }
}
