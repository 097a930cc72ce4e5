//! The start heuristic of the robustness objective: a built [`OpenLoop`] → a MIP start
//! ([`Start`]), a solution of the whole MILP with a good `rho`, for HiGHS.
//!
//! On stlpy's scenarios HiGHS's root bound is already the optimum and the branch and bound
//! searches for a primal solution (`docs/benchmarks.md`), so a good start could end the
//! search at once. The heuristic, through the solver boundary only:
//! 1. a candidate input sequence: projected gradient ascent on a smooth robustness
//!    ([`StartMethod::Smooth`], `smooth.rs`, `ascent.rs`);
//! 2. completion: the MILP with the inputs fixed (binaries and `rho` follow by propagation);
//! 3. polish: the MILP with the binaries fixed at the completion's values and the inputs free
//!    (an LP): the best `rho` of that discrete pattern;
//! 4. completion and polish again from the polished inputs while `rho` improves.
//!
//! Steps 2 to 4 run with `rho` unbounded below, so that a candidate that misses the spec is
//! repaired rather than rejected; the last polish is on the MILP itself. Any failure is a
//! [`StartError`]; the caller then solves without a start. Tried and dropped (measured in
//! `docs/benchmarks.md`): the LP relaxation's inputs as the candidate, several starting
//! points of the ascent, every sharpness level's point as a candidate, local branching.

mod ascent;
mod error;
pub(crate) mod smooth;

use std::time::{Duration, Instant};

use crate::milp::{self, MilpModel, MilpSolution, SolveOptions, SolveStatus, VarId, VarKind};
use crate::mpc::{Mpc, OpenLoop};

pub use error::StartError;

/// How `stlc solve` looks for a MIP start (robustness objective).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
#[serde(rename_all = "kebab-case")]
pub enum StartMethod {
    /// No start: HiGHS searches alone.
    None,
    /// Gradient ascent on a smooth robustness, completed and polished (the default: it ends
    /// the search at once where it finds the optimum and costs a few percent where it finds
    /// nothing, `docs/benchmarks.md`).
    #[default]
    Smooth,
}

/// The heuristic's whole budget, seconds: the ascent stops and no round starts after it, and
/// each of its HiGHS calls gets at most what is left (and at most the solve's own limit). On
/// stlpy's scenarios it takes 0.01-0.2 s; the budget only bounds a pathological case.
pub const START_BUDGET_S: f64 = 2.0;

/// Rounds of completion and polish at most (step 4). Each round costs two small solves
/// (milliseconds on stlpy's scenarios) and stops as soon as `rho` stops improving.
const MAX_ROUNDS: usize = 20;

/// A round must raise `rho` by more than this (predicate units) to count as an improvement:
/// HiGHS's primal feasibility tolerance (1e-7) times a margin, so that tolerance noise does
/// not keep the rounds going.
const RHO_IMPROVEMENT_TOL: f64 = 1e-6;

/// A MIP start found by [`find`].
#[derive(Clone, Debug)]
pub struct Start {
    /// One value per column of the MILP (integers rounded).
    pub values: Vec<f64>,
    /// Its `rho`.
    pub rho: f64,
    /// The candidate's robustness before completion (the monitor's, declared ranges
    /// included); may be negative: the rounds repair it.
    pub candidate: f64,
    /// Completion and polish rounds done.
    pub rounds: usize,
}

/// Looks for a MIP start of `problem` (built by `mpc` with the robustness objective) by
/// `method`.
pub fn find(mpc: &Mpc, problem: &OpenLoop, method: StartMethod) -> Result<Start, StartError> {
    if method == StartMethod::None {
        return Err(StartError::NotAsked);
    }
    let model = problem.model();
    let rho = problem.encoded().rho.ok_or(StartError::NoRobustness)?;
    let inputs: Vec<VarId> = problem.input_columns().iter().flatten().copied().collect();
    let bounds: Vec<(f64, f64)> = inputs
        .iter()
        .map(|&v| {
            model
                .var(v)
                .map_or((f64::NEG_INFINITY, f64::INFINITY), |v| (v.lo, v.hi))
        })
        .collect();
    let deadline = Instant::now() + Duration::from_secs_f64(START_BUDGET_S);
    let base = SolveOptions {
        mip_start: None,
        ..mpc.open_loop_options()
    };
    let source = mpc.input_source(problem);
    let samples = mpc.settings().horizon + 1;
    let tape = smooth::Tape::new(
        mpc.spec(),
        &source,
        &inputs,
        model.num_vars(),
        samples,
        smooth::Conjuncts::WithRanges,
    )?;
    let ascent = ascent::ascend(&tape, &bounds, deadline);
    // The rounds run with `rho` unbounded below: a candidate that misses the spec still
    // completes to its best discrete pattern, and the rounds may climb from there to
    // `rho >= 0`. This is a relaxation of the MILP: the robust encoding's guarded rows
    // `value - rho >= theta - M (1 - lit)` take `M` from `rho`'s upper bound only.
    let rho_bound = model.var(rho).map_or(f64::INFINITY, |v| v.hi);
    let mut relaxed = model.clone();
    relaxed.set_bounds(rho, f64::NEG_INFINITY, rho_bound);
    let search = Search {
        model,
        relaxed: &relaxed,
        inputs: &inputs,
        bounds: &bounds,
        rho,
        rho_bound,
        base: &base,
        deadline,
    };
    let Some((mut values, start_rho, rounds)) = search.improve(&ascent.u)? else {
        return Err(StartError::NoCandidate {
            robustness: ascent.robustness,
        });
    };
    for (x, var) in values.iter_mut().zip(model.vars()) {
        if var.kind != VarKind::Continuous {
            *x = x.round();
        }
    }
    // HiGHS rejects a start it cannot read, which would fail the solve itself.
    if values.len() != model.num_vars() || values.iter().any(|x| !x.is_finite()) {
        return Err(StartError::Unusable);
    }
    Ok(Start {
        values,
        rho: start_rho,
        candidate: ascent.robustness,
        rounds,
    })
}

/// The models and settings of the rounds.
struct Search<'a> {
    model: &'a MilpModel,
    relaxed: &'a MilpModel,
    inputs: &'a [VarId],
    bounds: &'a [(f64, f64)],
    rho: VarId,
    rho_bound: f64,
    base: &'a SolveOptions,
    deadline: Instant,
}

impl Search<'_> {
    /// The options of a heuristic solve: what is left of the budget, at most the solve's limit.
    fn opts(&self) -> SolveOptions {
        let left = self
            .deadline
            .saturating_duration_since(Instant::now())
            .as_secs_f64();
        SolveOptions {
            time_limit_s: Some(self.base.time_limit_s.map_or(left, |t| t.min(left))),
            ..self.base.clone()
        }
    }

    /// Steps 2 to 4 from the candidate inputs `u`: a solution of the MILP, its `rho` and the
    /// rounds, or `None` when the best pattern found has no trajectory with `rho >= 0`.
    fn improve(&self, u: &[f64]) -> Result<Option<(Vec<f64>, f64, usize)>, StartError> {
        let Some(mut best) = self.complete(u)? else {
            return Ok(None);
        };
        let mut best_rho = value(&best, self.rho);
        let mut rounds = 0;
        while rounds < MAX_ROUNDS
            && best_rho < self.rho_bound - RHO_IMPROVEMENT_TOL
            && Instant::now() < self.deadline
        {
            rounds += 1;
            let Some(polished) = polish(self.relaxed, &best, &self.opts())? else {
                break;
            };
            let polished_rho = value(&polished, self.rho);
            if polished_rho <= best_rho + RHO_IMPROVEMENT_TOL {
                break;
            }
            best = polished;
            best_rho = polished_rho;
            let u: Vec<f64> = self.inputs.iter().map(|&v| value(&best, v)).collect();
            let Some(completed) = self.complete(&u)? else {
                break;
            };
            let completed_rho = value(&completed, self.rho);
            if completed_rho <= best_rho + RHO_IMPROVEMENT_TOL {
                break;
            }
            best = completed;
            best_rho = completed_rho;
        }
        if best_rho < -RHO_IMPROVEMENT_TOL {
            return Ok(None);
        }
        // The start must solve the MILP itself. With `rho >= 0` the relaxed solution does (the
        // two models differ only in `rho`'s lower bound); a `rho` a tolerance below 0 is
        // polished with `rho >= 0`.
        if best_rho >= 0.0 {
            return Ok(Some((best, best_rho, rounds)));
        }
        Ok(polish(self.model, &best, &self.opts())?.map(|v| {
            let rho = value(&v, self.rho);
            (v, rho, rounds)
        }))
    }

    /// Step 2: the relaxed MILP with the inputs fixed at `u` (clamped to their bounds).
    /// `None` when it is infeasible (the inputs leave a declared range).
    fn complete(&self, u: &[f64]) -> Result<Option<Vec<f64>>, StartError> {
        let mut fixed = self.relaxed.clone();
        for ((&v, &x), &(lo, hi)) in self.inputs.iter().zip(u).zip(self.bounds) {
            let x = x.clamp(lo, hi);
            fixed.set_bounds(v, x, x);
        }
        solved(milp::solve(&fixed, &self.opts())?)
    }
}

fn value(values: &[f64], var: VarId) -> f64 {
    values.get(var.index()).copied().unwrap_or(f64::NAN)
}

/// The values of a heuristic solve: `Ok(None)` when it is proven infeasible.
fn solved(sol: MilpSolution) -> Result<Option<Vec<f64>>, StartError> {
    match (sol.status, sol.values) {
        (SolveStatus::Infeasible | SolveStatus::InfeasibleOrUnbounded, _) => Ok(None),
        (_, Some(values)) => Ok(Some(values)),
        (status, None) => Err(StartError::Stopped { status }),
    }
}

/// Step 3: `model` with every integer column fixed at its (rounded) value in `values`.
fn polish(
    model: &MilpModel,
    values: &[f64],
    opts: &SolveOptions,
) -> Result<Option<Vec<f64>>, StartError> {
    let mut fixed = model.clone();
    for (index, (var, &x)) in model.vars().iter().zip(values).enumerate() {
        if var.kind != VarKind::Continuous {
            let x = x.round().clamp(var.lo, var.hi);
            fixed.set_bounds(VarId(u32::try_from(index).unwrap_or(u32::MAX)), x, x);
        }
    }
    solved(milp::solve(&fixed, opts)?)
}
