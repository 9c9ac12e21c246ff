//! Kinematics of the 3T suspended CDPR (paper section 2, eqs 1-7).
//!
//! Four cables run from pulleys (anchors) `A_i` on the top corners of the frame to a point-mass
//! end-effector at `P`. Cable `i` has length `l_i = |P - A_i|` (eq 2) and unit vector
//! `u_i = (P - A_i) / l_i`; the Jacobian `J` (4x3) has the rows `u_i^T`, so that the cable
//! rates are `J * Pdot` (eqs 5-7). Lengths in metres.
//!
//! Forward kinematics goes the other way, from four measured lengths back to `P`: a
//! least-squares fit (Gauss-Newton on the residuals `|P - A_i| - l_i`, steps from `J^T J`),
//! warm-started from the last estimate so that at 1 kHz it converges in a couple of steps.
//! Both it and the tension distribution solve the Jacobian's normal equations `J^T J x = f`,
//! which live here beside `J`.

use crate::real::Real;
use crate::{Vec3, Vec4};
use nalgebra::Matrix4x3;

/// The cable Jacobian: row `i` is the unit vector of cable `i` (paper eq 7).
pub type Jacobian = Matrix4x3<f64>;

/// Closer than this to an anchor, a cable has no direction.
pub const MIN_CABLE_LENGTH_M: f64 = 1e-9;

/// Most Gauss-Newton steps [`Frame::forward_kinematics`] takes before it gives up.
pub const FK_MAX_ITERATIONS: u32 = 10;

/// [`Frame::forward_kinematics`] has converged once a step is shorter than this. Convergence
/// is quadratic for exact lengths and, for lengths off by encoder quantisation, linear with a
/// rate of about (residual / cable length), ~1e-4 here, so the position after such a step is
/// within far less than a nanometre of the least-squares point.
pub const FK_STEP_TOLERANCE_M: f64 = 1e-7;

/// The robot's frame: where the four cables leave their pulleys.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Frame {
    pub anchors_m: [Vec3; 4],
}

impl Frame {
    /// The paper's 4 m x 4 m x 3 m frame, anchors on the top corners, origin at a base corner.
    pub fn paper() -> Self {
        Self {
            anchors_m: [
                Vec3::new(0.0, 0.0, 3.0),
                Vec3::new(4.0, 0.0, 3.0),
                Vec3::new(4.0, 4.0, 3.0),
                Vec3::new(0.0, 4.0, 3.0),
            ],
        }
    }

    /// Cable lengths `l_i = |P - A_i|` (paper eq 2), metres.
    pub fn cable_lengths(&self, p: &Vec3) -> Vec4 {
        Vec4::from_fn(|i, _| cable(&self.anchors_m[i], &[p.x, p.y, p.z]).1)
    }

    /// Unit vectors `u_i` from anchor to end-effector, or `None` when `P` sits on an anchor.
    #[inline(always)]
    pub fn unit_vectors(&self, p: &Vec3) -> Option<[Vec3; 4]> {
        self.unit_vectors_and_lengths(p).map(|(u, _)| u)
    }

    /// [`Frame::unit_vectors`] and [`Frame::cable_lengths`] in one pass.
    #[inline(always)]
    fn unit_vectors_and_lengths(&self, p: &Vec3) -> Option<([Vec3; 4], Vec4)> {
        let mut u = [Vec3::zeros(); 4];
        let mut lengths = Vec4::zeros();
        for (i, (ui, a)) in u.iter_mut().zip(&self.anchors_m).enumerate() {
            let (unit, l) = cable(a, &[p.x, p.y, p.z]);
            if !off_anchor(l) {
                return None;
            }
            *ui = Vec3::from(unit);
            lengths[i] = l;
        }
        Some((u, lengths))
    }

    /// The Jacobian `J` with rows `u_i^T` (paper eq 7), or `None` when `P` sits on an anchor.
    #[inline(always)]
    pub fn jacobian(&self, p: &Vec3) -> Option<Jacobian> {
        let u = self.unit_vectors(p)?;
        Some(Jacobian::from_fn(|i, j| u[i][j]))
    }

    /// Cable rates `J * Pdot` (paper eq 6), metres per second.
    pub fn cable_rates(&self, p: &Vec3, v: &Vec3) -> Option<Vec4> {
        Some(self.jacobian(p)? * v)
    }

    /// The position whose cable lengths best fit `lengths_m` in the least-squares sense,
    /// starting the search at `start_m` (the last estimate), metres.
    ///
    /// `None` when an input is not finite, or when the fit does not converge within
    /// [`FK_MAX_ITERATIONS`] steps (the search met an anchor or a point where `J^T J` is
    /// singular, or the start is too far off). With the anchors in one plane, the point mirrored
    /// through that plane fits equally well: start the search below the anchors.
    /// Allocates nothing: it runs on the 1 kHz path.
    pub fn forward_kinematics(&self, lengths_m: &Vec4, start_m: &Vec3) -> Option<Vec3> {
        self.forward_kinematics_steps(lengths_m, start_m).map(|(p, _)| p)
    }

    /// [`Frame::forward_kinematics`] and the number of Gauss-Newton steps it took.
    pub(crate) fn forward_kinematics_steps(&self, lengths_m: &Vec4, start_m: &Vec3) -> Option<(Vec3, u32)> {
        if !lengths_m.iter().chain(start_m.iter()).all(|v| v.is_finite()) {
            return None;
        }
        let mut p = *start_m;
        for step in 1..=FK_MAX_ITERATIONS {
            // The lengths at `p` come with the cable directions (one square root each).
            let (u, at_p) = self.unit_vectors_and_lengths(&p)?;
            let j: Rows<f64> = std::array::from_fn(|i| u[i].into());
            let (dp, regular) = gauss_newton_step(&j, &at_p.into(), &(*lengths_m).into());
            if !regular {
                return None;
            }
            let dp = Vec3::from(dp);
            p += dp;
            let (fails, converges) = fk_step_verdict(&dp.into());
            if fails {
                return None;
            }
            if converges {
                return Some((p, step));
            }
        }
        None
    }
}

/// The forward kinematics' Gauss-Newton step `dp` from a point where the cables' rows are `j`
/// and their lengths `at_p`, towards the measured `lengths`: the normal equations
/// `J^T J dp = -J^T r` of the residual `r = at_p - lengths`, solved by the adjugate as the
/// tension distribution solves its own (a general factorisation was a fifth of a realistic
/// episode); false where the four cable directions stop spanning space. In any number type:
/// the scalar fit, or four lanes (`batch`).
#[inline(always)]
pub(crate) fn gauss_newton_step<T: Real>(j: &Rows<T>, at_p: &[T; 4], lengths: &[T; 4]) -> ([T; 3], T::Mask) {
    let residual: [T; 4] = std::array::from_fn(|i| at_p[i] - lengths[i]);
    let jr = jt_times(j, &residual);
    solve_normal(j, &[-jr[0], -jr[1], -jr[2]])
}

/// What a Gauss-Newton step `dp_m` of the forward kinematics says of the fit, `(fails,
/// converges)`: a step that is not finite fails it, one shorter than [`FK_STEP_TOLERANCE_M`]
/// ends it. The scalar fit and the lanes' (`batch`) both decide so.
#[inline(always)]
pub(crate) fn fk_step_verdict(dp_m: &[f64; 3]) -> (bool, bool) {
    let step_m = (dp_m[0] * dp_m[0] + dp_m[1] * dp_m[1] + dp_m[2] * dp_m[2]).sqrt();
    let finite = step_m.is_finite();
    (!finite, finite & (step_m < FK_STEP_TOLERANCE_M))
}

impl Default for Frame {
    fn default() -> Self {
        Self::paper()
    }
}

/// The Jacobian as rows `u_i` of any number type: what the equations below are written over,
/// for one episode (`f64`) and for four lanes of a group (`batch`).
pub(crate) type Rows<T> = [[T; 3]; 4];

/// The rows of `j`.
#[inline(always)]
pub(crate) fn rows(j: &Jacobian) -> Rows<f64> {
    std::array::from_fn(|i| std::array::from_fn(|c| j[(i, c)]))
}

/// Cable `i`'s unit vector `u_i = (P - A_i) / l_i` and its length `l_i = |P - A_i|` (eq 2),
/// for the anchor `a` and the point `p`; on the anchor the unit vector is not finite (the
/// callers test the length).
#[inline(always)]
pub(crate) fn cable<T: Real>(a: &Vec3, p: &[T; 3]) -> ([T; 3], T) {
    let d = [p[0] - T::splat(a[0]), p[1] - T::splat(a[1]), p[2] - T::splat(a[2])];
    let length = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
    let inv = T::splat(1.0) / length;
    ([d[0] * inv, d[1] * inv, d[2] * inv], length)
}

/// Whether a cable of `length` leaves the end-effector off its anchor: not shorter than
/// [`MIN_CABLE_LENGTH_M`] (a NaN length is not shorter). In any number type.
#[inline(always)]
pub(crate) fn off_anchor<T: Real>(length: T) -> T::Mask {
    !length.lt(T::splat(MIN_CABLE_LENGTH_M))
}

/// `J w` (the cable rates of a velocity w, eq 6), each row's products summed in order, as
/// nalgebra multiplies a 4x3 matrix by a vector (column by column).
#[inline(always)]
pub(crate) fn j_times<T: Real>(j: &Rows<T>, w: &[T; 3]) -> [T; 4] {
    std::array::from_fn(|i| j[i][0] * w[0] + j[i][1] * w[1] + j[i][2] * w[2])
}

/// `J^T t` (minus the force of tensions t), the cables summed in order, as nalgebra multiplies
/// the transposed 3x4 matrix by a vector.
#[inline(always)]
pub(crate) fn jt_times<T: Real>(j: &Rows<T>, t: &[T; 4]) -> [T; 3] {
    std::array::from_fn(|c| j[0][c] * t[0] + j[1][c] * t[1] + j[2][c] * t[2] + j[3][c] * t[3])
}

/// The six entries of the symmetric `J^T J` the normal equations need, `[(0,0), (0,1), (0,2),
/// (1,1), (1,2), (2,2)]`, each summed over the cables in order, as nalgebra's product sums them
/// (the same bits). By hand: whether the compiler inlined the product into the control law
/// changed with unrelated code elsewhere in the crate (+3% of an episode).
#[inline(always)]
fn normal_matrix<T: Real>(j: &Rows<T>) -> [T; 6] {
    let m = |r: usize, c: usize| j[0][r] * j[0][c] + j[1][r] * j[1][c] + j[2][r] * j[2][c] + j[3][r] * j[3][c];
    [m(0, 0), m(0, 1), m(0, 2), m(1, 1), m(1, 2), m(2, 2)]
}

/// `(J^T J)^-1 f` by the adjugate of the symmetric 3x3 `J^T J` (a general factorisation was a
/// tenth of an episode's time), and whether `J^T J` is regular relative to its size (false
/// for a NaN determinant; where it is not, the solution is not to be used).
#[inline(always)]
pub(crate) fn solve_normal<T: Real>(j: &Rows<T>, f: &[T; 3]) -> ([T; 3], T::Mask) {
    let [a, b, c, d, e, g] = normal_matrix(j);
    let (ca, cb, cc) = (d * g - e * e, c * e - b * g, b * e - c * d);
    let (cd, ce, cf) = (a * g - c * c, b * c - a * e, a * d - b * b);
    let det = a * ca + b * cb + c * cc;
    let scale = (a + d + g) / T::splat(3.0);
    let regular = !(det.is_nan() | det.abs().le(T::splat(1e-12) * scale * scale * scale));
    let inv = T::splat(1.0) / det;
    let [x, y, z] = *f;
    (
        [
            (ca * x + cb * y + cc * z) * inv,
            (cb * x + cd * y + ce * z) * inv,
            (cc * x + ce * y + cf * z) * inv,
        ],
        regular,
    )
}

/// [`solve_normal`] for one episode, or `None` when `J^T J` is singular. The Jacobian's
/// normal equations: forward kinematics steps by them, and the pseudo-inverse tension
/// distribution (`tension::pseudo_inverse`) solves them for its force.
#[inline(always)]
pub(crate) fn solve_normal_equations(j: &Jacobian, f: &Vec3) -> Option<Vec3> {
    let (x, regular) = solve_normal(&rows(j), &[f.x, f.y, f.z]);
    regular.then(|| Vec3::from(x))
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn workspace_point() -> impl Strategy<Value = Vec3> {
        (0.2..3.8f64, 0.2..3.8f64, 0.2..2.7f64).prop_map(|(x, y, z)| Vec3::new(x, y, z))
    }

    #[test]
    fn cable_lengths_at_the_frame_centre_are_equal() {
        let l = Frame::paper().cable_lengths(&Vec3::new(2.0, 2.0, 1.0));
        let expected = (4.0f64 + 4.0 + 4.0).sqrt();
        for i in 0..4 {
            assert!((l[i] - expected).abs() < 1e-12);
        }
    }

    #[test]
    fn a_point_on_an_anchor_has_no_jacobian() {
        let f = Frame::paper();
        assert!(f.jacobian(&f.anchors_m[2]).is_none());
    }

    proptest! {
        #[test]
        fn the_normal_matrix_by_hand_is_nalgebras_product_bit_for_bit(
            entries in proptest::collection::vec(prop_oneof![-1e3..1e3f64, -1e-3..1e-3f64], 12),
        ) {
            let j = Jacobian::from_row_slice(&entries);
            let m = j.transpose() * j;
            let want = [m[(0, 0)], m[(0, 1)], m[(0, 2)], m[(1, 1)], m[(1, 2)], m[(2, 2)]];
            prop_assert_eq!(normal_matrix(&rows(&j)).map(f64::to_bits), want.map(f64::to_bits));
        }

        #[test]
        fn jacobian_matches_finite_differences_of_the_cable_lengths(p in workspace_point()) {
            let f = Frame::paper();
            let j = f.jacobian(&p).expect("inside the workspace");
            let h = 1e-6;
            for axis in 0..3 {
                let mut dp = Vec3::zeros();
                dp[axis] = h;
                let diff = (f.cable_lengths(&(p + dp)) - f.cable_lengths(&(p - dp))) / (2.0 * h);
                for i in 0..4 {
                    prop_assert!((j[(i, axis)] - diff[i]).abs() < 1e-7,
                        "J[{i},{axis}] = {} but finite difference = {}", j[(i, axis)], diff[i]);
                }
            }
        }

        #[test]
        fn jacobian_rows_are_unit_vectors(p in workspace_point()) {
            let j = Frame::paper().jacobian(&p).expect("inside the workspace");
            for i in 0..4 {
                prop_assert!((j.row(i).norm() - 1.0).abs() < 1e-12);
            }
        }
    }

    /// An offset of at most 5 cm.
    fn within_5_cm() -> impl Strategy<Value = Vec3> {
        (-1.0..1.0f64, -1.0..1.0f64, -1.0..1.0f64).prop_map(|(x, y, z)| {
            let d = Vec3::new(x, y, z);
            0.05 * if d.norm() > 1.0 { d / d.norm() } else { d }
        })
    }

    #[test]
    fn forward_kinematics_of_non_finite_lengths_or_start_is_none() {
        let f = Frame::paper();
        let p = Vec3::new(1.0, 2.0, 1.5);
        let l = f.cable_lengths(&p);
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            let mut lengths = l;
            lengths[1] = bad;
            assert_eq!(f.forward_kinematics(&lengths, &p), None);
            assert_eq!(f.forward_kinematics(&l, &Vec3::new(1.0, bad, 1.5)), None);
        }
    }

    #[test]
    fn forward_kinematics_started_on_an_anchor_is_none() {
        let f = Frame::paper();
        let l = f.cable_lengths(&Vec3::new(2.0, 2.0, 1.5));
        assert_eq!(f.forward_kinematics(&l, &f.anchors_m[0]), None);
    }

    proptest! {
        #![proptest_config(ProptestConfig {
            rng_seed: proptest::test_runner::RngSeed::Fixed(0x6b69_6e65),
            ..ProptestConfig::default()
        })]

        #[test]
        fn forward_kinematics_recovers_the_position_from_exact_lengths_started_within_5_cm(
            p in workspace_point(),
            offset in within_5_cm(),
        ) {
            let f = Frame::paper();
            let estimate = f.forward_kinematics(&f.cable_lengths(&p), &(p + offset));
            let estimate = estimate.expect("converges");
            prop_assert!((estimate - p).norm() < 1e-9, "{p} estimated as {estimate}");
        }

        #[test]
        fn forward_kinematics_recovers_the_position_from_exact_lengths_started_at_the_frame_centre(
            p in workspace_point(),
        ) {
            let f = Frame::paper();
            let estimate = f.forward_kinematics(&f.cable_lengths(&p), &Vec3::new(2.0, 2.0, 1.5));
            let estimate = estimate.expect("converges");
            prop_assert!((estimate - p).norm() < 1e-9, "{p} estimated as {estimate}");
        }
    }
}
