//! Cable tensions from a desired task-space force (paper eq 27).
//!
//! The cable force on the end-effector is `-J^T T` (design notes: a cable pulls towards its
//! anchor). The paper's method is the minimum-norm solution `T = pinv(-J^T) f
//! = -J (J^T J)^-1 f`, which reproduces `f` exactly but may ask a cable to push (a negative
//! tension); such steps are counted, since no real winch can follow them. Newtons.

use crate::kinematics::Jacobian;
use crate::{Vec3, Vec4};

/// How the controller turns a desired force into tensions.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum TensionMethod {
    /// The paper's pseudo-inverse of `-J^T`: exact force, tensions may be negative.
    #[default]
    PseudoInverse,
}

/// Tensions for one step, and whether any came out negative.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tensions {
    pub tensions_n: Vec4,
    pub any_negative: bool,
}

/// `T = pinv(-J^T) f`, or `None` when `J` has lost rank (the end-effector in the anchor plane).
#[inline(always)]
pub fn pseudo_inverse(j: &Jacobian, force_n: &Vec3) -> Option<Tensions> {
    let w = solve_normal_equations(j, force_n)?;
    let tensions_n = -(j * w);
    let any_negative = tensions_n.iter().any(|&t| t < 0.0);
    Some(Tensions {
        tensions_n,
        any_negative,
    })
}

/// `(J^T J)^-1 f` by the adjugate of the symmetric 3x3 `J^T J` (a general factorisation was a
/// tenth of an episode's time), or `None` when `J^T J` is singular relative to its size.
#[inline(always)]
fn solve_normal_equations(j: &Jacobian, f: &Vec3) -> Option<Vec3> {
    let m = j.transpose() * j;
    let (a, b, c, d, e, g) = (m[(0, 0)], m[(0, 1)], m[(0, 2)], m[(1, 1)], m[(1, 2)], m[(2, 2)]);
    let (ca, cb, cc) = (d * g - e * e, c * e - b * g, b * e - c * d);
    let (cd, ce, cf) = (a * g - c * c, b * c - a * e, a * d - b * b);
    let det = a * ca + b * cb + c * cc;
    let scale = (a + d + g) / 3.0;
    // A NaN determinant fails the test too.
    if det.is_nan() || det.abs() <= 1e-12 * scale * scale * scale {
        return None;
    }
    let inv = 1.0 / det;
    Some(Vec3::new(
        (ca * f.x + cb * f.y + cc * f.z) * inv,
        (cb * f.x + cd * f.y + ce * f.z) * inv,
        (cc * f.x + ce * f.y + cf * f.z) * inv,
    ))
}

/// The force that tensions `T` apply to the end-effector: `-J^T T`, newtons.
#[inline(always)]
pub fn cable_force(j: &Jacobian, tensions_n: &Vec4) -> Vec3 {
    -(j.transpose() * tensions_n)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kinematics::Frame;
    use proptest::prelude::*;

    proptest! {
        #[test]
        fn pseudo_inverse_tensions_reproduce_the_requested_force(
            x in 0.2..3.8f64, y in 0.2..3.8f64, z in 0.2..2.7f64,
            fx in -100.0..100.0f64, fy in -100.0..100.0f64, fz in -100.0..200.0f64,
        ) {
            let j = Frame::paper().jacobian(&Vec3::new(x, y, z)).expect("inside");
            let f = Vec3::new(fx, fy, fz);
            let t = pseudo_inverse(&j, &f).expect("full rank inside the workspace");
            let back = cable_force(&j, &t.tensions_n);
            prop_assert!((back - f).norm() < 1e-9, "-J^T T = {back:?}, f = {f:?}");
            prop_assert_eq!(t.any_negative, t.tensions_n.iter().any(|&v| v < 0.0));
        }
    }

    #[test]
    fn holding_the_weight_at_the_centre_needs_four_equal_positive_tensions() {
        let j = Frame::paper().jacobian(&Vec3::new(2.0, 2.0, 1.5)).expect("inside");
        let t = pseudo_inverse(&j, &Vec3::new(0.0, 0.0, 5.0 * 9.81)).expect("full rank");
        assert!(!t.any_negative);
        for i in 1..4 {
            assert!((t.tensions_n[i] - t.tensions_n[0]).abs() < 1e-9);
        }
        assert!(t.tensions_n[0] > 0.0);
    }

    #[test]
    fn a_sideways_push_at_the_centre_asks_some_cable_to_push() {
        let j = Frame::paper().jacobian(&Vec3::new(2.0, 2.0, 1.5)).expect("inside");
        let t = pseudo_inverse(&j, &Vec3::new(50.0, 0.0, 0.0)).expect("full rank");
        assert!(t.any_negative);
    }

    #[test]
    fn the_anchor_plane_has_no_pseudo_inverse() {
        let j = Frame::paper()
            .jacobian(&Vec3::new(2.0, 2.0, 3.0))
            .expect("not on an anchor");
        assert!(pseudo_inverse(&j, &Vec3::new(0.0, 0.0, 1.0)).is_none());
    }
}
