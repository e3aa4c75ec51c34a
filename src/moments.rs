//! First and second moments of distributions on SE(2) and how they compose, exactly.
//!
//! For independent `g1 = (t1, θ1)`, `g2 = (t2, θ2)` and `g = g1·g2 = (t1 + R(θ1) t2, θ1 + θ2)`,
//! writing translations as complex numbers, `z = E[e^{iθ}]`, `μ = E[t]`,
//! `v = E[conj(t) e^{iθ}]`, `s = E|t|²`:
//!
//! `z = z1 z2`, `μ = μ1 + z1 μ2`, `v = v1 z2 + v2`, `s = s1 + s2 + 2 Re(v1 μ2)`
//!
//! (`E[t1 · R(θ1) t2] = Re(E[conj(t1) e^{iθ1}] E[t2])`). So a chain's moments follow module by
//! module in `O(states)` ([`crate::manipulator::Chain::moments`]) whatever its configuration
//! count, and a power of a segment's from the segment's.

use crate::histogram::Histogram;
use crate::se2::Frame;
use ndarray::Axis;
use rustfft::num_complex::Complex64;

/// First and second moments of a distribution on SE(2) (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Moments {
    /// `E[e^{iθ}]`.
    pub rotation: Complex64,
    /// `E[x + i y]`.
    pub mean: Complex64,
    /// `E[(x − i y) e^{iθ}]`.
    pub cross: Complex64,
    /// `E[x² + y²]`.
    pub second: f64,
}

impl Moments {
    /// The identity (a point mass at the origin, θ = 0).
    pub fn identity() -> Moments {
        Moments {
            rotation: Complex64::new(1.0, 0.0),
            mean: Complex64::new(0.0, 0.0),
            cross: Complex64::new(0.0, 0.0),
            second: 0.0,
        }
    }

    /// Moments of a list of frames, each of weight 1.
    pub fn of_frames(frames: &[Frame]) -> Moments {
        Moments::of_weighted_frames(frames, None)
    }

    /// Moments of frames with optional weights (the measure `Σ w_p δ_{g_p}`, normalised).
    pub fn of_weighted_frames(frames: &[Frame], weights: Option<&[f64]>) -> Moments {
        let mut m = Moments { second: 0.0, ..Moments::identity() };
        m.rotation = Complex64::new(0.0, 0.0);
        let mut tot = 0.0;
        for (p, f) in frames.iter().enumerate() {
            let w = weights.map_or(1.0, |w| w[p]);
            tot += w;
            let e = Complex64::new(f.c, f.s);
            let t = Complex64::new(f.x, f.y);
            m.rotation += w * e;
            m.mean += w * t;
            m.cross += w * t.conj() * e;
            m.second += w * (f.x * f.x + f.y * f.y);
        }
        let n = tot;
        Moments { rotation: m.rotation / n, mean: m.mean / n, cross: m.cross / n, second: m.second / n }
    }

    /// Moments of a histogram, its mass at the bin centres (as [`crate::hermite::Series::fit_histogram`]
    /// sees it).
    pub fn of_histogram(hist: &Histogram) -> Moments {
        let g = &hist.grid;
        let mut tot = 0.0;
        let mut m = Moments { rotation: Complex64::new(0.0, 0.0), ..Moments::identity() };
        let wth = hist.values.sum_axis(Axis(0)).sum_axis(Axis(0));
        let wxy = hist.values.sum_axis(Axis(2));
        for ((i, j), &v) in wxy.indexed_iter() {
            let (x, y) = (g.x_centre(i), g.y_centre(j));
            m.mean += v * Complex64::new(x, y);
            m.second += v * (x * x + y * y);
            tot += v;
            for (k, &w) in hist.values.slice(ndarray::s![i, j, ..]).iter().enumerate() {
                if w != 0.0 {
                    m.cross += w * Complex64::new(x, -y) * Complex64::from_polar(1.0, g.theta_centre(k));
                }
            }
        }
        for (k, &w) in wth.iter().enumerate() {
            m.rotation += w * Complex64::from_polar(1.0, g.theta_centre(k));
        }
        Moments { rotation: m.rotation / tot, mean: m.mean / tot, cross: m.cross / tot, second: m.second / tot }
    }

    /// Moments of `g1·g2` for independent `g1 ~ self` (base side) and `g2 ~ distal`.
    pub fn compose(&self, distal: &Moments) -> Moments {
        Moments {
            rotation: self.rotation * distal.rotation,
            mean: self.mean + self.rotation * distal.mean,
            cross: self.cross * distal.rotation + distal.cross,
            second: self.second + distal.second + 2.0 * (self.cross * distal.mean).re,
        }
    }

    /// Moments of the product of `b` independent copies (`b = 0`: the identity).
    pub fn power(&self, b: u64) -> Moments {
        (0..b).fold(Moments::identity(), |acc, _| acc.compose(self))
    }
}
