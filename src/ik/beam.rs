//! The beam solver ([docs/ik.md](../../docs/ik.md), "Beam search and its ranking").
//!
//! Base first over the head (the first `B − M` modules) it keeps the `W` best partial
//! configurations. Every child of the beam is ranked by the *cost* field of the tail that must
//! still complete it, at the child's residual target `r = P⁻¹·t` — an estimate of the distance
//! that tail can still reach ([`super::density`]): the density decides inside the tail's
//! workspace (denser is better), and outside it the distance to the nearest occupied bin does,
//! which is what keeps the rule from failing near the workspace boundary (the plain density is
//! zero for every residual outside and ranks them all alike). At the last head module every
//! child of the beam is completed exactly by a nearest-frame query in the exact tail's k-d tree
//! (within the best distance so far, children in cost order), so the answer is the optimum over
//! all `W·K` heads that reach the last level.

use super::plan::Plan;
use crate::error::Result;
use crate::se2::{Frame, Pose};

/// A partial configuration: its frame and its states.
#[derive(Clone)]
struct Partial {
    frame: Frame,
    states: Vec<usize>,
}

/// The beam's configuration for `target` with width `width`.
///
/// # Errors
/// When the position-only tree cannot be built.
pub fn solve(plan: &Plan, target: &Pose, position_only: bool, width: usize) -> Result<Vec<usize>> {
    let b = plan.chain.len();
    let h = b - plan.exact_tail;
    let tree = plan.tail_tree(position_only)?;
    let residual = |f: &Frame| f.pose().inverse().compose(target);
    let mut beam = vec![Partial { frame: Frame::IDENTITY, states: Vec::with_capacity(b) }];
    for k in 0..h {
        let frames = plan.module_frames(k);
        let m = b - k - 1; // modules left after module k
        let field = plan.field(m);
        let mut children: Vec<(f64, u32, u32, Frame)> = Vec::with_capacity(beam.len() * frames.len());
        for (p, part) in beam.iter().enumerate() {
            for (s, f) in frames.iter().enumerate() {
                let c = part.frame.compose(f);
                children.push((field.cost_at(&residual(&c), position_only), p as u32, s as u32, c));
            }
        }
        if k + 1 == h {
            // The exact tail completes every child.
            children.sort_by(|a, b| a.0.total_cmp(&b.0));
            let mut best = f64::INFINITY;
            let mut chosen: Option<(u32, u32, u64)> = None;
            for (_, p, s, c) in &children {
                if let Some(hit) = tree.nearest_within(&residual(c), best) {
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
        if children.len() > width {
            children.select_nth_unstable_by(width - 1, |a, b| a.0.total_cmp(&b.0));
            children.truncate(width);
        }
        beam = children
            .into_iter()
            .map(|(_, p, s, c)| {
                let mut states = beam[p as usize].states.clone();
                states.push(s as usize);
                Partial { frame: c, states }
            })
            .collect();
    }
    // No head: the whole chain is the exact tail.
    let hit = tree.nearest(target);
    Ok(tree.states(hit.index))
}
