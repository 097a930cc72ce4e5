//! The controller: a checked [`Spec`] + a [`PredictionModel`] + [`MpcSettings`] → [`Mpc`]
//! (compiled once), then one [`Mpc::plan`] per sample: a [`Measurement`] → a [`Decision`].
//!
//! What is compiled once: the IR of the spec (with the margin and softening pseudo-signals
//! woven into its output predicates), the binding of signals, and the dense prediction
//! matrices. What a step builds: the lifted state, the input columns, the predicted signals as
//! affine expressions, the encoded spec over them, the cost rows. What `Mpc` keeps between
//! steps: the applied inputs, the measured signals and the realised disturbances (the
//! history the spec's past and the current sample are judged on), and the warm tangent points.

use std::time::Instant;

use nalgebra::DVector;

use crate::hir::{self, Bound, Formula, FormulaId, SignalId, Spec};
use crate::ir::{self, NodeKind, Program, SignalKind};
use crate::milp::{
    self, EncodeOptions, LinExpr, MilpModel, Origin, SampleValue, SolveOptions, VarId, VarKind,
};

use super::binding::{Binding, Measure, bind};
use super::decision::{
    Decision, Infeasibility, Measurement, PredictedSignal, SolveStats, StepStatus,
};
use super::error::MpcError;
use super::model::PredictionModel;
use super::predict::{DensePredictor, SignalPlan, StepSource, add_input_columns};
use super::settings::Deadline;
use super::settings::{InfeasibilityPolicy, MpcSettings};
use super::step::{
    Budget, CostSpec, Decided, Plan, PlanOutcome, PlanSettings, WarmPoints, add_cost,
    add_rate_limits, branch_and_bound, solve_plan,
};
use super::warning::{ShortHorizon, short_horizons};
use crate::monitor::{self, MonitorOptions, Online};

mod fallback;
mod open_loop;
mod past;
mod repair;
mod soften;

use super::sparse::{self, Formulation};

pub(crate) use open_loop::BuildOptions;
pub use open_loop::{OpenLoop, OpenLoopObjective, OpenLoopPlan};

/// Relative tolerance for "a whole number of periods" (`end / h`, model period vs spec's).
const PERIOD_MULTIPLE_TOL: f64 = 1e-9;

/// Longest prediction horizon, in samples. The dense predictor holds one row per predicted
/// signal and sample with one coefficient per input and sample (`Np^2` per signal and
/// input: 32 MB at 2000), and every step's MILP grows with `Np`; a horizon of 10^6 would
/// exhaust memory before the first step instead of failing with a message.
pub const MAX_HORIZON: usize = 2000;

/// Most samples of a run with an end (`end_s / period`): a controller's history grows by a
/// value per signal and sample, and a step takes about a millisecond, so 10^6 samples is
/// over ten days at a one-second period and about a quarter of an hour of planning. A
/// longer run is open-ended (no `end_s`).
pub const MAX_END_SAMPLES: u32 = 1_000_000;

/// An applied input within this distance (input unit) of a non-strict threshold of an
/// input-only predicate is moved onto the threshold. HiGHS returns values up to its primal
/// feasibility tolerance (1e-7) outside a row; `u = 21.2 - 1e-13` would make `u >= 21.2` false
/// in the measured history, and the spec unsatisfiable for the rest of the run.
const INPUT_SNAP_TOL: f64 = 1e-6;

/// After softening, the second phase may exceed the smallest largest violation by this much
/// (output unit): HiGHS' feasibility tolerance is 1e-7 and the two phases are separate solves.
const SOFTEN_SLACK_TOL: f64 = 1e-6;

/// The last sample of an open-ended run as the IR sees it: windows are never truncated, and
/// sums of samples and offsets cannot overflow.
const OPEN_END: u32 = u32::MAX / 4;

/// Per predicted binding: its expression at `k` (feedthrough only) and at `k+1 ..= k+Np`.
pub(crate) type PredictedExprs = Vec<(Option<LinExpr>, Vec<LinExpr>)>;

/// A solved plan with the handles to read it: input columns and predicted expressions.
type PlanView<'p> = (
    &'p Plan,
    &'p [Vec<VarId>],
    &'p [(Option<LinExpr>, Vec<LinExpr>)],
);

/// The pseudo-signals of one program.
#[derive(Clone, Copy, Debug)]
struct Pseudo {
    /// `-(margin + margin_growth * depth)` on predicted samples, `0` on measured ones.
    margin: Option<SignalId>,
    /// `+v`: the violation column (softened program only).
    slack: Option<SignalId>,
}

/// A receding-horizon controller: the compiled spec, the model, the settings and the history
/// of the run so far. Owns all its data (it can be cloned, sent to threads, and wrapped by a
/// foreign-language layer).
///
/// ```no_run
/// # fn main() -> Result<(), Box<dyn std::error::Error>> {
/// # let spec: stlc::hir::Spec = todo!();
/// # let model: stlc::LinearModel = todo!();
/// use stlc::{Measurement, Mpc, MpcSettings};
/// let mut mpc = Mpc::new(&spec, model, MpcSettings::default())?;
/// let decision = mpc.plan(0, &Measurement::constant(vec![15.0; 6], &[10.0], 10))?;
/// let u = decision.inputs();
/// # Ok(()) }
/// ```
#[derive(Clone, Debug)]
pub struct Mpc {
    spec: Spec,
    program: Program,
    soft_program: Program,
    pseudo: Pseudo,
    soft_pseudo: Pseudo,
    binding: Binding,
    model: PredictionModel,
    dense: DensePredictor,
    settings: MpcSettings,
    cost: CostSpec,
    /// The last sample (`end / h`), `None` when open-ended.
    end: Option<u32>,
    /// The largest violation a softened problem may need (see [`Mpc::slack_width`]).
    slack_width: f64,
    output_span: crate::span::Span,
    history: History,
    warm: WarmPoints,
    /// Per requirement: whether it reads only inputs (judged exactly on a fallback).
    input_only: Vec<bool>,
    /// The non-strict predicates over several inputs alone, met exactly by every plan.
    input_rows: Vec<repair::InputRow>,
    /// The last decision's planned inputs and its sample (the shifted-plan fallback).
    last_plan: Option<(u32, Vec<Vec<f64>>)>,
    /// What is left of the current step's deadline.
    budget: Budget,
    /// The hosted monitor of [`MpcSettings::monitor`], and the samples pushed to it.
    online: Option<(Online, u32)>,
    /// What the controller cannot promise for this spec and these settings.
    warnings: Vec<ShortHorizon>,
}

/// What happened at the samples before the next one.
#[derive(Clone, Debug, Default)]
struct History {
    /// The next sample `plan` expects.
    next: u32,
    /// Per spec input: applied values at samples `0..next` (one short while a sample with
    /// no plan waits for [`Mpc::set_applied`]).
    applied: Vec<Vec<f64>>,
    /// Per predicted binding: measured values at samples `0..next`.
    measured: Vec<Vec<f64>>,
    /// Per spec disturbance: realised (first forecast) values at samples `0..next`.
    disturbances: Vec<Vec<f64>>,
    /// The last measured state, for outputs with feedthrough (their value needs the input).
    last_state: Option<DVector<f64>>,
    /// The measured states of the last samples, oldest first, as many as a delay-embedded
    /// predictor reads (none for any other model; `past.rs`).
    past_states: Vec<Vec<f64>>,
}

/// Whether formula `f` of `spec` reads up to the run's `end` anywhere.
pub(crate) fn mentions_end(spec: &Spec, f: FormulaId) -> bool {
    let Some(node) = spec.formulas.get(f.index()) else {
        return false;
    };
    let end = |iv: &hir::Interval| iv.hi == Bound::End;
    match &node.kind {
        Formula::True | Formula::False | Formula::Predicate(_) => false,
        Formula::Not(a) => mentions_end(spec, *a),
        Formula::And(fs) | Formula::Or(fs) => fs.iter().any(|&g| mentions_end(spec, g)),
        Formula::Implies(a, b) | Formula::Iff(a, b) => {
            mentions_end(spec, *a) || mentions_end(spec, *b)
        }
        Formula::Always(iv, a)
        | Formula::Eventually(iv, a)
        | Formula::Historically(iv, a)
        | Formula::Once(iv, a) => end(iv) || mentions_end(spec, *a),
        Formula::Until(iv, a, b) | Formula::Release(iv, a, b) | Formula::Since(iv, a, b) => {
            end(iv) || mentions_end(spec, *a) || mentions_end(spec, *b)
        }
    }
}

fn check_settings(s: &MpcSettings) -> Result<(), MpcError> {
    let bad = |key: &'static str, reason: &'static str| Err(MpcError::Setting { key, reason });
    if s.horizon == 0 {
        return bad("mpc.horizon", "must be at least 1");
    }
    if s.horizon > MAX_HORIZON {
        return Err(MpcError::TooLarge {
            key: "mpc.horizon",
            given: s.horizon as u64,
            max: MAX_HORIZON as u64,
            what: "samples",
            constant: "MAX_HORIZON",
            hint: "a horizon covers what the controller must foresee, not the whole run",
        });
    }
    if s.end_s.is_some_and(|e| !(e.is_finite() && e > 0.0)) {
        return bad("mpc.end_s", "must be a positive number of seconds");
    }
    let weights_ok = s
        .cost
        .outputs
        .iter()
        .all(|c| c.weight.is_finite() && c.weight >= 0.0 && c.reference.is_finite())
        && s.cost
            .inputs
            .iter()
            .all(|c| c.weight.is_finite() && c.weight >= 0.0);
    if !weights_ok {
        return bad(
            "mpc.q / mpc.r",
            "weights must be finite and non-negative, references finite",
        );
    }
    let tol = s.cost.exact_tolerance.0;
    if !(tol.is_finite() && tol > 0.0) {
        return bad("mpc.exact_tolerance", "must be positive");
    }
    if !(s.margin.is_finite() && s.margin >= 0.0) {
        return bad("mpc.margin", "must be finite and non-negative");
    }
    if !(s.margin_growth.is_finite() && s.margin_growth >= 0.0) {
        return bad("mpc.margin_growth", "must be finite and non-negative");
    }
    if s.margin_per_depth
        .iter()
        .any(|m| !(m.is_finite() && *m >= 0.0))
    {
        return bad("mpc.margin_per_depth", "must be finite and non-negative");
    }
    if s.input_limits
        .iter()
        .any(|l| !(l.lo.is_finite() && l.hi.is_finite() && l.lo <= l.hi))
    {
        return bad("mpc.u_min / mpc.u_max", "need finite bounds with lo <= hi");
    }
    if s.cost
        .rates
        .iter()
        .any(|c| !(c.weight.is_finite() && c.weight >= 0.0))
    {
        return bad("mpc.rates", "rate weights must be finite and non-negative");
    }
    if s.rate_limits
        .iter()
        .any(|l| !(l.max.is_finite() && l.max > 0.0))
    {
        return bad(
            "mpc.rate_limits",
            "a rate limit must be a positive finite move per sample",
        );
    }
    let sv = &s.solver;
    if !(sv.time_limit_s.is_finite() && sv.time_limit_s > 0.0) {
        return bad("solver.time_limit_s", "must be positive");
    }
    if !(sv.mip_gap.is_finite() && sv.mip_gap >= 0.0) {
        return bad("solver.mip_gap", "must be finite and non-negative");
    }
    if let Some(Deadline::Seconds(t)) = s.deadline
        && !(t.is_finite() && t > 0.0)
    {
        return bad("mpc.deadline", "must be a positive number of seconds");
    }
    if s.safe_input
        .as_ref()
        .is_some_and(|u| u.iter().any(|v| !v.is_finite()))
    {
        return bad("mpc.safe_input", "must be finite");
    }
    Ok(())
}

impl Mpc {
    /// Compiles a controller: checks the settings, binds the spec's signals to the model by
    /// name and unit, lowers the spec, precomputes the prediction.
    pub fn new(
        spec: &Spec,
        model: impl Into<PredictionModel>,
        settings: MpcSettings,
    ) -> Result<Self, MpcError> {
        let model = model.into();
        check_settings(&settings)?;
        let period = spec.period_s;
        let model_period = model.linear().period_s();
        if (model_period - period).abs() > PERIOD_MULTIPLE_TOL * period.abs().max(1.0) {
            return Err(MpcError::PeriodMismatch {
                spec_s: period,
                model_s: model_period,
            });
        }
        let end = match settings.end_s {
            Some(end_s) => {
                let ratio = end_s / period;
                if (ratio - ratio.round()).abs() > PERIOD_MULTIPLE_TOL * ratio.max(1.0)
                    || ratio < 1.0
                {
                    return Err(MpcError::EndNotMultiple {
                        end_s,
                        period_s: period,
                    });
                }
                if ratio > f64::from(MAX_END_SAMPLES) {
                    return Err(MpcError::TooLarge {
                        key: "mpc.end_s",
                        given: ratio.min(u64::MAX as f64) as u64,
                        max: u64::from(MAX_END_SAMPLES),
                        what: "samples",
                        constant: "MAX_END_SAMPLES",
                        hint: "shorten the run, lengthen the period, or run open-ended \
                               (no end, specs without `end`)",
                    });
                }
                Some(ratio.round() as u32)
            }
            None => {
                if let Some(r) = spec
                    .requirements
                    .iter()
                    .find(|r| mentions_end(spec, r.formula))
                {
                    return Err(MpcError::EndRequired {
                        requirement: r.name.clone(),
                        at: r.span,
                    });
                }
                None
            }
        };
        let mut binding = bind(spec, &model, &settings)?;
        if let Some(u) = &settings.safe_input
            && (u.len() != binding.inputs.len()
                || u.iter()
                    .zip(&binding.inputs)
                    .any(|(v, b)| *v < b.bounds.0 || *v > b.bounds.1))
        {
            return Err(MpcError::Setting {
                key: "mpc.safe_input",
                reason: "needs one value per spec input, inside its bounds",
            });
        }
        let cost = CostSpec::new(spec, &binding, &settings)?;
        let program = ir::lower(
            spec,
            &ir::LowerOptions {
                end: end.unwrap_or(OPEN_END),
            },
        )
        .map_err(|source| MpcError::Lower { source })?;
        for input in &mut binding.inputs {
            input.thresholds = input_thresholds(&program, input.signal);
        }
        let input_rows = repair::input_rows(&program, &binding.inputs);
        let template = binding
            .predicted
            .iter()
            .find(|p| p.is_output)
            .or(binding.predicted.first())
            .map(|p| spec.signal(p.signal).clone())
            .or_else(|| {
                binding
                    .inputs
                    .first()
                    .map(|i| spec.signal(i.signal).clone())
            })
            .ok_or(MpcError::NoInput)?;
        let output_span = template.span;
        let mut hard = program.clone();
        let margin = (settings.margin > 0.0
            || settings.margin_growth > 0.0
            || settings.margin_per_depth.iter().any(|&m| m > 0.0))
        .then(|| hard.add_pseudo_signal(SignalKind::Margin, -1.0, &template));
        let mut soft = hard.clone();
        let slack = Some(soft.add_pseudo_signal(SignalKind::Slack, 1.0, &template));
        let dense = DensePredictor::new(
            model.linear(),
            &binding.input_columns(),
            &binding.rows(),
            settings.horizon,
        );
        let slack_width = binding
            .predicted
            .iter()
            .filter_map(|p| spec.signal(p.signal).range)
            .map(|r| r.hi - r.lo)
            .reduce(f64::max)
            .map_or(f64::INFINITY, |w| {
                w + super::predict::tightening(
                    settings.margin,
                    settings.margin_growth,
                    u32::try_from(settings.horizon).unwrap_or(u32::MAX),
                ) + settings
                    .margin_per_depth
                    .iter()
                    .copied()
                    .fold(0.0, f64::max)
            });
        let history = History {
            next: 0,
            applied: vec![Vec::new(); binding.inputs.len()],
            measured: vec![Vec::new(); binding.predicted.len()],
            disturbances: vec![Vec::new(); binding.disturbances.len()],
            last_state: None,
            past_states: Vec::new(),
        };
        let online = if settings.monitor {
            let online = Online::all(spec, &MonitorOptions::default())
                .map_err(|source| MpcError::Monitor { source })?;
            Some((online, 0))
        } else {
            None
        };
        let warnings = short_horizons(spec, settings.horizon);
        Ok(Mpc {
            spec: spec.clone(),
            program: hard,
            soft_program: soft,
            pseudo: Pseudo {
                margin,
                slack: None,
            },
            soft_pseudo: Pseudo { margin, slack },
            binding,
            model,
            dense,
            settings,
            cost,
            end,
            slack_width,
            output_span,
            history,
            warm: WarmPoints::default(),
            input_only: fallback::input_only(spec),
            input_rows,
            last_plan: None,
            budget: Budget::default(),
            online,
            warnings,
        })
    }

    /// What the controller cannot promise for this spec and these settings: each requirement
    /// that looks further ahead than the prediction horizon (its samples past the horizon
    /// count as met). Empty when the horizon covers every requirement's window.
    pub fn warnings(&self) -> &[ShortHorizon] {
        &self.warnings
    }

    /// The checked spec.
    pub fn spec(&self) -> &Spec {
        &self.spec
    }

    /// The settings.
    pub fn settings(&self) -> &MpcSettings {
        &self.settings
    }

    /// The model.
    pub fn model(&self) -> &PredictionModel {
        &self.model
    }

    /// The last sample `end / h`, `None` for an open-ended controller.
    pub fn end_sample(&self) -> Option<u32> {
        self.end
    }

    /// The next sample [`Mpc::plan`] expects.
    pub fn next_sample(&self) -> u32 {
        self.history.next
    }

    /// The spec's inputs, in the order of [`Decision::inputs`].
    pub fn input_names(&self) -> Vec<String> {
        self.binding
            .inputs
            .iter()
            .map(|i| self.spec.signal(i.signal).name.clone())
            .collect()
    }

    /// The model's disturbances, in the order of [`Measurement::forecast`].
    pub fn disturbance_names(&self) -> Vec<String> {
        self.model
            .linear()
            .signals()
            .disturbances
            .iter()
            .map(|q| q.name.clone())
            .collect()
    }

    /// Forgets the run: the next sample is 0 again.
    pub fn reset(&mut self) {
        self.history = History {
            next: 0,
            applied: vec![Vec::new(); self.binding.inputs.len()],
            measured: vec![Vec::new(); self.binding.predicted.len()],
            disturbances: vec![Vec::new(); self.binding.disturbances.len()],
            last_state: None,
            past_states: Vec::new(),
        };
        self.warm = WarmPoints::default();
        self.last_plan = None;
        if let Some((online, pushed)) = &mut self.online {
            // Closing the trace restarts the monitor; its pending verdicts belong to the run
            // being forgotten.
            if *pushed > 0 {
                let _ = online.finish();
            }
            *pushed = 0;
        }
    }

    /// The requirements of [`Decision::verdicts`], by position (`Decided::requirement`):
    /// empty without [`MpcSettings::monitor`].
    pub fn monitored_requirements(&self) -> &[String] {
        self.online.as_ref().map_or(&[], |(o, _)| o.requirements())
    }

    /// Pushes to the hosted monitor every sample that is complete (its applied input known)
    /// and not pushed yet; returns the verdicts decided.
    fn push_completed(&mut self) -> Result<Vec<monitor::Decided>, MpcError> {
        let mut decided = Vec::new();
        let Some((online, pushed)) = &mut self.online else {
            return Ok(decided);
        };
        let h = &self.history;
        let complete = h
            .applied
            .iter()
            .map(Vec::len)
            .min()
            .unwrap_or(h.next as usize);
        let complete = complete.min(h.next as usize);
        while (*pushed as usize) < complete {
            let k = *pushed as usize;
            let value = |id: SignalId| {
                let input = self.binding.inputs.iter().zip(&h.applied);
                let predicted = self.binding.predicted.iter().map(|b| b.signal);
                let disturbances = self.binding.disturbances.iter().map(|d| d.signal);
                input
                    .map(|(b, a)| (b.signal, a))
                    .chain(predicted.zip(&h.measured))
                    .chain(disturbances.zip(&h.disturbances))
                    .find(|(s, _)| *s == id)
                    .and_then(|(_, values)| values.get(k).copied())
            };
            online
                .push_by(value, &mut decided)
                .map_err(|source| MpcError::Monitor { source })?;
            *pushed += 1;
        }
        Ok(decided)
    }

    /// Ends the hosted monitor's trace (see [`MpcSettings::monitor`]): pushes the last
    /// complete sample and returns every verdict not decided yet, with the offline monitor's
    /// end-of-trace semantics. The next sample starts a new trace. Empty without the setting
    /// or before any sample.
    pub fn finish_monitor(&mut self) -> Result<Vec<monitor::Decided>, MpcError> {
        let mut decided = self.push_completed()?;
        if let Some((online, pushed)) = &mut self.online
            && *pushed > 0
        {
            decided.extend(
                online
                    .finish()
                    .map_err(|source| MpcError::Monitor { source })?,
            );
            *pushed = 0;
        }
        Ok(decided)
    }

    /// Takes the run's last measurement, at sample `k`, and ends the run. `k` is the sample
    /// after the last planned one: `end / h` for a run with an end, which [`Mpc::plan`]
    /// refuses as past the end, so that without this call the hosted monitor never sees the
    /// last sample the spec judges. The sample's input is what the last plan planned for it
    /// with an end (the closed loop records the same), the last applied input held without
    /// one. The hosted monitor then closes its trace as [`Mpc::finish_monitor`] does, and the
    /// returned verdicts are every one not decided yet; the controller starts a new run, as
    /// after [`Mpc::reset`]. Only the first value of each forecast row is read (the realised
    /// disturbance). At sample 0 nothing was planned: the run is reset and no verdict returned.
    ///
    /// Errors: `k` is not the next sample, the last sample had no plan and no
    /// [`Mpc::set_applied`], or the state or the forecast's first values are of the wrong
    /// length or not finite.
    pub fn finish_run(
        &mut self,
        k: u32,
        measurement: &Measurement,
    ) -> Result<Vec<monitor::Decided>, MpcError> {
        let h = &self.history;
        if k != h.next {
            return Err(MpcError::SampleOrder {
                expected: h.next,
                found: k,
            });
        }
        let Some(last) = k.checked_sub(1) else {
            self.reset();
            return Ok(Vec::new());
        };
        if h.applied.iter().any(|a| a.len() < k as usize) {
            return Err(MpcError::NoAppliedInput { sample: last });
        }
        self.check_state(measurement)?;
        let p = self.model.linear().signals().disturbances.len();
        if measurement.forecast.len() != p {
            return Err(MpcError::Length {
                what: "forecast (disturbances)",
                expected: p,
                found: measurement.forecast.len(),
            });
        }
        for (d, f) in measurement.forecast.iter().enumerate() {
            if !f.first().is_some_and(|v| v.is_finite()) {
                return Err(MpcError::NonFinite {
                    what: "forecast of disturbance",
                    index: d,
                });
            }
        }
        let z0 = self.lift(&measurement.state)?;
        // planned_inputs has one row per input, one column per sample from the planned one.
        let planned: Option<Vec<f64>> = match &self.last_plan {
            Some((sample, rows)) if *sample == last && self.end.is_some() => {
                rows.iter().map(|row| row.get(1).copied()).collect()
            }
            _ => None,
        };
        let held: Vec<f64> = self
            .history
            .applied
            .iter()
            .map(|a| a.last().copied().unwrap_or(f64::NAN))
            .collect();
        let input = planned.unwrap_or(held);
        self.record_measurement(measurement, &z0);
        for (h, v) in self.history.applied.iter_mut().zip(input) {
            h.push(v);
        }
        self.history.next = k + 1;
        self.record_feedthrough();
        let decided = self.finish_monitor();
        self.reset();
        decided
    }

    /// The prediction horizon Np, in samples (the deepest tightening).
    fn horizon_samples(&self) -> u32 {
        u32::try_from(self.dense.horizon()).unwrap_or(u32::MAX)
    }

    /// The tightening of an output predicate `depth` samples ahead (`depth >= 1`), in the
    /// output's unit; the depth is capped at the horizon.
    fn tightening_at(&self, depth: u32) -> f64 {
        super::predict::tightening(
            self.settings.margin,
            self.settings.margin_growth,
            depth.min(self.horizon_samples()),
        ) + super::predict::depth_margin(&self.settings.margin_per_depth, depth)
    }

    /// Says what was applied at the last planned sample, when it was not the decision's
    /// input (a sample without a plan, a fallback, saturation): the history the spec judges
    /// is what the plant got.
    pub fn set_applied(&mut self, inputs: &[f64]) -> Result<(), MpcError> {
        let Some(last) = self.history.next.checked_sub(1) else {
            return Err(MpcError::SampleOrder {
                expected: 0,
                found: 0,
            });
        };
        if inputs.len() != self.binding.inputs.len() {
            return Err(MpcError::Length {
                what: "applied inputs",
                expected: self.binding.inputs.len(),
                found: inputs.len(),
            });
        }
        if let Some(i) = inputs.iter().position(|v| !v.is_finite()) {
            return Err(MpcError::NonFinite {
                what: "applied input",
                index: i,
            });
        }
        for (h, &u) in self.history.applied.iter_mut().zip(inputs) {
            h.truncate(last as usize);
            h.push(u);
        }
        self.record_feedthrough();
        Ok(())
    }

    /// Plans sample `k`: records the measurement, builds and solves the step's problem
    /// (softened if infeasible under `soften`), records the decision's input as applied, and
    /// returns the decision. `k` must be the next sample (0, 1, 2, ...).
    pub fn plan(&mut self, k: u32, measurement: &Measurement) -> Result<Decision, MpcError> {
        self.check_measurement(k, measurement)?;
        // Sample k - 1 is complete now: its applied input can no longer change.
        let verdicts = self.push_completed()?;
        let z0 = self.lift(&measurement.state)?;
        let saved = self.history.clone();
        self.record_measurement(measurement, &z0);
        let decided = self.decide(k, &z0, measurement);
        let mut decision = match decided {
            Ok(d) => d,
            Err(e) => {
                self.history = saved;
                return Err(e);
            }
        };
        decision.verdicts = verdicts;
        self.history.next = k + 1;
        self.last_plan =
            (!decision.planned_inputs.is_empty()).then(|| (k, decision.planned_inputs.clone()));
        if let Some(u) = decision.inputs() {
            for (h, v) in self.history.applied.iter_mut().zip(u) {
                h.push(v);
            }
            self.record_feedthrough();
        }
        Ok(decision)
    }

    fn check_measurement(&self, k: u32, m: &Measurement) -> Result<(), MpcError> {
        let h = &self.history;
        if k != h.next {
            return Err(MpcError::SampleOrder {
                expected: h.next,
                found: k,
            });
        }
        if let Some(end) = self.end
            && k >= end
        {
            return Err(MpcError::PastEnd { sample: k, end });
        }
        if let Some(last) = k.checked_sub(1)
            && h.applied.iter().any(|a| a.len() < k as usize)
        {
            return Err(MpcError::NoAppliedInput { sample: last });
        }
        self.check_state(m)?;
        let p = self.model.linear().signals().disturbances.len();
        if m.forecast.len() != p {
            return Err(MpcError::Length {
                what: "forecast (disturbances)",
                expected: p,
                found: m.forecast.len(),
            });
        }
        for (d, f) in m.forecast.iter().enumerate() {
            if f.len() != self.dense.horizon() {
                return Err(MpcError::Length {
                    what: "forecast of a disturbance (samples)",
                    expected: self.dense.horizon(),
                    found: f.len(),
                });
            }
            if f.iter().any(|v| !v.is_finite()) {
                return Err(MpcError::NonFinite {
                    what: "forecast of disturbance",
                    index: d,
                });
            }
        }
        Ok(())
    }

    /// Each spec input's value applied at sample `k - 1` (None at sample 0, or when it was
    /// not applied): what the first planned move of a rate term or limit is measured from.
    pub(crate) fn previous_inputs(&self, k: u32) -> Vec<Option<f64>> {
        let before = k.checked_sub(1).map(|b| b as usize);
        self.history
            .applied
            .iter()
            .map(|a| before.and_then(|b| a.get(b).copied()))
            .collect()
    }

    /// The measured state has the model's length and is finite.
    fn check_state(&self, m: &Measurement) -> Result<(), MpcError> {
        let n = self.model.measured_dim();
        if m.state.len() != n {
            return Err(MpcError::Length {
                what: "measured state",
                expected: n,
                found: m.state.len(),
            });
        }
        if let Some(i) = m.state.iter().position(|v| !v.is_finite()) {
            return Err(MpcError::NonFinite {
                what: "state component",
                index: i,
            });
        }
        Ok(())
    }

    /// Appends the measured signals of sample `k` (those without feedthrough; the others
    /// need the applied input, [`Mpc::record_feedthrough`]) and the realised disturbances.
    fn record_measurement(&mut self, m: &Measurement, z0: &DVector<f64>) {
        for (b, h) in self
            .binding
            .predicted
            .iter()
            .zip(self.history.measured.iter_mut())
        {
            match &b.measure {
                Measure::Raw(weights) => {
                    h.push(weights.iter().zip(&m.state).map(|(w, v)| w * v).sum())
                }
                Measure::Model { c, g } => h.push(c.dot(z0) + g),
                Measure::Feedthrough => {}
            }
        }
        for (d, h) in self
            .binding
            .disturbances
            .iter()
            .zip(self.history.disturbances.iter_mut())
        {
            h.push(
                m.forecast
                    .get(d.model)
                    .and_then(|f| f.first())
                    .copied()
                    .unwrap_or(f64::NAN),
            );
        }
        self.history.last_state = Some(z0.clone());
        if let Some(depth) = self.delay_depth() {
            let past = &mut self.history.past_states;
            past.push(m.state.clone());
            let excess = past.len().saturating_sub(depth);
            past.drain(..excess);
        }
    }

    /// How many samples back a delay-embedded predictor reads; `None` for any other model.
    fn delay_depth(&self) -> Option<usize> {
        self.model
            .lifting()
            .and_then(|l| l.dictionary.delays.as_ref())
            .map(|d| d.depth)
    }

    /// Appends the measured value of every output with feedthrough at the last sample, now
    /// that its input is known.
    fn record_feedthrough(&mut self) {
        let Some(z) = self.history.last_state.clone() else {
            return;
        };
        let last = self.history.next.saturating_sub(1) as usize;
        let applied: Vec<f64> = self
            .history
            .applied
            .iter()
            .map(|a| a.get(last).copied().unwrap_or(f64::NAN))
            .collect();
        for (b, h) in self
            .binding
            .predicted
            .iter()
            .zip(self.history.measured.iter_mut())
        {
            if matches!(b.measure, Measure::Feedthrough) {
                let v = b.row.c.dot(&z)
                    + b.row
                        .d
                        .iter()
                        .zip(&applied)
                        .map(|(d, u)| d * u)
                        .sum::<f64>()
                    + b.row.g;
                h.truncate(last);
                h.push(v);
            }
        }
    }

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

    /// HiGHS options for the MPC's tiny MILPs (~10 binaries, a few hundred rows; 3-8 solves a
    /// step). Measured on `stlc mpc specs/warm_water.stl` (77 solves, 2 shared cores, load ~9),
    /// total HiGHS run time, same session: defaults 1230-1305 ms; `threads` 1: 727 ms (HiGHS
    /// otherwise starts 2 workers, which also fight rayon's in the sweep); feasibility jump off
    /// as well: 207-270 ms (its start-up effort dominates a 1-node B&B). Presolve off saved
    /// ~15% more but cost 2-3x without the other two, so it stays at HiGHS's default.
    fn solve_options(&self) -> SolveOptions {
        let s = &self.settings.solver;
        SolveOptions {
            time_limit_s: Some(s.time_limit_s),
            mip_rel_gap: Some(s.mip_gap),
            threads: std::num::NonZeroU32::new(1),
            feasibility_jump: Some(false),
            ..SolveOptions::default()
        }
    }

    /// Builds the model of step `k` for `program` (with `pseudo`): input columns, predicted
    /// signals, the encoded spec.
    fn build(
        &self,
        k: u32,
        z0: &DVector<f64>,
        m: &Measurement,
        program: &Program,
        pseudo: Pseudo,
    ) -> Result<StepModel, MpcError> {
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
    fn build_with(
        &self,
        k: u32,
        z0: &DVector<f64>,
        m: &Measurement,
        program: &Program,
        pseudo: Pseudo,
        opts: &BuildOptions,
    ) -> Result<StepModel, MpcError> {
        let mut model = MilpModel::new();
        let u_cols = self.add_plan_columns(&mut model, k, opts.input_at_end);
        add_rate_limits(&mut model, &self.cost, &u_cols, &self.previous_inputs(k), k);
        let (predicted, bounded) = match opts.formulation {
            Formulation::Dense => (
                self.dense.expressions(z0, &u_cols, &m.forecast),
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
                    &mut model,
                    &self.spec,
                    self.model.linear(),
                    &self.binding.predicted,
                    &inputs,
                    z0,
                    &u_cols,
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
                .then(|| self.dense.current(b.index, z0, &u_cols));
            if opts.bound_predictions && !bounded {
                open_loop::bound_prediction(
                    &mut model,
                    self.spec.signal(b.signal),
                    b.signal,
                    k,
                    &mut current,
                    &mut exprs,
                );
            }
            signals.push((current, exprs));
        }
        let mut plans = self.signal_plans(program.signals.len(), &u_cols, &m.forecast, &signals);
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
        let mut slack = None;
        if let Some(s) = pseudo.slack {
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
            slack = Some((past, future));
        }
        let source = StepSource { k, plans };
        let encode = EncodeOptions {
            // Open-ended: every requirement is enforced at the current sample (the receding-
            // horizon reading, docs/model.md); with an end, at sample 0 over the whole run.
            root_sample: if self.end.is_some() { 0 } else { k },
            encoding: opts.encoding,
            ..EncodeOptions::default()
        };
        let encoded = milp::encode(program, &source, &mut model, &encode)
            .map_err(|source| MpcError::Encode { step: k, source })?;
        Ok(StepModel {
            model,
            u_cols,
            signals,
            slack,
            encoded,
        })
    }

    /// Solves a linear-objective MILP of step `k` (the softened problem's phase 1): the
    /// optimal column values if it has them, and the solver calls made. Branch and bound over
    /// Clarabel LP relaxations when that is the configured backend (HiGHS decides if it gives
    /// up), else HiGHS.
    fn solve_linear(
        &self,
        model: &MilpModel,
        k: u32,
    ) -> Result<(Option<Vec<f64>>, usize), MpcError> {
        let highs = self.solve_options();
        let (decided, solves) = branch_and_bound(model, &[], &self.plan_settings(&highs), k, None)?;
        match decided {
            Decided::Optimal(values) => return Ok((Some(values), solves)),
            Decided::Infeasible => return Ok((None, solves)),
            // An incumbent of phase 1 is not the smallest violation: not an explanation.
            Decided::Incumbent { .. } | Decided::Undecided => {}
        }
        let Some(highs) = self.budget.highs_options(&highs) else {
            return Ok((None, solves));
        };
        let sol =
            milp::solve(model, &highs).map_err(|source| MpcError::Solver { step: k, source })?;
        let optimal = sol.is_optimal();
        Ok((sol.values.filter(|_| optimal), solves + 1))
    }

    /// How a step is solved, with the HiGHS options `highs`.
    fn plan_settings<'h>(&self, highs: &'h SolveOptions) -> PlanSettings<'h> {
        PlanSettings {
            highs,
            tolerance: self.settings.cost.exact_tolerance.0,
            backend: self.settings.solver.backend,
            budget: self.budget,
            warm_start: self.settings.solver.warm_start,
        }
    }

    /// Adds the cost to the model of step `k` and solves it.
    fn solve_step(
        &mut self,
        model: &mut MilpModel,
        signals: &[(Option<LinExpr>, Vec<LinExpr>)],
        u_cols: &[Vec<VarId>],
        k: u32,
    ) -> Result<PlanOutcome, MpcError> {
        let previous = self.previous_inputs(k);
        let cost = add_cost(model, &self.cost, signals, u_cols, &previous, k);
        let highs = self.solve_options();
        let settings = self.plan_settings(&highs);
        let outcome = solve_plan(model, cost, &settings, &mut self.warm, k)?;
        let solves = match &outcome {
            PlanOutcome::Solved(p) => p.solves,
            PlanOutcome::Infeasible { solves } | PlanOutcome::Limit { solves } => *solves,
        };
        self.budget = self.budget.after(solves);
        Ok(outcome)
    }

    fn decide(&mut self, k: u32, z0: &DVector<f64>, m: &Measurement) -> Result<Decision, MpcError> {
        let t0 = Instant::now();
        self.budget = match self.settings.deadline {
            None => Budget::default(),
            Some(Deadline::Seconds(s)) => Budget {
                relaxations: None,
                until: t0.checked_add(std::time::Duration::from_secs_f64(s)),
            },
            Some(Deadline::Relaxations(n)) => Budget {
                relaxations: Some(n),
                until: None,
            },
        };
        let deadline = self.budget.is_set();
        let StepModel {
            mut model,
            u_cols,
            signals,
            ..
        } = self.build(k, z0, m, &self.program, self.pseudo)?;
        let build_s = t0.elapsed().as_secs_f64();
        let t1 = Instant::now();
        let outcome = self.solve_step(&mut model, &signals, &u_cols, k)?;
        let mut solve_s = t1.elapsed().as_secs_f64();
        let stats = |solves: usize, solve_s: f64| SolveStats {
            build_s,
            solve_s,
            rows: model.num_rows(),
            binaries: model.num_integer_vars(),
            solves,
        };
        match outcome {
            PlanOutcome::Solved(plan) => {
                let stats = stats(plan.solves, solve_s);
                let status = match plan.gap {
                    None => StepStatus::Optimal,
                    Some(gap) => StepStatus::Incumbent { gap },
                };
                Ok(self.decision(
                    k,
                    (z0, m),
                    status,
                    Some((&plan, &u_cols, &signals)),
                    None,
                    stats,
                ))
            }
            PlanOutcome::Limit { solves } if deadline => {
                Ok(self.fallback(k, z0, m, None, stats(solves, solve_s)))
            }
            PlanOutcome::Limit { solves } => Ok(self.decision(
                k,
                (z0, m),
                StepStatus::SolverLimit,
                None,
                None,
                stats(solves, solve_s),
            )),
            PlanOutcome::Infeasible { solves } => {
                let (rows, binaries) = (model.num_rows(), model.num_integer_vars());
                let t2 = Instant::now();
                let soften = self.settings.policy == InfeasibilityPolicy::Soften;
                let (soft, extra) = if deadline && self.budget.exhausted() {
                    let none = Softened {
                        plan: None,
                        explanation: Infeasibility::unknown(),
                    };
                    (none, 0)
                } else {
                    self.soften(k, z0, m, soften)?
                };
                solve_s += t2.elapsed().as_secs_f64();
                let stats = SolveStats {
                    build_s,
                    solve_s,
                    rows,
                    binaries,
                    solves: solves + extra,
                };
                Ok(match soft {
                    Softened {
                        plan: Some(p),
                        explanation,
                    } if soften => self.decision(
                        k,
                        (z0, m),
                        StepStatus::Softened {
                            violation: explanation.violation.unwrap_or(f64::NAN),
                        },
                        Some((&p.plan, &p.u_cols, &p.signals)),
                        Some(explanation),
                        stats,
                    ),
                    // The deadline came inside the softened problem (phase 2 keeps the violation
                    // phase 1 found, so even its incumbent is a softened plan).
                    Softened { explanation, .. } if soften && deadline => {
                        self.fallback(k, z0, m, Some(explanation), stats)
                    }
                    Softened { explanation, .. } => self.decision(
                        k,
                        (z0, m),
                        StepStatus::Infeasible,
                        None,
                        Some(explanation),
                        stats,
                    ),
                })
            }
        }
    }

    /// The decision of step `k` from a solved plan (if any).
    fn decision(
        &self,
        k: u32,
        (z0, m): (&DVector<f64>, &Measurement),
        status: StepStatus,
        plan: Option<PlanView<'_>>,
        infeasibility: Option<Infeasibility>,
        stats: SolveStats,
    ) -> Decision {
        let mut planned_inputs = Vec::new();
        let mut predicted = Vec::new();
        let mut objective = None;
        if let Some((plan, u_cols, signals)) = plan {
            objective = Some(plan.cost);
            planned_inputs = self
                .binding
                .inputs
                .iter()
                .zip(u_cols)
                .map(|(b, cols)| {
                    cols.iter()
                        .map(|c| b.snap(plan.values.get(c.index()).copied().unwrap_or(f64::NAN)))
                        .collect()
                })
                .collect();
            repair::repair(&mut planned_inputs, &self.input_rows, &self.binding.inputs);
            predicted = self
                .binding
                .predicted
                .iter()
                .zip(&self.history.measured)
                .zip(signals)
                .map(|((b, history), (current, exprs))| {
                    let now = match current {
                        Some(e) => e.eval(&plan.values).unwrap_or(f64::NAN),
                        None => history.get(k as usize).copied().unwrap_or(f64::NAN),
                    };
                    let mut values = Vec::with_capacity(exprs.len() + 1);
                    values.push(now);
                    values.extend(
                        exprs
                            .iter()
                            .map(|e| e.eval(&plan.values).unwrap_or(f64::NAN)),
                    );
                    PredictedSignal {
                        name: self.spec.signal(b.signal).name.clone(),
                        values,
                    }
                })
                .collect();
        }
        let predicted_robustness = if planned_inputs.is_empty() {
            None
        } else {
            self.evaluate_inputs(k, z0, m, &planned_inputs).robustness
        };
        Decision {
            sample: k,
            status,
            objective,
            infeasibility,
            stats,
            input_names: self.input_names(),
            planned_inputs,
            predicted,
            predicted_robustness,
            verdicts: Vec::new(),
        }
    }
}

/// The model of one step and the handles the controller needs into it.
#[derive(Clone, Debug)]
struct StepModel {
    model: MilpModel,
    /// Per input: columns `u_k .. u_{k+Np-1}`.
    u_cols: Vec<Vec<VarId>>,
    /// Per predicted binding: the expression at `k` (feedthrough only) and at `k+1 ..= k+Np`.
    signals: PredictedExprs,
    /// The violation columns (up to `k`, after `k`) of the softened program.
    slack: Option<(VarId, VarId)>,
    /// What the encoder added (the robustness column, sizes).
    encoded: milp::Encoded,
}

/// A solved softened plan with its handles.
struct SoftPlan {
    plan: Plan,
    u_cols: Vec<Vec<VarId>>,
    signals: PredictedExprs,
}

/// The outcome of the softened problem.
struct Softened {
    /// The phase-2 plan, if computed and solved.
    plan: Option<SoftPlan>,
    /// What could not be met.
    explanation: Infeasibility,
}

/// Thresholds `t` of the non-strict predicates `a u + c >= 0` on the input `u` alone.
pub(crate) fn input_thresholds(program: &Program, input: SignalId) -> Vec<f64> {
    let mut out: Vec<f64> = program
        .nodes
        .iter()
        .filter_map(|n| match &n.kind {
            NodeKind::Pred(p) if !p.strict => match p.terms.as_slice() {
                [(s, a)] if *s == input && *a != 0.0 => Some(-p.constant / a),
                _ => None,
            },
            _ => None,
        })
        .collect();
    out.sort_by(f64::total_cmp);
    out.dedup();
    out
}

/// The snap of a solver value onto the bounds and the thresholds (see [`INPUT_SNAP_TOL`]).
pub(crate) fn snap(u: f64, bounds: (f64, f64), thresholds: &[f64]) -> f64 {
    let u = u.clamp(bounds.0, bounds.1);
    thresholds
        .iter()
        .copied()
        .filter(|t| (t - u).abs() <= INPUT_SNAP_TOL)
        .min_by(|a, b| (a - u).abs().total_cmp(&(b - u).abs()))
        .unwrap_or(u)
}
