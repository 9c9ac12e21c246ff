//! Cable tensions from a desired task-space force (paper eq 27).
//!
//! The cable force on the end-effector is `-J^T T` (design notes: a cable pulls towards its
//! anchor). The paper's method is the minimum-norm solution `T = pinv(-J^T) f
//! = -J (J^T J)^-1 f`, which reproduces `f` exactly but may ask a cable to push (a negative
//! tension); such steps are counted, since no real winch can follow them. Newtons.

use crate::kinematics::{Jacobian, Rows, j_times, jt_times, rows, solve_normal_equations};
use crate::real::Real;
use crate::{Vec3, Vec4};

/// How the controller turns a desired force into tensions.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum TensionMethod {
    /// The paper's pseudo-inverse of `-J^T`: exact force, tensions may be negative.
    #[default]
    PseudoInverse,
    /// Tensions within `[min_n, max_n]` that produce the force, through the one-dimensional
    /// null space of the 4-cable structure matrix (see [`feasible`]).
    Feasible { min_n: f64, max_n: f64 },
    /// [`TensionMethod::Feasible`] at the middle of the null-space coefficient's feasible
    /// interval (see [`feasible_midpoint`]): away from the interval's ends, where the minimum
    /// norm often sits with a cable at `min_n`, at the price of higher tensions.
    FeasibleMidpoint { min_n: f64, max_n: f64 },
    /// [`TensionMethod::Feasible`] with each cable's bounds tightened to what its winch
    /// reaches within one tick from the tensions commanded the tick before (see
    /// [`rate_limited`]).
    RateLimited { min_n: f64, max_n: f64, max_step_n: f64 },
}

/// Where in the feasible interval of the null-space coefficient the tensions are taken.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Choice {
    MinimumNorm,
    Midpoint,
}

/// Tensions for one step, whether any came out negative, and how far the force they produce
/// is from the requested one (0 unless no feasible tensions exist).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tensions {
    pub tensions_n: Vec4,
    pub any_negative: bool,
    /// `|-J^T T - f|`, newtons.
    pub force_error_n: f64,
}

/// What a run's tensions did, counted per step: the `tension` section of a report.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct TensionBooks {
    /// Steps in which a negative tension reached the end-effector (cables that push).
    pub negative_applied: u64,
    /// Steps in which a cable was commanded to push and went slack instead.
    pub slack_steps: u64,
    /// Steps in which a commanded tension reached the upper limit.
    pub saturated_steps: u64,
    /// Steps in which no feasible tensions existed for the requested force.
    pub infeasible_steps: u64,
    /// The largest distance between the requested force and the one the tensions produce, N.
    pub max_force_error_n: f64,
}

/// Whether a step whose highest commanded tension is `highest_n` counts as saturated against
/// the upper limit `max_n` (within a rounding error of it). The episode's books and the lanes'
/// (`batch`) both count so.
#[inline(always)]
pub(crate) fn saturated(highest_n: f64, max_n: f64) -> bool {
    highest_n >= max_n - 1e-9
}

impl TensionBooks {
    /// One step: the distribution's `commanded` tensions against the upper limit `max_n`, and
    /// what the winches `applied` (`slack`: a cable went slack instead of pushing).
    #[inline]
    pub fn count(&mut self, commanded: &Tensions, max_n: f64, applied: &Vec4, slack: bool) {
        // `min` and `max` are nalgebra's folds, without branches (a NaN cable can hide the others:
        // `[-1, NaN, 1, 1]`'s `min` is 1).
        self.negative_applied += u64::from(applied.min() < 0.0);
        self.slack_steps += u64::from(slack);
        self.saturated_steps += u64::from(saturated(highest(&commanded.tensions_n.into()), max_n));
        self.infeasible_steps += u64::from(commanded.force_error_n > 0.0);
        self.max_force_error_n = self.max_force_error_n.max(commanded.force_error_n);
    }
}

/// `T = pinv(-J^T) f`, or `None` when `J` has lost rank (the end-effector in the anchor plane).
#[inline(always)]
pub fn pseudo_inverse(j: &Jacobian, force_n: &Vec3) -> Option<Tensions> {
    let w = solve_normal_equations(j, force_n)?;
    let tensions_n = minus_j_times(j, &w);
    let any_negative = tensions_n.iter().any(|&t| t < 0.0);
    Some(Tensions {
        tensions_n,
        any_negative,
        force_error_n: 0.0,
    })
}

/// The lowest of four tensions, folded from the first cable as `Vec4::min` folds (simba's
/// `simd_min`, `if a <= b { a } else { b }`: unlike `f64::min`, a NaN cable after the first
/// gives NaN, one before it is passed over).
#[inline(always)]
pub(crate) fn lowest(t: &[f64; 4]) -> f64 {
    let min = |a: f64, b: f64| if a <= b { a } else { b };
    min(min(min(t[0], t[1]), t[2]), t[3])
}

/// The highest of four tensions, folded as `Vec4::max` folds (simba's `simd_max`,
/// `if a >= b { a } else { b }`).
#[inline(always)]
pub(crate) fn highest(t: &[f64; 4]) -> f64 {
    let max = |a: f64, b: f64| if a >= b { a } else { b };
    max(max(max(t[0], t[1]), t[2]), t[3])
}

/// `-J w`: the pseudo-inverse tensions of the normal equations' solution `w`.
#[inline(always)]
fn minus_j_times(j: &Jacobian, w: &Vec3) -> Vec4 {
    -Vec4::from(j_times(&rows(j), &(*w).into()))
}

/// The null vector of `J^T` (4-cable, 3-DOF): `-J^T (T + lambda n) = -J^T T` for any lambda.
/// Its entries are the signed 3x3 minors of `J` (Cramer), so `J^T n = 0` exactly in exact
/// arithmetic.
#[inline(always)]
pub fn null_vector(j: &Jacobian) -> Vec4 {
    Vec4::from(null_of(&rows(j)))
}

/// [`null_vector`] in any number type.
#[inline(always)]
pub(crate) fn null_of<T: Real>(j: &Rows<T>) -> [T; 4] {
    // The determinant of the rows r0, r1, r2 (cofactor expansion along the first row).
    let minor = |r0: &[T; 3], r1: &[T; 3], r2: &[T; 3]| {
        r0[0] * (r1[1] * r2[2] - r1[2] * r2[1]) - r0[1] * (r1[0] * r2[2] - r1[2] * r2[0])
            + r0[2] * (r1[0] * r2[1] - r1[1] * r2[0])
    };
    [
        minor(&j[1], &j[2], &j[3]),
        -minor(&j[0], &j[2], &j[3]),
        minor(&j[0], &j[1], &j[3]),
        -minor(&j[0], &j[1], &j[2]),
    ]
}

/// Tensions within `[min_n, max_n]` that produce `force_n`: `T = T_p + lambda n`, with `T_p`
/// the pseudo-inverse solution and `n` the null vector. Each cable bounds lambda to an
/// interval; where the intervals meet, the lambda closest to 0 is the minimum-norm feasible
/// choice (`T_p` is orthogonal to `n`). Where they do not, no feasible tensions exist: the
/// tensions within the bounds whose force is closest to the requested one are taken
/// ([`closest`]), and their force error is reported (`force_error_n > 0`).
/// `None` where `J` has lost rank.
#[inline(always)]
pub fn feasible(j: &Jacobian, force_n: &Vec3, min_n: f64, max_n: f64) -> Option<Tensions> {
    feasible_within(
        j,
        force_n,
        &Vec4::repeat(min_n),
        &Vec4::repeat(max_n),
        Choice::MinimumNorm,
    )
}

/// [`feasible`] with lambda at the middle of its feasible interval instead of the point
/// closest to 0 (the interval's ends are where some cable reaches a bound). Infeasible steps
/// are handled as in [`feasible`].
#[inline(always)]
pub fn feasible_midpoint(j: &Jacobian, force_n: &Vec3, min_n: f64, max_n: f64) -> Option<Tensions> {
    feasible_within(j, force_n, &Vec4::repeat(min_n), &Vec4::repeat(max_n), Choice::Midpoint)
}

/// [`feasible`] for winches that change their tension by at most `max_step_n` per tick: each
/// cable's bounds are tightened to what its winch reaches from `last_n`, the tensions
/// commanded the tick before (none: the first command, the plain bounds).
#[inline(always)]
pub fn rate_limited(
    j: &Jacobian,
    force_n: &Vec3,
    min_n: f64,
    max_n: f64,
    max_step_n: f64,
    last_n: Option<&Vec4>,
) -> Option<Tensions> {
    let (lo, hi) = match last_n {
        Some(last) => (
            last.map(|t| step_bounds(t, max_step_n, min_n, max_n).0),
            last.map(|t| step_bounds(t, max_step_n, min_n, max_n).1),
        ),
        None => (Vec4::repeat(min_n), Vec4::repeat(max_n)),
    };
    feasible_within(j, force_n, &lo, &hi, Choice::MinimumNorm)
}

#[inline(always)]
fn feasible_within(j: &Jacobian, force_n: &Vec3, lo_n: &Vec4, hi_n: &Vec4, choice: Choice) -> Option<Tensions> {
    let tp = pseudo_inverse(j, force_n)?.tensions_n;
    let null = null_vector(j);
    let (t, usable, feasible) = along_null(
        &tp.into(),
        &null.into(),
        &(*lo_n).into(),
        &(*hi_n).into(),
        choice == Choice::Midpoint,
    );
    if !usable {
        return None;
    }
    if feasible {
        let t = Vec4::from(t);
        return Some(Tensions {
            tensions_n: t,
            any_negative: t.iter().any(|&v| v < 0.0),
            force_error_n: 0.0,
        });
    }
    let t = closest_from(j, force_n, lo_n, hi_n, &tp, &null);
    Some(Tensions {
        tensions_n: t,
        any_negative: t.iter().any(|&v| v < 0.0),
        force_error_n: (cable_force(j, &t) - force_n).norm().max(f64::MIN_POSITIVE),
    })
}

/// The feasible distributions' step along the null space: from the pseudo-inverse tensions
/// `tp`, by the null vector `null` normalised, the least-norm (or, `midpoint`, the middle)
/// lambda that keeps every cable within `[lo_n, hi_n]`; `(tensions, usable, feasible)`:
/// unusable where the null vector is degenerate (the end-effector in the anchor plane),
/// infeasible where no lambda keeps every cable within bounds (the tensions then are no
/// answer). Without branches: the scalar distribution and every lane (`batch`) step so.
#[inline(always)]
pub(crate) fn along_null(
    tp: &[f64; 4],
    null: &[f64; 4],
    lo_n: &[f64; 4],
    hi_n: &[f64; 4],
    midpoint: bool,
) -> ([f64; 4], bool, bool) {
    let scale = norm4(null);
    let usable = !(scale.is_nan() || scale <= 0.0);
    let n = null.map(|v| v / scale);
    let (lo, hi) = lambda_interval(tp, &n, lo_n, hi_n);
    // Empty bounds (or a degenerate null vector) give a lambda nobody uses.
    let lambda = lambda_in(midpoint, lo, hi);
    let t = std::array::from_fn(|i| tp[i] + n[i] * lambda);
    let feasible = lo <= hi && inside(&t, lo_n, hi_n);
    (t, usable, feasible)
}

/// `|n|` of a four-vector, summed as nalgebra's norm sums it: `(0 + 2) + (1 + 3)`.
#[inline(always)]
pub(crate) fn norm4(n: &[f64; 4]) -> f64 {
    ((n[0] * n[0] + n[2] * n[2]) + (n[1] * n[1] + n[3] * n[3])).sqrt()
}

/// The interval of lambda over which `tp + lambda n` (`n` the normalised null vector) keeps
/// every cable within `[lo_n, hi_n]`: each cable bounds lambda on both sides, except one along
/// which lambda barely moves its tension. Empty (`lo > hi`) where no lambda is feasible.
/// Branch-free, so that the lanes' loop over this vectorises.
#[inline(always)]
pub(crate) fn lambda_interval(tp: &[f64; 4], n: &[f64; 4], lo_n: &[f64; 4], hi_n: &[f64; 4]) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::NEG_INFINITY, f64::INFINITY);
    for i in 0..4 {
        let bounds = n[i].abs() >= 1e-12;
        let (a, b) = ((lo_n[i] - tp[i]) / n[i], (hi_n[i] - tp[i]) / n[i]);
        let (a, b) = if n[i] > 0.0 { (a, b) } else { (b, a) };
        lo = if bounds { lo.max(a) } else { lo };
        hi = if bounds { hi.min(b) } else { hi };
    }
    (lo, hi)
}

/// The lambda taken from a feasible interval `[lo, hi]`: the point closest to 0 (the minimum
/// norm), or with `midpoint` its middle where both ends are finite (an unbounded side, where
/// no cable limits lambda one way, has no middle).
#[inline(always)]
pub(crate) fn lambda_in(midpoint: bool, lo: f64, hi: f64) -> f64 {
    if midpoint && lo.is_finite() && hi.is_finite() {
        0.5 * (lo + hi)
    } else {
        // `f64::clamp` without its check that lo <= hi: the lanes compute every lane, and a
        // lane with such bounds does not use the result.
        within(0.0, lo, hi)
    }
}

/// Whether every tension of `t` lies within its bounds, to 1e-9 N.
#[inline(always)]
pub(crate) fn inside(t: &[f64; 4], lo_n: &[f64; 4], hi_n: &[f64; 4]) -> bool {
    let mut inside = true;
    for i in 0..4 {
        inside &= t[i] >= lo_n[i] - 1e-9 && t[i] <= hi_n[i] + 1e-9;
    }
    inside
}

/// A rate-limited cable's bounds: what its winch reaches from the last command `last_n` in
/// one tick (`max_step_n`), within `[min_n, max_n]` however far `last_n` was from them.
#[inline(always)]
pub(crate) fn step_bounds(last_n: f64, max_step_n: f64, min_n: f64, max_n: f64) -> (f64, f64) {
    (
        (last_n - max_step_n).clamp(min_n, max_n),
        (last_n + max_step_n).clamp(min_n, max_n),
    )
}

/// The tensions within the bounds `[lo_n, hi_n]` whose force `-J^T T` is closest to `force_n`:
/// the box-constrained least-squares problem `min |-J^T T - f|^2` in four unknowns, solved
/// exactly up to rounding (the optimality conditions are checked to 1e-9 relative, so the
/// result may differ from the all-faces search's in the last bits). The problem is convex, so
/// a point of the box where the optimality (KKT) conditions hold is a minimum: each free
/// cable's least-squares equation holds, and the gradient pushes each cable at a bound
/// outwards. A short active-set search looks for such a point from the face the force's
/// null-space line misses the box by, and checks the conditions; where it does not find one
/// within a few moves (rare: degenerate or nearly so), every face is tried. A force
/// out of reach has a single closest force, and the tensions that produce it are unique
/// unless the problem is degenerate; either way both searches give a minimum. Allocation-free.
/// The bounds must be finite with `lo_n <= hi_n` (what the distributions pass); a NaN force
/// gives tensions within the bounds.
pub fn closest(j: &Jacobian, force_n: &Vec3, lo_n: &Vec4, hi_n: &Vec4) -> Vec4 {
    match solve_normal_equations(j, force_n) {
        Some(w) => closest_from(j, force_n, lo_n, hi_n, &minus_j_times(j, &w), &null_vector(j)),
        None => closest_of_all_faces(&-j.transpose(), force_n, lo_n, hi_n),
    }
}

/// [`closest`] from what the distributions have already computed: the pseudo-inverse
/// tensions `tp` and the null vector `n` (as [`null_vector`] gives it, not normalised).
#[inline]
pub(crate) fn closest_from(j: &Jacobian, force_n: &Vec3, lo_n: &Vec4, hi_n: &Vec4, tp: &Vec4, n: &Vec4) -> Vec4 {
    let a = -j.transpose();
    match active_set(&a, force_n, lo_n, hi_n, tp, n) {
        Some(t) => t,
        None => closest_of_all_faces(&a, force_n, lo_n, hi_n),
    }
}

/// Where a cable is in a face of the box.
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
enum Bound {
    Free,
    Lower,
    Upper,
}

/// Moves of [`active_set`] before it gives up (it usually stops after two or three).
const ACTIVE_SET_MOVES: usize = 12;

/// The closest tensions by a primal active-set search (each move keeps a point of the box and
/// never raises the residual), or `None` where it finds no point that meets the optimality
/// conditions within [`ACTIVE_SET_MOVES`] moves. It starts on the face where the two cables
/// that empty the null-space interval (`feasible`'s lambda: the one that raises its lower end
/// highest, the one that lowers its upper end most) sit at the bounds they enforce, the other
/// two free, at the point of the null-space line between the two ends (the free cables
/// clamped into their ranges, the fixed ones at their bounds). Each move solves the
/// free cables' least squares with the others at their bounds, and goes towards that solution
/// as far as the box allows: where a free cable meets a bound first, it is fixed there;
/// where the solution is reached, a fixed cable whose gradient pulls it inwards is freed (the
/// strongest pull first), and where none does the point is optimal.
fn active_set(
    a: &nalgebra::Matrix3x4<f64>,
    force_n: &Vec3,
    lo_n: &Vec4,
    hi_n: &Vec4,
    tp: &Vec4,
    n: &Vec4,
) -> Option<Vec4> {
    // The cables that bound lambda from below highest and from above lowest.
    // Selects rather than branches: which cable wins is data the branch predictor cannot
    // guess (this loop was a quarter of the search's time in a realistic tuning).
    let (mut low, mut high) = ((f64::NEG_INFINITY, 4), (f64::INFINITY, 4));
    for i in 0..4 {
        // A cable along which lambda barely moves the tension does not bound it (a NaN is
        // let through, as before, and never wins a comparison below).
        let bounds = n[i].abs() >= 1e-12 || n[i].is_nan();
        let (to_lo, to_hi) = ((lo_n[i] - tp[i]) / n[i], (hi_n[i] - tp[i]) / n[i]);
        let positive = n[i] > 0.0;
        let from = if positive { to_lo } else { to_hi };
        let to = if positive { to_hi } else { to_lo };
        let raises = bounds & (from > low.0);
        let lowers = bounds & (to < high.0);
        low = (if raises { from } else { low.0 }, if raises { i } else { low.1 });
        high = (if lowers { to } else { high.0 }, if lowers { i } else { high.1 });
    }
    let (i, k) = (low.1, high.1);
    if i == 4 || k == 4 || i == k {
        return None;
    }
    let value = |c: usize, bound: Bound| if bound == Bound::Lower { lo_n[c] } else { hi_n[c] };
    let mut face = [Bound::Free; 4];
    face[i] = if n[i] > 0.0 { Bound::Lower } else { Bound::Upper };
    face[k] = if n[k] > 0.0 { Bound::Upper } else { Bound::Lower };
    let mut t = tp + n * (0.5 * (low.0 + high.0));
    for c in 0..4 {
        t[c] = match face[c] {
            Bound::Free => within(t[c], lo_n[c], hi_n[c]),
            bound => value(c, bound),
        };
    }
    for _ in 0..ACTIVE_SET_MOVES {
        let (mut r, mut mask) = (*force_n, 0);
        for c in 0..4 {
            match face[c] {
                Bound::Free => mask |= 1 << c,
                _ => r -= a.column(c) * t[c],
            }
        }
        let system = FreeSystem::new(a, mask);
        let x = system.solve(a, &r)?;
        let free = &system.free[..system.k];
        // How far towards the free cables' solution the box lets the point go.
        let (mut share, mut blocking) = (1.0, None);
        for (m, &c) in free.iter().enumerate() {
            let slack = 1e-9 * (1.0 + lo_n[c].abs().max(hi_n[c].abs()));
            let (bound, limit) = if x[m] < lo_n[c] - slack {
                (Bound::Lower, lo_n[c])
            } else if x[m] > hi_n[c] + slack {
                (Bound::Upper, hi_n[c])
            } else {
                continue;
            };
            let s = (limit - t[c]) / (x[m] - t[c]);
            if s < share {
                (share, blocking) = (s, Some((c, bound)));
            }
        }
        if let Some((c, bound)) = blocking {
            for (m, &f) in free.iter().enumerate() {
                t[f] = within(t[f] + share * (x[m] - t[f]), lo_n[f], hi_n[f]);
            }
            (t[c], face[c]) = (value(c, bound), bound);
            continue;
        }
        for (m, &c) in free.iter().enumerate() {
            t[c] = within(x[m], lo_n[c], hi_n[c]);
        }
        // The gradient of |A t - f|^2 / 2 on each fixed cable: a_c . (A t - f).
        let residual = a * t - force_n;
        let tolerance = 1e-9 * (1.0 + force_n.norm());
        let mut pull = (tolerance, 4);
        for (c, bound) in face.iter().enumerate() {
            let inwards = match bound {
                Bound::Free => continue,
                Bound::Lower => -a.column(c).dot(&residual),
                Bound::Upper => a.column(c).dot(&residual),
            };
            // A cable whose range is a point has nowhere to go.
            if inwards > pull.0 && lo_n[c] < hi_n[c] {
                pull = (inwards, c);
            }
        }
        if pull.1 == 4 {
            // A NaN passes every comparison above: such a point is left to the all-faces search.
            return t.iter().chain(residual.iter()).all(|v| v.is_finite()).then_some(t);
        }
        face[pull.1] = Bound::Free;
    }
    None
}

/// `x.clamp(lo, hi)` without its check that `lo <= hi`: the same result where it holds (as
/// [`closest`]'s callers guarantee), and no branch to a panic in inner loops.
#[inline(always)]
pub(crate) fn within(x: f64, lo: f64, hi: f64) -> f64 {
    let x = if x < lo { lo } else { x };
    if x > hi { hi } else { x }
}

/// [`closest`] by trying every face of the box (each cable free, at its lower or at its upper
/// bound): the minimum lies inside one, where it is the least-squares solution in the free
/// cables, so the best solution that lies within the bounds is taken. A face whose free
/// cables' directions are linearly dependent is skipped: from any point of it one can move
/// along their null space, at the same residual, to a face with fewer free cables, which is
/// tried too. So the face with all four free is skipped (four directions in 3-D are always
/// dependent), leaving 80; three dependent directions happen only in the anchor plane, where
/// `J` has lost rank.
fn closest_of_all_faces(a: &nalgebra::Matrix3x4<f64>, force_n: &Vec3, lo_n: &Vec4, hi_n: &Vec4) -> Vec4 {
    // Column i: the force of cable i per newton of its tension.
    // What each set of free cables needs whatever the fixed ones' values: done once per set,
    // not once per face (the faces with the same free cables share it).
    let systems: [FreeSystem; 16] = std::array::from_fn(|mask| FreeSystem::new(a, mask));
    let (mut best, mut best_residual) = (*lo_n, f64::INFINITY);
    for digits in &FACES[1..] {
        let (mut t, mut r) = (Vec4::zeros(), *force_n);
        let mut mask = 0;
        for (i, &digit) in digits.iter().enumerate() {
            if digit == 0 {
                mask |= 1 << i;
                continue;
            }
            t[i] = if digit == 1 { lo_n[i] } else { hi_n[i] };
            r -= a.column(i) * t[i];
        }
        let system = &systems[mask];
        let Some(x) = system.solve(a, &r) else {
            continue;
        };
        let mut inside = true;
        for (m, &i) in system.free[..system.k].iter().enumerate() {
            // Within a rounding error of a bound counts as at it.
            let slack = 1e-9 * (1.0 + lo_n[i].abs().max(hi_n[i].abs()));
            inside &= x[m] >= lo_n[i] - slack && x[m] <= hi_n[i] + slack;
            t[i] = x[m].clamp(lo_n[i], hi_n[i]);
        }
        if !inside {
            continue;
        }
        let residual = (a * t - force_n).norm_squared();
        if residual < best_residual {
            (best, best_residual) = (t, residual);
        }
    }
    best
}

/// The faces of the box in the order [`closest_of_all_faces`] tries them: per cable a base-3 digit (code
/// `sum d_i 3^i`), 0 free, 1 at its lower bound, 2 at its upper.
const FACES: [[u8; 4]; 81] = {
    let mut faces = [[0u8; 4]; 81];
    let mut code = 0;
    while code < 81 {
        let (mut i, mut rest) = (0, code);
        while i < 4 {
            faces[code][i] = (rest % 3) as u8;
            rest /= 3;
            i += 1;
        }
        code += 1;
    }
    faces
};

/// The least-squares system of one set of free cables (a bit mask): its normal equations'
/// factors, which do not depend on the fixed cables' values.
struct FreeSystem {
    free: [usize; 4],
    k: usize,
    factors: Factors,
}

enum Factors {
    /// No free cable: nothing to solve.
    Nothing,
    /// The free cables' directions are dependent (or there are four): the face is skipped.
    Dependent,
    One {
        g00: f64,
    },
    Two {
        g00: f64,
        g01: f64,
        g11: f64,
        det: f64,
    },
    Three(nalgebra::LU<f64, nalgebra::U3, nalgebra::U3>),
}

impl FreeSystem {
    /// The system of the cables in `mask`, as [`least_squares`] sets it up.
    fn new(a: &nalgebra::Matrix3x4<f64>, mask: usize) -> Self {
        let mut free = [0usize; 4];
        let mut k = 0;
        for i in 0..4 {
            if mask & (1 << i) != 0 {
                free[k] = i;
                k += 1;
            }
        }
        let col = |m: usize| a.column(free[m]);
        let g = |p: usize, q: usize| col(p).dot(&col(q));
        let factors = match k {
            0 => Factors::Nothing,
            1 => {
                let g00 = g(0, 0);
                if g00 > 1e-12 {
                    Factors::One { g00 }
                } else {
                    Factors::Dependent
                }
            }
            2 => {
                let (g00, g01, g11) = (g(0, 0), g(0, 1), g(1, 1));
                let det = g00 * g11 - g01 * g01;
                if det > 1e-12 * g00 * g11 {
                    Factors::Two { g00, g01, g11, det }
                } else {
                    Factors::Dependent
                }
            }
            3 => {
                // Three columns of a rank-3 matrix: a square system, solved directly.
                let m =
                    nalgebra::Matrix3::from_columns(&[col(0).into_owned(), col(1).into_owned(), col(2).into_owned()]);
                let det = m.determinant();
                let scale = col(0).norm() * col(1).norm() * col(2).norm();
                if det.is_nan() || det.abs() <= 1e-12 * scale {
                    Factors::Dependent
                } else {
                    Factors::Three(m.lu())
                }
            }
            // Four directions in 3-D are always dependent.
            _ => Factors::Dependent,
        };
        Self { free, k, factors }
    }

    /// The least-squares solution `x` of `sum_m a[free[m]] x_m = r`; `None` where the free
    /// cables' directions are dependent (or there are four).
    #[inline]
    fn solve(&self, a: &nalgebra::Matrix3x4<f64>, r: &Vec3) -> Option<[f64; 3]> {
        let b = |p: usize| a.column(self.free[p]).dot(r);
        match &self.factors {
            Factors::Nothing => Some([0.0; 3]),
            Factors::Dependent => None,
            Factors::One { g00 } => Some([b(0) / g00, 0.0, 0.0]),
            Factors::Two { g00, g01, g11, det } => {
                let (b0, b1) = (b(0), b(1));
                Some([(g11 * b0 - g01 * b1) / det, (g00 * b1 - g01 * b0) / det, 0.0])
            }
            Factors::Three(lu) => lu.solve(r).map(|x| [x.x, x.y, x.z]),
        }
    }
}

/// The force that tensions `T` apply to the end-effector: `-J^T T`, newtons.
#[inline(always)]
pub fn cable_force(j: &Jacobian, tensions_n: &Vec4) -> Vec3 {
    -Vec3::from(jt_times(&rows(j), &(*tensions_n).into()))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// [`closest`] as first written, each face set up from scratch: the reference the faster
    /// form must equal bit for bit.
    fn closest_face_by_face(j: &Jacobian, force_n: &Vec3, lo_n: &Vec4, hi_n: &Vec4) -> Vec4 {
        let a = -j.transpose();
        let (mut best, mut best_residual) = (*lo_n, f64::INFINITY);
        for code in 0..81u32 {
            let digits: [u32; 4] = std::array::from_fn(|i| code / 3u32.pow(i as u32) % 3);
            if digits == [0; 4] {
                continue;
            }
            let (mut t, mut r) = (Vec4::zeros(), *force_n);
            let (mut free, mut k) = ([0usize; 3], 0);
            for (i, &digit) in digits.iter().enumerate() {
                if digit == 0 {
                    free[k] = i;
                    k += 1;
                    continue;
                }
                t[i] = if digit == 1 { lo_n[i] } else { hi_n[i] };
                r -= a.column(i) * t[i];
            }
            let Some(x) = least_squares(&a, &free[..k], &r) else {
                continue;
            };
            let mut inside = true;
            for (m, &i) in free[..k].iter().enumerate() {
                let slack = 1e-9 * (1.0 + lo_n[i].abs().max(hi_n[i].abs()));
                inside &= x[m] >= lo_n[i] - slack && x[m] <= hi_n[i] + slack;
                t[i] = x[m].clamp(lo_n[i], hi_n[i]);
            }
            if !inside {
                continue;
            }
            let residual = (a * t - force_n).norm_squared();
            if residual < best_residual {
                (best, best_residual) = (t, residual);
            }
        }
        best
    }

    /// The least-squares solution `x` of `sum_m a[free[m]] x_m = r` (up to three columns of `a`),
    /// by the normal equations; `None` where the columns are linearly dependent.
    #[inline]
    fn least_squares(a: &nalgebra::Matrix3x4<f64>, free: &[usize], r: &Vec3) -> Option<[f64; 3]> {
        let col = |m: usize| a.column(free[m]);
        let g = |p: usize, q: usize| col(p).dot(&col(q));
        let b = |p: usize| col(p).dot(r);
        match free.len() {
            0 => Some([0.0; 3]),
            1 => {
                let g00 = g(0, 0);
                (g00 > 1e-12).then(|| [b(0) / g00, 0.0, 0.0])
            }
            2 => {
                let (g00, g01, g11) = (g(0, 0), g(0, 1), g(1, 1));
                let det = g00 * g11 - g01 * g01;
                (det > 1e-12 * g00 * g11).then(|| {
                    let (b0, b1) = (b(0), b(1));
                    [(g11 * b0 - g01 * b1) / det, (g00 * b1 - g01 * b0) / det, 0.0]
                })
            }
            _ => {
                // Three columns of a rank-3 matrix: a square system, solved directly.
                let m =
                    nalgebra::Matrix3::from_columns(&[col(0).into_owned(), col(1).into_owned(), col(2).into_owned()]);
                let det = m.determinant();
                let scale = col(0).norm() * col(1).norm() * col(2).norm();
                if det.is_nan() || det.abs() <= 1e-12 * scale {
                    return None;
                }
                m.lu().solve(r).map(|x| [x.x, x.y, x.z])
            }
        }
    }

    use crate::kinematics::Frame;
    use proptest::prelude::*;

    /// [`active_set`] as [`closest`] calls it.
    fn active_set_of(j: &Jacobian, f: &Vec3, lo: &Vec4, hi: &Vec4) -> Option<Vec4> {
        let tp = -(j * solve_normal_equations(j, f)?);
        active_set(&-j.transpose(), f, lo, hi, &tp, &null_vector(j))
    }

    #[test]
    fn lowest_and_highest_fold_as_nalgebra_does_nan_included() {
        let nan = f64::NAN;
        let cases = [
            [-1.0, 2.0, 2.0, nan],
            [nan, 2.0, -1.0, 3.0],
            [150.0, 0.0, nan, 0.0],
            [1.0, -0.0, 0.0, 2.0],
            [0.0, -0.0, 5.0, -3.0],
        ];
        for t in cases {
            let v = Vec4::from(t);
            assert_eq!(lowest(&t).to_bits(), v.min().to_bits(), "{t:?}");
            assert_eq!(highest(&t).to_bits(), v.max().to_bits(), "{t:?}");
        }
    }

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

    proptest! {
        #[test]
        fn feasible_tensions_lie_within_the_bounds_and_reproduce_the_force_where_they_exist(
            x in 0.2..3.8f64, y in 0.2..3.8f64, z in 0.2..2.7f64,
            fx in -60.0..60.0f64, fy in -60.0..60.0f64, fz in -20.0..150.0f64,
        ) {
            let j = Frame::paper().jacobian(&Vec3::new(x, y, z)).expect("inside");
            let f = Vec3::new(fx, fy, fz);
            let (min, max) = (1.0, 150.0);
            let t = feasible(&j, &f, min, max).expect("full rank");
            prop_assert!(t.tensions_n.iter().all(|&v| (min - 1e-9..=max + 1e-9).contains(&v)), "{t:?}");
            // The midpoint choice: feasible exactly where the minimum norm is, within the
            // bounds, the same force, and a norm no smaller (the minimum norm is the smallest).
            let m = feasible_midpoint(&j, &f, min, max).expect("full rank");
            prop_assert_eq!(m.force_error_n == 0.0, t.force_error_n == 0.0);
            prop_assert!(m.tensions_n.iter().all(|&v| (min - 1e-9..=max + 1e-9).contains(&v)), "{m:?}");
            if m.force_error_n == 0.0 {
                prop_assert!((cable_force(&j, &m.tensions_n) - f).norm() < 1e-9, "{m:?}");
                prop_assert!(m.tensions_n.norm() >= t.tensions_n.norm() - 1e-9, "{m:?} against {t:?}");
            }
            let n = null_vector(&j);
            prop_assert!((j.transpose() * n).norm() < 1e-9 * n.norm().max(1.0));
            if t.force_error_n == 0.0 {
                prop_assert!((cable_force(&j, &t.tensions_n) - f).norm() < 1e-9, "{t:?}");
            } else {
                // None existed: no lambda puts every cable inside the bounds.
                let tp = pseudo_inverse(&j, &f).expect("rank").tensions_n;
                let nn = n / n.norm();
                let found = (-4000..=4000).map(|k| k as f64 * 0.1).any(|l| {
                    (tp + nn * l).iter().all(|&v| (min..=max).contains(&v))
                });
                prop_assert!(!found, "feasible tensions exist but were not found: {t:?}");
            }
        }
    }

    /// The reference: `min |-J^T T - f|^2` over `lo <= T <= hi`, solved by clarabel (an
    /// interior-point solver nobody here wrote), in units of 100 N so that its tolerances
    /// reach well below 1e-6 N.
    fn reference_closest(j: &Jacobian, f: &Vec3, lo: &Vec4, hi: &Vec4) -> Vec4 {
        use clarabel::algebra::CscMatrix;
        use clarabel::solver::{DefaultSettingsBuilder, DefaultSolver, IPSolver, NonnegativeConeT, SolverStatus};
        const UNIT: f64 = 100.0;
        let a = -j.transpose();
        let p = a.transpose() * a;
        let q = -(a.transpose() * (f / UNIT));
        let rows = |m: &nalgebra::Matrix4<f64>| -> [[f64; 4]; 4] {
            std::array::from_fn(|r| std::array::from_fn(|c| m[(r, c)]))
        };
        // The upper triangle of P, as clarabel takes it.
        let p = CscMatrix::from(&rows(&p.upper_triangle()));
        let mut box_rows = [[0.0; 4]; 8];
        let mut b = [0.0; 8];
        for i in 0..4 {
            (box_rows[i][i], b[i]) = (1.0, hi[i] / UNIT);
            (box_rows[4 + i][i], b[4 + i]) = (-1.0, -lo[i] / UNIT);
        }
        let settings = DefaultSettingsBuilder::default()
            .verbose(false)
            .tol_gap_abs(1e-14)
            .tol_gap_rel(1e-14)
            .tol_feas(1e-13)
            .tol_ktratio(1e-12)
            .max_iter(400)
            .build()
            .expect("settings");
        let mut solver = DefaultSolver::new(
            &p,
            q.as_slice(),
            &CscMatrix::from(&box_rows),
            &b,
            &[NonnegativeConeT(8)],
            settings,
        )
        .expect("a well-formed problem");
        solver.solve();
        assert!(
            matches!(
                solver.solution.status,
                SolverStatus::Solved | SolverStatus::AlmostSolved
            ),
            "clarabel: {:?}",
            solver.solution.status
        );
        Vec4::from_iterator(solver.solution.x.iter().map(|x| x * UNIT))
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(3000))]
        /// Over random positions, forces (most of them out of reach) and per-cable bounds (the
        /// rate-limited distribution's), the distribution's force is never farther from the
        /// request than the reference solver's closest force, and is that force to 1e-6 N
        /// unless it is nearer the request (then the reference is the less exact).
        #[test]
        fn the_closest_tensions_match_a_reference_solver_to_a_micronewton(
            x in 0.2..3.8f64, y in 0.2..3.8f64, z in 0.2..2.7f64,
            fx in -300.0..300.0f64, fy in -300.0..300.0f64, fz in -200.0..400.0f64,
            last in prop::array::uniform4(1.0..150.0f64),
            step in prop_oneof![Just(f64::INFINITY), 0.5..40.0f64],
        ) {
            let j = Frame::paper().jacobian(&Vec3::new(x, y, z)).expect("inside");
            let f = Vec3::new(fx, fy, fz);
            let (min, max) = (1.0, 150.0);
            let ours = rate_limited(&j, &f, min, max, step, Some(&Vec4::from(last))).expect("full rank");
            let lo = Vec4::from(last.map(|t| (t - step).clamp(min, max)));
            let hi = Vec4::from(last.map(|t| (t + step).clamp(min, max)));
            prop_assert!((0..4).all(|i| ours.tensions_n[i] >= lo[i] - 1e-9 && ours.tensions_n[i] <= hi[i] + 1e-9), "{ours:?} outside {lo:?}..{hi:?}");
            let reference = reference_closest(&j, &f, &lo, &hi);
            let (our_force, their_force) = (cable_force(&j, &ours.tensions_n), cable_force(&j, &reference));
            let (ours_off, theirs_off) = ((our_force - f).norm(), (their_force - f).norm());
            // The closest force is unique, and for any force F of the set |F - F*|^2 <=
            // |F - f|^2 - |F* - f|^2: a force no farther from the request than the reference's
            // is within the reference's own error of the closest. Along the face the distance
            // is flat to first order, so far from the request that error in the force is
            // about 1e-5 N for an objective exact to 1e-14 (seen: ours 1.2e-6 N from clarabel's
            // and 1.8e-12 N nearer the request). Where ours is farther (by rounding), it is
            // the reference's force to 1e-6 N.
            prop_assert!(
                (our_force - their_force).norm() < 1e-6 || ours_off <= theirs_off,
                "ours {our_force:?}, the reference's {their_force:?} (f = {f:?})"
            );
            prop_assert!(ours_off <= theirs_off + 1e-9);
            // The error reported is the force's: zero only where the force is the request.
            if ours.force_error_n == 0.0 {
                prop_assert!((our_force - f).norm() < 1e-9, "{ours:?}");
            } else {
                prop_assert!((ours.force_error_n - (our_force - f).norm()).abs() < 1e-9, "{ours:?}");
            }
        }
    }

    proptest! {
        /// The faster form of the search over all faces (faces' factors shared by their free
        /// cables) gives the face-by-face result bit for bit, and the active-set search gives
        /// a force as close to the request (to 1e-9 N, relative to the force) and the same
        /// force, on random positions, forces mostly out of reach, random boxes (narrow ones,
        /// as a rate limit makes, and points, included).
        #[test]
        fn the_closest_tensions_are_the_face_by_face_ones(
            x in 0.2..3.8f64, y in 0.2..3.8f64, z in 0.2..2.7f64,
            fx in -300.0..300.0f64, fy in -300.0..300.0f64, fz in -200.0..400.0f64,
            lo in prop::array::uniform4(0.0..150.0f64),
            width in prop::array::uniform4(prop_oneof![Just(0.0), 0.0..2.0f64, 0.0..150.0f64]),
        ) {
            let j = Frame::paper().jacobian(&Vec3::new(x, y, z)).expect("inside");
            let f = Vec3::new(fx, fy, fz);
            let (lo, hi) = (Vec4::from(lo), Vec4::from(std::array::from_fn::<f64, 4, _>(|i| lo[i] + width[i])));
            let reference = closest_face_by_face(&j, &f, &lo, &hi);
            let all_faces = closest_of_all_faces(&-j.transpose(), &f, &lo, &hi);
            prop_assert_eq!(all_faces.map(f64::to_bits), reference.map(f64::to_bits));
            // `closest`, and the active-set search on its own where it settles the problem.
            let searched = active_set_of(&j, &f, &lo, &hi);
            for ours in std::iter::once(closest(&j, &f, &lo, &hi)).chain(searched) {
                prop_assert!((0..4).all(|i| ours[i] >= lo[i] && ours[i] <= hi[i]), "{ours:?} outside {lo:?}..{hi:?}");
                let (our_force, their_force) = (cable_force(&j, &ours), cable_force(&j, &reference));
                let tolerance = 1e-9 * (1.0 + f.norm());
                prop_assert!((our_force - f).norm() <= (their_force - f).norm() + tolerance);
                prop_assert!((our_force - their_force).norm() <= 1e3 * tolerance, "ours {our_force:?}, face by face {their_force:?}");
            }
        }
    }

    /// The active-set search finds a minimum on its own (without the search over all faces,
    /// whose residual it matches) for random forces out of reach, from a few newtons to a
    /// bad candidate's meganewtons, anywhere in the workspace, in rate-limited boxes (some at
    /// the tension limits, some points): what makes [`closest`] fast. The search over all
    /// faces is there for what it does not settle.
    #[test]
    fn the_active_set_search_ends_by_itself_on_random_problems() {
        use rand::{Rng, SeedableRng};
        let frame = Frame::paper();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let (mut tried, mut found) = (0, 0);
        while tried < 5000 {
            let p = Vec3::new(
                rng.random_range(0.05..3.95),
                rng.random_range(0.05..3.95),
                rng.random_range(0.05..2.95),
            );
            let Some(j) = frame.jacobian(&p) else { continue };
            // Forces from a few newtons to far beyond any cable's reach (a bad candidate's).
            let scale = 10f64.powf(rng.random_range(0.0..6.0));
            let f = Vec3::new(
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
            ) * scale;
            let last = Vec4::from_fn(|_, _| {
                if rng.random_bool(0.3) {
                    1.0
                } else if rng.random_bool(0.2) {
                    150.0
                } else {
                    rng.random_range(1.0..150.0)
                }
            });
            let step = match rng.random_range(0..4) {
                0 | 1 => 20.0,
                2 => rng.random_range(0.01..40.0),
                // Every cable's range a point.
                _ => 0.0,
            };
            let (lo, hi) = (
                last.map(|t| (t - step).clamp(1.0, 150.0)),
                last.map(|t| (t + step).clamp(1.0, 150.0)),
            );
            let Some(d) = feasible_within(&j, &f, &lo, &hi, Choice::MinimumNorm) else {
                continue;
            };
            if d.force_error_n == 0.0 {
                continue;
            }
            tried += 1;
            let ours = active_set_of(&j, &f, &lo, &hi);
            found += usize::from(ours.is_some());
            if let Some(t) = ours {
                assert!(
                    (0..4).all(|i| lo[i] <= t[i] && t[i] <= hi[i]),
                    "{t:?} outside {lo:?}..{hi:?}"
                );
                let all = closest_of_all_faces(&-j.transpose(), &f, &lo, &hi);
                let (e1, e2) = ((cable_force(&j, &t) - f).norm(), (cable_force(&j, &all) - f).norm());
                assert!(
                    e1 <= e2 + 1e-9 * (1.0 + f.norm()),
                    "{e1} against {e2}: {p:?} {f:?} {lo:?} {hi:?}"
                );
            }
        }
        assert_eq!(found, tried, "the active set ended by itself {found} times in {tried}");
    }

    #[test]
    fn feasible_tensions_hold_a_sideways_push_that_the_pseudo_inverse_cannot() {
        let j = Frame::paper().jacobian(&Vec3::new(2.0, 2.0, 1.5)).expect("inside");
        let f = Vec3::new(20.0, 0.0, 5.0 * 9.81);
        let t = feasible(&j, &f, 1.0, 150.0).expect("rank");
        assert_eq!(t.force_error_n, 0.0);
        assert!(t.tensions_n.iter().all(|&v| v >= 1.0));
        // A force no pulling cable set can make (straight down) is infeasible and counted.
        let down = feasible(&j, &Vec3::new(0.0, 0.0, -50.0), 1.0, 150.0).expect("rank");
        assert!(down.force_error_n > 0.0);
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
