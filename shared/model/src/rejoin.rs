//! Rejoining the path after the end-effector was held off it (beyond the paper).
//!
//! When the plant's brakes held the cable lengths, or a controller starts into a running
//! plant, the end-effector is wherever it stopped while the path has moved on (0.25 m/s on the
//! paper's circle). Stepping the reference back onto the path leaves the controller an error
//! of that whole distance, which the paper's sliding surface lets decay only at its slope `c`
//! (`c_y = 0.74 /s`: a 1.35 s time constant, so 2-4 s and more back under 5 mm). A machine
//! tool's controller does what this module does instead: it plans a way back.
//!
//! From the rejoin time `t0`, the reference is the path plus an offset that starts at the
//! measured position's difference from the path and fades to zero over `T` seconds along a
//! quintic blend, so the offset's position, velocity and acceleration are continuous at both
//! ends:
//!
//! `offset(t) = dp * h(s)`, `s = (t - t0) / T`, `h(s) = 1 - 10 s^3 + 15 s^4 - 6 s^5`.
//!
//! The reference moves with the path from the start; the difference between the path's
//! velocity and the end-effector's is left to the controller, as at the paper's own start
//! from rest. (Blending it in as well makes the reference lag the path further: measured
//! offline after a 0.1 s brake, the largest error doubles from 35 to 70 mm.)
//!
//! Once `t >= t0 + T` the reference is the path itself. The offline episode never rejoins (it
//! starts on the path), so the paper's experiment is unchanged.

use crate::Vec3;
use crate::trajectory::Waypoint;

/// A way back to the path, started at `start_s`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rejoin {
    start_s: f64,
    duration_s: f64,
    /// Measured position minus the path's, at the start.
    offset_m: Vec3,
}

impl Rejoin {
    /// A way from `position_m`, measured at `start_s`, back to `path` (the path's waypoint at
    /// `start_s`) within `duration_s`; `None` for a duration that is not positive and finite
    /// (no blend: the reference steps back onto the path).
    pub fn new(start_s: f64, duration_s: f64, path: &Waypoint, position_m: &Vec3) -> Option<Self> {
        (duration_s > 0.0 && duration_s.is_finite()).then(|| Self {
            start_s,
            duration_s,
            offset_m: position_m - path.position_m,
        })
    }

    /// When the reference is the path again.
    pub fn end_s(&self) -> f64 {
        self.start_s + self.duration_s
    }

    /// The reference at `t_s`, given the path's waypoint there.
    #[inline(always)]
    pub fn reference(&self, t_s: f64, path: &Waypoint) -> Waypoint {
        let big_t = self.duration_s;
        let s = ((t_s - self.start_s) / big_t).clamp(0.0, 1.0);
        let (s2, s3) = (s * s, s * s * s);
        let h = 1.0 - 10.0 * s3 + 15.0 * s3 * s - 6.0 * s3 * s2;
        let hd = -30.0 * s2 + 60.0 * s3 - 30.0 * s3 * s;
        let hdd = -60.0 * s + 180.0 * s2 - 120.0 * s3;
        Waypoint {
            position_m: path.position_m + self.offset_m * h,
            velocity_m_s: path.velocity_m_s + self.offset_m * (hd / big_t),
            acceleration_m_s2: path.acceleration_m_s2 + self.offset_m * (hdd / (big_t * big_t)),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn path() -> Waypoint {
        Waypoint {
            position_m: Vec3::new(2.0, 2.5, 1.5),
            velocity_m_s: Vec3::new(-0.25, 0.0, 0.0),
            acceleration_m_s2: Vec3::new(0.0, -0.08, 0.0),
        }
    }

    #[test]
    fn the_reference_starts_at_the_measured_position_moving_with_the_path_and_ends_on_it() {
        let p = Vec3::new(2.1, 2.4, 1.49);
        let r = Rejoin::new(3.0, 1.0, &path(), &p).expect("a positive duration");
        let at_start = r.reference(3.0, &path());
        assert!((at_start.position_m - p).norm() < 1e-12);
        assert!((at_start.velocity_m_s - path().velocity_m_s).norm() < 1e-12);
        assert!((at_start.acceleration_m_s2 - path().acceleration_m_s2).norm() < 1e-12);
        for t in [4.0, 4.5, 100.0] {
            let w = r.reference(t, &path());
            assert!((w.position_m - path().position_m).norm() < 1e-12, "t = {t}");
            assert!((w.velocity_m_s - path().velocity_m_s).norm() < 1e-12, "t = {t}");
            assert!(
                (w.acceleration_m_s2 - path().acceleration_m_s2).norm() < 1e-12,
                "t = {t}"
            );
        }
        assert_eq!(r.end_s(), 4.0);
    }

    #[test]
    fn the_blend_velocity_and_acceleration_are_the_derivatives_of_its_position() {
        // A constant path isolates the offset, whose derivatives are checked numerically.
        let still = Waypoint {
            velocity_m_s: Vec3::zeros(),
            acceleration_m_s2: Vec3::zeros(),
            ..path()
        };
        let r = Rejoin::new(0.0, 0.8, &still, &Vec3::new(2.2, 2.3, 1.4)).expect("a positive duration");
        let h = 1e-6;
        for t in [0.05, 0.2, 0.4, 0.63, 0.79] {
            let (a, b, c) = (
                r.reference(t - h, &still),
                r.reference(t, &still),
                r.reference(t + h, &still),
            );
            let v = (c.position_m - a.position_m) / (2.0 * h);
            let acc = (c.velocity_m_s - a.velocity_m_s) / (2.0 * h);
            assert!((v - b.velocity_m_s).norm() < 1e-6, "velocity at t = {t}");
            assert!((acc - b.acceleration_m_s2).norm() < 1e-5, "acceleration at t = {t}");
        }
    }

    #[test]
    fn no_positive_duration_means_no_blend() {
        for d in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            assert!(Rejoin::new(0.0, d, &path(), &Vec3::zeros()).is_none(), "{d}");
        }
    }
}
