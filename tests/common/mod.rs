//! Helpers shared by the integration tests (each test crate includes this with `mod common;`
//! and uses what it needs, hence the `dead_code` allowances):
//! - [`build`]: the paper's truss and other modules built one way everywhere;
//! - [`rng`]: one seeded generator for test data;
//! - [`cli`]: running the `wsdensity` binary and reading what it writes;
//! - [`frames`]: straightforward references for the discrete convolution;
//! - [`truth`]: exact or cached 10^10-sample reference densities for accuracy benchmarks.
#![allow(dead_code)]

pub mod build;
pub mod cli;
pub mod code_version;
pub mod frames;
pub mod rng;
pub mod truth;
