//! What goes into a step and what comes out: a [`Measurement`] → [`super::Mpc::plan`] → a
//! [`Decision`] (inputs to apply, status, the predicted trajectory, solver statistics).

use serde::Serialize;

use crate::milp::SolveStatus;
use crate::span::Span;

/// What the controller knows at a sample: the model's state and the disturbance forecast.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Measurement {
    /// The model's state (`x` of a [`crate::LinearModel`]); for a Koopman predictor the
    /// plant state before lifting (the controller lifts it).
    pub state: Vec<f64>,
    /// One forecast per disturbance of the model (in the model's order), each with one value
    /// per sample of the horizon, `k .. k + Np - 1`. A constant is `vec![w; Np]`.
    pub forecast: Vec<Vec<f64>>,
}

impl Measurement {
    /// A measurement whose disturbances are constant over the horizon.
    pub fn constant(state: Vec<f64>, disturbances: &[f64], horizon: usize) -> Self {
        Measurement {
            state,
            forecast: disturbances.iter().map(|&w| vec![w; horizon]).collect(),
        }
    }
}

/// How a step's MILP ended.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum StepStatus {
    /// Solved to optimality (within the configured tolerances).
    Optimal,
    /// The spec was infeasible; the softened problem was solved. `violation` is the smallest
    /// achievable largest violation of the output predicates, in the output's unit.
    Softened {
        /// Largest predicate violation of the applied plan.
        violation: f64,
    },
    /// The spec was infeasible (policy `stop`, or the softened problem had no solution).
    Infeasible,
    /// The solver stopped at a limit without a usable solution ([`Decision::limit`] says
    /// which: its time limit, or an iteration limit).
    SolverLimit,
    /// No MILP was solved: the final sample of a run, whose input is the last plan's.
    Planned,
    /// The deadline ended branch and bound, or the exact cost's cut rounds ran out
    /// ([`Decision::cost_not_converged`]), with an incumbent that meets the spec (its MILP's
    /// rows), not proven optimal.
    Incumbent {
        /// Relative gap `(J - lower bound) / max(1, |J|)` of the incumbent at the deadline.
        gap: f64,
    },
    /// The deadline came without an incumbent; the previous plan shifted by one sample (its
    /// last input held) meets the spec on its predicted trajectory (monitor) and is applied.
    ShiftedPlan,
    /// The deadline came without an incumbent or a shifted plan that meets the spec; the
    /// safe input ([`super::MpcSettings::safe_input`]) is applied.
    SafeInput,
}

impl StepStatus {
    /// A short lowercase name for tables.
    pub fn label(&self) -> &'static str {
        match self {
            StepStatus::Optimal => "optimal",
            StepStatus::Softened { .. } => "softened",
            StepStatus::Infeasible => "infeasible",
            StepStatus::SolverLimit => "solver_limit",
            StepStatus::Planned => "planned",
            StepStatus::Incumbent { .. } => "incumbent",
            StepStatus::ShiftedPlan => "shifted_plan",
            StepStatus::SafeInput => "safe_input",
        }
    }

    /// Whether the input was a fallback of the deadline (incumbent, shifted plan, safe input).
    pub fn is_fallback(&self) -> bool {
        matches!(
            self,
            StepStatus::Incumbent { .. } | StepStatus::ShiftedPlan | StepStatus::SafeInput
        )
    }
}

/// What could not be met at an infeasible step, from the softened problem.
#[derive(Clone, Debug, PartialEq)]
pub struct Infeasibility {
    /// The smallest achievable largest violation of the output predicates (output unit),
    /// `None` if even the softened problem has no solution (an input-only contradiction).
    pub violation: Option<f64>,
    /// Requirements with an output predicate that the best softened plan violates.
    pub requirements: Vec<String>,
    /// The first absolute sample where it does.
    pub sample: Option<u32>,
    /// The declaration of the first of [`Infeasibility::requirements`] (a span of the spec
    /// source).
    pub requirement_span: Option<Span>,
    /// The predicate of that requirement that the best plan misses at
    /// [`Infeasibility::sample`] (a span of the spec source).
    pub predicate_span: Option<Span>,
    /// The unit of the missed predicate's signal (and of [`Infeasibility::violation`]).
    pub unit: Option<String>,
}

impl Infeasibility {
    /// Nothing known (the softened problem had no solution either).
    pub fn unknown() -> Self {
        Infeasibility {
            violation: None,
            requirements: Vec::new(),
            sample: None,
            requirement_span: None,
            predicate_span: None,
            unit: None,
        }
    }

    /// The diagnostic of step `step` (period `period_s`), to render against the spec's source
    /// ([`crate::diag::report`]); `help` is a computed suggestion if the caller has one
    /// (`crate::experiment::explain` computes the earliest feasible start).
    pub fn diagnostic(&self, step: u32, period_s: f64, help: Option<String>) -> InfeasibleStep {
        InfeasibleStep {
            step,
            what: self.describe(period_s),
            miss: match (self.violation, self.sample) {
                (Some(v), Some(k)) => format!(
                    "the best plan misses this by {v:.2e}{} at t = {} s",
                    self.unit
                        .as_ref()
                        .map(|u| format!(" {u}"))
                        .unwrap_or_default(),
                    f64::from(k) * period_s
                ),
                _ => "cannot be met".to_owned(),
            },
            // Nested labels render as one underline in miette: the requirement's label stops
            // where its predicate starts.
            requirement_at: match (self.requirement_span, self.predicate_span) {
                (Some(r), Some(p)) if r.start < p.start && p.end <= r.end => Some(Span {
                    start: r.start,
                    end: p.start,
                }),
                (r, _) => r,
            },
            predicate_at: self.predicate_span,
            help,
        }
    }

    /// One line for people.
    pub fn describe(&self, period_s: f64) -> String {
        match (self.violation, self.sample) {
            (Some(v), Some(k)) => format!(
                "{} cannot be met at sample {k} (t = {} s): the best plan misses by {v:.2e}{}",
                if self.requirements.is_empty() {
                    "a requirement".to_owned()
                } else {
                    self.requirements.join(", ")
                },
                f64::from(k) * period_s,
                self.unit
                    .as_ref()
                    .map(|u| format!(" {u}"))
                    .unwrap_or_default()
            ),
            (Some(v), None) => format!("output predicates miss by at least {v:.2e}"),
            (None, _) => "no input satisfies the input requirements".to_owned(),
        }
    }
}

/// An infeasible step explained at the spec: the requirement and the predicate the best
/// (softened) plan misses, where and by how much. On the paper's setup
/// (`specs/warm_water.stl`, x0 = 15 degC): step 4 cannot reach `y >= 40 degC` of `phi1` at
/// 420 s.
#[derive(Clone, Debug, thiserror::Error, miette::Diagnostic)]
#[error("step {step}: {what}")]
#[diagnostic(code(stlc::mpc::infeasible_step))]
pub struct InfeasibleStep {
    /// The step (sample) whose problem is infeasible.
    pub step: u32,
    /// [`Infeasibility::describe`].
    pub what: String,
    /// The label of the predicate: by how much and when the best plan misses it.
    pub miss: String,
    /// The requirement's declaration.
    #[label("in this requirement")]
    pub requirement_at: Option<Span>,
    /// The predicate that cannot be met.
    #[label(primary, "{miss}")]
    pub predicate_at: Option<Span>,
    /// A computed suggestion.
    #[help]
    pub help: Option<String>,
}

/// What a step cost.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct SolveStats {
    /// Time spent building the MILP (lift, encode, cost), seconds.
    pub build_s: f64,
    /// Time spent in the solvers (every phase and cut round), seconds.
    pub solve_s: f64,
    /// Rows of the step's MILP.
    pub rows: usize,
    /// Binary columns of the MILP.
    pub binaries: usize,
    /// Solver calls: QP/LP relaxations (branch and bound) or MILP solves (HiGHS).
    pub solves: usize,
}

/// The predicted values of one spec signal over the horizon.
#[derive(Clone, Debug, PartialEq)]
pub struct PredictedSignal {
    /// The spec signal's name.
    pub name: String,
    /// Values at samples `k ..= k + Np` (the first is the measured value, or for an output
    /// with feedthrough the value under the planned input).
    pub values: Vec<f64>,
}

/// The controller's decision at one sample.
#[derive(Clone, Debug, PartialEq)]
pub struct Decision {
    /// The sample `k`.
    pub sample: u32,
    /// How the step's MILP ended.
    pub status: StepStatus,
    /// The true cost of the plan, if there is one.
    pub objective: Option<f64>,
    /// Why the spec could not be met, for an infeasible or softened step.
    pub infeasibility: Option<Infeasibility>,
    /// Solver statistics.
    pub stats: SolveStats,
    /// The limit the solver stopped at without a usable plan ([`StepStatus::SolverLimit`],
    /// or a deadline's fallback): a time limit ([`SolveStatus::TimeLimit`]) or an iteration
    /// limit such as a relaxation budget. `None` otherwise, and when no single limit is known.
    pub limit: Option<SolveStatus>,
    /// The spec's input names, in declaration order (the order of [`Decision::inputs`]).
    pub input_names: Vec<String>,
    /// Per input: the planned values at samples `k .. k + Np - 1` (empty without a plan).
    pub planned_inputs: Vec<Vec<f64>>,
    /// Every spec output and state, predicted under the plan (empty without a plan).
    pub predicted: Vec<PredictedSignal>,
    /// The spec's robustness on the predicted trajectory of the applied plan (the history,
    /// then the plan and its prediction up to `k + Np - 1` or the end), by the monitor: the
    /// smallest over the requirements, each where the step requires it (sample 0 with an end;
    /// open-ended, the current sample and the pending earlier ones, docs/model.md), in the
    /// unit of the predicates (`None` without a plan,
    /// or if the monitor cannot read the trajectory). Margins are not subtracted: this is the
    /// spec as written.
    pub predicted_robustness: Option<f64>,
    /// With [`crate::MpcSettings::monitor`]: the plant-side verdicts decided by the samples
    /// completed since the last decision (sample `k - 1`, whose applied input is final only
    /// now), for every requirement in source order ([`crate::Mpc::monitored_requirements`]).
    /// A past-only requirement is decided at once; one that looks ahead `d` samples is
    /// decided `d` samples later. Empty without the setting.
    pub verdicts: Vec<crate::monitor::Decided>,
    /// The warning of a step whose `plan` call took longer than the sampling period (or
    /// [`crate::MpcSettings::step_time_budget_s`]): its input is late on a real plant.
    pub overrun: Option<super::warning::StepOverrun>,
    /// The warning of a step whose exact cost's cutting-plane loop ran out of rounds: the
    /// plan meets the spec and is applied as an incumbent with its gap.
    pub cost_not_converged: Option<super::warning::CostNotConverged>,
    /// With [`crate::mpc::SolverSettings::record_problems`]: the mixed-integer QP this step
    /// solved (the softened phase 2's for a softened step), in dense form.
    pub problem: Option<std::sync::Arc<crate::milp::dense_relax::DenseMiqp>>,
}

impl Decision {
    /// The inputs to apply now (one per spec input, declaration order), `None` without a
    /// plan (infeasible under `stop`, or a solver limit).
    pub fn inputs(&self) -> Option<Vec<f64>> {
        self.planned_at(0)
    }

    /// The planned inputs at sample `k + offset`, if planned.
    pub fn planned_at(&self, offset: usize) -> Option<Vec<f64>> {
        if self.planned_inputs.is_empty() {
            return None;
        }
        self.planned_inputs
            .iter()
            .map(|p| p.get(offset).copied())
            .collect()
    }

    /// The input named `name` to apply now.
    pub fn input(&self, name: &str) -> Option<f64> {
        let i = self.input_names.iter().position(|n| n == name)?;
        self.planned_inputs.get(i)?.first().copied()
    }

    /// Whether the plan meets the spec as written (solved without softening).
    pub fn is_feasible(&self) -> bool {
        self.status == StepStatus::Optimal
    }

    /// The predicted values of the signal `name`.
    pub fn prediction(&self, name: &str) -> Option<&[f64]> {
        self.predicted
            .iter()
            .find(|p| p.name == name)
            .map(|p| p.values.as_slice())
    }
}
