//! The applied inputs made exact on the spec's input-only rows.
//!
//! A solver meets its rows to a feasibility tolerance: HiGHS to 1e-7, the QP relaxations of
//! branch and bound to [`crate::milp::miqp::ROW_TOL`]. A plan with `q1 = 3`, `q2 = 2.00000005`
//! against `q1 + q2 <= 5` is optimal for the solver and violated for the monitor, which is the
//! one semantics. Single-input thresholds are snapped per input ([`super::decide::snap`]); a row over
//! several inputs is repaired here, by moving one of its inputs onto the row's boundary.

use crate::hir::SignalId;
use crate::ir::{NodeKind, Program};

use super::decide::INPUT_SNAP_TOL;
use crate::mpc::binding::BoundInput;

/// How many times the rows are swept: repairing one row can move another near-active row
/// (sharing an input) out by as much as the repair moved the input; a second sweep catches
/// it, and a third leaves room for a chain of three rows.
const REPAIR_SWEEPS: usize = 3;

/// A non-strict predicate `sum a_i u_i + c >= 0` over at least two spec inputs and nothing
/// else, with the inputs as indices into the controller's input bindings.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct InputRow {
    terms: Vec<(usize, f64)>,
    constant: f64,
}

/// Input `i` at `sample` of a plan; NaN outside it (a row with a NaN is left alone).
fn at(plan: &[Vec<f64>], i: usize, sample: usize) -> f64 {
    plan.get(i)
        .and_then(|u| u.get(sample))
        .copied()
        .unwrap_or(f64::NAN)
}

impl InputRow {
    /// The row's value at one sample of a plan (`plan[input][sample]`).
    fn value(&self, plan: &[Vec<f64>], sample: usize) -> f64 {
        self.terms
            .iter()
            .fold(self.constant, |acc, &(i, a)| acc + a * at(plan, i, sample))
    }

    /// How far above zero the row must be for every order of summing its terms to give a
    /// nonnegative value: the textbook bound on a sum's rounding error, `n * eps * sum |x|`
    /// (Higham, *Accuracy and Stability of Numerical Algorithms*, 4.2). The monitor sums in
    /// the order of the source expression, not the IR's.
    fn rounding_margin(&self, plan: &[Vec<f64>], sample: usize) -> f64 {
        let magnitude = self.terms.iter().fold(self.constant.abs(), |acc, &(i, a)| {
            acc + (a * at(plan, i, sample)).abs()
        });
        (self.terms.len() + 1) as f64 * f64::EPSILON * magnitude
    }

    /// The largest violation that counts as the solver's tolerance rather than a choice (a
    /// row inside a false disjunct may be violated by any amount): [`INPUT_SNAP_TOL`] per
    /// unit of the coefficients.
    fn tolerance(&self) -> f64 {
        INPUT_SNAP_TOL * self.terms.iter().map(|(_, a)| a.abs()).sum::<f64>()
    }
}

/// The input-only rows of `program` over the bound `inputs`.
pub(crate) fn input_rows(program: &Program, inputs: &[BoundInput]) -> Vec<InputRow> {
    let index = |s: SignalId| inputs.iter().position(|b| b.signal == s);
    let mut rows: Vec<InputRow> = Vec::new();
    for node in &program.nodes {
        let NodeKind::Pred(p) = &node.kind else {
            continue;
        };
        if p.strict || p.terms.len() < 2 {
            continue;
        }
        let Some(terms) = p
            .terms
            .iter()
            .map(|&(s, a)| index(s).map(|i| (i, a)))
            .collect::<Option<Vec<_>>>()
        else {
            continue;
        };
        let row = InputRow {
            terms,
            constant: p.constant,
        };
        if !rows.contains(&row) {
            rows.push(row);
        }
    }
    rows
}

/// Moves inputs of `plan` (`plan[input][sample]`, already snapped) so that every row within
/// its tolerance of being met is met with its rounding margin. At each sample and row, the
/// input moved is the one with the largest coefficient among those not sitting on one of
/// their thresholds and with room inside their bounds; a row with no such input is left.
pub(crate) fn repair(plan: &mut [Vec<f64>], rows: &[InputRow], inputs: &[BoundInput]) {
    let samples = plan.iter().map(Vec::len).min().unwrap_or(0);
    for sample in 0..samples {
        for _ in 0..REPAIR_SWEEPS {
            let mut moved = false;
            for row in rows {
                moved |= repair_row(plan, row, inputs, sample);
            }
            if !moved {
                break;
            }
        }
    }
}

/// Repairs one row at one sample; whether an input moved. Inputs are tried by decreasing
/// coefficient; each moves as far as its bounds allow, until the row is met.
fn repair_row(plan: &mut [Vec<f64>], row: &InputRow, inputs: &[BoundInput], sample: usize) -> bool {
    let mut value = row.value(plan, sample);
    let mut margin = row.rounding_margin(plan, sample);
    if !value.is_finite() || value >= margin || value < -row.tolerance() {
        return false;
    }
    let mut order: Vec<(usize, f64)> = row.terms.clone();
    order.sort_by(|x, y| y.1.abs().total_cmp(&x.1.abs()));
    let mut moved = false;
    for (i, a) in order {
        let (Some(input), Some(u)) = (
            inputs.get(i),
            plan.get_mut(i).and_then(|u| u.get_mut(sample)),
        ) else {
            continue;
        };
        if input.thresholds.contains(u) {
            continue;
        }
        // Aim at twice the margin, so that the rounding of the move keeps it above one.
        let shortfall = 2.0 * margin - value;
        let target = (*u + shortfall / a).clamp(input.bounds.0, input.bounds.1);
        if target == *u {
            continue;
        }
        *u = target;
        moved = true;
        value = row.value(plan, sample);
        margin = row.rounding_margin(plan, sample);
        if value >= 0.0 {
            break;
        }
    }
    moved
}

#[cfg(test)]
mod tests {
    use super::*;

    fn input(signal: u32, bounds: (f64, f64), thresholds: Vec<f64>) -> BoundInput {
        BoundInput {
            signal: SignalId(signal),
            model: signal as usize,
            bounds,
            thresholds,
        }
    }

    /// `5 - q1 - q2 >= 0`.
    fn shared_source() -> InputRow {
        InputRow {
            terms: vec![(0, -1.0), (1, -1.0)],
            constant: 5.0,
        }
    }

    #[test]
    fn a_row_missed_by_the_solver_tolerance_is_met_by_the_input_off_its_threshold() {
        let inputs = [
            input(0, (0.0, 5.0), vec![3.0]),
            input(1, (0.0, 5.0), vec![]),
        ];
        let mut plan = vec![vec![3.0, 1.0], vec![2.000_000_05, 1.0]];
        repair(&mut plan, &[shared_source()], &inputs);
        assert_eq!(plan[0], vec![3.0, 1.0], "q1 sits on its threshold");
        assert!(5.0 - plan[0][0] - plan[1][0] >= 0.0);
        assert!(
            5.0 - plan[1][0] - plan[0][0] >= 0.0,
            "either summation order"
        );
        assert!(
            (plan[1][0] - 2.0).abs() < 1e-13,
            "moved by the rounding margin only"
        );
        assert_eq!(plan[1][1], 1.0, "a row met with room is not touched");
    }

    #[test]
    fn a_violation_beyond_the_tolerance_is_a_choice_and_is_kept() {
        let inputs = [input(0, (0.0, 5.0), vec![]), input(1, (0.0, 5.0), vec![])];
        let mut plan = vec![vec![3.0], vec![2.5]];
        repair(&mut plan, &[shared_source()], &inputs);
        assert_eq!(plan, vec![vec![3.0], vec![2.5]]);
    }

    #[test]
    fn an_input_moves_only_as_far_as_its_bound() {
        // The margin would take q2 below 0; at 0 the row holds exactly.
        let inputs = [
            input(0, (0.0, 5.0), vec![5.0]),
            input(1, (0.0, 5.0), vec![]),
        ];
        let mut plan = vec![vec![5.0], vec![1e-8]];
        repair(&mut plan, &[shared_source()], &inputs);
        assert_eq!(plan, vec![vec![5.0], vec![0.0]]);
    }

    #[test]
    fn inputs_on_their_thresholds_are_left_even_if_the_row_stays_missed() {
        let inputs = [
            input(0, (0.0, 5.0), vec![3.0]),
            input(1, (0.0, 5.0), vec![2.000_000_05]),
        ];
        let mut plan = vec![vec![3.0], vec![2.000_000_05]];
        repair(&mut plan, &[shared_source()], &inputs);
        assert_eq!(plan, vec![vec![3.0], vec![2.000_000_05]]);
    }
}
