//! `stlc::lint::single_sample_interval`: `[a, a]`, an interval of one sample.

use miette::Diagnostic;
use thiserror::Error;

use super::LintContext;
use crate::diag::Diagnostics;
use crate::hir::{Bound, Formula};
use crate::span::Span;

declare_lint! {
    doc = r#"## What it does
Flags temporal operators whose interval `[a, b]` covers a single sample (`a == b` after
rounding to the period), such as `eventually[0 s, 0 s]`.

## Why is this bad?
On one sample `always`, `eventually`, `historically` and `once` all mean the same thing:
the operand at that sample. `eventually[0 s, 0 s] φ` is just `φ`. A window such as
`[0 s, 600 s]` was probably meant, or a bound was written in the wrong unit.

## Example
```stl
period 60 s;
output y : degC;
spec s = eventually[0 s, 0 s] (y >= 40 degC);
```
Use instead:
```stl
spec s = eventually[0 s, 600 s] (y >= 40 degC);
```"#;
    /// An interval of a single sample.
    #[derive(Clone, Debug, Error, Diagnostic, PartialEq)]
    #[error("interval `{text}` covers a single sample")]
    #[diagnostic(
        code(stlc::lint::single_sample_interval),
        severity(Warning),
        help("on one sample the operator only shifts its operand; write `[a, b]` with `a < b` if a window was meant")
    )]
    pub struct SingleSampleInterval {
        /// The interval as written.
        pub text: String,
        /// The interval.
        #[label("one sample")]
        pub at: Span,
    }
}

/// Reports every single-sample interval.
pub(crate) fn check(ctx: &LintContext<'_>, out: &mut Diagnostics) {
    for &(id, span) in ctx.interval_spans {
        let Some(node) = ctx.spec.formulas.get(id.index()) else {
            continue;
        };
        let iv = match &node.kind {
            Formula::Always(iv, _)
            | Formula::Eventually(iv, _)
            | Formula::Historically(iv, _)
            | Formula::Once(iv, _)
            | Formula::Until(iv, ..)
            | Formula::Release(iv, ..)
            | Formula::Since(iv, ..) => *iv,
            _ => continue,
        };
        if iv.hi == Bound::Samples(iv.lo) {
            out.warning(SingleSampleInterval {
                text: ctx.src(span).to_owned(),
                at: span,
            });
        }
    }
}
