//! The Hermite–Fourier series type.

use crate::error::{Error, Result};
use ndarray::{Array3, s};

/// Numbers of terms of a series: Hermite indices `0..nx`, `0..ny`, Fourier `k = 0..nk`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
pub struct Sizes {
    /// Hermite terms in x.
    pub nx: usize,
    /// Hermite terms in y.
    pub ny: usize,
    /// Fourier terms (`k = 0..nk−1`).
    pub nk: usize,
}

impl Sizes {
    /// Sizes from the three counts.
    pub const fn new(nx: usize, ny: usize, nk: usize) -> Sizes {
        Sizes { nx, ny, nk }
    }

    /// `N` terms on every axis (the paper: `N = 10`).
    pub const fn cube(n: usize) -> Sizes {
        Sizes { nx: n, ny: n, nk: n }
    }

    /// The array shape `(nx, ny, nk)`.
    pub const fn shape(&self) -> (usize, usize, usize) {
        (self.nx, self.ny, self.nk)
    }

    /// Number of coefficients in each of `a` and `b`.
    pub const fn len(&self) -> usize {
        self.nx * self.ny * self.nk
    }

    /// True when some axis has no term.
    pub const fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Refuses sizes with a zero axis.
    ///
    /// # Errors
    /// [`Error::InvalidValue`] naming `context` when an axis has no term.
    pub fn validate(&self, context: &str) -> Result<()> {
        for (name, v) in [("nx", self.nx), ("ny", self.ny), ("nk", self.nk)] {
            if v == 0 {
                return Err(Error::invalid(context, name, "must be at least 1, got 0"));
            }
        }
        Ok(())
    }
}

impl std::fmt::Display for Sizes {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}×{}×{}", self.nx, self.ny, self.nk)
    }
}

/// Smallest and largest scale `L` a series may have: `1/(πL²)` and `L²` must stay normal
/// `f64` numbers, or fits underflow to zero coefficients (NaN mass) or overflow to infinity.
pub const SCALE_RANGE: (f64, f64) = (1e-150, 1e150);

/// Refuses a scale that is not finite, positive and within [`SCALE_RANGE`].
///
/// # Errors
/// [`Error::InvalidValue`] naming `context` and `scale`.
pub fn check_scale(context: &str, l: f64) -> Result<()> {
    if !(l.is_finite() && l > 0.0) {
        return Err(Error::invalid(context, "scale", format!("must be a finite positive length, got {l}")));
    }
    if !(SCALE_RANGE.0..=SCALE_RANGE.1).contains(&l) {
        return Err(Error::invalid(
            context,
            "scale",
            format!("must lie within {:e}..={:e}, got {l:e}", SCALE_RANGE.0, SCALE_RANGE.1),
        ));
    }
    Ok(())
}

/// A Hermite–Fourier series on SE(2) (paper §3.2.1; [conventions](../../docs/conventions.md#hermite-fourier-series)):
///
/// `ρ(x, y, θ) = e^λ Σ_{i<nx, j<ny, k<nk} h_i(x/L) h_j(y/L) [a_ijk cos kθ + b_ijk sin kθ]`
///
/// with orthonormal Hermite functions `h_n`, scale `L > 0`, log factor `λ` and `b_ij0 = 0`.
/// The log factor keeps the counts of very long chains (`64^1024`) representable: the
/// coefficients stay of order one and `λ` carries the size.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    a: Array3<f64>,
    b: Array3<f64>,
    scale: f64,
    log_factor: f64,
}

impl Series {
    /// A series from its coefficients.
    ///
    /// # Errors
    /// [`Error::InvalidValue`] when the shapes differ or have a zero axis, the scale is not a
    /// finite positive number within [`SCALE_RANGE`], the log factor or a coefficient is not finite, or `b_ij0 ≠ 0`.
    pub fn new(a: Array3<f64>, b: Array3<f64>, scale: f64, log_factor: f64) -> Result<Series> {
        let ctx = "Hermite series";
        if a.shape() != b.shape() {
            return Err(Error::invalid(ctx, "b", format!("has shape {:?}, but `a` has {:?}", b.shape(), a.shape())));
        }
        let (nx, ny, nk) = a.dim();
        Sizes::new(nx, ny, nk).validate(ctx)?;
        check_scale(ctx, scale)?;
        if !log_factor.is_finite() {
            return Err(Error::invalid(ctx, "log_factor", format!("must be finite, got {log_factor}")));
        }
        for (name, arr) in [("a", &a), ("b", &b)] {
            if let Some((idx, v)) = arr.indexed_iter().find(|(_, v)| !v.is_finite()) {
                return Err(Error::invalid(ctx, name, format!("{idx:?} is not finite: {v}")));
            }
        }
        let b0 = b.slice(s![.., .., 0]);
        if let Some(((i, j), v)) = b0.indexed_iter().find(|(_, v): &((usize, usize), &f64)| **v != 0.0) {
            return Err(Error::invalid(ctx, "b", format!("b[{i}, {j}, 0] must be 0 (sin 0θ = 0), got {v}")));
        }
        Ok(Series { a, b, scale, log_factor })
    }

    /// The all-zero series of the given sizes and scale.
    ///
    /// # Panics
    /// When a size is zero or the scale is not finite and positive.
    pub fn zeros(sizes: Sizes, scale: f64) -> Series {
        assert!(!sizes.is_empty(), "expected non-zero sizes, got {sizes}");
        assert!(scale.is_finite() && scale > 0.0, "expected a finite positive scale, got {scale}");
        Series { a: Array3::zeros(sizes.shape()), b: Array3::zeros(sizes.shape()), scale, log_factor: 0.0 }
    }

    /// Crate-internal constructor without checks.
    pub(crate) fn from_parts(a: Array3<f64>, b: Array3<f64>, scale: f64, log_factor: f64) -> Series {
        debug_assert_eq!(a.shape(), b.shape());
        Series { a, b, scale, log_factor }
    }

    /// The sizes `(nx, ny, nk)`.
    pub fn sizes(&self) -> Sizes {
        let (nx, ny, nk) = self.a.dim();
        Sizes { nx, ny, nk }
    }

    /// The scale `L`.
    pub fn scale(&self) -> f64 {
        self.scale
    }

    /// The log factor `λ` (coefficients are multiplied by `e^λ`).
    pub fn log_factor(&self) -> f64 {
        self.log_factor
    }

    /// Sets the log factor.
    pub fn set_log_factor(&mut self, log_factor: f64) {
        self.log_factor = log_factor;
    }

    /// Cosine coefficients `a_ijk`, shape `(nx, ny, nk)`.
    pub fn a(&self) -> &Array3<f64> {
        &self.a
    }

    /// Sine coefficients `b_ijk`, shape `(nx, ny, nk)`, `b_ij0 = 0`.
    pub fn b(&self) -> &Array3<f64> {
        &self.b
    }

    /// Mutable cosine coefficients.
    pub fn a_mut(&mut self) -> &mut Array3<f64> {
        &mut self.a
    }

    /// Mutable sine coefficients; `b[.., .., 0]` is ignored by every computation and should stay 0.
    pub fn b_mut(&mut self) -> &mut Array3<f64> {
        &mut self.b
    }

    /// Refuses a series with a non-finite coefficient, scale or log factor (the signature of
    /// an overflowed fit; JSON would write such numbers as `null`).
    ///
    /// # Errors
    /// [`Error::InvalidValue`] naming `context` and what is wrong.
    pub fn check_finite(&self, context: &str) -> Result<()> {
        for (name, arr) in [("a", &self.a), ("b", &self.b)] {
            if let Some((idx, v)) = arr.indexed_iter().find(|(_, v)| !v.is_finite()) {
                return Err(Error::invalid(context, name, format!("{idx:?} is not finite: {v}")));
            }
        }
        check_scale(context, self.scale)?;
        if !self.log_factor.is_finite() {
            return Err(Error::invalid(context, "log_factor", format!("must be finite, got {}", self.log_factor)));
        }
        Ok(())
    }

    /// [`Series::check_finite`], and a positive finite log mass: what a workspace density must
    /// have (a power cut to too few terms degenerates to zero or negative mass).
    ///
    /// # Errors
    /// [`Error::InvalidValue`] naming `context` and what is wrong.
    pub fn check_density(&self, context: &str) -> Result<()> {
        self.check_finite(context)?;
        let lm = self.log_mass();
        if !lm.is_finite() {
            return Err(Error::invalid(
                context,
                "mass",
                format!(
                    "is not a positive finite number (log mass {lm}): the series is degenerate \
                     (too few terms for this scale or power; try a larger --truncate or --order)"
                ),
            ));
        }
        Ok(())
    }

    /// The largest coefficient magnitude (without the log factor); NaN if any coefficient is
    /// NaN (`f64::max` alone would skip it, and callers use this as a scale for error bounds).
    pub fn max_abs_coefficient(&self) -> f64 {
        self.a
            .iter()
            .chain(self.b.iter())
            .fold(0.0f64, |m, v| if m.is_nan() || v.is_nan() { f64::NAN } else { m.max(v.abs()) })
    }

    /// The same series with coefficients divided by their largest magnitude and the log factor
    /// raised to match (the function is unchanged). An all-zero series is returned as is.
    pub fn normalised(mut self) -> Series {
        let m = self.max_abs_coefficient();
        if m > 0.0 && m.is_finite() {
            let inv = 1.0 / m;
            self.a.mapv_inplace(|v| v * inv);
            self.b.mapv_inplace(|v| v * inv);
            self.log_factor += m.ln();
        }
        self
    }

    /// The orthogonal projection onto the given sizes: the leading coefficients
    /// `a[..nx, ..ny, ..nk]` (the basis is orthogonal, [hermite-convolution.md §8](../../docs/hermite-convolution.md#8-identities-the-tests-check)), padded with
    /// zeros where `sizes` exceeds the series.
    ///
    /// # Panics
    /// When a size is zero.
    pub fn truncate(&self, sizes: Sizes) -> Series {
        assert!(!sizes.is_empty(), "expected non-zero sizes, got {sizes}");
        let own = self.sizes();
        let (cx, cy, ck) = (own.nx.min(sizes.nx), own.ny.min(sizes.ny), own.nk.min(sizes.nk));
        let mut a = Array3::zeros(sizes.shape());
        let mut b = Array3::zeros(sizes.shape());
        a.slice_mut(s![..cx, ..cy, ..ck]).assign(&self.a.slice(s![..cx, ..cy, ..ck]));
        b.slice_mut(s![..cx, ..cy, ..ck]).assign(&self.b.slice(s![..cx, ..cy, ..ck]));
        Series { a, b, scale: self.scale, log_factor: self.log_factor }
    }

    /// The complex θ-mode coefficients `c_ijk` for `k ≥ 0` ([hermite-convolution.md §1](../../docs/hermite-convolution.md#1-series-complex-modes-and-the-fourier-transform)):
    /// `c_ij0 = a_ij0`, `c_ijk = (a_ijk − i b_ijk)/2`; `c_ij,−k = conj(c_ijk)`.
    pub(crate) fn complex_mode(&self, i: usize, j: usize, k: i64) -> rustfft::num_complex::Complex64 {
        use rustfft::num_complex::Complex64;
        let ku = k.unsigned_abs() as usize;
        if ku == 0 {
            return Complex64::new(self.a[[i, j, 0]], 0.0);
        }
        let c = Complex64::new(0.5 * self.a[[i, j, ku]], -0.5 * self.b[[i, j, ku]]);
        if k < 0 { c.conj() } else { c }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn validation_and_truncation() {
        let a = Array3::from_shape_fn((3, 2, 2), |(i, j, k)| (i + 10 * j + 100 * k) as f64);
        let mut b = Array3::zeros((3, 2, 2));
        let s = Series::new(a.clone(), b.clone(), 0.5, 0.0).unwrap();
        let t = s.truncate(Sizes::new(2, 3, 1));
        assert_eq!(t.sizes(), Sizes::new(2, 3, 1));
        assert_eq!(t.a()[[1, 1, 0]], 11.0);
        assert_eq!(t.a()[[1, 2, 0]], 0.0);
        assert!(Series::new(a.clone(), b.clone(), -1.0, 0.0).is_err());
        assert!(Series::new(a.clone(), b.clone(), 0.5, f64::NAN).is_err());
        b[[0, 0, 0]] = 1.0;
        let e = Series::new(a.clone(), b, 0.5, 0.0).unwrap_err().to_string();
        assert!(e.contains("b[0, 0, 0]"), "{e}");
        let n = s.clone().normalised();
        assert!((n.max_abs_coefficient() - 1.0).abs() < 1e-15);
        assert!((n.log_factor() - 112f64.ln()).abs() < 1e-14);
    }

    #[test]
    fn a_nan_coefficient_makes_the_largest_magnitude_nan() {
        let mut a = Array3::zeros((2, 2, 2));
        a[[1, 0, 0]] = -4.0;
        let mut s = Series::new(a, Array3::zeros((2, 2, 2)), 0.5, 0.0).unwrap();
        assert_eq!(s.max_abs_coefficient(), 4.0);
        // NaN before and after the largest entry in iteration order.
        s.a_mut()[[0, 0, 0]] = f64::NAN;
        assert!(s.max_abs_coefficient().is_nan());
        s.a_mut()[[0, 0, 0]] = 0.0;
        s.a_mut()[[1, 1, 1]] = f64::NAN;
        assert!(s.max_abs_coefficient().is_nan());
        // A NaN series is returned unchanged by `normalised`, NaN and all.
        assert!(s.normalised().a()[[1, 1, 1]].is_nan());
    }
}
