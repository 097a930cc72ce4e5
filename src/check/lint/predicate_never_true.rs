//! `stlc::lint::predicate_never_true`: a comparison that no value in the declared ranges
//! satisfies.

use miette::Diagnostic;
use thiserror::Error;

use super::{LintContext, predicate_ranges};
use crate::diag::Diagnostics;
use crate::hir::CmpOp;
use crate::span::Span;
use crate::text::fmt_num;

declare_lint! {
    doc = r#"## What it does
Flags comparisons that are false for every value of their signals inside the declared
ranges (`in [lo, hi]`), and comparisons of constants that are false.

## Why is this bad?
A predicate that can never hold makes every spec that needs it unsatisfiable: the MILP is
infeasible at every step, or the monitor reports a violation no controller could avoid. It is
usually a typo in a number or unit, or a range that was declared too narrow.

## Example
```stl
output y : degC in [0, 100];
spec s = always[0 s, end] (y >= 400 degC);
```
Use instead:
```stl
spec s = always[0 s, end] (y >= 40 degC);
```"#;
    /// A predicate false everywhere in the declared ranges.
    #[derive(Clone, Debug, Error, Diagnostic, PartialEq)]
    #[error("this comparison is never true inside the declared ranges")]
    #[diagnostic(
        code(stlc::lint::predicate_never_true),
        severity(Warning),
        help("its left side minus its right side lies in [{lo}, {hi}] for all declared signal values; check the numbers, the units and the ranges")
    )]
    pub struct PredicateNeverTrue {
        /// Least value of `lhs - rhs`.
        pub lo: String,
        /// Greatest value.
        pub hi: String,
        /// The comparison.
        #[label("never true")]
        pub at: Span,
    }
}

/// Whether `lo <= lhs - rhs <= hi` makes the comparison impossible.
pub(crate) fn never(op: CmpOp, lo: f64, hi: f64) -> bool {
    match op {
        CmpOp::Ge => hi < 0.0,
        CmpOp::Gt => hi <= 0.0,
        CmpOp::Le => lo > 0.0,
        CmpOp::Lt => lo >= 0.0,
        CmpOp::Eq => lo > 0.0 || hi < 0.0,
    }
}

/// Reports every impossible predicate.
pub(crate) fn check(ctx: &LintContext<'_>, out: &mut Diagnostics) {
    for (at, op, lo, hi) in predicate_ranges(ctx.spec) {
        if never(op, lo, hi) {
            out.warning(PredicateNeverTrue {
                lo: fmt_num(lo),
                hi: fmt_num(hi),
                at,
            });
        }
    }
}
