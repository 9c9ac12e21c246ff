//! Candidates in SIMD lanes: several episodes of one scenario that differ only in their gains
//! (and in the realisation of their realism: noise seed, payload) stepped together, one
//! episode per lane, so that one vector instruction advances [`LANES`] episodes.
//!
//! Each lane does the operations of the scalar tick (`plant_side`, `controller_side`, as
//! `episode::run_from` drives them with no faults and an unguarded plant) in the same order,
//! by calling the same functions (generic over `real::Real`, or `f64` ones called lane by
//! lane; what is left here is their assembly: a sum of two shared terms, the loads, stores
//! and masks), so each lane's [`Summary`] equals the
//! scalar episode's bit for bit; the tests hold them together over every choice the lanes
//! cover. Structure of arrays: every quantity is
//! an array of lanes (`[f64; W]`), and the loops over lanes are what the compiler vectorises;
//! the hottest functions (the Jacobian, the normal equations, `-J w` and `J^T t`, the
//! controllers' force with the fuzzy inference) load a quarter of the group at a time into
//! four-lane vectors (`simd::F4`) and keep its intermediates in registers.
//! What the lanes share is computed once: the path and disturbance (`episode::Reference`), the
//! Kalman filter's covariance and gain (they do not depend on the measurements), the loops'
//! ring positions.
//!
//! A lane that diverges stops counting and keeps the books of its last step, as the scalar run
//! stops. A lane whose forward-kinematics fit fails keeps its last estimate, as the scalar
//! estimator does; with the Kalman filter it leaves the shared covariance (it skipped a
//! correction) and steps one of its own. A lane that meets what the lanes do not model (a fit
//! that fails on the first tick, or with the filtered difference, which then spans the missed
//! ticks) is handed back, and [`run`] runs it on the scalar path. A scenario the lanes do not
//! cover ([`supports`]) runs on the scalar path.

// Lanes are indexed: `x[c][l]` loops over lanes are what vectorises.
#![allow(clippy::needless_range_loop)]

use crate::activity;
use crate::controller::{self, AnyController, ControllerSpec, Switching};
use crate::dynamics::{self, Plant, PlantParams, State};
use crate::episode::{self, Reference, Summary};
use crate::fuzzy::FuzzySystem;
use crate::kinematics::{self, FK_MAX_ITERATIONS, Frame};
use crate::law;
use crate::metrics;
use crate::realism::{self, DelayLine, Sensing};
use crate::scenario::Scenario;
use crate::sensing::{self, EstimatorKind, Kalman, KalmanSettings, PositionEstimator};
use crate::simd::{self, F4, M4};
use crate::tension::{self, TensionMethod};
use crate::trajectory::Waypoint;
use crate::{Vec3, Vec4};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

/// Episodes per lane group: four AVX-512 registers (eight AVX2 ones) per quantity, enough
/// independent work to keep the dividers and the floating-point units busy.
pub const LANES: usize = 32;

/// A lane vector.
type L<const W: usize> = [f64; W];
/// Three lane vectors: x, y, z.
type L3<const W: usize> = [L<W>; 3];
/// Four lane vectors: one per cable.
type L4<const W: usize> = [L<W>; 4];
/// The cable Jacobian of each lane: `j[i][c]`, cable i, axis c.
type LJ<const W: usize> = [L3<W>; 4];

/// The summaries of `scenarios`' episodes, each equal to
/// `episode::run_from(scenario, reference).summary()`. Scenarios that [`supports`] covers and
/// that differ from the first only in their gains and realisation run in lane groups; the
/// rest, and lanes handed back, run on the scalar path.
pub fn run(scenarios: &[Scenario], reference: &Reference) -> Vec<Summary> {
    lanes_or_scalar(scenarios, reference, None)
        .into_iter()
        .map(|ending| match ending {
            Ending::Ran(summary) => summary,
            // Without a cutoff no lane is cut.
            Ending::Cut(partial) => partial.summary,
        })
        .collect()
}

/// How often a cutoff is consulted, in steps.
pub const CUTOFF_EVERY: u64 = 100;

/// What a tuner says, every [`CUTOFF_EVERY`] steps, about a group's lanes: called with
/// `(first, lanes, stop)`, where `lanes[l]` is what the episode `first + l` of the scenarios
/// given to [`run_with_cutoff`] would end with if its group stopped now (`None`: handed back
/// to the scalar path), it sets `stop[l]` for the lanes to cut. Cutting a lane that has ended
/// does nothing.
pub type Cutoff<'a> = dyn Fn(usize, &[Option<Ending>], &mut [bool]) + Sync + 'a;

/// How a lane's episode ended.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Ending {
    /// It ran its course (all its steps, or until it diverged): its summary, as the scalar
    /// episode's.
    Ran(Summary),
    /// A cutoff stopped it, or (shown to a cutoff) it is still running: its books so far.
    Cut(Partial),
}

impl Ending {
    /// The steps the lane ran.
    pub fn steps_run(&self) -> u64 {
        match self {
            Ending::Ran(summary) => summary.steps_run,
            Ending::Cut(partial) => partial.summary.steps_run,
        }
    }
}

/// A lane's books after `summary.steps_run` steps: enough to bound what its summary would
/// have been.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Partial {
    /// As if the run had ended now, not diverged.
    pub summary: Summary,
    /// The sum of the squared error norms so far, m^2 (the RMSE's numerator).
    pub sum_sq_m2: f64,
}

/// [`run`], with `cutoff` consulted every [`CUTOFF_EVERY`] steps of each lane group: a lane it
/// cuts stops counting, and a group whose lanes have all ended or been cut stops. The lanes
/// are as [`run`] runs them, so what is not cut ran exactly as [`run`] gives it. What runs on
/// the scalar path is not cut.
pub fn run_with_cutoff(scenarios: &[Scenario], reference: &Reference, cutoff: &Cutoff) -> Vec<Ending> {
    lanes_or_scalar(scenarios, reference, Some(cutoff))
}

fn lanes_or_scalar(scenarios: &[Scenario], reference: &Reference, cutoff: Option<&Cutoff>) -> Vec<Ending> {
    let scalar = |s: &Scenario| Ending::Ran(episode::run_from(s, reference).summary());
    let Some(first) = scenarios.first() else {
        return Vec::new();
    };
    if !supports(first) || !reference.fits(first) || !scenarios.iter().all(|s| compatible(first, s)) {
        return scenarios.iter().map(scalar).collect();
    }
    let mut out = Vec::with_capacity(scenarios.len());
    for (g, chunk) in scenarios.chunks(LANES).enumerate() {
        // A short group is padded with copies of its last scenario (their results are dropped);
        // one of at most a quarter or half a group runs in a narrow or half-width group.
        let group = Lanes {
            first: g * LANES,
            real: chunk.len(),
            cutoff,
        };
        let endings: Vec<Option<Ending>> = if chunk.len() <= NARROW {
            run_part::<NARROW>(&padded(chunk), reference, group).to_vec()
        } else if chunk.len() <= HALF {
            run_part::<HALF>(&padded(chunk), reference, group).to_vec()
        } else {
            run_group(&padded(chunk), reference, group).to_vec()
        };
        for (s, ending) in chunk.iter().zip(endings) {
            out.push(ending.unwrap_or_else(|| scalar(s)));
        }
    }
    out
}

/// What a group is told besides its scenarios: which episode its first lane is, how many of
/// its lanes are not padding, and the cutoff to consult.
#[derive(Clone, Copy)]
struct Lanes<'c> {
    first: usize,
    real: usize,
    cutoff: Option<&'c Cutoff<'c>>,
}

impl Lanes<'_> {
    /// The second half of a group split in two.
    fn second_half(self, width: usize) -> Self {
        Self {
            first: self.first + width,
            real: self.real.saturating_sub(width),
            ..self
        }
    }
}

/// Half a lane group: what a processor without AVX-512 runs at a time, and the group of a
/// batch too small to fill a whole one.
pub const HALF: usize = LANES / 2;

/// The narrowest group: two four-lane vectors per quantity. On the paper's plant as fast per
/// lane as a half group, so where lanes idle beside longer runs (the tuner's cut candidates)
/// it wastes less ([`group_size`]).
pub const NARROW: usize = LANES / 4;

/// `lanes` (at least one, at most `W`), padded to `W` lanes with copies of the last.
fn padded<const W: usize>(lanes: &[Scenario]) -> [Scenario; W] {
    std::array::from_fn(|l| lanes[l.min(lanes.len() - 1)])
}

/// A group narrower than [`LANES`]: with AVX-512 where the processor has it.
fn run_part<const W: usize>(lanes: &[Scenario; W], reference: &Reference, group: Lanes) -> [Option<Ending>; W] {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx512f") {
        // SAFETY: the processor has the feature the function is compiled for.
        return unsafe { run_avx512(lanes, reference, group) };
    }
    Group::<W>::new(lanes, reference).run(group)
}

/// How many of a batch's episodes to hand [`run`] or [`run_with_cutoff`] at a time (a call per
/// group, the calls spread over threads) when they come in runs of `per` that are best kept in
/// one group (a tuning candidate's realisations, which then bound its score together): the
/// whole runs a group holds, or the group where a run does not fit in one.
///
/// A group steps until its last lane ends, so the narrower the group, the less its lanes idle
/// beside longer runs; but what a tick does once for all lanes (with encoders: the Kalman
/// filter's covariance and gain, the forward kinematics' iterations) is shared by fewer.
/// Measured on an AVX2 Zen 3 (CHANGELOG.md, lab notebook, "Eight lanes"): on the paper's plant, read
/// without encoders, [`NARROW`] groups take as long per lane as [`HALF`] ones and the paper's
/// tuning budget 14% less time; on the realistic plant, with encoders, they take 22% more
/// instructions per lane and a tuning about 7% more time. So [`NARROW`] for a scenario read
/// without encoders where a narrow group holds whole runs and fills its lanes as fully as a
/// half one (runs of 1, 2, 4, 6, 7 or 8), [`HALF`] otherwise. (Measured on the ideal plant
/// only; the rule takes any plant read without encoders, winches and delay included, alike.
/// On a Zen 4 with AVX-512, in a noisy hour, the paper's budget took 11.2-11.9 s in narrow
/// groups and 11.9-12.9 s in half ones.)
pub fn group_size(scenario: &Scenario, per: usize) -> usize {
    let per = per.max(1);
    // The episodes a group of `w` lanes takes: its whole runs, or itself.
    let whole = |w: usize| if per <= w { w / per * per } else { w };
    let (narrow, half) = (whole(NARROW), whole(HALF));
    let truth = matches!(scenario.realism.sensing, Sensing::Truth);
    // `narrow / NARROW >= half / HALF`, the shares of the lanes filled.
    if truth && per <= NARROW && narrow * HALF >= half * NARROW {
        narrow
    } else {
        half
    }
}

/// One lane group's episodes, with the widest vectors the processor has (the same operations
/// either way: only how many lanes one instruction holds differs).
fn run_group(lanes: &[Scenario; LANES], reference: &Reference, group: Lanes) -> [Option<Ending>; LANES] {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx512f") {
        // SAFETY: the processor has the feature the function is compiled for.
        return unsafe { run_avx512(lanes, reference, group) };
    }
    // In AVX2's sixteen registers a group of 32 spills: two halves run one after the other
    // (9.5 against 7.4 million instructions per episode on the paper's plant).
    let mut out = [None; LANES];
    for (half, endings) in out.chunks_mut(HALF).enumerate() {
        let lanes: [Scenario; HALF] = std::array::from_fn(|l| lanes[half * HALF + l]);
        let group = if half == 0 { group } else { group.second_half(HALF) };
        endings.copy_from_slice(&Group::<HALF>::new(&lanes, reference).run(group));
    }
    out
}

/// A group of `W` lanes compiled for AVX-512.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
fn run_avx512<const W: usize>(lanes: &[Scenario; W], reference: &Reference, group: Lanes) -> [Option<Ending>; W] {
    Group::<W>::new(lanes, reference).run(group)
}

/// Whether the lanes cover `scenario`: the fuzzy PID or the robust fuzzy PID with any switching
/// law and the paper's evenly spaced memberships, any of the tension distributions,
/// any plant (friction, RK4 and substeps included), and any realism.
pub fn supports(scenario: &Scenario) -> bool {
    let controller = match scenario.controller {
        ControllerSpec::FuzzyPid { fuzzy, .. } => fuzzy.has_lanes(),
        ControllerSpec::RobustFuzzyPid { fuzzy, .. } => fuzzy.has_lanes(),
        ControllerSpec::Pid { .. } => false,
    };
    controller
        // What the scalar run refuses to start (an estimator's bad settings) it reports as
        // unusable: that is the scalar path's to say.
        && crate::controller_side::ControllerSide::new(scenario).is_ok()
        && crate::plant_side::PlantSide::new(
            scenario,
            &crate::safety::SafetySettings::UNGUARDED,
            &crate::fault::Schedule::default(),
        )
        .is_ok()
}

/// Whether `b` differs from `a` only in what lanes may differ in: the gains, and the noise
/// seed and payload of the realism.
fn compatible(a: &Scenario, b: &Scenario) -> bool {
    let gains = a.controller.fuzzy_gains().unwrap_or_default();
    let normalised = Scenario {
        controller: b.controller.with_gains(gains),
        realism: crate::realism::Realism {
            seed: a.realism.seed,
            payload_factor: a.realism.payload_factor,
            ..b.realism
        },
        ..*b
    };
    normalised == *a
}

// Loops rather than `array::map`, which the compiler leaves as calls here.
#[inline(always)]
fn lanes<const W: usize>(f: impl Fn(usize) -> f64) -> L<W> {
    let mut out = [0.0; W];
    for (l, o) in out.iter_mut().enumerate() {
        *o = f(l);
    }
    out
}

#[inline(always)]
fn each3<const W: usize>(f: impl Fn(usize) -> L<W>) -> L3<W> {
    let mut out = [[0.0; W]; 3];
    for (c, o) in out.iter_mut().enumerate() {
        *o = f(c);
    }
    out
}

#[inline(always)]
fn each4<const W: usize>(f: impl Fn(usize) -> L<W>) -> L4<W> {
    let mut out = [[0.0; W]; 4];
    for (i, o) in out.iter_mut().enumerate() {
        *o = f(i);
    }
    out
}

/// Whether any lane is true (`contains(&true)` was left as a loop over bytes).
#[inline(always)]
fn any<const W: usize>(mask: &[bool; W]) -> bool {
    mask.iter().fold(false, |a, &b| a | b)
}

#[inline(always)]
fn splat3<const W: usize>(v: &Vec3) -> L3<W> {
    [[v.x; W], [v.y; W], [v.z; W]]
}

/// The unit vectors (`Frame::jacobian`) and lengths (`Frame::cable_lengths`) at `p`, into `j`
/// and `len`; a lane is false in `ok` where `p` sits on an anchor. (Written in place: returned
/// by value, these kilobytes were copied with memcpy every step.)
#[inline(always)]
fn jacobian<const W: usize>(frame: &Frame, p: &L3<W>, j: &mut LJ<W>, len: &mut L4<W>, ok: &mut [bool; W]) {
    for q in quarters::<W>() {
        let p = [F4::load(&p[0], q), F4::load(&p[1], q), F4::load(&p[2], q)];
        // Off the anchors: no cable shorter than the shortest length.
        let mut free = M4::all();
        for (i, a) in frame.anchors_m.iter().enumerate() {
            let (unit, length) = kinematics::cable(a, &p);
            length.store(&mut len[i], q);
            for c in 0..3 {
                unit[c].store(&mut j[i][c], q);
            }
            free = free & kinematics::off_anchor(length);
        }
        free.store(ok, q);
    }
}

/// Whether the law can act on each lane's position `p` and velocity `v` (`law::usable`).
#[inline(always)]
fn usable_states<const W: usize>(p: &L3<W>, v: &L3<W>) -> [bool; W] {
    let mut ok = [true; W];
    for q in quarters::<W>() {
        let at = |x: &L3<W>| -> [F4; 3] { std::array::from_fn(|c| F4::load(&x[c], q)) };
        law::usable(&at(p), &at(v)).store(&mut ok, q);
    }
    ok
}

/// The plant's semi-implicit Euler step of every lane (`Plant::step`, one substep): the cables'
/// force `-cable`, the `disturbance_n`, the `friction` of a plant that has it and
/// `gravity_m_s2` on each lane's mass, over `dt`.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn plant_step<const W: usize>(
    p: &mut L3<W>,
    v: &mut L3<W>,
    mass_kg: &L<W>,
    cable: &L3<W>,
    disturbance_n: &Vec3,
    friction: Option<&PlantParams>,
    gravity_m_s2: f64,
    dt: f64,
) {
    let mut force: L3<W> = each3(|c| lanes(|l| -cable[c][l] + disturbance_n[c]));
    if let Some(plant) = friction {
        for c in 0..3 {
            for l in 0..W {
                force[c][l] += dynamics::friction(v[c][l], plant.viscous_n_s_m[c], plant.coulomb_n[c]);
            }
        }
    }
    for l in 0..W {
        for c in 0..3 {
            let a = dynamics::acceleration(c, force[c][l], mass_kg[l], gravity_m_s2);
            (p[c][l], v[c][l]) = dynamics::euler(p[c][l], v[c][l], a, dt);
        }
    }
}

/// The plant's step of every lane in turn through the scalar plant (`Plant::step`), for the
/// integrators [`plant_step`] does not write in lanes (RK4, substeps: each needs the cables'
/// geometry again within the tick); `ok` false where a lane's step failed (an anchor reached).
#[inline(never)]
fn plant_step_in_turn<const W: usize>(
    scenario: &Scenario,
    p: &mut L3<W>,
    v: &mut L3<W>,
    mass_kg: &L<W>,
    applied: &L4<W>,
    disturbance_n: &Vec3,
    ok: &mut [bool; W],
) {
    for l in 0..W {
        let params = PlantParams {
            mass_kg: mass_kg[l],
            ..scenario.plant
        };
        let state = State {
            position_m: Vec3::from_fn(|c, _| p[c][l]),
            velocity_m_s: Vec3::from_fn(|c, _| v[c][l]),
        };
        let mut plant = Plant::new(
            scenario.frame,
            params,
            scenario.integrator,
            scenario.plant_substeps,
            state,
        );
        let tensions = Vec4::from_fn(|i, _| applied[i][l]);
        ok[l] &= plant.step(&tensions, disturbance_n, scenario.dt_s).is_ok();
        for c in 0..3 {
            (p[c][l], v[c][l]) = (plant.state.position_m[c], plant.state.velocity_m_s[c]);
        }
    }
}

/// `Frame::forward_kinematics` of every lane from its last fit `fit` (in place) to the cable
/// lengths `lengths`, stepping until each lane converges or fails (a lane not `alive` is not
/// waited for); `j` and `len` are its scratch. True where a lane's fit converged; a lane
/// whose fit failed keeps the fit of its last step.
#[inline(always)]
fn fit_lanes<const W: usize>(
    frame: &Frame,
    lengths: &L4<W>,
    alive: &[bool; W],
    fit: &mut L3<W>,
    j: &mut LJ<W>,
    len: &mut L4<W>,
) -> [bool; W] {
    let mut done = [false; W];
    let mut failed = [false; W];
    let mut ok = [true; W];
    for _ in 1..=FK_MAX_ITERATIONS {
        jacobian(frame, fit, j, len, &mut ok);
        let (mut dp, mut regular) = ([[0.0; W]; 3], [true; W]);
        for q in quarters::<W>() {
            let at_p = std::array::from_fn(|i| F4::load(&len[i], q));
            let measured = std::array::from_fn(|i| F4::load(&lengths[i], q));
            let (step, ok) = kinematics::gauss_newton_step(&load_j(j, q), &at_p, &measured);
            ok.store(&mut regular, q);
            for c in 0..3 {
                step[c].store(&mut dp[c], q);
            }
        }
        // Without branches, so that it vectorises: a lane that has converged or failed keeps
        // its fit; one whose Jacobian lost rank fails; the others step, and fail on a step
        // that is not finite, or converge on one below the tolerance.
        for l in 0..W {
            let active = !(done[l] | failed[l]);
            let steps = active & ok[l] & regular[l];
            for c in 0..3 {
                let moved = fit[c][l] + dp[c][l];
                fit[c][l] = if steps { moved } else { fit[c][l] };
            }
            let (fails, converges) = kinematics::fk_step_verdict(&[dp[0][l], dp[1][l], dp[2][l]]);
            failed[l] |= (active & !steps) | (steps & fails);
            done[l] |= steps & converges;
        }
        let mut pending = [false; W];
        for l in 0..W {
            pending[l] = !(done[l] | failed[l]) & alive[l];
        }
        if !any(&pending) {
            break;
        }
    }
    done
}

/// The starts of a group's quarters: `W` lanes as [`F4`]s.
#[inline(always)]
fn quarters<const W: usize>() -> impl Iterator<Item = usize> {
    const { assert!(W.is_multiple_of(simd::WIDTH), "a lane group is a whole number of F4s") };
    (0..W).step_by(simd::WIDTH)
}

/// The Jacobian's entries `j[i][c]` of one quarter.
#[inline(always)]
fn load_j<const W: usize>(j: &LJ<W>, q: usize) -> [[F4; 3]; 4] {
    std::array::from_fn(|i| std::array::from_fn(|c| F4::load(&j[i][c], q)))
}

/// `kinematics::solve_normal`, per lane: `(J^T J)^-1 f` and whether `J^T J` was regular.
#[inline(always)]
fn solve_normal_equations<const W: usize>(j: &LJ<W>, f: &L3<W>) -> (L3<W>, [bool; W]) {
    let mut out = [[0.0; W]; 3];
    let mut ok = [true; W];
    for q in quarters::<W>() {
        let f = [F4::load(&f[0], q), F4::load(&f[1], q), F4::load(&f[2], q)];
        let (x, regular) = kinematics::solve_normal(&load_j(j, q), &f);
        regular.store(&mut ok, q);
        for c in 0..3 {
            x[c].store(&mut out[c], q);
        }
    }
    (out, ok)
}

/// `-J w` per lane (`kinematics::j_times`, negated): the pseudo-inverse tensions.
#[inline(always)]
fn minus_j_times<const W: usize>(j: &LJ<W>, w: &L3<W>, out: &mut L4<W>) {
    for q in quarters::<W>() {
        let w = [F4::load(&w[0], q), F4::load(&w[1], q), F4::load(&w[2], q)];
        let t = kinematics::j_times(&load_j(j, q), &w);
        for i in 0..4 {
            (-t[i]).store(&mut out[i], q);
        }
    }
}

/// `J^T t` per lane (`kinematics::jt_times`).
#[inline(always)]
fn jt_times<const W: usize>(j: &LJ<W>, t: &L4<W>) -> L3<W> {
    let mut out = [[0.0; W]; 3];
    for q in quarters::<W>() {
        let t = [
            F4::load(&t[0], q),
            F4::load(&t[1], q),
            F4::load(&t[2], q),
            F4::load(&t[3], q),
        ];
        let f = kinematics::jt_times(&load_j(j, q), &t);
        for c in 0..3 {
            f[c].store(&mut out[c], q);
        }
    }
    out
}

/// `tension::null_vector` per lane.
#[inline(always)]
fn null_vector<const W: usize>(j: &LJ<W>) -> L4<W> {
    let mut n = [[0.0; W]; 4];
    for q in quarters::<W>() {
        let v = crate::tension::null_of(&load_j(j, q));
        for i in 0..4 {
            v[i].store(&mut n[i], q);
        }
    }
    n
}

/// The lane's Jacobian as the scalar code holds it.
fn jacobian_of<const W: usize>(j: &LJ<W>, l: usize) -> crate::kinematics::Jacobian {
    crate::kinematics::Jacobian::from_fn(|i, c| j[i][c][l])
}

/// The distributions of `tension`, per lane, into `out` (`last`: the last command's tensions,
/// for the rate-limited one); false in the mask where `J` lost rank (no distribution).
#[inline(always)]
fn distribute<const W: usize>(
    method: &TensionMethod,
    j: &LJ<W>,
    f: &L3<W>,
    last: Option<&L4<W>>,
    alive: &[bool; W],
    out: &mut L4<W>,
) -> [bool; W] {
    let (w, ok) = solve_normal_equations(j, f);
    let (lo_n, hi_n, midpoint) = match *method {
        TensionMethod::PseudoInverse => {
            minus_j_times(j, &w, out);
            return ok;
        }
        TensionMethod::Feasible { min_n, max_n } => ([[min_n; W]; 4], [[max_n; W]; 4], false),
        TensionMethod::FeasibleMidpoint { min_n, max_n } => ([[min_n; W]; 4], [[max_n; W]; 4], true),
        TensionMethod::RateLimited {
            min_n,
            max_n,
            max_step_n,
        } => match last {
            Some(last) => {
                // Loops: `each4` of a closure was left as eight calls a step.
                let (mut lo, mut hi) = ([[0.0; W]; 4], [[0.0; W]; 4]);
                for i in 0..4 {
                    for l in 0..W {
                        (lo[i][l], hi[i][l]) = tension::step_bounds(last[i][l], max_step_n, min_n, max_n);
                    }
                }
                (lo, hi, false)
            }
            None => ([[min_n; W]; 4], [[max_n; W]; 4], false),
        },
    };
    let mut tp = [[0.0; W]; 4];
    minus_j_times(j, &w, &mut tp);
    let n = null_vector(j);
    let mut ok = ok;
    let mut infeasible = [false; W];
    for l in 0..W {
        let lane = |x: &L4<W>| [x[0][l], x[1][l], x[2][l], x[3][l]];
        let (t, usable, feasible) = tension::along_null(&lane(&tp), &lane(&n), &lane(&lo_n), &lane(&hi_n), midpoint);
        ok[l] &= usable;
        for i in 0..4 {
            out[i][l] = t[i];
        }
        infeasible[l] = !feasible;
    }
    for l in 0..W {
        if infeasible[l] && ok[l] && alive[l] {
            // No feasible tensions: the closest within the bounds, by the scalar solver (from the
            // lane's pseudo-inverse tensions and null vector, as `feasible_within` passes them).
            let t = crate::tension::closest_from(
                &jacobian_of(j, l),
                &Vec3::new(f[0][l], f[1][l], f[2][l]),
                &Vec4::from_fn(|i, _| lo_n[i][l]),
                &Vec4::from_fn(|i, _| hi_n[i][l]),
                &Vec4::from_fn(|i, _| tp[i][l]),
                &Vec4::from_fn(|i, _| n[i][l]),
            );
            for i in 0..4 {
                out[i][l] = t[i];
            }
        }
    }
    ok
}

/// The controllers of the lanes: the fuzzy PID of each lane's gains, and the robust one's
/// sliding term.
struct Controllers<const W: usize> {
    fuzzy: FuzzySystem,
    kp: L3<W>,
    ki: L3<W>,
    kd: L3<W>,
    ko: L3<W>,
    c: L3<W>,
    ks: L3<W>,
    /// `Some((switching, model mass))` for the robust fuzzy PID.
    robust: Option<(Switching, f64)>,
    integral_s: L3<W>,
    /// The super-twisting law's integral part.
    twist: L3<W>,
}

impl<const W: usize> Controllers<W> {
    /// The lanes' controllers: the first lane's law (the lanes differ only in their gains),
    /// each lane's gains and, with a bumpless start, its integrator as the scalar law
    /// preloads it.
    fn new(lanes: &[Scenario; W]) -> Self {
        let gains = lanes.map(|s| s.controller.fuzzy_gains().unwrap_or_default());
        let vector = |f: fn(&crate::gains::Gains) -> Vec3| -> L3<W> {
            [0, 1, 2].map(|a| std::array::from_fn(|l| f(&gains[l])[a]))
        };
        let (fuzzy, robust) = match lanes[0].controller {
            ControllerSpec::FuzzyPid { fuzzy, .. } => (fuzzy, None),
            ControllerSpec::RobustFuzzyPid {
                fuzzy,
                model_mass_kg,
                switching,
                ..
            } => (fuzzy, Some((switching, model_mass_kg))),
            ControllerSpec::Pid { .. } => (FuzzySystem::default(), None),
        };
        // The bumpless start's integrator, as the scalar law preloads it.
        let integrals = lanes.map(|s| match s.law().controller {
            AnyController::FuzzyPid(c) => c.integral_s(),
            AnyController::RobustFuzzyPid(c) => c.inner.integral_s(),
            AnyController::Pid(_) => Vec3::zeros(),
        });
        Controllers {
            fuzzy,
            kp: vector(|g| g.kp),
            ki: vector(|g| g.ki),
            kd: vector(|g| g.kd),
            ko: vector(|g| g.ko),
            c: vector(|g| g.c),
            ks: vector(|g| g.ks),
            robust,
            integral_s: [0, 1, 2].map(|a| std::array::from_fn(|l| integrals[l][a])),
            twist: [[0.0; W]; 3],
        }
    }

    /// `AnyController::force` of the lanes of quarter `q` (from lane `q`), the three axes side
    /// by side in registers.
    #[inline(always)]
    fn force4(&mut self, q: usize, e: [F4; 3], edot: [F4; 3], dt_s: f64) -> [F4; 3] {
        let at = |x: &L3<W>| -> [F4; 3] { std::array::from_fn(|a| F4::load(&x[a], q)) };
        let (kp, kd, ki, ko) = (at(&self.kp), at(&self.kd), at(&self.ki), at(&self.ko));
        let x: [(F4, F4); 3] = std::array::from_fn(|a| controller::fuzzy_inputs(kp[a], kd[a], e[a], edot[a]));
        // `supports` admits only systems with the lanes' form.
        let y = self.fuzzy.infer4(x.map(|x| x.0), x.map(|x| x.1));
        let dt = F4::splat(dt_s);
        let mut f = y;
        for a in 0..3 {
            let mut integral = F4::load(&self.integral_s[a], q);
            f[a] = controller::fuzzy_pid_output(y[a], &mut integral, ko[a], ki[a], dt);
            integral.store(&mut self.integral_s[a], q);
        }
        if let Some((switching, mass)) = self.robust {
            let (c, ks) = (at(&self.c), at(&self.ks));
            for a in 0..3 {
                let twist = controller::twist_after(&switching, F4::load(&self.twist[a], q), c[a], e[a], edot[a], dt_s);
                twist.store(&mut self.twist[a], q);
                f[a] = f[a] + controller::sliding_term(&switching, ks[a], c[a], e[a], edot[a], mass, twist);
            }
        }
        f
    }

    /// `AnyController::force` per lane, a quarter at a time ([`Controllers::force4`]).
    #[inline(always)]
    fn force(&mut self, e: &L3<W>, edot: &L3<W>, dt_s: f64) -> L3<W> {
        let mut f = [[0.0; W]; 3];
        for q in quarters::<W>() {
            let at = |x: &L3<W>| -> [F4; 3] { std::array::from_fn(|a| F4::load(&x[a], q)) };
            let out = self.force4(q, at(e), at(edot), dt_s);
            for a in 0..3 {
                out[a].store(&mut f[a], q);
            }
        }
        f
    }
}

/// The encoders, their noise and the controller's estimator, per lane.
struct Encoders<'a, const W: usize> {
    resolution_m: f64,
    noise: [Noise<'a>; W],
    /// The estimator's last fit (the warm start of the next), metres.
    fit_m: L3<W>,
    /// The filtered difference's velocity, m/s.
    velocity_m_s: L3<W>,
    /// The position and velocity the controllers go by this tick.
    seen_p: L3<W>,
    seen_v: L3<W>,
    /// `PositionEstimator`'s filter share (the filtered difference).
    alpha: f64,
    dt_s: f64,
    first_fit: bool,
    kalman: Option<KalmanLanes<W>>,
}

/// Where a lane's encoder noise comes from.
enum Noise<'a> {
    None,
    /// Drawn once for the realisation (`Reference::with_noise`), per tick and cable.
    Table(&'a [[f64; 4]]),
    /// Drawn tick by tick, as the sensor draws it.
    Live(Normal<f64>, Box<ChaCha8Rng>),
}

/// The Kalman filters of the lanes: one state per lane and axis, one covariance for all but
/// the lanes whose fit failed on some tick (their filter skipped a correction the others
/// made): those step a covariance of their own, as their scalar filter does.
struct KalmanLanes<const W: usize> {
    shared: Kalman,
    /// The filter (for its covariance) of each lane that left the shared one.
    own: [Option<Kalman>; W],
    any_own: bool,
    /// `x[a][r][l]`: axis a, component r (position, velocity, bias), lane l.
    x: [L3<W>; 3],
    h: f64,
    /// The force model (`realism::ForceModel`): the commands through the delay and the lag.
    delay: DelayLine<L3<W>>,
    lag_share: f64,
    force_n: L3<W>,
    inv_mass: f64,
    gravity_m_s2: Vec3,
}

impl<'a, const W: usize> Encoders<'a, W> {
    /// The lanes' encoders and estimator as the first lane's realism and estimator set them
    /// up (each lane with the noise of its own seed), or `None` where the controllers read the
    /// true state.
    fn new(lanes: &[Scenario; W], reference: &'a Reference) -> Option<Self> {
        let s = &lanes[0];
        let Sensing::Encoders {
            resolution_m,
            noise_m,
            velocity_cutoff_hz,
        } = s.realism.sensing
        else {
            return None;
        };
        let start = s.initial.position_m;
        Some(Encoders {
            resolution_m,
            noise: std::array::from_fn(|l| Noise::of(lanes[l].realism.seed, noise_m, s.steps, reference)),
            fit_m: splat3(&start),
            velocity_m_s: [[0.0; W]; 3],
            seen_p: [[0.0; W]; 3],
            seen_v: [[0.0; W]; 3],
            alpha: PositionEstimator::filter_share(velocity_cutoff_hz, s.dt_s),
            dt_s: s.dt_s,
            first_fit: true,
            kalman: match s.estimator {
                EstimatorKind::Difference => None,
                EstimatorKind::Kalman { accel_noise_m_s2 } => Some(KalmanLanes::new(
                    s,
                    KalmanSettings {
                        accel_noise_m_s2,
                        position_noise_m: KalmanSettings::position_noise_for(resolution_m, noise_m),
                    },
                )),
            },
        })
    }
}

impl<const W: usize> Encoders<'_, W> {
    /// `Sensor::read` of the true `lengths`, in place: the noise of tick `k`, then the counts.
    #[inline(always)]
    fn read(&mut self, k: u64, lengths: &mut L4<W>) {
        for (l, noise) in self.noise.iter_mut().enumerate() {
            match noise {
                Noise::None => {}
                Noise::Table(draws) => {
                    for (length, draw) in lengths.iter_mut().zip(&draws[k as usize]) {
                        length[l] += draw;
                    }
                }
                Noise::Live(normal, rng) => {
                    for length in lengths.iter_mut() {
                        length[l] += normal.sample(rng.as_mut());
                    }
                }
            }
        }
        if self.resolution_m != 0.0 {
            let res = self.resolution_m;
            *lengths = each4(|i| lanes(|l| sensing::count(lengths[i][l], res)));
        }
    }

    /// `PositionEstimator::update` of every lane from this tick's fit (`first`: the first
    /// tick's; `missed`: the lanes whose fit failed, which kept their last; `last_fit`: the
    /// filtered difference's fit of the last tick), into `seen_p` and `seen_v`.
    #[inline(always)]
    fn estimate(&mut self, first: bool, missed: &[bool; W], last_fit: Option<L3<W>>) {
        let fit = &self.fit_m;
        match self.kalman.as_mut() {
            Some(kf) if first => {
                kf.shared.reset(Vec3::zeros());
                for a in 0..3 {
                    kf.x[a] = [fit[a], [0.0; W], [0.0; W]];
                }
                (self.seen_p, self.seen_v) = (*fit, [[0.0; W]; 3]);
            }
            Some(kf) => kf.correct(fit, missed, &mut self.seen_p, &mut self.seen_v),
            None => {
                if let Some(last) = last_fit.filter(|_| !first) {
                    // `PositionEstimator::update` with no missed update (`missed = 0`): a lane whose
                    // fit failed was handed back.
                    let elapsed_s = sensing::elapsed_s(0, self.dt_s);
                    for c in 0..3 {
                        for l in 0..W {
                            let v = self.velocity_m_s[c][l];
                            self.velocity_m_s[c][l] =
                                sensing::filtered_velocity(v, fit[c][l], last[c][l], elapsed_s, self.alpha);
                        }
                    }
                }
                (self.seen_p, self.seen_v) = (*fit, self.velocity_m_s);
            }
        }
    }
}

impl<'a> Noise<'a> {
    /// The noise of the encoders of seed `seed` and noise `noise_m` over `steps` ticks: from
    /// `reference`'s table where it holds them, drawn live otherwise.
    fn of(seed: u64, noise_m: f64, steps: u64, reference: &'a Reference) -> Self {
        match realism::noise_source(seed, noise_m) {
            None => Noise::None,
            Some((normal, rng)) => match reference.noise_for(seed, noise_m) {
                Some(table) if table.len() >= steps as usize => Noise::Table(table),
                _ => Noise::Live(normal, Box::new(rng)),
            },
        }
    }
}

impl<const W: usize> KalmanLanes<W> {
    /// The lanes' filters at the start of scenario `s`, with `settings`: the shared covariance
    /// from the start, the force model holding the weight.
    fn new(s: &Scenario, settings: KalmanSettings) -> Self {
        let r = &s.realism;
        let weight_n = s.weight_n();
        let model = realism::ForceModel::new(r, s.controller_mass_kg(), weight_n, s.dt_s);
        KalmanLanes {
            shared: Kalman::new(settings, s.dt_s, s.initial.position_m),
            own: [None; W],
            any_own: false,
            x: [[[0.0; W]; 3]; 3],
            h: s.dt_s,
            delay: DelayLine::new(r.delay_ticks, splat3(&weight_n)),
            lag_share: model.lag_share,
            force_n: splat3(&model.force_n),
            inv_mass: model.inv_mass,
            gravity_m_s2: model.gravity_m_s2,
        }
    }
}

impl<const W: usize> KalmanLanes<W> {
    /// The correction of every lane by its fit `fit`, with the shared gain, into `seen_p` and
    /// `seen_v`; lane by lane ([`correct_apart`]) where a lane `missed` its fit or has a
    /// covariance of its own.
    #[inline(always)]
    fn correct(&mut self, fit: &L3<W>, missed: &[bool; W], seen_p: &mut L3<W>, seen_v: &mut L3<W>) {
        let g = self.shared.gain();
        if any(missed) | self.any_own {
            correct_apart(self, fit, &g, missed, seen_p, seen_v);
            return;
        }
        let gain = [g[0], g[1], g[2]];
        for a in 0..3 {
            for l in 0..W {
                let mut x = [self.x[a][0][l], self.x[a][1][l], self.x[a][2][l]];
                sensing::correct_axis(&mut x, &gain, fit[a][l]);
                for r in 0..3 {
                    self.x[a][r][l] = x[r];
                }
            }
        }
        self.shared.correct_covariance(&g);
        for a in 0..3 {
            seen_p[a] = self.x[a][0];
            seen_v[a] = self.x[a][1];
        }
    }
}

/// The Kalman correction of a tick on which some lane's fit failed or some lane has a
/// covariance of its own: a lane without a fit is not corrected and keeps what it saw (and
/// leaves the shared covariance, as it was before this correction); one with its own
/// covariance is corrected with its own gain; the others as usual, with the shared gain `g`.
/// Lane by lane, not vectorised: groups of bad candidates come here on every tick once one of
/// their lanes has a covariance of its own (measured in CHANGELOG.md's lab notebook, "Where realistic tuning goes").
#[cold]
fn correct_apart<const W: usize>(
    kf: &mut KalmanLanes<W>,
    fit: &L3<W>,
    g: &nalgebra::Vector3<f64>,
    missed: &[bool; W],
    seen_p: &mut L3<W>,
    seen_v: &mut L3<W>,
) {
    for l in 0..W {
        if missed[l] {
            if kf.own[l].is_none() {
                kf.own[l] = Some(kf.shared);
                kf.any_own = true;
            }
            continue;
        }
        let gain = match kf.own[l].as_mut() {
            Some(own) => {
                let gain = own.gain();
                own.correct_covariance(&gain);
                gain
            }
            None => *g,
        };
        let gain = [gain[0], gain[1], gain[2]];
        for a in 0..3 {
            let mut x = [kf.x[a][0][l], kf.x[a][1][l], kf.x[a][2][l]];
            sensing::correct_axis(&mut x, &gain, fit[a][l]);
            for r in 0..3 {
                kf.x[a][r][l] = x[r];
            }
            seen_p[a][l] = kf.x[a][0][l];
            seen_v[a][l] = kf.x[a][1][l];
        }
    }
    kf.shared.correct_covariance(g);
}

/// The loop's delay and the winches, per lane.
struct Actuation<const W: usize> {
    delay: DelayLine<L4<W>>,
    alpha: f64,
    max_step_n: f64,
    pull_only: bool,
    /// The winches' step (0: none), and this tick's command rounded to it.
    quantum_n: f64,
    quantised: L4<W>,
    tensions_n: L4<W>,
}

impl<const W: usize> Actuation<W> {
    /// The delay and the winches of scenario `s`, holding the weight at the start, or `None`
    /// where the plant applies the commanded tensions as they are.
    fn new(s: &Scenario) -> Option<Self> {
        let r = &s.realism;
        (!r.actuates_ideally()).then(|| {
            let held_n = s.winches_hold_at_start_n();
            let winches = realism::Winches::new(r, s.dt_s, held_n);
            Actuation {
                delay: DelayLine::new(r.delay_ticks, [0, 1, 2, 3].map(|i| [held_n[i]; W])),
                alpha: winches.alpha,
                max_step_n: winches.max_step_n,
                pull_only: winches.pull_only,
                quantum_n: r.tension_quantum_n,
                quantised: [[0.0; W]; 4],
                tensions_n: [0, 1, 2, 3].map(|i| [winches.tensions_n[i]; W]),
            }
        })
    }

    /// The steps' rounding, `DelayLine::push` then `Winches::step`: the tensions applied.
    #[inline(always)]
    fn step(&mut self, commanded: &L4<W>) -> &L4<W> {
        let reaching = if self.quantum_n > 0.0 {
            for i in 0..4 {
                for l in 0..W {
                    self.quantised[i][l] = realism::quantised(commanded[i][l], self.quantum_n);
                }
            }
            self.delay.push_ref(&self.quantised)
        } else {
            self.delay.push_ref(commanded)
        };
        for i in 0..4 {
            for l in 0..W {
                let now = self.tensions_n[i][l];
                self.tensions_n[i][l] =
                    realism::winch_step(now, reaching[i][l], self.pull_only, self.alpha, self.max_step_n);
            }
        }
        &self.tensions_n
    }
}

/// Per lane, what the summary needs.
struct Books<const W: usize> {
    itae: L3<W>,
    sum_sq: L<W>,
    max_sq: L<W>,
    samples: u64,
    negative_steps: [u64; W],
    saturated_steps: [u64; W],
    /// The commanded tensions' moves (`activity`): the sum of |change| counted.
    moves_n: L4<W>,
    moved_steps: u64,
    moves_started: bool,
}

impl<const W: usize> Books<W> {
    /// Books the step at `t` (period `dt`) of every lane, with its tracking `error` and its
    /// `commanded` tensions after the `last` ones (`tension_max_n`: saturated at this); the
    /// squared error norms, m^2. A lane that has ended is booked too, and keeps the summary it
    /// ended with.
    #[inline(always)]
    fn book(&mut self, t: f64, dt: f64, error: &L3<W>, commanded: &L4<W>, last: &L4<W>, tension_max_n: f64) -> L<W> {
        let b = self;
        let counted = activity::counts(b.moves_started, t, activity::SETTLING_S);
        b.moves_started = true;
        let time_weight = t * dt;
        for c in 0..3 {
            for l in 0..W {
                b.itae[c][l] = metrics::itae_step(b.itae[c][l], error[c][l], time_weight);
            }
        }
        let error2 = lanes::<W>(|l| metrics::squared_norm(&[error[0][l], error[1][l], error[2][l]]));
        for l in 0..W {
            b.sum_sq[l] += error2[l];
            b.max_sq[l] = b.max_sq[l].max(error2[l]);
        }
        b.samples += 1;
        if counted {
            for i in 0..4 {
                for l in 0..W {
                    b.moves_n[i][l] = activity::moved(b.moves_n[i][l], commanded[i][l], last[i][l]);
                }
            }
            b.moved_steps += 1;
        }
        let lane = |l: usize| [commanded[0][l], commanded[1][l], commanded[2][l], commanded[3][l]];
        let lowest = lanes::<W>(|l| tension::lowest(&lane(l)));
        let highest = lanes::<W>(|l| tension::highest(&lane(l)));
        for l in 0..W {
            b.negative_steps[l] += u64::from(lowest[l] < 0.0);
            b.saturated_steps[l] += u64::from(tension::saturated(highest[l], tension_max_n));
        }
        error2
    }

    /// Nothing booked yet.
    fn new() -> Self {
        Books {
            itae: [[0.0; W]; 3],
            sum_sq: [0.0; W],
            max_sq: [0.0; W],
            samples: 0,
            negative_steps: [0; W],
            saturated_steps: [0; W],
            moves_n: [[0.0; W]; 4],
            moved_steps: 0,
            moves_started: false,
        }
    }
}

/// One group of `W` episodes in progress.
struct Group<'a, const W: usize> {
    scenario: Scenario,
    table: &'a [(Waypoint, Vec3)],
    controllers: Controllers<W>,
    p: L3<W>,
    v: L3<W>,
    mass_kg: L<W>,
    /// The commanded tensions of even ticks and of odd ones: this tick's and the last's.
    commanded: [L4<W>; 2],
    /// The Jacobian at the position the law goes by (and the forward kinematics' scratch).
    j_law: LJ<W>,
    /// The Jacobian at the true position, where the law's is not at it (taken with the
    /// encoders' reading), and where it is defined (off the anchors).
    j_true: LJ<W>,
    truth_free: [bool; W],
    /// Cable lengths nobody reads (what [`jacobian`] also gives).
    lengths: L4<W>,
    encoders: Option<Encoders<'a, W>>,
    actuation: Option<Actuation<W>>,
    books: Books<W>,
    alive: [bool; W],
    /// The summaries of lanes that ended early.
    ended: [Option<Summary>; W],
    /// The books of lanes a cutoff stopped, when it stopped them.
    cut: [Option<Partial>; W],
    /// Lanes handed back to the scalar path.
    handed_back: [bool; W],
    /// Ticks on which a lane's fit failed and its estimate was kept (all lanes together).
    missed_fits: u64,
    /// Whether the plant steps in lanes (one Euler step a tick), with `friction`; else each
    /// lane in turn through the scalar plant.
    euler_in_lanes: bool,
    friction: bool,
}

impl<'a, const W: usize> Group<'a, W> {
    fn new(lanes: &[Scenario; W], reference: &'a Reference) -> Self {
        let s = lanes[0];
        let start = s.initial.position_m;
        Group {
            euler_in_lanes: dynamics::one_euler_step(s.integrator, s.plant_substeps.max(1)),
            friction: s.plant.has_friction(),
            scenario: s,
            table: reference.steps(),
            controllers: Controllers::new(lanes),
            p: splat3(&start),
            v: splat3(&s.initial.velocity_m_s),
            mass_kg: std::array::from_fn(|l| lanes[l].plant_mass_kg()),
            commanded: [[[0.0; W]; 4]; 2],
            j_law: [[[0.0; W]; 3]; 4],
            j_true: [[[0.0; W]; 3]; 4],
            truth_free: [true; W],
            lengths: [[0.0; W]; 4],
            encoders: Encoders::new(lanes, reference),
            actuation: Actuation::new(&s),
            books: Books::new(),
            alive: [true; W],
            ended: [None; W],
            cut: [None; W],
            handed_back: [false; W],
            missed_fits: 0,
        }
    }

    /// Every step, then how each lane ended (`None`: handed back to the scalar path).
    #[inline(always)]
    fn run(mut self, group: Lanes) -> [Option<Ending>; W] {
        self.run_steps(group);
        self.endings()
    }

    /// Inlined like the rest of the step, into `run_avx512` too: a function of its own would be
    /// compiled without AVX-512 (1.3x slower per realistic episode, `scripts/episode-ab.sh`).
    #[inline(always)]
    fn run_steps(&mut self, group: Lanes) {
        let steps = self.scenario.steps;
        for k in 0..steps {
            if !any(&self.alive) {
                break;
            }
            self.step(k);
            if let Some(cutoff) = group.cutoff
                && (k + 1) % CUTOFF_EVERY == 0
                && k + 1 < steps
            {
                self.consult(cutoff, group.first, group.real.min(W), k + 1);
            }
        }
    }

    #[inline(always)]
    fn endings(&self) -> [Option<Ending>; W] {
        let steps = self.scenario.steps;
        std::array::from_fn(|l| self.ending(l, || Ending::Ran(self.summary(l, steps, false))))
    }

    /// How lane l ended (`None`: handed back), or, still running, `running`'s.
    #[inline(always)]
    fn ending(&self, l: usize, running: impl FnOnce() -> Ending) -> Option<Ending> {
        match (self.ended[l], self.cut[l]) {
            _ if self.handed_back[l] => None,
            (Some(summary), _) => Some(Ending::Ran(summary)),
            (None, Some(partial)) => Some(Ending::Cut(partial)),
            (None, None) => Some(running()),
        }
    }

    /// Shows the cutoff the first `real` lanes (episodes `first..`) after `steps_run` steps and
    /// cuts the lanes it says, and the padding lanes (copies whose results are dropped) with
    /// the first call.
    #[inline(never)]
    fn consult(&mut self, cutoff: &Cutoff, first: usize, real: usize, steps_run: u64) {
        let now: [Option<Ending>; W] = std::array::from_fn(|l| {
            self.ending(l, || {
                Ending::Cut(Partial {
                    summary: self.summary(l, steps_run, false),
                    sum_sq_m2: self.books.sum_sq[l],
                })
            })
        });
        let mut stop = [false; W];
        cutoff(first, &now[..real], &mut stop[..real]);
        for l in 0..W {
            if self.alive[l] && (stop[l] || l >= real) {
                self.alive[l] = false;
                if let Some(Ending::Cut(partial)) = now[l] {
                    self.cut[l] = Some(partial);
                }
            }
        }
    }

    /// Lane l's run ends after `steps_run` steps (diverged): its summary is taken now.
    #[cold]
    fn end(&mut self, l: usize, steps_run: u64) {
        self.alive[l] = false;
        self.ended[l] = Some(self.summary(l, steps_run, true));
    }

    /// The encoders' estimate of the position and velocity, into their `seen_p` and `seen_v`
    /// (the truth, without encoders, is read where it is).
    #[inline(always)]
    fn sense(&mut self, k: u64) {
        let frame = self.scenario.frame;
        let Some(enc) = self.encoders.as_mut() else {
            return;
        };
        // `Sensor::read`: the true lengths, the noise, the counts. The true position does not
        // move before the plant's step, so the Jacobian it steps with is taken here too.
        let mut lengths = [[0.0; W]; 4];
        jacobian(&frame, &self.p, &mut self.j_true, &mut lengths, &mut self.truth_free);
        enc.read(k, &mut lengths);
        // `Frame::forward_kinematics` from the last fit, lane by lane until each converges.
        // The filtered difference's last fit, for its velocity.
        let last_fit = enc.kalman.is_none().then_some(enc.fit_m);
        // Where a fit fails, the scalar estimator keeps its last fit as the next warm start.
        let start = enc.fit_m;
        let fit = &mut enc.fit_m;
        let done = fit_lanes(&frame, &lengths, &self.alive, fit, &mut self.j_law, &mut self.lengths);
        let first = std::mem::replace(&mut enc.first_fit, false);
        let mut missed = [false; W];
        for l in 0..W {
            if self.alive[l] && !done[l] {
                if first || enc.kalman.is_none() {
                    // The scalar estimator starts from its first fit, and the filtered
                    // difference spans the missed ticks: the scalar path runs this lane.
                    self.handed_back[l] = true;
                    self.alive[l] = false;
                } else {
                    // `PositionEstimator::update` without a fit: the last estimate is kept,
                    // the filter is not corrected, the last fit stays the warm start.
                    missed[l] = true;
                    self.missed_fits += 1;
                    for c in 0..3 {
                        fit[c][l] = start[c][l];
                    }
                }
            }
        }
        enc.estimate(first, &missed, last_fit);
    }

    /// `Sensor::commanded`: the Kalman filters' prediction with the commanded forces.
    #[inline(always)]
    fn predict(&mut self, force_n: &L3<W>) {
        let Some(kf) = self.encoders.as_mut().and_then(|e| e.kalman.as_mut()) else {
            return;
        };
        let reaching = kf.delay.push_ref(force_n);
        let f = *kf.shared.transition();
        let h = kf.h;
        for a in 0..3 {
            for q in quarters::<W>() {
                let force = realism::lag_step(F4::load(&kf.force_n[a], q), F4::load(&reaching[a], q), kf.lag_share);
                force.store(&mut kf.force_n[a], q);
                let u = realism::model_accel(force, kf.inv_mass, kf.gravity_m_s2[a]);
                let x = std::array::from_fn(|r| F4::load(&kf.x[a][r], q));
                let x = sensing::predict_axis(&f, x, h, u);
                for r in 0..3 {
                    x[r].store(&mut kf.x[a][r], q);
                }
            }
        }
        kf.shared.predict_covariance();
        if kf.any_own {
            for own in kf.own.iter_mut().flatten() {
                own.predict_covariance();
            }
        }
    }

    /// Tick k of every lane.
    #[inline(always)]
    fn step(&mut self, k: u64) {
        let dt = self.scenario.dt_s;
        let t = k as f64 * dt;
        let (path, disturbance_n) = self.table[k as usize];
        let truth = self.encoders.is_none();

        // The controller side: the state it goes by, the law.
        let (now, on_anchor_free) = self.control(k, &path);

        // The plant side: the books, the actuation, the step.
        let (commanded, last) = (&self.commanded[now], &self.commanded[1 - now]);
        let applied = match self.actuation.as_mut() {
            None => commanded,
            Some(a) => a.step(commanded),
        };
        let error: L3<W> = each3(|c| lanes(|l| path.position_m[c] - self.p[c][l]));
        let error2 = self
            .books
            .book(t, dt, &error, commanded, last, self.scenario.tension_max_n);
        // The plant's step, with the Jacobian at the true position (the law's, for the truth).
        let (j_true, plant_ok) = if truth {
            (&self.j_law, on_anchor_free)
        } else {
            (&self.j_true, self.truth_free)
        };
        let mut plant_ok = plant_ok;
        if self.euler_in_lanes {
            let cable = jt_times(j_true, applied);
            let friction = self.friction.then_some(&self.scenario.plant);
            plant_step(
                &mut self.p,
                &mut self.v,
                &self.mass_kg,
                &cable,
                &disturbance_n,
                friction,
                self.scenario.plant.gravity_m_s2,
                dt,
            );
        } else {
            plant_step_in_turn(
                &self.scenario,
                &mut self.p,
                &mut self.v,
                &self.mass_kg,
                applied,
                &disturbance_n,
                &mut plant_ok,
            );
        }
        self.end_diverged(k, &error2, &plant_ok);
    }

    /// The controller side of tick k: the state the lanes go by, the law's force, its tensions
    /// into `commanded[now]` (this tick's slot, returned with where the law's Jacobian is
    /// defined), the lanes without a command ended, the filters' prediction.
    #[inline(always)]
    fn control(&mut self, k: u64, path: &Waypoint) -> (usize, [bool; W]) {
        let dt = self.scenario.dt_s;
        let frame = self.scenario.frame;
        self.sense(k);
        // Copied, not borrowed: a reference chosen by the match was resolved element by element
        // (an address select and a scalar load per lane; CHANGELOG.md's lab notebook, "The step without
        // AVX-512").
        let (p_seen, v_seen) = match &self.encoders {
            None => (self.p, self.v),
            Some(enc) => (enc.seen_p, enc.seen_v),
        };
        let (p_seen, v_seen) = (&p_seen, &v_seen);
        // `is_finite` as `|x| < inf` (false for NaN), four lanes at a time, and the masks below
        // as bytes: in eight-lane groups the loops over bools took 13 instructions a lane-step
        // (0.4 in sixteen-lane ones; callgrind, CHANGELOG.md's lab notebook, "Eight lanes").
        let law_ok = usable_states(p_seen, v_seen);
        let e: L3<W> = each3(|c| lanes(|l| law::tracking_error(path.position_m[c], p_seen[c][l])));
        let edot: L3<W> = each3(|c| lanes(|l| law::tracking_error(path.velocity_m_s[c], v_seen[c][l])));
        let mut on_anchor_free = [true; W];
        jacobian(&frame, p_seen, &mut self.j_law, &mut self.lengths, &mut on_anchor_free);
        let force = self.controllers.force(&e, &edot, dt);
        // This tick's tensions go where the ones of two ticks ago were.
        let now = (k % 2) as usize;
        let [even, odd] = &mut self.commanded;
        let (commanded, last) = if now == 0 { (even, &*odd) } else { (odd, &*even) };
        let distributed = distribute(
            &self.scenario.tension,
            &self.j_law,
            &force,
            (k > 0).then_some(last),
            &self.alive,
            commanded,
        );
        let mut no_command = [false; W];
        for l in 0..W {
            no_command[l] = (u8::from(self.alive[l])
                & (1 ^ (u8::from(law_ok[l]) & u8::from(on_anchor_free[l]) & u8::from(distributed[l]))))
                != 0;
        }
        if any(&no_command) {
            for (l, &ended) in no_command.iter().enumerate() {
                if ended {
                    // No command: the scalar run ends here, before the plant's step.
                    self.end(l, k);
                }
            }
        }
        self.predict(&force);
        (now, on_anchor_free)
    }

    /// The lanes alive whose error `error2` (squared, m^2) passed the divergence limit or whose
    /// plant could not step (not `plant_ok`) end after step k.
    #[inline(always)]
    fn end_diverged(&mut self, k: u64, error2: &L<W>, plant_ok: &[bool; W]) {
        let limit = self.scenario.divergence_limit2_m2();
        let mut diverged = [false; W];
        for l in 0..W {
            diverged[l] = (u8::from(self.alive[l]) & (u8::from(error2[l] > limit) | (1 ^ u8::from(plant_ok[l])))) != 0;
        }
        if any(&diverged) {
            for (l, &ended) in diverged.iter().enumerate() {
                if ended {
                    self.end(l, k + 1);
                }
            }
        }
    }

    /// Lane l's summary from its books now.
    fn summary(&self, l: usize, steps_run: u64, diverged: bool) -> Summary {
        let b = &self.books;
        let itae = [b.itae[0][l], b.itae[1][l], b.itae[2][l]];
        let (itae, rmse_m, mae_m) = metrics::norms(&itae, b.sum_sq[l], b.max_sq[l], b.samples);
        let duration_s = activity::duration_s(b.moved_steps, self.scenario.dt_s);
        let busiest = activity::busiest(&std::array::from_fn(|i| {
            activity::per_second(b.moves_n[i][l], duration_s)
        }));
        Summary {
            itae,
            rmse_m,
            mae_m,
            negative_tension_steps: b.negative_steps[l],
            saturated_steps: b.saturated_steps[l],
            commanded_activity_n_s: busiest,
            steps_run,
            diverged,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gains::Gains;
    use crate::paper::Case;
    use proptest::prelude::*;

    /// The scenarios the tuner scores: the paper's and the realistic plant, each case.
    fn bases() -> Vec<Scenario> {
        let paper = Scenario::paper();
        let realistic = paper.realistic();
        let mut out = Vec::new();
        for base in [paper, realistic] {
            for case in [Case::FuzzyPid, Case::RobustFuzzyPidDisturbed] {
                out.push(case.scenario(&base));
            }
        }
        out
    }

    /// The other choices the lanes cover, one at a time on the realistic robust case.
    fn variants() -> Vec<Scenario> {
        let base = Case::RobustFuzzyPidDisturbed.scenario(&Scenario::paper().realistic());
        let encoders = |resolution_m, noise_m| Sensing::Encoders {
            resolution_m,
            noise_m,
            velocity_cutoff_hz: 50.0,
        };
        let mut v = vec![
            Scenario {
                tension: TensionMethod::Feasible {
                    min_n: 1.0,
                    max_n: 150.0,
                },
                ..base
            },
            Scenario {
                tension: TensionMethod::FeasibleMidpoint {
                    min_n: 1.0,
                    max_n: 150.0,
                },
                ..base
            },
            Scenario {
                estimator: EstimatorKind::Difference,
                ..base
            },
            Scenario {
                controller: base.controller.with_switching(Switching::Sign),
                ..base
            },
            Scenario {
                controller: base.controller.with_switching(Switching::SuperTwisting {
                    width_m_s: 0.05,
                    time_s: 0.2,
                }),
                ..base
            },
        ];
        let mut lag_only = base;
        lag_only.realism.delay_ticks = 0;
        lag_only.realism.pull_only = false;
        v.push(lag_only);
        let mut exact_encoders = base;
        exact_encoders.realism.sensing = encoders(1e-4, 0.0);
        exact_encoders.estimator = EstimatorKind::Difference;
        v.push(exact_encoders);
        // The paper's section 5 friction, on the realistic plant and on the paper's (read
        // without encoders: the narrow groups).
        let mut friction = base;
        friction.plant.viscous_n_s_m = Vec3::new(0.5, 0.8, 0.3);
        friction.plant.coulomb_n = Vec3::new(0.2, 0.4, 0.6);
        v.push(friction);
        v.push(Scenario {
            plant: friction.plant,
            ..Case::RobustFuzzyPidDisturbed.scenario(&Scenario::paper())
        });
        // Winches that take their tension in steps: with the realistic delay and lag, and as
        // the only departure from an ideal actuation (the paper's plant).
        let mut quantised = base;
        quantised.realism.tension_quantum_n = 0.5;
        v.push(quantised);
        let mut steps_only = Case::RobustFuzzyPidDisturbed.scenario(&Scenario::paper());
        steps_only.realism.tension_quantum_n = 0.5;
        v.push(steps_only);
        // The integrators the lanes step in turn through the scalar plant.
        v.push(Scenario {
            integrator: crate::dynamics::Integrator::Rk4,
            ..friction
        });
        v.push(Scenario {
            plant_substeps: 3,
            ..base
        });
        // Other singletons: the rule table as data, not the paper's constants.
        let other_singletons = crate::fuzzy::FuzzySpec {
            singletons: [-1.0, -0.4, 0.0, 0.3, 0.9],
            ..crate::fuzzy::FuzzySpec::paper()
        };
        let ControllerSpec::RobustFuzzyPid {
            gains,
            model_mass_kg,
            switching,
            ..
        } = base.controller
        else {
            panic!("the variants' base runs the robust fuzzy PID");
        };
        v.push(Scenario {
            controller: ControllerSpec::RobustFuzzyPid {
                gains,
                fuzzy: FuzzySystem::new(&other_singletons),
                model_mass_kg,
                switching,
            },
            ..base
        });
        v
    }

    /// The summary of a lane that ran its course (without a cutoff every lane does).
    fn ended(e: &Ending) -> Summary {
        match e {
            Ending::Ran(summary) => *summary,
            Ending::Cut(partial) => panic!("cut without a cutoff: {partial:?}"),
        }
    }

    fn all_bits(v: &[Option<Summary>]) -> Vec<Option<[u64; 8]>> {
        v.iter().map(|s| s.as_ref().map(Summary::bits)).collect()
    }

    #[test]
    fn every_choice_the_lanes_cover_gives_the_scalar_summaries_bit_for_bit() {
        for base in variants() {
            assert!(supports(&base), "{base:?}");
            let reference = Reference::new(&base);
            let scenarios: Vec<Scenario> = (0..3)
                .map(|i| Scenario {
                    realism: base.realism.realisation(i),
                    ..base
                })
                .collect();
            let expected: Vec<Option<Summary>> = scalar(&scenarios, &reference).into_iter().map(Some).collect();
            assert_eq!(
                all_bits(&lanes_only(&scenarios, &reference)),
                all_bits(&expected),
                "{base:?}"
            );
        }
    }

    #[test]
    fn groups_are_narrow_without_encoders_where_they_fill_as_well_and_hold_whole_runs() {
        let paper = Scenario::paper();
        let realistic = paper.realistic();
        assert!(matches!(paper.realism.sensing, Sensing::Truth));
        assert!(matches!(realistic.realism.sensing, Sensing::Encoders { .. }));
        // Without encoders: eight lanes where they hold whole runs as fully as sixteen.
        for per in [0, 1, 2, 4, 8] {
            assert_eq!(group_size(&paper, per), NARROW, "runs of {per}");
        }
        assert_eq!(group_size(&paper, 6), 6, "6 of 8 lanes, as 12 of 16");
        assert_eq!(group_size(&paper, 7), 7, "7 of 8 lanes, as 14 of 16");
        assert_eq!(group_size(&paper, 3), 15, "6 of 8 lanes against 15 of 16");
        assert_eq!(group_size(&paper, 5), 15, "5 of 8 lanes against 15 of 16");
        // Runs that fit in sixteen lanes and not in eight stay whole in sixteen.
        assert_eq!(group_size(&paper, 9), 9);
        assert_eq!(group_size(&paper, 16), HALF);
        // Longer runs span groups of sixteen.
        assert_eq!(group_size(&paper, 17), HALF);
        assert_eq!(group_size(&paper, 40), HALF);
        // With encoders: sixteen lanes, whole runs in them.
        for (per, want) in [(0, HALF), (1, HALF), (5, 15), (6, 12), (9, 9), (16, HALF), (40, HALF)] {
            assert_eq!(group_size(&realistic, per), want, "runs of {per} with encoders");
        }
    }

    #[test]
    fn a_scenario_the_scalar_run_refuses_to_start_is_left_to_it() {
        // A Kalman filter on exact encoders has no position noise to weigh: unusable.
        let mut s = Case::RobustFuzzyPidDisturbed.scenario(&Scenario::paper().realistic());
        s.realism.sensing = Sensing::Encoders {
            resolution_m: 0.0,
            noise_m: 0.0,
            velocity_cutoff_hz: 50.0,
        };
        assert!(!supports(&s));
        let reference = Reference::new(&s);
        let got = run(&[s], &reference);
        assert_eq!(got, scalar(&[s], &reference));
        assert!(got[0].diverged && got[0].steps_run == 0, "{got:?}");
    }

    /// The lanes' own summaries (`None`: handed back), without the scalar path's help, in
    /// groups of `W` (the group of AVX-512 and the halves without it give the same).
    fn lanes_of<const W: usize>(scenarios: &[Scenario], reference: &Reference) -> Vec<Option<Summary>> {
        assert!(
            scenarios
                .iter()
                .all(|s| supports(s) && compatible(&scenarios[0], s) && reference.fits(s))
        );
        scenarios
            .chunks(W)
            .flat_map(|chunk| {
                let lanes: [Scenario; W] = std::array::from_fn(|l| chunk[l.min(chunk.len() - 1)]);
                let endings = Group::<W>::new(&lanes, reference).run(Lanes {
                    first: 0,
                    real: chunk.len(),
                    cutoff: None,
                });
                endings[..chunk.len()]
                    .iter()
                    .map(|e| e.map(|e| ended(&e)))
                    .collect::<Vec<_>>()
            })
            .collect()
    }

    /// A cutoff that cuts every third episode once it has run 900 steps (it is consulted every
    /// 100): those give the summary of the same episode 900 steps long, the others, and one
    /// that diverged before, the whole episode's, bit for bit, on both plants. More episodes
    /// than half a group: on AVX2 the second half is shown with its own first episode; and
    /// fewer than a narrow group (its padding cut with the first call).
    #[test]
    fn lanes_a_cutoff_stops_hold_the_books_of_the_steps_they_ran() {
        const CUT_AT: u64 = 900;
        let paper = Case::FuzzyPid.scenario(&Scenario::paper());
        let realistic = Case::RobustFuzzyPidDisturbed.scenario(&Scenario::paper().realistic());
        for (base, n) in [
            (paper, HALF + 3),
            (realistic, HALF + 3),
            (paper, NARROW - 3),
            (realistic, NARROW - 3),
        ] {
            let reference = Reference::new(&base);
            let scenarios: Vec<Scenario> = (0..n)
                .map(|i| {
                    let mut g = Gains::paper();
                    g.kp *= 0.5 + 0.1 * i as f64;
                    if i == 3 {
                        // Output gains of the wrong sign push it away: it diverges at once.
                        g.ko = Vec3::repeat(-50.0);
                    }
                    Scenario {
                        controller: base.controller.with_gains(g),
                        realism: base.realism.realisation(i as u32),
                        ..base
                    }
                })
                .collect();
            let cutoff = |first: usize, lanes: &[Option<Ending>], stop: &mut [bool]| {
                for (l, lane) in lanes.iter().enumerate() {
                    if let Some(Ending::Cut(p)) = lane {
                        stop[l] = (first + l).is_multiple_of(3) && p.summary.steps_run == CUT_AT;
                    }
                }
            };
            let got = run_with_cutoff(&scenarios, &reference, &cutoff);
            let whole = scalar(&scenarios, &reference);
            assert!(whole[3].diverged && whole[3].steps_run < CUT_AT, "{:?}", whole[3]);
            for (i, (ending, full)) in got.iter().zip(&whole).enumerate() {
                match ending {
                    Ending::Cut(p) => {
                        assert!(i.is_multiple_of(3) && !full.diverged, "lane {i} cut: {p:?}");
                        let short = Scenario {
                            steps: CUT_AT,
                            ..scenarios[i]
                        };
                        let want = episode::run_from(&short, &Reference::new(&short)).summary();
                        assert_eq!(p.summary.bits(), want.bits(), "lane {i}");
                        assert!(p.sum_sq_m2 > 0.0 && (p.sum_sq_m2 / CUT_AT as f64).sqrt() == want.rmse_m);
                    }
                    Ending::Ran(summary) => {
                        assert!(!i.is_multiple_of(3) || full.diverged, "lane {i} not cut: {summary:?}");
                        assert_eq!(summary.bits(), full.bits(), "lane {i}");
                    }
                }
            }
        }
    }

    /// Bad candidates, as a tuning meets them (gains far too high: the end-effector shoots off,
    /// the encoders' lengths stop fitting a position), with the realistic defaults' Kalman
    /// filter: the lanes whose fit fails keep their estimate and go on with a covariance of
    /// their own, as the scalar filter does, instead of going back to the scalar path, and
    /// give its summaries bit for bit.
    #[test]
    fn lanes_whose_fit_fails_go_on_with_their_own_filter_and_give_the_scalar_summaries() {
        let base = Case::RobustFuzzyPidDisturbed.scenario(&Scenario::paper().realistic());
        assert!(
            matches!(base.estimator, EstimatorKind::Kalman { .. }),
            "{:?}",
            base.estimator
        );
        let reference = Reference::new(&base);
        let scenarios: Vec<Scenario> = (0..LANES)
            .map(|i| {
                let scale = 1.0 + i as f64;
                let mut g =
                    Gains::paper().with_fuzzy_vector(&std::array::from_fn(|k| 20.0 * scale * (1.0 + k as f64 / 12.0)));
                g.ks = Vec3::repeat(2.0 * scale);
                Scenario {
                    controller: base.controller.with_gains(g),
                    realism: base.realism.realisation(i as u32),
                    ..base
                }
            })
            .collect();
        let lanes: [Scenario; LANES] = std::array::from_fn(|l| scenarios[l]);
        let mut group = Group::<LANES>::new(&lanes, &reference);
        group.run_steps(Lanes {
            first: 0,
            real: LANES,
            cutoff: None,
        });
        let got = group.endings().map(|e| e.map(|e| ended(&e)));
        assert!(group.missed_fits > 0, "no fit failed: the test does not reach the case");
        assert!(got.iter().all(Option::is_some), "a lane was handed back: {got:?}");
        let expected = scalar(&scenarios, &reference);
        for (lane, want) in got.iter().zip(&expected) {
            assert_eq!(lane.expect("lanes' own").bits(), want.bits());
        }
        eprintln!(
            "{} missed fits, {} of {LANES} diverged",
            group.missed_fits,
            expected.iter().filter(|s| s.diverged).count()
        );
    }

    fn lanes_only(scenarios: &[Scenario], reference: &Reference) -> Vec<Option<Summary>> {
        let lanes = lanes_of::<LANES>(scenarios, reference);
        assert_eq!(all_bits(&lanes_of::<HALF>(scenarios, reference)), all_bits(&lanes));
        assert_eq!(all_bits(&lanes_of::<NARROW>(scenarios, reference)), all_bits(&lanes));
        lanes
    }

    fn scalar(scenarios: &[Scenario], reference: &Reference) -> Vec<Summary> {
        scenarios
            .iter()
            .map(|s| episode::run_from(s, reference).summary())
            .collect()
    }

    #[test]
    fn the_lanes_give_the_scalar_summaries_bit_for_bit_for_the_papers_gains() {
        for base in bases() {
            assert!(supports(&base), "{base:?}");
            // Some realisations' noise drawn beforehand, the others' drawn live.
            let reference = Reference::new(&base).with_noise(&[base.realism.realisation(1)]);
            // A full group and a padded one; realisations in lanes.
            let scenarios: Vec<Scenario> = (0..LANES as u32 + 3)
                .map(|i| Scenario {
                    realism: base.realism.realisation(i),
                    ..base
                })
                .collect();
            let expected = scalar(&scenarios, &reference);
            let wanted: Vec<Option<Summary>> = expected.iter().copied().map(Some).collect();
            assert_eq!(all_bits(&lanes_only(&scenarios, &reference)), all_bits(&wanted));
            assert_eq!(run(&scenarios, &reference), expected);
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 6, ..ProptestConfig::default() })]
        #[test]
        fn the_lanes_give_the_scalar_summaries_bit_for_bit_over_random_gains(
            which in 0..4usize,
            vectors in proptest::collection::vec(proptest::collection::vec(0.1..100.0f64, 15), 4),
            ks in 0.0..20.0f64,
        ) {
            let base = bases()[which];
            let reference = Reference::new(&base).with_noise(&[base.realism.realisation(0)]);
            let scenarios: Vec<Scenario> = vectors.iter().enumerate().map(|(i, v)| {
                let mut g = Gains::paper().with_fuzzy_vector(&std::array::from_fn(|k| v[k]));
                g.c = Vec3::new(v[12] / 10.0, v[13] / 10.0, v[14] / 10.0);
                g.ks = Vec3::repeat(ks);
                Scenario {
                    controller: base.controller.with_gains(g),
                    realism: base.realism.realisation(i as u32 % 2),
                    ..base
                }
            }).collect();
            let expected = scalar(&scenarios, &reference);
            let lanes = lanes_only(&scenarios, &reference);
            // A lane handed back runs on the scalar path; the others are the lanes' own.
            for (lane, want) in lanes.iter().zip(&expected) {
                if let Some(got) = lane {
                    prop_assert_eq!(got.bits(), want.bits());
                }
            }
            prop_assert!(lanes.iter().filter(|l| l.is_some()).count() >= 2, "{:?}", lanes);
            prop_assert_eq!(run(&scenarios, &reference), expected);
        }
    }
}
