//! Streaming windows, values in → folds out, one sample at a time in O(1) amortized time and
//! O(window) memory: Lemire's monotone wedge for `min`/`max` windows, and a two-stack queue
//! over the `until`/`since` monoids for windows whose fold is not a plain lattice operation.

use std::collections::VecDeque;

use crate::monitor::domain::Domain;
use crate::monitor::window::Fold;

impl Fold {
    /// The identity of the fold: the value of an empty window.
    #[inline(always)]
    pub(crate) fn identity<D: Domain>(self) -> D {
        match self {
            Fold::Meet => D::TOP,
            Fold::Join => D::BOTTOM,
        }
    }

    /// The fold of two values.
    #[inline(always)]
    pub(crate) fn apply<D: Domain>(self, a: D, b: D) -> D {
        match self {
            Fold::Meet => a.meet(b),
            Fold::Join => a.join(b),
        }
    }
}

/// Lemire's monotone wedge: the fold of the values whose index is in a window that only
/// moves forward. A value that a later value dominates (is not smaller, for `min`) can never
/// be the answer again and is dropped, so the deque is monotone and its front is the fold.
#[derive(Clone, Debug)]
pub(crate) struct Wedge<D> {
    items: VecDeque<(u64, D)>,
    fold: Fold,
}

impl<D: Domain> Wedge<D> {
    pub(crate) fn new(fold: Fold) -> Self {
        Wedge {
            items: VecDeque::new(),
            fold,
        }
    }

    /// Number of values held.
    pub(crate) fn len(&self) -> usize {
        self.items.len()
    }

    /// Adds the value at `index` (indices increase from call to call).
    #[inline]
    pub(crate) fn push(&mut self, index: u64, value: D) {
        while let Some(&(_, back)) = self.items.back() {
            if self.fold.apply(back, value) == value {
                self.items.pop_back();
            } else {
                break;
            }
        }
        self.items.push_back((index, value));
    }

    /// Drops the values whose index is below `first`.
    #[inline]
    pub(crate) fn evict_before(&mut self, first: u64) {
        while self.items.front().is_some_and(|&(i, _)| i < first) {
            self.items.pop_front();
        }
    }

    /// The fold of the window; the identity when it is empty.
    #[inline]
    pub(crate) fn value(&self) -> D {
        self.items
            .front()
            .map_or_else(|| self.fold.identity(), |&(_, v)| v)
    }
}

/// An associative combination with an identity: the summary of a run of consecutive samples.
pub(crate) trait Monoid: Copy {
    /// The summary of no sample.
    fn identity() -> Self;
    /// The summary of `self` followed by `later`.
    fn then(self, later: Self) -> Self;
}

/// The summary of samples `s ..= e` for `until`: `reach = max over t in [s, e] of
/// min(q[t], min(p[s .. t)))`, the until restricted to the run and started at `s`, and
/// `all = min(p[s ..= e])`. One sample `t` is `(q[t], p[t])`.
#[derive(Clone, Copy, Debug)]
pub(crate) struct UntilRun<D> {
    pub(crate) reach: D,
    pub(crate) all: D,
}

impl<D: Domain> Monoid for UntilRun<D> {
    #[inline(always)]
    fn identity() -> Self {
        UntilRun {
            reach: D::BOTTOM,
            all: D::TOP,
        }
    }

    #[inline(always)]
    fn then(self, later: Self) -> Self {
        UntilRun {
            reach: self.reach.join(self.all.meet(later.reach)),
            all: self.all.meet(later.all),
        }
    }
}

/// The summary of samples `s ..= e` for `since`: `reach = max over t in [s, e] of
/// min(q[t], min(p(t .. e]))`, the since restricted to the run and evaluated at `e`, and
/// `all = min(p[s ..= e])`. One sample `t` is `(q[t], p[t])`.
#[derive(Clone, Copy, Debug)]
pub(crate) struct SinceRun<D> {
    pub(crate) reach: D,
    pub(crate) all: D,
}

impl<D: Domain> Monoid for SinceRun<D> {
    #[inline(always)]
    fn identity() -> Self {
        SinceRun {
            reach: D::BOTTOM,
            all: D::TOP,
        }
    }

    #[inline(always)]
    fn then(self, later: Self) -> Self {
        SinceRun {
            reach: self.reach.meet(later.all).join(later.reach),
            all: self.all.meet(later.all),
        }
    }
}

/// A FIFO queue that gives the [`Monoid`] summary of its contents in O(1) amortized time
/// (the two-stack queue; Hirzel et al., "Sliding-window aggregation algorithms", 2017).
/// The back stack keeps a running summary of what was pushed; when the front stack is empty,
/// a pop moves the back stack over and computes its suffix summaries in one backward scan,
/// so each sample is combined a constant number of times.
#[derive(Clone, Debug)]
pub(crate) struct TwoStackQueue<M> {
    /// Suffix summaries, oldest sample on top (last).
    front: Vec<M>,
    /// The samples pushed since the last flip, oldest first.
    back: Vec<M>,
    /// Summary of `back`.
    back_summary: M,
}

impl<M: Monoid> TwoStackQueue<M> {
    pub(crate) fn new() -> Self {
        TwoStackQueue {
            front: Vec::new(),
            back: Vec::new(),
            back_summary: M::identity(),
        }
    }

    pub(crate) fn len(&self) -> usize {
        self.front.len() + self.back.len()
    }

    pub(crate) fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Appends the newest sample.
    #[inline]
    pub(crate) fn push(&mut self, sample: M) {
        self.back.push(sample);
        self.back_summary = self.back_summary.then(sample);
    }

    /// Removes the oldest sample.
    #[inline]
    pub(crate) fn pop(&mut self) {
        if self.front.is_empty() {
            let mut acc = M::identity();
            for &sample in self.back.iter().rev() {
                acc = sample.then(acc);
                self.front.push(acc);
            }
            self.back.clear();
            self.back_summary = M::identity();
        }
        self.front.pop();
    }

    /// The summary of every sample in the queue, oldest first.
    #[inline]
    pub(crate) fn summary(&self) -> M {
        self.front
            .last()
            .copied()
            .unwrap_or_else(M::identity)
            .then(self.back_summary)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wedge_is_a_sliding_min() {
        let x = [3.0, 1.0, 4.0, 1.0, 5.0, 9.0, 2.0, 6.0];
        let mut w = Wedge::<f64>::new(Fold::Meet);
        let mut got = Vec::new();
        for (i, &v) in (0u64..).zip(&x) {
            w.push(i, v);
            w.evict_before((i + 1).saturating_sub(3));
            got.push(w.value());
        }
        assert_eq!(got, [3.0, 1.0, 1.0, 1.0, 1.0, 1.0, 2.0, 2.0]);
        w.evict_before(100);
        assert_eq!(w.value(), f64::INFINITY);
    }

    #[test]
    fn two_stack_queue_matches_a_fold_of_its_contents() {
        let p = [2.0, -1.0, 3.0, 0.0, 4.0, 1.0, -2.0, 5.0];
        let q = [-3.0, 2.0, 1.0, 4.0, -1.0, 0.0, 3.0, 1.0];
        let mut queue = TwoStackQueue::<UntilRun<f64>>::new();
        for (k, (&pk, &qk)) in p.iter().zip(&q).enumerate() {
            queue.push(UntilRun { reach: qk, all: pk });
            if queue.len() > 3 {
                queue.pop();
            }
            let start = (k + 1).saturating_sub(3);
            let expected = (start..=k)
                .map(|t| {
                    let inner = p[start..t].iter().copied().fold(f64::INFINITY, f64::min);
                    q[t].min(inner)
                })
                .fold(f64::NEG_INFINITY, f64::max);
            assert_eq!(queue.summary().reach, expected, "sample {k}");
        }
    }
}
