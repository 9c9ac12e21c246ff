//! The order in which a batch's candidates take their lanes.
//!
//! A lane group runs until its last lane ends (its run diverged, was cut short or ran its
//! course), and the lanes that ended before idle on (CHANGELOG.md's lab notebook, "Lane order", counts
//! them). An agent moves little from one iteration to the next, so how long its runs lasted
//! in the last batch is a fair guess of how long they last now: putting the candidates
//! longest-lived first makes the groups hold runs that end together. Which runs share a group changes no exact score (each
//! lane's episode is its own, bit for bit) and no decision of the optimiser (a candidate is
//! cut on its own books, into its own range): the order decides how long the lanes run.

/// How long each candidate's runs lasted in the last batch, and from it the order of the
/// next one.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct LaneOrder {
    /// Steps run by the longest of each candidate's runs, by candidate index.
    last_steps: Vec<u64>,
}

impl LaneOrder {
    /// The candidates of a batch of `n`, longest-lived first by the last batch (ties, and a
    /// batch of another size than the last, in their own order).
    pub fn order(&self, n: usize) -> Vec<usize> {
        let mut order: Vec<usize> = (0..n).collect();
        if self.last_steps.len() == n {
            // Stable: equal guesses keep the candidates' order.
            order.sort_by_key(|&c| std::cmp::Reverse(self.last_steps[c]));
        }
        order
    }

    /// Remembers how many steps each candidate's longest run lasted (`steps[c]`, by candidate
    /// index) for the next batch.
    pub fn learn(&mut self, steps: Vec<u64>) {
        self.last_steps = steps;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn candidates_go_longest_lived_first_and_ties_keep_their_order() {
        let mut order = LaneOrder::default();
        assert_eq!(order.order(4), [0, 1, 2, 3], "nothing learnt yet");
        order.learn(vec![700, 20_000, 700, 5_300]);
        assert_eq!(order.order(4), [1, 3, 0, 2]);
        // A batch of another size (the next phase) starts in its own order.
        assert_eq!(order.order(3), [0, 1, 2]);
    }
}
