//! What a step decides: its model → the solve (softened if infeasible, a fallback at a
//! deadline) → a [`Decision`] with the inputs to apply (snapped onto bounds and thresholds,
//! repaired), the predicted trajectory, and the monitor's score of the plan ([`Mpc::score`]).

use std::time::Instant;

use nalgebra::DVector;

use crate::hir::SignalId;
use crate::ir::{NodeKind, Program};
use crate::milp::VarId;
use crate::milp::{self, Backend, Budget, LinExpr, Method, MilpModel, Outcome, SolveOptions};
use crate::monitor::{self, MonitorOptions, Trace};
use crate::mpc::decision::{
    Decision, Infeasibility, Measurement, PredictedSignal, SolveStats, StepStatus,
};
use crate::mpc::error::MpcError;
use crate::mpc::settings::{Deadline, InfeasibilityPolicy, SolverBackend};
use crate::mpc::step::{Plan, StepSolution, add_cost, solve_plan};
use crate::mpc::warning::CostNotConverged;

use super::step_problem::{PredictedExprs, StepProblem};
use super::{Mpc, repair};

/// An applied input within this distance (input unit) of a non-strict threshold of an
/// input-only predicate is moved onto the threshold. HiGHS returns values up to its primal
/// feasibility tolerance (1e-7) outside a row; `u = 21.2 - 1e-13` would make `u >= 21.2` false
/// in the measured history, and the spec unsatisfiable for the rest of the run.
pub(super) const INPUT_SNAP_TOL: f64 = 1e-6;

/// After softening, the second phase may exceed the smallest largest violation by this much
/// (output unit): HiGHS' feasibility tolerance is 1e-7 and the two phases are separate solves.
pub(super) const SOFTEN_SLACK_TOL: f64 = 1e-6;

/// A requirement on predicted outputs counts as met when the monitor's robustness is at least
/// minus this (output unit): the solvers meet rows to their primal feasibility tolerance
/// (1e-7 for HiGHS, 1e-8 for Clarabel), so a plan that holds an output predicate at its
/// threshold may read slightly below it. Requirements on inputs alone are judged exactly.
pub(crate) const PREDICTED_CHECK_TOL: f64 = 1e-6;

/// The step a decision is about: its sample, its measurement, and the dense prediction in
/// its input columns, on which the monitor scores every plan of the step.
#[derive(Clone, Copy)]
pub(super) struct StepView<'a> {
    pub(super) k: u32,
    pub(super) m: &'a Measurement,
    /// Per input: the columns `u_k .. u_{k+Np-1}` the prediction is written in.
    pub(super) u_cols: &'a [Vec<VarId>],
    /// The dense prediction (per predicted binding, as [`StepProblem::signals`] of a dense
    /// step): affine in `u_cols` alone.
    pub(super) dense: &'a [(Option<LinExpr>, Vec<LinExpr>)],
    /// Per requirement, the earlier samples it is still required at (its open pending
    /// instances, [`RequirementStats::pending`](crate::milp::RequirementStats::pending)).
    pub(super) pending: &'a [Vec<u32>],
}

/// The monitor's reading of a plan: its predicted signals and the spec's robustness on the
/// trajectory (history, then the plan).
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Evaluation {
    /// Every predicted spec signal at `k ..= k + Np`.
    pub predicted: Vec<PredictedSignal>,
    /// The smallest robustness over the requirements, `None` if the monitor could not read
    /// the trajectory.
    pub robustness: Option<f64>,
    /// Every requirement that reads only inputs holds (exactly).
    pub inputs_ok: bool,
    /// Every requirement holds (those on predicted signals to [`PREDICTED_CHECK_TOL`]).
    pub all_ok: bool,
}

impl Mpc {
    /// HiGHS options for the MPC's tiny MILPs (~10 binaries, a few hundred rows; 3-8 solves a
    /// step). Measured on `stlc mpc specs/warm_water.stl` (77 solves, 2 shared cores, load ~9),
    /// total HiGHS run time, same session: defaults 1230-1305 ms; `threads` 1: 727 ms (HiGHS
    /// otherwise starts 2 workers, which also fight rayon's in the sweep); feasibility jump off
    /// as well: 207-270 ms (its start-up effort dominates a 1-node B&B). Presolve off saved
    /// ~15% more but cost 2-3x without the other two, so it stays at HiGHS's default.
    pub(super) fn solve_options(&self) -> SolveOptions {
        let s = &self.settings.solver;
        SolveOptions {
            time_limit_s: Some(s.time_limit_s),
            mip_rel_gap: Some(s.mip_gap),
            threads: std::num::NonZeroU32::new(1),
            feasibility_jump: Some(false),
            ..SolveOptions::default()
        }
    }

    /// How a step is solved, with the HiGHS options `highs` (no start: the warm start is the
    /// closed loop's, [`Mpc::solve_step`]).
    pub(super) fn backend(&self, highs: SolveOptions) -> Backend {
        let s = &self.settings.solver;
        let method = match s.backend {
            SolverBackend::BranchAndBound => Method::BranchAndBound,
            SolverBackend::Highs => Method::Highs,
            SolverBackend::Daqp => Method::Daqp,
        };
        Backend {
            method,
            highs,
            tolerance: self.settings.cost.exact_tolerance.0,
            mip_gap: s.mip_gap,
            max_nodes: s.max_nodes,
            relaxations: s.relaxations,
            branching: s.branching,
            start: None,
            keep_incumbent: true,
            max_cut_rounds: crate::milp::kelley::MAX_ROUNDS,
        }
    }

    /// Adds the cost to the problem of step `k` and solves it, branch and bound seeded with
    /// the last plan's integer columns when the settings say so.
    pub(super) fn solve_step(
        &mut self,
        problem: &mut StepProblem,
        k: u32,
    ) -> Result<StepSolution, MpcError> {
        let previous = self.previous_inputs(k);
        let model = &mut problem.model;
        let cost = add_cost(
            model,
            &self.cost,
            &problem.signals,
            &problem.u_cols,
            &previous,
            k,
        );
        let s = &self.settings.solver;
        let record = s.record_problems;
        let mut backend = self.backend(self.solve_options());
        if s.warm_start {
            backend.start = self.warm.start(model);
        }
        let solution = solve_plan(
            model,
            cost,
            &backend,
            &self.budget,
            record,
            &mut self.warm,
            k,
        )?;
        self.budget = self.budget.after(solution.solves());
        Ok(solution)
    }

    /// Solves a linear-objective MILP of step `k` (the softened problem's phase 1): the
    /// optimal column values if it has them, and the solver calls made. Branch and bound over
    /// Clarabel LP relaxations when that is the configured backend (HiGHS decides if it gives
    /// up), else HiGHS.
    pub(super) fn solve_linear(
        &self,
        model: &mut MilpModel,
        k: u32,
    ) -> Result<(Option<Vec<f64>>, usize), MpcError> {
        let backend = Backend {
            // An incumbent of phase 1 is not the smallest violation: not an explanation.
            keep_incumbent: false,
            ..self.backend(self.solve_options())
        };
        let outcome = milp::solve_with(model, &[], &backend, &self.budget)
            .map_err(|source| MpcError::Solver { step: k, source })?;
        let solves = outcome.solves();
        match outcome {
            Outcome::Solved { values, .. } => Ok((Some(values), solves)),
            _ => Ok((None, solves)),
        }
    }

    /// The deadline of a step that starts at `t0`.
    fn step_budget(&self, t0: Instant) -> Budget {
        match self.settings.deadline {
            None => Budget::default(),
            // A deadline further off than the clock can count (about 5.8e11 years) never
            // comes: the step runs without one.
            Some(Deadline::Seconds(s)) => Budget {
                relaxations: None,
                until: std::time::Duration::try_from_secs_f64(s)
                    .ok()
                    .and_then(|d| t0.checked_add(d)),
            },
            Some(Deadline::Relaxations(n)) => Budget {
                relaxations: Some(n),
                until: None,
            },
        }
    }

    /// Builds and solves step `k` from the lifted state `z0` and the measurement `m`, and
    /// decides what to apply.
    pub(super) fn decide(
        &mut self,
        k: u32,
        z0: &DVector<f64>,
        m: &Measurement,
    ) -> Result<Decision, MpcError> {
        let t0 = Instant::now();
        self.budget = self.step_budget(t0);
        let deadline = self.budget.is_set();
        let mut problem = self.build(k, z0, m, &self.program, self.pseudo)?;
        let pending: Vec<Vec<u32>> = std::mem::take(&mut problem.encoded.requirements)
            .into_iter()
            .map(|r| r.pending)
            .collect();
        let build_s = t0.elapsed().as_secs_f64();
        let t1 = Instant::now();
        let solution = self.solve_step(&mut problem, k)?;
        let recorded = solution.plan().map_or(0.0, |plan| plan.record_s);
        let solve_s = (t1.elapsed().as_secs_f64() - recorded).max(0.0);
        let stats = |solves: usize| SolveStats {
            build_s,
            solve_s,
            rows: problem.model.num_rows(),
            binaries: problem.model.num_integer_vars(),
            solves,
        };
        // The step's own prediction is the dense one (the closed loop's default build), so
        // the monitor scores every plan of the step on it.
        let step = StepView {
            k,
            m,
            u_cols: &problem.u_cols,
            dense: &problem.signals,
            pending: &pending,
        };
        Ok(match solution {
            StepSolution::Solved(plan) => {
                let status = match plan.gap {
                    None => StepStatus::Optimal,
                    Some(gap) => StepStatus::Incumbent { gap },
                };
                let solved = Some((&plan, &problem));
                let mut d = self.decision(&step, status, solved, None, stats(plan.solves));
                d.cost_not_converged = unconverged(k, &plan);
                d.problem.clone_from(&plan.problem);
                d
            }
            StepSolution::Limit { solves, status } if deadline => {
                self.fallback(&step, None, stats(solves), Some(status))
            }
            StepSolution::Limit { solves, status } => {
                let mut d =
                    self.decision(&step, StepStatus::SolverLimit, None, None, stats(solves));
                d.limit = Some(status);
                d
            }
            StepSolution::Infeasible { solves } => {
                self.decide_infeasible(&step, z0, deadline, stats(solves))?
            }
        })
    }

    /// The decision of an infeasible step: the softened plan under the policy `soften` (a
    /// fallback if the deadline came inside it), else the explanation alone.
    fn decide_infeasible(
        &mut self,
        step: &StepView<'_>,
        z0: &DVector<f64>,
        deadline: bool,
        mut stats: SolveStats,
    ) -> Result<Decision, MpcError> {
        let t2 = Instant::now();
        let soften = self.settings.policy == InfeasibilityPolicy::Soften;
        let (explanation, softened, extra) = if deadline && self.budget.exhausted() {
            (Infeasibility::unknown(), None, 0)
        } else {
            self.soften(step.k, z0, step.m, soften)?
        };
        let recorded = softened.as_ref().map_or(0.0, |(_, plan)| plan.record_s);
        stats.solve_s += (t2.elapsed().as_secs_f64() - recorded).max(0.0);
        stats.solves += extra;
        Ok(match softened {
            Some((problem, plan)) if soften => {
                let status = StepStatus::Softened {
                    violation: explanation.violation.unwrap_or(f64::NAN),
                };
                let solved = Some((&plan, &problem));
                let mut d = self.decision(step, status, solved, Some(explanation), stats);
                d.cost_not_converged = unconverged(step.k, &plan);
                d.problem.clone_from(&plan.problem);
                d
            }
            // The deadline came inside the softened problem (phase 2 keeps the violation
            // phase 1 found, so even its incumbent is a softened plan).
            _ if soften && deadline => self.fallback(step, Some(explanation), stats, None),
            _ => self.decision(step, StepStatus::Infeasible, None, Some(explanation), stats),
        })
    }

    /// The decision of `step` from a solved plan (if any) and the problem whose handles read
    /// it: its inputs snapped and repaired, its prediction at the solver's values, and the
    /// monitor's score of the inputs applied.
    pub(super) fn decision(
        &self,
        step: &StepView<'_>,
        status: StepStatus,
        solved: Option<(&Plan, &StepProblem)>,
        infeasibility: Option<Infeasibility>,
        stats: SolveStats,
    ) -> Decision {
        let mut planned_inputs = Vec::new();
        let mut predicted = Vec::new();
        let mut objective = None;
        if let Some((plan, problem)) = solved {
            objective = Some(plan.cost);
            planned_inputs = self.applied_inputs(plan, problem);
            predicted = self.predicted_at(step.k, &problem.signals, &plan.values);
        }
        // The inputs applied differ from the solver's by the snap and the repair, so the
        // monitor reads the prediction under them, not the solver's.
        let predicted_robustness = if planned_inputs.is_empty() {
            None
        } else {
            self.evaluate(step, &planned_inputs).robustness
        };
        Decision {
            sample: step.k,
            status,
            objective,
            infeasibility,
            stats,
            limit: None,
            input_names: self.input_names(),
            planned_inputs,
            predicted,
            predicted_robustness,
            verdicts: Vec::new(),
            overrun: None,
            cost_not_converged: None,
            problem: None,
        }
    }

    /// The inputs to apply from a solved plan: each column's value snapped onto its bounds and
    /// thresholds, then the rows over several inputs repaired.
    fn applied_inputs(&self, plan: &Plan, problem: &StepProblem) -> Vec<Vec<f64>> {
        let mut inputs: Vec<Vec<f64>> = self
            .binding
            .inputs
            .iter()
            .zip(&problem.u_cols)
            .map(|(b, cols)| {
                cols.iter()
                    .map(|c| b.snap(plan.values.get(c.index()).copied().unwrap_or(f64::NAN)))
                    .collect()
            })
            .collect();
        repair::repair(&mut inputs, &self.input_rows, &self.binding.inputs);
        inputs
    }

    /// Every predicted spec signal at `k ..= k + Np` for the column values `values`: the
    /// measured value at `k` (or, with feedthrough, its expression), then the prediction.
    fn predicted_at(
        &self,
        k: u32,
        signals: &[(Option<LinExpr>, Vec<LinExpr>)],
        values: &[f64],
    ) -> Vec<PredictedSignal> {
        self.binding
            .predicted
            .iter()
            .zip(&self.history.measured)
            .zip(signals)
            .map(|((b, history), (current, exprs))| {
                let now = match current {
                    Some(e) => e.eval(values).unwrap_or(f64::NAN),
                    None => history.get(k as usize).copied().unwrap_or(f64::NAN),
                };
                let mut v = Vec::with_capacity(exprs.len() + 1);
                v.push(now);
                v.extend(exprs.iter().map(|e| e.eval(values).unwrap_or(f64::NAN)));
                PredictedSignal {
                    name: self.spec.signal(b.signal).name.clone(),
                    values: v,
                }
            })
            .collect()
    }

    /// The dense prediction of step `k` in fresh input columns: the [`StepView`] of a step
    /// whose own model predicts otherwise (the open-loop problem's state columns).
    pub(super) fn dense_prediction(
        &self,
        k: u32,
        z0: &DVector<f64>,
        m: &Measurement,
    ) -> (Vec<Vec<VarId>>, PredictedExprs) {
        let mut model = MilpModel::new();
        let u_cols = self.add_plan_columns(&mut model, k, false);
        let exprs = self.dense.expressions(z0, &u_cols, &m.forecast);
        let signals = self
            .binding
            .predicted
            .iter()
            .zip(exprs)
            .map(|(b, future)| {
                let current = matches!(b.measure, crate::mpc::binding::Measure::Feedthrough)
                    .then(|| self.dense.current(b.index, z0, &u_cols));
                (current, future)
            })
            .collect();
        (u_cols, signals)
    }

    /// The monitor's reading of the inputs `inputs` (per spec input, the values at samples
    /// `k .. k + Np - 1`) on the dense prediction of `step`.
    pub(super) fn evaluate(&self, step: &StepView<'_>, inputs: &[Vec<f64>]) -> Evaluation {
        let columns = step
            .u_cols
            .iter()
            .flatten()
            .map(|c| c.index() + 1)
            .max()
            .unwrap_or(0);
        let mut values = vec![0.0; columns];
        for (cols, plan) in step.u_cols.iter().zip(inputs) {
            for (c, &v) in cols.iter().zip(plan) {
                if let Some(slot) = values.get_mut(c.index()) {
                    *slot = v;
                }
            }
        }
        let predicted = self.predicted_at(step.k, step.dense, &values);
        let (robustness, inputs_ok, all_ok) = self.score(step, inputs, &predicted);
        Evaluation {
            predicted,
            robustness,
            inputs_ok,
            all_ok,
        }
    }

    /// The spec on the trajectory of samples `0 .. min(k + Np, end + 1)`: the history up to
    /// `k - 1`, then the plan's inputs, the predicted signals and the forecast; each
    /// requirement judged where the step requires it.
    fn score(
        &self,
        step: &StepView<'_>,
        inputs: &[Vec<f64>],
        predicted: &[PredictedSignal],
    ) -> (Option<f64>, bool, bool) {
        let (k, m) = (step.k, step.m);
        let np = self.dense.horizon();
        let kk = k as usize;
        let len = self.end.map_or(kk + np, |e| (kk + np).min(e as usize + 1));
        let past = |h: &[f64]| h.get(..kk).map(<[f64]>::to_vec).unwrap_or_default();
        let series = |history: &[f64], future: &[f64]| {
            let mut v = past(history);
            v.extend_from_slice(future);
            v.truncate(len);
            v
        };
        let mut signals = Vec::new();
        for ((b, history), plan) in self
            .binding
            .inputs
            .iter()
            .zip(&self.history.applied)
            .zip(inputs)
        {
            signals.push((b.signal, series(history, plan)));
        }
        for ((b, history), p) in self
            .binding
            .predicted
            .iter()
            .zip(&self.history.measured)
            .zip(predicted)
        {
            signals.push((b.signal, series(history, &p.values)));
        }
        for (d, history) in self
            .binding
            .disturbances
            .iter()
            .zip(&self.history.disturbances)
        {
            let forecast = m.forecast.get(d.model).map_or(&[][..], Vec::as_slice);
            signals.push((d.signal, series(history, forecast)));
        }
        let Ok(trace) = Trace::with_len(len, signals) else {
            return (None, false, false);
        };
        let all: Vec<usize> = (0..self.spec.requirements.len()).collect();
        let Ok(verdicts) =
            monitor::evaluate_full(&self.spec, &all, &trace, &MonitorOptions::default())
        else {
            return (None, false, false);
        };
        // Open-ended: every requirement is judged at the current sample and its open pending
        // ones (as the MILP requires it).
        let root = if self.end.is_some() { 0 } else { k };
        let (mut worst, mut inputs_ok, mut all_ok) = (f64::INFINITY, true, true);
        for (index, (v, &input_only)) in verdicts.iter().zip(&self.input_only).enumerate() {
            let pending = step.pending.get(index).map_or(&[][..], Vec::as_slice);
            for &sample in pending.iter().chain(std::iter::once(&root)) {
                let at = sample as usize;
                let rho = v.robustness.get(at).copied().unwrap_or(f64::NEG_INFINITY);
                let sat = v.satisfied.get(at).copied().unwrap_or(false);
                worst = worst.min(rho);
                if input_only {
                    inputs_ok &= sat;
                    all_ok &= sat;
                } else {
                    all_ok &= sat || rho >= -PREDICTED_CHECK_TOL;
                }
            }
        }
        (Some(worst), inputs_ok, all_ok)
    }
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

/// The warning of a plan that Kelley's loop returned at its round limit, if it is one.
fn unconverged(sample: u32, plan: &Plan) -> Option<CostNotConverged> {
    plan.unconverged.map(|rounds| CostNotConverged {
        sample,
        rounds,
        gap: plan.gap.unwrap_or(f64::NAN),
    })
}
