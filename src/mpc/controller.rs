//! The receding-horizon loop: an [`Experiment`] (spec, plant, predictor, settings, compiled
//! once) → [`Controller::run`] → [`MpcOutcome`] (the closed-loop trace and why it ended).
//!
//! What is compiled once per experiment: the IR of the spec (with the margin and softening
//! pseudo-signals woven into its output predicates), the binding of signals, and the dense
//! prediction matrices. What a step builds: the lifted state, the input columns, the predicted
//! outputs as affine expressions, the encoded spec over them, the cost rows.

use std::time::Instant;

use nalgebra::DVector;

use crate::hir::{self, Role, SignalId, Spec};
use crate::ir::{self, NodeKind, Program};
use crate::koopman::Predictor;
use crate::milp::{
    self, EncodeOptions, LinExpr, MilpModel, Origin, SampleValue, SolveOptions, VarId, VarKind,
};
use crate::plant::Plant;

use super::binding::{Binding, bind};
use super::config::{ExperimentConfig, InfeasibilityPolicy};
use super::error::MpcError;
use super::predict::{DensePredictor, LinearModel, SignalPlan, StepSource, add_input_columns};
use super::step::{
    Decided, Plan, PlanOutcome, PlanSettings, WarmPoints, add_cost, branch_and_bound, solve_plan,
};
use super::trace::{ClosedLoopTrace, StepRecord, StepStatus};

mod soften;

/// Relative tolerance for "a whole number of periods" (`end / h`).
const PERIOD_MULTIPLE_TOL: f64 = 1e-9;

/// An applied input within this distance (input unit) of a non-strict threshold of an
/// input-only predicate is moved onto the threshold. HiGHS returns values up to its primal
/// feasibility tolerance (1e-7) outside a row; `u = 21.2 - 1e-13` would make `u >= 21.2` false
/// in the measured history, and the spec unsatisfiable for the rest of the run.
const INPUT_SNAP_TOL: f64 = 1e-6;

/// After softening, the second phase may exceed the smallest largest violation by this much
/// (output unit): HiGHS' feasibility tolerance is 1e-7 and the two phases are separate solves.
const SOFTEN_SLACK_TOL: f64 = 1e-6;

/// Receives every step of a run (argmin's observer): progress bars, logging, live plots.
pub trait Observer {
    /// Called once per sample, after the plant step.
    fn observe(&mut self, record: &StepRecord);
}

/// An observer that does nothing.
impl Observer for () {
    fn observe(&mut self, _record: &StepRecord) {}
}

/// Why a closed loop ended.
#[derive(Clone, Debug, PartialEq)]
pub enum Termination {
    /// Every sample up to `end` was controlled.
    HorizonReached,
    /// The MILP of `step` was infeasible (policy `stop`).
    Infeasible {
        /// The step.
        step: usize,
        /// What cannot be met.
        explanation: Infeasibility,
    },
    /// HiGHS stopped at its limit without a usable solution at `step`.
    SolverLimit {
        /// The step.
        step: usize,
    },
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
}

impl Infeasibility {
    /// Nothing known (the softened problem had no solution either).
    pub fn unknown() -> Self {
        Infeasibility {
            violation: None,
            requirements: Vec::new(),
            sample: None,
        }
    }

    /// One line for people.
    pub fn describe(&self, period_s: f64) -> String {
        match (self.violation, self.sample) {
            (Some(v), Some(k)) => format!(
                "{} cannot be met at sample {k} (t = {} s): the best plan misses by {v:.2e}",
                if self.requirements.is_empty() {
                    "a requirement".to_owned()
                } else {
                    self.requirements.join(", ")
                },
                f64::from(k) * period_s
            ),
            (Some(v), None) => format!("output predicates miss by at least {v:.2e}"),
            (None, _) => "no input satisfies the input requirements".to_owned(),
        }
    }
}

/// The result of a run.
#[derive(Clone, Debug, PartialEq)]
pub struct MpcOutcome {
    /// The closed-loop trace (up to the last step that ran).
    pub trace: ClosedLoopTrace,
    /// Why the run ended.
    pub termination: Termination,
    /// Wall time of the whole loop (plant included), seconds.
    pub elapsed_s: f64,
}

/// Pseudo-signals the controller weaves into output predicates.
#[derive(Clone, Copy, Debug)]
struct Pseudo {
    /// `-(margin + margin_growth * depth)` on predicted samples, `0` on measured ones.
    margin: Option<SignalId>,
    /// `+v`: the violation column (softened program only).
    slack: Option<SignalId>,
}

/// A compiled closed-loop experiment, shareable between threads (the sweep runs many).
#[derive(Clone, Debug)]
pub struct Experiment {
    spec: Spec,
    program: Program,
    soft_program: Program,
    pseudo: Pseudo,
    soft_pseudo: Pseudo,
    binding: Binding,
    plant: Plant,
    predictor: Predictor,
    dense: DensePredictor,
    config: ExperimentConfig,
    end: u32,
    u_bounds: (f64, f64),
    /// Non-strict thresholds of the predicates on the input alone, sorted.
    u_thresholds: Vec<f64>,
    output_span: crate::span::Span,
}

fn signal_id(index: usize) -> SignalId {
    SignalId(u32::try_from(index).unwrap_or(u32::MAX))
}

/// Adds a pseudo-signal to `program` and the term `coef * signal` to every predicate on an
/// output or state signal.
fn weave(program: &mut Program, name: &str, coef: f64, template: &hir::Signal) -> SignalId {
    let id = signal_id(program.signals.len());
    program.signals.push(hir::Signal {
        name: name.to_owned(),
        role: Role::State,
        unit: template.unit.clone(),
        range: None,
        span: template.span,
    });
    let measured: Vec<bool> = program
        .signals
        .iter()
        .map(|s| matches!(s.role, Role::Output | Role::State) && !s.name.starts_with("__"))
        .collect();
    for node in &mut program.nodes {
        if let NodeKind::Pred(p) = &mut node.kind {
            let on_output = p
                .terms
                .iter()
                .any(|(s, _)| measured.get(s.index()).copied().unwrap_or(false));
            if on_output {
                p.terms.push((id, coef));
                p.terms.sort_by_key(|(s, _)| *s);
            }
        }
    }
    id
}

impl Experiment {
    /// Compiles an experiment: binds signals, lowers the spec, precomputes the prediction.
    pub fn new(
        spec: Spec,
        plant: Plant,
        predictor: Predictor,
        config: ExperimentConfig,
    ) -> Result<Self, MpcError> {
        config.validate()?;
        if predictor.state_names.len() != plant.dim()
            || predictor
                .state_names
                .iter()
                .zip(plant.states())
                .any(|(a, b)| *a != b.name)
        {
            return Err(MpcError::StateMismatch {
                predictor: predictor.state_names.join(", "),
                plant: plant
                    .states()
                    .iter()
                    .map(|v| v.name.as_str())
                    .collect::<Vec<_>>()
                    .join(", "),
            });
        }
        let period = spec.period_s;
        if (predictor.period_s - period).abs() > PERIOD_MULTIPLE_TOL * period.abs().max(1.0) {
            return Err(MpcError::PeriodMismatch {
                spec_s: period,
                predictor_s: predictor.period_s,
            });
        }
        let ratio = config.mpc.end_s / period;
        if (ratio - ratio.round()).abs() > PERIOD_MULTIPLE_TOL * ratio.max(1.0) || ratio < 1.0 {
            return Err(MpcError::EndNotMultiple {
                end_s: config.mpc.end_s,
                period_s: period,
            });
        }
        let end = ratio.round() as u32;
        let binding = bind(&spec, &plant, &predictor)?;
        let program = ir::lower(&spec, &ir::LowerOptions { end }).map_err(|e| MpcError::Lower {
            message: e.to_string(),
        })?;
        let output_signal = binding
            .predicted
            .iter()
            .find(|p| p.is_output)
            .or(binding.predicted.first())
            .map(|p| p.signal);
        let template = output_signal
            .map(|s| spec.signal(s).clone())
            .unwrap_or_else(|| spec.signal(binding.input).clone());
        let output_span = template.span;
        let mut hard = program.clone();
        let margin = (config.mpc.margin > 0.0 || config.mpc.margin_growth > 0.0)
            .then(|| weave(&mut hard, "__margin", -1.0, &template));
        let mut soft = hard.clone();
        let slack = Some(weave(&mut soft, "__slack", 1.0, &template));
        let lin = LinearModel::of(&predictor);
        let rows: Vec<(SignalId, DVector<f64>)> = binding
            .predicted
            .iter()
            .map(|p| (p.signal, p.lifted_row.clone()))
            .collect();
        let dense = DensePredictor::new(&lin, &rows, config.mpc.horizon)?;
        let declared = spec.signal(binding.input).range;
        let u_bounds = (
            declared.map_or(config.mpc.u_min, |r| r.lo.max(config.mpc.u_min)),
            declared.map_or(config.mpc.u_max, |r| r.hi.min(config.mpc.u_max)),
        );
        let u_thresholds = input_thresholds(&program, binding.input);
        Ok(Experiment {
            u_thresholds,
            spec,
            program: hard,
            soft_program: soft,
            pseudo: Pseudo {
                margin,
                slack: None,
            },
            soft_pseudo: Pseudo { margin, slack },
            binding,
            plant,
            predictor,
            dense,
            config,
            end,
            u_bounds,
            output_span,
        })
    }

    /// The prediction horizon Np, in samples (the deepest tightening).
    fn horizon_samples(&self) -> u32 {
        u32::try_from(self.dense.horizon()).unwrap_or(u32::MAX)
    }

    /// The tightening of an output predicate `depth` samples ahead (`depth >= 1`), in the
    /// output's unit; the depth is capped at the horizon.
    pub(crate) fn tightening_at(&self, depth: u32) -> f64 {
        let m = &self.config.mpc;
        super::predict::tightening(m.margin, m.margin_growth, depth.min(self.horizon_samples()))
    }

    /// The largest tightening of any predicted sample (at the end of the horizon).
    fn max_tightening(&self) -> f64 {
        self.tightening_at(self.horizon_samples())
    }

    /// The checked spec.
    pub fn spec(&self) -> &Spec {
        &self.spec
    }

    /// The settings.
    pub fn config(&self) -> &ExperimentConfig {
        &self.config
    }

    /// The plant.
    pub fn plant(&self) -> &Plant {
        &self.plant
    }

    /// The predictor.
    pub fn predictor(&self) -> &Predictor {
        &self.predictor
    }

    /// The signal binding.
    pub fn binding(&self) -> &Binding {
        &self.binding
    }

    /// The last sample `K = end / h`.
    pub fn end_sample(&self) -> u32 {
        self.end
    }

    /// A controller starting from plant state `x0`.
    pub fn controller(&self, x0: Vec<f64>) -> Result<Controller<'_>, MpcError> {
        if x0.len() != self.plant.dim() {
            return Err(MpcError::InitialStateLength {
                expected: self.plant.dim(),
                found: x0.len(),
            });
        }
        Ok(Controller {
            exp: self,
            x: x0,
            warm: WarmPoints::default(),
            u_history: Vec::new(),
            measured: vec![Vec::new(); self.binding.predicted.len()],
        })
    }

    /// The first step of a closed loop from `x0`, without moving the plant: the input the
    /// controller would apply at sample 0 and what it took (one receding-horizon step: build,
    /// solve and, if infeasible under `soften`, the softened problem). For benchmarks, and for
    /// callers that only want the controller's decision.
    pub fn plan_first_step(&self, x0: Vec<f64>) -> Result<PlannedStep, MpcError> {
        let mut c = self.controller(x0)?;
        c.measure();
        let d = c.decide(0)?;
        let input = d.input(self, 0);
        Ok(PlannedStep {
            status: d.status,
            input,
            rows: d.rows,
            binaries: d.binaries,
            solves: d.solves,
        })
    }

    /// Runs the closed loop from `x0` with no observer.
    pub fn run(&self, x0: Vec<f64>) -> Result<MpcOutcome, MpcError> {
        self.controller(x0)?.run(&mut ())
    }

    fn disturbance(&self) -> f64 {
        self.config.plant.w
    }

    /// The input to apply for a solver value: inside the bounds, and exactly on a threshold
    /// it is within [`INPUT_SNAP_TOL`] of (see there).
    fn snap_input(&self, u: f64) -> f64 {
        let u = u.clamp(self.u_bounds.0, self.u_bounds.1);
        self.u_thresholds
            .iter()
            .copied()
            .filter(|t| (t - u).abs() <= INPUT_SNAP_TOL)
            .min_by(|a, b| (a - u).abs().total_cmp(&(b - u).abs()))
            .unwrap_or(u)
    }
}

/// Thresholds `t` of the non-strict predicates `a u + c >= 0` on the input `u` alone.
fn input_thresholds(program: &Program, input: SignalId) -> Vec<f64> {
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

/// What [`Experiment::plan_first_step`] decided.
#[derive(Clone, Debug, PartialEq)]
pub struct PlannedStep {
    /// How the step's problem ended.
    pub status: StepStatus,
    /// The input to apply, if the step has a plan.
    pub input: Option<f64>,
    /// Rows of the step's MILP.
    pub rows: usize,
    /// Binary columns of the step's MILP.
    pub binaries: usize,
    /// Solver calls (see [`StepRecord::solves`]).
    pub solves: usize,
}

/// The result of one controller step, before the plant moves.
struct Decision {
    status: StepStatus,
    plan: Option<Plan>,
    u_cols: Vec<VarId>,
    rows: usize,
    binaries: usize,
    solves: usize,
    build_s: f64,
    solve_s: f64,
    infeasibility: Option<Infeasibility>,
}

impl Decision {
    /// The planned input `i` samples ahead, as applied (see [`Experiment::snap_input`]).
    fn input(&self, exp: &Experiment, i: usize) -> Option<f64> {
        let plan = self.plan.as_ref()?;
        let col = self.u_cols.get(i)?;
        plan.values.get(col.index()).map(|&u| exp.snap_input(u))
    }
}

/// The state of a running closed loop (argmin's solver state): the plant state, the applied
/// inputs, the measured signals and the warm tangent points.
#[derive(Debug)]
pub struct Controller<'a> {
    exp: &'a Experiment,
    x: Vec<f64>,
    warm: WarmPoints,
    u_history: Vec<f64>,
    /// Per predicted binding: measured values at samples `0..=k`.
    measured: Vec<Vec<f64>>,
}

impl Controller<'_> {
    /// Records the measured signals of the current plant state (the next sample).
    fn measure(&mut self) {
        for (b, m) in self
            .exp
            .binding
            .predicted
            .iter()
            .zip(self.measured.iter_mut())
        {
            m.push(b.measure(&self.x));
        }
    }

    /// Runs the loop to `end` (or to the first infeasible step under `stop`), reporting each
    /// step to `observer`.
    pub fn run(&mut self, observer: &mut dyn Observer) -> Result<MpcOutcome, MpcError> {
        let started = Instant::now();
        let exp = self.exp;
        let h = exp.spec.period_s;
        let w = exp.disturbance();
        let mut steps: Vec<StepRecord> = Vec::new();
        let mut termination = Termination::HorizonReached;
        let mut next_planned: Option<f64> = None;
        for k in 0..=exp.end {
            self.measure();
            let y = exp.plant.output_of(&self.x);
            if k == exp.end {
                let record = StepRecord {
                    step: k as usize,
                    t_s: f64::from(k) * h,
                    x: self.x.clone(),
                    y,
                    u: next_planned.unwrap_or(f64::NAN),
                    w,
                    status: StepStatus::Planned,
                    objective: None,
                    build_s: 0.0,
                    solve_s: 0.0,
                    rows: 0,
                    binaries: 0,
                    solves: 0,
                    y_min_between: None,
                };
                observer.observe(&record);
                steps.push(record);
                break;
            }
            let d = self.decide(k)?;
            let (u0, u1) = (d.input(exp, 0), d.input(exp, 1));
            let Some(u0) = u0 else {
                // No plan: the run ends here; record the sample with what was decided.
                let record = StepRecord {
                    step: k as usize,
                    t_s: f64::from(k) * h,
                    x: self.x.clone(),
                    y,
                    u: f64::NAN,
                    w,
                    status: d.status,
                    objective: None,
                    build_s: d.build_s,
                    solve_s: d.solve_s,
                    rows: d.rows,
                    binaries: d.binaries,
                    solves: d.solves,
                    y_min_between: None,
                };
                observer.observe(&record);
                steps.push(record);
                termination = match d.status {
                    StepStatus::SolverLimit => Termination::SolverLimit { step: k as usize },
                    _ => Termination::Infeasible {
                        step: k as usize,
                        explanation: d.infeasibility.unwrap_or_else(Infeasibility::unknown),
                    },
                };
                break;
            };
            next_planned = u1;
            let moved = exp
                .plant
                .step(&self.x, u0, w, h)
                .map_err(|e| MpcError::Plant {
                    step: k as usize,
                    message: e.to_string(),
                })?;
            let record = StepRecord {
                step: k as usize,
                t_s: f64::from(k) * h,
                x: std::mem::replace(&mut self.x, moved.x),
                y,
                u: u0,
                w,
                status: d.status,
                objective: d.plan.as_ref().map(|p| p.cost),
                build_s: d.build_s,
                solve_s: d.solve_s,
                rows: d.rows,
                binaries: d.binaries,
                solves: d.solves,
                y_min_between: Some(moved.output_min),
            };
            self.u_history.push(u0);
            observer.observe(&record);
            steps.push(record);
        }
        Ok(MpcOutcome {
            trace: ClosedLoopTrace {
                period_s: h,
                state_names: exp.plant.states().iter().map(|v| v.name.clone()).collect(),
                steps,
            },
            termination,
            elapsed_s: started.elapsed().as_secs_f64(),
        })
    }

    /// HiGHS options for the MPC's tiny MILPs (~10 binaries, a few hundred rows; 3-8 solves a
    /// step). Measured on `stlc mpc specs/warm_water.stl` (77 solves, 2 shared cores, load ~9),
    /// total HiGHS run time, same session: defaults 1230-1305 ms; `threads` 1: 727 ms (HiGHS
    /// otherwise starts 2 workers, which also fight rayon's in the sweep); feasibility jump off
    /// as well: 207-270 ms (its start-up effort dominates a 1-node B&B). Presolve off saved
    /// ~15% more but cost 2-3x without the other two, so it stays at HiGHS's default.
    fn solve_options(&self) -> SolveOptions {
        let s = &self.exp.config.solver;
        SolveOptions {
            time_limit_s: Some(s.time_limit_s),
            mip_rel_gap: Some(s.mip_gap),
            threads: std::num::NonZeroU32::new(1),
            feasibility_jump: Some(false),
            ..SolveOptions::default()
        }
    }

    /// Builds the model of step `k` for `program` (with `pseudo`): input columns, predicted
    /// outputs, the encoded spec. Returns the model, the input columns, the predicted output
    /// expressions (offsets 1..=Np) and the slack columns (past, future) if softened.
    fn build(&self, k: u32, program: &Program, pseudo: Pseudo) -> Result<StepModel, MpcError> {
        let exp = self.exp;
        let np = exp.dense.horizon();
        let mut model = MilpModel::new();
        let input = exp.spec.signal(exp.binding.input);
        let u_cols = add_input_columns(
            &mut model,
            &input.name,
            exp.binding.input,
            k,
            np,
            exp.u_bounds,
            input.span,
        );
        let z0 = exp
            .predictor
            .lift(&self.x)
            .map_err(|e| MpcError::Predictor {
                message: e.to_string(),
            })?;
        let w = vec![exp.disturbance(); np];
        let predicted = exp.dense.expressions(&z0, &u_cols, &w);
        let mut plans: Vec<Option<SignalPlan>> = vec![None; program.signals.len()];
        let mut set = |s: SignalId, p: SignalPlan| {
            if let Some(slot) = plans.get_mut(s.index()) {
                *slot = Some(p);
            }
        };
        set(
            exp.binding.input,
            SignalPlan::Decision {
                history: self.u_history.clone(),
                columns: u_cols.clone(),
            },
        );
        if let Some(d) = exp.binding.disturbance {
            set(d, SignalPlan::Forecast(exp.disturbance()));
        }
        let mut outputs = Vec::new();
        for ((b, m), (_, exprs)) in exp
            .binding
            .predicted
            .iter()
            .zip(&self.measured)
            .zip(predicted)
        {
            if b.is_output && outputs.is_empty() {
                outputs.clone_from(&exprs);
            }
            set(
                b.signal,
                SignalPlan::Predicted {
                    history: m.clone(),
                    predicted: exprs,
                },
            );
        }
        if let Some(s) = pseudo.margin {
            set(
                s,
                SignalPlan::Tightening {
                    constant: exp.config.mpc.margin,
                    per_step: exp.config.mpc.margin_growth,
                    cap: exp.horizon_samples(),
                },
            );
        }
        let mut slack = None;
        if let Some(s) = pseudo.slack {
            // Violations are bounded by the output's declared width (a predicate on it cannot
            // miss by more); the bound is what gives the encoder a finite big-M.
            let width = exp
                .binding
                .predicted
                .iter()
                .find(|p| p.is_output)
                .and_then(|p| exp.spec.signal(p.signal).range)
                .map_or(f64::INFINITY, |r| r.hi - r.lo + exp.max_tightening());
            let origin = Origin::span(exp.output_span);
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
        milp::encode(program, &source, &mut model, &EncodeOptions::default()).map_err(|e| {
            MpcError::Encode {
                step: k as usize,
                message: e.to_string(),
            }
        })?;
        Ok(StepModel {
            model,
            u_cols,
            outputs,
            slack,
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
        let (decided, solves) =
            branch_and_bound(model, &[], &self.plan_settings(&highs), k as usize)?;
        match decided {
            Decided::Optimal(values) => return Ok((Some(values), solves)),
            Decided::Infeasible => return Ok((None, solves)),
            Decided::Undecided => {}
        }
        let sol = milp::solve(model, &highs).map_err(|e| MpcError::Solver {
            step: k as usize,
            message: e.to_string(),
        })?;
        let optimal = sol.is_optimal();
        Ok((sol.values.filter(|_| optimal), solves + 1))
    }

    /// How a step is solved, with the HiGHS options `highs`.
    fn plan_settings<'h>(&self, highs: &'h SolveOptions) -> PlanSettings<'h> {
        PlanSettings {
            highs,
            tolerance: self.exp.config.mpc.exact_tolerance,
            backend: self.exp.config.solver.backend,
        }
    }

    /// Adds the cost to the model of step `k` and solves it.
    fn plan(
        &mut self,
        model: &mut MilpModel,
        outputs: &[LinExpr],
        u_cols: &[VarId],
        k: u32,
    ) -> Result<PlanOutcome, MpcError> {
        let exp = self.exp;
        let m = &exp.config.mpc;
        let cost = add_cost(model, (m.cost, (m.q, m.r), m.reference), outputs, u_cols, k);
        let highs = self.solve_options();
        let settings = self.plan_settings(&highs);
        solve_plan(model, cost, &settings, &mut self.warm, k as usize)
    }

    fn decide(&mut self, k: u32) -> Result<Decision, MpcError> {
        let exp = self.exp;
        let t0 = Instant::now();
        let StepModel {
            mut model,
            u_cols,
            outputs,
            ..
        } = self.build(k, &exp.program, exp.pseudo)?;
        let build_s = t0.elapsed().as_secs_f64();
        let t1 = Instant::now();
        let outcome = self.plan(&mut model, &outputs, &u_cols, k)?;
        let mut solve_s = t1.elapsed().as_secs_f64();
        let rows = model.num_rows();
        let binaries = model.num_integer_vars();
        match outcome {
            PlanOutcome::Solved(plan) => Ok(Decision {
                status: StepStatus::Optimal,
                solves: plan.solves,
                plan: Some(plan),
                u_cols,
                rows,
                binaries,
                build_s,
                solve_s,
                infeasibility: None,
            }),
            PlanOutcome::Limit { solves } => Ok(Decision {
                status: StepStatus::SolverLimit,
                plan: None,
                u_cols,
                rows,
                binaries,
                solves,
                build_s,
                solve_s,
                infeasibility: None,
            }),
            PlanOutcome::Infeasible { solves } => {
                let t2 = Instant::now();
                let soften = exp.config.mpc.policy == InfeasibilityPolicy::Soften;
                let (soft, extra) = self.soften(k, soften)?;
                solve_s += t2.elapsed().as_secs_f64();
                let base = Decision {
                    status: StepStatus::Infeasible,
                    plan: None,
                    u_cols,
                    rows,
                    binaries,
                    solves: solves + extra,
                    build_s,
                    solve_s,
                    infeasibility: None,
                };
                Ok(match soft {
                    Softened {
                        plan: Some((plan, cols)),
                        explanation,
                    } if soften => Decision {
                        status: StepStatus::Softened {
                            violation: explanation.violation.unwrap_or(f64::NAN),
                        },
                        plan: Some(plan),
                        u_cols: cols,
                        infeasibility: Some(explanation),
                        ..base
                    },
                    Softened { explanation, .. } => Decision {
                        infeasibility: Some(explanation),
                        ..base
                    },
                })
            }
        }
    }
}

/// The model of one step and the handles the controller needs into it.
struct StepModel {
    model: MilpModel,
    /// Input columns `u_k .. u_{k+Np-1}`.
    u_cols: Vec<VarId>,
    /// Predicted output at offsets `1..=Np`.
    outputs: Vec<LinExpr>,
    /// The violation columns (up to `k`, after `k`) of the softened program.
    slack: Option<(VarId, VarId)>,
}

/// The outcome of the softened problem.
struct Softened {
    /// The phase-2 plan and its input columns, if computed and solved.
    plan: Option<(Plan, Vec<VarId>)>,
    /// What could not be met.
    explanation: Infeasibility,
}
