//! Rejoining the path after the end-effector was held off it (beyond the paper).
//!
//! When the plant's brakes held the cable lengths, or a controller starts into a running
//! plant, the end-effector is wherever it stopped while the path has moved on (0.25 m/s on the
//! paper's circle). Stepping the reference back onto the path leaves the controller an error
//! of that whole distance, which the paper's sliding surface lets decay only at its slope `c`
//! (`c_y = 0.74 /s`: a 1.35 s time constant, so 4 s and more back under 5 mm). A machine
//! tool's controller does what this module does instead: it plans a way back.
//!
//! From the rejoin time `t0`, the reference is the path plus an offset that starts at the
//! measured state's difference from the path (position and velocity) and fades to zero over
//! `T` seconds along quintic Hermite blends, so the reference is continuous in position,
//! velocity and acceleration at both ends:
//!
//! `offset(t) = dp * h0(s) + dv * T * h1(s)`, `s = (t - t0) / T`, with
//! `h0(s) = 1 - 10 s^3 + 15 s^4 - 6 s^5` and `h1(s) = s - 6 s^3 + 8 s^4 - 3 s^5`.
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
    /// Measured velocity minus the path's, at the start.
    rate_m_s: Vec3,
}

impl Rejoin {
    /// A way from the state (`position_m`, `velocity_m_s`) measured at `start_s` back to
    /// `path` (the path's waypoint at `start_s`) within `duration_s`; `None` for a duration
    /// that is not positive and finite (no blend: the reference steps back onto the path).
    pub fn new(start_s: f64, duration_s: f64, path: &Waypoint, position_m: &Vec3, velocity_m_s: &Vec3) -> Option<Self> {
        (duration_s > 0.0 && duration_s.is_finite()).then(|| Self {
            start_s,
            duration_s,
            offset_m: position_m - path.position_m,
            rate_m_s: velocity_m_s - path.velocity_m_s,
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
        let (s4, s5) = (s3 * s, s3 * s2);
        let h0 = 1.0 - 10.0 * s3 + 15.0 * s4 - 6.0 * s5;
        let h0d = -30.0 * s2 + 60.0 * s3 - 30.0 * s4;
        let h0dd = -60.0 * s + 180.0 * s2 - 120.0 * s3;
        let h1 = s - 6.0 * s3 + 8.0 * s4 - 3.0 * s5;
        let h1d = 1.0 - 18.0 * s2 + 32.0 * s3 - 15.0 * s4;
        let h1dd = -36.0 * s + 96.0 * s2 - 60.0 * s3;
        Waypoint {
            position_m: path.position_m + self.offset_m * h0 + self.rate_m_s * (big_t * h1),
            velocity_m_s: path.velocity_m_s + self.offset_m * (h0d / big_t) + self.rate_m_s * h1d,
            acceleration_m_s2: path.acceleration_m_s2
                + self.offset_m * (h0dd / (big_t * big_t))
                + self.rate_m_s * (h1dd / big_t),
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
    fn the_reference_starts_at_the_measured_state_and_ends_on_the_path() {
        let p = Vec3::new(2.1, 2.4, 1.49);
        let v = Vec3::new(0.0, 0.02, 0.0);
        let r = Rejoin::new(3.0, 1.0, &path(), &p, &v).expect("a positive duration");
        let at_start = r.reference(3.0, &path());
        assert!((at_start.position_m - p).norm() < 1e-12);
        assert!((at_start.velocity_m_s - v).norm() < 1e-12);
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
        let r = Rejoin::new(0.0, 0.8, &still, &Vec3::new(2.2, 2.3, 1.4), &Vec3::new(0.1, -0.2, 0.05))
            .expect("a positive duration");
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
            assert!(
                Rejoin::new(0.0, d, &path(), &Vec3::zeros(), &Vec3::zeros()).is_none(),
                "{d}"
            );
        }
    }
}
