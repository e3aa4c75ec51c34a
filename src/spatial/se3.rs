//! The rigid-motion group SE(3) ([docs/se3.md](../../docs/se3.md), "The group").
//!
//! An element `g = (p, R)` acts as `x ↦ R x + p`; the product is `g1·g2 = (p1 + R1 p2, R1 R2)`.
//! Rotations are stored as row-major 3×3 arrays: the hot loops need the nine entries and the
//! translation as plain `f64`s (they are binned, not only applied). nalgebra converts
//! quaternions and axis–angle pairs ([`Pose3::from_quaternion`], [`rotation_about`]) and checks
//! the products in the tests.

use nalgebra::{Matrix3, Unit, UnitQuaternion, Vector3};

/// A rotation matrix, row-major: `r[i][j]` is row `i`, column `j`.
pub type Mat3 = [[f64; 3]; 3];

/// The identity rotation.
pub const I3: Mat3 = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];

/// `a · b` of two 3×3 matrices.
#[inline(always)]
pub fn mat_mul(a: &Mat3, b: &Mat3) -> Mat3 {
    let mut m = [[0.0; 3]; 3];
    for (i, row) in m.iter_mut().enumerate() {
        for (j, v) in row.iter_mut().enumerate() {
            *v = a[i][0] * b[0][j] + a[i][1] * b[1][j] + a[i][2] * b[2][j];
        }
    }
    m
}

/// `a · v`.
#[inline(always)]
pub fn mat_vec(a: &Mat3, v: &[f64; 3]) -> [f64; 3] {
    [
        a[0][0] * v[0] + a[0][1] * v[1] + a[0][2] * v[2],
        a[1][0] * v[0] + a[1][1] * v[1] + a[1][2] * v[2],
        a[2][0] * v[0] + a[2][1] * v[1] + a[2][2] * v[2],
    ]
}

/// The transpose (the inverse of a rotation).
pub fn transpose(a: &Mat3) -> Mat3 {
    [[a[0][0], a[1][0], a[2][0]], [a[0][1], a[1][1], a[2][1]], [a[0][2], a[1][2], a[2][2]]]
}

/// Rotation by `t` radians about the x axis.
pub fn rot_x(t: f64) -> Mat3 {
    let (s, c) = t.sin_cos();
    [[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]]
}

/// Rotation by `t` radians about the y axis.
pub fn rot_y(t: f64) -> Mat3 {
    let (s, c) = t.sin_cos();
    [[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]]
}

/// Rotation by `t` radians about the z axis.
pub fn rot_z(t: f64) -> Mat3 {
    let (s, c) = t.sin_cos();
    [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]
}

fn from_na(m: &Matrix3<f64>) -> Mat3 {
    [[m[(0, 0)], m[(0, 1)], m[(0, 2)]], [m[(1, 0)], m[(1, 1)], m[(1, 2)]], [m[(2, 0)], m[(2, 1)], m[(2, 2)]]]
}

/// Rotation by `phi` radians about the axis `axis` (any non-zero vector; it is normalised).
/// Returns `None` for a zero or non-finite axis.
pub fn rotation_about(axis: [f64; 3], phi: f64) -> Option<Mat3> {
    let a = Vector3::from(axis);
    let n = a.norm();
    if !(n.is_finite() && n > 0.0) {
        return None;
    }
    let q = UnitQuaternion::from_axis_angle(&Unit::new_normalize(a), phi);
    Some(from_na(q.to_rotation_matrix().matrix()))
}

/// An element of SE(3): translation `p` and rotation `r`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose3 {
    /// Translation.
    pub p: [f64; 3],
    /// Rotation, row-major.
    pub r: Mat3,
}

impl Pose3 {
    /// The identity element.
    pub const IDENTITY: Pose3 = Pose3 { p: [0.0; 3], r: I3 };

    /// A pose from translation and rotation.
    pub const fn new(p: [f64; 3], r: Mat3) -> Pose3 {
        Pose3 { p, r }
    }

    /// The planar element `(x, y, θ)` placed in space: `p = (x, y, 0)`, `R = Rz(θ)`.
    pub fn from_planar(x: f64, y: f64, theta: f64) -> Pose3 {
        Pose3 { p: [x, y, 0.0], r: rot_z(theta) }
    }

    /// The pose with translation `p` and the rotation of the unit quaternion `(w, x, y, z)`
    /// (scalar first; the caller checks the norm, see [`crate::spatial::module::SpatialModule::table3`]).
    pub fn from_quaternion(p: [f64; 3], q: [f64; 4]) -> Pose3 {
        let q = UnitQuaternion::new_unchecked(nalgebra::Quaternion::new(q[0], q[1], q[2], q[3]));
        Pose3 { p, r: from_na(q.to_rotation_matrix().matrix()) }
    }

    /// The group product `self · other`.
    #[inline(always)]
    pub fn compose(&self, other: &Pose3) -> Pose3 {
        let q = mat_vec(&self.r, &other.p);
        Pose3 { p: [self.p[0] + q[0], self.p[1] + q[1], self.p[2] + q[2]], r: mat_mul(&self.r, &other.r) }
    }

    /// The group inverse `(−Rᵀ p, Rᵀ)`.
    pub fn inverse(&self) -> Pose3 {
        let rt = transpose(&self.r);
        let q = mat_vec(&rt, &self.p);
        Pose3 { p: [-q[0], -q[1], -q[2]], r: rt }
    }

    /// The homogeneous 4×4 matrix.
    pub fn to_matrix(&self) -> nalgebra::Matrix4<f64> {
        let mut m = nalgebra::Matrix4::identity();
        for i in 0..3 {
            for j in 0..3 {
                m[(i, j)] = self.r[i][j];
            }
            m[(i, 3)] = self.p[i];
        }
        m
    }

    /// Largest absolute difference of the entries of the two 4×4 matrices.
    pub fn distance(&self, other: &Pose3) -> f64 {
        (self.to_matrix() - other.to_matrix()).abs().max()
    }

    /// True when every entry is finite.
    pub fn is_finite(&self) -> bool {
        self.p.iter().chain(self.r.iter().flatten()).all(|v| v.is_finite())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use std::f64::consts::PI;

    fn pose() -> impl Strategy<Value = Pose3> {
        (prop::array::uniform3(-5.0..5.0f64), prop::array::uniform3(-1.0..1.0f64), -7.0..7.0f64)
            .prop_filter_map("non-zero axis", |(p, a, phi)| rotation_about(a, phi).map(|r| Pose3::new(p, r)))
    }

    #[test]
    fn fixed_cases() {
        // Quarter turn about z then one step along x: lands at (0, 1, 0).
        let a = Pose3::new([0.0; 3], rot_z(PI / 2.0));
        let b = Pose3::new([1.0, 0.0, 0.0], I3);
        assert!(a.compose(&b).distance(&Pose3::new([0.0, 1.0, 0.0], rot_z(PI / 2.0))) < 1e-15);
        assert!(rotation_about([0.0; 3], 1.0).is_none());
        let r = rotation_about([0.0, 0.0, 2.0], 0.3).unwrap();
        assert!(Pose3::new([0.0; 3], r).distance(&Pose3::new([0.0; 3], rot_z(0.3))) < 1e-15);
        let r = rotation_about([0.0, 5.0, 0.0], 0.3).unwrap();
        assert!(Pose3::new([0.0; 3], r).distance(&Pose3::new([0.0; 3], rot_y(0.3))) < 1e-15);
        let r = rotation_about([1.0, 0.0, 0.0], 0.3).unwrap();
        assert!(Pose3::new([0.0; 3], r).distance(&Pose3::new([0.0; 3], rot_x(0.3))) < 1e-15);
        // Quaternion of a half turn about x: (0, 1, 0, 0).
        let q = Pose3::from_quaternion([0.0; 3], [0.0, 1.0, 0.0, 0.0]);
        assert!(q.distance(&Pose3::new([0.0; 3], rot_x(PI))) < 1e-15);
    }

    proptest! {
        #[test]
        fn associativity(a in pose(), b in pose(), c in pose()) {
            prop_assert!(a.compose(&b).compose(&c).distance(&a.compose(&b.compose(&c))) < 1e-12);
        }

        #[test]
        fn inverse_and_identity(a in pose()) {
            prop_assert!(a.compose(&a.inverse()).distance(&Pose3::IDENTITY) < 1e-12);
            prop_assert!(a.inverse().compose(&a).distance(&Pose3::IDENTITY) < 1e-12);
            prop_assert!(a.compose(&Pose3::IDENTITY).distance(&a) < 1e-15);
            prop_assert!(Pose3::IDENTITY.compose(&a).distance(&a) < 1e-15);
        }

        #[test]
        fn matches_matrix_product(a in pose(), b in pose()) {
            let m = a.to_matrix() * b.to_matrix();
            prop_assert!((m - a.compose(&b).to_matrix()).abs().max() < 1e-12);
        }

        #[test]
        fn planar_embedding_is_a_homomorphism(x in -3.0..3.0f64, y in -3.0..3.0f64, t in -4.0..4.0f64,
                                             u in -3.0..3.0f64, v in -3.0..3.0f64, s in -4.0..4.0f64) {
            let a = crate::se2::Pose::new(x, y, t);
            let b = crate::se2::Pose::new(u, v, s);
            let ab = a.compose(&b);
            let e = Pose3::from_planar(x, y, t).compose(&Pose3::from_planar(u, v, s));
            prop_assert!(e.distance(&Pose3::from_planar(ab.x, ab.y, ab.theta)) < 1e-12);
        }

        #[test]
        fn quaternion_matches_nalgebra(w in -1.0..1.0f64, x in -1.0..1.0f64, y in -1.0..1.0f64, z in -1.0..1.0f64) {
            let n = (w * w + x * x + y * y + z * z).sqrt();
            prop_assume!(n > 1e-3);
            let q = [w / n, x / n, y / n, z / n];
            let r = Pose3::from_quaternion([0.0; 3], q).r;
            // Rotation matrix of a unit quaternion, written out.
            let (w, x, y, z) = (q[0], q[1], q[2], q[3]);
            let e = [
                [1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - w * z), 2.0 * (x * z + w * y)],
                [2.0 * (x * y + w * z), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - w * x)],
                [2.0 * (x * z - w * y), 2.0 * (y * z + w * x), 1.0 - 2.0 * (x * x + y * y)],
            ];
            for i in 0..3 { for j in 0..3 { prop_assert!((r[i][j] - e[i][j]).abs() < 1e-12); } }
        }
    }
}
