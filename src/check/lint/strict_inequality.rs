//! `stlc::lint::strict_inequality`: `<` or `>` on a continuous signal.

use miette::Diagnostic;
use thiserror::Error;

use super::LintContext;
use crate::diag::{Diagnostics, Suggestion};
use crate::hir::{CmpOp, Formula, FormulaId};
use crate::span::Span;

declare_lint! {
    doc = r#"## What it does
Flags strict comparisons (`<`, `>`) whose sides depend on a signal.

## Why is this bad?
Signals are continuous. A MILP cannot express `x < c` exactly: the compiler enforces
`x <= c - ε` with a small documented tolerance ε (see docs/encoding.md), so values within ε of
the bound are rejected by the controller although they satisfy the spec, and the monitor and
the controller may disagree on them. Usually the boundary value itself is acceptable.

## Example
```stl
input u : kW in [0, 26.5];
spec s = always[0 s, end] (u > 0.001 kW);
```
Use instead:
```stl
spec s = always[0 s, end] (u >= 0.001 kW);
```"#;
    /// A strict comparison on a continuous signal.
    #[derive(Clone, Debug, Error, Diagnostic, PartialEq)]
    #[error("strict inequality on continuous signal `{signal}`")]
    #[diagnostic(
        code(stlc::lint::strict_inequality),
        severity(Warning),
        help("the MILP enforces `{op}` with a small tolerance (docs/encoding.md); write `{fix}` if the boundary value is acceptable")
    )]
    pub struct StrictInequality {
        /// A signal in the comparison.
        pub signal: String,
        /// `<` or `>`.
        pub op: String,
        /// `<=` or `>=`.
        pub fix: String,
        /// The comparison.
        #[label("strict comparison")]
        pub at: Span,
    }
}

/// Reports every strict predicate over signals.
pub(crate) fn check(ctx: &LintContext<'_>, out: &mut Diagnostics) {
    for (index, node) in ctx.spec.formulas.iter().enumerate() {
        let Formula::Predicate(p) = &node.kind else {
            continue;
        };
        let (op, fix) = match p.op {
            CmpOp::Lt => ("<", "<="),
            CmpOp::Gt => (">", ">="),
            _ => continue,
        };
        let Some(&(s, _)) = p.expr.terms.first() else {
            continue;
        };
        let signal = ctx
            .spec
            .signals
            .get(s.index())
            .map_or(String::new(), |s| s.name.clone());
        let id = FormulaId(u32::try_from(index).unwrap_or(u32::MAX));
        let fixes = ctx
            .operator_span(id)
            .map(|span| Suggestion {
                span,
                replacement: fix.to_owned(),
            })
            .into_iter()
            .collect();
        out.warning_suggesting(
            StrictInequality {
                signal,
                op: op.to_owned(),
                fix: fix.to_owned(),
                at: node.span,
            },
            fixes,
        );
    }
}
