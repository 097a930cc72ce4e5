//! The structure of an item: which (subformula, sample) pairs it is the conjunction or
//! disjunction of, with windows truncated at `end` and at sample 0.

use std::ops::Range;

use crate::ir::{NodeId, NodeKind, Window};

use super::{Encoder, Item, Shape};

impl Encoder<'_> {
    /// Samples `i + lo ..= min(i + hi, end)` (as a half-open range).
    pub(super) fn future(&self, i: u32, w: Window) -> Range<u64> {
        let end = u64::from(self.program.end);
        let first = u64::from(i) + u64::from(w.lo);
        let last = (u64::from(i) + u64::from(w.hi)).min(end);
        // Empty when the window starts after `end`.
        first..(last + 1).max(first)
    }

    /// Samples `max(i - hi, 0) ..= i - lo` (as a half-open range).
    pub(super) fn past(i: u32, w: Window) -> Range<u64> {
        match i.checked_sub(w.lo) {
            Some(last) => u64::from(i.saturating_sub(w.hi))..u64::from(last) + 1,
            // Empty before sample `lo`: the past before the run is not assumed.
            None => 0..0,
        }
    }

    pub(super) fn shape(&self, item: Item) -> Shape {
        // Samples are at most `end`, a `u32`: the conversions never fail.
        let at = |node: NodeId, ts: Range<u64>| -> Vec<Item> {
            ts.filter_map(|t| u32::try_from(t).ok())
                .map(|t| Item::At(node, t))
                .collect()
        };
        let terms = |node: NodeId, i: u32, ts: Range<u64>| -> Vec<Item> {
            ts.filter_map(|t| u32::try_from(t).ok())
                .map(|t| Item::Term { node, at: i, t })
                .collect()
        };
        match item {
            Item::At(node, i) => match self.node_kind(node) {
                None | Some(NodeKind::False) => Shape::Const(f64::NEG_INFINITY),
                Some(NodeKind::True) => Shape::Const(f64::INFINITY),
                Some(NodeKind::Pred(_)) => Shape::Pred(node, i),
                Some(NodeKind::And(cs)) => Shape::All(cs.iter().map(|&c| Item::At(c, i)).collect()),
                Some(NodeKind::Or(cs)) => Shape::Any(cs.iter().map(|&c| Item::At(c, i)).collect()),
                Some(NodeKind::Always(w, c)) => Shape::All(at(*c, self.future(i, *w))),
                Some(NodeKind::Eventually(w, c)) => Shape::Any(at(*c, self.future(i, *w))),
                Some(NodeKind::Historically(w, c)) => Shape::All(at(*c, Self::past(i, *w))),
                Some(NodeKind::Once(w, c)) => Shape::Any(at(*c, Self::past(i, *w))),
                Some(NodeKind::Until(w, ..)) => Shape::Any(terms(node, i, self.future(i, *w))),
                Some(NodeKind::Release(w, ..)) => Shape::All(terms(node, i, self.future(i, *w))),
                Some(NodeKind::Since(w, ..)) => Shape::Any(terms(node, i, Self::past(i, *w))),
                Some(NodeKind::Trigger(w, ..)) => Shape::All(terms(node, i, Self::past(i, *w))),
            },
            Item::Term { node, at: i, t } => {
                // until/release: right operand at t, left on [i, t-1]; since/trigger: left on
                // [t+1, i].
                let (lhs, rhs, range, conj) = match self.node_kind(node) {
                    Some(NodeKind::Until(_, a, b)) => (*a, *b, i..t, true),
                    Some(NodeKind::Release(_, a, b)) => (*a, *b, i..t, false),
                    Some(NodeKind::Since(_, a, b)) => {
                        (*a, *b, t.saturating_add(1)..i.saturating_add(1), true)
                    }
                    Some(NodeKind::Trigger(_, a, b)) => {
                        (*a, *b, t.saturating_add(1)..i.saturating_add(1), false)
                    }
                    _ => return Shape::Const(f64::NEG_INFINITY),
                };
                let mut items = Vec::with_capacity(range.len() + 1);
                items.push(Item::At(rhs, t));
                items.extend(range.map(|s| Item::At(lhs, s)));
                if conj {
                    Shape::All(items)
                } else {
                    Shape::Any(items)
                }
            }
        }
    }
}
