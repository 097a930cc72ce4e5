//! The HiGHS backend: [`MilpModel`] + [`SolveOptions`] → [`MilpSolution`].
//!
//! This is the only module that sees the `highs` crate. Every call is a `try_` form and every
//! HiGHS failure becomes a [`BackendError`] value; statuses map to our own [`SolveStatus`].

use std::cell::Cell;
use std::ffi::CString;
use std::num::NonZeroU32;
use std::path::Path;

use highs::{ColProblem, HighsModelStatus, Model, Sense as HighsSense, SolvedModel};

use super::error::{BackendError, SolverStage};
use super::model::{MilpModel, Sense, VarId, VarKind};
use super::solver::{MilpSolution, MilpSolver, SolveStatus, validate};

/// `primal_solution_status` value meaning "a feasible primal solution exists" (HiGHS C API
/// `kHighsSolutionStatusFeasible`).
const HIGHS_SOLUTION_FEASIBLE: i64 = 2;

thread_local! {
    /// The `threads` value (0 = HiGHS default) this thread's HiGHS scheduler was started with,
    /// once a solve on this thread has started one.
    static SCHEDULER_THREADS: Cell<Option<u32>> = const { Cell::new(None) };
}

/// Makes the calling thread's HiGHS scheduler fit `threads` (0 = HiGHS default): HiGHS fails a
/// run whose explicit `threads` differs from the size of the scheduler an earlier run on this
/// thread started, so a differing scheduler is shut down first (HiGHS starts a new one).
fn fit_scheduler(threads: u32) {
    let started = SCHEDULER_THREADS.with(Cell::get);
    if threads != 0 && started.is_some_and(|s| s != threads) {
        // SAFETY: no HiGHS run is in progress on this thread (solves here are synchronous), so
        // its scheduler's workers are idle; HiGHS documents this call for exactly this case
        // and the highs crate has no safe wrapper for it. 1 = wait for the workers to stop.
        unsafe { highs_sys::Highs_resetGlobalScheduler(1) };
    }
    if started.is_none() || threads != 0 {
        SCHEDULER_THREADS.with(|s| s.set(Some(threads)));
    }
}

/// Solver options.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SolveOptions {
    /// Wall-clock limit in seconds (HiGHS `time_limit`); `None` = no limit.
    pub time_limit_s: Option<f64>,
    /// Relative MIP gap at which the search stops (HiGHS `mip_rel_gap`); `None` = HiGHS default.
    pub mip_rel_gap: Option<f64>,
    /// A starting point for the MIP search, one value per column (indexed by [`VarId`]).
    pub mip_start: Option<Vec<f64>>,
    /// Primal and integrality feasibility tolerance (HiGHS `primal_feasibility_tolerance` and
    /// `mip_feasibility_tolerance`, defaults 1e-7 and 1e-6); `None` = HiGHS defaults. A guarded
    /// row may be off by up to `M` times the integrality tolerance.
    pub feasibility_tolerance: Option<f64>,
    /// Threads of HiGHS's task scheduler (HiGHS `threads`); `None` = HiGHS default (on this
    /// 2-core machine it starts 2 workers). HiGHS keeps one scheduler per calling thread, sized
    /// by that thread's first solve, and rejects a later solve asking for another size; this
    /// backend therefore resets the calling thread's scheduler when the size asked changes.
    /// `1` solves on the calling thread alone (no workers to compete with rayon's).
    pub threads: Option<NonZeroU32>,
    /// Whether HiGHS presolves the model (HiGHS `presolve` on/off); `None` = HiGHS default
    /// (`choose`, which presolves).
    pub presolve: Option<bool>,
    /// Whether HiGHS runs its feasibility-jump primal heuristic before the root LP (HiGHS
    /// `mip_heuristic_run_feasibility_jump`); `None` = HiGHS default (on). On MILPs with a
    /// handful of binaries its fixed start-up effort costs more than the B&B it saves.
    pub feasibility_jump: Option<bool>,
    /// HiGHS's `random_seed`; `None` = HiGHS default (0). The branch and bound is chaotic (the
    /// node count of one seed is not evidence, `docs/benchmarks.md`), so benchmarks repeat a
    /// solve over seeds.
    pub random_seed: Option<i32>,
}

/// The HiGHS solver, quiet, one fresh HiGHS instance per call.
#[derive(Clone, Copy, Debug, Default)]
pub struct Highs;

impl MilpSolver for Highs {
    fn solve(&self, model: &MilpModel, opts: &SolveOptions) -> Result<MilpSolution, BackendError> {
        solve_with_highs(model, opts)
    }
}

/// A model without columns: decided here, since HiGHS reports such models as "empty".
fn solve_without_columns(model: &MilpModel) -> MilpSolution {
    let feasible = model.rows().iter().all(|r| r.lo <= 0.0 && 0.0 <= r.hi);
    MilpSolution {
        status: if feasible {
            SolveStatus::Optimal
        } else {
            SolveStatus::Infeasible
        },
        objective: feasible.then(|| model.objective().constant_term()),
        values: feasible.then(Vec::new),
        mip_gap: None,
    }
}

fn to_highs(model: &MilpModel) -> Result<Model, BackendError> {
    let mut problem = ColProblem::default();
    let rows: Vec<_> = model
        .rows()
        .iter()
        .map(|r| problem.add_row(r.lo..=r.hi))
        .collect();
    // HiGHS takes the matrix by column: transpose the rows.
    let mut columns: Vec<Vec<(highs::Row, f64)>> = vec![Vec::new(); model.num_vars()];
    for (row, r) in rows.iter().zip(model.rows()) {
        for (var, coef) in r.expr.terms() {
            let Some(column) = columns.get_mut(var.index()) else {
                return Err(BackendError::ForeignColumn {
                    row: r.name.clone(),
                });
            };
            column.push((*row, coef));
        }
    }
    let objective = model.objective();
    for (v, (index, factors)) in model.vars().iter().zip(columns.iter().enumerate()) {
        let cost = u32::try_from(index)
            .map(|i| objective.coef(VarId(i)))
            .unwrap_or(0.0);
        let integer = v.kind != VarKind::Continuous;
        problem.add_column_with_integrality(cost, v.lo..=v.hi, factors, integer);
    }
    let sense = match model.sense() {
        Sense::Minimize => HighsSense::Minimise,
        Sense::Maximize => HighsSense::Maximise,
    };
    problem
        .try_optimise(sense)
        .map_err(|_| BackendError::rejected(SolverStage::PassModel))
}

fn map_status(status: HighsModelStatus) -> Result<SolveStatus, BackendError> {
    use HighsModelStatus as H;
    Ok(match status {
        H::Optimal => SolveStatus::Optimal,
        H::Infeasible => SolveStatus::Infeasible,
        H::Unbounded => SolveStatus::Unbounded,
        H::UnboundedOrInfeasible => SolveStatus::InfeasibleOrUnbounded,
        H::ReachedTimeLimit => SolveStatus::TimeLimit,
        H::ReachedIterationLimit => SolveStatus::IterationLimit,
        H::ReachedSolutionLimit => SolveStatus::SolutionLimit,
        H::ObjectiveBound | H::ObjectiveTarget => SolveStatus::ObjectiveLimit,
        H::ReachedInterrupt | H::ReachedMemoryLimit => SolveStatus::Interrupted,
        H::Unknown => SolveStatus::Unknown,
        H::NotSet
        | H::LoadError
        | H::ModelError
        | H::PresolveError
        | H::SolveError
        | H::PostsolveError
        | H::ModelEmpty => {
            return Err(BackendError::Failed {
                status: status_name(status),
            });
        }
        _ => {
            return Err(BackendError::Failed {
                status: "unrecognised",
            });
        }
    })
}

fn status_name(status: HighsModelStatus) -> &'static str {
    use HighsModelStatus as H;
    match status {
        H::NotSet => "not set",
        H::LoadError => "load error",
        H::ModelError => "model error",
        H::PresolveError => "presolve error",
        H::SolveError => "solve error",
        H::PostsolveError => "postsolve error",
        H::ModelEmpty => "model empty",
        _ => "unexpected",
    }
}

fn apply_options(
    highs: &mut Model,
    model: &MilpModel,
    opts: &SolveOptions,
) -> Result<(), BackendError> {
    if let Some(limit) = opts.time_limit_s {
        highs
            .try_set_option("time_limit", limit)
            .map_err(|_| BackendError::rejected(SolverStage::SetOption("time_limit")))?;
    }
    if let Some(gap) = opts.mip_rel_gap {
        highs
            .try_set_option("mip_rel_gap", gap)
            .map_err(|_| BackendError::rejected(SolverStage::SetOption("mip_rel_gap")))?;
    }
    if let Some(tol) = opts.feasibility_tolerance {
        for name in ["primal_feasibility_tolerance", "mip_feasibility_tolerance"] {
            highs
                .try_set_option(name, tol)
                .map_err(|_| BackendError::rejected(SolverStage::SetOption(name)))?;
        }
    }
    if let Some(threads) = opts.threads {
        let threads = i32::try_from(threads.get()).unwrap_or(i32::MAX);
        highs
            .try_set_option("threads", threads)
            .map_err(|_| BackendError::rejected(SolverStage::SetOption("threads")))?;
    }
    if let Some(presolve) = opts.presolve {
        highs
            .try_set_option("presolve", if presolve { "on" } else { "off" })
            .map_err(|_| BackendError::rejected(SolverStage::SetOption("presolve")))?;
    }
    if let Some(jump) = opts.feasibility_jump {
        let name = "mip_heuristic_run_feasibility_jump";
        highs
            .try_set_option(name, jump)
            .map_err(|_| BackendError::rejected(SolverStage::SetOption(name)))?;
    }
    if let Some(seed) = opts.random_seed {
        highs
            .try_set_option("random_seed", seed)
            .map_err(|_| BackendError::rejected(SolverStage::SetOption("random_seed")))?;
    }
    if let Some(start) = &opts.mip_start {
        if start.len() != model.num_vars() {
            return Err(BackendError::StartLength {
                expected: model.num_vars(),
                found: start.len(),
            });
        }
        highs
            .try_set_solution(Some(start), None, None, None)
            .map_err(|_| BackendError::rejected(SolverStage::SetStart))?;
    }
    Ok(())
}

/// Runs HiGHS on a passed model: the solved model, its status, and whether HiGHS holds a
/// feasible primal solution (a time-limited MIP may have one without being optimal).
fn run(highs: Model) -> Result<(SolvedModel, SolveStatus, bool), BackendError> {
    let solved = highs
        .try_solve()
        .map_err(|_| BackendError::rejected(SolverStage::Run))?;
    let status = map_status(solved.status())?;
    let has_primal = solved
        .int_info_value(c"primal_solution_status")
        .map(|s| s == HIGHS_SOLUTION_FEASIBLE)
        .unwrap_or(false);
    Ok((solved, status, has_primal))
}

fn solve_with_highs(model: &MilpModel, opts: &SolveOptions) -> Result<MilpSolution, BackendError> {
    validate(model)?;
    if model.num_vars() == 0 {
        return Ok(solve_without_columns(model));
    }
    let mut highs = to_highs(model)?;
    apply_options(&mut highs, model, opts)?;
    fit_scheduler(opts.threads.map_or(0, NonZeroU32::get));
    let (solved, status, has_primal) = run(highs)?;
    let (values, objective) = if has_primal {
        let values = solved.get_solution().columns().to_vec();
        let objective = model.objective().eval(&values);
        (Some(values), objective)
    } else {
        (None, None)
    };
    let mip_gap = if model.is_mip() && has_primal {
        solved
            .double_info_value(c"mip_gap")
            .ok()
            .filter(|g| g.is_finite())
    } else {
        None
    };
    Ok(MilpSolution {
        status,
        objective,
        values,
        mip_gap,
    })
}

/// The outcome of solving a model file read by HiGHS itself (LP or MPS, by extension).
#[derive(Clone, Debug, PartialEq)]
pub struct FileSolution {
    /// How the solve ended.
    pub status: SolveStatus,
    /// HiGHS's objective value (objective offset included), if it has a primal solution.
    pub objective: Option<f64>,
    /// Number of columns HiGHS read.
    pub num_cols: usize,
    /// Number of rows HiGHS read.
    pub num_rows: usize,
}

/// Has HiGHS read a model file (`.lp` or `.mps`) and solve it: checks that the files the
/// printers write are what HiGHS understands.
pub fn solve_file(path: &Path) -> Result<FileSolution, BackendError> {
    let c_path = path
        .to_str()
        .and_then(|p| CString::new(p).ok())
        .ok_or_else(|| BackendError::rejected(SolverStage::ReadFile))?;
    let mut highs = Model::try_new(ColProblem::default())
        .map_err(|_| BackendError::rejected(SolverStage::PassModel))?;
    // SAFETY: `highs` owns a live HiGHS instance for the whole call and `c_path` is a valid
    // NUL-terminated string that outlives it; the highs crate has no safe wrapper for
    // `Highs_readModel`.
    let read = unsafe { highs_sys::Highs_readModel(highs.as_mut_ptr(), c_path.as_ptr()) };
    if read == highs_sys::STATUS_ERROR {
        return Err(BackendError::rejected(SolverStage::ReadFile));
    }
    let num_cols = highs.num_cols();
    let num_rows = highs.num_rows();
    let (solved, status, has_primal) = run(highs)?;
    Ok(FileSolution {
        status,
        objective: has_primal.then(|| solved.objective_value()),
        num_cols,
        num_rows,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::milp::model::{LinExpr, Origin};

    /// max x + 2y s.t. x + y <= 3.5, x - y >= 1, x >= 0, y integer >= 0: (2.5, 1), objective 4.5.
    #[test]
    fn solves_a_two_variable_milp() {
        let mut m = MilpModel::new();
        let x = m.add_var(
            "x",
            VarKind::Continuous,
            0.0,
            f64::INFINITY,
            Origin::default(),
        );
        let y = m.add_var("y", VarKind::Integer, 0.0, f64::INFINITY, Origin::default());
        let mut sum = LinExpr::term(x, 1.0);
        sum.add_term(y, 1.0);
        m.add_le("c1", sum, 3.5, Origin::default());
        let mut diff = LinExpr::term(x, 1.0);
        diff.add_term(y, -1.0);
        m.add_ge("c2", diff, 1.0, Origin::default());
        let mut obj = LinExpr::term(x, 1.0);
        obj.add_term(y, 2.0);
        obj.add_constant(10.0);
        m.set_objective(Sense::Maximize, obj);
        let sol = Highs.solve(&m, &SolveOptions::default()).unwrap();
        assert_eq!(sol.status, SolveStatus::Optimal);
        assert!((sol.value(x).unwrap() - 2.5).abs() < 1e-9);
        assert!((sol.value(y).unwrap() - 1.0).abs() < 1e-9);
        assert!((sol.objective.unwrap() - 14.5).abs() < 1e-9);
    }

    #[test]
    fn mip_start_and_options_are_accepted() {
        let mut m = MilpModel::new();
        let x = m.add_var("x", VarKind::Integer, 0.0, 10.0, Origin::default());
        let y = m.add_var("y", VarKind::Binary, 0.0, 1.0, Origin::default());
        let mut sum = LinExpr::term(x, 2.0);
        sum.add_term(y, 3.0);
        m.add_le("cap", sum, 12.5, Origin::default());
        let mut obj = LinExpr::term(x, 1.0);
        obj.add_term(y, 1.5);
        m.set_objective(Sense::Maximize, obj);
        let first = Highs.solve(&m, &SolveOptions::default()).unwrap();
        let opts = SolveOptions {
            time_limit_s: Some(10.0),
            mip_rel_gap: Some(0.0),
            mip_start: first.values.clone(),
            feasibility_tolerance: Some(1e-9),
            threads: NonZeroU32::new(1),
            presolve: Some(false),
            feasibility_jump: Some(false),
            random_seed: Some(3),
        };
        let again = Highs.solve(&m, &opts).unwrap();
        assert_eq!(again.status, SolveStatus::Optimal);
        assert!((again.objective.unwrap() - first.objective.unwrap()).abs() < 1e-9);
        // x = 6, y = 0 (6) beats x = 4, y = 1 (5.5).
        assert!((first.objective.unwrap() - 6.0).abs() < 1e-9);
    }

    #[test]
    fn infeasible_is_a_status() {
        let mut m = MilpModel::new();
        let b = m.add_var("b", VarKind::Binary, 0.0, 1.0, Origin::default());
        m.add_ge("too_much", LinExpr::term(b, 1.0), 2.0, Origin::default());
        let sol = Highs.solve(&m, &SolveOptions::default()).unwrap();
        assert_eq!(sol.status, SolveStatus::Infeasible);
        assert_eq!(sol.values, None);
    }

    #[test]
    fn start_of_wrong_length_is_an_error() {
        let mut m = MilpModel::new();
        m.add_var("b", VarKind::Binary, 0.0, 1.0, Origin::default());
        let opts = SolveOptions {
            mip_start: Some(vec![0.0, 1.0]),
            ..SolveOptions::default()
        };
        assert!(matches!(
            Highs.solve(&m, &opts),
            Err(BackendError::StartLength {
                expected: 1,
                found: 2
            })
        ));
    }

    #[test]
    fn model_without_columns() {
        let mut m = MilpModel::new();
        m.add_ge("false", LinExpr::new(), 1.0, Origin::default());
        let sol = Highs.solve(&m, &SolveOptions::default()).unwrap();
        assert_eq!(sol.status, SolveStatus::Infeasible);
    }
}
