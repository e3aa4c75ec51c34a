//! Orientation cells: an equal-volume partition of SO(3) ([docs/se3.md](../../docs/se3.md),
//! "Orientation cells").
//!
//! The Hopf-fibration grid of Yershova et al. (2010): write `R = Rz(α) Ry(β) Rz(γ)` (z-y-z
//! Euler angles), so that the tool axis `R e_z` is the unit vector with polar angle β and
//! azimuth α. The Haar measure is `dR = sin β dα dβ dγ`: area on the sphere of tool axes times
//! the angle γ about the axis. A cell is a HEALPix pixel of the tool axis (ring scheme, `Nside =
//! 2^r`, `12·4^r` pixels of equal area) times a centred interval of γ (`6·2^r` of them, like the
//! planar angle bins), `72·8^r` cells at level `r`, each of Haar volume `8π²/n` exactly.
//!
//! The rule is applied to `Q·R`, with the fixed offset rotation `Q = Rz(0.1234)·Rx(0.2345)`
//! ([`offset`]): tool axes of structured designs lie in coordinate planes (planar modules
//! twisted by π/2 put them in the xz and yz planes), and HEALPix puts pixel faces at the
//! azimuths `kπ/2`, so without the offset such frames would sit exactly on faces and rounding
//! would pick their cell. Left multiplication keeps the Haar measure, so cells keep equal volume.
//!
//! Cell index: `pixel · nψ + k`, `k = floor(γ/Δψ + 1/2) mod nψ`, `Δψ = 2π/nψ`. The Euler
//! angles are read off `M = Q·R`: `cos β = M22`, `α = atan2(M12, M02)`, `γ = atan2(M21,
//! −M20)`; when the tool axis is (numerically) vertical, `M02² + M12² < 10⁻²⁴`, α is 0 and
//! `γ = atan2(M10, M11)` (then `M = Rz(γ)` or `Rz(0) Ry(π) Rz(γ)`).
//!
//! HEALPix (Górski et al. 2005) is written out here rather than taken from `cdshealpix`: the
//! binning kernels need the ring-scheme pixel of `(z, φ)` inlined in their loops, and the
//! functions are short. Their own tests check the ring structure and that every pixel centre
//! maps back to its pixel; the equal volume of the cells is checked by Monte Carlo.

use super::se3::{Mat3, mat_mul, rot_x, rot_y, rot_z, transpose};
use std::f64::consts::{FRAC_PI_2, PI, TAU};

/// The offset rotation `Q = Rz(0.1234)·Rx(0.2345)`: cells are those of `Q·R` (module docs).
pub fn offset() -> Mat3 {
    mat_mul(&rot_z(0.1234), &rot_x(0.2345))
}

/// Largest supported level (72·8^7 ≈ 1.5·10^8 cells; memory checks refuse far earlier).
pub const MAX_LEVEL: u32 = 7;

/// The HEALPix ring-scheme pixel of the direction with `cos(polar angle) = z` and azimuth
/// `phi` (any finite angle), at resolution `nside`.
#[inline(always)]
pub fn healpix_pixel(nside: u64, z: f64, phi: f64) -> u64 {
    let z = z.clamp(-1.0, 1.0);
    let za = z.abs();
    let t = phi * (1.0 / FRAC_PI_2);
    let tt = t - 4.0 * (t * 0.25).floor();
    let tt = if tt >= 4.0 { 0.0 } else { tt };
    let n = nside as i64;
    let nl4 = 4 * n;
    if za <= 2.0 / 3.0 {
        let temp1 = nside as f64 * (0.5 + tt);
        let temp2 = nside as f64 * z * 0.75;
        let jp = (temp1 - temp2) as i64;
        let jm = (temp1 + temp2) as i64;
        let ir = n + 1 + jp - jm;
        let kshift = 1 - (ir & 1);
        let ip = (jp + jm - n + kshift + 1).div_euclid(2).rem_euclid(nl4);
        (2 * n * (n - 1) + (ir - 1) * nl4 + ip) as u64
    } else {
        let tp = tt - tt.floor();
        let tmp = nside as f64 * (3.0 * (1.0 - za)).sqrt();
        let jp = (tp * tmp) as i64;
        let jm = ((1.0 - tp) * tmp) as i64;
        let ir = jp + jm + 1;
        let ip = ((tt * ir as f64) as i64).min(4 * ir - 1);
        if z > 0.0 { (2 * ir * (ir - 1) + ip) as u64 } else { (12 * n * n - 2 * ir * (ir + 1) + ip) as u64 }
    }
}

/// The centre `(z, φ)` of a HEALPix ring-scheme pixel (`z` the cosine of the polar angle).
pub fn healpix_centre(nside: u64, pix: u64) -> (f64, f64) {
    let n = nside as i64;
    let npix = 12 * n * n;
    let ncap = 2 * n * (n - 1);
    let pix = pix as i64;
    let fact2 = 4.0 / npix as f64;
    let isqrt = |v: i64| (v as f64).sqrt().floor() as i64;
    if pix < ncap {
        let iring = (1 + isqrt(1 + 2 * pix)) >> 1;
        let iphi = pix + 1 - 2 * iring * (iring - 1);
        ((1.0 - (iring * iring) as f64 * fact2), (iphi as f64 - 0.5) * FRAC_PI_2 / iring as f64)
    } else if pix < npix - ncap {
        let nl4 = 4 * n;
        let ip = pix - ncap;
        let tmp = ip / nl4;
        let iring = tmp + n;
        let iphi = ip - nl4 * tmp + 1;
        let fodd = if (iring + n) & 1 == 1 { 1.0 } else { 0.5 };
        let fact1 = 2.0 * n as f64 * fact2;
        ((2 * n - iring) as f64 * fact1, (iphi as f64 - fodd) * PI / (2 * n) as f64)
    } else {
        let ip = npix - pix;
        let iring = (1 + isqrt(2 * ip - 1)) >> 1;
        let iphi = 4 * iring + 1 - (ip - 2 * iring * (iring - 1));
        ((-1.0 + (iring * iring) as f64 * fact2), (iphi as f64 - 0.5) * FRAC_PI_2 / iring as f64)
    }
}

/// The orientation grid of one level.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct OrientationGrid {
    /// The level `r`: `Nside = 2^r`, `72·8^r` cells.
    pub level: u32,
}

impl OrientationGrid {
    /// The grid of level `level`.
    ///
    /// # Panics
    /// When `level > MAX_LEVEL` (the spec parser refuses such levels with an error).
    pub fn new(level: u32) -> OrientationGrid {
        assert!(level <= MAX_LEVEL, "expected an orientation level of at most {MAX_LEVEL}, got {level}");
        OrientationGrid { level }
    }

    /// `Nside = 2^level`.
    pub fn nside(&self) -> u64 {
        1 << self.level
    }

    /// HEALPix pixels of the tool axis, `12·Nside²`.
    pub fn n_pixels(&self) -> usize {
        12 << (2 * self.level)
    }

    /// Intervals of the angle γ about the tool axis, `6·Nside`.
    pub fn n_psi(&self) -> usize {
        6 << self.level
    }

    /// Number of cells, `72·8^level`.
    pub fn len(&self) -> usize {
        self.n_pixels() * self.n_psi()
    }

    /// Never true (level 0 has 72 cells); for clippy's `len` convention.
    pub fn is_empty(&self) -> bool {
        false
    }

    /// Haar volume of one cell, `8π²/n`.
    pub fn cell_volume(&self) -> f64 {
        8.0 * PI * PI / self.len() as f64
    }

    /// Typical cell size in radians, `(8π²/n)^(1/3)` (about 30° at level 1).
    pub fn resolution(&self) -> f64 {
        self.cell_volume().cbrt()
    }

    /// The cell of a rotation `R` (the rule in the module docs, on `Q·R`), with `f64::atan2`.
    pub fn cell(&self, r: &Mat3) -> usize {
        let m = mat_mul(&offset(), r);
        self.cell_of_columns([m[0][2], m[1][2], m[2][2]], m[2][0], m[2][1], m[1][0], m[1][1])
    }

    /// The cell from the entries of `M = Q·R` the rule reads: the tool axis `(M02, M12, M22)`
    /// and `M20, M21, M10, M11`.
    #[inline(always)]
    pub fn cell_of_columns(&self, axis: [f64; 3], r20: f64, r21: f64, r10: f64, r11: f64) -> usize {
        let s2 = axis[0] * axis[0] + axis[1] * axis[1];
        let (alpha, gamma) = if s2 < 1e-24 { (0.0, r10.atan2(r11)) } else { (axis[1].atan2(axis[0]), r21.atan2(-r20)) };
        let pix = healpix_pixel(self.nside(), axis[2], alpha) as usize;
        pix * self.n_psi() + self.psi_index(gamma)
    }

    /// The centred γ interval holding `gamma` (any finite angle).
    #[inline(always)]
    pub fn psi_index(&self, gamma: f64) -> usize {
        let n = self.n_psi();
        let k = (gamma * (n as f64 / TAU) + 0.5).floor() as i64;
        k.rem_euclid(n as i64) as usize
    }

    /// The rotation at the centre of a cell: `Qᵀ Rz(α_c) Ry(β_c) Rz(γ_c)` with the pixel
    /// centre's `(β_c, α_c)` and `γ_c = k·Δψ`.
    pub fn centre(&self, cell: usize) -> Mat3 {
        let (pix, k) = (cell / self.n_psi(), cell % self.n_psi());
        let (z, phi) = healpix_centre(self.nside(), pix as u64);
        let beta = z.clamp(-1.0, 1.0).acos();
        let gamma = k as f64 * TAU / self.n_psi() as f64;
        mat_mul(&transpose(&offset()), &mat_mul(&mat_mul(&rot_z(phi), &rot_y(beta)), &rot_z(gamma)))
    }

    /// The tool-axis direction `R e_z` (base coordinates) at the centre of HEALPix pixel `pix`:
    /// `Qᵀ` times the pixel centre.
    pub fn pixel_direction(&self, pix: usize) -> [f64; 3] {
        let (z, phi) = healpix_centre(self.nside(), pix as u64);
        let s = (1.0 - z * z).max(0.0).sqrt();
        super::se3::mat_vec(&transpose(&offset()), &[s * phi.cos(), s * phi.sin(), z])
    }
}

/// A uniformly random rotation (Haar measure) from three uniform numbers in `[0, 1)` by
/// Shoemake's quaternion construction (independent of the cell rule, so it can test it).
pub fn uniform_rotation(u: [f64; 3]) -> Mat3 {
    let (a, b) = ((1.0 - u[0]).sqrt(), u[0].sqrt());
    let (s2, c2) = (TAU * u[1]).sin_cos();
    let (s3, c3) = (TAU * u[2]).sin_cos();
    let q = [b * c3, a * s2, a * c2, b * s3];
    super::se3::Pose3::from_quaternion([0.0; 3], q).r
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};
    use rayon::prelude::*;

    #[test]
    fn healpix_rings_and_centres() {
        for level in 0..4 {
            let g = OrientationGrid::new(level);
            let n = g.nside();
            let npix = g.n_pixels() as u64;
            assert_eq!(npix, 12 * n * n);
            for pix in 0..npix {
                let (z, phi) = healpix_centre(n, pix);
                assert!((-1.0..=1.0).contains(&z));
                assert_eq!(healpix_pixel(n, z, phi), pix, "level {level} pixel {pix}");
                assert_eq!(healpix_pixel(n, z, phi + TAU), pix);
                assert_eq!(healpix_pixel(n, z, phi - 2.0 * TAU), pix);
            }
            // Poles and the equator's first pixel.
            assert!(healpix_pixel(n, 1.0, 0.0) < 4);
            assert!(healpix_pixel(n, -1.0, 0.0) >= npix - 4);
        }
    }

    #[test]
    fn cell_centres_map_to_their_cells() {
        for level in 0..3 {
            let g = OrientationGrid::new(level);
            for cell in 0..g.len() {
                assert_eq!(g.cell(&g.centre(cell)), cell, "level {level}");
            }
        }
    }

    /// χ² of the cell counts of `samples` uniform rotations against equal volumes; returns
    /// (χ², degrees of freedom, largest relative deviation of a cell).
    fn equal_volume_chi2(level: u32, samples: u64) -> (f64, f64, f64) {
        let g = OrientationGrid::new(level);
        let chunks = 64u64;
        let counts = (0..chunks)
            .into_par_iter()
            .map(|c| {
                let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(c);
                let mut h = vec![0u64; g.len()];
                for _ in 0..samples / chunks {
                    let u = [rng.random::<f64>(), rng.random::<f64>(), rng.random::<f64>()];
                    h[g.cell(&uniform_rotation(u))] += 1;
                }
                h
            })
            .reduce(
                || vec![0u64; g.len()],
                |mut a, b| {
                    a.iter_mut().zip(&b).for_each(|(x, y)| *x += y);
                    a
                },
            );
        let e = (samples / chunks * chunks) as f64 / g.len() as f64;
        let chi2: f64 = counts.iter().map(|&c| (c as f64 - e).powi(2) / e).sum();
        let worst = counts.iter().map(|&c| (c as f64 - e).abs() / e).fold(0.0, f64::max);
        (chi2, (g.len() - 1) as f64, worst)
    }

    #[test]
    fn cells_have_equal_haar_volume() {
        // 4·10^6 rotations over 576 cells: ≈ 6944 a cell, relative noise 1.2 %; χ² has mean
        // n − 1 and standard deviation sqrt(2(n − 1)) when the volumes are equal.
        for level in [0, 1] {
            let (chi2, dof, _) = equal_volume_chi2(level, 4_000_000);
            assert!((chi2 - dof).abs() < 5.0 * (2.0 * dof).sqrt(), "level {level}: χ² = {chi2}, dof = {dof}");
        }
    }

    /// The check: 10^8 uniform rotations over the 576 cells of level 1 (≈ 173 611 a
    /// cell, relative Poisson noise 0.24 %); run with `cargo test --release -- --ignored
    /// equal_haar_volume_1e8 --nocapture`.
    #[test]
    #[ignore]
    fn equal_haar_volume_1e8() {
        let (chi2, dof, worst) = equal_volume_chi2(1, 100_000_000);
        println!(
            "level 1, 1e8 rotations: chi2 = {chi2:.1} (dof {dof}, sd {:.1}), worst cell {worst:.4}",
            (2.0 * dof).sqrt()
        );
        assert!((chi2 - dof).abs() < 5.0 * (2.0 * dof).sqrt());
        // Largest of 576 deviations: below 5 standard deviations of one cell's count.
        assert!(worst < 5.0 / (1e8f64 / 576.0).sqrt());
    }
}
