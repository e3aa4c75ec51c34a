//! One design evaluation: a candidate's density by the fast method, and its score.
//!
//! The optimiser's evaluations use [`evaluation_method`]: exact enumeration for chains of at
//! most [`DEFAULT_SEGMENT_CONFIGURATIONS`] configurations, otherwise discrete convolution on the
//! spec's own grid (R = 1, the moment-corrected kernel) of segments of at most
//! [`SEARCH_SEGMENT_CONFIGURATIONS`] configurations. Shorter segments than `workspace`'s default
//! because a search evaluates hundreds of designs and the segments' enumeration is paid every
//! time: on the paper's 8-module arm, 3-module segments (262,144 frames, two convolutions) cost
//! 0.21 s of CPU per evaluation against 0.36–0.40 s for the default 4-module ones (16,777,216
//! frames, one convolution), at 1.08% instead of 0.80% relative L1 (3-D) from a 10^9-sample Monte
//! Carlo density; on a ±0.001 grid (step 0.00025) around the true leg range both have their
//! minimum of the match objective at the truth, so the search is not biased by the cheaper
//! method. The best design is then computed again by
//! [`crate::workspace::choose`] — the default `workspace` settings — and that figure reported.
//! Both reuse [`crate::workspace::workspace`]; nothing here computes densities itself.

use super::objective::{Objective, Prepared, Score};
use crate::convolution::Kernel;
use crate::manipulator::Chain;
use crate::segment::DEFAULT_SEGMENT_CONFIGURATIONS;
use crate::spec::Spec;
use crate::workspace::{Limits, Method, workspace};

/// Most configurations of one segment in the search's convolutions (2^18; see the module docs).
pub const SEARCH_SEGMENT_CONFIGURATIONS: f64 = 262_144.0;

/// The method of the optimiser's evaluations for `chain`.
pub fn evaluation_method(chain: &Chain) -> Method {
    if chain.configurations().as_f64() <= DEFAULT_SEGMENT_CONFIGURATIONS {
        return Method::Enumerate;
    }
    // The longest segment (at most half the chain) within the search's limit; at least 1.
    let segment = (1..=(chain.len() / 2).max(1))
        .filter(|&s| chain.slice(0..s).configurations().as_f64() <= SEARCH_SEGMENT_CONFIGURATIONS)
        .max()
        .unwrap_or(1);
    Method::Discrete { segment: Some(segment), refine: 1, refine_theta: Some(1), kernel: Kernel::MomentCorrected }
}

/// A scored candidate, or why it is infeasible.
#[derive(Debug, Clone)]
pub(crate) enum Outcome {
    Scored(Score),
    Infeasible(String),
}

/// Computes the candidate's density by `method` (or [`evaluation_method`]) and scores it. A
/// density that cannot be computed within the limits (too many configurations, too much
/// memory) is infeasible too: the optimiser only ever sees points.
pub(crate) fn evaluate(
    spec: &Spec,
    method: Option<Method>,
    objective: &Objective,
    prepared: &Prepared,
    limits: &Limits,
) -> Outcome {
    let method = method.unwrap_or_else(|| evaluation_method(&spec.chain));
    // The search compares candidates only: no error estimate (the final result has one).
    match workspace(&spec.chain, spec.spacing, method, &Limits { estimate_error: false, ..*limits }) {
        Err(e) => Outcome::Infeasible(e.to_string()),
        Ok(ws) => {
            let score = objective.score(prepared, &ws.histogram);
            if !score.cost.is_finite() {
                return Outcome::Infeasible(format!("the objective is not finite ({})", score.value));
            }
            match objective.infeasible_reason(&score) {
                Some(r) => Outcome::Infeasible(r),
                None => Outcome::Scored(score),
            }
        }
    }
}
