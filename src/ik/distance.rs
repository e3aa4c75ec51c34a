//! The error of an end frame for a target: `d = sqrt(|Δp|² + (ℓ·Δθ)²)` ([docs/ik.md](../../docs/ik.md)).

use crate::manipulator::Chain;
use crate::se2::{Frame, Pose, wrap_angle};
use std::f64::consts::PI;

/// The signed angle difference `θ_a − θ_b` wrapped to `(−π, π]`.
pub fn angle_difference(a: f64, b: f64) -> f64 {
    let d = wrap_angle(a - b);
    // wrap_angle gives [−π, π); the distance only needs |Δθ|, which is the same at ±π.
    if d == -PI { PI } else { d }
}

/// The three error figures of a reached frame `g` for a target `t`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Errors {
    /// `|p_g − p_t|`.
    pub position: f64,
    /// `|Δθ|`, `Δθ = θ_g − θ_t` wrapped to `(−π, π]` (0 for a position-only target).
    pub angle: f64,
    /// `d = sqrt(position² + (ℓ·angle)²)`.
    pub distance: f64,
}

/// The errors of `reached` for `target` with angle weight `ℓ` (length per radian); a
/// position-only target leaves the angle free (`angle = 0`, `d = position`).
pub fn errors(reached: &Pose, target: &Pose, angle_weight: f64, position_only: bool) -> Errors {
    let position = (reached.x - target.x).hypot(reached.y - target.y);
    if position_only {
        return Errors { position, angle: 0.0, distance: position };
    }
    let angle = angle_difference(reached.theta, target.theta).abs();
    Errors { position, angle, distance: position.hypot(angle_weight * angle) }
}

/// The default angle weight of a chain: the mean reach of its modules, the mean over modules
/// of the mean over states of `|t_s|` (the length of a state's translation). A module of
/// reach `r` that turns by `Δθ` moves what it carries by about `r·Δθ`, so one radian is worth
/// about one module's reach — sensible for mixed chains too (a chain of only pure rotations
/// falls back to 1).
pub fn default_angle_weight(chain: &Chain) -> f64 {
    if chain.is_empty() {
        return 1.0;
    }
    let mean = chain
        .modules
        .iter()
        .map(|m| m.states.iter().map(|s| s.x.hypot(s.y)).sum::<f64>() / m.len() as f64)
        .sum::<f64>()
        / chain.len() as f64;
    if mean > 0.0 && mean.is_finite() { mean } else { 1.0 }
}

/// The end frame of `states` (one index per module, base first).
///
/// # Panics
/// When `states` has the wrong length or an index is out of range (callers validate).
pub fn end_frame(chain: &Chain, states: &[usize]) -> Pose {
    assert_eq!(states.len(), chain.len(), "expected one state per module");
    let mut f = Frame::IDENTITY;
    for (m, &s) in chain.modules.iter().zip(states) {
        f = f.compose(&Frame::from_pose(&m.states[s]));
    }
    f.pose()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::manipulator::{Module, linspace};
    use proptest::prelude::*;

    #[test]
    fn wrap_is_symmetric_at_pi() {
        assert_eq!(angle_difference(PI, -PI), 0.0);
        // −π wraps to +π: the interval is (−π, π].
        assert_eq!(angle_difference(0.0, PI), PI);
        assert_eq!(angle_difference(-PI, 0.0), PI);
        assert!((angle_difference(3.0, -3.0) - (6.0 - 2.0 * PI)).abs() < 1e-12);
        let e = errors(&Pose::new(0.0, 0.0, -PI), &Pose::new(3.0, 4.0, 0.0), 0.5, false);
        assert!((e.position - 5.0).abs() < 1e-12 && (e.angle - PI).abs() < 1e-12);
        assert!((e.distance - (25.0 + 0.25 * PI * PI).sqrt()).abs() < 1e-12);
        assert_eq!(errors(&Pose::new(0.0, 0.0, 2.0), &Pose::new(3.0, 4.0, 0.0), 9.0, true).distance, 5.0);
    }

    #[test]
    fn default_weight_is_mean_reach() {
        let r = Module::revolute("r", 0.3, &linspace(3, -1.0, 1.0)).unwrap();
        let p = Module::prismatic("p", &[0.1, 0.3]).unwrap();
        let c = Chain::new(vec![std::sync::Arc::new(r), std::sync::Arc::new(p)]);
        assert!((default_angle_weight(&c) - (0.3 + 0.2) / 2.0).abs() < 1e-12);
        // Pure rotations (mean reach 0) and an empty chain fall back to 1.
        let turn = Module::revolute("turn", 0.0, &linspace(4, -1.0, 1.0)).unwrap();
        assert_eq!(default_angle_weight(&Chain::repeat(turn, 3)), 1.0);
        assert_eq!(default_angle_weight(&Chain::new(vec![])), 1.0);
    }

    proptest! {
        // d is left-invariant: d(a·b, t) = d(b, a⁻¹·t) — what makes meet in the middle exact.
        #[test]
        fn left_invariance(ax in -2.0..2.0f64, ay in -2.0..2.0f64, at in -7.0..7.0f64,
                           bx in -2.0..2.0f64, by in -2.0..2.0f64, bt in -7.0..7.0f64,
                           tx in -2.0..2.0f64, ty in -2.0..2.0f64, tt in -7.0..7.0f64, l in 0.0..2.0f64) {
            let (a, b, t) = (Pose::new(ax, ay, at), Pose::new(bx, by, bt), Pose::new(tx, ty, tt));
            let d1 = errors(&a.compose(&b), &t, l, false).distance;
            let d2 = errors(&b, &a.inverse().compose(&t), l, false).distance;
            prop_assert!((d1 - d2).abs() < 1e-9);
        }
    }
}
