//! One design evaluation: a candidate's density by the fast method, and its score.
//!
//! The optimiser's evaluations use [`evaluation_method`]: exact enumeration for chains of at
//! most [`DEFAULT_SEGMENT_CONFIGURATIONS`] configurations (a few tens of milliseconds), otherwise
//! discrete convolution on the spec's own grid (R = 1, the moment-corrected kernel: about 0.3%
//! relative L1 of the xy-marginal on the paper's arm, one 0.05 s convolution for 8 modules; see
//! `BENCHMARKS-discrete.md`). The best design is then computed again by
//! [`crate::workspace::choose`] — the default `workspace` settings — and that figure reported.
//! Both reuse [`crate::workspace::workspace`]; nothing here computes densities itself.

use super::objective::{Objective, Prepared, Score};
use crate::convolution::Kernel;
use crate::manipulator::Chain;
use crate::segment::DEFAULT_SEGMENT_CONFIGURATIONS;
use crate::spec::Spec;
use crate::workspace::{Limits, Method, workspace};

/// The method of the optimiser's evaluations for `chain`.
pub fn evaluation_method(chain: &Chain) -> Method {
    if chain.configurations().as_f64() <= DEFAULT_SEGMENT_CONFIGURATIONS {
        Method::Enumerate
    } else {
        Method::Discrete { segment: None, refine: 1, refine_theta: Some(1), kernel: Kernel::MomentCorrected }
    }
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
    match workspace(&spec.chain, spec.spacing, method, limits) {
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
