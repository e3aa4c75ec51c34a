//! The 1996a rule (Ebert-Uphoff & Chirikjian 1996a; [docs/ik.md](../../docs/ik.md),
//! "The 1996a rule"): base first, module `k` takes the state `s` maximising the density of the
//! remaining modules at the remaining target, `ρ_{B−k}(H_k(s)⁻¹·t_k)`, then
//! `t_{k+1} = H_k(s)⁻¹·t_k`; the last module takes the state nearest to what is left. Kept as the
//! baseline the other solvers are measured against.
//!
//! Where every state leaves the remaining target in an empty bin, all densities are 0 and the
//! rule as published does not choose. An argmax over the zeros takes the first state
//! ([`Empty::First`]); `--solver greedy` takes the state whose remaining target is nearest the
//! remaining workspace ([`Empty::LeastCost`], the cost field of [`super::density`]). That one
//! choice moves the Fig. 1 arm's unif median from 0.029 (least cost) to 0.27 (first state);
//! the numpy reconstruction's figures quoted in docs/ik.md (0.076) lie between the two (its
//! section "The tail densities and the 1996a rule"; the benchmark measures both,
//! docs/BENCHMARKS-ik.md section 4).

use super::distance::errors;
use super::plan::Plan;
use crate::se2::{Frame, Pose};

/// What the rule does where every state's remaining target falls in an empty bin.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Empty {
    /// The first state (an argmax over equal zeros), as published.
    First,
    /// The state of least cost: the remaining target nearest the remaining workspace.
    LeastCost,
}

/// The rule's configuration for `target` ([`Empty::LeastCost`] where every bin is empty).
pub fn solve(plan: &Plan, target: &Pose, position_only: bool) -> Vec<usize> {
    solve_with(plan, target, position_only, Empty::LeastCost)
}

/// The rule's configuration for `target`, with `empty` deciding where all densities are 0.
pub fn solve_with(plan: &Plan, target: &Pose, position_only: bool, empty: Empty) -> Vec<usize> {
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
            if dens.iter().any(|v| v.is_finite()) || empty == Empty::First {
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

/// Index of the least value (the first on ties, and the first when all are `+∞`).
fn argmin(values: impl Iterator<Item = f64>) -> usize {
    let mut best = (0, f64::INFINITY);
    for (i, v) in values.enumerate() {
        if v < best.1 {
            best = (i, v);
        }
    }
    best.0
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ik::PlanOptions;
    use crate::manipulator::{Chain, Module, linspace};

    /// The slow twin: the rule written out over every state, densities as plain numbers
    /// (0 in an empty bin), the first maximum taken; then the two `Empty` choices compared.
    #[test]
    fn the_rule_is_an_argmax_of_the_density_and_empty_bins_take_the_first_state() {
        let l = linspace(2, 0.15, 0.25);
        let chain = Chain::repeat(Module::truss("vgt", 0.2, &l, &l, &l, false).unwrap(), 4);
        let plan = Plan::build(&chain, &PlanOptions { angle_weight: Some(0.2), ..PlanOptions::default() }).unwrap();
        let mut differ = 0;
        // Far and near targets, and reachable frames nudged off the grid (where the densities
        // of different tail lengths rank the states differently).
        let frames = chain.frames();
        let nudged = (0..40).map(|i| {
            let f = frames[(i * 997) % frames.len()].pose();
            (f.x + 0.01 * (i % 3) as f64, f.y - 0.01 * (i % 2) as f64, f.theta + 0.05)
        });
        for (i, t) in [
            (0.0, 0.7, 0.1),
            (0.3, 0.5, -0.4),
            (2.0, 0.0, 0.0),
            (-0.5, 0.9, 3.0),
            (0.0, -1.0, 1.0),
            (-2.0, 0.0, 0.0),
            (0.0, 3.0, 0.0),
            (1.5, 1.5, 2.0),
        ]
        .into_iter()
        .chain(nudged)
        .enumerate()
        {
            let t = Pose::new(t.0, t.1, t.2);
            let mut want = Vec::new();
            let mut g = Pose::new(0.0, 0.0, 0.0);
            for k in 0..4 {
                let m = &chain.modules[k];
                let pick = if k == 3 {
                    let d: Vec<f64> = m.states.iter().map(|s| errors(&g.compose(s), &t, 0.2, false).distance).collect();
                    (0..d.len()).fold(0, |b, j| if d[j] < d[b] { j } else { b })
                } else {
                    let rho: Vec<f64> = m
                        .states
                        .iter()
                        .map(|s| plan.field(3 - k).log_density_at(&g.compose(s).inverse().compose(&t), false).exp())
                        .collect();
                    (0..rho.len()).fold(0, |b, j| if rho[j] > rho[b] { j } else { b })
                };
                want.push(pick);
                g = g.compose(&m.states[pick]);
            }
            assert_eq!(solve_with(&plan, &t, false, Empty::First), want, "target {i}");
            differ += usize::from(solve(&plan, &t, false) != want);
        }
        // The far targets leave every residual in empty bins, where the two choices differ.
        assert!(differ >= 1, "{differ}");
    }
}
