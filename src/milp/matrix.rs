//! A [`MilpModel`] as arrays: the objective vector, the row matrix in compressed sparse row
//! (CSR) form, row and column bounds and integrality. This is the shape array-based solvers
//! take (`scipy.optimize.milp`, HiGHS' `passModel`), and what the Python package hands to
//! scipy; the LP and MPS printers ([`print`](mod@super::print)) are the text forms of the same model.

use super::model::{MilpModel, Sense, VarKind};

/// The integrality code of a continuous column in [`MatrixForm::integrality`] (scipy's `0`).
pub const INTEGRALITY_CONTINUOUS: u8 = 0;
/// The integrality code of an integer or binary column (scipy's `1`; a binary column's
/// bounds are `[0, 1]`).
pub const INTEGRALITY_INTEGER: u8 = 1;

/// A model as `minimize c . x + objective_offset` subject to `row_lo <= A x <= row_hi`,
/// `col_lo <= x <= col_hi`, `x[j]` integer where `integrality[j] == 1`.
///
/// A maximisation is stored negated (`c` is minus the model's objective, and so is
/// `objective_offset`): `sense` says which, and the model's optimum is
/// `sense_sign * (c . x + objective_offset)`.
#[derive(Clone, Debug, PartialEq)]
pub struct MatrixForm {
    /// The minimisation objective, one entry per column.
    pub c: Vec<f64>,
    /// The constant of the minimisation objective.
    pub objective_offset: f64,
    /// The model's own sense (the arrays are always a minimisation).
    pub sense: Sense,
    /// CSR row pointers: the entries of row `i` are `indptr[i] .. indptr[i + 1]` (length
    /// `rows + 1`).
    pub indptr: Vec<usize>,
    /// CSR column indices, ascending within a row.
    pub indices: Vec<usize>,
    /// CSR values.
    pub data: Vec<f64>,
    /// Row lower bounds (may be `-inf`).
    pub row_lo: Vec<f64>,
    /// Row upper bounds (may be `+inf`).
    pub row_hi: Vec<f64>,
    /// Column lower bounds (may be `-inf`).
    pub col_lo: Vec<f64>,
    /// Column upper bounds (may be `+inf`).
    pub col_hi: Vec<f64>,
    /// [`INTEGRALITY_CONTINUOUS`] or [`INTEGRALITY_INTEGER`] per column.
    pub integrality: Vec<u8>,
    /// Column names, as in the LP file.
    pub col_names: Vec<String>,
    /// Row names, as in the LP file.
    pub row_names: Vec<String>,
}

impl MatrixForm {
    /// The arrays of `model`.
    pub fn new(model: &MilpModel) -> MatrixForm {
        let sign = match model.sense() {
            Sense::Minimize => 1.0,
            Sense::Maximize => -1.0,
        };
        let vars = model.vars();
        let mut c = vec![0.0; vars.len()];
        for (var, coef) in model.objective().terms() {
            if let Some(slot) = c.get_mut(var.index()) {
                *slot = sign * coef;
            }
        }
        let rows = model.rows();
        let mut indptr = Vec::with_capacity(rows.len() + 1);
        let mut indices = Vec::with_capacity(model.num_nonzeros());
        let mut data = Vec::with_capacity(model.num_nonzeros());
        indptr.push(0);
        for row in rows {
            // `LinExpr` keeps its terms ordered by column, so each row is sorted.
            for (var, coef) in row.expr.terms() {
                indices.push(var.index());
                data.push(coef);
            }
            indptr.push(indices.len());
        }
        MatrixForm {
            c,
            objective_offset: sign * model.objective().constant_term(),
            sense: model.sense(),
            indptr,
            indices,
            data,
            row_lo: rows.iter().map(|r| r.lo).collect(),
            row_hi: rows.iter().map(|r| r.hi).collect(),
            col_lo: vars.iter().map(|v| v.lo).collect(),
            col_hi: vars.iter().map(|v| v.hi).collect(),
            integrality: vars
                .iter()
                .map(|v| match v.kind {
                    VarKind::Continuous => INTEGRALITY_CONTINUOUS,
                    VarKind::Binary | VarKind::Integer => INTEGRALITY_INTEGER,
                })
                .collect(),
            col_names: vars.iter().map(|v| v.name.clone()).collect(),
            row_names: rows.iter().map(|r| r.name.clone()).collect(),
        }
    }

    /// Number of rows.
    pub fn num_rows(&self) -> usize {
        self.row_lo.len()
    }

    /// Number of columns.
    pub fn num_cols(&self) -> usize {
        self.c.len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::milp::model::{LinExpr, Origin};

    #[test]
    fn rows_become_csr_and_maximisation_is_negated() {
        let mut m = MilpModel::new();
        let x = m.add_var("x", VarKind::Continuous, -1.0, 2.0, Origin::default());
        let b = m.add_var("b", VarKind::Binary, -5.0, 5.0, Origin::default());
        let mut e = LinExpr::term(b, 3.0);
        e.add_term(x, 2.0);
        e.add_constant(1.0);
        m.add_row("r0", 0.0, e, 4.0, Origin::default());
        m.add_row(
            "r1",
            f64::NEG_INFINITY,
            LinExpr::term(b, -1.0),
            0.5,
            Origin::default(),
        );
        let mut obj = LinExpr::term(x, 1.5);
        obj.add_constant(7.0);
        m.set_objective(Sense::Maximize, obj);

        let f = MatrixForm::new(&m);
        assert_eq!(f.c, [-1.5, 0.0]);
        assert_eq!(f.objective_offset, -7.0);
        assert_eq!(f.indptr, [0, 2, 3]);
        assert_eq!(f.indices, [0, 1, 1]);
        assert_eq!(f.data, [2.0, 3.0, -1.0]);
        // The row constant 1 moved into the bounds.
        assert_eq!(f.row_lo, [-1.0, f64::NEG_INFINITY]);
        assert_eq!(f.row_hi, [3.0, 0.5]);
        assert_eq!(f.col_lo, [-1.0, 0.0]);
        assert_eq!(f.col_hi, [2.0, 1.0]);
        assert_eq!(f.integrality, [INTEGRALITY_CONTINUOUS, INTEGRALITY_INTEGER]);
        assert_eq!(f.col_names, ["x", "b"]);
        assert_eq!((f.num_rows(), f.num_cols()), (2, 2));
    }
}
