//! The 1996a rule as published (Ebert-Uphoff & Chirikjian 1996a; [docs/ik.md](../../docs/ik.md),
//! "The 1996a rule"): base first, module `k` takes the state `s` maximising the density of the
//! remaining modules at the remaining target, `ρ_{B−k}(H_k(s)⁻¹·t_k)`, then
//! `t_{k+1} = H_k(s)⁻¹·t_k`; the last module takes the state nearest to what is left. Kept as the
//! baseline the other solvers are measured against.
//!
//! Where every state leaves the remaining target in an empty bin the rule says nothing; we then
//! take the state with the least cost (distance to the remaining workspace), so the answer is
//! always defined.

use super::distance::errors;
use super::plan::Plan;
use crate::se2::{Frame, Pose};

/// The rule's configuration for `target`.
pub fn solve(plan: &Plan, target: &Pose, position_only: bool) -> Vec<usize> {
    let b = plan.chain.len();
    let mut states = Vec::with_capacity(b);
    let mut frame = Frame::IDENTITY;
    for k in 0..b {
        let frames = plan.module_frames(k);
        let residual = |f: &Frame| frame.compose(f).pose().inverse().compose(target);
        let pick = if k + 1 == b {
            let d = |f: &Frame| errors(&frame.compose(f).pose(), target, plan.angle_weight, position_only).distance;
            argmin(frames.iter().map(d))
        } else {
            let field = plan.field(b - k - 1);
            let dens: Vec<f64> = frames.iter().map(|f| field.log_density_at(&residual(f), position_only)).collect();
            if dens.iter().any(|v| v.is_finite()) {
                argmin(dens.iter().map(|v| -v))
            } else {
                argmin(frames.iter().map(|f| field.cost_at(&residual(f), position_only)))
            }
        };
        states.push(pick);
        frame = frame.compose(&frames[pick]);
    }
    states
}

/// Index of the least value (the first on ties).
fn argmin(values: impl Iterator<Item = f64>) -> usize {
    let mut best = (0, f64::INFINITY);
    for (i, v) in values.enumerate() {
        if v < best.1 {
            best = (i, v);
        }
    }
    best.0
}
