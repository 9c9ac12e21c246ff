//! The workspace check before a run: can cables within the configured tension bounds hold the
//! model's mass at the start, and move it along the path with the accelerations the path
//! needs? A point outside the wrench-feasible workspace has no tensions in
//! `[tension-min-n, tension-max-n]` whose force `-J^T T` equals `m (a_d + g e_z)`; a run through
//! it would saturate or slacken cables whatever the controller did. The check samples the path
//! every [`SAMPLE_S`] and names the first point outside, with the cables that cannot hold it.

use crate::scenario::Scenario;
use crate::tension::{self, cable_force};
use crate::{Vec3, Vec4};

/// The path's sampling step, seconds.
pub const SAMPLE_S: f64 = 0.005;

/// Where the path (or the start) leaves the workspace.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error(
    "{what} at t = {t_s} s, position ({:.3}, {:.3}, {:.3}) m, is outside the workspace: holding the {mass_kg} kg model there (force ({:.1}, {:.1}, {:.1}) N) needs {}; the closest tensions within [{min_n}, {max_n}] N miss it by {error_n:.2} N (see [trajectory], [initial-state], controller.model-mass-kg and controller.tension-min-n/-max-n)",
    position_m[0], position_m[1], position_m[2], force_n[0], force_n[1], force_n[2], cables
)]
pub struct OutsideWorkspace {
    /// "the start" or "the path".
    pub what: &'static str,
    pub t_s: f64,
    pub position_m: Vec3,
    pub force_n: Vec3,
    pub mass_kg: f64,
    pub min_n: f64,
    pub max_n: f64,
    pub error_n: f64,
    /// Which cables cannot hold it, said for the user.
    pub cables: String,
}

/// Checks the start and the path of `scenario` against the workspace of its controller's
/// model mass, with tensions within `[min_n, max_n]`.
pub fn check(scenario: &Scenario, min_n: f64, max_n: f64) -> Result<(), Box<OutsideWorkspace>> {
    let m = scenario.controller_mass_kg();
    let g = scenario.weight_n() / scenario.plant.mass_kg;
    let hold = |what, t_s, p: Vec3, a: Vec3| -> Result<(), Box<OutsideWorkspace>> {
        let force_n = (a + g) * m;
        let outside = |error_n: f64, cables: String| {
            Box::new(OutsideWorkspace {
                what,
                t_s,
                position_m: p,
                force_n,
                mass_kg: m,
                min_n,
                max_n,
                error_n,
                cables,
            })
        };
        let Some(j) = scenario.frame.jacobian(&p) else {
            return Err(outside(
                f64::INFINITY,
                "cables that span space (they are in the anchor plane)".into(),
            ));
        };
        match tension::feasible(&j, &force_n, min_n, max_n) {
            Some(t) if t.force_error_n <= 1e-9 => Ok(()),
            Some(t) => {
                let reach = cable_force(&j, &t.tensions_n);
                Err(outside((reach - force_n).norm(), limits(&t.tensions_n, min_n, max_n)))
            }
            None => Err(outside(f64::INFINITY, "cables that span space".into())),
        }
    };
    hold("the start", 0.0, scenario.initial.position_m, Vec3::zeros())?;
    let duration_s = scenario.steps as f64 * scenario.dt_s;
    let samples = (duration_s / SAMPLE_S).ceil() as u64;
    for k in 0..=samples {
        let t_s = (k as f64 * SAMPLE_S).min(duration_s);
        let w = scenario.trajectory.at(t_s);
        hold("the path", t_s, w.position_m, w.acceleration_m_s2)?;
    }
    Ok(())
}

/// The cables at a bound in the closest tensions, as words.
fn limits(t: &Vec4, min_n: f64, max_n: f64) -> String {
    let at = |pred: &dyn Fn(f64) -> bool| -> Vec<String> {
        (0..4).filter(|&i| pred(t[i])).map(|i| (i + 1).to_string()).collect()
    };
    let high = at(&|v| v >= max_n - 1e-6);
    let low = at(&|v| v <= min_n + 1e-6);
    let mut parts = Vec::new();
    if !high.is_empty() {
        parts.push(format!("more than {max_n} N on cable {}", high.join(", ")));
    }
    if !low.is_empty() {
        parts.push(format!(
            "less than {min_n} N on cable {} (a cable would have to push)",
            low.join(", ")
        ));
    }
    if parts.is_empty() {
        "tensions outside the bounds".into()
    } else {
        parts.join(" and ")
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::trajectory::Trajectory;

    #[test]
    fn the_papers_circle_and_start_are_inside() {
        assert_eq!(check(&Scenario::paper(), 1.0, 150.0), Ok(()));
        assert_eq!(check(&Scenario::paper().realistic(), 1.0, 150.0), Ok(()));
    }

    #[test]
    fn a_start_near_the_anchor_plane_needs_more_than_the_winches_give() {
        let mut s = Scenario::paper();
        s.initial.position_m = Vec3::new(2.0, 2.0, 2.99);
        let e = check(&s, 1.0, 150.0).expect_err("nearly flat cables cannot hold 5 kg with 150 N");
        assert_eq!(e.what, "the start");
        assert!(e.cables.contains("more than 150 N"), "{e}");
        assert!(e.to_string().contains("(2.000, 2.000, 2.990)"), "{e}");
    }

    #[test]
    fn a_start_or_path_outside_the_frame_is_named_at_its_first_point_outside() {
        let mut s = Scenario::paper();
        // A circle whose far side leaves the frame's footprint in x: cables would have to push.
        s.trajectory.shape = Trajectory::Circle {
            centre_m: Vec3::new(3.2, 2.0, 1.5),
            radius_m: 1.5,
            period_s: 20.0,
        };
        s.initial.position_m = s.trajectory.at(0.0).position_m;
        let e = check(&s, 1.0, 150.0).expect_err("outside the footprint");
        assert_eq!(e.what, "the start");
        let mut s = Scenario::paper();
        s.trajectory.shape = Trajectory::Circle {
            centre_m: Vec3::new(2.0, 2.0, 1.5),
            radius_m: 2.5,
            period_s: 20.0,
        };
        s.initial.position_m = Vec3::new(2.0, 2.0, 1.5);
        let e = check(&s, 1.0, 150.0).expect_err("the path leaves the footprint");
        assert_eq!(
            (e.what, e.t_s),
            ("the path", 0.0),
            "the circle starts at x = 4.5 m: {e}"
        );
        assert!(e.cables.contains("push"), "{e}");
        s.trajectory.shape = Trajectory::Circle {
            centre_m: Vec3::new(2.0, 2.0, 1.5),
            radius_m: 0.3,
            period_s: 0.5,
        };
        let e = check(&s, 1.0, 150.0).expect_err("a fast circle needs more than gravity can give sideways");
        assert_eq!(e.what, "the path");
        assert!(e.t_s <= 0.5, "{e}");
    }
}
