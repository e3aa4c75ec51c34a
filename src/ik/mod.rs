//! Inverse kinematics from workspace densities: the configuration (one state per module) whose
//! end frame is nearest a target frame, after Ebert-Uphoff & Chirikjian (1996a).
//!
//! The definitions every solver shares — the distance `d` with angle weight `ℓ`, the state
//! order, why meet in the middle is exact, the 1996a rule and the beam's ranking — are written
//! up in [docs/ik.md](../../docs/ik.md).
//!
//! * [`distance`] — `d(g, t) = sqrt(|p_g − p_t|² + (ℓ·Δθ)²)` and the default `ℓ`;
//! * [`tree`] — a k-d tree of a sub-chain's end frames, θ wrap exact;
//! * [`density`] — the tail densities `ρ_m` and the cost fields ranked by;
//! * [`reach`] — exact position hulls of every suffix (lower bounds of `d`);
//! * [`plan`] — [`Plan::build`], [`Plan::solve`], [`Plan::solve_batch`], [`Plan::solve_path`];
//! * [`mod@file`] — [`Plan::save`] / [`Plan::load`] with fingerprint and format version;
//! * [`exact`], [`greedy`], [`beam`] — the solvers.
//!
//! ## Example
//! ```
//! use wsdensity::ik::{Plan, PlanOptions, SolveOptions, Solver};
//! use wsdensity::manipulator::{Chain, Module, linspace};
//! use wsdensity::se2::Pose;
//!
//! let legs = linspace(2, 0.15, 0.25);
//! let chain = Chain::repeat(Module::truss("vgt", 0.2, &legs, &legs, &legs, false)?, 4);
//! let plan = Plan::build(&chain, &PlanOptions { angle_weight: Some(0.2), ..PlanOptions::default() })?;
//! let target = Pose::new(0.05, 0.8, 0.1);
//! let exact = plan.solve(&target, &SolveOptions { solver: Solver::Exact, ..SolveOptions::default() })?;
//! let beam = plan.solve(&target, &SolveOptions::default())?;
//! assert_eq!(exact.states.len(), 4);
//! assert!(beam.distance >= exact.distance - 1e-12);
//! # Ok::<(), wsdensity::Error>(())
//! ```

pub mod beam;
pub mod density;
pub mod distance;
pub mod exact;
pub mod file;
pub mod greedy;
#[cfg(feature = "plots")]
pub mod picture;
pub mod plan;
pub mod reach;
pub mod tree;

#[cfg(test)]
mod tests;

pub use file::FORMAT_VERSION;
pub use plan::{Plan, PlanOptions, Solution, SolveOptions, Solver};
