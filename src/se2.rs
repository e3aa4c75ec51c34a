//! The rigid-motion group SE(2).
//!
//! An element `g = (x, y, θ)` is the homogeneous matrix
//! `[[cos θ, −sin θ, x], [sin θ, cos θ, y], [0, 0, 1]]`, and the product is
//! `g1·g2 = (t1 + R(θ1) t2, θ1 + θ2)` ([conventions](../docs/conventions.md#se2-and-chains)). Angles are reported wrapped to `[−π, π)`.
//!
//! We use a small own type rather than `nalgebra::Isometry2`: the kernels of this crate need
//! the raw `(x, y, θ)` triple (θ is a histogram axis, not only a rotation), serde support for
//! the file formats, and an explicit, documented wrapping rule. [`Pose::to_matrix`] converts to
//! nalgebra's `Matrix3` where a matrix is wanted (tests check the two agree).

use std::f64::consts::PI;

/// Wraps an angle to `[−π, π)`.
///
/// ```
/// use wsdensity::se2::wrap_angle;
/// assert_eq!(wrap_angle(std::f64::consts::PI), -std::f64::consts::PI);
/// assert!((wrap_angle(7.0) - (7.0 - 2.0 * std::f64::consts::PI)).abs() < 1e-15);
/// ```
pub fn wrap_angle(theta: f64) -> f64 {
    let w = (theta + PI).rem_euclid(2.0 * PI) - PI;
    // rem_euclid can round up to exactly 2π for tiny negative inputs.
    if w >= PI { w - 2.0 * PI } else { w }
}

/// An element of SE(2): translation `(x, y)` (length units) and rotation angle `theta` (radians).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Pose {
    /// Translation along x.
    pub x: f64,
    /// Translation along y.
    pub y: f64,
    /// Rotation angle in radians (not necessarily wrapped; see [`Pose::wrapped`]).
    pub theta: f64,
}

impl Pose {
    /// The identity element.
    pub const IDENTITY: Pose = Pose { x: 0.0, y: 0.0, theta: 0.0 };

    /// A pose from its three coordinates.
    pub const fn new(x: f64, y: f64, theta: f64) -> Self {
        Pose { x, y, theta }
    }

    /// The group product `self · other` (`other` expressed in `self`'s frame), angle wrapped.
    ///
    /// The group laws (identity, inverse, associativity), to rounding:
    ///
    /// ```
    /// use wsdensity::se2::Pose;
    /// let (a, b, c) = (Pose::new(0.3, -1.2, 2.9), Pose::new(-0.7, 0.4, -3.0), Pose::new(1.1, 0.2, 0.5));
    /// assert!(a.compose(&Pose::IDENTITY).distance(&a) < 1e-14);
    /// assert!(Pose::IDENTITY.compose(&a).distance(&a) < 1e-14);
    /// assert!(a.compose(&a.inverse()).distance(&Pose::IDENTITY) < 1e-14);
    /// assert!(a.compose(&b).compose(&c).distance(&a.compose(&b.compose(&c))) < 1e-14);
    /// ```
    pub fn compose(&self, other: &Pose) -> Pose {
        let (s, c) = self.theta.sin_cos();
        Pose {
            x: self.x + c * other.x - s * other.y,
            y: self.y + s * other.x + c * other.y,
            theta: wrap_angle(self.theta + other.theta),
        }
    }

    /// The group inverse: `g⁻¹ = (−R(−θ) t, −θ)`, angle wrapped.
    pub fn inverse(&self) -> Pose {
        let (s, c) = self.theta.sin_cos();
        Pose { x: -(c * self.x + s * self.y), y: -(-s * self.x + c * self.y), theta: wrap_angle(-self.theta) }
    }

    /// The same pose with its angle wrapped to `[−π, π)`.
    pub fn wrapped(&self) -> Pose {
        Pose { theta: wrap_angle(self.theta), ..*self }
    }

    /// The homogeneous 3×3 matrix of this pose.
    pub fn to_matrix(&self) -> nalgebra::Matrix3<f64> {
        let (s, c) = self.theta.sin_cos();
        nalgebra::Matrix3::new(c, -s, self.x, s, c, self.y, 0.0, 0.0, 1.0)
    }

    /// Distance between two poses: Euclidean in the translation plus the wrapped angle difference.
    pub fn distance(&self, other: &Pose) -> f64 {
        let dt = ((self.x - other.x).powi(2) + (self.y - other.y).powi(2)).sqrt();
        dt + wrap_angle(self.theta - other.theta).abs()
    }
}

/// A pose with its rotation cached as `(cos θ, sin θ)`; the hot loops compose these.
/// `repr(C)`: five `f64` in this order (the Monte Carlo kernel gathers fields by offset).
#[derive(Debug, Clone, Copy, PartialEq)]
#[repr(C)]
pub struct Frame {
    /// Translation along x.
    pub x: f64,
    /// Translation along y.
    pub y: f64,
    /// `cos θ`.
    pub c: f64,
    /// `sin θ`.
    pub s: f64,
    /// The angle, wrapped to `[−π, π)`.
    pub theta: f64,
}

impl Frame {
    /// The identity frame.
    pub const IDENTITY: Frame = Frame { x: 0.0, y: 0.0, c: 1.0, s: 0.0, theta: 0.0 };

    /// The frame of a pose (angle wrapped, cosine and sine evaluated directly).
    pub fn from_pose(p: &Pose) -> Frame {
        let theta = wrap_angle(p.theta);
        let (s, c) = theta.sin_cos();
        Frame { x: p.x, y: p.y, c, s, theta }
    }

    /// Back to a pose.
    pub fn pose(&self) -> Pose {
        Pose { x: self.x, y: self.y, theta: self.theta }
    }

    /// `self · other`; the rotation is re-evaluated from the wrapped angle sum so that rounding
    /// does not accumulate along long chains.
    pub fn compose(&self, other: &Frame) -> Frame {
        let theta = wrap_angle(self.theta + other.theta);
        let (s, c) = theta.sin_cos();
        Frame {
            x: self.x + self.c * other.x - self.s * other.y,
            y: self.y + self.s * other.x + self.c * other.y,
            c,
            s,
            theta,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn close(a: &Pose, b: &Pose) -> bool {
        a.distance(b) < 1e-9
    }

    fn pose() -> impl Strategy<Value = Pose> {
        (-10.0..10.0f64, -10.0..10.0f64, -10.0..10.0f64).prop_map(|(x, y, t)| Pose::new(x, y, t))
    }

    #[test]
    fn fixed_cases() {
        let a = Pose::new(1.0, 0.0, PI / 2.0);
        let b = Pose::new(1.0, 0.0, 0.0);
        let ab = a.compose(&b);
        assert!(close(&ab, &Pose::new(1.0, 1.0, PI / 2.0)));
        // θ ≈ π wraps to −π.
        let h = Pose::new(0.0, 0.0, PI / 2.0);
        assert_eq!(h.compose(&h).theta, -PI);
        assert!(close(&Pose::new(0.0, 0.0, PI).inverse(), &Pose::new(0.0, 0.0, -PI)));
    }

    #[test]
    fn wrap_range() {
        for t in [-1e-300, -PI, PI, 3.0 * PI, -3.0 * PI, 0.0, 1e3] {
            let w = wrap_angle(t);
            assert!((-PI..PI).contains(&w), "{t} -> {w}");
        }
    }

    proptest! {
        #[test]
        fn associativity(a in pose(), b in pose(), c in pose()) {
            prop_assert!(close(&a.compose(&b).compose(&c), &a.compose(&b.compose(&c))));
        }

        #[test]
        fn inverse_and_identity(a in pose()) {
            prop_assert!(close(&a.compose(&a.inverse()), &Pose::IDENTITY));
            prop_assert!(close(&a.inverse().compose(&a), &Pose::IDENTITY));
            prop_assert!(close(&a.compose(&Pose::IDENTITY), &a.wrapped()));
            prop_assert!(close(&Pose::IDENTITY.compose(&a), &a.wrapped()));
        }

        #[test]
        fn matches_matrix_product(a in pose(), b in pose()) {
            let m = a.to_matrix() * b.to_matrix();
            let p = a.compose(&b);
            let q = p.to_matrix();
            prop_assert!((m - q).abs().max() < 1e-9);
        }

        #[test]
        fn frame_matches_pose(a in pose(), b in pose()) {
            let f = Frame::from_pose(&a).compose(&Frame::from_pose(&b)).pose();
            prop_assert!(close(&f, &a.compose(&b)));
        }
    }
}
