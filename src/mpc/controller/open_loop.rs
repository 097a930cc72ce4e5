//! One open-loop plan from sample 0 over the whole run: trajectory synthesis (`stlc solve`,
//! [`crate::solve`]) is the controller's first step with nothing measured before it, the
//! horizon covering the run, and either the robust encoding's `rho` or the controller's cost
//! as the objective. Same binding, same dense prediction, same encoder and cost as
//! [`Mpc::plan`]; what differs is the objective and that the declared ranges of predicted
//! signals are constraints ([`super::step_problem::bound_prediction`]).

use std::time::Instant;

use nalgebra::DVector;

use crate::milp::{
    self, Encoded, Encoding, LinExpr, MilpModel, RobustGoal, Sense, SolveOptions, SolveStatus,
    VarId,
};
use crate::mpc::binding::Measure;
use crate::mpc::decision::{Decision, Measurement, SolveStats, StepStatus};
use crate::mpc::error::MpcError;
use crate::mpc::predict::StepSource;
use crate::mpc::step::{Cost, Plan, StepSolution, WarmPoints, add_cost, solve_plan};

use super::Mpc;
use super::decide::StepView;
use super::step_problem::{BuildOptions, StepProblem};
use crate::mpc::sparse::Formulation;

/// What an open-loop plan optimises.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub enum OpenLoopObjective {
    /// Maximise the robust encoding's `rho` (a lower bound on the robustness of every
    /// requirement at sample 0), subject to `rho >= 0`: the spec must hold.
    #[default]
    Robustness,
    /// Maximise `rho` with no bound below: the least-violating trajectory when the spec
    /// cannot hold (stlpy's `hard_constraint=False`); the same optimum as `Robustness` when it
    /// can.
    LeastViolation,
    /// Minimise the controller's cost ([`crate::MpcSettings::cost`]) subject to the spec
    /// holding with robustness at least `min_robustness` (robust encoding, `rho` bounded
    /// below): a cost optimum lies on a region's boundary, where solver tolerances would
    /// leave it a hair outside for the monitor.
    Cost {
        /// The smallest robustness required, in the predicates' units.
        min_robustness: f64,
    },
}

/// A built open-loop problem: the whole MILP (the dynamics as rows over state columns, or
/// folded into the dense prediction; the spec, the bounds, the objective), ready to print or
/// solve.
#[derive(Clone, Debug)]
pub struct OpenLoop {
    step: StepProblem,
    objective: OpenLoopObjective,
    /// The cost terms (objective `Cost`); the l1 form is already in the model, the exact
    /// form's squares are not.
    cost: Option<Cost>,
    build_s: f64,
    /// The lifted initial state and the measurement (the decision reports sample 0 from them).
    z0: DVector<f64>,
    measurement: Measurement,
    /// A MIP start for the robustness objective, one value per column ([`OpenLoop::set_start`]).
    start: Option<Vec<f64>>,
    /// HiGHS's random seed ([`OpenLoop::set_seed`]).
    seed: Option<i32>,
}

impl OpenLoop {
    /// Gives the robustness objective's MILP solve a starting solution, one value per column
    /// of [`OpenLoop::model`] (HiGHS checks it and ignores an infeasible one).
    pub fn set_start(&mut self, values: Vec<f64>) {
        self.start = Some(values);
    }

    /// Sets HiGHS's random seed for the solve (`None`: HiGHS's default).
    pub fn set_seed(&mut self, seed: Option<i32>) {
        self.seed = seed;
    }

    /// Per input: the columns `u_0 .. u_{Np-1}`.
    pub fn input_columns(&self) -> &[Vec<VarId>] {
        &self.step.u_cols
    }

    /// The MILP: for the exact quadratic cost, without its squares (the solve adds them, as
    /// branch and bound objective or tangent cuts).
    pub fn model(&self) -> &MilpModel {
        &self.step.model
    }

    /// What the encoder added: the robustness column, sizes per requirement, big-M range.
    pub fn encoded(&self) -> &Encoded {
        &self.step.encoded
    }

    /// The objective.
    pub fn objective(&self) -> OpenLoopObjective {
        self.objective
    }

    /// Seconds spent building the problem.
    pub fn build_s(&self) -> f64 {
        self.build_s
    }
}

/// The solution of an open-loop problem.
#[derive(Clone, Debug)]
pub struct OpenLoopPlan {
    /// Status, objective, planned inputs `0 .. Np-1`, predicted signals `0 ..= Np`, sizes
    /// and times, as for one step of [`Mpc::plan`].
    pub decision: Decision,
    /// The optimal `rho` (objective `Robustness`, solved).
    pub rho: Option<f64>,
}

impl Mpc {
    /// Builds the open-loop problem from the measurement `m` at sample 0: inputs over the
    /// horizon, the spec over the sparse prediction (state columns and dynamics rows,
    /// [`Formulation::Sparse`]), declared ranges of predicted signals as constraints, and the
    /// objective. The controller forgets any run ([`Mpc::reset`]) and records `m` as sample
    /// 0, whose values the plan reports.
    pub fn open_loop(
        &mut self,
        m: &Measurement,
        objective: OpenLoopObjective,
    ) -> Result<OpenLoop, MpcError> {
        self.open_loop_with(m, objective, Formulation::default())
    }

    /// [`Mpc::open_loop`] with the dynamics stated as `formulation` says.
    pub fn open_loop_with(
        &mut self,
        m: &Measurement,
        objective: OpenLoopObjective,
        formulation: Formulation,
    ) -> Result<OpenLoop, MpcError> {
        let t0 = Instant::now();
        self.reset();
        self.check_measurement(0, m)?;
        let z0 = self.lift(&m.state)?;
        self.record_measurement(m, &z0);
        let encoding = match objective {
            OpenLoopObjective::Robustness => Encoding::Robust(RobustGoal::AtLeast(0.0)),
            // The encoder sets the objective.
            OpenLoopObjective::LeastViolation => Encoding::Robust(RobustGoal::Maximize),
            OpenLoopObjective::Cost { min_robustness } => {
                Encoding::Robust(RobustGoal::AtLeast(min_robustness))
            }
        };
        let opts = BuildOptions {
            encoding,
            bound_predictions: true,
            formulation,
            input_at_end: true,
        };
        let mut step = self.build_with(0, &z0, m, &self.program, self.pseudo, &opts)?;
        let cost = match objective {
            OpenLoopObjective::Robustness => {
                if let Some(rho) = step.encoded.rho {
                    step.model
                        .set_objective(Sense::Maximize, LinExpr::term(rho, 1.0));
                }
                None
            }
            OpenLoopObjective::LeastViolation => None,
            OpenLoopObjective::Cost { .. } => Some(add_cost(
                &mut step.model,
                &self.cost,
                &step.signals,
                &step.u_cols,
                &[],
                0,
            )),
        };
        Ok(OpenLoop {
            step,
            objective,
            cost,
            build_s: t0.elapsed().as_secs_f64(),
            z0,
            measurement: m.clone(),
            start: None,
            seed: None,
        })
    }

    /// The signals of `problem` as the encoder would read them over the dense prediction:
    /// inputs as their columns, predicted signals as affine expressions in the input columns
    /// alone, disturbances as their forecast, sample 0 as measured. A start heuristic
    /// evaluates robustness as a function of the inputs through it (`crate::solve`): the step
    /// model's signal table ([`Mpc::signal_plans`]) without its state and range columns.
    pub(crate) fn input_source(&self, problem: &OpenLoop) -> StepSource {
        let u_cols = &problem.step.u_cols;
        let z0 = &problem.z0;
        let predicted = self
            .dense
            .expressions(z0, u_cols, &problem.measurement.forecast);
        let signals: Vec<(Option<LinExpr>, Vec<LinExpr>)> = self
            .binding
            .predicted
            .iter()
            .zip(predicted)
            .map(|(b, exprs)| {
                let current = matches!(b.measure, Measure::Feedthrough)
                    .then(|| self.dense.current(b.index, z0, u_cols));
                (current, exprs)
            })
            .collect();
        let forecast = &problem.measurement.forecast;
        let plans = self.signal_plans(self.program.signals.len(), u_cols, forecast, &signals);
        StepSource { k: 0, plans }
    }

    /// The HiGHS options of an open-loop solve (the controller's: one thread, its time limit
    /// and gap, feasibility jump off).
    pub(crate) fn open_loop_options(&self) -> SolveOptions {
        self.solve_options()
    }

    /// Solves an open-loop problem built by [`Mpc::open_loop`]: the robustness objective by
    /// one HiGHS MILP solve, the cost as a controller step does (branch and bound over
    /// Clarabel relaxations for the exact quadratic, or HiGHS, by the settings' backend).
    /// Infeasibility and limits are statuses of the decision, not errors.
    pub fn solve_open_loop(&self, problem: OpenLoop) -> Result<OpenLoopPlan, MpcError> {
        let OpenLoop {
            mut step,
            cost,
            build_s,
            z0,
            measurement,
            start,
            seed,
            ..
        } = problem;
        let m = &measurement;
        let t1 = Instant::now();
        let highs = SolveOptions {
            random_seed: seed,
            ..self.solve_options()
        };
        let (outcome, rho) = match cost {
            // Robustness objective: one MILP.
            None => {
                let opts = SolveOptions {
                    mip_start: start,
                    ..highs.clone()
                };
                let solve = |model: &MilpModel| {
                    milp::solve(model, &opts).map_err(|source| MpcError::Solver { step: 0, source })
                };
                let sol = solve(&step.model)?;
                let rho = step
                    .encoded
                    .rho
                    .and_then(|r| sol.values.as_ref()?.get(r.index()).copied());
                match (sol.status, sol.values) {
                    (SolveStatus::Optimal, Some(values)) => (
                        StepSolution::Solved(Plan {
                            cost: sol.objective.unwrap_or(f64::NAN),
                            values,
                            solves: 1,
                            gap: None,
                            unconverged: None,
                            problem: None,
                            record_s: 0.0,
                        }),
                        rho,
                    ),
                    (SolveStatus::Infeasible, _) => (StepSolution::Infeasible { solves: 1 }, None),
                    // `rho` is bounded by every finite window's robustness, so an unbounded
                    // objective means no requirement constrains it: each holds vacuously (an
                    // empty window), with robustness +inf as the monitor says. HiGHS may not
                    // tell unbounded from infeasible; the same rows without the objective
                    // decide it, and give a trajectory.
                    (SolveStatus::Unbounded | SolveStatus::InfeasibleOrUnbounded, _) => {
                        let mut feasibility = step.model.clone();
                        feasibility.set_objective(Sense::Minimize, LinExpr::default());
                        let sol = solve(&feasibility)?;
                        match (sol.status, sol.values) {
                            (SolveStatus::Optimal, Some(values)) => (
                                StepSolution::Solved(Plan {
                                    cost: f64::INFINITY,
                                    values,
                                    solves: 2,
                                    gap: None,
                                    unconverged: None,
                                    problem: None,
                                    record_s: 0.0,
                                }),
                                Some(f64::INFINITY),
                            ),
                            (SolveStatus::Infeasible, _) => {
                                (StepSolution::Infeasible { solves: 2 }, None)
                            }
                            (status, _) => (StepSolution::Limit { solves: 2, status }, None),
                        }
                    }
                    (status, _) => (StepSolution::Limit { solves: 1, status }, None),
                }
            }
            Some(cost) => {
                // No warm start: an open-loop plan has no previous plan.
                let backend = self.backend(highs);
                let record = self.settings.solver.record_problems;
                let mut warm = WarmPoints::default();
                let outcome = solve_plan(
                    &mut step.model,
                    cost,
                    &backend,
                    &self.budget,
                    record,
                    &mut warm,
                    0,
                )?;
                // `rho` is only bounded below here: its value means nothing.
                (outcome, None)
            }
        };
        let stats = |solves| SolveStats {
            build_s,
            solve_s: t1.elapsed().as_secs_f64(),
            rows: step.model.num_rows(),
            binaries: step.model.num_integer_vars(),
            solves,
        };
        // The problem's own prediction is in state columns: the monitor scores the plan on
        // the dense one.
        let (dense_cols, dense) = self.dense_prediction(0, &z0, m);
        let view = StepView {
            k: 0,
            m,
            u_cols: &dense_cols,
            dense: &dense,
            pending: &[],
        };
        let decision = match outcome {
            StepSolution::Solved(plan) => {
                let stats = stats(plan.solves);
                let solved = Some((&plan, &step));
                self.decision(&view, StepStatus::Optimal, solved, None, stats)
            }
            StepSolution::Infeasible { solves } => {
                self.decision(&view, StepStatus::Infeasible, None, None, stats(solves))
            }
            StepSolution::Limit { solves, status } => {
                let mut d =
                    self.decision(&view, StepStatus::SolverLimit, None, None, stats(solves));
                d.limit = Some(status);
                d
            }
        };
        let rho = rho.filter(|_| decision.is_feasible());
        Ok(OpenLoopPlan { decision, rho })
    }
}
