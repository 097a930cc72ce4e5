//! Allowing lints: by the run (`--allow CODE`, [`super::CheckOptions::allow`]) and by the
//! declaration (a `// stlc: allow(code, ...)` comment). Source text + declarations + warnings →
//! the warnings that are not allowed, and errors for allow directives that name no lint.
//!
//! A directive on a line of its own allows the named lints in the next declaration; one after
//! code on the same line allows them in the declaration that line belongs to:
//!
//! ```stl
//! // stlc: allow(strict_inequality)
//! let off = u > 0.001 kW && u < 0.01 kW;
//! let on = u >= 21.2 kW && u <= 26.5 kW; // stlc: allow(strict_inequality)
//! ```

use miette::Diagnostic;
use thiserror::Error;

use super::lint::LINTS;
use crate::diag::{Diag, Diagnostics, Severity, Suggestion};
use crate::span::Span;
use crate::syntax::ast::Decl;

/// The marker that starts a directive inside a line comment.
const DIRECTIVE: &str = "stlc:";

/// `// stlc: allow(strict_inequalty)`: an allow directive naming a lint that does not exist.
#[derive(Debug, Error, Diagnostic)]
#[error("`{name}` is not a lint")]
#[diagnostic(code(stlc::check::unknown_lint), help("{help}"))]
pub struct UnknownLint {
    /// The name as written.
    pub name: String,
    /// The nearest lint name, or the list of lints.
    pub help: String,
    /// Where it is written.
    #[label("in this allow directive")]
    pub at: Span,
}

/// `// stlc: alow(strict_inequality)`: a directive comment that is not `allow(...)`.
#[derive(Debug, Error, Diagnostic)]
#[error("malformed `stlc:` directive")]
#[diagnostic(
    code(stlc::check::malformed_directive),
    help("write `// stlc: allow(lint_name, ...)`, e.g. `// stlc: allow(strict_inequality)`")
)]
pub struct MalformedDirective {
    /// The directive.
    #[label("expected `allow(lint_name, ...)`")]
    pub at: Span,
}

/// The short name of a lint code (`stlc::lint::x` or `x` → `x`) when it names a lint.
pub fn lint_name(code: &str) -> Option<&'static str> {
    let name = code
        .trim()
        .strip_prefix("stlc::lint::")
        .unwrap_or(code.trim());
    LINTS
        .iter()
        .filter_map(|(c, _)| c.strip_prefix("stlc::lint::"))
        .find(|c| *c == name)
}

/// A help line for a name that is not a lint: the nearest lint, or every lint.
pub fn unknown_lint_help(name: &str) -> String {
    let names: Vec<&str> = LINTS
        .iter()
        .filter_map(|(c, _)| c.strip_prefix("stlc::lint::"))
        .collect();
    match crate::text::closest(name, names.iter().copied()) {
        Some(best) => format!("did you mean `{best}`?"),
        None => format!("the lints are {}", names.join(", ")),
    }
}

/// One directive: the lints it allows and the declaration it applies to.
struct Directive {
    lints: Vec<&'static str>,
    decl: usize,
}

/// Removes the warnings that `allow` (short names) or a directive allows, and reports bad
/// directives as errors.
pub(crate) fn apply(text: &str, decls: &[Decl], allow: &[&'static str], diags: &mut Diagnostics) {
    let mut errors = Diagnostics::new();
    let directives = directives(text, decls, &mut errors);
    diags.retain(|d| {
        if d.severity != Severity::Warning {
            return true;
        }
        let code = d.code();
        let Some(name) = lint_name(&code) else {
            return true;
        };
        if allow.contains(&name) {
            return false;
        }
        let Some(span) = d.span() else {
            return true;
        };
        !directives.iter().any(|dir| {
            dir.lints.contains(&name)
                && decls
                    .get(dir.decl)
                    .is_some_and(|decl| decl.span.start <= span.start && span.end <= decl.span.end)
        })
    });
    for d in diags.iter_mut() {
        if let Some(directive) = allow_directive(text, decls, d) {
            d.set_allow_directive(directive);
        }
    }
    diags.extend(errors);
}

/// The directive that would allow the lint `d` in its declaration: a line
/// `// stlc: allow(name)` inserted above the declaration, indented as it is and ended as the
/// file's lines are. `None` for a diagnostic that is not a lint, lies in no declaration, or
/// lies in one that does not start its line.
fn allow_directive(text: &str, decls: &[Decl], d: &Diag) -> Option<Suggestion> {
    if d.severity != Severity::Warning {
        return None;
    }
    let name = lint_name(&d.code())?;
    let span = d.span()?;
    let decl = decls
        .iter()
        .find(|decl| decl.span.start <= span.start && span.end <= decl.span.end)?;
    let decl_start = decl.span.start as usize;
    let before = text.get(..decl_start)?;
    let line_start = before.rfind('\n').map_or(0, |i| i + 1);
    let indent = before.get(line_start..)?;
    // After other code on its line, a directive line above would apply to that code's
    // declaration instead.
    if !indent.chars().all(char::is_whitespace) {
        return None;
    }
    let line_break = match text.get(decl_start..).and_then(|rest| rest.find('\n')) {
        Some(i) if text.get(..decl_start + i)?.ends_with('\r') => "\r\n",
        _ => "\n",
    };
    Some(Suggestion {
        span: Span::new(line_start, line_start),
        replacement: format!("{indent}// {DIRECTIVE} allow({name}){line_break}"),
    })
}

/// Every directive of the text, with the declaration it applies to.
fn directives(text: &str, decls: &[Decl], errors: &mut Diagnostics) -> Vec<Directive> {
    let mut out = Vec::new();
    let mut line_start = 0usize;
    for line in text.split_inclusive('\n') {
        let here = line_start;
        line_start += line.len();
        // The language has no string literals, so `//` always starts a comment.
        let Some(comment_at) = line.find("//") else {
            continue;
        };
        let comment = line.get(comment_at + 2..).unwrap_or("");
        let Some(rest) = comment.trim_start().strip_prefix(DIRECTIVE) else {
            continue;
        };
        let dir_start = here + comment_at;
        let dir_span = Span::new(dir_start, here + line.trim_end().len());
        let Some(list) = rest
            .trim()
            .strip_prefix("allow")
            .map(str::trim_start)
            .and_then(|r| r.strip_prefix('('))
            .and_then(|r| r.strip_suffix(')'))
        else {
            errors.error(MalformedDirective { at: dir_span });
            continue;
        };
        let code_before = !line.get(..comment_at).unwrap_or("").trim().is_empty();
        let pos = offset(here);
        let target = if code_before {
            // The declaration this line belongs to: the last one starting at or before it.
            decls
                .iter()
                .rposition(|d| d.span.start <= offset(here + comment_at))
        } else {
            decls.iter().position(|d| d.span.start >= pos)
        };
        let mut lints = Vec::new();
        for name in list.split(',').map(str::trim).filter(|n| !n.is_empty()) {
            match lint_name(name) {
                Some(l) => lints.push(l),
                None => errors.error(UnknownLint {
                    name: name.to_owned(),
                    help: unknown_lint_help(name),
                    at: dir_span,
                }),
            }
        }
        if let Some(decl) = target {
            out.push(Directive { lints, decl });
        }
    }
    out
}

/// A byte offset as a span position (files over 4 GiB are refused before checking).
fn offset(at: usize) -> u32 {
    u32::try_from(at).unwrap_or(u32::MAX)
}
