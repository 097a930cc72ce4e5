//! The controller: a checked [`Spec`] + a [`PredictionModel`] + [`MpcSettings`] → [`Mpc`]
//! (compiled once), then one [`Mpc::plan`] per sample: a [`Measurement`] → a [`Decision`].
//!
//! What is compiled once: the IR of the spec (with the margin and softening pseudo-signals
//! woven into its output predicates), the binding of signals, and the dense prediction
//! matrices. What a step builds: the lifted state, the input columns, the predicted signals as
//! affine expressions, the encoded spec over them, the cost rows. What `Mpc` keeps between
//! steps: the applied inputs, the measured signals and the realised disturbances (the
//! history the spec's past and the current sample are judged on), and the warm tangent points.
//!
//! One file per concern: `validate.rs` (settings and measurements), `history.rs` (the carried
//! state and the hosted monitor), `step_problem.rs` (one step's MILP and its handles),
//! `decide.rs` (solve, decision, snap, the monitor's score), `soften.rs` (infeasible steps),
//! `fallback.rs` (a deadline without a plan), `repair.rs` (rows over several inputs), `past.rs`
//! (delay embeddings), `open_loop.rs` (trajectory synthesis's one plan). This file keeps
//! [`Mpc`], its construction, its accessors and [`Mpc::plan`].

use crate::hir::{self, Bound, Formula, FormulaId, SignalId, Spec};
use crate::ir::{self, Program, SignalKind};
use crate::monitor::{MonitorOptions, Online};

use super::binding::{Binding, bind};
use super::cost::CostSpec;
use super::decision::{Decision, Measurement};
use super::error::MpcError;
use super::model::PredictionModel;
use super::predict::DensePredictor;
use super::settings::MpcSettings;
use super::step::WarmPoints;
use super::warning::{MpcWarning, judged_at_start, short_horizons, step_overrun};
use crate::milp::Budget;

mod decide;
mod fallback;
mod history;
mod open_loop;
mod past;
mod repair;
mod soften;
mod step_problem;
mod validate;

use history::{History, Hosted};

pub(crate) use decide::snap;
pub use open_loop::{OpenLoop, OpenLoopObjective, OpenLoopPlan};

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

/// The last sample of an open-ended run as the IR sees it: windows are never truncated, and
/// sums of samples and offsets cannot overflow.
const OPEN_END: u32 = u32::MAX / 4;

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
    /// The largest violation a softened problem may need (see [`slack_width`]).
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
    /// The hosted monitor of [`MpcSettings::monitor`].
    online: Option<Hosted>,
    /// What the controller cannot promise for this spec and these settings.
    warnings: Vec<MpcWarning>,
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

/// The IR of `spec` with the last sample `end` (`None`: open-ended).
fn lower(spec: &Spec, end: Option<u32>) -> Result<Program, MpcError> {
    let opts = ir::LowerOptions {
        end: end.unwrap_or(OPEN_END),
    };
    ir::lower(spec, &opts).map_err(|source| MpcError::Lower { source })
}

/// The programs of a controller: the hard one with the margin pseudo-signal (when there is a
/// margin), and the softened one with the violation pseudo-signal as well.
struct Programs {
    hard: Program,
    soft: Program,
    pseudo: Pseudo,
    soft_pseudo: Pseudo,
}

/// Weaves the pseudo-signals into `program` (see [`Programs`]); `template` lends them its
/// declaration (span, range) for diagnostics and bounds.
fn with_pseudo_signals(
    program: Program,
    settings: &MpcSettings,
    template: &hir::Signal,
) -> Programs {
    let mut hard = program;
    let margin = (settings.margin > 0.0
        || settings.margin_growth > 0.0
        || settings.margin_per_depth.iter().any(|&m| m > 0.0))
    .then(|| hard.add_pseudo_signal(SignalKind::Margin, -1.0, template));
    let mut soft = hard.clone();
    let slack = Some(soft.add_pseudo_signal(SignalKind::Slack, 1.0, template));
    Programs {
        hard,
        soft,
        pseudo: Pseudo {
            margin,
            slack: None,
        },
        soft_pseudo: Pseudo { margin, slack },
    }
}

/// The signal whose declaration the pseudo-signals borrow: the first output, else the first
/// predicted signal, else the first input.
fn pseudo_template(spec: &Spec, binding: &Binding) -> Result<hir::Signal, MpcError> {
    binding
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
        .ok_or(MpcError::NoInput)
}

/// The largest violation a softened problem may need: the widest declared range of a
/// predicted signal plus the deepest tightening (infinite without a range).
fn slack_width(spec: &Spec, binding: &Binding, settings: &MpcSettings) -> f64 {
    binding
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
        })
}

/// The hosted monitor of `spec` when the settings ask for one.
fn hosted_monitor(spec: &Spec, settings: &MpcSettings) -> Result<Option<Hosted>, MpcError> {
    if !settings.monitor {
        return Ok(None);
    }
    let online = Online::all(spec, &MonitorOptions::default())
        .map_err(|source| MpcError::Monitor { source })?;
    Ok(Some(Hosted::new(online)))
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
        validate::check_settings(&settings)?;
        validate::check_period(spec, &model)?;
        let end = validate::end_sample(spec, &settings)?;
        let mut binding = bind(spec, &model, &settings)?;
        validate::check_safe_input(&settings, &binding)?;
        let cost = CostSpec::new(spec, &binding, &settings)?;
        let program = lower(spec, end)?;
        for input in &mut binding.inputs {
            input.thresholds = decide::input_thresholds(&program, input.signal);
        }
        let input_rows = repair::input_rows(&program, &binding.inputs);
        let template = pseudo_template(spec, &binding)?;
        let programs = with_pseudo_signals(program, &settings, &template);
        let dense = DensePredictor::new(
            model.linear(),
            &binding.input_columns(),
            &binding.rows(),
            settings.horizon,
        );
        Ok(Mpc {
            spec: spec.clone(),
            program: programs.hard,
            soft_program: programs.soft,
            pseudo: programs.pseudo,
            soft_pseudo: programs.soft_pseudo,
            slack_width: slack_width(spec, &binding, &settings),
            output_span: template.span,
            history: History::new(&binding),
            online: hosted_monitor(spec, &settings)?,
            warnings: short_horizons(spec, settings.horizon)
                .into_iter()
                .map(MpcWarning::ShortHorizon)
                .chain(
                    judged_at_start(spec, settings.end_s)
                        .into_iter()
                        .map(MpcWarning::JudgedAtStart),
                )
                .collect(),
            input_only: fallback::input_only(spec),
            binding,
            model,
            dense,
            settings,
            cost,
            end,
            warm: WarmPoints::default(),
            input_rows,
            last_plan: None,
            budget: Budget::default(),
        })
    }

    /// What the controller cannot promise for this spec and these settings: each requirement
    /// that looks further ahead than the prediction horizon (its samples past the horizon
    /// count as met), and, in a run with an end time, each requirement that does not mention
    /// `end` (judged at sample 0 alone). Empty when neither applies.
    pub fn warnings(&self) -> &[MpcWarning] {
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
        self.history = History::new(&self.binding);
        self.warm = WarmPoints::default();
        self.last_plan = None;
        if let Some(hosted) = &mut self.online {
            hosted.restart();
        }
    }

    /// The requirements of [`Decision::verdicts`], by position (`Decided::requirement`):
    /// empty without [`MpcSettings::monitor`].
    pub fn monitored_requirements(&self) -> &[String] {
        self.online.as_ref().map_or(&[], Hosted::requirements)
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

    /// Plans sample `k`: records the measurement, builds and solves the step's problem
    /// (softened if infeasible under `soften`), records the decision's input as applied, and
    /// returns the decision. `k` must be the next sample (0, 1, 2, ...).
    ///
    /// A call that takes longer than the sampling period (or
    /// [`MpcSettings::step_time_budget_s`]) returns its decision with
    /// [`Decision::overrun`] set: the plan is still the plan, but on a real plant it came late.
    pub fn plan(&mut self, k: u32, measurement: &Measurement) -> Result<Decision, MpcError> {
        let started = std::time::Instant::now();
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
            self.history.push_applied(&self.binding, u);
        }
        let budget = self
            .settings
            .step_time_budget_s
            .unwrap_or(self.spec.period_s);
        decision.overrun = step_overrun(k, started.elapsed().as_secs_f64(), budget);
        Ok(decision)
    }
}
