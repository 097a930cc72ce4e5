//! The problem of one step: the measurement's lifted state and forecast, the history and a
//! program with its pseudo-signals → a [`StepProblem`] (the MILP with the input columns, the
//! predicted signals as affine expressions, the encoded spec, the rate limits; the cost comes
//! later), which [`crate::mpc::step::solve_plan`] turns into a
//! [`StepSolution`](crate::mpc::step::StepSolution) and `decide.rs` into a
//! [`Decision`](crate::mpc::Decision).
//!
//! The closed loop's step and the open-loop problem share it; [`BuildOptions`] says how they
//! differ (the encoding, whether declared ranges bound the predictions, the formulation).

use nalgebra::DVector;

use crate::hir::{Signal, SignalId};
use crate::ir::Program;
use crate::milp::{
    self, EncodeOptions, Encoding, LinExpr, MilpModel, Origin, SampleValue, VarId, VarKind,
};
use crate::mpc::binding::Measure;
use crate::mpc::decision::Measurement;
use crate::mpc::error::MpcError;
use crate::mpc::predict::{SignalPlan, StepSource, add_input_columns};
use crate::mpc::sparse::{self, Formulation};
use crate::mpc::step::add_rate_limits;

use super::{Mpc, Pseudo};

/// Per predicted binding: its expression at `k` (feedthrough only) and at `k+1 ..= k+Np`.
pub(crate) type PredictedExprs = Vec<(Option<LinExpr>, Vec<LinExpr>)>;

/// The problem of one step: its MILP and the handles to read a solution of it (the input
/// columns, the predicted signals' expressions, the softened program's violation columns).
#[derive(Clone, Debug)]
pub(crate) struct StepProblem {
    pub(super) model: MilpModel,
    /// Per input: columns `u_k .. u_{k+Np-1}`.
    pub(super) u_cols: Vec<Vec<VarId>>,
    /// Per predicted binding: the expression at `k` (feedthrough only) and at `k+1 ..= k+Np`.
    pub(super) signals: PredictedExprs,
    /// The violation columns (up to `k`, after `k`) of the softened program.
    pub(super) slack: Option<(VarId, VarId)>,
    /// What the encoder added (the robustness column, sizes).
    pub(super) encoded: milp::Encoded,
}

/// How [`Mpc::build_with`] builds a step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct BuildOptions {
    /// Boolean (the controller's) or robust (the open-loop robustness objective).
    pub encoding: Encoding,
    /// Whether the declared range of a predicted signal is a constraint on its predictions.
    pub bound_predictions: bool,
    /// Dense expressions in the inputs, or state columns with dynamics rows.
    pub formulation: Formulation,
    /// Whether a plan that reaches the run's end decides the input at the end sample too
    /// (an open-loop plan over the whole run) rather than leaving it beyond the horizon.
    pub input_at_end: bool,
}

impl Default for BuildOptions {
    /// The controller's step: boolean encoding, predictions bounded only through the inputs.
    fn default() -> Self {
        BuildOptions {
            encoding: Encoding::Boolean,
            bound_predictions: false,
            formulation: Formulation::Dense,
            input_at_end: false,
        }
    }
}

impl Mpc {
    /// Adds the columns `u_k .. u_{k+Np-1}` of every spec input to `model` (one list per
    /// input, declaration order), and `u_{k+Np}` when `input_at_end` and `k + Np` is the run's
    /// last sample.
    pub(crate) fn add_plan_columns(
        &self,
        model: &mut MilpModel,
        k: u32,
        input_at_end: bool,
    ) -> Vec<Vec<VarId>> {
        let np = self.dense.horizon();
        // The input at the run's last sample moves nothing, but the spec reads it there: it
        // is decided like the others (stlpy's `u` has a column at every sample too) rather
        // than left beyond the horizon, where the encoder would take it as satisfying
        // anything while the trajectory holds the last applied value.
        let columns = np
            + usize::from(
                input_at_end
                    && self
                        .end
                        .is_some_and(|end| u64::from(k) + np as u64 == u64::from(end)),
            );
        self.binding
            .inputs
            .iter()
            .map(|b| {
                let input = self.spec.signal(b.signal);
                add_input_columns(
                    model,
                    &input.name,
                    b.signal,
                    k,
                    columns,
                    b.bounds,
                    input.span,
                )
            })
            .collect()
    }

    /// Builds the model of step `k` for `program` (with `pseudo`): input columns, predicted
    /// signals, the encoded spec.
    pub(super) fn build(
        &self,
        k: u32,
        z0: &DVector<f64>,
        m: &Measurement,
        program: &Program,
        pseudo: Pseudo,
    ) -> Result<StepProblem, MpcError> {
        self.build_with(k, z0, m, program, pseudo, &BuildOptions::default())
    }

    /// The plan of every bound signal for the encoder (`signals` slots, by [`SignalId`]): the
    /// inputs as their columns `u_cols`, the disturbances as `forecast`, the predicted signals
    /// as `predicted` (per predicted binding: the current sample's expression when it feeds
    /// through, then the prediction), each after its history. The step model
    /// ([`Mpc::build_with`]) and the start heuristic's input-only source share it.
    pub(crate) fn signal_plans(
        &self,
        signals: usize,
        u_cols: &[Vec<VarId>],
        forecast: &[Vec<f64>],
        predicted: &[(Option<LinExpr>, Vec<LinExpr>)],
    ) -> Vec<Option<SignalPlan>> {
        let mut plans: Vec<Option<SignalPlan>> = vec![None; signals];
        let mut set = |s: SignalId, p: SignalPlan| {
            if let Some(slot) = plans.get_mut(s.index()) {
                *slot = Some(p);
            }
        };
        for ((b, history), columns) in self
            .binding
            .inputs
            .iter()
            .zip(&self.history.applied)
            .zip(u_cols)
        {
            set(
                b.signal,
                SignalPlan::Decision {
                    history: history.clone(),
                    columns: columns.clone(),
                },
            );
        }
        for (d, history) in self
            .binding
            .disturbances
            .iter()
            .zip(&self.history.disturbances)
        {
            set(
                d.signal,
                SignalPlan::Forecast {
                    history: history.clone(),
                    forecast: forecast.get(d.model).cloned().unwrap_or_default(),
                },
            );
        }
        for ((b, history), (current, exprs)) in self
            .binding
            .predicted
            .iter()
            .zip(&self.history.measured)
            .zip(predicted)
        {
            set(
                b.signal,
                SignalPlan::Predicted {
                    history: history.clone(),
                    current: current.clone(),
                    predicted: exprs.clone(),
                },
            );
        }
        plans
    }

    /// [`Mpc::build`] with the encoding and the bounds on predictions of `opts`.
    pub(super) fn build_with(
        &self,
        k: u32,
        z0: &DVector<f64>,
        m: &Measurement,
        program: &Program,
        pseudo: Pseudo,
        opts: &BuildOptions,
    ) -> Result<StepProblem, MpcError> {
        let mut model = MilpModel::new();
        let u_cols = self.add_plan_columns(&mut model, k, opts.input_at_end);
        add_rate_limits(&mut model, &self.cost, &u_cols, &self.previous_inputs(k), k);
        let signals = self.predicted_signals(&mut model, k, z0, m, &u_cols, opts);
        let mut plans = self.signal_plans(program.signals.len(), &u_cols, &m.forecast, &signals);
        let slack = self.plan_pseudo_signals(&mut model, &mut plans, pseudo);
        let source = StepSource { k, plans };
        let encode = EncodeOptions {
            // Open-ended: every requirement is enforced at the current sample and at the
            // earlier ones whose window is still open (the receding-horizon reading,
            // docs/model.md); with an end, at sample 0 over the whole run.
            root_sample: if self.end.is_some() { 0 } else { k },
            carry_pending: self.end.is_none(),
            encoding: opts.encoding,
            ..EncodeOptions::default()
        };
        let encoded = milp::encode(program, &source, &mut model, &encode)
            .map_err(|source| MpcError::Encode { step: k, source })?;
        Ok(StepProblem {
            model,
            u_cols,
            signals,
            slack,
            encoded,
        })
    }

    /// The predicted signals of step `k` over the input columns `u_cols`: the dense
    /// prediction, or state columns with dynamics rows in `model` (sparse); with their
    /// declared ranges as constraints where `opts` says so.
    fn predicted_signals(
        &self,
        model: &mut MilpModel,
        k: u32,
        z0: &DVector<f64>,
        m: &Measurement,
        u_cols: &[Vec<VarId>],
        opts: &BuildOptions,
    ) -> PredictedExprs {
        let (predicted, bounded) = match opts.formulation {
            Formulation::Dense => (
                self.dense.expressions(z0, u_cols, &m.forecast),
                vec![false; self.binding.predicted.len()],
            ),
            Formulation::Sparse => {
                let inputs: Vec<(usize, (f64, f64))> = self
                    .binding
                    .inputs
                    .iter()
                    .map(|b| (b.model, b.bounds))
                    .collect();
                let p = sparse::expressions(
                    model,
                    &self.spec,
                    self.model.linear(),
                    &self.binding.predicted,
                    &inputs,
                    z0,
                    u_cols,
                    &m.forecast,
                    k,
                    self.dense.horizon(),
                );
                (p.exprs, p.bounded)
            }
        };
        let mut signals = Vec::with_capacity(predicted.len());
        for ((b, mut exprs), bounded) in self.binding.predicted.iter().zip(predicted).zip(bounded) {
            let mut current = matches!(b.measure, Measure::Feedthrough)
                .then(|| self.dense.current(b.index, z0, u_cols));
            if opts.bound_predictions && !bounded {
                bound_prediction(
                    model,
                    self.spec.signal(b.signal),
                    b.signal,
                    k,
                    &mut current,
                    &mut exprs,
                );
            }
            signals.push((current, exprs));
        }
        signals
    }

    /// The plans of the pseudo-signals `pseudo` in `plans`: the margin's tightening, and the
    /// softened program's violation columns (added to `model`, returned: up to `k`, after).
    fn plan_pseudo_signals(
        &self,
        model: &mut MilpModel,
        plans: &mut [Option<SignalPlan>],
        pseudo: Pseudo,
    ) -> Option<(VarId, VarId)> {
        let mut set = |s: SignalId, p: SignalPlan| {
            if let Some(slot) = plans.get_mut(s.index()) {
                *slot = Some(p);
            }
        };
        if let Some(s) = pseudo.margin {
            set(
                s,
                SignalPlan::Tightening {
                    constant: self.settings.margin,
                    per_step: self.settings.margin_growth,
                    cap: self.horizon_samples(),
                    per_depth: self.settings.margin_per_depth.clone(),
                },
            );
        }
        let s = pseudo.slack?;
        // Violations are bounded by the widest declared range of a predicted signal (a
        // predicate on it cannot miss by more); the bound gives the encoder a finite big-M.
        let origin = Origin::span(self.output_span);
        let width = self.slack_width;
        let past = model.add_var("slack.past", VarKind::Continuous, 0.0, width, origin);
        let future = model.add_var("slack.future", VarKind::Continuous, 0.0, width, origin);
        set(
            s,
            SignalPlan::Split {
                past: SampleValue::Affine(LinExpr::term(past, 1.0)),
                future: SampleValue::Affine(LinExpr::term(future, 1.0)),
            },
        );
        Some((past, future))
    }
}

/// Makes the declared range `[lo, hi]` of `signal` a constraint on its predictions (stlpy's
/// state bounds): each prediction `e` at sample `k + i` becomes a column `<name>_<k+i>` in
/// `[lo, hi]` with the row `<name>_<k+i>.def: col - e = 0`, and the encoder reads the column.
/// Its big-M constants then come from the declared range instead of the input ranges
/// propagated through the prediction (which grow with the depth: `i^2 / 2 * u_max` for a
/// double integrator's position). A signal without a range is left as it is.
pub(crate) fn bound_prediction(
    model: &mut MilpModel,
    signal: &Signal,
    id: SignalId,
    k: u32,
    current: &mut Option<LinExpr>,
    predicted: &mut [LinExpr],
) {
    let Some(range) = signal.range else {
        return;
    };
    let mut bound = |e: &mut LinExpr, sample: u32| {
        let origin = Origin {
            span: signal.span,
            sample: Some(sample),
            ..Origin::default()
        };
        let name = format!("{}_{sample}", signal.name);
        let col = model.add_signal_var(&name, (id, sample), range.lo, range.hi, origin);
        let mut def = LinExpr::term(col, 1.0);
        def.add_scaled(e, -1.0);
        model.add_row(format!("{name}.def"), 0.0, def, 0.0, origin);
        *e = LinExpr::term(col, 1.0);
    };
    if let Some(e) = current.as_mut() {
        bound(e, k);
    }
    for (e, sample) in predicted.iter_mut().zip(k + 1..) {
        bound(e, sample);
    }
}
