//! The orientation-cell rule in hot-loop form: the rule of
//! [`OrientationGrid::cell_of_columns`](super::orientation::OrientationGrid::cell_of_columns)
//! written without branches or integer division, every integer held exactly in an `f64`, so
//! that loops over many frames vectorise. `atan2` is the Cephes rational approximation
//! (relative error about 1e-16, checked against `f64::atan2` in the tests); a frame whose Euler
//! angles lie within that rounding of a cell face may land in the neighbouring cell, exactly as
//! frames within rounding of a voxel face do.

use super::orientation::OrientationGrid;
use std::f64::consts::{FRAC_PI_2, FRAC_PI_4, PI, TAU};

/// `atan2(y, x)` without branches (Cephes `atan` on the reduced argument, then quadrant
/// corrections by selects); `(0, 0)` gives 0.
#[inline(always)]
pub fn atan2_fast(y: f64, x: f64) -> f64 {
    let (ax, ay) = (x.abs(), y.abs());
    let swap = ay > ax;
    let (num, den) = if swap { (ax, ay) } else { (ay, ax) };
    // t = num/den in [0, 1]. Cephes: for t > tan(π/8) use atan(t) = π/4 + atan((t − 1)/(t + 1)),
    // and (t − 1)/(t + 1) = (num − den)/(num + den): one division either way.
    let big = num > 0.414_213_562_373_095_03 * den;
    let (n, d) = if big { (num - den, num + den) } else { (num, den) };
    let u = if d > 0.0 { n / d } else { 0.0 };
    let z = u * u;
    let p = (((-8.750_608_600_031_904e-1 * z - 1.615_753_718_733_365e1) * z - 7.500_855_792_314_705e1) * z
        - 1.228_866_684_490_136_2e2)
        * z
        - 6.485_021_904_942_025e1;
    let q = ((((z + 2.485_846_490_142_306_3e1) * z + 1.650_270_098_316_988_5e2) * z + 4.328_810_604_912_903e2) * z
        + 4.853_903_996_359_137e2)
        * z
        + 1.945_506_571_482_614e2;
    let a = u + u * z * p / q + if big { FRAC_PI_4 } else { 0.0 };
    let a = if swap { FRAC_PI_2 - a } else { a };
    let a = if x < 0.0 { PI - a } else { a };
    if y < 0.0 { -a } else { a }
}

/// Precomputed constants of one orientation grid.
#[derive(Debug, Clone, Copy)]
pub struct CellBinner {
    n: f64,
    npix: f64,
    npsi: f64,
    psi_scale: f64,
}

impl CellBinner {
    /// The binner of a grid.
    pub fn new(g: &OrientationGrid) -> CellBinner {
        let n = g.nside() as f64;
        CellBinner { n, npix: g.n_pixels() as f64, npsi: g.n_psi() as f64, psi_scale: g.n_psi() as f64 / TAU }
    }

    /// The cell (as an exact `f64`) from the entries of `M = Q·R` (see
    /// [`super::orientation::offset`]): the tool axis `(M02, M12, M22)` and `M20, M21, M10, M11`.
    #[inline(always)]
    pub fn cell(&self, axis: [f64; 3], r20: f64, r21: f64, r10: f64, r11: f64) -> f64 {
        let s2 = axis[0] * axis[0] + axis[1] * axis[1];
        let vertical = s2 < 1e-24;
        let alpha = if vertical { 0.0 } else { atan2_fast(axis[1], axis[0]) };
        let gamma = if vertical { atan2_fast(r10, r11) } else { atan2_fast(r21, -r20) };
        // γ interval: floor(γ/Δψ + 1/2) mod nψ with γ in [−π, π].
        let k = (gamma * self.psi_scale + 0.5 + self.npsi).floor();
        let k = if k >= self.npsi { k - self.npsi } else { k };
        self.pixel(axis[2], alpha) * self.npsi + k
    }

    /// The HEALPix ring pixel of `(z, φ)` for φ in `[−π, π]` (both regions computed, one kept).
    #[inline(always)]
    fn pixel(&self, z: f64, phi: f64) -> f64 {
        let n = self.n;
        let z = z.clamp(-1.0, 1.0);
        let za = z.abs();
        let t = phi * (1.0 / FRAC_PI_2);
        let tt = if t < 0.0 { t + 4.0 } else { t };
        let tt = if tt >= 4.0 { tt - 4.0 } else { tt };
        // Equatorial belt.
        let temp1 = n * (0.5 + tt);
        let temp2 = n * z * 0.75;
        let jp = (temp1 - temp2).floor();
        let jm = (temp1 + temp2).floor();
        let ir = n + 1.0 + jp - jm;
        let kshift = 1.0 - (ir - 2.0 * (ir * 0.5).floor());
        let ip = ((jp + jm - n + kshift + 1.0) * 0.5).floor();
        let nl4 = 4.0 * n;
        let ip = if ip < 0.0 {
            ip + nl4
        } else if ip >= nl4 {
            ip - nl4
        } else {
            ip
        };
        let equatorial = 2.0 * n * (n - 1.0) + (ir - 1.0) * nl4 + ip;
        // Polar caps.
        let tp = tt - tt.floor();
        let tmp = n * (3.0 * (1.0 - za)).sqrt();
        let jp = (tp * tmp).floor();
        let jm = ((1.0 - tp) * tmp).floor();
        let ir = jp + jm + 1.0;
        let ip = (tt * ir).floor().min(4.0 * ir - 1.0);
        let cap = if z > 0.0 { 2.0 * ir * (ir - 1.0) + ip } else { self.npix - 2.0 * ir * (ir + 1.0) + ip };
        if za <= 2.0 / 3.0 { equatorial } else { cap }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::spatial::orientation::{offset, uniform_rotation};
    use crate::spatial::se3::mat_mul;
    use rand::{RngExt, SeedableRng};

    #[test]
    fn atan2_matches_std() {
        let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(1);
        let mut worst = 0.0f64;
        for _ in 0..200_000 {
            let (y, x) = (rng.random::<f64>() * 2.0 - 1.0, rng.random::<f64>() * 2.0 - 1.0);
            let scale = 10f64.powi(rng.random_range(-8..8));
            worst =
                crate::testing::max_nan(worst, (atan2_fast(y * scale, x * scale) - (y * scale).atan2(x * scale)).abs());
        }
        for (y, x) in [(0.0, 1.0), (1.0, 0.0), (0.0, -1.0), (-1.0, 0.0), (1.0, 1.0), (-1.0, -1.0), (1e-300, 1.0)] {
            worst = crate::testing::max_nan(worst, (atan2_fast(y, x) - f64::atan2(y, x)).abs());
        }
        assert!(worst < 1e-15, "worst error {worst:e}");
        assert_eq!(atan2_fast(0.0, 0.0), 0.0);
    }

    #[test]
    fn matches_the_reference_rule() {
        let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(2);
        for level in 0..4 {
            let g = OrientationGrid::new(level);
            let b = CellBinner::new(&g);
            let mut differ = 0;
            for _ in 0..100_000 {
                let r = uniform_rotation([rng.random(), rng.random(), rng.random()]);
                let m = mat_mul(&offset(), &r);
                let fast = b.cell([m[0][2], m[1][2], m[2][2]], m[2][0], m[2][1], m[1][0], m[1][1]);
                if fast as usize != g.cell(&r) {
                    differ += 1;
                }
            }
            assert!(differ <= 1, "level {level}: {differ} rotations in other cells");
            for cell in 0..g.len() {
                let m = mat_mul(&offset(), &g.centre(cell));
                assert_eq!(b.cell([m[0][2], m[1][2], m[2][2]], m[2][0], m[2][1], m[1][0], m[1][1]) as usize, cell);
            }
        }
    }
}
