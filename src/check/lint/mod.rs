//! Lints: warnings about specs that are valid but probably not what was meant (checked HIR
//! → warnings). One lint per file, each with the documentation `stlc explain` prints.

use crate::diag::Diagnostics;
use crate::hir::{Affine, CmpOp, Formula, FormulaId, Spec};
use crate::span::Span;
use crate::syntax::ast::Decl;

/// Declares a lint's diagnostic type with its documentation, once for rustdoc and once as
/// `DOC` for `stlc explain`.
macro_rules! declare_lint {
    (doc = $doc:literal; $(#[$attr:meta])* pub struct $name:ident $body:tt) => {
        #[doc = $doc]
        $(#[$attr])*
        pub struct $name $body

        /// The documentation printed by `stlc explain`.
        pub(crate) const DOC: &str = $doc;
    };
}

pub mod horizon_exceeds_end;
pub mod no_specs;
pub mod predicate_always_true;
pub mod predicate_never_true;
pub mod single_sample_interval;
pub mod strict_inequality;
pub mod unused_declaration;

/// What the lints see.
pub(crate) struct LintContext<'a> {
    /// The source text.
    pub text: &'a str,
    /// The declarations.
    pub decls: &'a [Decl],
    /// The checked spec.
    pub spec: &'a Spec,
    /// Whether each declaration is referred to.
    pub used: &'a [bool],
    /// The written interval of each temporal node.
    pub interval_spans: &'a [(FormulaId, Span)],
    /// The written operator of each predicate, sorted by formula id.
    pub operator_spans: &'a [(FormulaId, Span)],
    /// The run length in seconds, when known.
    pub end_s: Option<f64>,
}

impl LintContext<'_> {
    /// Where the operator of predicate `id` is written.
    pub fn operator_span(&self, id: FormulaId) -> Option<Span> {
        // INVARIANT: formula ids are pushed in increasing order, so the list is sorted.
        let at = self
            .operator_spans
            .binary_search_by_key(&id, |&(f, _)| f)
            .ok()?;
        self.operator_spans.get(at).map(|&(_, s)| s)
    }

    /// The source text of a span.
    pub fn src(&self, span: Span) -> &str {
        self.text
            .get(span.start as usize..span.end as usize)
            .unwrap_or("")
    }
}

/// Every lint: its code and documentation.
pub const LINTS: &[(&str, &str)] = &[
    ("stlc::lint::horizon_exceeds_end", horizon_exceeds_end::DOC),
    ("stlc::lint::no_specs", no_specs::DOC),
    (
        "stlc::lint::predicate_always_true",
        predicate_always_true::DOC,
    ),
    (
        "stlc::lint::predicate_never_true",
        predicate_never_true::DOC,
    ),
    (
        "stlc::lint::single_sample_interval",
        single_sample_interval::DOC,
    ),
    ("stlc::lint::strict_inequality", strict_inequality::DOC),
    ("stlc::lint::unused_declaration", unused_declaration::DOC),
];

/// The documentation of a lint, by code (with or without the `stlc::lint::` prefix).
pub fn explain(code: &str) -> Option<&'static str> {
    let name = code.strip_prefix("stlc::lint::").unwrap_or(code);
    LINTS
        .iter()
        .find(|(c, _)| c.strip_prefix("stlc::lint::") == Some(name))
        .map(|(_, doc)| *doc)
}

/// Runs every lint.
pub(crate) fn run(ctx: &LintContext<'_>, out: &mut Diagnostics) {
    strict_inequality::check(ctx, out);
    predicate_never_true::check(ctx, out);
    predicate_always_true::check(ctx, out);
    single_sample_interval::check(ctx, out);
    unused_declaration::check(ctx, out);
    horizon_exceeds_end::check(ctx, out);
    no_specs::check(ctx, out);
}

/// Every predicate whose `lhs - rhs` has a known range: its span, its comparison and that
/// range. The vacuity lints (always true, never true) judge the same triples, so they walk
/// the formulas here once.
pub(crate) fn predicate_ranges(spec: &Spec) -> impl Iterator<Item = (Span, CmpOp, f64, f64)> + '_ {
    spec.formulas.iter().filter_map(|node| {
        let Formula::Predicate(p) = &node.kind else {
            return None;
        };
        let (lo, hi) = affine_range(spec, &p.expr)?;
        Some((node.span, p.op, lo, hi))
    })
}

/// The range of an affine expression when every signal in it has a declared range.
pub(crate) fn affine_range(spec: &Spec, e: &Affine) -> Option<(f64, f64)> {
    let mut lo = e.constant;
    let mut hi = e.constant;
    for &(s, c) in &e.terms {
        let r = spec.signals.get(s.index())?.range?;
        let (a, b) = (c * r.lo, c * r.hi);
        lo += a.min(b);
        hi += a.max(b);
    }
    Some((lo, hi))
}
