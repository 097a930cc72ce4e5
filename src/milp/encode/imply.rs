//! Implications: the rows that make a guard literal imply an item (boolean) or bound `rho`
//! by its robustness (robust); conjunctions pass the literal down, disjunctions split it.

use crate::ir::NodeKind;
use crate::milp::error::EncodeError;
use crate::milp::model::LinExpr;

use super::literal::Lit;
use super::{Encoder, Fold, Item, PredVal, Shape};

impl Encoder<'_> {
    /// Adds rows so that `lit = 1` implies `item` (boolean) or `rho <= robustness(item)`
    /// (robust), and that every row is relaxed when `lit <= 0`.
    pub(super) fn imply(&mut self, lit: &Lit, item: Item) -> Result<(), EncodeError> {
        match self.fold(item)? {
            Fold::Const(c) if c == f64::INFINITY => return Ok(()),
            Fold::Const(c) if c == f64::NEG_INFINITY => {
                self.false_row(lit, item);
                return Ok(());
            }
            Fold::Const(c) => {
                return self.leaf_row(lit, item, LinExpr::constant(c), 0.0);
            }
            Fold::Open { .. } => {}
        }
        if lit.is_one() {
            if !self.enforced.insert(item) {
                return Ok(());
            }
        } else if let Some(own) = self.choices.get(&item) {
            // Already encoded under its own literal: require that one instead.
            let mut row = own.expr.clone();
            row.add_scaled(&lit.expr, -1.0);
            self.add_ge(item, row, 0.0);
            return Ok(());
        }
        match self.split_shape(item) {
            Shape::Const(_) => Ok(()),
            Shape::Pred(node, k) => {
                let PredVal::Expr(e, _, _) = self.pred_value(node, k)? else {
                    return Ok(());
                };
                let e = e.clone();
                let theta = if self.robust() {
                    0.0
                } else {
                    self.threshold(node)
                };
                self.leaf_row(lit, item, e, theta)
            }
            Shape::All(items) => {
                for child in items {
                    self.imply(lit, child)?;
                }
                Ok(())
            }
            Shape::Any(items) => self.disjunction(lit, item, &items),
        }
    }

    /// Whether `items` are instances of one `always` at consecutive samples, each but the last
    /// the conjunction of a sample and the next ([`Encoder::suffix_split`]).
    fn chains_at_end(&self, items: &[Item]) -> bool {
        items.len() > 1
            && items
                .windows(2)
                .all(|pair| matches!(pair, [a, b] if self.suffix_split(*a).is_some_and(|(_, next)| next == *b)))
    }

    /// `lit <= 0`: the item is false. For the constant literal 1 this is an infeasible row,
    /// named after the cause.
    pub(super) fn false_row(&mut self, lit: &Lit, item: Item) {
        if lit.expr.is_constant() && !lit.is_one() {
            return;
        }
        let name = format!("{}.false", self.row_name(item));
        let origin = self.origin(item);
        self.model.add_ge(name, lit.expr.scaled(-1.0), 0.0, origin);
    }

    /// Whether `shape(item)` is [`Shape::Any`], without building it.
    pub(super) fn is_disjunctive(&self, item: Item) -> bool {
        match item {
            Item::At(node, _) => matches!(
                self.node_kind(node),
                Some(
                    NodeKind::Or(_)
                        | NodeKind::Eventually(..)
                        | NodeKind::Once(..)
                        | NodeKind::Until(..)
                        | NodeKind::Since(..)
                )
            ),
            Item::Term { node, .. } => matches!(
                self.node_kind(node),
                Some(NodeKind::Release(..) | NodeKind::Trigger(..))
            ),
        }
    }

    pub(super) fn disjunction(
        &mut self,
        lit: &Lit,
        item: Item,
        items: &[Item],
    ) -> Result<(), EncodeError> {
        let mut open = Vec::with_capacity(items.len());
        for &child in items {
            match self.fold(child)? {
                Fold::Const(c) if c == f64::NEG_INFINITY => {}
                Fold::Const(c) if c == f64::INFINITY => return Ok(()),
                _ => open.push(child),
            }
        }
        match open.as_slice() {
            [] => {
                self.false_row(lit, item);
                return Ok(());
            }
            [only] => return self.imply(lit, *only),
            _ => {}
        }
        // The operand that gets `lit - sum(others)` instead of an own literal: the one whose own
        // literal would cost most (a binary, then a continuous column); the last of equals.
        let mut pushed = None;
        let mut best = 0u8;
        for (i, &child) in open.iter().enumerate() {
            let cost = self.literal_cost(child)?;
            if cost > 0 && cost >= best {
                best = cost;
                pushed = Some(i);
            }
        }
        // The own literals are made latest sample first where the operands are instances of
        // one `always[.., end]`, so that each can take the next one's literal
        // ([`Encoder::split_shape`]); in order otherwise.
        let mut sum = LinExpr::new();
        let mut order: Vec<usize> = (0..open.len()).collect();
        if self.chains_at_end(&open) {
            order.reverse();
        }
        for i in order {
            if Some(i) != pushed
                && let Some(&child) = open.get(i)
            {
                let l = self.choice(child)?;
                sum.add_scaled(&l.expr, 1.0);
            }
        }
        match pushed.and_then(|i| open.get(i)) {
            Some(&child) => {
                let mut rest = lit.expr.clone();
                rest.add_scaled(&sum, -1.0);
                self.imply(&Lit { expr: rest }, child)
            }
            None => {
                // sum(literals) >= lit.
                sum.add_scaled(&lit.expr, -1.0);
                self.add_ge(item, sum, 0.0);
                Ok(())
            }
        }
    }
}
