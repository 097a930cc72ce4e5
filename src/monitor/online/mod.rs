//! The online monitor: [`hir::Spec`](crate::hir::Spec) × samples arriving one at a time →
//! [`Decided`] verdicts, each as soon as it can no longer change.
//!
//! The semantics are exactly the offline monitor's ([`evaluate_full`](super::evaluate_full)):
//! the value of a requirement at sample `i` is decided when the samples its windows read have
//! arrived (at once for past-only formulas, `i + horizon` for bounded future windows), and
//! [`Online::finish`] decides the rest with the offline truncation at the end of the trace.
//! Memory is bounded by the formula's windows, not by the trace, except under a future
//! operator bounded by `end` (`always[a, end]`, `until[a, end]`), whose values depend on the
//! whole rest of the run: those nodes keep their inputs and decide at [`Online::finish`].
//!
//! ```
//! use stlc::check::{check_source, CheckOptions};
//! use stlc::monitor::{MonitorOptions, Online};
//! use stlc::span::Source;
//! let src = Source::new("s.stl", "period 1 s; output x;\nspec ok = always[0 s, 2 s] (x >= 1);\n");
//! let spec = check_source(&src, &CheckOptions::default()).spec.unwrap();
//! let mut online = Online::all(&spec, &MonitorOptions::default())?;
//! assert!(online.push(&[3.0])?.is_empty());
//! assert!(online.push(&[1.5])?.is_empty());
//! let decided = online.push(&[2.0])?;          // sample 0's window [0, 2] is complete
//! assert_eq!((decided[0].sample, decided[0].robustness), (0, 0.5));
//! let rest = online.finish()?;                 // samples 1 and 2, windows cut at the end
//! assert_eq!(rest.len(), 2);
//! # Ok::<(), stlc::monitor::MonitorError>(())
//! ```

mod engine;
mod stream;

use crate::hir::{Bound, Formula, FormulaId, Interval, SignalId, Spec};
use crate::span::Span;

use super::domain::IffSemantics;
use super::error::{
    EmptyTrace, MissingSignal, MonitorError, NonFiniteSample, PredicateOverflow, SampleWidth,
    UnknownFormula,
};
use super::eval::{MonitorOptions, children};
use super::window::Fold;
use engine::{Engine, OpKind};

/// Buffers are trimmed every this many samples: trimming walks every node and its users,
/// which cost a tenth of the time per sample when done at each one; a node then holds at
/// most this many values beyond what its windows need.
const TRIM_EVERY: u64 = 32;

/// One requirement's value at one sample, decided.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Decided {
    /// Position of the requirement in [`Online::requirements`].
    pub requirement: usize,
    /// The sample (0 for the first sample pushed).
    pub sample: u64,
    /// Boolean satisfaction at that sample.
    pub satisfied: bool,
    /// Robustness at that sample (`+inf`/`-inf` when every window involved is empty).
    pub robustness: f64,
    /// Whether a window of the value reached past the last sample of the trace: decided by
    /// [`Online::finish`] on windows cut there (the offline semantics at the end of a trace:
    /// an empty `always` window holds), so the verdict did not see all the samples the
    /// requirement reads. Never set for a value decided by a push.
    pub truncated: bool,
}

/// A predicate's `lhs - rhs` over the pushed row.
#[derive(Clone, Debug)]
struct LinearExpr {
    /// `(position in the row, coefficient)`.
    terms: Vec<(usize, f64)>,
    constant: f64,
    at: Span,
}

/// A streaming monitor of some requirements of a spec. Owns everything it needs (no borrow
/// of the spec), so it can live in a controller or behind a foreign-language binding.
#[derive(Clone, Debug)]
pub struct Online {
    names: Vec<String>,
    signals: Vec<SignalId>,
    signal_names: Vec<String>,
    exprs: Vec<LinearExpr>,
    /// Engine node of each requirement.
    roots: Vec<usize>,
    delays: Vec<Option<u64>>,
    /// Each requirement's reach with finite bounds ([`super::horizon`]): its value at sample
    /// `i` reads samples up to `i + horizon`.
    horizons: Vec<u64>,
    /// First sample of each requirement not decided yet.
    next: Vec<u64>,
    samples: u64,
    rob: Engine<f64>,
    sat: Engine<bool>,
    fresh: Box<(Engine<f64>, Engine<bool>)>,
    /// Reused buffers: the row in [`Online::push_by`] and the predicate values.
    row: Vec<f64>,
    values: Vec<f64>,
}

impl Online {
    /// A monitor of every requirement of `spec`, in the order they are written in the file.
    pub fn all(spec: &Spec, opts: &MonitorOptions) -> Result<Online, MonitorError> {
        Online::new(spec, &super::in_source_order(spec), opts)
    }

    /// A monitor of the requirements at positions `requirements` of `spec.requirements`
    /// (positions out of range are skipped, as in [`evaluate_full`](super::evaluate_full)).
    ///
    /// Errors: a formula id that is not in `spec`.
    pub fn new(
        spec: &Spec,
        requirements: &[usize],
        opts: &MonitorOptions,
    ) -> Result<Online, MonitorError> {
        let reqs: Vec<_> = requirements
            .iter()
            .filter_map(|&i| spec.requirements.get(i))
            .collect();
        let formula_roots: Vec<FormulaId> = reqs.iter().map(|r| r.formula).collect();
        let count = spec.formulas.len();
        let mut reachable = vec![false; count];
        for root in &formula_roots {
            *reachable
                .get_mut(root.index())
                .ok_or(UnknownFormula { id: root.0, count })? = true;
        }
        for (index, node) in spec.formulas.iter().enumerate().rev() {
            if reachable.get(index).copied().unwrap_or(false) {
                for child in children(&node.kind) {
                    *reachable
                        .get_mut(child.index())
                        .ok_or(UnknownFormula { id: child.0, count })? = true;
                }
            }
        }
        let signals = super::signals_used(spec, &formula_roots);
        let column = |id: SignalId| signals.iter().position(|&s| s == id).unwrap_or(0);

        let mut engine_index: Vec<Option<usize>> = vec![None; count];
        let mut nodes: Vec<(OpKind, Vec<usize>)> = Vec::new();
        let mut delays: Vec<Option<u64>> = Vec::new();
        let mut exprs = Vec::new();
        for (index, node) in spec.formulas.iter().enumerate() {
            if !reachable.get(index).copied().unwrap_or(false) {
                continue;
            }
            let operands: Vec<usize> = children(&node.kind)
                .iter()
                .map(|c| {
                    engine_index
                        .get(c.index())
                        .copied()
                        .flatten()
                        .ok_or(UnknownFormula { id: c.0, count })
                })
                .collect::<Result<_, _>>()?;
            let inner = operands
                .iter()
                .map(|&c| delays.get(c).copied().flatten())
                .try_fold(0u64, |acc, d| d.map(|d| acc.max(d)));
            let (kind, delay) = match &node.kind {
                Formula::True => (OpKind::True, Some(0)),
                Formula::False => (OpKind::False, Some(0)),
                Formula::Predicate(p) => {
                    exprs.push(LinearExpr {
                        terms: p
                            .expr
                            .terms
                            .iter()
                            .map(|&(id, coef)| (column(id), coef))
                            .collect(),
                        constant: p.expr.constant,
                        at: node.span,
                    });
                    let slot = exprs.len() - 1;
                    (OpKind::Pred { slot, op: p.op }, Some(0))
                }
                Formula::Not(_) => (OpKind::Not, inner),
                Formula::And(_) => (OpKind::And, inner),
                Formula::Or(_) => (OpKind::Or, inner),
                Formula::Implies(..) => (OpKind::Implies, inner),
                Formula::Iff(..) => (OpKind::Iff, inner),
                Formula::Always(i, _) | Formula::Eventually(i, _) => {
                    let fold = if matches!(node.kind, Formula::Always(..)) {
                        Fold::Meet
                    } else {
                        Fold::Join
                    };
                    let (lo, hi) = bounds(*i);
                    (OpKind::Future { fold, lo, hi }, ahead(inner, hi))
                }
                Formula::Historically(i, _) | Formula::Once(i, _) => {
                    let fold = if matches!(node.kind, Formula::Historically(..)) {
                        Fold::Meet
                    } else {
                        Fold::Join
                    };
                    let (lo, hi) = bounds(*i);
                    (OpKind::Past { fold, lo, hi }, inner)
                }
                Formula::Until(i, ..) | Formula::Release(i, ..) => {
                    let dual = matches!(node.kind, Formula::Release(..));
                    let (lo, hi) = bounds(*i);
                    (OpKind::Until { lo, hi, dual }, ahead(inner, hi))
                }
                Formula::Since(i, ..) => {
                    let (lo, hi) = bounds(*i);
                    (OpKind::Since { lo, hi }, inner)
                }
            };
            if let Some(slot) = engine_index.get_mut(index) {
                *slot = Some(nodes.len());
            }
            nodes.push((kind, operands));
            delays.push(delay);
        }
        let roots: Vec<usize> = formula_roots
            .iter()
            .filter_map(|r| engine_index.get(r.index()).copied().flatten())
            .collect();
        let iff: IffSemantics = opts.iff;
        let rob = Engine::new(&nodes, &roots, iff);
        let sat = Engine::new(&nodes, &roots, iff);
        Ok(Online {
            names: reqs.iter().map(|r| r.name.clone()).collect(),
            signal_names: signals
                .iter()
                .map(|&id| {
                    spec.signals
                        .get(id.index())
                        .map_or_else(|| format!("#{}", id.0), |s| s.name.clone())
                })
                .collect(),
            row: vec![0.0; signals.len()],
            values: vec![0.0; exprs.len()],
            signals,
            exprs,
            delays: roots
                .iter()
                .map(|&r| delays.get(r).copied().flatten())
                .collect(),
            next: vec![0; roots.len()],
            horizons: formula_roots
                .iter()
                .map(|&f| super::horizon(spec, f))
                .collect(),
            roots,
            samples: 0,
            fresh: Box::new((rob.clone(), sat.clone())),
            rob,
            sat,
        })
    }

    /// The requirements' names; [`Decided::requirement`] is a position in this list.
    pub fn requirements(&self) -> &[String] {
        &self.names
    }

    /// The signals a sample carries, in the order [`Online::push`] expects their values.
    pub fn signals(&self) -> &[SignalId] {
        &self.signals
    }

    /// The names of [`Online::signals`], in the same order.
    pub fn signal_names(&self) -> &[String] {
        &self.signal_names
    }

    /// How many samples after sample `i` the value of a requirement at `i` is decided:
    /// `Some(0)` for past-only formulas, `None` when it waits for the end of the trace
    /// (a future operator bounded by `end`).
    pub fn delay(&self, requirement: usize) -> Option<u64> {
        self.delays.get(requirement).copied().flatten()
    }

    /// Number of samples pushed since the start of the current trace.
    pub fn samples(&self) -> u64 {
        self.samples
    }

    /// Feeds the next sample: `values[k]` is the value of `self.signals()[k]`. Returns the
    /// values that became decided, by requirement and then by sample.
    ///
    /// Errors (the sample is then ignored): a row of the wrong width, a non-finite value,
    /// a predicate that overflows to NaN.
    pub fn push(&mut self, values: &[f64]) -> Result<Vec<Decided>, MonitorError> {
        let mut decided = Vec::new();
        self.push_into(values, &mut decided)?;
        Ok(decided)
    }

    /// [`Online::push`] that appends to `decided` (no allocation once it has grown).
    pub fn push_into(
        &mut self,
        values: &[f64],
        decided: &mut Vec<Decided>,
    ) -> Result<(), MonitorError> {
        self.check_row(values)?;
        self.rob.push(&self.values);
        self.sat.push(&self.values);
        self.samples += 1;
        self.collect(decided, false);
        Ok(())
    }

    /// [`Online::push_into`] with the values taken by signal: `value(id)` for each of
    /// [`Online::signals`], e.g. from a controller's struct of named measurements.
    ///
    /// Errors: as [`Online::push`], and a signal for which `value` returns `None`.
    pub fn push_by(
        &mut self,
        mut value: impl FnMut(SignalId) -> Option<f64>,
        decided: &mut Vec<Decided>,
    ) -> Result<(), MonitorError> {
        let mut row = std::mem::take(&mut self.row);
        let mut missing = None;
        for (slot, (&id, name)) in row
            .iter_mut()
            .zip(self.signals.iter().zip(&self.signal_names))
        {
            match value(id) {
                Some(v) => *slot = v,
                None => missing = missing.or(Some(name)),
            }
        }
        let result = match missing {
            Some(name) => Err(MissingSignal {
                name: name.clone(),
                at: Span::default(),
            }
            .into()),
            None => self.push_into(&row, decided),
        };
        self.row = row;
        result
    }

    /// Ends the trace: returns the values not decided yet, with the offline semantics at
    /// the end of the trace (windows cut at the last sample). The monitor then starts a new
    /// trace.
    ///
    /// Errors: no sample was pushed ([`EmptyTrace`]; the offline monitor rejects an empty
    /// trace too).
    pub fn finish(&mut self) -> Result<Vec<Decided>, MonitorError> {
        if self.samples == 0 {
            return Err(EmptyTrace.into());
        }
        self.rob.finish();
        self.sat.finish();
        let mut decided = Vec::new();
        self.collect(&mut decided, true);
        self.rob = self.fresh.0.clone();
        self.sat = self.fresh.1.clone();
        self.samples = 0;
        self.next.iter_mut().for_each(|n| *n = 0);
        Ok(decided)
    }

    /// Values held in the monitor's buffers between samples (node outputs not consumed
    /// yet), for tests that check memory does not grow with the trace.
    pub fn held_values(&self) -> usize {
        self.rob.held() + self.sat.held()
    }

    fn check_row(&mut self, values: &[f64]) -> Result<(), MonitorError> {
        if values.len() != self.signals.len() {
            return Err(SampleWidth {
                expected: self.signals.len(),
                found: values.len(),
            }
            .into());
        }
        let sample = usize::try_from(self.samples).unwrap_or(usize::MAX);
        if let Some((&signal, &value)) = self
            .signals
            .iter()
            .zip(values)
            .find(|(_, v)| !v.is_finite())
        {
            return Err(NonFiniteSample {
                signal,
                sample,
                value,
            }
            .into());
        }
        for (slot, expr) in self.values.iter_mut().zip(&self.exprs) {
            let mut e = expr.constant;
            for &(column, coef) in &expr.terms {
                e += coef * values.get(column).copied().unwrap_or(0.0);
            }
            // Finite values with one term cannot give NaN; two can (`inf - inf`).
            if e.is_nan() {
                return Err(PredicateOverflow {
                    sample,
                    at: expr.at,
                }
                .into());
            }
            *slot = e;
        }
        Ok(())
    }

    /// Appends the values decided since the last call; `at_end` after [`Online::finish`],
    /// when a value whose reach passes the last sample is marked [`Decided::truncated`].
    fn collect(&mut self, decided: &mut Vec<Decided>, at_end: bool) {
        let samples = self.samples;
        for (requirement, ((&root, next), &horizon)) in self
            .roots
            .iter()
            .zip(self.next.iter_mut())
            .zip(&self.horizons)
            .enumerate()
        {
            let upto = self.rob.produced(root).min(self.sat.produced(root));
            for sample in *next..upto {
                if let (Some(robustness), Some(satisfied)) =
                    (self.rob.value(root, sample), self.sat.value(root, sample))
                {
                    decided.push(Decided {
                        requirement,
                        sample,
                        satisfied,
                        robustness,
                        truncated: at_end && sample.saturating_add(horizon) >= samples,
                    });
                }
            }
            *next = upto;
        }
        // A root shared by several requirements is collected up to the slowest of them.
        for (&root, &upto) in self.roots.iter().zip(&self.next) {
            let slowest = self
                .roots
                .iter()
                .zip(&self.next)
                .filter(|&(&r, _)| r == root)
                .map(|(_, &n)| n)
                .min()
                .unwrap_or(upto);
            self.rob.collect(root, slowest);
            self.sat.collect(root, slowest);
        }
        if self.samples % TRIM_EVERY == 0 {
            self.rob.trim();
            self.sat.trim();
        }
    }
}

/// `(lo, hi)` of an interval in samples, `hi = None` for `end`.
fn bounds(i: Interval) -> (u64, Option<u64>) {
    let hi = match i.hi {
        Bound::Samples(hi) => Some(u64::from(hi)),
        Bound::End => None,
    };
    (u64::from(i.lo), hi)
}

/// The delay of a future operator reaching `hi` samples ahead of an operand decided
/// `inner` samples late.
fn ahead(inner: Option<u64>, hi: Option<u64>) -> Option<u64> {
    Some(inner? + hi?)
}
