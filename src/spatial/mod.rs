//! Spatial manipulators: workspace densities on SE(3) ([docs/se3.md](../../docs/se3.md)).
//!
//! The planar pipeline, one dimension up: [`se3`] is the group, [`voxel`] and [`orientation`]
//! the grids (centred voxels, the equal-volume Hopf/HEALPix cells of SO(3)), [`module`] the
//! modules and chains (planar modules enter with a twist), [`enumerate`] and [`sample`] the exact
//! and Monte Carlo histograms, kept sparse in [`histogram`], [`convolution`] the discrete
//! convolution for long chains, [`output`] the result directories, [`pictures`] their pictures. Generic plumbing (configuration
//! counts, parallel exact counters, progress, the noise estimate) is shared with the planar code.

pub mod cell_binner;
pub mod convolution;
pub mod counting;
pub mod enumerate;
pub mod histogram;
pub mod module;
pub mod orientation;
pub mod output;
#[cfg(feature = "plots")]
pub mod pictures;
pub mod sample;
pub mod se3;
pub mod spec;
pub mod voxel;
