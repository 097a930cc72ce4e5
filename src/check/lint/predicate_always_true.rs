//! `stlc::lint::predicate_always_true`: a comparison that every value in the declared
//! ranges satisfies, with room to spare.

use miette::Diagnostic;
use thiserror::Error;

use super::{LintContext, predicate_ranges};
use crate::diag::Diagnostics;
use crate::hir::CmpOp;
use crate::span::Span;
use crate::text::fmt_num;

declare_lint! {
    doc = r#"## What it does
Flags comparisons that are true for every value of their signals inside the declared ranges
(`in [lo, hi]`), and comparisons of constants that are true. A comparison that only restates
a declared bound (`u <= 26.5 kW` with `u in [0, 26.5]`) is not flagged: writing the bound
out keeps a spec readable on its own.

## Why is this bad?
A predicate that always holds constrains nothing; it usually means a wrong number, a wrong
unit (`40 K` for `40 degC`), or a comparison written the wrong way round.

## Example
```stl
output y : degC in [0, 100];
spec s = always[0 s, end] (y <= 400 degC);
```
Use instead:
```stl
spec s = always[0 s, end] (y <= 40 degC);
```"#;
    /// A predicate true everywhere in the declared ranges.
    #[derive(Clone, Debug, Error, Diagnostic, PartialEq)]
    #[error("this comparison is always true inside the declared ranges")]
    #[diagnostic(
        code(stlc::lint::predicate_always_true),
        severity(Warning),
        help("its left side minus its right side lies in [{lo}, {hi}] for all declared signal values, so it constrains nothing; check the numbers, the units and the direction")
    )]
    pub struct PredicateAlwaysTrue {
        /// Least value of `lhs - rhs`.
        pub lo: String,
        /// Greatest value.
        pub hi: String,
        /// The comparison.
        #[label("always true")]
        pub at: Span,
    }
}

/// Whether `lo <= lhs - rhs <= hi` makes the comparison hold with slack (a bound that
/// touches the range exactly is a restatement and does not count).
fn always(op: CmpOp, lo: f64, hi: f64) -> bool {
    match op {
        CmpOp::Ge | CmpOp::Gt => lo > 0.0,
        CmpOp::Le | CmpOp::Lt => hi < 0.0,
        CmpOp::Eq => lo == 0.0 && hi == 0.0,
    }
}

/// Reports every vacuous predicate.
pub(crate) fn check(ctx: &LintContext<'_>, out: &mut Diagnostics) {
    for (at, op, lo, hi) in predicate_ranges(ctx.spec) {
        if always(op, lo, hi) {
            out.warning(PredicateAlwaysTrue {
                lo: fmt_num(lo),
                hi: fmt_num(hi),
                at,
            });
        }
    }
}
