//! # wsdensity
//!
//! Workspace densities of discretely actuated manipulators on SE(2), after Ebert-Uphoff &
//! Chirikjian, *Discretely Actuated Manipulator Workspace Generation by Closed Form
//! Convolution*: how many reachable end-effector frames lie in each unit volume of SE(2).
//!
//! ## Conventions
//! - **SE(2)**: `g = (x, y, θ)`, product `g1·g2 = (t1 + R(θ1) t2, θ1 + θ2)`; angles reported in
//!   `[−π, π)` ([`se2`]). A chain's end frame is `H1·H2·…·HB`, module 1 at the base.
//! - **Density**: frames per unit volume `dx dy dθ` (length²·radian); its integral is the
//!   number of configurations. Huge counts are carried as values times `e^log_factor`
//!   ([`histogram::Histogram`]).
//! - **Bins** are centred: `x_i = i·Δx`, a frame goes to `i = floor(x/Δx + 1/2)`, angle bin
//!   `k = floor(θ/Δθ + 1/2) mod Nθ`, `Δθ = 2π/Nθ`. Arrays are `(nx, ny, Nθ)`, C order
//!   ([`grid`]).
//! - **Truss modules, links**: see [`manipulator`] and [`manipulator::truss`].
//!
//! - **Hermite–Fourier series** `ρ = Σ h_i(x/L) h_j(y/L)[a_ijk cos kθ + b_ijk sin kθ]` with
//!   orthonormal Hermite functions evaluated only by their recurrence ([`hermite`]); series on
//!   grids are written as bin averages.
//! - **Convolution** `(ρ1 * ρ2)(g) = ∫ ρ1(h) ρ2(h⁻¹g) dμ(h)`, `ρ1` on the base side (paper eq. 1).
//!
//! ## Pipeline
//! A [`spec::Spec`] (TOML) describes a [`manipulator::Chain`]. [`enumerate::enumerate`] bins
//! every end frame exactly, [`sample::sample`] draws seeded Monte Carlo configurations,
//! [`hermite`] fits series and convolves them in closed form, [`convolution`] convolves
//! histograms; [`workspace::workspace`] runs any of them end to end on a chain cut into
//! [`segment`]s (and [`workspace::choose`] picks one), [`output`] writes `density.npy` /
//! `density.json` and [`render`] the pictures.
//!
//! ## Errors
//! Bad data (spec files, series files, grids too large for memory) gives an [`Error`] naming
//! the file, the field and the value; caller bugs (mismatched shapes passed to a function that
//! documents the requirement) panic, listed under `# Panics`.
#![deny(missing_docs)]
// Every public function that can fail or panic says how (`# Errors`, `# Panics`); functions
// whose `expect`s guard internal invariants say "Never" and why.
#![warn(clippy::missing_errors_doc, clippy::missing_panics_doc)]

pub mod atomic;
pub mod binning;
pub mod convolution;
pub mod cost;
pub mod counter;
pub mod design;
pub mod enumerate;
pub mod error;
pub mod error_estimate;
pub mod grid;
pub mod hermite;
pub mod histogram;
pub mod ik;
pub mod input;
pub mod manipulator;
pub mod moments;
pub mod output;
pub mod powers;
pub mod progress;
#[cfg(feature = "plots")]
pub mod render;
pub mod sample;
pub mod se2;
pub mod segment;
pub mod spatial;
pub mod spec;
#[cfg(test)]
mod testing;
pub mod workspace;
pub mod zeroed;

pub use error::{Error, Result};
