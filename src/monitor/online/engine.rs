//! The streaming evaluator: one [`Domain`] value per node and sample, computed as samples
//! arrive. Nodes run in arena order (children first); each consumes the samples that all of
//! its children have decided and emits its own values in sample order. Every node keeps only
//! the values some parent has not consumed yet, so memory is bounded by the differences of
//! the delays along the formula, not by the trace.
//!
//! Each operator equals its offline counterpart over the same input sequence: values are
//! emitted as soon as the window is complete, and [`Engine::finish`] emits the rest with the
//! offline truncation at the end of the trace. By induction over the arena the streaming
//! values are then exactly the offline ones.

use std::collections::VecDeque;

use crate::hir::CmpOp;
use crate::monitor::domain::{Domain, IffSemantics};
use crate::monitor::window::{self, Fold};

use super::stream::{Monoid, SinceRun, TwoStackQueue, UntilRun, Wedge};

/// The values a node decided and a parent or the caller has not consumed yet.
#[derive(Clone, Debug)]
pub(crate) struct Output<D> {
    values: VecDeque<D>,
    /// Sample index of `values.front()`.
    base: u64,
}

impl<D: Copy> Output<D> {
    fn new() -> Self {
        Output {
            values: VecDeque::new(),
            base: 0,
        }
    }

    /// Number of samples decided so far.
    #[inline]
    pub(crate) fn produced(&self) -> u64 {
        self.base + self.values.len() as u64
    }

    /// The value at sample `k`.
    #[inline]
    #[expect(
        clippy::indexing_slicing,
        reason = "INVARIANT: readers ask only for samples in base..produced (they are trimmed \
                  only below the smallest sample any reader still needs)"
    )]
    pub(crate) fn at(&self, k: u64) -> D {
        self.values[(k - self.base) as usize]
    }

    #[inline]
    fn push(&mut self, value: D) {
        self.values.push_back(value);
    }

    fn trim_before(&mut self, k: u64) {
        while self.base < k && self.values.pop_front().is_some() {
            self.base += 1;
        }
    }
}

/// A future `always`/`eventually` over `[lo, hi]`: the value at `i` is decided when sample
/// `i + hi` arrives.
#[derive(Clone, Debug)]
pub(crate) struct FutureWindow<D> {
    lo: u64,
    hi: u64,
    wedge: Wedge<D>,
}

impl<D: Domain> FutureWindow<D> {
    fn feed(&mut self, k: u64, x: D, out: &mut Output<D>) {
        self.wedge.push(k, x);
        if let Some(i) = k.checked_sub(self.hi) {
            self.wedge.evict_before(i + self.lo);
            out.push(self.wedge.value());
        }
    }

    fn close(&mut self, n: u64, out: &mut Output<D>) {
        for i in out.produced()..n {
            self.wedge.evict_before(i + self.lo);
            out.push(self.wedge.value());
        }
    }
}

/// A past `historically`/`once` over `[lo, hi]` (`hi = None` for `end`): decided at the
/// sample itself. The last `lo` inputs wait in a delay line before they enter the window.
#[derive(Clone, Debug)]
pub(crate) struct PastWindow<D> {
    fold: Fold,
    lo: u64,
    hi: Option<u64>,
    delay: VecDeque<D>,
    wedge: Wedge<D>,
    /// The fold since sample 0, for `end`.
    acc: D,
}

impl<D: Domain> PastWindow<D> {
    fn feed(&mut self, k: u64, x: D, out: &mut Output<D>) {
        self.delay.push_back(x);
        if self.delay.len() as u64 > self.lo {
            if let Some(entering) = self.delay.pop_front() {
                match self.hi {
                    Some(hi) => {
                        self.wedge.push(k - self.lo, entering);
                        self.wedge.evict_before(k.saturating_sub(hi));
                    }
                    None => self.acc = self.fold.apply(self.acc, entering),
                }
            }
        }
        out.push(if k < self.lo {
            self.fold.identity()
        } else if self.hi.is_some() {
            self.wedge.value()
        } else {
            self.acc
        });
    }
}

/// `p until[lo, hi] q` with a finite `hi` (and `release` as its dual), as in
/// `window::until`: `out[i] = min(A[i], V[i + lo])` with `A[i] = min(p[i .. i+lo))` (a
/// sliding min) and `V[j]` the until over `[j, j + hi - lo]` (a two-stack queue over the
/// until monoid). `V[i + lo]` is complete when sample `i + hi` arrives.
#[derive(Clone, Debug)]
pub(crate) struct Until<D> {
    lo: u64,
    width: u64,
    /// `release`: evaluated as `!(!p until !q)`.
    dual: bool,
    /// `A` over the window `[i, i + lo)`.
    before: Wedge<D>,
    /// `A[i]` for the `i` whose `V[i + lo]` is not complete yet.
    pending: VecDeque<D>,
    runs: TwoStackQueue<UntilRun<D>>,
    /// The `j` of the next `V[j]`.
    next_run: u64,
}

impl<D: Domain> Until<D> {
    fn new(lo: u64, hi: u64, dual: bool) -> Self {
        Until {
            lo,
            width: hi.saturating_sub(lo) + 1,
            dual,
            before: Wedge::new(Fold::Meet),
            pending: VecDeque::new(),
            runs: TwoStackQueue::new(),
            next_run: 0,
        }
    }

    fn feed(&mut self, k: u64, p: D, q: D, out: &mut Output<D>) {
        let (p, q) = if self.dual {
            (p.neg(), q.neg())
        } else {
            (p, q)
        };
        if self.lo > 0 {
            self.before.push(k, p);
            if let Some(i) = (k + 1).checked_sub(self.lo) {
                self.before.evict_before(i);
                self.pending.push_back(self.before.value());
            }
        }
        self.runs.push(UntilRun { reach: q, all: p });
        if self.runs.len() as u64 >= self.width {
            let v = self.runs.summary().reach;
            self.runs.pop();
            self.emit(v, out);
        }
    }

    fn emit(&mut self, v: D, out: &mut Output<D>) {
        let j = self.next_run;
        self.next_run += 1;
        if j < self.lo {
            return;
        }
        // INVARIANT: `A[j - lo]` was queued at sample `j - 1`, before `V[j]` completed.
        let a = if self.lo > 0 {
            self.pending.pop_front().unwrap_or(D::TOP)
        } else {
            D::TOP
        };
        let value = a.meet(v);
        out.push(if self.dual { value.neg() } else { value });
    }

    fn close(&mut self, n: u64, out: &mut Output<D>) {
        while !self.runs.is_empty() {
            let v = self.runs.summary().reach;
            self.runs.pop();
            self.emit(v, out);
        }
        // Samples whose window starts past the end: an empty until is bottom.
        let empty = if self.dual { D::TOP } else { D::BOTTOM };
        for _ in out.produced()..n {
            out.push(empty);
        }
    }
}

/// `p since[lo, hi] q` (`hi = None` for `end`), decided at the sample itself:
/// `out[i] = min(B[i], S[i - lo])` with `B[i] = min(p(i - lo .. i])` (a sliding min) and
/// `S[k]` the since over `[k - (hi - lo), k]` (a two-stack queue over the since monoid, or a
/// running summary for `end`).
#[derive(Clone, Debug)]
pub(crate) struct Since<D> {
    lo: u64,
    /// `hi - lo + 1`, `None` for `end`.
    width: Option<u64>,
    recent: Wedge<D>,
    /// `S[k]` for the `k` not used yet (the last `lo` of them).
    pending: VecDeque<D>,
    runs: TwoStackQueue<SinceRun<D>>,
    all: SinceRun<D>,
}

impl<D: Domain> Since<D> {
    fn new(lo: u64, hi: Option<u64>) -> Self {
        Since {
            lo,
            width: hi.map(|hi| hi.saturating_sub(lo) + 1),
            recent: Wedge::new(Fold::Meet),
            pending: VecDeque::new(),
            runs: TwoStackQueue::new(),
            all: SinceRun::identity(),
        }
    }

    fn feed(&mut self, k: u64, p: D, q: D, out: &mut Output<D>) {
        let sample = SinceRun { reach: q, all: p };
        let s = match self.width {
            Some(width) => {
                self.runs.push(sample);
                if self.runs.len() as u64 > width {
                    self.runs.pop();
                }
                self.runs.summary().reach
            }
            None => {
                self.all = self.all.then(sample);
                self.all.reach
            }
        };
        self.pending.push_back(s);
        let b = if self.lo > 0 {
            self.recent.push(k, p);
            self.recent.evict_before((k + 1).saturating_sub(self.lo));
            self.recent.value()
        } else {
            D::TOP
        };
        if k < self.lo {
            out.push(D::BOTTOM);
        } else {
            // INVARIANT: `S[k - lo]` was queued `lo` samples ago.
            let s = self.pending.pop_front().unwrap_or(D::BOTTOM);
            out.push(b.meet(s));
        }
    }
}

/// A future operator bounded by `end`: its values depend on the whole rest of the trace, so
/// the inputs are kept and the offline algorithm runs at the end. Memory grows with the
/// trace for these (and only these) nodes.
#[derive(Clone, Debug)]
pub(crate) struct ToEnd<D> {
    kind: ToEndKind,
    lo: usize,
    p: Vec<D>,
    q: Vec<D>,
}

/// Which operator a [`ToEnd`] is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum ToEndKind {
    Window(Fold),
    Until,
    Release,
}

impl<D: Domain> ToEnd<D> {
    fn close(&mut self, out: &mut Output<D>) {
        let p = std::mem::take(&mut self.p);
        let q = std::mem::take(&mut self.q);
        let neg = |v: Vec<D>| v.into_iter().map(D::neg).collect::<Vec<D>>();
        let values = match self.kind {
            ToEndKind::Window(fold) => window::future_window(p, self.lo, None, fold),
            ToEndKind::Until => window::until(&p, q, self.lo, None),
            ToEndKind::Release => neg(window::until(&neg(p), neg(q), self.lo, None)),
        };
        for v in values {
            out.push(v);
        }
    }
}

/// A node's operator and its streaming state.
#[derive(Clone, Debug)]
pub(crate) enum Op<D> {
    Const(D),
    /// The predicate whose `lhs - rhs` is `exprs[slot]` in [`Engine::push`].
    Pred {
        slot: usize,
        op: CmpOp,
    },
    Not,
    And,
    Or,
    Implies,
    Iff(IffSemantics),
    Future(FutureWindow<D>),
    Past(PastWindow<D>),
    Until(Until<D>),
    Since(Since<D>),
    ToEnd(ToEnd<D>),
}

/// The operator of a node, without state: what [`Engine::new`] is built from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum OpKind {
    True,
    False,
    Pred {
        slot: usize,
        op: CmpOp,
    },
    Not,
    And,
    Or,
    Implies,
    Iff,
    Future {
        fold: Fold,
        lo: u64,
        hi: Option<u64>,
    },
    Past {
        fold: Fold,
        lo: u64,
        hi: Option<u64>,
    },
    Until {
        lo: u64,
        hi: Option<u64>,
        dual: bool,
    },
    Since {
        lo: u64,
        hi: Option<u64>,
    },
}

impl<D: Domain> Op<D> {
    /// Values held in the operator's window state.
    fn held(&self) -> usize {
        match self {
            Op::Future(w) => w.wedge.len(),
            Op::Past(w) => w.delay.len() + w.wedge.len(),
            Op::Until(u) => u.before.len() + u.pending.len() + u.runs.len(),
            Op::Since(s) => s.recent.len() + s.pending.len() + s.runs.len(),
            Op::ToEnd(t) => t.p.len() + t.q.len(),
            _ => 0,
        }
    }

    fn new(kind: OpKind, iff: IffSemantics) -> Self {
        let to_end = |kind, lo: u64| {
            Op::ToEnd(ToEnd {
                kind,
                lo: usize::try_from(lo).unwrap_or(usize::MAX),
                p: Vec::new(),
                q: Vec::new(),
            })
        };
        match kind {
            OpKind::True => Op::Const(D::TOP),
            OpKind::False => Op::Const(D::BOTTOM),
            OpKind::Pred { slot, op } => Op::Pred { slot, op },
            OpKind::Not => Op::Not,
            OpKind::And => Op::And,
            OpKind::Or => Op::Or,
            OpKind::Implies => Op::Implies,
            OpKind::Iff => Op::Iff(iff),
            OpKind::Future { fold, lo, hi: None } => to_end(ToEndKind::Window(fold), lo),
            OpKind::Future {
                fold,
                lo,
                hi: Some(hi),
            } => Op::Future(FutureWindow {
                lo,
                hi: hi.max(lo),
                wedge: Wedge::new(fold),
            }),
            OpKind::Past { fold, lo, hi } => Op::Past(PastWindow {
                fold,
                lo,
                hi: hi.map(|hi| hi.max(lo)),
                delay: VecDeque::new(),
                wedge: Wedge::new(fold),
                acc: fold.identity(),
            }),
            OpKind::Until { lo, hi: None, dual } => to_end(
                if dual {
                    ToEndKind::Release
                } else {
                    ToEndKind::Until
                },
                lo,
            ),
            OpKind::Until {
                lo,
                hi: Some(hi),
                dual,
            } => Op::Until(Until::new(lo, hi.max(lo), dual)),
            OpKind::Since { lo, hi } => Op::Since(Since::new(lo, hi.map(|hi| hi.max(lo)))),
        }
    }
}

/// One node of the engine.
#[derive(Clone, Debug)]
struct Node<D> {
    op: Op<D>,
    /// Engine indices of the operands, in operand order (all smaller than this node's).
    children: Vec<usize>,
    /// Inputs consumed so far (samples for which every child's value was read).
    consumed: u64,
    out: Output<D>,
}

/// The streaming evaluator of a set of nodes in one domain.
#[derive(Clone, Debug)]
pub(crate) struct Engine<D> {
    nodes: Vec<Node<D>>,
    /// For each node, the nodes that read it.
    users: Vec<Vec<usize>>,
    /// For each node, the first sample the caller has not collected (`u64::MAX` when the
    /// caller does not read it).
    collected: Vec<u64>,
    samples: u64,
}

impl<D: Domain> Engine<D> {
    /// An engine over `nodes` (operator and operand indices, children first); `roots` are the
    /// nodes the caller collects.
    pub(crate) fn new(nodes: &[(OpKind, Vec<usize>)], roots: &[usize], iff: IffSemantics) -> Self {
        let mut users = vec![Vec::new(); nodes.len()];
        for (index, (_, children)) in nodes.iter().enumerate() {
            for &c in children {
                if let Some(u) = users.get_mut(c) {
                    u.push(index);
                }
            }
        }
        let mut collected = vec![u64::MAX; nodes.len()];
        for &r in roots {
            if let Some(c) = collected.get_mut(r) {
                *c = 0;
            }
        }
        Engine {
            nodes: nodes
                .iter()
                .map(|(kind, children)| Node {
                    op: Op::new(*kind, iff),
                    children: children.clone(),
                    consumed: 0,
                    out: Output::new(),
                })
                .collect(),
            users,
            collected,
            samples: 0,
        }
    }

    /// Feeds one sample; `exprs[slot]` is `lhs - rhs` of each predicate at this sample.
    pub(crate) fn push(&mut self, exprs: &[f64]) {
        let k = self.samples;
        self.samples += 1;
        for j in 0..self.nodes.len() {
            let (before, rest) = self.nodes.split_at_mut(j);
            if let Some(node) = rest.first_mut() {
                node.step(before, k, exprs);
            }
        }
    }

    /// Ends the trace: every node emits the values of its remaining samples, with the
    /// offline truncation at the end. Does nothing for an empty trace.
    pub(crate) fn finish(&mut self) {
        let n = self.samples;
        for j in 0..self.nodes.len() {
            let (before, rest) = self.nodes.split_at_mut(j);
            if let Some(node) = rest.first_mut() {
                node.close(before, n);
            }
        }
    }

    /// Number of samples of `node` decided so far.
    pub(crate) fn produced(&self, node: usize) -> u64 {
        self.nodes.get(node).map_or(0, |n| n.out.produced())
    }

    /// The value of `node` at sample `k`, which must be decided and not collected yet.
    pub(crate) fn value(&self, node: usize, k: u64) -> Option<D> {
        let out = &self.nodes.get(node)?.out;
        (k >= out.base && k < out.produced()).then(|| out.at(k))
    }

    /// Marks the samples of a root before `upto` as collected.
    pub(crate) fn collect(&mut self, node: usize, upto: u64) {
        if let Some(c) = self.collected.get_mut(node) {
            *c = upto;
        }
    }

    /// Drops every value that no parent and no caller still needs.
    pub(crate) fn trim(&mut self) {
        for j in 0..self.nodes.len() {
            let users = self.users.get(j).map_or(&[][..], Vec::as_slice);
            let keep_from = users
                .iter()
                .filter_map(|&u| self.nodes.get(u).map(|n| n.consumed))
                .chain(self.collected.get(j).copied())
                .min()
                .unwrap_or(u64::MAX);
            if let Some(node) = self.nodes.get_mut(j) {
                node.out.trim_before(keep_from);
            }
        }
    }

    /// Values held across all nodes, outputs and window state (for the memory tests).
    pub(crate) fn held(&self) -> usize {
        self.nodes
            .iter()
            .map(|n| n.out.values.len() + n.op.held())
            .sum()
    }
}

impl<D: Domain> Node<D> {
    fn step(&mut self, before: &[Node<D>], k: u64, exprs: &[f64]) {
        match &self.op {
            Op::Const(v) => {
                self.out.push(*v);
                self.consumed = k + 1;
                return;
            }
            Op::Pred { slot, op } => {
                let expr = exprs.get(*slot).copied().unwrap_or(0.0);
                self.out.push(D::predicate(expr, *op));
                self.consumed = k + 1;
                return;
            }
            _ => {}
        }
        self.consume(before);
    }

    fn close(&mut self, before: &[Node<D>], n: u64) {
        self.consume(before);
        match &mut self.op {
            Op::Future(w) => w.close(n, &mut self.out),
            Op::Until(u) => u.close(n, &mut self.out),
            Op::ToEnd(t) => t.close(&mut self.out),
            _ => {}
        }
    }

    /// Feeds the operator every sample all children have decided.
    fn consume(&mut self, before: &[Node<D>]) {
        let child = |c: usize| before.get(c).map(|n| &n.out);
        let available = self
            .children
            .iter()
            .map(|&c| child(c).map_or(0, Output::produced))
            .min()
            .unwrap_or(self.consumed);
        let first = self.children.first().and_then(|&c| child(c));
        let second = self.children.get(1).and_then(|&c| child(c));
        let (Some(first), second) = (first, second) else {
            return;
        };
        let second = second.unwrap_or(first);
        let out = &mut self.out;
        for k in self.consumed..available {
            let x = first.at(k);
            match &mut self.op {
                Op::Const(_) | Op::Pred { .. } => {}
                Op::Not => out.push(x.neg()),
                Op::And => out.push(
                    self.children
                        .iter()
                        .skip(1)
                        .filter_map(|&c| child(c))
                        .fold(x, |acc, o| acc.meet(o.at(k))),
                ),
                Op::Or => out.push(
                    self.children
                        .iter()
                        .skip(1)
                        .filter_map(|&c| child(c))
                        .fold(x, |acc, o| acc.join(o.at(k))),
                ),
                Op::Implies => out.push(x.neg().join(second.at(k))),
                Op::Iff(mode) => out.push(x.iff(second.at(k), *mode)),
                Op::Future(w) => w.feed(k, x, out),
                Op::Past(w) => w.feed(k, x, out),
                Op::Until(u) => u.feed(k, x, second.at(k), out),
                Op::Since(s) => s.feed(k, x, second.at(k), out),
                Op::ToEnd(t) => {
                    t.p.push(x);
                    if matches!(t.kind, ToEndKind::Until | ToEndKind::Release) {
                        t.q.push(second.at(k));
                    }
                }
            }
        }
        self.consumed = self.consumed.max(available);
    }
}
