//! Trajectory synthesis (`stlc solve`): a checked spec, a [`LinearModel`], an initial state
//! and a horizon → the inputs `u_0 .. u_{T-1}` and the trajectory `0 ..= T` that satisfy the
//! spec, maximising robustness (the default) or minimising the controller's cost, checked
//! by the monitor ([`Solution`]).
//!
//! This is one open-loop plan of the controller core: [`Mpc::new`] binds the spec to the model
//! by name and unit and precomputes the dense prediction, [`Mpc::open_loop_with`] builds the
//! MILP at sample 0 over the whole run (`end` = the horizon; the dynamics as state columns and
//! banded rows by default, [`Formulation`]), [`Mpc::solve_open_loop`] solves it.
//! This module adds the settings of a synthesis problem, the monitor's verdict on the result
//! and the trajectory as a table; it writes no files (the CLI does, `src/cli/solve.rs`).

mod error;
pub mod figure;
pub mod output;
pub mod start;

use std::time::Instant;

use crate::hir::{Role, Spec};
use crate::model::LinearModel;
use crate::monitor::{self, Trace, Verdict};
use crate::mpc::{
    CostKind, CostSettings, Formulation, InfeasibilityPolicy, InputCost, Measurement, Mpc,
    MpcSettings, OpenLoop, OpenLoopObjective, OutputCost, SolverBackend, SolverSettings,
    StepStatus, Tolerance,
};

pub use error::{
    HorizonTooLong, HorizonTooShort, Infeasible, MonitorDisagrees, NoHorizon, SolveError,
    SolveFailure, SolverLimit,
};
pub use start::{Start, StartError, StartMethod};

/// The monitor's robustness may fall short of the MILP's `rho` by this much before the two
/// are said to disagree: HiGHS' primal feasibility tolerance (1e-7) on rows whose big-M
/// constants are up to 1e3 relaxes a predicate by up to ~1e-4 signal units.
pub const RHO_AGREEMENT_TOL: f64 = 1e-3;

/// The robustness a cost objective requires ([`OpenLoopObjective::Cost`]), in the
/// predicates' units: well above the solvers' feasibility tolerances (HiGHS 1e-7, Clarabel
/// 1e-8), so that a cost optimum on a region's boundary is inside it for the monitor, and
/// far below any region's size.
pub const COST_MIN_ROBUSTNESS: f64 = 1e-5;

/// HiGHS' relative MIP gap for synthesis: stlpy's benchmarks (and the baseline script,
/// `scripts/bench-stlpy.py`) use 1e-4.
pub const DEFAULT_MIP_GAP: f64 = 1e-4;

/// The most samples a synthesis problem may have: the controller core's limit
/// ([`crate::mpc::MAX_HORIZON`]), since the problem is built by the core.
pub const MAX_SOLVE_HORIZON: usize = crate::mpc::MAX_HORIZON;

/// What to solve.
#[derive(Clone, Debug, PartialEq)]
pub struct SolveSettings {
    /// Samples after the initial one: inputs `0 .. horizon-1`, trajectory `0 ..= horizon`;
    /// the spec's `end` is `horizon` samples.
    pub horizon: usize,
    /// Robustness or cost.
    pub objective: OpenLoopObjective,
    /// The cost (objective `Cost`): weights on outputs, states and inputs.
    pub cost: CostSettings,
    /// Constant value of each model disturbance over the run, in the model's order.
    pub disturbances: Vec<f64>,
    /// Solver limits and backend.
    pub solver: SolverSettings,
    /// How the dynamics are stated: state columns with banded rows (the default, faster),
    /// or the MPC's dense prediction.
    pub formulation: Formulation,
    /// How to look for a MIP start (robustness objective only; [`start`]).
    pub start: StartMethod,
    /// HiGHS's random seed (`None`: HiGHS's default), for measuring the search over seeds.
    pub seed: Option<i32>,
}

impl Default for SolveSettings {
    fn default() -> Self {
        SolveSettings {
            horizon: 10,
            objective: OpenLoopObjective::Robustness,
            cost: CostSettings::default(),
            disturbances: Vec::new(),
            solver: SolverSettings {
                time_limit_s: 600.0,
                mip_gap: DEFAULT_MIP_GAP,
                backend: SolverBackend::Highs,
                ..SolverSettings::default()
            },
            formulation: Formulation::default(),
            start: StartMethod::default(),
            seed: None,
        }
    }
}

/// The furthest sample the spec's requirements read (0 for a spec of only `always` at
/// sample 0 over no window): the default horizon of a synthesis problem.
pub fn spec_horizon(spec: &Spec) -> usize {
    let furthest = spec
        .requirements
        .iter()
        .map(|r| monitor::horizon(spec, r.formula))
        .max()
        .unwrap_or(0);
    usize::try_from(furthest).unwrap_or(usize::MAX)
}

/// A weight of the cost objective on one signal.
#[derive(Clone, Debug, PartialEq)]
pub struct Weight {
    /// An input, output or state of the spec.
    pub signal: String,
    /// The weight.
    pub weight: f64,
    /// The reference the signal is driven towards (outputs and states; 0 when `None`).
    pub reference: Option<f64>,
}

/// The cost of the cost objective ([`OpenLoopObjective::Cost`]) over the spec's signals:
/// a weight on an input is an input cost, on any other signal an output cost towards its
/// reference. Without weights: weight 1 on every input (the least input effort). The exact
/// quadratic is solved to `exact_tolerance`.
pub fn weighted_cost(
    spec: &Spec,
    kind: CostKind,
    exact_tolerance: Tolerance,
    weights: &[Weight],
) -> CostSettings {
    let is_input = |name: &str| {
        spec.signals
            .iter()
            .any(|s| s.name == name && s.role == Role::Input)
    };
    let mut cost = CostSettings {
        kind,
        exact_tolerance,
        ..CostSettings::default()
    };
    if weights.is_empty() {
        for s in spec.signals.iter().filter(|s| s.role == Role::Input) {
            cost.inputs.push(InputCost {
                input: s.name.clone(),
                weight: 1.0,
            });
        }
    }
    for w in weights {
        if is_input(&w.signal) {
            cost.inputs.push(InputCost {
                input: w.signal.clone(),
                weight: w.weight,
            });
        } else {
            cost.outputs.push(OutputCost {
                signal: w.signal.clone(),
                weight: w.weight,
                reference: w.reference.unwrap_or(0.0),
            });
        }
    }
    cost
}

/// The backend of a synthesis problem: the exact quadratic cost by the controller's branch
/// and bound over Clarabel QPs, everything linear (robustness, l1 cost) by HiGHS.
pub fn backend_for(cost: Option<CostKind>) -> SolverBackend {
    match cost {
        Some(CostKind::Exact) => SolverBackend::BranchAndBound,
        _ => SolverBackend::Highs,
    }
}

/// A solved (or proven infeasible) synthesis problem.
#[derive(Clone, Debug)]
pub struct Solution {
    /// Optimal, infeasible or a solver limit.
    pub status: StepStatus,
    /// Which limit stopped the solver (a solver limit): its time limit, or an iteration limit.
    pub limit: Option<crate::milp::SolveStatus>,
    /// The objective value (robustness objective: `rho`).
    pub objective: Option<f64>,
    /// The MILP's `rho` (robustness objective).
    pub rho: Option<f64>,
    /// The trajectory (present when solved).
    pub trajectory: Option<Trajectory>,
    /// The monitor's verdict on the trajectory, per requirement in source order.
    pub verdicts: Vec<Verdict>,
    /// Problem sizes and times.
    pub stats: ProblemStats,
    /// What the start heuristic did (robustness objective with a start method).
    pub start: Option<StartReport>,
}

/// What the start heuristic did.
#[derive(Clone, Debug, PartialEq)]
pub struct StartReport {
    /// The method.
    pub method: StartMethod,
    /// Seconds in the heuristic (not part of [`ProblemStats::solve_s`]).
    pub seconds: f64,
    /// The start found, or why none was (the solve then went on without one).
    pub outcome: Result<StartFound, StartError>,
}

/// The start the heuristic gave the solve.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StartFound {
    /// Its `rho`.
    pub rho: f64,
    /// The candidate's robustness before completion.
    pub candidate: f64,
}

impl Solution {
    /// Whether a trajectory was found and the monitor confirms every requirement (with the
    /// least-violation objective, a trajectory that violates the spec is found but not
    /// verified).
    pub fn verified(&self) -> bool {
        self.trajectory.is_some()
            && !self.verdicts.is_empty()
            && self.verdicts.iter().all(|v| v.satisfied)
    }

    /// The first requirement the monitor does not confirm: unsatisfied, or robustness below
    /// the MILP's `rho` by more than [`RHO_AGREEMENT_TOL`] (a defect of the encoding).
    pub fn disagreement(&self) -> Option<&Verdict> {
        // Every objective but the least violation requires the spec to hold; that one holds
        // it exactly when its optimal `rho` is not negative.
        let must_hold = self.rho.is_none_or(|rho| rho >= 0.0);
        let rho = self.rho.unwrap_or(f64::NEG_INFINITY);
        self.verdicts
            .iter()
            .find(|v| (must_hold && !v.satisfied) || v.robustness < rho - RHO_AGREEMENT_TOL)
    }

    /// `Ok` when a trajectory was found and the monitor confirms it; else why not: the
    /// problem is infeasible (at `spec`'s requirements), a solver limit (of `settings`) was
    /// hit, or the monitor disagrees with the MILP ([`Solution::disagreement`]). A
    /// least-violation trajectory that violates the spec is `Ok` (its verdicts say so).
    pub fn check(&self, spec: &Spec, settings: &SolveSettings) -> Result<(), SolveFailure> {
        match self.status {
            StepStatus::Optimal => {}
            StepStatus::Infeasible => {
                return Err(Infeasible {
                    horizon: settings.horizon,
                    requirements: spec.requirements.iter().map(|r| r.span).collect(),
                }
                .into());
            }
            _ => {
                return Err(SolverLimit {
                    limit_s: settings.solver.time_limit_s,
                    limit: self.limit,
                }
                .into());
            }
        }
        match self.disagreement() {
            Some(v) => Err(MonitorDisagrees {
                requirement: v.name.clone(),
                robustness: v.robustness,
                rho: self.rho.unwrap_or(f64::NEG_INFINITY),
            }
            .into()),
            None => Ok(()),
        }
    }

    /// The smallest robustness the monitor computed over the requirements.
    pub fn monitor_robustness(&self) -> Option<f64> {
        self.verdicts.iter().map(|v| v.robustness).reduce(f64::min)
    }
}

/// Sizes and times of one synthesis problem.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ProblemStats {
    /// Columns.
    pub columns: usize,
    /// Binary columns.
    pub binaries: usize,
    /// Rows.
    pub rows: usize,
    /// Nonzero coefficients.
    pub nonzeros: usize,
    /// Distinct (predicate, sample) pairs: the binaries of the standard encoding.
    pub predicate_samples: usize,
    /// Seconds from the checked spec to the built MILP (binding, prediction, encoding).
    pub build_s: f64,
    /// Seconds in the solver.
    pub solve_s: f64,
    /// Solver calls.
    pub solves: usize,
}

/// The solved trajectory: one column per spec signal, samples `0 ..= horizon`.
#[derive(Clone, Debug, PartialEq)]
pub struct Trajectory {
    /// Time of each sample, seconds.
    pub time_s: Vec<f64>,
    /// `(signal name, role, values)` in the spec's declaration order.
    pub signals: Vec<(String, Role, Vec<f64>)>,
}

impl Trajectory {
    /// The values of signal `name`.
    pub fn signal(&self, name: &str) -> Option<&[f64]> {
        self.signals
            .iter()
            .find(|(n, ..)| n == name)
            .map(|(_, _, v)| v.as_slice())
    }
}

/// A compiled synthesis problem: the controller it came from and the built MILP.
#[derive(Clone, Debug)]
pub struct Problem {
    mpc: Mpc,
    open_loop: OpenLoop,
    measurement: Measurement,
    compile_s: f64,
    start: StartMethod,
}

impl Problem {
    /// The whole MILP (for `--emit lp|mps`).
    pub fn open_loop(&self) -> &OpenLoop {
        &self.open_loop
    }
}

/// The horizon of a synthesis problem: `given`, else [`spec_horizon`]. Errors: a horizon of
/// 0 ([`NoHorizon`]) or above [`MAX_SOLVE_HORIZON`] ([`HorizonTooLong`]).
pub fn resolve_horizon(spec: &Spec, given: Option<usize>) -> Result<usize, SolveError> {
    let horizon = given.unwrap_or_else(|| spec_horizon(spec));
    check_horizon(horizon)?;
    Ok(horizon)
}

fn check_horizon(horizon: usize) -> Result<(), SolveError> {
    if horizon == 0 {
        return Err(NoHorizon.into());
    }
    if horizon > MAX_SOLVE_HORIZON {
        return Err(HorizonTooLong {
            horizon,
            max: MAX_SOLVE_HORIZON,
        }
        .into());
    }
    Ok(())
}

/// Binds `spec` to `model`, and builds the synthesis problem from `x0`.
///
/// Errors: every binding and setting error of [`Mpc::new`] (a diagnostic at the spec's
/// declaration for a name or unit the model does not have), a state of the wrong length.
pub fn compile(
    spec: &Spec,
    model: LinearModel,
    x0: &[f64],
    settings: &SolveSettings,
) -> Result<Problem, SolveError> {
    let t0 = Instant::now();
    check_horizon(settings.horizon)?;
    if let Some(short) = crate::mpc::short_horizons(spec, settings.horizon)
        .into_iter()
        .next()
    {
        return Err(HorizonTooShort {
            requirement: short.requirement,
            needed: short.needed,
            horizon: settings.horizon,
            at: short.at,
        }
        .into());
    }
    let mpc_settings = MpcSettings {
        horizon: settings.horizon,
        end_s: Some(settings.horizon as f64 * spec.period_s),
        cost: settings.cost.clone(),
        policy: InfeasibilityPolicy::Stop,
        solver: settings.solver.clone(),
        ..MpcSettings::default()
    };
    let mut mpc = Mpc::new(spec, model, mpc_settings)?;
    let measurement = Measurement::constant(x0.to_vec(), &settings.disturbances, settings.horizon);
    let mut open_loop =
        mpc.open_loop_with(&measurement, settings.objective, settings.formulation)?;
    open_loop.set_seed(settings.seed);
    Ok(Problem {
        mpc,
        open_loop,
        measurement,
        compile_s: t0.elapsed().as_secs_f64(),
        start: settings.start,
    })
}

/// Solves a compiled problem and checks the trajectory with the monitor.
pub fn solve_problem(problem: Problem) -> Result<Solution, SolveError> {
    let Problem {
        mpc,
        mut open_loop,
        measurement,
        compile_s,
        start,
    } = problem;
    let start = (start != StartMethod::None
        && open_loop.objective() == OpenLoopObjective::Robustness)
        .then(|| {
            let t = Instant::now();
            let found = start::find(&mpc, &open_loop, start);
            let seconds = t.elapsed().as_secs_f64();
            let outcome = found.map(|s| {
                let found = StartFound {
                    rho: s.rho,
                    candidate: s.candidate,
                };
                open_loop.set_start(s.values);
                found
            });
            StartReport {
                method: start,
                seconds,
                outcome,
            }
        });
    let model = open_loop.model();
    let mut stats = ProblemStats {
        columns: model.num_vars(),
        binaries: model.num_integer_vars(),
        rows: model.num_rows(),
        nonzeros: model.num_nonzeros(),
        predicate_samples: open_loop.encoded().predicate_samples,
        build_s: compile_s,
        ..ProblemStats::default()
    };
    let plan = mpc.solve_open_loop(open_loop)?;
    stats.solve_s = plan.decision.stats.solve_s;
    stats.solves = plan.decision.stats.solves;
    let trajectory = plan
        .decision
        .is_feasible()
        .then(|| trajectory(&mpc, &plan.decision, &measurement));
    let verdicts = match &trajectory {
        Some(t) => check(mpc.spec(), t)?,
        None => Vec::new(),
    };
    Ok(Solution {
        status: plan.decision.status,
        limit: plan.decision.limit,
        objective: plan.decision.objective,
        rho: plan.rho,
        trajectory,
        verdicts,
        stats,
        start,
    })
}

/// Looks for a MIP start of a compiled problem (robustness objective) by `method`, as
/// [`solve_problem`] does with [`SolveSettings::start`]; the problem is left as it is.
pub fn find_start(problem: &Problem, method: StartMethod) -> Result<Start, StartError> {
    start::find(&problem.mpc, &problem.open_loop, method)
}

/// [`compile`] then [`solve_problem`].
pub fn solve(
    spec: &Spec,
    model: LinearModel,
    x0: &[f64],
    settings: &SolveSettings,
) -> Result<Solution, SolveError> {
    solve_problem(compile(spec, model, x0, settings)?)
}

/// The trajectory of a solved decision: predicted signals `0 ..= T`, inputs `0 ..= T` (the
/// plan decides `u_T` too: it moves no state, but the spec reads it at the last sample, and
/// the MILP, the monitor and `trajectory.csv` must see the same value), disturbances at their
/// constant value.
fn trajectory(mpc: &Mpc, decision: &crate::Decision, measurement: &Measurement) -> Trajectory {
    let spec = mpc.spec();
    let len = mpc.settings().horizon + 1;
    let disturbance_names = mpc.disturbance_names();
    let mut signals = Vec::new();
    for signal in &spec.signals {
        let values = match signal.role {
            Role::Input => decision
                .input_names
                .iter()
                .position(|n| *n == signal.name)
                .and_then(|i| decision.planned_inputs.get(i))
                .map(|u| {
                    let mut v = u.clone();
                    let last = v.last().copied().unwrap_or(f64::NAN);
                    v.resize(len, last);
                    v
                }),
            Role::Disturbance => disturbance_names
                .iter()
                .position(|n| *n == signal.name)
                .and_then(|d| measurement.forecast.get(d))
                .and_then(|f| f.first())
                .map(|&w| vec![w; len]),
            _ => decision.prediction(&signal.name).map(<[f64]>::to_vec),
        };
        if let Some(values) = values {
            signals.push((signal.name.clone(), signal.role, values));
        }
    }
    Trajectory {
        time_s: (0..len).map(|i| i as f64 * spec.period_s).collect(),
        signals,
    }
}

/// The monitor's verdict on `t` (every requirement at sample 0).
fn check(spec: &Spec, t: &Trajectory) -> Result<Vec<Verdict>, SolveError> {
    let ids = t
        .signals
        .iter()
        .filter_map(|(name, _, values)| spec.signal_by_name(name).map(|id| (id, values.clone())));
    let trace = Trace::with_len(t.time_s.len(), ids)?;
    Ok(monitor::evaluate(spec, &trace)?)
}
