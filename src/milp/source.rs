//! Trajectory sources: where the encoder gets signal values from.
//!
//! Input: a signal and an absolute sample. Output: a [`SampleValue`], a known number (measured
//! history, a forecast), an affine expression in MILP columns (a decision or a prediction), or
//! "beyond the horizon". The encoder does not know where signals come from; this module has the
//! [`TrajectorySource`] trait, the [`History`] of known samples and the [`FreeColumns`] source
//! (one free column per signal sample). The dense linear predictor is
//! [`crate::mpc::DensePredictor`].

use crate::hir::{Role, SignalId};
use crate::ir::Program;

use super::model::{LinExpr, MilpModel, Origin, VarId};

/// The value of a signal at one absolute sample.
#[derive(Clone, Debug, PartialEq)]
pub enum SampleValue {
    /// A known number: folded at compile time (no row, no binary).
    Known(f64),
    /// An affine expression in the model's columns.
    Affine(LinExpr),
    /// After the prediction horizon (but not after `end`): handled by the
    /// [`crate::milp::BeyondHorizon`] policy.
    BeyondHorizon,
    /// The source has no value (for example a gap in the history): an encoding error if the
    /// spec needs it.
    Missing,
}

/// Answers, for a signal at an absolute sample, what the encoder should use.
pub trait TrajectorySource {
    /// The value of `signal` at absolute sample `k`.
    fn sample(&self, signal: SignalId, k: u32) -> SampleValue;

    /// A sample after which every predicate is [`SampleValue::BeyondHorizon`] (some term of
    /// each is), if there is one. Then a subformula that reads only later samples has the
    /// same value at each of them, and the encoder builds it once for a whole window instead
    /// of once per sample: an open-ended `always[0 s, 10 h]` at a 60 s period is 600 samples,
    /// of which a horizon of 10 predicts 10. `None` (the default): no such sample.
    fn last_known(&self) -> Option<u32> {
        None
    }
}

/// Known samples of signals from sample 0 on (the measured past of a receding-horizon run, or
/// a whole trace for tests).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct History {
    /// Per signal (indexed by [`SignalId`]): values for samples `0..len`.
    values: Vec<Vec<f64>>,
}

impl History {
    /// An empty history.
    pub fn new() -> Self {
        History::default()
    }

    /// Sets the known values of `signal` for samples `0..values.len()`.
    pub fn set(&mut self, signal: SignalId, values: Vec<f64>) {
        if self.values.len() <= signal.index() {
            self.values.resize(signal.index() + 1, Vec::new());
        }
        if let Some(slot) = self.values.get_mut(signal.index()) {
            *slot = values;
        }
    }

    /// Appends one known value of `signal` (the next sample).
    pub fn push(&mut self, signal: SignalId, value: f64) {
        if self.values.len() <= signal.index() {
            self.values.resize(signal.index() + 1, Vec::new());
        }
        if let Some(slot) = self.values.get_mut(signal.index()) {
            slot.push(value);
        }
    }

    /// The known value of `signal` at sample `k`, if any.
    pub fn get(&self, signal: SignalId, k: u32) -> Option<f64> {
        self.values
            .get(signal.index())
            .and_then(|v| v.get(k as usize))
            .copied()
    }

    /// Number of known samples of `signal`.
    pub fn len(&self, signal: SignalId) -> usize {
        self.values.get(signal.index()).map_or(0, Vec::len)
    }

    /// Whether no sample of any signal is known.
    pub fn is_empty(&self) -> bool {
        self.values.iter().all(Vec::is_empty)
    }
}

/// The keyword that declares a signal of this role, for help texts.
pub(crate) fn role_keyword(role: Role) -> &'static str {
    match role {
        Role::Input => "input",
        Role::Output => "output",
        Role::State => "state",
        Role::Disturbance => "disturbance",
    }
}

/// One free column `<signal>_<k>` per used signal and sample `first ..= last`, bounded by the
/// declared range (unbounded without one); known history before `first`; beyond the horizon
/// after `last`. This is open-loop synthesis of the signals themselves (`stlc compile`).
#[derive(Clone, Debug)]
pub struct FreeColumns {
    first: u32,
    last: u32,
    /// Per signal (indexed by [`SignalId`]): the columns for `first ..= last`, if used.
    columns: Vec<Option<Vec<VarId>>>,
    history: History,
}

impl FreeColumns {
    /// Adds the columns to `model`, signal by signal in declaration order, for every signal a
    /// predicate of `program` uses.
    pub fn new(
        model: &mut MilpModel,
        program: &Program,
        first: u32,
        last: u32,
        history: History,
    ) -> Self {
        let mut columns = vec![None; program.signals.len()];
        for id in program.used_signals() {
            let Some(signal) = program.signal(id) else {
                continue;
            };
            let (lo, hi) = signal
                .range
                .map_or((f64::NEG_INFINITY, f64::INFINITY), |r| (r.lo, r.hi));
            let vars: Vec<VarId> = (first..=last)
                .map(|k| {
                    model.add_signal_var(
                        format!("{}_{k}", signal.name),
                        (id, k),
                        lo,
                        hi,
                        Origin {
                            span: signal.span,
                            sample: Some(k),
                            ..Origin::default()
                        },
                    )
                })
                .collect();
            if let Some(slot) = columns.get_mut(id.index()) {
                *slot = Some(vars);
            }
        }
        FreeColumns {
            first,
            last,
            columns,
            history,
        }
    }

    /// The column of `signal` at absolute sample `k`, if it has one.
    pub fn column(&self, signal: SignalId, k: u32) -> Option<VarId> {
        let offset = k.checked_sub(self.first)?;
        self.columns
            .get(signal.index())?
            .as_ref()?
            .get(offset as usize)
            .copied()
    }
}

impl TrajectorySource for FreeColumns {
    fn sample(&self, signal: SignalId, k: u32) -> SampleValue {
        if k < self.first {
            return self
                .history
                .get(signal, k)
                .map_or(SampleValue::Missing, SampleValue::Known);
        }
        if k > self.last {
            return SampleValue::BeyondHorizon;
        }
        self.column(signal, k).map_or(SampleValue::Missing, |v| {
            SampleValue::Affine(LinExpr::term(v, 1.0))
        })
    }

    fn last_known(&self) -> Option<u32> {
        Some(self.last)
    }
}

/// Every sample known: a whole trace as a source (for tests and for checking a solution).
impl TrajectorySource for History {
    fn sample(&self, signal: SignalId, k: u32) -> SampleValue {
        self.get(signal, k)
            .map_or(SampleValue::Missing, SampleValue::Known)
    }
}
