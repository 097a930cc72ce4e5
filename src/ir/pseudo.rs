//! Pseudo-signals: signals a controller adds to a lowered [`Program`] (not declared in the
//! spec), woven into the predicates on measured signals. A program records each one's
//! [`SignalKind`], so nothing recognises them by name.

use crate::hir::{self, Role, SignalId};

use super::{NodeKind, Program};

/// What a signal of a [`Program`] is.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum SignalKind {
    /// Declared in the spec.
    Declared,
    /// The robustness margin of predicates on outputs and states: `-(margin + growth * depth)`
    /// on predicted samples, `0` on measured ones.
    Margin,
    /// The violation allowed by a softened problem: `+v`.
    Slack,
}

impl Program {
    /// The kind of signal `id` (declared for ids of the spec).
    pub fn signal_kind(&self, id: SignalId) -> SignalKind {
        self.pseudo
            .iter()
            .find(|(s, _)| *s == id)
            .map_or(SignalKind::Declared, |(_, k)| *k)
    }

    /// Whether `id` is a pseudo-signal.
    pub fn is_pseudo(&self, id: SignalId) -> bool {
        self.signal_kind(id) != SignalKind::Declared
    }

    /// Adds a pseudo-signal of `kind` (with the unit and span of `template`) and the term
    /// `coef * signal` to every predicate on a declared output or state.
    pub fn add_pseudo_signal(
        &mut self,
        kind: SignalKind,
        coef: f64,
        template: &hir::Signal,
    ) -> SignalId {
        let id = SignalId(u32::try_from(self.signals.len()).unwrap_or(u32::MAX));
        let measured: Vec<bool> = self
            .signals
            .iter()
            .enumerate()
            .map(|(i, s)| {
                matches!(s.role, Role::Output | Role::State)
                    && !self.pseudo.iter().any(|(p, _)| p.index() == i)
            })
            .collect();
        self.signals.push(hir::Signal {
            name: match kind {
                SignalKind::Declared | SignalKind::Margin => "margin".to_owned(),
                SignalKind::Slack => "slack".to_owned(),
            },
            role: Role::State,
            unit: template.unit.clone(),
            range: None,
            span: template.span,
        });
        self.pseudo.push((id, kind));
        for node in &mut self.nodes {
            if let NodeKind::Pred(p) = &mut node.kind {
                let on_measured = p
                    .terms
                    .iter()
                    .any(|(s, _)| measured.get(s.index()).copied().unwrap_or(false));
                if on_measured {
                    p.terms.push((id, coef));
                    p.terms.sort_by_key(|(s, _)| *s);
                }
            }
        }
        id
    }
}
