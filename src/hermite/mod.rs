//! Hermite–Fourier series on SE(2) and their exact convolution (paper §3.2; [conventions, "Hermite–Fourier series"](../../docs/conventions.md#hermite-fourier-series); [hermite-convolution.md](../../docs/hermite-convolution.md#6-the-algorithm)).
//!
//! ## Conventions
//! A [`Series`] is
//!
//! `ρ(x, y, θ) = e^λ Σ_{i<nx, j<ny, k<nk} h_i(x/L) h_j(y/L) [a_ijk cos kθ + b_ijk sin kθ]`,
//!
//! `h_n(u) = H_n(u) e^{−u²/2} / sqrt(2^n n! sqrt(π))` (orthonormal; [`hermite_functions`]),
//! `b_ij0 = 0`, scale `L`, log factor `λ`. Densities count frames per unit `dx dy dθ`, so
//! [`Series::mass`] is the number of configurations.
//!
//! * **Fitting** ([`Series::fit_frames`], [`Series::fit_histogram`]; paper §3.2.3):
//!   `a_ijk = (1/(π L² (1 + δ_k0))) Σ_p w_p h_i(x_p/L) h_j(y_p/L) cos kθ_p`, `b_ijk` likewise
//!   with `sin`. Scale: [`Scale::Fixed`], [`Scale::Auto`] ([`auto_scale`]) or
//!   [`Scale::AutoFor`] ([`auto_scale_for`], from the [`Moments`] of the composed result).
//!   [`Series::fit_histogram_binned`] uses bin-integrated basis functions.
//! * **Pipelines** (ACCURACY-hermite.md): enumerate the segment exactly on
//!   [`RECOMMENDED_FIT_SPACING`], [`Series::fit_histogram`] with [`RECOMMENDED_ORDER`] terms at
//!   [`recommended_scale`]`(count)`, compose, and bring results back to N terms with
//!   [`reduce`] ([`Truncation::Project`] by default, [`Truncation::Plain`] as in the paper).
//! * **Convolution** ([`convolve`], f1 on the base side, paper eq. 1): exact, result at scale
//!   `sqrt(L1² + L2²)` with sizes [`convolution_sizes`] (`3(N−1)+1` a position axis, `K`
//!   Fourier terms). [`Series::truncate`] is the orthogonal projection back to fewer terms,
//!   [`Series::project`] the projection onto terms at another scale.
//! * **Powers and chains**: [`power`] (binary powers), [`chain`] (base first).
//! * **Evaluation**: [`Series::value`], [`Series::bin_averages`] (bin averages on a grid, as
//!   a histogram), [`Series::xy_marginal`], [`Series::theta_marginal`]; closed-form
//!   [`Series::mass`], [`Series::mean`], [`Series::covariance`], [`Series::mean_orientation`].
//! * **Reference**: [`convolution_reference`], direct quadrature of the convolution integral.
//!
//! ## Series files
//! JSON (UTF-8), one object:
//!
//! ```json
//! { "format": "wsdensity-hermite-series-1",
//!   "scale": 0.25,
//!   "shape": [10, 10, 10],
//!   "log_factor": 0.0,
//!   "a": [ … nx·ny·nk numbers … ],
//!   "b": [ … nx·ny·nk numbers … ],
//!   "provenance": { … free object … } }
//! ```
//!
//! `a` and `b` are flattened in C order: `i` (x) slowest, then `j` (y), `k` fastest, i.e.
//! entry `(i·ny + j)·nk + k`. The density is `e^log_factor` times the series of `a`, `b`
//! ([conventions](../../docs/conventions.md#hermite-fourier-series)). `b` must vanish at `k = 0`. `provenance` records how the series was made
//! (free-form). [`write_series`] writes atomically; [`read_series`] validates every field and
//! names the file and the field in its errors.

pub mod budget;
mod chains;
mod convolver;
mod evaluate;
mod file;
mod fit;
mod functions;
pub mod laguerre_gauss;
mod moments;
mod pipeline;
mod project;
mod quadrature;
mod reference;
mod scale_rule;
mod series;

pub use chains::{chain, power, power_counted, power_with};
pub use convolver::{ConvolutionPlan, Convolver, convolution_sizes, convolve, global_convolver};
pub use evaluate::BIN_POINTS;
pub use file::{FORMAT, SeriesFile, read_series, read_series_file, write_series};
pub use fit::{AUTO_FACTOR, Scale, auto_scale, resolve_scale};
pub use functions::{HermiteRecurrence, hermite_functions, hermite_integrals, hermite_moments, hermite_table};
pub(crate) use pipeline::reduced_product;
pub use pipeline::{fit_chain, fit_segment, power_reduced};
pub use quadrature::{Rule, gauss_hermite_scaled, gauss_laguerre_scaled, gauss_legendre};
pub use reference::convolution_reference;
pub use scale_rule::{
    Moments, RECOMMENDED_FIT_SPACING, RECOMMENDED_ORDER, Truncation, auto_scale_for, projection_scale,
    recommended_scale, reduce,
};
pub use series::{SCALE_RANGE, Series, Sizes, check_scale};

#[cfg(test)]
pub(crate) mod test_support {
    use super::{Series, Sizes};
    use ndarray::Array3;

    /// A deterministic pseudo-random number in `[−1, 1)` (splitmix64).
    pub fn uniform(state: &mut u64) -> f64 {
        *state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = *state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        (z >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    }

    /// A series with seeded random coefficients in `[−1, 1)` (`b_ij0 = 0`).
    pub fn random_series(sizes: Sizes, scale: f64, seed: u64) -> Series {
        let mut st = seed.wrapping_mul(0x2545_F491_4F6C_DD1D) ^ 0x1234_5678;
        let a = Array3::from_shape_fn(sizes.shape(), |_| uniform(&mut st));
        let b = Array3::from_shape_fn(sizes.shape(), |(_, _, k)| if k == 0 { 0.0 } else { uniform(&mut st) });
        Series::new(a, b, scale, 0.0).expect("valid random series")
    }
}
