//! The derivation of the `reconstructed` coefficient set from the printed one:
//! [`Plant`] → [`Plant`] with the ambient losses scaled and the diagonals rebalanced.

use super::model::Plant;

impl Plant {
    /// Scales every ambient-loss term (a term linear in the disturbance `w` alone) by
    /// `ambient_scale`, then sets the diagonal term of each such row (the term linear in that
    /// row's own state) to minus the sum of the row's other linear terms in the states and
    /// `w`. Rows without an ambient-loss term are unchanged.
    ///
    /// With `ambient_scale = 1e-8` this maps `table-a` onto `reconstructed`: the printed
    /// diagonals are, to two significant figures, exactly these sums (docs/plant.md), so the
    /// rows keep the structure "heat flows in from neighbours and out by the same amount"
    /// while the losses to the ambient become small.
    pub fn rebalanced(&self, ambient_scale: f64) -> Plant {
        let n = self.dim();
        let w_index = n + 1;
        let is_linear_in = |exponents: &[u32], var: usize| {
            exponents
                .iter()
                .enumerate()
                .all(|(j, p)| if j == var { *p == 1 } else { *p == 0 })
        };
        let mut terms = self.terms.clone();
        for row in 0..n {
            let has_ambient = terms
                .iter()
                .any(|t| t.row == row && is_linear_in(&t.exponents, w_index));
            if !has_ambient {
                continue;
            }
            for t in terms.iter_mut() {
                if t.row == row && is_linear_in(&t.exponents, w_index) {
                    t.coefficient *= ambient_scale;
                }
            }
            // Linear in one state (other than the row's own) or in w: the flows into the row.
            let inflow: f64 = terms
                .iter()
                .filter(|t| {
                    t.row == row
                        && !is_linear_in(&t.exponents, row)
                        && ((0..n).any(|j| is_linear_in(&t.exponents, j))
                            || is_linear_in(&t.exponents, w_index))
                })
                .map(|t| t.coefficient)
                .sum();
            for t in terms.iter_mut() {
                if t.row == row && is_linear_in(&t.exponents, row) {
                    t.coefficient = -inflow;
                }
            }
        }
        let mut out = self.clone();
        out.compiled = super::model::Compiled::new(n, &terms);
        out.terms = terms;
        out
    }
}
