//! Test support for the monitor tests: a hand builder of `hir::Spec` values and the naive,
//! definition-by-definition oracle the fast evaluator is checked against.
#![allow(dead_code, clippy::unwrap_used, clippy::indexing_slicing)]

pub mod naive;

use stlc::hir::{
    Affine, Bound, CmpOp, Formula, FormulaId, FormulaNode, Interval, Predicate, Requirement, Role,
    Signal, SignalId, Spec,
};
use stlc::span::Span;

/// Builds a `Spec` node by node.
pub struct Builder {
    pub spec: Spec,
}

impl Builder {
    /// A spec with period `h` seconds and dimensionless outputs named `signals`.
    pub fn new(period_s: f64, signals: &[&str]) -> Builder {
        Builder {
            spec: Spec {
                period_s,
                signals: signals
                    .iter()
                    .map(|name| Signal {
                        name: (*name).to_owned(),
                        role: Role::Output,
                        unit: None,
                        range: None,
                        span: Span::default(),
                    })
                    .collect(),
                params: Vec::new(),
                formulas: Vec::new(),
                requirements: Vec::new(),
            },
        }
    }

    /// Appends a node.
    pub fn add(&mut self, kind: Formula) -> FormulaId {
        let id = FormulaId(u32::try_from(self.spec.formulas.len()).unwrap());
        self.spec.formulas.push(FormulaNode {
            kind,
            span: Span::default(),
        });
        id
    }

    /// `sum(coef * signal) + constant op 0`.
    pub fn pred(&mut self, terms: &[(u32, f64)], constant: f64, op: CmpOp) -> FormulaId {
        let mut terms: Vec<(SignalId, f64)> = terms
            .iter()
            .filter(|(_, c)| *c != 0.0)
            .map(|&(s, c)| (SignalId(s), c))
            .collect();
        terms.sort_by_key(|t| t.0);
        self.add(Formula::Predicate(Predicate {
            expr: Affine { terms, constant },
            op,
        }))
    }

    /// `signal op c` for one signal.
    pub fn cmp(&mut self, signal: u32, op: CmpOp, c: f64) -> FormulaId {
        self.pred(&[(signal, 1.0)], -c, op)
    }

    /// `spec name = f;`
    pub fn req(&mut self, name: &str, formula: FormulaId) {
        self.spec.requirements.push(Requirement {
            name: name.to_owned(),
            formula,
            span: Span::default(),
        });
    }
}

/// `[lo, hi]` in samples.
pub fn iv(lo: u32, hi: u32) -> Interval {
    Interval {
        lo,
        hi: Bound::Samples(hi),
    }
}

/// `[lo, end]`.
pub fn iv_end(lo: u32) -> Interval {
    Interval { lo, hi: Bound::End }
}

pub const INF: f64 = f64::INFINITY;
pub const NINF: f64 = f64::NEG_INFINITY;
