//! The fuzzy PD core of the fuzzy PID (paper section 4, eq 17, Table 1).
//!
//! Two inputs, each in [-1, 1] (the gains scale them there; anything outside is clipped),
//! five Gaussian membership functions per input, product inference over the 5x5 rule table,
//! singleton outputs and weighted-average defuzzification:
//! `y = sum_ij mu_i(x1) mu_j(x2) g(rule_ij) / sum_ij mu_i(x1) mu_j(x2)` (eq 17).
//! Since the firing strength of rule (i, j) is a product, the denominator factors into
//! `(sum_i mu_i(x1)) (sum_j mu_j(x2))`, and the numerator is `mu(x1)^T G mu(x2)` with the
//! singleton table `G` precomputed: 10 exponentials and 25 multiply-adds per call.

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
            singletons: [-1.0, -0.5, 0.0, 0.5, 1.0],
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
        Self {
            means: spec.means,
            neg_inv_two_var: -1.0 / (2.0 * spec.sigma * spec.sigma),
            table,
            min_out,
            max_out,
        }
    }

    /// The smallest and largest singleton: the output never leaves this range.
    pub fn output_range(&self) -> (f64, f64) {
        (self.min_out, self.max_out)
    }

    fn memberships(&self, x: f64) -> [f64; SETS] {
        let mut mu = [0.0; SETS];
        for (m, &c) in mu.iter_mut().zip(&self.means) {
            let d = x - c;
            *m = (d * d * self.neg_inv_two_var).exp();
        }
        mu
    }

    /// The crisp output for inputs `x1` (scaled error) and `x2` (scaled error rate), each
    /// clipped to [-1, 1]; a NaN input gives NaN.
    #[inline]
    pub fn infer(&self, x1: f64, x2: f64) -> f64 {
        let m1 = self.memberships(x1.clamp(-1.0, 1.0));
        let m2 = self.memberships(x2.clamp(-1.0, 1.0));
        let mut num = 0.0;
        for (row, &a) in self.table.iter().zip(&m1) {
            let mut r = 0.0;
            for (&g, &b) in row.iter().zip(&m2) {
                r += g * b;
            }
            num += a * r;
        }
        let den: f64 = m1.iter().sum::<f64>() * m2.iter().sum::<f64>();
        // The inputs are clipped to [-1, 1], so for a sane sigma some membership is far from
        // zero; the clamp only guards against rounding past the extreme singletons.
        (num / den).clamp(self.min_out, self.max_out)
    }
}

impl Default for FuzzySystem {
    fn default() -> Self {
        Self::new(&FuzzySpec::paper())
    }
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

    proptest! {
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
