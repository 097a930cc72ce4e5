//! `stlc::lint::horizon_exceeds_end`: a spec that looks further ahead than the run lasts.

use miette::Diagnostic;
use thiserror::Error;

use super::LintContext;
use crate::check::horizons;
use crate::diag::Diagnostics;
use crate::span::Span;
use crate::text::fmt_num;

declare_lint! {
    doc = r#"## What it does
When the run length is known (`stlc check --end 20min`), flags specs whose horizon (how
far ahead of sample 0 they look, without `end` bounds) is longer than the run.

## Why is this bad?
Windows are truncated at the last sample of the run: `eventually[0 s, 2 h] φ` over a
one-hour run only asks for φ within that hour, and `always[0 s, 2 h] φ` only checks the
hour that exists. The spec then means less than it says. Use `end` for "until the end of
the run", or shorten the window.

## Example
```stl
period 60 s;
output y : degC;
spec s = always[0 s, 2 h] (y >= 40 degC);   // with --end 1h
```
Use instead:
```stl
spec s = always[0 s, end] (y >= 40 degC);
```"#;
    /// A spec horizon longer than the run.
    #[derive(Clone, Debug, Error, Diagnostic, PartialEq)]
    #[error("spec `{name}` looks {horizon} s ahead, but the run ends at {end} s")]
    #[diagnostic(
        code(stlc::lint::horizon_exceeds_end),
        severity(Warning),
        help("windows are truncated at the end of the run; use `end` as the upper bound, or shorten the window")
    )]
    pub struct HorizonExceedsEnd {
        /// The spec.
        pub name: String,
        /// Its horizon in seconds.
        pub horizon: String,
        /// The run length in seconds.
        pub end: String,
        /// The spec.
        #[label("horizon longer than the run")]
        pub at: Span,
    }
}

/// Reports each spec with a finite horizon beyond the known end.
pub(crate) fn check(ctx: &LintContext<'_>, out: &mut Diagnostics) {
    let Some(end_s) = ctx.end_s else { return };
    let h = ctx.spec.period_s;
    let all = horizons(ctx.spec);
    for req in &ctx.spec.requirements {
        let reach = all
            .get(req.formula.index())
            .copied()
            .unwrap_or_default()
            .future;
        let ahead_s = reach.samples as f64 * h;
        if !reach.end && ahead_s > end_s {
            out.warning(HorizonExceedsEnd {
                name: req.name.clone(),
                horizon: fmt_num(ahead_s),
                end: fmt_num(end_s),
                at: req.span,
            });
        }
    }
}
