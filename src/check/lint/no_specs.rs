//! `stlc::lint::no_specs`: a file without any `spec`.

use miette::Diagnostic;
use thiserror::Error;

use super::LintContext;
use crate::diag::Diagnostics;
use crate::span::Span;

declare_lint! {
    doc = r#"## What it does
Flags a spec file that declares no `spec`.

## Why is this bad?
Only `spec` declarations are enforced by the controller and evaluated by the monitor; `let`s
are just names. A file without specs checks nothing, which is usually a file that was cut
short or a `spec` written as `let`.

## Example
```stl
period 60 s;
output y : degC;
let warm = always[0 s, end] (y >= 40 degC);
```
Use instead:
```stl
spec warm = always[0 s, end] (y >= 40 degC);
```"#;
    /// A file without specs.
    #[derive(Clone, Debug, Error, Diagnostic, PartialEq)]
    #[error("the file declares no `spec`")]
    #[diagnostic(
        code(stlc::lint::no_specs),
        severity(Warning),
        help("add a requirement, e.g. `spec warm = always[0 s, end] (y >= 40 degC);`")
    )]
    pub struct NoSpecs {
        /// The start of the file.
        #[label("no `spec` in this file")]
        pub at: Span,
    }
}

/// Reports a file without requirements.
pub(crate) fn check(ctx: &LintContext<'_>, out: &mut Diagnostics) {
    if ctx.spec.requirements.is_empty() {
        out.warning(NoSpecs {
            at: Span::new(0, 0),
        });
    }
}
