//! Desired paths for the end-effector, each with analytic velocity and acceleration.
//!
//! The paper's circle (section 7): `x = 0.8 cos(0.1 pi t) + 1.8`, `y = 0.8 sin(0.1 pi t) + 2`,
//! `z = 1.5`; a smooth point-to-point move (quintic, zero velocity and acceleration at both
//! ends); and a helix (the circle rising at constant speed). Metres and seconds.

use crate::Vec3;
use std::f64::consts::PI;

/// Position, velocity and acceleration of the desired path at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Waypoint {
    pub position_m: Vec3,
    pub velocity_m_s: Vec3,
    pub acceleration_m_s2: Vec3,
}

/// A desired path.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Trajectory {
    /// A horizontal circle, counter-clockwise seen from above, starting at `centre + (r, 0, 0)`.
    Circle {
        centre_m: Vec3,
        radius_m: f64,
        period_s: f64,
    },
    /// A quintic move from `from_m` to `to_m` over `duration_s`, then holding `to_m`.
    PointToPoint { from_m: Vec3, to_m: Vec3, duration_s: f64 },
    /// The circle whose height rises by `rise_m_s` every second.
    Helix {
        centre_m: Vec3,
        radius_m: f64,
        period_s: f64,
        rise_m_s: f64,
    },
}

/// A trajectory as it is followed: its shape, entered from rest through a smooth ease-in. Over
/// the first `ease_in_s` seconds the path speed ramps from 0 to the shape's own with a quintic
/// blend (zero acceleration at both ends), so the reference starts at rest where the shape
/// starts with a velocity step; from then on it is the shape delayed by `ease_in_s / 2`.
/// `ease_in_s = 0` is the shape itself (the paper's start).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Path {
    pub shape: Trajectory,
    pub ease_in_s: f64,
}

impl From<Trajectory> for Path {
    fn from(shape: Trajectory) -> Self {
        Path { shape, ease_in_s: 0.0 }
    }
}

impl Path {
    /// The paper's circle, entered with its velocity step.
    pub fn paper() -> Self {
        Trajectory::paper().into()
    }

    /// The desired position, velocity and acceleration at time `t_s`.
    #[inline(always)]
    pub fn at(&self, t_s: f64) -> Waypoint {
        if self.ease_in_s <= 0.0 {
            return self.shape.at(t_s);
        }
        let (tau, rate, rate_dot) = ease(t_s, self.ease_in_s);
        let w = self.shape.at(tau);
        Waypoint {
            position_m: w.position_m,
            velocity_m_s: w.velocity_m_s * rate,
            acceleration_m_s2: w.acceleration_m_s2 * (rate * rate) + w.velocity_m_s * rate_dot,
        }
    }
}

/// The eased time `tau(t)` of a ramp over `ease_s`, its rate and the rate's derivative: the
/// rate is the quintic blend `10 s^3 - 15 s^4 + 6 s^5` of `s = t / ease_s`, and `tau` its
/// integral.
#[inline]
fn ease(t_s: f64, ease_s: f64) -> (f64, f64, f64) {
    if t_s <= 0.0 {
        return (0.0, 0.0, 0.0);
    }
    if t_s >= ease_s {
        return (t_s - 0.5 * ease_s, 1.0, 0.0);
    }
    let s = t_s / ease_s;
    let (s2, s3) = (s * s, s * s * s);
    let rate = s3 * (10.0 - 15.0 * s + 6.0 * s2);
    let tau = ease_s * s2 * s2 * (2.5 - 3.0 * s + s2);
    let rate_dot = 30.0 * s2 * (1.0 - 2.0 * s + s2) / ease_s;
    (tau, rate, rate_dot)
}

impl Trajectory {
    /// The paper's circle: centre (1.8, 2, 1.5) m, radius 0.8 m, one turn in 20 s.
    pub fn paper() -> Self {
        Trajectory::Circle {
            centre_m: Vec3::new(1.8, 2.0, 1.5),
            radius_m: 0.8,
            period_s: 20.0,
        }
    }

    /// The desired position, velocity and acceleration at time `t_s`.
    #[inline(always)]
    pub fn at(&self, t_s: f64) -> Waypoint {
        match *self {
            Trajectory::Circle {
                centre_m,
                radius_m,
                period_s,
            } => circle(centre_m, radius_m, period_s, 0.0, t_s),
            Trajectory::Helix {
                centre_m,
                radius_m,
                period_s,
                rise_m_s,
            } => circle(centre_m, radius_m, period_s, rise_m_s, t_s),
            Trajectory::PointToPoint {
                from_m,
                to_m,
                duration_s,
            } => {
                let s = (t_s / duration_s).clamp(0.0, 1.0);
                // Quintic blend 10 s^3 - 15 s^4 + 6 s^5: zero velocity and acceleration at both ends.
                let (b, db, ddb) = if t_s <= 0.0 || t_s >= duration_s {
                    (s, 0.0, 0.0)
                } else {
                    let s2 = s * s;
                    let s3 = s2 * s;
                    (
                        s3 * (10.0 - 15.0 * s + 6.0 * s2),
                        30.0 * s2 * (1.0 - s) * (1.0 - s) / duration_s,
                        60.0 * s * (1.0 - s) * (1.0 - 2.0 * s) / (duration_s * duration_s),
                    )
                };
                let d = to_m - from_m;
                Waypoint {
                    position_m: from_m + d * b,
                    velocity_m_s: d * db,
                    acceleration_m_s2: d * ddb,
                }
            }
        }
    }
}

#[inline(always)]
fn circle(centre: Vec3, r: f64, period_s: f64, rise_m_s: f64, t: f64) -> Waypoint {
    let w = 2.0 * PI / period_s;
    let (s, c) = (w * t).sin_cos();
    Waypoint {
        position_m: centre + Vec3::new(r * c, r * s, rise_m_s * t),
        velocity_m_s: Vec3::new(-r * w * s, r * w * c, rise_m_s),
        acceleration_m_s2: Vec3::new(-r * w * w * c, -r * w * w * s, 0.0),
    }
}

impl Default for Trajectory {
    fn default() -> Self {
        Self::paper()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn all() -> [Trajectory; 3] {
        [
            Trajectory::paper(),
            Trajectory::PointToPoint {
                from_m: Vec3::new(2.6, 2.0, 1.5),
                to_m: Vec3::new(1.5, 2.5, 1.0),
                duration_s: 4.0,
            },
            Trajectory::Helix {
                centre_m: Vec3::new(2.0, 2.0, 1.0),
                radius_m: 0.5,
                period_s: 10.0,
                rise_m_s: 0.05,
            },
        ]
    }

    #[test]
    fn an_eased_path_starts_at_rest_and_joins_the_shape_delayed_by_half_the_ease() {
        let path = Path {
            shape: Trajectory::paper(),
            ease_in_s: 2.0,
        };
        let start = path.at(0.0);
        assert_eq!(start.position_m, Trajectory::paper().at(0.0).position_m);
        assert_eq!(start.velocity_m_s, Vec3::zeros());
        assert_eq!(start.acceleration_m_s2.norm(), 0.0);
        for t in [2.0, 3.5, 10.0] {
            let (a, b) = (path.at(t), Trajectory::paper().at(t - 1.0));
            assert!((a.position_m - b.position_m).norm() < 1e-12 && (a.velocity_m_s - b.velocity_m_s).norm() < 1e-12);
        }
        // The velocity and acceleration are the derivatives of the position (central
        // differences), through the ramp too; the speed never exceeds the shape's.
        let h = 1e-5;
        for k in 1..40 {
            let t = 0.05 * k as f64;
            let d = (path.at(t + h).position_m - path.at(t - h).position_m) / (2.0 * h);
            assert!((d - path.at(t).velocity_m_s).norm() < 1e-6, "t {t}");
            let dd = (path.at(t + h).velocity_m_s - path.at(t - h).velocity_m_s) / (2.0 * h);
            assert!((dd - path.at(t).acceleration_m_s2).norm() < 1e-5, "t {t}");
            assert!(path.at(t).velocity_m_s.norm() <= Trajectory::paper().at(t).velocity_m_s.norm() + 1e-12);
        }
        let plain: Path = Trajectory::paper().into();
        assert_eq!(plain.at(0.3), Trajectory::paper().at(0.3), "no ease: the shape itself");
    }

    #[test]
    fn the_paper_circle_starts_at_the_paper_initial_position() {
        let w = Trajectory::paper().at(0.0);
        assert!((w.position_m - Vec3::new(2.6, 2.0, 1.5)).norm() < 1e-12);
    }

    #[test]
    fn velocity_and_acceleration_match_finite_differences() {
        let h = 1e-5;
        for traj in all() {
            for &t in &[0.3, 1.7, 2.0, 3.9, 7.5] {
                let (a, b, c) = (traj.at(t - h), traj.at(t), traj.at(t + h));
                let v = (c.position_m - a.position_m) / (2.0 * h);
                let acc = (c.velocity_m_s - a.velocity_m_s) / (2.0 * h);
                assert!((v - b.velocity_m_s).norm() < 1e-6, "{traj:?} velocity at {t}");
                assert!(
                    (acc - b.acceleration_m_s2).norm() < 1e-5,
                    "{traj:?} acceleration at {t}"
                );
            }
        }
    }

    #[test]
    fn point_to_point_ends_at_rest_on_its_target() {
        let to = Vec3::new(1.5, 2.5, 1.0);
        let traj = Trajectory::PointToPoint {
            from_m: Vec3::new(2.6, 2.0, 1.5),
            to_m: to,
            duration_s: 4.0,
        };
        for t in [4.0, 10.0] {
            let w = traj.at(t);
            assert!((w.position_m - to).norm() < 1e-12);
            assert_eq!(w.velocity_m_s, Vec3::zeros());
        }
    }
}
