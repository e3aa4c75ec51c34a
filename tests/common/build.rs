//! Modules built the same way by every test.
#![allow(dead_code)]

use wsdensity::manipulator::{Chain, Module, linspace};

/// The paper's truss (Section 4): width 0.2, every leg `states` lengths in [0.15, 0.25].
pub fn paper_truss(states: usize) -> Module {
    let q = linspace(states, 0.15, 0.25);
    Module::truss("vgt", 0.2, &q, &q, &q, false).expect("the paper's truss is feasible")
}

/// `count` paper trusses of `states` leg lengths in series.
pub fn paper_chain(states: usize, count: usize) -> Chain {
    Chain::repeat(paper_truss(states), count)
}

/// A revolute link of `length` with `states` joint angles equally spaced in `[min, max]`.
pub fn revolute(name: &str, length: f64, states: usize, min: f64, max: f64) -> Module {
    Module::revolute(name, length, &linspace(states, min, max)).expect("finite angles")
}
