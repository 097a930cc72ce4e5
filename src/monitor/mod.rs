//! The monitor: [`hir::Spec`](crate::hir::Spec) × [`Trace`] → robustness and satisfaction at
//! every sample, and a [`Verdict`] per requirement at sample 0.
//!
//! This is the reference semantics of the project (RTAMT's discrete-time offline semantics;
//! every operator is written down in `docs/semantics.md`): the MILP encoding is tested
//! against it and the MPC runner checks the closed loop with it.
//!
//! ```
//! use stlc::hir::*;
//! use stlc::monitor::{Trace, evaluate};
//! # use stlc::span::Span;
//! // spec ok = always[0, 2] (x >= 1);
//! let spec = Spec {
//!     period_s: 1.0,
//!     signals: vec![Signal { name: "x".into(), role: Role::Output, unit: None, range: None,
//!                            span: Span::default() }],
//!     params: vec![],
//!     formulas: vec![
//!         FormulaNode { kind: Formula::Predicate(Predicate {
//!             expr: Affine { terms: vec![(SignalId(0), 1.0)], constant: -1.0 }, op: CmpOp::Ge }),
//!             span: Span::default() },
//!         FormulaNode { kind: Formula::Always(Interval { lo: 0, hi: Bound::Samples(2) },
//!                                             FormulaId(0)), span: Span::default() },
//!     ],
//!     requirements: vec![Requirement { name: "ok".into(), formula: FormulaId(1),
//!                                      span: Span::default() }],
//! };
//! let trace = Trace::new([(SignalId(0), vec![3.0, 1.5, 2.0, 0.0])])?;
//! let verdicts = evaluate(&spec, &trace)?;
//! assert_eq!(verdicts[0].robustness, 0.5);
//! assert!(verdicts[0].satisfied);
//! # Ok::<(), stlc::monitor::MonitorError>(())
//! ```

mod csv;
mod domain;
mod error;
mod eval;
mod online;
mod trace;
mod window;

pub use self::csv::{
    CsvTrace, MAX_LINE_BYTES, TIME_TOLERANCE, TraceReader, read_csv, read_csv_bytes, read_csv_file,
};
pub use domain::IffSemantics;
pub use error::*;
pub use eval::MonitorOptions;
pub use online::{Decided, Online};
pub use trace::Trace;

use crate::hir::{FormulaId, SignalId, Spec};

/// The result of one requirement at sample 0.
#[derive(Clone, Debug, PartialEq)]
pub struct Verdict {
    /// The requirement's name.
    pub name: String,
    /// Boolean satisfaction (`>=`/`<=` hold at equality, `>`/`<` do not).
    pub satisfied: bool,
    /// Robustness; `+inf`/`-inf` when every window involved is empty.
    pub robustness: f64,
}

/// The result of one requirement at every sample (for `stlc monitor --full`).
#[derive(Clone, Debug, PartialEq)]
pub struct FullVerdict {
    /// The requirement's name.
    pub name: String,
    /// Satisfaction at every sample.
    pub satisfied: Vec<bool>,
    /// Robustness at every sample.
    pub robustness: Vec<f64>,
}

/// Robustness of `formula` at every sample of `trace` (RTAMT's semantics).
///
/// Errors: a signal the formula reads is missing from the trace, a predicate overflows, or
/// `formula` is not an id of `spec`.
pub fn robustness(
    spec: &Spec,
    formula: FormulaId,
    trace: &Trace,
) -> Result<Vec<f64>, MonitorError> {
    robustness_with(spec, formula, trace, &MonitorOptions::default())
}

/// [`robustness`] with options.
pub fn robustness_with(
    spec: &Spec,
    formula: FormulaId,
    trace: &Trace,
    opts: &MonitorOptions,
) -> Result<Vec<f64>, MonitorError> {
    single(eval::eval_roots(spec, &[formula], trace, opts)?)
}

/// Boolean satisfaction of `formula` at every sample of `trace`. It agrees with the sign of
/// [`robustness`] wherever that is non-zero, except for `<->` under
/// [`IffSemantics::Rtamt`] (see `docs/semantics.md`).
pub fn satisfaction(
    spec: &Spec,
    formula: FormulaId,
    trace: &Trace,
) -> Result<Vec<bool>, MonitorError> {
    single(eval::eval_roots(
        spec,
        &[formula],
        trace,
        &MonitorOptions::default(),
    )?)
}

/// Checks that a trace sampled every `period_s` seconds fits `spec`: its samples are the
/// spec's samples when the periods agree to [`TIME_TOLERANCE`] (relative to the period).
///
/// ```
/// # use stlc::hir::Spec;
/// let spec = Spec { period_s: 60.0, signals: vec![], params: vec![], formulas: vec![],
///                   requirements: vec![] };
/// assert!(stlc::monitor::check_period(&spec, 60.0).is_ok());
/// assert!(stlc::monitor::check_period(&spec, 30.0).is_err());
/// ```
pub fn check_period(spec: &Spec, period_s: f64) -> Result<(), MonitorError> {
    if (period_s - spec.period_s).abs() <= TIME_TOLERANCE * spec.period_s.abs() {
        Ok(())
    } else {
        Err(PeriodMismatch {
            trace_s: period_s,
            spec_s: spec.period_s,
        }
        .into())
    }
}

/// Every requirement of `spec` at sample 0, in the order they are written in the file.
pub fn evaluate(spec: &Spec, trace: &Trace) -> Result<Vec<Verdict>, MonitorError> {
    evaluate_with(spec, trace, &MonitorOptions::default())
}

/// [`evaluate`] with options.
pub fn evaluate_with(
    spec: &Spec,
    trace: &Trace,
    opts: &MonitorOptions,
) -> Result<Vec<Verdict>, MonitorError> {
    Ok(evaluate_full(spec, &in_source_order(spec), trace, opts)?
        .into_iter()
        .map(|full| Verdict {
            satisfied: full.satisfied.first().copied().unwrap_or(false),
            robustness: full
                .robustness
                .first()
                .copied()
                .unwrap_or(f64::NEG_INFINITY),
            name: full.name,
        })
        .collect())
}

/// Positions of all requirements in `spec.requirements`, in the order they are written in the
/// file (by span; a stable sort, so hand-built specs without spans keep their order).
pub fn in_source_order(spec: &Spec) -> Vec<usize> {
    let mut all: Vec<usize> = (0..spec.requirements.len()).collect();
    all.sort_by_key(|&i| spec.requirements.get(i).map(|r| r.span.start));
    all
}

/// The requirements at positions `requirements` of `spec.requirements`, at every sample.
/// Shared sub-formulas are evaluated once. Positions out of range are skipped.
pub fn evaluate_full(
    spec: &Spec,
    requirements: &[usize],
    trace: &Trace,
    opts: &MonitorOptions,
) -> Result<Vec<FullVerdict>, MonitorError> {
    let reqs: Vec<_> = requirements
        .iter()
        .filter_map(|&i| spec.requirements.get(i))
        .collect();
    let roots: Vec<FormulaId> = reqs.iter().map(|r| r.formula).collect();
    // The two domains are independent passes over the trace: one per core.
    let (rob, sat) = rayon::join(
        || eval::eval_roots::<f64>(spec, &roots, trace, opts),
        || eval::eval_roots::<bool>(spec, &roots, trace, opts),
    );
    let (rob, sat) = (rob?, sat?);
    Ok(reqs
        .into_iter()
        .zip(rob.into_iter().zip(sat))
        .map(|(req, (robustness, satisfied))| FullVerdict {
            name: req.name.clone(),
            satisfied,
            robustness,
        })
        .collect())
}

/// The signals the formulas `roots` read, sorted and without repetition (the columns a
/// trace must have).
pub fn signals_used(spec: &Spec, roots: &[FormulaId]) -> Vec<SignalId> {
    let mut reachable = vec![false; spec.formulas.len()];
    for root in roots {
        if let Some(r) = reachable.get_mut(root.index()) {
            *r = true;
        }
    }
    let mut used = Vec::new();
    for (index, node) in spec.formulas.iter().enumerate().rev() {
        if !reachable.get(index).copied().unwrap_or(false) {
            continue;
        }
        if let crate::hir::Formula::Predicate(p) = &node.kind {
            used.extend(p.expr.terms.iter().map(|&(id, _)| id));
        }
        for child in eval::children(&node.kind) {
            if let Some(r) = reachable.get_mut(child.index()) {
                *r = true;
            }
        }
    }
    used.sort_unstable();
    used.dedup();
    used
}

/// The requirements of `selected` (indices into `spec.requirements`) whose horizon a trace of
/// `len` samples does not exceed, so that they are judged on truncated windows: one
/// [`ShortTrace`] each, for the caller to show beside the verdicts (the CLI's warning,
/// Python's `UserWarning`).
pub fn short_traces(spec: &Spec, selected: &[usize], len: u64) -> Vec<ShortTrace> {
    selected
        .iter()
        .filter_map(|&i| spec.requirements.get(i))
        .filter_map(|req| {
            let horizon = horizon(spec, req.formula);
            (horizon >= len).then(|| ShortTrace {
                name: req.name.clone(),
                at: req.span,
                horizon,
                len: usize::try_from(len).unwrap_or(usize::MAX),
            })
        })
        .collect()
}

/// The largest number of samples after sample 0 that `formula` reads with finite bounds
/// (`end` counts as 0 beyond its lower bound). A trace not longer than this makes some
/// window of the formula truncated at sample 0, which the CLI warns about.
pub fn horizon(spec: &Spec, formula: FormulaId) -> u64 {
    use crate::hir::{Bound, Formula as F};
    let mut h = vec![0u64; spec.formulas.len()];
    let get = |h: &[u64], id: FormulaId| h.get(id.index()).copied().unwrap_or(0);
    for (index, node) in spec.formulas.iter().enumerate() {
        let reach = |i: &crate::hir::Interval| match i.hi {
            Bound::Samples(hi) => u64::from(hi),
            Bound::End => u64::from(i.lo),
        };
        let value = match &node.kind {
            F::True | F::False | F::Predicate(_) => 0,
            F::Not(c) | F::Historically(_, c) | F::Once(_, c) => get(&h, *c),
            F::And(cs) | F::Or(cs) => cs.iter().map(|c| get(&h, *c)).max().unwrap_or(0),
            F::Implies(p, q) | F::Iff(p, q) | F::Since(_, p, q) => get(&h, *p).max(get(&h, *q)),
            F::Always(i, c) | F::Eventually(i, c) => reach(i) + get(&h, *c),
            F::Until(i, p, q) | F::Release(i, p, q) => reach(i) + get(&h, *p).max(get(&h, *q)),
        };
        if let Some(slot) = h.get_mut(index) {
            *slot = value;
        }
    }
    get(&h, formula)
}

fn single<D>(mut values: Vec<Vec<D>>) -> Result<Vec<D>, MonitorError> {
    values.pop().ok_or_else(|| {
        UnknownFormula {
            id: u32::MAX,
            count: 0,
        }
        .into()
    })
}
