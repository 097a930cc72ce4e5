//! The feasibility sweep (the paper's Table 2): compiled experiments, one per value of the
//! swept parameter, × initial temperatures → one [`SweepCell`] per pair, run in parallel.
//!
//! Each cell runs the closed loop with the `soften` policy, so that an infeasible step does not
//! end the run: (a) `k0_feasible` is "the MILP of step 0 is feasible", (b) `loop_feasible`
//! "every step's MILP was feasible", (c) `plant_satisfied` "the monitor says the plant trace
//! satisfies every requirement".

use std::time::Instant;

use rayon::prelude::*;

use super::closed_loop::Termination;
use super::error::ExperimentError;
use super::run::Experiment;
use super::table::SweepCell;
use super::verify::verify;
use crate::mpc::StepStatus;

/// Runs one cell: the closed loop of `exp` from `x0` in every component.
pub fn run_cell(exp: &Experiment, x0: f64, param: f64) -> Result<SweepCell, ExperimentError> {
    let started = Instant::now();
    let outcome = exp.run(&vec![x0; exp.simulated().as_dyn().states().len()])?;
    let solved: Vec<_> = outcome
        .trace
        .steps
        .iter()
        .filter(|s| s.status != StepStatus::Planned)
        .collect();
    let k0_feasible = solved
        .first()
        .is_some_and(|s| s.status == StepStatus::Optimal);
    let complete = outcome.termination == Termination::HorizonReached;
    let loop_feasible = complete && solved.iter().all(|s| s.status == StepStatus::Optimal);
    let plant_satisfied = complete
        && verify(exp.spec(), &outcome.trace, false)?
            .iter()
            .all(|v| v.satisfied);
    Ok(SweepCell {
        x0,
        param,
        k0_feasible,
        loop_feasible,
        plant_satisfied,
        time_s: started.elapsed().as_secs_f64(),
    })
}

/// Runs every (experiment, x0) cell in parallel; `on_cell` is called after each (for a
/// progress bar). Cells come back ordered by x0, then by parameter value.
pub fn run_sweep(
    experiments: &[(f64, Experiment)],
    x0s: &[f64],
    on_cell: &(dyn Fn() + Sync),
) -> Result<Vec<SweepCell>, ExperimentError> {
    let jobs: Vec<(f64, &(f64, Experiment))> = x0s
        .iter()
        .flat_map(|&x0| experiments.iter().map(move |e| (x0, e)))
        .collect();
    jobs.par_iter()
        .map(|(x0, (param, exp))| {
            let cell = run_cell(exp, *x0, *param);
            on_cell();
            cell
        })
        .collect()
}
