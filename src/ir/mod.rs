//! The IR pass: [`hir::Spec`] → [`Program`], a discrete-time formula in negation normal form.
//!
//! What lowering does: negation is pushed down to the predicates (`!(e >= 0)` becomes
//! `-e > 0`), implication and equivalence are expanded, `==` becomes two inequalities, n-ary
//! `&&`/`||` are flattened and constant operands folded, and every `end` is resolved against
//! the run's last sample. Each (HIR formula, polarity) pair is lowered once, so sharing in the
//! HIR stays sharing in the IR.
//!
//! The result is independent of horizons, histories and predictors: the MPC lowers a spec once
//! and re-encodes the [`Program`] at every step.

mod error;
mod pseudo;

pub use error::LowerError;
pub use pseudo::SignalKind;

use crate::hir::{self, Bound, CmpOp, Formula, FormulaId, SignalId};
use crate::span::Span;

/// Index of a node in [`Program::nodes`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct NodeId(pub u32);

impl NodeId {
    /// The id as an index into [`Program::nodes`].
    pub fn index(self) -> usize {
        self.0 as usize
    }
}

/// Options of [`lower`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct LowerOptions {
    /// The last sample of the run: `end` in the spec, and where windows are truncated.
    pub end: u32,
}

/// A window of sample offsets `lo ..= hi`, relative to the sample where its operator is
/// evaluated (forwards for future operators, backwards for past ones). `end` is substituted
/// and `hi <= end`; `lo > hi` (an interval that starts after `end`) is an empty window.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Window {
    /// First offset.
    pub lo: u32,
    /// Last offset.
    pub hi: u32,
}

/// A linear predicate `sum(coef * signal) + constant >= 0` (or `> 0` when `strict`), over
/// signals at the sample where it is evaluated. Its robustness is the left-hand side.
#[derive(Clone, Debug, PartialEq)]
pub struct Pred {
    /// Terms, sorted by signal, nonzero coefficients.
    pub terms: Vec<(SignalId, f64)>,
    /// Constant term.
    pub constant: f64,
    /// `> 0` rather than `>= 0`.
    pub strict: bool,
}

/// An IR operator. Operands are node ids; children precede parents in [`Program::nodes`].
#[derive(Clone, Debug, PartialEq)]
pub enum NodeKind {
    /// `true`.
    True,
    /// `false`.
    False,
    /// A predicate.
    Pred(Pred),
    /// Conjunction of at least two operands, none itself a conjunction.
    And(Vec<NodeId>),
    /// Disjunction of at least two operands, none itself a disjunction.
    Or(Vec<NodeId>),
    /// `always[w] phi`.
    Always(Window, NodeId),
    /// `eventually[w] phi`.
    Eventually(Window, NodeId),
    /// `phi until[w] psi`: some `t` in the window with `psi` at `t` and `phi` on `[i, t-1]`.
    Until(Window, NodeId, NodeId),
    /// `phi release[w] psi`, the dual of until: every `t` in the window has `psi` at `t` or
    /// `phi` somewhere on `[i, t-1]`.
    Release(Window, NodeId, NodeId),
    /// `historically[w] phi`.
    Historically(Window, NodeId),
    /// `once[w] phi`.
    Once(Window, NodeId),
    /// `phi since[w] psi`: some `t` in the past window with `psi` at `t` and `phi` on
    /// `[t+1, i]`.
    Since(Window, NodeId, NodeId),
    /// The dual of since (`!(!phi since !psi)`): every `t` in the past window has `psi` at
    /// `t` or `phi` somewhere on `[t+1, i]`.
    Trigger(Window, NodeId, NodeId),
}

/// An IR node with its provenance.
#[derive(Clone, Debug, PartialEq)]
pub struct Node {
    /// Operator and operands.
    pub kind: NodeKind,
    /// The HIR formula it was lowered from.
    pub formula: FormulaId,
    /// Whether it is that formula's negation.
    pub negated: bool,
    /// Source span of that formula.
    pub span: Span,
    /// At most how many samples before its evaluation sample it reads (that formula's reach,
    /// [`crate::check::horizon`], with an `end` bound counted as [`Program::end`]).
    pub past: u32,
    /// At most how many samples after its evaluation sample it reads, the same way. An
    /// open-ended controller carries a requirement's instances of the last `future` samples
    /// whose outcome the past has not decided.
    pub future: u32,
}

/// A requirement: a named root formula, evaluated at sample 0.
#[derive(Clone, Debug, PartialEq)]
pub struct Root {
    /// Name as written.
    pub name: String,
    /// Root node.
    pub node: NodeId,
    /// The declaration.
    pub span: Span,
}

/// The lowered spec.
#[derive(Clone, Debug, PartialEq)]
pub struct Program {
    /// Node arena; children precede parents.
    pub nodes: Vec<Node>,
    /// Requirements in source order.
    pub requirements: Vec<Root>,
    /// The last sample of the run.
    pub end: u32,
    /// Sampling period in seconds.
    pub period_s: f64,
    /// The signals (indexed by [`SignalId`]): the declared ones (copied from the HIR), then
    /// any pseudo-signals a controller added ([`Program::add_pseudo_signal`]).
    pub signals: Vec<hir::Signal>,
    /// The pseudo-signals and their kinds.
    pub pseudo: Vec<(SignalId, SignalKind)>,
}

impl Program {
    /// The node behind an id, if it is from this program.
    pub fn node(&self, id: NodeId) -> Option<&Node> {
        self.nodes.get(id.index())
    }

    /// The signal behind an id, if declared.
    pub fn signal(&self, id: SignalId) -> Option<&hir::Signal> {
        self.signals.get(id.index())
    }

    /// The signals used by some predicate, sorted.
    pub fn used_signals(&self) -> Vec<SignalId> {
        let mut used: Vec<SignalId> = self
            .nodes
            .iter()
            .filter_map(|n| match &n.kind {
                NodeKind::Pred(p) => Some(p.terms.iter().map(|&(s, _)| s)),
                _ => None,
            })
            .flatten()
            .collect();
        used.sort_unstable();
        used.dedup();
        used
    }

    /// A short operator name for row and column names (`ge`, `or`, `until`, ...).
    pub fn kind_name(&self, id: NodeId) -> &'static str {
        self.node(id).map_or("node", |n| match &n.kind {
            NodeKind::True => "true",
            NodeKind::False => "false",
            NodeKind::Pred(p) if p.strict => "gt",
            NodeKind::Pred(_) => "ge",
            NodeKind::And(_) => "and",
            NodeKind::Or(_) => "or",
            NodeKind::Always(..) => "always",
            NodeKind::Eventually(..) => "eventually",
            NodeKind::Until(..) => "until",
            NodeKind::Release(..) => "release",
            NodeKind::Historically(..) => "historically",
            NodeKind::Once(..) => "once",
            NodeKind::Since(..) => "since",
            NodeKind::Trigger(..) => "trigger",
        })
    }
}

/// When less stack than this is left, lowering a child formula continues on a new segment.
/// Lowering one formula takes a few hundred bytes of stack; this leaves room for a hundred.
const STACK_RED_ZONE: usize = 64 * 1024;

/// The size of each new stack segment (heap-allocated): thousands of levels each.
const STACK_SEGMENT: usize = 1024 * 1024;

/// Most operands a junction takes from nested junctions of its kind. Flattening saves the
/// encoding a variable per nesting level, but every junction node keeps its own list: a let
/// chain `a_i = a_{i-1} && p_i` n deep flattened without a bound holds n^2 / 2 operands
/// (`stlc compile` of 20 000 lets took 8.3 s and 1.7 GB, measured; 0.22 s and 65 MB now). Beyond the bound the nested junction stays one operand,
/// so lists, time and memory grow linearly; no shipped spec comes near it.
const MAX_FLATTENED_OPERANDS: usize = 256;

/// Lowers a checked spec to negation normal form with `end` resolved.
pub fn lower(spec: &hir::Spec, opts: &LowerOptions) -> Result<Program, LowerError> {
    let mut lowerer = Lowerer {
        spec,
        horizons: crate::check::horizons(spec),
        end: opts.end,
        nodes: Vec::new(),
        memo: vec![[None; 2]; spec.formulas.len()],
        consts: [None; 2],
        junctions: rustc_hash::FxHashMap::default(),
    };
    let requirements = spec
        .requirements
        .iter()
        .map(|r| {
            Ok(Root {
                name: r.name.clone(),
                node: lowerer.lower(r.formula, false)?,
                span: r.span,
            })
        })
        .collect::<Result<Vec<_>, LowerError>>()?;
    Ok(Program {
        nodes: lowerer.nodes,
        requirements,
        end: opts.end,
        period_s: spec.period_s,
        signals: spec.signals.clone(),
        pseudo: Vec::new(),
    })
}

struct Lowerer<'a> {
    spec: &'a hir::Spec,
    /// The reach of every formula (indexed by [`FormulaId`]).
    horizons: Vec<crate::check::Horizon>,
    end: u32,
    nodes: Vec<Node>,
    /// Lowered node per formula, for the positive `[0]` and negated `[1]` polarity.
    memo: Vec<[Option<NodeId>; 2]>,
    /// The shared `true` `[0]` and `false` `[1]` nodes.
    consts: [Option<NodeId>; 2],
    /// Junctions by (conjunction?, operands): the expansions of `->` and `<->` repeat them.
    junctions: rustc_hash::FxHashMap<(bool, Vec<NodeId>), NodeId>,
}

/// What a lowered operand is, for folding and flattening.
enum Operand {
    True,
    False,
    Other,
}

impl Lowerer<'_> {
    fn push(&mut self, kind: NodeKind, formula: FormulaId, negated: bool) -> NodeId {
        let id = NodeId(u32::try_from(self.nodes.len()).unwrap_or(u32::MAX));
        let span = self
            .spec
            .formulas
            .get(formula.index())
            .map_or(Span::default(), |f| f.span);
        let horizon = self
            .horizons
            .get(formula.index())
            .copied()
            .unwrap_or_default();
        // The nodes a formula expands to (junctions of `->` and `<->`, shared constants) get
        // its reach: at least theirs, which is all the encoder needs of it.
        let resolve = |reach: crate::check::Reach| {
            let samples = u32::try_from(reach.samples).unwrap_or(u32::MAX);
            if reach.end {
                self.end.saturating_add(samples)
            } else {
                samples
            }
        };
        let (past, future) = (resolve(horizon.past), resolve(horizon.future));
        self.nodes.push(Node {
            kind,
            formula,
            negated,
            span,
            past,
            future,
        });
        id
    }

    fn constant(&mut self, value: bool, formula: FormulaId, negated: bool) -> NodeId {
        let slot = usize::from(!value);
        if let Some(id) = self.consts.get(slot).copied().flatten() {
            return id;
        }
        let kind = if value {
            NodeKind::True
        } else {
            NodeKind::False
        };
        let id = self.push(kind, formula, negated);
        if let Some(s) = self.consts.get_mut(slot) {
            *s = Some(id);
        }
        id
    }

    fn classify(&self, id: NodeId) -> Operand {
        match self.nodes.get(id.index()).map(|n| &n.kind) {
            Some(NodeKind::True) => Operand::True,
            Some(NodeKind::False) => Operand::False,
            _ => Operand::Other,
        }
    }

    fn window(&self, interval: hir::Interval) -> Window {
        let hi = match interval.hi {
            Bound::Samples(hi) => hi.min(self.end),
            // Future windows end at `end`; past windows reach back to sample 0, which is at
            // most `end` samples back from any sample of the run.
            Bound::End => self.end,
        };
        Window {
            lo: interval.lo,
            hi,
        }
    }

    /// Lowers `formula` (negated if `neg`), memoised per polarity.
    fn lower(&mut self, formula: FormulaId, neg: bool) -> Result<NodeId, LowerError> {
        let slot = usize::from(neg);
        if let Some(id) = self
            .memo
            .get(formula.index())
            .and_then(|m| m.get(slot))
            .copied()
            .flatten()
        {
            return Ok(id);
        }
        let kind = self
            .spec
            .formulas
            .get(formula.index())
            .map(|n| n.kind.clone())
            .ok_or(LowerError::DanglingFormula { formula: formula.0 })?;
        let id = self.lower_kind(&kind, formula, neg)?;
        if let Some(m) = self
            .memo
            .get_mut(formula.index())
            .and_then(|m| m.get_mut(slot))
        {
            *m = Some(id);
        }
        Ok(id)
    }

    fn lower_kind(
        &mut self,
        kind: &Formula,
        formula: FormulaId,
        neg: bool,
    ) -> Result<NodeId, LowerError> {
        let child = |this: &mut Self, f: FormulaId, n: bool| {
            if f >= formula {
                // Children precede parents; anything else would let a malformed HIR recurse
                // forever.
                return Err(LowerError::DanglingFormula { formula: f.0 });
            }
            // A let chain nests formulas as deep as it is long: grow the stack rather than
            // overflow it.
            stacker::maybe_grow(STACK_RED_ZONE, STACK_SEGMENT, || this.lower(f, n))
        };
        Ok(match kind {
            Formula::True => self.constant(!neg, formula, neg),
            Formula::False => self.constant(neg, formula, neg),
            Formula::Predicate(p) => self.predicate(p, formula, neg),
            Formula::Not(f) => child(self, *f, !neg)?,
            Formula::And(fs) | Formula::Or(fs) => {
                let conj = matches!(kind, Formula::And(_)) != neg;
                let ops = fs
                    .iter()
                    .map(|&f| child(self, f, neg))
                    .collect::<Result<Vec<_>, _>>()?;
                self.junction(conj, ops, formula, neg)
            }
            Formula::Implies(a, b) => {
                // a -> b == !a || b; negated: a && !b.
                let a = child(self, *a, !neg)?;
                let b = child(self, *b, neg)?;
                self.junction(neg, vec![a, b], formula, neg)
            }
            Formula::Iff(a, b) => {
                // a <-> b == (!a || b) && (a || !b); negated: (a && !b) || (!a && b).
                let pa = child(self, *a, false)?;
                let na = child(self, *a, true)?;
                let pb = child(self, *b, false)?;
                let nb = child(self, *b, true)?;
                let (x, y) = if neg {
                    (
                        self.junction(true, vec![pa, nb], formula, neg),
                        self.junction(true, vec![na, pb], formula, neg),
                    )
                } else {
                    (
                        self.junction(false, vec![na, pb], formula, neg),
                        self.junction(false, vec![pa, nb], formula, neg),
                    )
                };
                self.junction(!neg, vec![x, y], formula, neg)
            }
            Formula::Always(i, f) | Formula::Eventually(i, f) => {
                let w = self.window(*i);
                let c = child(self, *f, neg)?;
                let always = matches!(kind, Formula::Always(..)) != neg;
                self.unary(always, w, c, formula, neg, false)
            }
            Formula::Historically(i, f) | Formula::Once(i, f) => {
                let w = self.window(*i);
                let c = child(self, *f, neg)?;
                let all = matches!(kind, Formula::Historically(..)) != neg;
                self.unary(all, w, c, formula, neg, true)
            }
            Formula::Until(i, a, b) | Formula::Release(i, a, b) => {
                let w = self.window(*i);
                let a = child(self, *a, neg)?;
                let b = child(self, *b, neg)?;
                let until = matches!(kind, Formula::Until(..)) != neg;
                let k = if until {
                    NodeKind::Until(w, a, b)
                } else {
                    NodeKind::Release(w, a, b)
                };
                self.push(k, formula, neg)
            }
            Formula::Since(i, a, b) => {
                let w = self.window(*i);
                let a = child(self, *a, neg)?;
                let b = child(self, *b, neg)?;
                let k = if neg {
                    NodeKind::Trigger(w, a, b)
                } else {
                    NodeKind::Since(w, a, b)
                };
                self.push(k, formula, neg)
            }
        })
    }

    fn unary(
        &mut self,
        all: bool,
        w: Window,
        c: NodeId,
        formula: FormulaId,
        neg: bool,
        past: bool,
    ) -> NodeId {
        // Even with a constant operand the node stays: whether the (truncated) window is empty
        // depends on the sample, which only the encoder knows.
        let kind = match (all, past) {
            (true, false) => NodeKind::Always(w, c),
            (false, false) => NodeKind::Eventually(w, c),
            (true, true) => NodeKind::Historically(w, c),
            (false, true) => NodeKind::Once(w, c),
        };
        self.push(kind, formula, neg)
    }

    fn junction(&mut self, conj: bool, ops: Vec<NodeId>, formula: FormulaId, neg: bool) -> NodeId {
        let mut flat: Vec<NodeId> = Vec::with_capacity(ops.len());
        for op in ops {
            match (self.classify(op), conj) {
                // Neutral elements vanish, absorbing ones decide the junction.
                (Operand::True, true) | (Operand::False, false) => {}
                (Operand::False, true) => return self.constant(false, formula, neg),
                (Operand::True, false) => return self.constant(true, formula, neg),
                (Operand::Other, _) => {
                    let same = match self.nodes.get(op.index()).map(|n| &n.kind) {
                        Some(NodeKind::And(cs)) if conj => Some(cs),
                        Some(NodeKind::Or(cs)) if !conj => Some(cs),
                        _ => None,
                    };
                    match same {
                        Some(cs) if flat.len() + cs.len() <= MAX_FLATTENED_OPERANDS => {
                            flat.extend_from_slice(cs);
                        }
                        _ => flat.push(op),
                    }
                }
            }
        }
        let mut seen = rustc_hash::FxHashSet::default();
        flat.retain(|id| seen.insert(*id));
        match flat.as_slice() {
            [] => self.constant(conj, formula, neg),
            [only] => *only,
            _ => {
                if let Some(&id) = self.junctions.get(&(conj, flat.clone())) {
                    return id;
                }
                let kind = if conj {
                    NodeKind::And(flat.clone())
                } else {
                    NodeKind::Or(flat.clone())
                };
                let id = self.push(kind, formula, neg);
                self.junctions.insert((conj, flat), id);
                id
            }
        }
    }

    fn predicate(&mut self, p: &hir::Predicate, formula: FormulaId, neg: bool) -> NodeId {
        let pos: Vec<(SignalId, f64)> = p.expr.terms.clone();
        let negated: Vec<(SignalId, f64)> = pos.iter().map(|&(s, c)| (s, -c)).collect();
        let c = p.expr.constant;
        let make = |terms: Vec<(SignalId, f64)>, constant: f64, strict: bool| {
            NodeKind::Pred(Pred {
                terms,
                constant,
                strict,
            })
        };
        // `e >= 0`; `e <= 0` is `-e >= 0`; `!(e >= 0)` is `-e > 0`; `!(e > 0)` is `-e >= 0`.
        let single = match (p.op, neg) {
            (CmpOp::Ge, false) => Some(make(pos.clone(), c, false)),
            (CmpOp::Gt, false) => Some(make(pos.clone(), c, true)),
            (CmpOp::Le, false) => Some(make(negated.clone(), -c, false)),
            (CmpOp::Lt, false) => Some(make(negated.clone(), -c, true)),
            (CmpOp::Ge, true) => Some(make(negated.clone(), -c, true)),
            (CmpOp::Gt, true) => Some(make(negated.clone(), -c, false)),
            (CmpOp::Le, true) => Some(make(pos.clone(), c, true)),
            (CmpOp::Lt, true) => Some(make(pos.clone(), c, false)),
            (CmpOp::Eq, _) => None,
        };
        if let Some(kind) = single {
            return self.push(kind, formula, neg);
        }
        // `e == 0` is `e >= 0 && -e >= 0` (robustness `-|e|`); negated `e > 0 || -e > 0`.
        let a = self.push(make(pos, c, neg), formula, neg);
        let b = self.push(make(negated, -c, neg), formula, neg);
        self.junction(!neg, vec![a, b], formula, neg)
    }
}

#[cfg(test)]
mod tests;
