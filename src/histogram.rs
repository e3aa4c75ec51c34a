//! Densities on a finite SE(2) grid ([conventions, "Density and units"](../docs/conventions.md#density-and-units)).
//!
//! A histogram stores bin values `v` and a log factor `λ`; the density in each bin (frames per
//! unit volume `dx dy dθ`) is `v · e^λ`. For ordinary chains `λ = 0` and `v` is the density
//! itself; chains whose counts overflow `f64` keep `v` normalised and carry the count in `λ`.

use crate::grid::Grid;
use ndarray::{Array1, Array2, Array3, Axis, Zip};

/// A density on an SE(2) grid.
#[derive(Debug, Clone, PartialEq)]
pub struct Histogram {
    /// The grid.
    pub grid: Grid,
    /// Bin values, shape `(nx, ny, Nθ)`; the density is `values · e^log_factor`.
    pub values: Array3<f64>,
    /// Natural log of the factor multiplying `values`.
    pub log_factor: f64,
    /// Exact frame counts per bin, where they exist (enumeration).
    pub counts: Option<Array3<u64>>,
}

impl Histogram {
    /// An all-zero histogram.
    pub fn zeros(grid: Grid) -> Histogram {
        Histogram { grid, values: Array3::zeros(grid.shape()), log_factor: 0.0, counts: None }
    }

    /// The histogram of exact integer counts: density = count / bin volume.
    ///
    /// # Panics
    /// When `counts.len() != grid.len()`.
    pub fn from_counts(grid: Grid, counts: Vec<u64>) -> Histogram {
        assert_eq!(counts.len(), grid.len(), "expected {} counts, got {}", grid.len(), counts.len());
        let counts = Array3::from_shape_vec(grid.shape(), counts).expect("shape checked");
        let inv = 1.0 / grid.bin_volume();
        let values = counts.mapv(|c| c as f64 * inv);
        Histogram { grid, values, log_factor: 0.0, counts: Some(counts) }
    }

    /// Density values as an owned array (`values · e^log_factor`); may overflow to infinity
    /// for astronomically large counts, see [`Histogram::fits_f64`].
    pub fn density(&self) -> Array3<f64> {
        let f = self.log_factor.exp();
        self.values.mapv(|v| v * f)
    }

    /// True when the density itself is representable in `f64` (no bin overflows).
    pub fn fits_f64(&self) -> bool {
        let max = self.values.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        max == 0.0 || (max.ln() + self.log_factor) < 700.0
    }

    /// Moves the log factor into the values where they stay finite (λ becomes 0).
    pub fn absorb_factor(&mut self) {
        if self.log_factor != 0.0 && self.fits_f64() {
            let f = self.log_factor.exp();
            self.values.mapv_inplace(|v| v * f);
            self.log_factor = 0.0;
        }
    }

    /// The sum of the values, in parallel over blocks added in order (so the same on any
    /// number of threads); `values.sum()` in one thread for any layout but the standard one.
    pub fn values_sum(&self) -> f64 {
        use rayon::prelude::*;
        match self.values.as_slice() {
            Some(flat) => {
                flat.par_chunks(1 << 16).map(|c| ndarray::ArrayView1::from(c).sum()).collect::<Vec<_>>().iter().sum()
            }
            None => self.values.sum(),
        }
    }

    /// `Σ values · bin volume` (the mass without the log factor).
    pub fn value_mass(&self) -> f64 {
        self.values.sum() * self.grid.bin_volume()
    }

    /// Natural log of the total mass `∫ ρ dμ` (the log configuration count for a workspace).
    pub fn log_mass(&self) -> f64 {
        self.value_mass().ln() + self.log_factor
    }

    /// Total mass `∫ ρ dμ` (may be infinite when it overflows `f64`).
    pub fn mass(&self) -> f64 {
        self.value_mass() * self.log_factor.exp()
    }

    /// Mass carried by negative bins (as a positive number, without the log factor).
    pub fn negative_value_mass(&self) -> f64 {
        -self.values.iter().filter(|v| **v < 0.0).sum::<f64>() * self.grid.bin_volume()
    }

    /// The xy-marginal `∫ ρ dθ` of the values, shape `(nx, ny)` (multiply by `e^log_factor`
    /// for the density).
    pub fn xy_marginal(&self) -> Array2<f64> {
        self.values.sum_axis(Axis(2)) * self.grid.spacing.dtheta()
    }

    /// The θ-marginal `∫∫ ρ dx dy` of the values, length `Nθ`.
    pub fn theta_marginal(&self) -> Array1<f64> {
        self.values.sum_axis(Axis(0)).sum_axis(Axis(0)) * (self.grid.spacing.dx * self.grid.spacing.dy)
    }

    /// This histogram's values, scaled by `e^(log_factor − log_ref)`, placed on `target`
    /// (bins outside `target` are dropped, bins of `target` not covered are zero).
    ///
    /// # Panics
    /// When the spacings differ.
    pub fn values_on(&self, target: &Grid, log_ref: f64) -> Array3<f64> {
        assert!(
            self.grid.same_spacing(target),
            "expected equal spacings, got {:?} and {:?}",
            self.grid.spacing,
            target.spacing
        );
        let f = (self.log_factor - log_ref).exp();
        let mut out = Array3::zeros(target.shape());
        let di = self.grid.i0 - target.i0;
        let dj = self.grid.j0 - target.j0;
        for i in 0..self.grid.nx {
            let ti = i as i64 + di;
            if ti < 0 || ti >= target.nx as i64 {
                continue;
            }
            for j in 0..self.grid.ny {
                let tj = j as i64 + dj;
                if tj < 0 || tj >= target.ny as i64 {
                    continue;
                }
                let src = self.values.slice(ndarray::s![i, j, ..]);
                let mut dst = out.slice_mut(ndarray::s![ti as usize, tj as usize, ..]);
                // A zero stays zero even when the factor overflows (0·∞ would be NaN).
                Zip::from(&mut dst).and(&src).for_each(|d, s| *d = if *s == 0.0 { 0.0 } else { s * f });
            }
        }
        out
    }

    /// The log factor both histograms are scaled to for a comparison: the reference's own
    /// (ordinary comparisons are unchanged) unless the estimate's values would then overflow
    /// `f64`; then the log of the larger peak value, so the largest compared value is 1 and
    /// nothing overflows (values below `1e-308` of the peak underflow to zero, which changes
    /// no relative distance).
    pub fn comparison_scale(&self, reference: &Histogram) -> f64 {
        let log_peak = |h: &Histogram| h.values.iter().fold(0.0f64, |m, v| m.max(v.abs())).ln() + h.log_factor;
        let est = log_peak(self);
        if est - reference.log_factor < 600.0 { reference.log_factor } else { est.max(log_peak(reference)) }
    }

    /// Relative L1 distance of the xy-marginals, `Σ|est − ref| / Σ|ref|` over the union of both
    /// grids ([conventions, "Accuracy measures"](../docs/conventions.md#accuracy-measures)); `self` is the estimate.
    /// Infinite (never NaN) when the estimate exceeds the reference by more than `f64` can
    /// scale; both are compared in the scale of [`Histogram::comparison_scale`].
    ///
    /// # Panics
    /// When the spacings differ, or the union of both grids exceeds [`crate::grid::MAX_BINS`]
    /// (check with [`Grid::union`] first for untrusted inputs).
    pub fn relative_l1_xy(&self, reference: &Histogram) -> f64 {
        let g = self.grid.union(&reference.grid).expect("the union of two histograms' grids fits (documented)");
        let scale = self.comparison_scale(reference);
        let a = self.values_on(&g, scale).sum_axis(Axis(2));
        let b = reference.values_on(&g, scale).sum_axis(Axis(2));
        relative_l1(a.view().into_dyn(), b.view().into_dyn())
    }

    /// Relative L1 distance over all three axes; `self` is the estimate.
    /// Infinite (never NaN) when the estimate exceeds the reference by more than `f64` can
    /// scale; both are compared in the scale of [`Histogram::comparison_scale`].
    ///
    /// # Panics
    /// When the spacings differ, or the union of both grids exceeds [`crate::grid::MAX_BINS`]
    /// (check with [`Grid::union`] first for untrusted inputs).
    pub fn relative_l1(&self, reference: &Histogram) -> f64 {
        let g = self.grid.union(&reference.grid).expect("the union of two histograms' grids fits (documented)");
        let scale = self.comparison_scale(reference);
        let a = self.values_on(&g, scale);
        let b = reference.values_on(&g, scale);
        relative_l1(a.view().into_dyn(), b.view().into_dyn())
    }
}

/// `Σ|a − b| / Σ|b|` of two arrays of one shape: 0 when both are zero, infinite when only the
/// reference is (never NaN for finite inputs).
///
/// # Panics
/// When the shapes differ.
pub fn relative_l1(a: ndarray::ArrayViewD<f64>, b: ndarray::ArrayViewD<f64>) -> f64 {
    assert_eq!(a.shape(), b.shape(), "expected equal shapes");
    let mut num = 0.0;
    let mut den = 0.0;
    Zip::from(&a).and(&b).for_each(|x, y| {
        num += (x - y).abs();
        den += y.abs();
    });
    // Two empty arrays are equal; anything against an empty reference is infinitely far.
    if den == 0.0 {
        return if num == 0.0 { 0.0 } else { f64::INFINITY };
    }
    num / den
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::Spacing;

    fn grid(i0: i64, nx: usize) -> Grid {
        Grid { spacing: Spacing { dx: 0.1, dy: 0.1, angles: 4 }, i0, nx, j0: 0, ny: 2 }
    }

    #[test]
    fn counts_mass_and_marginals() {
        let g = grid(0, 2);
        let mut c = vec![0u64; g.len()];
        c[0] = 3;
        c[g.len() - 1] = 5;
        let h = Histogram::from_counts(g, c);
        assert!((h.mass() - 8.0).abs() < 1e-12);
        assert!((h.xy_marginal().sum() * 0.01 - 8.0).abs() < 1e-12);
        assert!((h.theta_marginal().sum() * g.spacing.dtheta() - 8.0).abs() < 1e-12);
        assert!((h.log_mass() - 8f64.ln()).abs() < 1e-12);
    }

    #[test]
    fn l1_over_union_and_log_factor() {
        let a = Histogram::from_counts(grid(0, 2), (0..16).collect());
        let mut b = a.clone();
        b.grid.i0 = 1; // shifted by one bin: compares on the union
        assert!(a.relative_l1(&a) == 0.0);
        assert!(a.relative_l1(&b) > 0.1);
        let mut c = a.clone();
        c.values.mapv_inplace(|v| v * 0.5);
        c.log_factor = 2f64.ln();
        assert!(c.relative_l1(&a) < 1e-14);
        assert!(c.relative_l1_xy(&a) < 1e-14);
    }
}
