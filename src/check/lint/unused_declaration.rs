//! `stlc::lint::unused_declaration`: a `param`, `const` or `let` nobody refers to.

use miette::Diagnostic;
use thiserror::Error;

use super::LintContext;
use crate::diag::Diagnostics;
use crate::span::Span;
use crate::syntax::ast::DeclKind;

declare_lint! {
    doc = r#"## What it does
Flags `param`, `const` and `let` declarations that no other declaration refers to.
Signals are not flagged: they describe the plant's interface (the paper's outside
temperature `w` is a disturbance the predictor needs even though no spec mentions it).

## Why is this bad?
An unused `let` is often a formula that was meant to be part of a `spec` but was forgotten,
so the requirement is weaker than intended. An unused `param` cannot affect anything,
so overriding it on the command line silently does nothing.

## Example
```stl
let on = u >= 21.2 kW;
let off = u <= 0.01 kW;
spec s = always[0 s, end] on;
```
Use instead:
```stl
spec s = always[0 s, end] (on || off);
```"#;
    /// A declaration that is never used.
    #[derive(Clone, Debug, Error, Diagnostic, PartialEq)]
    #[error("{kind} `{name}` is never used")]
    #[diagnostic(
        code(stlc::lint::unused_declaration),
        severity(Warning),
        help("use it in a `spec`, or remove it")
    )]
    pub struct UnusedDeclaration {
        /// `param`, `const` or `let`.
        pub kind: String,
        /// The name.
        pub name: String,
        /// The name in its declaration.
        #[label("declared here")]
        pub at: Span,
    }
}

/// Reports every unused param, const and let.
pub(crate) fn check(ctx: &LintContext<'_>, out: &mut Diagnostics) {
    for (decl, used) in ctx.decls.iter().zip(ctx.used) {
        let (kind, name) = match &decl.kind {
            DeclKind::Value {
                overridable, name, ..
            } => (if *overridable { "param" } else { "const" }, name),
            DeclKind::Let { name, .. } => ("let", name),
            _ => continue,
        };
        if !used {
            out.warning(UnusedDeclaration {
                kind: kind.to_owned(),
                name: ctx.src(name.span).to_owned(),
                at: name.span,
            });
        }
    }
}
