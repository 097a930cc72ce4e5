//! Rows: names and provenance of rows and columns, rows guarded by a literal with a big-M
//! from bounds, the big-M statistics and warnings, and the unbounded-signal diagnostics.

use crate::ir::NodeId;
use crate::milp::big_m::{self, BigM, LARGE_BIG_M};
use crate::milp::error::{EncodeError, UnboundedRobustness, UnboundedSignal};
use crate::milp::model::{LinExpr, Origin, VarId};
use crate::milp::source::role_keyword;

use super::literal::Lit;
use super::{BigMRange, Encoder, Item, LargeBigM};

impl Encoder<'_> {
    pub(super) fn node_of(item: Item) -> (NodeId, u32, Option<u32>) {
        match item {
            Item::At(n, k) => (n, k, None),
            Item::Term { node, at, t } => (node, at, Some(t)),
        }
    }

    /// Appends `<op><node>.t<k>` (and `.s<t>` for a term) to `out`: one buffer per name, since
    /// names are a good part of the encoder's time.
    pub(super) fn write_label(&self, out: &mut String, item: Item) {
        use std::fmt::Write as _;
        let (node, k, t) = Self::node_of(item);
        out.push_str(self.program.kind_name(node));
        let _ = write!(out, "{}.t{k}", node.0);
        if let Some(t) = t {
            let _ = write!(out, ".s{t}");
        }
    }

    /// `<prefix><op><node>.t<k>`, the name of an auxiliary column.
    pub(super) fn item_label(&self, prefix: &str, item: Item) -> String {
        let mut out = String::with_capacity(24);
        out.push_str(prefix);
        self.write_label(&mut out, item);
        out
    }

    pub(super) fn origin(&self, item: Item) -> Origin {
        let (node, k, _) = Self::node_of(item);
        let n = self.program.node(node);
        Origin {
            span: n.map(|n| n.span).unwrap_or_default(),
            requirement: u32::try_from(self.requirement).ok(),
            formula: n.map(|n| n.formula),
            sample: Some(k),
        }
    }

    pub(super) fn row_name(&self, item: Item) -> String {
        let spec = self
            .program
            .requirements
            .get(self.requirement)
            .map_or("spec", |r| r.name.as_str());
        let mut out = String::with_capacity(spec.len() + 24);
        out.push_str(spec);
        out.push('.');
        self.write_label(&mut out, item);
        out
    }

    pub(super) fn add_ge(&mut self, item: Item, expr: LinExpr, lo: f64) {
        let name = self.row_name(item);
        let origin = self.origin(item);
        self.model.add_ge(name, expr, lo, origin);
    }

    /// The row `f >= theta`, guarded by `lit` with a big-M from the bounds of `f`.
    pub(super) fn guarded_row(
        &mut self,
        lit: &Lit,
        item: Item,
        f: LinExpr,
        theta: f64,
    ) -> Result<(), EncodeError> {
        if lit.is_one() {
            self.add_ge(item, f, theta);
            return Ok(());
        }
        // With `f = terms + c`, `lo` the lower bound of `terms` and `M = theta - c - lo`, the row
        // `f + M (1 - lit) >= theta` is `terms - M lit_terms >= lo + M lit_const`. Writing the
        // right-hand side from `lo` avoids the cancellation in `theta - c - M`.
        let c = f.constant_term();
        let mut terms = f;
        terms.add_constant(-c);
        let (m, lo) = match (
            BigM::to_relax(self.model, &terms, theta - c),
            big_m::lower_bound(self.model, &terms),
        ) {
            (Ok(None), _) => return Ok(()),
            (Ok(Some(m)), Ok(lo)) => (m, lo),
            (Err(var), _) | (_, Err(var)) => return Err(self.unbounded(item, var)),
        };
        let mut row = terms;
        let lit_const = lit.expr.constant_term();
        row.add_scaled(&lit.expr, -m.value());
        row.add_constant(m.value() * lit_const);
        let name = self.row_name(item);
        self.note_big_m(m.value(), &name, item);
        let origin = self.origin(item);
        self.model
            .add_ge(name, row, lo + m.value() * lit_const, origin);
        Ok(())
    }

    pub(super) fn note_big_m(&mut self, m: f64, row: &str, item: Item) {
        match &mut self.big_m {
            None => {
                self.big_m = Some(BigMRange {
                    min: m,
                    max: m,
                    max_row: row.to_owned(),
                })
            }
            Some(range) => {
                range.min = range.min.min(m);
                if m > range.max {
                    range.max = m;
                    row.clone_into(&mut range.max_row);
                }
            }
        }
        let (node, _, _) = Self::node_of(item);
        if m > LARGE_BIG_M && self.warned.insert(node) {
            let at = self.program.node(node).map(|n| n.span).unwrap_or_default();
            self.warnings.push(LargeBigM {
                value: m,
                row: row.to_owned(),
                at,
            });
        }
    }

    pub(super) fn unbounded(&self, item: Item, var: VarId) -> EncodeError {
        let (node, _, _) = Self::node_of(item);
        let at = self.program.node(node).map(|n| n.span).unwrap_or_default();
        if Some(var) == self.rho {
            let (requirement, at) = self
                .program
                .requirements
                .get(self.requirement)
                .map_or((String::new(), at), |r| (r.name.clone(), r.span));
            return UnboundedRobustness { requirement, at }.into();
        }
        let v = self.model.var(var);
        let signal = v
            .and_then(|v| v.signal)
            .and_then(|(s, _)| self.program.signal(s));
        UnboundedSignal {
            signal: signal.map_or_else(String::new, |s| s.name.clone()),
            role: signal.map_or("output", |s| role_keyword(s.role)),
            column: v.map_or_else(String::new, |v| v.name.clone()),
            at,
            decl: signal.map(|s| s.span).unwrap_or_default(),
        }
        .into()
    }

    /// The row of a predicate (or, in the robust encoding, a constant robustness) under `lit`.
    pub(super) fn leaf_row(
        &mut self,
        lit: &Lit,
        item: Item,
        value: LinExpr,
        theta: f64,
    ) -> Result<(), EncodeError> {
        let f = match self.rho {
            Some(rho) => {
                let mut f = value;
                f.add_term(rho, -1.0);
                f
            }
            None => value,
        };
        self.guarded_row(lit, item, f, theta)
    }
}
