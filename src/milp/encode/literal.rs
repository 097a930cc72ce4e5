//! Own literals: the memoised literal of each (subformula, sample), shared by every parent
//! that needs it, and the choice of which disjunct goes without one.

use crate::milp::error::EncodeError;
use crate::milp::model::{LinExpr, VarId, VarKind};

use super::{Encoder, Fold, Item, Shape};

/// A literal: an affine expression in columns (see the [encoder's documentation](super) for
/// what guard and own literals promise).
#[derive(Clone, Debug)]
pub(super) struct Lit {
    pub(super) expr: LinExpr,
}

impl Lit {
    pub(super) fn one() -> Self {
        Lit {
            expr: LinExpr::constant(1.0),
        }
    }

    pub(super) fn zero() -> Self {
        Lit {
            expr: LinExpr::constant(0.0),
        }
    }

    /// The literal that is the column `v`.
    fn column(v: VarId) -> Self {
        Lit {
            expr: LinExpr::term(v, 1.0),
        }
    }

    pub(super) fn is_one(&self) -> bool {
        self.expr.is_constant() && self.expr.constant_term() >= 1.0
    }
}

impl Encoder<'_> {
    /// How much an own literal of `item` would add, roughly: 0 if it exists, 1 for a
    /// continuous conjunction literal, 2 for a binary, 3 for a disjunction (a continuous column
    /// plus own literals for all its operands, where passing a literal down needs one fewer).
    pub(super) fn literal_cost(&mut self, item: Item) -> Result<u8, EncodeError> {
        if self.choices.contains_key(&item) {
            return Ok(0);
        }
        if self.is_disjunctive(item) {
            return Ok(3);
        }
        Ok(match self.split_shape(item) {
            Shape::All(items) if self.all_have_cheap_literals(&items)? => 1,
            _ => 2,
        })
    }

    /// Whether every open operand of a conjunction is a disjunction or already has a literal,
    /// so that the conjunction's own literal can be continuous.
    pub(super) fn all_have_cheap_literals(&mut self, items: &[Item]) -> Result<bool, EncodeError> {
        for &child in items {
            if matches!(self.fold(child)?, Fold::Const(_)) {
                // Constants (`+inf`; `-inf` would have folded the conjunction) cost nothing;
                // a finite robust constant needs a binary of its own.
                if self.fold(child)? != Fold::Const(f64::INFINITY) {
                    return Ok(false);
                }
                continue;
            }
            if !(self.choices.contains_key(&child) || self.is_disjunctive(child)) {
                return Ok(false);
            }
        }
        Ok(true)
    }

    /// The memoised literal of `item`: positive only if `item` holds.
    pub(super) fn choice(&mut self, item: Item) -> Result<Lit, EncodeError> {
        if let Some(l) = self.choices.get(&item) {
            return Ok(l.clone());
        }
        let lit = match self.fold(item)? {
            Fold::Const(c) if c == f64::INFINITY => Lit::one(),
            Fold::Const(c) if c == f64::NEG_INFINITY => Lit::zero(),
            _ => match self.split_shape(item) {
                Shape::Any(items) => {
                    // Continuous: z <= sum of the operands' literals.
                    let z = self.literal_column(item, VarKind::Continuous);
                    let mut row = LinExpr::term(z, -1.0);
                    for child in items {
                        if self.fold(child)? == Fold::Const(f64::NEG_INFINITY) {
                            continue;
                        }
                        let l = self.choice(child)?;
                        row.add_scaled(&l.expr, 1.0);
                    }
                    self.add_ge(item, row, 0.0);
                    Lit::column(z)
                }
                Shape::All(items) if self.all_have_cheap_literals(&items)? => {
                    // Continuous: z <= each operand's literal. The operands' literals are
                    // continuous or already exist, so this adds no binary (a binary here
                    // would be one per (conjunction, sample) on top of the operands').
                    let z = self.literal_column(item, VarKind::Continuous);
                    for child in items {
                        if self.fold(child)? == Fold::Const(f64::INFINITY) {
                            continue;
                        }
                        let mut row = self.choice(child)?.expr;
                        row.add_term(z, -1.0);
                        self.add_ge(item, row, 0.0);
                    }
                    Lit::column(z)
                }
                Shape::Pred(..) | Shape::All(_) | Shape::Const(_) => {
                    let lit = Lit::column(self.literal_column(item, VarKind::Binary));
                    self.imply(&lit, item)?;
                    lit
                }
            },
        };
        self.choices.insert(item, lit.clone());
        Ok(lit)
    }

    /// A new own-literal column of `item` in `[0, 1]`: `z.<item>` if continuous, `b.<item>` if
    /// binary.
    fn literal_column(&mut self, item: Item, kind: VarKind) -> VarId {
        let prefix = if kind == VarKind::Binary { "b." } else { "z." };
        let name = self.item_label(prefix, item);
        let origin = self.origin(item);
        self.model.add_var(name, kind, 0.0, 1.0, origin)
    }
}
