//! Interval bounds of affine expressions and the big-M constants derived from them.
//!
//! Input: a [`LinExpr`] and the column bounds of a [`MilpModel`] (declared signal ranges,
//! predictor bounds propagated from input ranges, the robustness column's bound). Output:
//! [`Bounds`] and [`BigM`]. A [`BigM`] can only be built here, from bounds: no literal
//! constant ever stands in for one.

use super::model::{LinExpr, MilpModel, VarId};

/// Above this value a big-M constant meets HiGHS' tolerances: with the default
/// `mip_feasibility_tolerance` of 1e-6, a binary accepted at `1 - 1e-6` relaxes a guarded row
/// by `M * 1e-6`, which reaches 1e-2 signal units here. The encoder warns beyond it.
pub const LARGE_BIG_M: f64 = 1e4;

/// A closed interval `[lo, hi]`; either end may be infinite.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Bounds {
    /// Lower end.
    pub lo: f64,
    /// Upper end.
    pub hi: f64,
}

/// Interval bounds of `expr` over the model's column bounds. Also reports, for an infinite
/// end, a column responsible for it.
pub fn bounds(model: &MilpModel, expr: &LinExpr) -> (Bounds, Option<VarId>) {
    let mut lo = expr.constant_term();
    let mut hi = lo;
    let mut culprit = None;
    for (var, coef) in expr.terms() {
        let (vlo, vhi) = model
            .var(var)
            .map_or((f64::NEG_INFINITY, f64::INFINITY), |v| (v.lo, v.hi));
        let (tlo, thi) = if coef >= 0.0 {
            (coef * vlo, coef * vhi)
        } else {
            (coef * vhi, coef * vlo)
        };
        if !tlo.is_finite() && culprit.is_none() {
            culprit = Some(var);
        }
        lo += tlo;
        hi += thi;
    }
    (Bounds { lo, hi }, culprit)
}

/// The lower bound of `expr`, or the column that makes it infinite.
pub fn lower_bound(model: &MilpModel, expr: &LinExpr) -> Result<f64, VarId> {
    let mut lo = expr.constant_term();
    for (var, coef) in expr.terms() {
        let (vlo, vhi) = model
            .var(var)
            .map_or((f64::NEG_INFINITY, f64::INFINITY), |v| (v.lo, v.hi));
        let t = if coef >= 0.0 { coef * vlo } else { coef * vhi };
        if !t.is_finite() {
            return Err(var);
        }
        lo += t;
    }
    Ok(lo)
}

/// A big-M constant: enough slack to relax a row `expr >= target` completely.
#[derive(Clone, Copy, Debug, PartialEq, PartialOrd)]
pub struct BigM(f64);

impl BigM {
    /// The constant that relaxes `expr >= target` when its guard is off: `target - lo(expr)`.
    /// `Ok(None)` when the row holds for every value in the bounds (no row needed);
    /// `Err(column)` when `expr` has no finite lower bound.
    pub fn to_relax(model: &MilpModel, expr: &LinExpr, target: f64) -> Result<Option<BigM>, VarId> {
        let lo = lower_bound(model, expr)?;
        let m = target - lo;
        Ok((m > 0.0).then_some(BigM(m)))
    }

    /// The value.
    pub fn value(self) -> f64 {
        self.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::milp::model::{Origin, VarKind};

    #[test]
    fn bounds_follow_coefficient_signs() {
        let mut m = MilpModel::new();
        let x = m.add_var("x", VarKind::Continuous, 0.0, 10.0, Origin::default());
        let y = m.add_var("y", VarKind::Continuous, -1.0, 2.0, Origin::default());
        let mut e = LinExpr::term(x, 2.0);
        e.add_term(y, -3.0);
        e.add_constant(1.0);
        let (b, culprit) = bounds(&m, &e);
        assert_eq!(b, Bounds { lo: -5.0, hi: 24.0 });
        assert_eq!(culprit, None);
        let big_m = BigM::to_relax(&m, &e, 0.0).unwrap().unwrap();
        assert_eq!(big_m.value(), 5.0);
    }

    #[test]
    fn unbounded_column_is_reported() {
        let mut m = MilpModel::new();
        let x = m.add_var(
            "x",
            VarKind::Continuous,
            0.0,
            f64::INFINITY,
            Origin::default(),
        );
        assert_eq!(BigM::to_relax(&m, &LinExpr::term(x, -1.0), 0.0), Err(x));
        assert_eq!(BigM::to_relax(&m, &LinExpr::term(x, 1.0), 0.0), Ok(None));
    }
}
