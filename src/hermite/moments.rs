//! Global properties of a series in closed form: mass, mean position, mean orientation,
//! covariance.
//!
//! With `I_n = ∫ h_n`, `J_n = ∫ u h_n`, `K_n = ∫ u² h_n` ([`super::hermite_moments`]) and
//! `∫ cos kθ dθ = 2π δ_k0`, `∫ cos kθ cos θ = ∫ sin kθ sin θ = π δ_k1` ([hermite-convolution.md §8](../../docs/hermite-convolution.md#8-identities-the-tests-check)):
//!
//! * mass `∫ρ = 2π L² Σ a_ij0 I_i I_j`,
//! * `∫xρ = 2π L³ Σ a_ij0 J_i I_j`, `∫x²ρ = 2π L⁴ Σ a_ij0 K_i I_j`, `∫xyρ = 2π L⁴ Σ a_ij0 J_i J_j`,
//! * `∫ρ cos θ = π L² Σ a_ij1 I_i I_j`, `∫ρ sin θ = π L² Σ b_ij1 I_i I_j`.
//!
//! All moments except the mass are normalised by the mass (expectations of the density seen as
//! a distribution); they are independent of the log factor.

use super::functions::hermite_moments;
use super::series::Series;
use std::f64::consts::PI;

impl Series {
    /// `Σ_ij c[i,j] u_i v_j` over the `k`-th slice of `a` (or `b`).
    fn contract(&self, sine: bool, k: usize, u: &[f64], v: &[f64]) -> f64 {
        let sz = self.sizes();
        if k >= sz.nk {
            return 0.0;
        }
        let c = if sine { self.b() } else { self.a() };
        let mut s = 0.0;
        for i in 0..sz.nx {
            if u[i] == 0.0 {
                continue;
            }
            for j in 0..sz.ny {
                s += c[[i, j, k]] * u[i] * v[j];
            }
        }
        s
    }

    /// The mass `∫ ρ dμ` without the log factor.
    pub fn unscaled_mass(&self) -> f64 {
        let sz = self.sizes();
        let [ix, _, _] = hermite_moments(sz.nx);
        let [iy, _, _] = hermite_moments(sz.ny);
        2.0 * PI * self.scale().powi(2) * self.contract(false, 0, &ix, &iy)
    }

    /// The mass `∫ ρ dμ` (the configuration count for a workspace density); may overflow to
    /// infinity for huge log factors, see [`Series::log_mass`].
    pub fn mass(&self) -> f64 {
        self.unscaled_mass() * self.log_factor().exp()
    }

    /// `ln ∫ ρ dμ` (NaN when the mass is not positive).
    pub fn log_mass(&self) -> f64 {
        self.unscaled_mass().ln() + self.log_factor()
    }

    /// The mean position `(E x, E y)`.
    pub fn mean(&self) -> [f64; 2] {
        let sz = self.sizes();
        let [ix, jx, _] = hermite_moments(sz.nx);
        let [iy, jy, _] = hermite_moments(sz.ny);
        let m = self.contract(false, 0, &ix, &iy);
        let l = self.scale();
        [l * self.contract(false, 0, &jx, &iy) / m, l * self.contract(false, 0, &ix, &jy) / m]
    }

    /// The covariance matrix of `(x, y)`: `[[Var x, Cov], [Cov, Var y]]`.
    pub fn covariance(&self) -> [[f64; 2]; 2] {
        let sz = self.sizes();
        let [ix, jx, kx] = hermite_moments(sz.nx);
        let [iy, jy, ky] = hermite_moments(sz.ny);
        let m = self.contract(false, 0, &ix, &iy);
        let l2 = self.scale().powi(2);
        let [mx, my] = self.mean();
        let exx = l2 * self.contract(false, 0, &kx, &iy) / m;
        let eyy = l2 * self.contract(false, 0, &ix, &ky) / m;
        let exy = l2 * self.contract(false, 0, &jx, &jy) / m;
        [[exx - mx * mx, exy - mx * my], [exy - mx * my, eyy - my * my]]
    }

    /// `(E cos θ, E sin θ)`, from the `k = 1` modes.
    pub fn mean_rotation(&self) -> [f64; 2] {
        let sz = self.sizes();
        let [ix, _, _] = hermite_moments(sz.nx);
        let [iy, _, _] = hermite_moments(sz.ny);
        let m = self.contract(false, 0, &ix, &iy);
        // π L² / (2π L²) = 1/2.
        [0.5 * self.contract(false, 1, &ix, &iy) / m, 0.5 * self.contract(true, 1, &ix, &iy) / m]
    }

    /// The circular mean orientation `atan2(E sin θ, E cos θ)`, in `[−π, π]`.
    pub fn mean_orientation(&self) -> f64 {
        let [c, s] = self.mean_rotation();
        s.atan2(c)
    }
}

#[cfg(test)]
mod tests {
    use crate::hermite::Sizes;
    use crate::hermite::quadrature::gauss_hermite_scaled;
    use crate::hermite::test_support::random_series;

    /// ∫ f ρ by tensor Gauss–Hermite in x, y (exact for the series) and a uniform θ grid.
    fn integrate(s: &crate::hermite::Series, f: impl Fn(f64, f64, f64) -> f64) -> f64 {
        let rule = gauss_hermite_scaled(30);
        let l = s.scale() * std::f64::consts::SQRT_2;
        let m = 24;
        let mut v = 0.0;
        for (&u, &wu) in rule.nodes.iter().zip(&rule.weights) {
            for (&w, &ww) in rule.nodes.iter().zip(&rule.weights) {
                for t in 0..m {
                    let th = 2.0 * std::f64::consts::PI * t as f64 / m as f64;
                    let (x, y) = (l * u, l * w);
                    v += wu * ww * l * l * s.value(x, y, th) * f(x, y, th);
                }
            }
        }
        v * 2.0 * std::f64::consts::PI / m as f64
    }

    #[test]
    fn moments_match_numerical_integration() {
        let mut s = random_series(Sizes::new(6, 5, 3), 0.35, 5);
        s.a_mut()[[0, 0, 0]] += 5.0; // keep the mass well away from zero
        s.set_log_factor(0.3);
        let mass = integrate(&s, |_, _, _| 1.0);
        assert!((s.mass() - mass).abs() < 1e-12 * mass.abs(), "{} vs {mass}", s.mass());
        let [mx, my] = s.mean();
        assert!((mx - integrate(&s, |x, _, _| x) / mass).abs() < 1e-12);
        assert!((my - integrate(&s, |_, y, _| y) / mass).abs() < 1e-12);
        let c = s.covariance();
        assert!((c[0][0] - (integrate(&s, |x, _, _| x * x) / mass - mx * mx)).abs() < 1e-12);
        assert!((c[1][1] - (integrate(&s, |_, y, _| y * y) / mass - my * my)).abs() < 1e-12);
        assert!((c[0][1] - (integrate(&s, |x, y, _| x * y) / mass - mx * my)).abs() < 1e-12);
        let [ec, es] = s.mean_rotation();
        assert!((ec - integrate(&s, |_, _, t| t.cos()) / mass).abs() < 1e-12);
        assert!((es - integrate(&s, |_, _, t| t.sin()) / mass).abs() < 1e-12);
        assert!((s.mean_orientation() - es.atan2(ec)).abs() < 1e-15);
        assert!((s.log_mass() - mass.ln()).abs() < 1e-12);
    }
}
