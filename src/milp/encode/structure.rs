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

    /// The samples of `ts` at which `child` is needed in a conjunction or disjunction over
    /// them: all of them, except that those at which it reads only samples after the
    /// source's [`last_known`](crate::milp::TrajectorySource::last_known) (and no window
    /// truncated at `end`) have one value, so the first of them stands for the rest. Where the
    /// window starts there, the range is that one sample.
    pub(super) fn collapse_beyond(&self, child: NodeId, ts: Range<u64>) -> Range<u64> {
        let (Some(last), Some(node)) = (self.source.last_known(), self.program.node(child)) else {
            return ts;
        };
        // From here on `child` reads nothing at or before `last`...
        let first = u64::from(last) + 1 + u64::from(node.past);
        // ...and up to here none of its windows is cut short by `end`.
        let Some(upto) = u64::from(self.program.end).checked_sub(u64::from(node.future)) else {
            return ts;
        };
        let from = first.max(ts.start);
        // Nothing to collapse, or a window reaching past `upto`, whose samples there differ
        // again (truncated windows).
        if from >= ts.end || ts.end > upto + 1 {
            return ts;
        }
        ts.start..from + 1
    }

    /// Samples `max(i - hi, 0) ..= i - lo` (as a half-open range).
    pub(super) fn past(i: u32, w: Window) -> Range<u64> {
        match i.checked_sub(w.lo) {
            Some(last) => u64::from(i.saturating_sub(w.hi))..u64::from(last) + 1,
            // Empty before sample `lo`: the past before the run is not assumed.
            None => 0..0,
        }
    }

    /// The shape the rows and own literals of `item` are built from: [`Encoder::shape`], except
    /// for an `always` whose window runs to `end` at this sample and the next, when the next
    /// sample's instance already has an own literal. Then `always[lo, hi] c` at `i` is `c` at
    /// `i + lo` and the same `always` at `i + 1` (the same samples, split differently), and
    /// its rows are that one sample's and the next instance's literal instead of one per
    /// sample of the window: an `always[.., end]` in an `eventually` or `until` window of `T`
    /// samples takes `O(T + end)` rows instead of `O(T * end)` (issue 25). The fold keeps the
    /// whole window ([`Encoder::shape`]), so the bounds do not depend on which literals exist.
    pub(super) fn split_shape(&self, item: Item) -> Shape {
        if let Some((head, next)) = self.suffix_split(item)
            && self.choices.contains_key(&next)
        {
            return Shape::All(vec![head, next]);
        }
        self.shape(item)
    }

    /// For `always[lo, hi] c` at `i` whose window is truncated at `end` at `i` and at `i + 1`
    /// (`i + hi >= end`) and still holds a sample at `i + 1`: `c` at `i + lo` and the `always`
    /// at `i + 1`, whose conjunction it is.
    pub(super) fn suffix_split(&self, item: Item) -> Option<(Item, Item)> {
        let Item::At(node, i) = item else {
            return None;
        };
        let Some(NodeKind::Always(w, c)) = self.node_kind(node) else {
            return None;
        };
        let end = u64::from(self.program.end);
        let (i, lo, hi) = (u64::from(i), u64::from(w.lo), u64::from(w.hi));
        if i + hi < end || i + 1 + lo > end {
            return None;
        }
        let head = u32::try_from(i + lo).ok()?;
        let next = u32::try_from(i + 1).ok()?;
        Some((Item::At(*c, head), Item::At(node, next)))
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
                Some(NodeKind::Always(w, c)) => {
                    Shape::All(at(*c, self.collapse_beyond(*c, self.future(i, *w))))
                }
                Some(NodeKind::Eventually(w, c)) => {
                    Shape::Any(at(*c, self.collapse_beyond(*c, self.future(i, *w))))
                }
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
