//! The fuzzy PD core of the fuzzy PID (paper section 4, eq 17, Table 1).
//!
//! Two inputs, each in [-1, 1] (the gains scale them there; anything outside is clipped),
//! five Gaussian membership functions per input, product inference over the 5x5 rule table,
//! singleton outputs and weighted-average defuzzification:
//! `y = sum_ij mu_i(x1) mu_j(x2) g(rule_ij) / sum_ij mu_i(x1) mu_j(x2)` (eq 17).
//! Since the firing strength of rule (i, j) is a product, the denominator factors into
//! `(sum_i mu_i(x1)) (sum_j mu_j(x2))`, and the numerator is `mu(x1)^T G mu(x2)` with the
//! singleton table `G` precomputed.
//!
//! Speed (the tuner runs millions of these): with one shared sigma, the factor
//! `exp(-x^2 / 2 sigma^2)` is common to every membership of an input and cancels in the ratio,
//! leaving `w_k = exp(-m_k^2 / 2 sigma^2) * exp(x m_k / sigma^2)`. With evenly spaced means
//! (the paper's) `exp(x m_k / sigma^2) = exp(x m_0 / sigma^2) * r^k` with `r = exp(x d / sigma^2)`,
//! and the first factor is common again: one exponential per input instead of five. Where
//! the means are uneven, or the exponents could overflow, the direct form is used.

use crate::real::Real;
use crate::simd::{F4, WIDTH};

/// Membership functions per input.
pub const SETS: usize = 5;

/// The linguistic labels in the order of the singletons: NL, NS, Z, PS, PL.
pub const LABELS: [&str; SETS] = ["NL", "NS", "Z", "PS", "PL"];

/// The paper's rule table (Table 1): row = error set, column = error-rate set, entry = output set.
pub const PAPER_RULES: [[usize; SETS]; SETS] = [
    [0, 0, 0, 1, 2],
    [0, 0, 1, 2, 3],
    [0, 1, 2, 3, 4],
    [1, 2, 3, 4, 4],
    [2, 3, 4, 4, 4],
];

/// The paper's output singletons, NL..PL.
pub const PAPER_SINGLETONS: [f64; SETS] = [-1.0, -0.5, 0.0, 0.5, 1.0];

/// What defines the fuzzy system: memberships, singletons and rules.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FuzzySpec {
    /// Centres of the Gaussian membership functions, NL..PL.
    pub means: [f64; SETS],
    /// Standard deviation shared by the membership functions.
    pub sigma: f64,
    /// Output value of each label NL..PL.
    pub singletons: [f64; SETS],
    /// `rules[i][j]`: the output label for error set `i` and error-rate set `j`.
    pub rules: [[usize; SETS]; SETS],
}

impl FuzzySpec {
    /// The paper's fuzzy system: means (-0.6, -0.3, 0, 0.3, 0.6), sigma 0.1, singletons
    /// (-1, -0.5, 0, 0.5, 1) and Table 1.
    pub fn paper() -> Self {
        Self {
            means: [-0.6, -0.3, 0.0, 0.3, 0.6],
            sigma: 0.1,
            singletons: PAPER_SINGLETONS,
            rules: PAPER_RULES,
        }
    }
}

impl Default for FuzzySpec {
    fn default() -> Self {
        Self::paper()
    }
}

/// A fuzzy system ready to evaluate: the spec with its rule outputs precomputed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FuzzySystem {
    means: [f64; SETS],
    /// `-1 / (2 sigma^2)`.
    neg_inv_two_var: f64,
    /// `table[i][j] = singletons[rules[i][j]]`.
    table: [[f64; SETS]; SETS],
    min_out: f64,
    max_out: f64,
    /// `Some((d / sigma^2, [exp(-m_k^2 / 2 sigma^2)]))` when the one-exponential form is exact
    /// and cannot overflow.
    even: Option<(f64, [f64; SETS])>,
    /// Whether `table` is the paper's (`PAPER_TABLE`, then taken as constants).
    paper_table: bool,
}

impl FuzzySystem {
    /// Precomputes the system. The spec must be valid (sigma > 0, rule entries < 5): the
    /// configuration loader checks this before a system is built.
    pub fn new(spec: &FuzzySpec) -> Self {
        let mut table = [[0.0; SETS]; SETS];
        for (row, rules) in table.iter_mut().zip(&spec.rules) {
            for (cell, &r) in row.iter_mut().zip(rules) {
                *cell = spec.singletons[r.min(SETS - 1)];
            }
        }
        let min_out = spec.singletons.iter().copied().fold(f64::INFINITY, f64::min);
        let max_out = spec.singletons.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let var = spec.sigma * spec.sigma;
        let step = spec.means[1] - spec.means[0];
        let evenly_spaced = spec
            .means
            .windows(2)
            .all(|w| ((w[1] - w[0]) - step).abs() <= 1e-12 * step.abs().max(1.0));
        // |x| <= 1, so the largest exponent is (SETS - 1) d / sigma^2 plus the prefactor's range;
        // the numerator and denominator multiply two inputs' weights, so each must stay below
        // e^350 (e^700 is near f64's limit).
        let span =
            (SETS - 1) as f64 * step.abs() / var + spec.means.iter().map(|m| m * m).fold(0.0, f64::max) / (2.0 * var);
        let even = (evenly_spaced && step > 0.0 && span < 350.0)
            .then(|| (step / var, spec.means.map(|m| (-m * m / (2.0 * var)).exp())));
        Self {
            means: spec.means,
            neg_inv_two_var: -1.0 / (2.0 * var),
            table,
            min_out,
            max_out,
            even,
            paper_table: table == PAPER_TABLE,
        }
    }

    /// The smallest and largest singleton: the output never leaves this range.
    pub fn output_range(&self) -> (f64, f64) {
        (self.min_out, self.max_out)
    }

    /// Membership weights of `x` by the direct form (one exponential per set), for a system
    /// without the one-exponential form.
    #[inline(always)]
    fn memberships(&self, x: f64) -> [f64; SETS] {
        let mut mu = [0.0; SETS];
        for (m, &c) in mu.iter_mut().zip(&self.means) {
            let d = x - c;
            *m = (d * d * self.neg_inv_two_var).exp();
        }
        mu
    }

    /// The crisp output for inputs `x1` (scaled error) and `x2` (scaled error rate), each
    /// clipped to [-1, 1]; a NaN input gives NaN. With the one-exponential form, the lanes'
    /// [`FuzzySystem::infer4`] on one vector; otherwise the direct form's weights through the
    /// same eq 17.
    #[inline]
    pub fn infer(&self, x1: f64, x2: f64) -> f64 {
        if self.has_lanes() {
            return self.infer4([F4::splat(x1)], [F4::splat(x2)])[0].first();
        }
        let (m1, m2) = (self.memberships(clip(x1)), self.memberships(clip(x2)));
        self.eq17(&m1.map(|m| [F4::splat(m)]), &m2.map(|m| [F4::splat(m)]))[0].first()
    }

    /// [`FuzzySystem::infer`] for three axes at once (what a controller step needs). The axes
    /// run in lanes (a fourth, unused lane pads them to a SIMD register), each lane doing the
    /// operations of [`FuzzySystem::infer`] in the same order, so the results are the same.
    #[inline(always)]
    pub fn infer3(&self, x1: [f64; 3], x2: [f64; 3]) -> [f64; 3] {
        if !self.has_lanes() {
            return [0, 1, 2].map(|a| self.infer(x1[a], x2[a]));
        }
        let pad = |x: [f64; 3]| F4::load(&[x[0], x[1], x[2], 0.0], 0);
        let mut y = [0.0; WIDTH];
        self.infer4([pad(x1)], [pad(x2)])[0].store(&mut y, 0);
        [y[0], y[1], y[2]]
    }

    /// Whether [`FuzzySystem::infer4`] can run (the one-exponential form is exact).
    pub(crate) fn has_lanes(&self) -> bool {
        self.even.is_some()
    }

    /// [`FuzzySystem::infer`] for `M` vectors of four input pairs, stage by stage over the
    /// vectors (a constant is put into a register once for all of them), with every
    /// intermediate in registers. For a system with the one-exponential form
    /// ([`FuzzySystem::has_lanes`]); NaN for any other.
    #[inline(always)]
    pub(crate) fn infer4<const M: usize>(&self, x1: [F4; M], x2: [F4; M]) -> [F4; M] {
        debug_assert!(self.has_lanes(), "infer4 on a system without the one-exponential form");
        let Some((d_over_var, prefactor)) = self.even.as_ref() else {
            return [F4::splat(f64::NAN); M];
        };
        let d = F4::splat(*d_over_var);
        let (mut a1, mut a2) = (x1, x2);
        for m in 0..M {
            a1[m] = clip(x1[m]) * d;
            a2[m] = clip(x2[m]) * d;
        }
        let (r1, r2) = (exp4(a1), exp4(a2));
        // w[k] = prefactor[k] * r^k, as `memberships` forms it.
        let (mut w1, mut w2) = (
            [[F4::splat(prefactor[0]); M]; SETS],
            [[F4::splat(prefactor[0]); M]; SETS],
        );
        let (mut p1, mut p2) = ([F4::splat(1.0); M], [F4::splat(1.0); M]);
        for k in 1..SETS {
            let c = F4::splat(prefactor[k]);
            for m in 0..M {
                p1[m] = p1[m] * r1[m];
                w1[k][m] = c * p1[m];
                p2[m] = p2[m] * r2[m];
                w2[k][m] = c * p2[m];
            }
        }
        self.eq17(&w1, &w2)
    }

    /// Eq 17 from the membership weights `w1`, `w2` of both inputs (each set's weights for `M`
    /// vectors of four input pairs): `sum_ij w1_i w2_j g_ij / (sum w1 sum w2)`; the paper's
    /// table as constants, so that its products by 0 and +-1 (exact) fold away (CHANGELOG.md's
    /// lab notebook, "The step without AVX-512", has the instruction counts).
    #[inline(always)]
    fn eq17<const M: usize>(&self, w1: &[[F4; M]; SETS], w2: &[[F4; M]; SETS]) -> [F4; M] {
        let num = if self.paper_table {
            rule_sums(&PAPER_TABLE, w1, w2)
        } else {
            rule_sums(&self.table, w1, w2)
        };
        let (mut s1, mut s2) = ([F4::splat(0.0); M], [F4::splat(0.0); M]);
        for k in 0..SETS {
            for m in 0..M {
                s1[m] = s1[m] + w1[k][m];
                s2[m] = s2[m] + w2[k][m];
            }
        }
        // The inputs are clipped to [-1, 1], so for a valid sigma some weight is far from
        // zero; the clamp only guards against rounding past the extreme singletons.
        let (min, max) = (F4::splat(self.min_out), F4::splat(self.max_out));
        let mut y = num;
        for m in 0..M {
            y[m] = (num[m] / (s1[m] * s2[m])).clamp(min, max);
        }
        y
    }
}

/// The rule table of [`FuzzySpec::paper`]: `table[i][j] = singletons[rules[i][j]]`.
const PAPER_TABLE: [[f64; SETS]; SETS] = {
    let mut table = [[0.0; SETS]; SETS];
    let mut i = 0;
    while i < SETS {
        let mut j = 0;
        while j < SETS {
            table[i][j] = PAPER_SINGLETONS[PAPER_RULES[i][j]];
            j += 1;
        }
        i += 1;
    }
    table
};

/// Eq 17's numerator for four lanes, `sum_i w1_i (sum_j g_ij w2_j)`, each sum from the first
/// set. The weights are finite and not negative (the one-exponential form exists only where
/// they cannot overflow; the direct form's are exponentials of non-positive numbers), so a
/// zero rule output adds +-0 to a sum that is never -0 (it starts at +0, and a sum is -0 only
/// when both terms are): skipping it changes no bit. Inlined with a constant table, the skip
/// and the products by +-1 cost nothing.
#[inline(always)]
fn rule_sums<const M: usize>(table: &[[f64; SETS]; SETS], w1: &[[F4; M]; SETS], w2: &[[F4; M]; SETS]) -> [F4; M] {
    // Unrolled by hand: inside the loop over a group's quarters the compiler kept these loops,
    // and with them a test of every entry for zero.
    macro_rules! each_set {
        ($k:ident => $body:expr) => {{
            {
                let $k = 0;
                $body
            }
            {
                let $k = 1;
                $body
            }
            {
                let $k = 2;
                $body
            }
            {
                let $k = 3;
                $body
            }
            {
                let $k = 4;
                $body
            }
        }};
    }
    const { assert!(SETS == 5, "each_set! names five sets") };
    let mut num = [F4::splat(0.0); M];
    each_set!(i => {
        let mut acc = [F4::splat(0.0); M];
        each_set!(j => {
            let g = table[i][j];
            if g != 0.0 {
                let g = F4::splat(g);
                for m in 0..M {
                    acc[m] = acc[m] + g * w2[j][m];
                }
            }
        });
        for m in 0..M {
            num[m] = num[m] + w1[i][m] * acc[m];
        }
    });
    num
}

/// `e^x` for every lane of `M` vectors, for `|x| <= 700` (the fast form's exponents are below
/// 350), to about two ulp. libm's `exp` is an opaque call that makes the caller spill every
/// vector register; this one inlines and runs in registers, stage by stage over the vectors.
/// Range reduction `x = k ln2 + r` with `|r| <= ln2 / 2`, a degree-13 Taylor polynomial in
/// fused multiply-adds (truncation below 1e-17), and `2^k` put into the exponent bits.
#[inline(always)]
fn exp4<const M: usize>(x: [F4; M]) -> [F4; M] {
    const SHIFTER: f64 = 6_755_399_441_055_744.0; // 1.5 * 2^52: adding it rounds to an integer
    const LN2_HI: f64 = 6.931_471_803_691_238e-1;
    const LN2_LO: f64 = 1.908_214_929_270_587_7e-10;
    // 1/n! for n = 13 down to 2.
    const TAYLOR: [f64; 12] = [
        1.0 / 6_227_020_800.0,
        1.0 / 479_001_600.0,
        1.0 / 39_916_800.0,
        1.0 / 3_628_800.0,
        1.0 / 362_880.0,
        1.0 / 40_320.0,
        1.0 / 5_040.0,
        1.0 / 720.0,
        1.0 / 120.0,
        1.0 / 24.0,
        1.0 / 6.0,
        0.5,
    ];
    let shifter = F4::splat(SHIFTER);
    let (log2_e, neg_ln2_hi, neg_ln2_lo) = (
        F4::splat(std::f64::consts::LOG2_E),
        F4::splat(-LN2_HI),
        F4::splat(-LN2_LO),
    );
    let (mut t, mut r) = (x, x);
    for m in 0..M {
        t[m] = x[m].mul_add(log2_e, shifter);
        let k = t[m] - shifter;
        r[m] = k.mul_add(neg_ln2_lo, k.mul_add(neg_ln2_hi, x[m]));
    }
    let mut p = [F4::splat(TAYLOR[0]); M];
    for &c in &TAYLOR[1..] {
        let c = F4::splat(c);
        for m in 0..M {
            p[m] = p[m].mul_add(r[m], c);
        }
    }
    let one = F4::splat(1.0);
    let mut out = p;
    for m in 0..M {
        let er = p[m].mul_add(r[m], one).mul_add(r[m], one);
        // The low bits of `t` hold k; 2^k is a normal number for |k| <= 1010.
        out[m] = er * t[m].pow2_of_shifted(SHIFTER);
    }
    out
}

impl Default for FuzzySystem {
    fn default() -> Self {
        Self::new(&FuzzySpec::paper())
    }
}

/// An input clipped to the universe of discourse, [-1, 1] (NaN stays NaN). In any number type:
/// the direct form's one input, or four lanes.
#[inline(always)]
fn clip<T: Real>(x: T) -> T {
    x.clamp(T::splat(-1.0), T::splat(1.0))
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn zero_input_gives_zero_output() {
        assert!(FuzzySystem::default().infer(0.0, 0.0).abs() < 1e-15);
    }

    #[test]
    fn saturated_inputs_reach_the_extreme_singletons() {
        let f = FuzzySystem::default();
        assert!((f.infer(1.0, 1.0) - 1.0).abs() < 1e-6);
        assert!((f.infer(-1.0, -1.0) + 1.0).abs() < 1e-6);
        // Outside [-1, 1] the input is clipped.
        assert_eq!(f.infer(5.0, 3.0), f.infer(1.0, 1.0));
    }

    #[test]
    fn at_a_membership_centre_the_rule_of_that_set_dominates() {
        let f = FuzzySystem::default();
        // x1 = PS centre, x2 = Z centre: rule (PS, Z) = PS = 0.5, neighbours pull it slightly.
        let y = f.infer(0.3, 0.0);
        assert!((y - 0.5).abs() < 0.05, "y = {y}");
    }

    #[test]
    fn the_inlined_exp_agrees_with_libm_to_a_few_ulp() {
        let mut x = -700.0;
        while x <= 700.0 {
            let (ours, libm) = (exp4([F4::splat(x)])[0].first(), x.exp());
            assert!(((ours - libm) / libm).abs() < 6e-16, "exp({x}) = {ours}, libm {libm}");
            x += 0.0137;
        }
        let mut at = [0.0; WIDTH];
        exp4([F4::load(&[0.0, 1.0, -1.0, 2.0], 0)])[0].store(&mut at, 0);
        assert_eq!(at[0], 1.0);
        assert!((at[1] - std::f64::consts::E).abs() < 1e-15);
        assert!((at[2] - 1.0 / std::f64::consts::E).abs() < 1e-16);
        assert!((at[3] - std::f64::consts::E * std::f64::consts::E).abs() < 4e-15);
    }

    #[test]
    fn uneven_means_use_the_direct_form() {
        let spec = FuzzySpec {
            means: [-0.7, -0.3, 0.0, 0.3, 0.7],
            ..FuzzySpec::paper()
        };
        let f = FuzzySystem::new(&spec);
        assert!(f.even.is_none());
        assert!(f.infer(0.0, 0.0).abs() < 1e-15);
        assert!(FuzzySystem::default().even.is_some());
    }

    /// Eq 17 written out literally: the reference for the fast forms.
    fn literal_eq17(spec: &FuzzySpec, x1: f64, x2: f64) -> f64 {
        let mu = |x: f64, m: f64| (-(x - m).powi(2) / (2.0 * spec.sigma * spec.sigma)).exp();
        let (x1, x2) = (x1.clamp(-1.0, 1.0), x2.clamp(-1.0, 1.0));
        let (mut num, mut den) = (0.0, 0.0);
        for i in 0..SETS {
            for j in 0..SETS {
                let w = mu(x1, spec.means[i]) * mu(x2, spec.means[j]);
                num += w * spec.singletons[spec.rules[i][j]];
                den += w;
            }
        }
        num / den
    }

    proptest! {
        #[test]
        fn fast_inference_equals_eq17_written_out(x1 in -1.2..1.2f64, x2 in -1.2..1.2f64, sigma in 0.05..0.5f64) {
            // The paper's rule table (taken as constants), uneven means, other singletons (the
            // table as data) and a -0 among them.
            let paper = FuzzySpec { sigma, ..FuzzySpec::paper() };
            let uneven = FuzzySpec { means: [-0.8, -0.3, 0.0, 0.2, 0.6], ..paper };
            let other_singletons = FuzzySpec { singletons: [-1.0, -0.4, 0.0, 0.3, 0.9], ..paper };
            let negative_zero = FuzzySpec { singletons: [-1.0, -0.4, -0.0, 0.3, 0.9], ..paper };
            for spec in [paper, uneven, other_singletons, negative_zero] {
                let sys = FuzzySystem::new(&spec);
                prop_assert_eq!(sys.paper_table, spec.singletons == PAPER_SINGLETONS);
                // The evenly spaced ones run the lanes' form where it cannot overflow (sigma
                // above 0.063 for the paper's means; below, the direct form).
                if sigma >= 0.07 {
                    prop_assert_eq!(sys.has_lanes(), spec.means != uneven.means);
                }
                let fast = sys.infer(x1, x2);
                let literal = literal_eq17(&spec, x1, x2);
                prop_assert!((fast - literal).abs() < 1e-12, "fast {fast} literal {literal} for {spec:?}");
                let three = sys.infer3([x1, 0.1, -x2], [x2, -0.2, x1]);
                let one = [sys.infer(x1, x2), sys.infer(0.1, -0.2), sys.infer(-x2, x1)];
                prop_assert_eq!(three.map(f64::to_bits), one.map(f64::to_bits));
            }
        }

        #[test]
        fn output_stays_within_the_extreme_singletons(x1 in -3.0..3.0f64, x2 in -3.0..3.0f64) {
            let y = FuzzySystem::default().infer(x1, x2);
            prop_assert!((-1.0..=1.0).contains(&y), "y = {y}");
        }

        #[test]
        fn output_is_odd_symmetric_with_the_paper_rules(x1 in -1.5..1.5f64, x2 in -1.5..1.5f64) {
            let f = FuzzySystem::default();
            prop_assert!((f.infer(x1, x2) + f.infer(-x1, -x2)).abs() < 1e-12);
        }

        #[test]
        fn output_does_not_fall_as_either_input_rises(
            x1 in -1.0..1.0f64, x2 in -1.0..1.0f64, dx in 0.0..0.5f64,
        ) {
            let f = FuzzySystem::default();
            prop_assert!(f.infer(x1 + dx, x2) >= f.infer(x1, x2) - 1e-12);
            prop_assert!(f.infer(x1, x2 + dx) >= f.infer(x1, x2) - 1e-12);
        }
    }
}
