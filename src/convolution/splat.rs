//! Spreading a product position onto xy bins: the splat kernels shared by both paths.

/// How the position of a product of bin centres is spread onto the xy bins around it.
///
/// Both kernels conserve mass exactly (weights sum to one) and put the first moment on the
/// point.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Kernel {
    /// Mass-conserving bilinear weights on the 4 surrounding bins (never negative).
    #[default]
    Bilinear,
    /// A 3×3 stencil around the nearest bin with prescribed first and second moments, chosen so
    /// that the bin-centre model's excess variance is cancelled to second order:
    /// covariance (bin units) `Δ²/12·I − Δ²/12·I − C2 − (Δθ²/12)·w wᵀ`, i.e. the reference box
    /// minus ρ1's position bins, minus ρ2's position bins rotated (`C2`), minus ρ1's angle bins
    /// acting on the lever `w = J R(α) u / Δ`; and mean `R(α)u·(1 + Δθ²/24)`, undoing the
    /// radial shrink `E[R(ε)] = (1 − Δθ²/24) I` of ρ1's angle bins. The stencil is the bilinear
    /// one plus corrections that change only the second moments, centred on the nearest bin:
    /// `½ΔS_xx` times the second difference `[1, −2, 1]` along x, the same along y, and
    /// `¼ΔS_xy` times the cross stencil (+1 at `(±1, ±1)`, −1 at `(±1, ∓1)`), where `ΔS` is the
    /// target covariance minus the bilinear one (`t(1 − t)` per axis).
    ///
    /// It corrects the xy moments only. The angle needs no splat (products of angle centres are
    /// angle centres); the remaining error in θ comes mostly from the correlation between
    /// ρ1's angle error and the lever displacement it causes, which no xy kernel can undo
    /// (a θ filter cancelling the angle bins' excess variance was tried and did not help).
    ///
    /// It has negative weights, so densities near the workspace boundary can come out slightly
    /// negative: these are discretisation error, not round-off, and are left in place (see
    /// [`crate::histogram::Histogram::negative_value_mass`]).
    MomentCorrected,
}

/// Per-angle context of a splat: the rotation of ρ1's angle bin and the grid's spacing.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Rotation {
    pub c: f64,
    pub s: f64,
    pub dx: f64,
    pub dy: f64,
    pub dtheta: f64,
}

impl Rotation {
    /// The rotation by angle bin `k` of `n` for spacing `(dx, dy)`.
    pub fn new(k: usize, n: usize, dx: f64, dy: f64) -> Rotation {
        let dtheta = 2.0 * std::f64::consts::PI / n as f64;
        let (s, c) = (k as f64 * dtheta).sin_cos();
        Rotation { c, s, dx, dy, dtheta }
    }
}

/// Weights on a 3×3 block of bins whose first bin is `(i, j)` (bin units, relative to the
/// origin of the rotated factor); `size` 2 or 3 is the block actually used.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Stencil {
    pub i: i64,
    pub j: i64,
    pub size: usize,
    pub w: [[f64; 3]; 3],
}

impl Kernel {
    /// Bins one point's stencil writes: 2 × 2 (bilinear) or 3 × 3 (moment-corrected).
    pub fn stencil_bins(&self) -> usize {
        match self {
            Kernel::Bilinear => 4,
            Kernel::MomentCorrected => 9,
        }
    }

    /// The factor applied to rotated positions: 1, or `1 + Δθ²/24` for the moment-corrected
    /// kernel.
    pub fn mean_scale(&self, dtheta: f64) -> f64 {
        match self {
            Kernel::Bilinear => 1.0,
            Kernel::MomentCorrected => 1.0 + dtheta * dtheta / 24.0,
        }
    }

    /// The stencil of the point `R(α)·(ux, uy)`.
    #[inline]
    pub(crate) fn stencil(&self, rot: &Rotation, ux: f64, uy: f64) -> Stencil {
        let rx = rot.c * ux - rot.s * uy;
        let ry = rot.s * ux + rot.c * uy;
        match self {
            Kernel::Bilinear => bilinear(rx / rot.dx, ry / rot.dy),
            Kernel::MomentCorrected => moment_corrected(rot, rx, ry),
        }
    }
}

#[inline]
fn bilinear(qx: f64, qy: f64) -> Stencil {
    let fx = qx.floor();
    let fy = qy.floor();
    let tx = qx - fx;
    let ty = qy - fy;
    let mut w = [[0.0; 3]; 3];
    w[0][0] = (1.0 - tx) * (1.0 - ty);
    w[0][1] = (1.0 - tx) * ty;
    w[1][0] = tx * (1.0 - ty);
    w[1][1] = tx * ty;
    Stencil { i: fx as i64, j: fy as i64, size: 2, w }
}

/// The splat of a point mass at `(qx, qy)` (bin units) that keeps its mass and mean and, for
/// [`Kernel::MomentCorrected`], adds no variance: per axis the quadratic Lagrange weights
/// `e(e−1)/2, 1 − e², e(e+1)/2` on the nearest bin and its neighbours (`e` the offset from the
/// nearest centre), as a tensor product (so no covariance either). [`Kernel::Bilinear`] gives
/// the bilinear weights (never negative, variance `t(1 − t)` per axis).
#[inline]
pub(crate) fn point_stencil(kernel: Kernel, qx: f64, qy: f64) -> Stencil {
    match kernel {
        Kernel::Bilinear => bilinear(qx, qy),
        Kernel::MomentCorrected => {
            let cx = (qx + 0.5).floor();
            let cy = (qy + 0.5).floor();
            let lag = |e: f64| [0.5 * e * (e - 1.0), 1.0 - e * e, 0.5 * e * (e + 1.0)];
            let (wx, wy) = (lag(qx - cx), lag(qy - cy));
            let w = wx.map(|a| wy.map(|b| a * b));
            Stencil { i: cx as i64 - 1, j: cy as i64 - 1, size: 3, w }
        }
    }
}

/// Adds to the bilinear weights `w` (placed on the 3 × 3 block around the nearest bin, offsets
/// `tx`, `ty` from the lower bin) the corrections that change only the second moments, to the
/// target covariance `[Sxx, Syy, Sxy]` (bin units): `½ΔS_xx·[1, −2, 1]` along x, the same along
/// y, `¼ΔS_xy` times the cross stencil ([`Kernel::MomentCorrected`]).
#[inline(always)]
fn second_moment_corrections(w: &mut [[f64; 3]; 3], tx: f64, ty: f64, [sxx, syy, sxy]: [f64; 3]) {
    let dxx = 0.5 * (sxx - tx * (1.0 - tx));
    let dyy = 0.5 * (syy - ty * (1.0 - ty));
    let dxy = 0.25 * sxy;
    w[0][1] += dxx;
    w[2][1] += dxx;
    w[1][1] -= 2.0 * dxx + 2.0 * dyy;
    w[1][0] += dyy;
    w[1][2] += dyy;
    w[2][2] += dxy;
    w[0][0] += dxy;
    w[2][0] -= dxy;
    w[0][2] -= dxy;
}

fn moment_corrected(rot: &Rotation, rx: f64, ry: f64) -> Stencil {
    let g = Kernel::MomentCorrected.mean_scale(rot.dtheta);
    let qx = rx * g / rot.dx;
    let qy = ry * g / rot.dy;
    // Target covariance in bin units.
    let (c, s) = (rot.c, rot.s);
    let (dx2, dy2) = (rot.dx * rot.dx, rot.dy * rot.dy);
    // ρ2's box rotated: R diag(dx², dy²) Rᵀ / 12, then scaled by D⁻¹ on both sides.
    let c2xx = (c * c * dx2 + s * s * dy2) / (12.0 * dx2);
    let c2yy = (s * s * dx2 + c * c * dy2) / (12.0 * dy2);
    let c2xy = (c * s * (dx2 - dy2)) / (12.0 * rot.dx * rot.dy);
    let wx = -ry / rot.dx;
    let wy = rx / rot.dy;
    let lev = rot.dtheta * rot.dtheta / 12.0;
    let sxx = -c2xx - lev * wx * wx;
    let syy = -c2yy - lev * wy * wy;
    let sxy = -c2xy - lev * wx * wy;
    let b = bilinear(qx, qy);
    let tx = qx - b.i as f64;
    let ty = qy - b.j as f64;
    let cx = (qx + 0.5).floor() as i64;
    let cy = (qy + 0.5).floor() as i64;
    let mut w = [[0.0; 3]; 3];
    let (ox, oy) = ((b.i - cx + 1) as usize, (b.j - cy + 1) as usize);
    for a in 0..2 {
        for bb in 0..2 {
            w[ox + a][oy + bb] = b.w[a][bb];
        }
    }
    second_moment_corrections(&mut w, tx, ty, [sxx, syy, sxy]);
    Stencil { i: cx - 1, j: cy - 1, size: 3, w }
}

/// [`Kernel::stencil`] for many points under one rotation, added straight into a splat
/// array: the per-rotation constants (reciprocal spacings, the rotated box covariance, the
/// lever factor) are computed once, the stencil size is fixed per kernel and no [`Stencil`] is
/// built. The splatting loop is most of a convolution's time (a profile of the paper's arm),
/// hence this twin of [`Kernel::stencil`]; `splatter_matches_stencil` holds them equal.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Splatter {
    kernel: Kernel,
    c: f64,
    s: f64,
    inv_dx: f64,
    inv_dy: f64,
    /// `g/Δx`, `g/Δy` with `g` the kernel's [`Kernel::mean_scale`].
    gx: f64,
    gy: f64,
    c2xx: f64,
    c2yy: f64,
    c2xy: f64,
    lev: f64,
    /// The target array's row length and the offsets of the stencil frame's bin `(0, 0)`.
    cols: usize,
    ox: i64,
    oy: i64,
}

/// `⌊x⌋` for the bounded bin coordinates of a splat (|x| < 2^52), without the libm call that
/// `f64::floor` compiles to on baseline x86-64 (no SSE4.1 `roundsd`): a profile of the paper's
/// arm spent 4% of its time in that call.
#[inline(always)]
fn floor_bounded(x: f64) -> f64 {
    let t = x as i64 as f64; // truncates toward zero
    if t > x { t - 1.0 } else { t }
}

impl Splatter {
    /// The splatter of `kernel` under the rotation `rot` into C-order arrays with rows of
    /// `cols` values whose bin `(ox, oy)` is the bin `(0, 0)` of the stencil's frame.
    pub fn new(kernel: Kernel, rot: &Rotation, cols: usize, ox: i64, oy: i64) -> Splatter {
        let (c, s) = (rot.c, rot.s);
        let (dx2, dy2) = (rot.dx * rot.dx, rot.dy * rot.dy);
        let g = kernel.mean_scale(rot.dtheta);
        Splatter {
            kernel,
            c,
            s,
            inv_dx: 1.0 / rot.dx,
            inv_dy: 1.0 / rot.dy,
            gx: g / rot.dx,
            gy: g / rot.dy,
            c2xx: (c * c * dx2 + s * s * dy2) / (12.0 * dx2),
            c2yy: (s * s * dx2 + c * c * dy2) / (12.0 * dy2),
            c2xy: (c * s * (dx2 - dy2)) / (12.0 * rot.dx * rot.dy),
            lev: rot.dtheta * rot.dtheta / 12.0,
            cols,
            ox,
            oy,
        }
    }

    /// The rows and columns of a `rows × cols` target that points in the box
    /// `[xmin, xmax, ymin, ymax]` can touch (its rotated corners' stencils, one bin of margin
    /// more), clamped to the target.
    pub fn touched(&self, b: [f64; 4], rows: usize, cols: usize) -> (std::ops::Range<usize>, std::ops::Range<usize>) {
        let (mut q0, mut q1, mut p0, mut p1) = (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
        for x in [b[0], b[1]] {
            for y in [b[2], b[3]] {
                let (rx, ry) = (self.c * x - self.s * y, self.s * x + self.c * y);
                let (qx, qy) = match self.kernel {
                    Kernel::Bilinear => (rx * self.inv_dx, ry * self.inv_dy),
                    Kernel::MomentCorrected => (rx * self.gx, ry * self.gy),
                };
                (q0, q1, p0, p1) = (q0.min(qx), q1.max(qx), p0.min(qy), p1.max(qy));
            }
        }
        let span = |lo: f64, hi: f64, o: i64, n: usize| {
            let a = (floor_bounded(lo) as i64 - 2 + o).clamp(0, n as i64) as usize;
            let z = (floor_bounded(hi) as i64 + 3 + o).clamp(0, n as i64) as usize;
            a..z.max(a)
        };
        (span(q0, q1, self.ox, rows), span(p0, p1, self.oy, cols))
    }

    /// Adds `v` times the stencil of `R(α)·(ux, uy)` to `out`.
    ///
    /// # Panics
    /// When the stencil falls outside `out` (the caller sizes `out` by the factor's reach).
    #[inline(always)]
    pub fn add(&self, ux: f64, uy: f64, v: f64, out: &mut [f64]) {
        let (cols, ox, oy) = (self.cols, self.ox, self.oy);
        let rx = self.c * ux - self.s * uy;
        let ry = self.s * ux + self.c * uy;
        match self.kernel {
            Kernel::Bilinear => {
                let (qx, qy) = (rx * self.inv_dx, ry * self.inv_dy);
                let (fx, fy) = (floor_bounded(qx), floor_bounded(qy));
                let (tx, ty) = (qx - fx, qy - fy);
                let base = (fx as i64 + ox) as usize * cols + (fy as i64 + oy) as usize;
                let r0 = &mut out[base..base + 2];
                r0[0] += v * (1.0 - tx) * (1.0 - ty);
                r0[1] += v * (1.0 - tx) * ty;
                let r1 = &mut out[base + cols..base + cols + 2];
                r1[0] += v * tx * (1.0 - ty);
                r1[1] += v * tx * ty;
            }
            Kernel::MomentCorrected => {
                let (qx, qy) = (rx * self.gx, ry * self.gy);
                let (wx, wy) = (-ry * self.inv_dx, rx * self.inv_dy);
                let sxx = -self.c2xx - self.lev * wx * wx;
                let syy = -self.c2yy - self.lev * wy * wy;
                let sxy = -self.c2xy - self.lev * wx * wy;
                let (fx, fy) = (floor_bounded(qx), floor_bounded(qy));
                let (tx, ty) = (qx - fx, qy - fy);
                let (cx, cy) = (floor_bounded(qx + 0.5), floor_bounded(qy + 0.5));
                let mut w = [[0.0; 3]; 3];
                let (bx, by) = ((fx - cx + 1.0) as usize, (fy - cy + 1.0) as usize);
                w[bx][by] = (1.0 - tx) * (1.0 - ty);
                w[bx][by + 1] = (1.0 - tx) * ty;
                w[bx + 1][by] = tx * (1.0 - ty);
                w[bx + 1][by + 1] = tx * ty;
                second_moment_corrections(&mut w, tx, ty, [sxx, syy, sxy]);
                let base = (cx as i64 - 1 + ox) as usize * cols + (cy as i64 - 1 + oy) as usize;
                for (p, wp) in w.iter().enumerate() {
                    let row = &mut out[base + p * cols..base + p * cols + 3];
                    row[0] += v * wp[0];
                    row[1] += v * wp[1];
                    row[2] += v * wp[2];
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Moments of a stencil about the point `(qx, qy)` (bin units).
    fn moments(st: &Stencil, qx: f64, qy: f64) -> [f64; 6] {
        let mut m = [0.0; 6];
        for a in 0..st.size {
            for b in 0..st.size {
                let w = st.w[a][b];
                let x = (st.i + a as i64) as f64 - qx;
                let y = (st.j + b as i64) as f64 - qy;
                for (k, v) in [1.0, x, y, x * x, x * y, y * y].into_iter().enumerate() {
                    m[k] += w * v;
                }
            }
        }
        m
    }

    /// The stencil sizes the memory and cost estimates count: 2 × 2 and 3 × 3 bins
    /// (cargo-mutants `66:9`).
    #[test]
    fn stencil_bins_are_the_stencils_size_squared() {
        let rot = Rotation::new(3, 8, 0.1, 0.1);
        for kernel in [Kernel::Bilinear, Kernel::MomentCorrected] {
            let size = kernel.stencil(&rot, 0.37, -1.21).size;
            assert_eq!(kernel.stencil_bins(), size * size, "{kernel:?}");
        }
        assert_eq!((Kernel::Bilinear.stencil_bins(), Kernel::MomentCorrected.stencil_bins()), (4, 9));
    }

    #[test]
    fn bilinear_moments() {
        let rot = Rotation::new(3, 50, 0.05, 0.04);
        for (ux, uy) in [(0.0, 0.0), (0.123, -0.456), (-0.3, 0.05), (0.05, 0.08)] {
            let st = Kernel::Bilinear.stencil(&rot, ux, uy);
            let qx = (rot.c * ux - rot.s * uy) / rot.dx;
            let qy = (rot.s * ux + rot.c * uy) / rot.dy;
            let m = moments(&st, qx, qy);
            assert!((m[0] - 1.0).abs() < 1e-14 && m[1].abs() < 1e-14 && m[2].abs() < 1e-14, "{m:?}");
            assert!(st.w.iter().flatten().all(|w| *w >= 0.0));
        }
    }

    #[test]
    fn point_stencil_keeps_mass_mean_and_variance() {
        for (qx, qy) in [(0.0, 0.0), (3.3, -2.7), (-0.5, 0.49), (10.25, 4.75)] {
            let m = moments(&point_stencil(Kernel::MomentCorrected, qx, qy), qx, qy);
            for (k, v) in m.iter().enumerate() {
                let want = if k == 0 { 1.0 } else { 0.0 };
                assert!((v - want).abs() < 1e-12, "({qx}, {qy}) moment {k}: {v}");
            }
            let b = moments(&point_stencil(Kernel::Bilinear, qx, qy), qx, qy);
            assert!((b[0] - 1.0).abs() < 1e-12 && b[1].abs() < 1e-12 && b[2].abs() < 1e-12, "{b:?}");
        }
    }

    #[test]
    fn moment_corrected_moments() {
        let rot = Rotation::new(7, 50, 0.05, 0.04);
        let g = 1.0 + rot.dtheta * rot.dtheta / 24.0;
        for (ux, uy) in [(0.0, 0.0), (0.123, -0.456), (-0.3, 0.05), (0.05, 0.08)] {
            let st = Kernel::MomentCorrected.stencil(&rot, ux, uy);
            let rx = rot.c * ux - rot.s * uy;
            let ry = rot.s * ux + rot.c * uy;
            let (qx, qy) = (rx * g / rot.dx, ry * g / rot.dy);
            let m = moments(&st, qx, qy);
            let lev = rot.dtheta.powi(2) / 12.0;
            let (wx, wy) = (-ry / rot.dx, rx / rot.dy);
            let (c, s) = (rot.c, rot.s);
            let want_xx = -(c * c * 0.05f64.powi(2) + s * s * 0.04f64.powi(2)) / (12.0 * 0.0025) - lev * wx * wx;
            let want_xy = -(c * s * (0.0025 - 0.0016)) / (12.0 * 0.002) - lev * wx * wy;
            let want_yy = -(s * s * 0.0025 + c * c * 0.0016) / (12.0 * 0.0016) - lev * wy * wy;
            assert!((m[0] - 1.0).abs() < 1e-13 && m[1].abs() < 1e-13 && m[2].abs() < 1e-13, "{m:?}");
            assert!((m[3] - want_xx).abs() < 1e-13, "{} vs {want_xx}", m[3]);
            assert!((m[4] - want_xy).abs() < 1e-13, "{} vs {want_xy}", m[4]);
            assert!((m[5] - want_yy).abs() < 1e-13, "{} vs {want_yy}", m[5]);
        }
    }

    #[test]
    fn floor_bounded_is_floor() {
        for x in [0.0, -0.0, 0.5, -0.5, 1.0, -1.0, 2.999_999_999, -2.000_000_001, 1e15 + 0.5, -1e15 - 0.5, 7.0, -7.0] {
            assert_eq!(floor_bounded(x), x.floor(), "{x}");
        }
    }

    #[test]
    fn splatter_matches_stencil() {
        // The hoisted splatter against the per-point stencil, both kernels, odd spacings, many
        // rotations and points (including points on bin edges).
        let (cols, ox, oy) = (64usize, 30i64, 30i64);
        for kernel in [Kernel::Bilinear, Kernel::MomentCorrected] {
            for k in [0usize, 1, 7, 12, 25, 49] {
                let rot = Rotation::new(k, 50, 0.05, 0.04);
                let sp = Splatter::new(kernel, &rot, cols, ox, oy);
                let (mut fast, mut slow) = (vec![0.0; cols * cols], vec![0.0; cols * cols]);
                for n in 0..200 {
                    let (ux, uy) = (((n * 37) % 101) as f64 * 0.011 - 0.55, ((n * 53) % 97) as f64 * 0.0125 - 0.6);
                    let (ux, uy) = if n % 10 == 0 { (0.025 * (n / 10) as f64, 0.02) } else { (ux, uy) };
                    let v = 1.0 + (n % 7) as f64;
                    sp.add(ux, uy, v, &mut fast);
                    let st = kernel.stencil(&rot, ux, uy);
                    for p in 0..st.size {
                        for q in 0..st.size {
                            slow[(st.i + p as i64 + ox) as usize * cols + (st.j + q as i64 + oy) as usize] +=
                                v * st.w[p][q];
                        }
                    }
                }
                let diff = crate::testing::worst(fast.iter().zip(&slow).map(|(a, b)| (a - b).abs()));
                assert!(diff < 1e-11, "{kernel:?} k = {k}: {diff}");
                assert!(slow.iter().any(|v| *v != 0.0));
            }
        }
    }
}
