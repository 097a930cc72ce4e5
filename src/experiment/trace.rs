//! The closed-loop record: one [`StepRecord`] per sample, assembled into a [`ClosedLoopTrace`]
//! over named signals (the plant's inputs, outputs, states and disturbances, each a vector in
//! the order of the trace's names), with the per-step statistics of the controller.
//!
//! Sample `k` is time `k h`. At samples `first .. first + K` the controller plans and the plant
//! runs for one period with the input held; sample `first + K` is the last measurement, marked
//! [`StepStatus::Planned`]. With an end time its input is the one the last plan made for it
//! (the spec constrains it, the plant never feels it inside the run); an open-ended
//! controller's plan does not constrain the next sample by every requirement, so there it is
//! NaN (and the monitor repeats the last applied input, [`super::verify::monitor_trace`]).

use serde::Serialize;

pub use crate::mpc::StepStatus;

/// One sample of the closed loop. Every vector is in the order of the trace's names.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct StepRecord {
    /// Sample index `k`.
    pub step: usize,
    /// Time `k h`, seconds.
    pub t_s: f64,
    /// Measured plant state at `t`.
    pub x: Vec<f64>,
    /// The plant's outputs at `t` (with the input applied at `t` for feedthrough; a sample
    /// that applies none uses the last applied input).
    pub y: Vec<f64>,
    /// Inputs applied on `[t, t + h)`; at the final sample the last plan's inputs for it (with
    /// an end time); NaN where there is no plan.
    pub u: Vec<f64>,
    /// Disturbances on `[t, t + h)` (what the plant saw).
    pub w: Vec<f64>,
    /// Outcome of this step's problem.
    pub status: StepStatus,
    /// The cost of the applied plan (the true J, not its outer approximation), if solved.
    pub objective: Option<f64>,
    /// Time spent building the problem (lift, encode, cost), seconds.
    pub build_s: f64,
    /// Time spent in the solver (all relaxations or cut rounds), seconds.
    pub solve_s: f64,
    /// Wall time of the whole `plan` call, seconds (0 at the final sample).
    pub plan_s: f64,
    /// Rows of the final MILP of this step.
    pub rows: usize,
    /// Binary columns of the MILP.
    pub binaries: usize,
    /// Solver calls of this step: QP/LP relaxations (branch and bound) or MILP solves (HiGHS;
    /// cut rounds of the exact cost, 1 for l1).
    pub solves: usize,
    /// Minimum of every output over `[t, t + h]` from the integrator (`None` where the plant
    /// did not run: the final sample, a step without a plan).
    pub y_min_between: Option<Vec<f64>>,
    /// Maximum of every output over `[t, t + h]`, like `y_min_between`.
    pub y_max_between: Option<Vec<f64>>,
    /// The spec's robustness on the applied plan's predicted trajectory (the monitor's, see
    /// [`crate::Decision::predicted_robustness`]).
    pub predicted_robustness: Option<f64>,
    /// What could not be met, at an infeasible or softened step (not in `trace.csv`).
    #[serde(skip)]
    pub infeasibility: Option<crate::mpc::Infeasibility>,
    /// The warning of a step whose `plan` took longer than the sampling period
    /// ([`crate::Decision::overrun`]); `trace.csv` holds it as its `overrun` column.
    pub overrun: Option<crate::mpc::StepOverrun>,
    /// The step's problem in dense form ([`crate::Decision::problem`]; not in `trace.csv`).
    #[serde(skip)]
    pub problem: Option<std::sync::Arc<crate::milp::dense_relax::DenseMiqp>>,
}

impl StepRecord {
    /// Whether the plant ran over this sample's period with its input (the step had a plan,
    /// and it is not the final sample): only then are the between-sample extrema known.
    pub fn applied(&self) -> bool {
        self.y_min_between.is_some()
    }
}

/// A complete closed-loop run over named signals.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ClosedLoopTrace {
    /// Sampling period h, seconds.
    pub period_s: f64,
    /// The plant's input names, in the order of every record's `u`.
    pub input_names: Vec<String>,
    /// The plant's output names (`y`).
    pub output_names: Vec<String>,
    /// The plant's state names (`x`; `x1..x6` for the paper's plant).
    pub state_names: Vec<String>,
    /// The plant's disturbance names (`w`).
    pub disturbance_names: Vec<String>,
    /// The samples, in order.
    pub steps: Vec<StepRecord>,
}

/// Where `name` is in `names`.
fn index(names: &[String], name: &str) -> Option<usize> {
    names.iter().position(|n| n == name)
}

impl ClosedLoopTrace {
    /// Times, seconds.
    pub fn times(&self) -> Vec<f64> {
        self.steps.iter().map(|s| s.t_s).collect()
    }

    /// The position of input `name` in every record's `u`.
    pub fn input_index(&self, name: &str) -> Option<usize> {
        index(&self.input_names, name)
    }

    /// The position of output `name` in every record's `y`.
    pub fn output_index(&self, name: &str) -> Option<usize> {
        index(&self.output_names, name)
    }

    /// The position of state `name` in every record's `x`.
    pub fn state_index(&self, name: &str) -> Option<usize> {
        index(&self.state_names, name)
    }

    /// The position of disturbance `name` in every record's `w`.
    pub fn disturbance_index(&self, name: &str) -> Option<usize> {
        index(&self.disturbance_names, name)
    }

    /// Output `j` at every sample (NaN where missing).
    pub fn output(&self, j: usize) -> Vec<f64> {
        self.steps.iter().map(|s| component(&s.y, j)).collect()
    }

    /// Input `j` at every sample (NaN where there is no plan).
    pub fn input(&self, j: usize) -> Vec<f64> {
        self.steps.iter().map(|s| component(&s.u, j)).collect()
    }

    /// Energy drawn through input `j` over the steps the plant felt, in input-unit hours (kWh
    /// for an input in kW): `sum u_k h / 3600`.
    pub fn energy_hours(&self, j: usize) -> f64 {
        self.steps
            .iter()
            .filter(|s| s.status != StepStatus::Planned)
            .map(|s| component(&s.u, j))
            .filter(|u| u.is_finite())
            .map(|u| u * self.period_s / SECONDS_PER_HOUR)
            .sum()
    }

    /// Smallest value of output `j` between samples over the whole run.
    pub fn y_min_between(&self, j: usize) -> Option<f64> {
        self.steps
            .iter()
            .filter_map(|s| s.y_min_between.as_ref().map(|m| component(m, j)))
            .reduce(f64::min)
    }

    /// The per-step solver times (build + solve) of the steps that planned, seconds.
    pub fn step_times(&self) -> Vec<f64> {
        self.steps
            .iter()
            .filter(|s| s.status != StepStatus::Planned)
            .map(|s| s.build_s + s.solve_s)
            .collect()
    }

    /// The wall times of the `plan` calls, seconds.
    pub fn plan_times(&self) -> Vec<f64> {
        self.steps
            .iter()
            .filter(|s| s.status != StepStatus::Planned)
            .map(|s| s.plan_s)
            .collect()
    }

    /// The steps whose problem was infeasible: softened, or without a plan (policy `stop`).
    pub fn infeasible_steps(&self) -> Vec<usize> {
        self.steps
            .iter()
            .filter(|s| {
                matches!(
                    s.status,
                    StepStatus::Softened { .. } | StepStatus::Infeasible
                )
            })
            .map(|s| s.step)
            .collect()
    }

    /// The steps whose `plan` took longer than the sampling period (their
    /// [`StepRecord::overrun`]).
    pub fn overrun_steps(&self) -> Vec<usize> {
        self.steps
            .iter()
            .filter(|s| s.overrun.is_some())
            .map(|s| s.step)
            .collect()
    }

    /// The steps that were softened.
    pub fn softened_steps(&self) -> Vec<usize> {
        self.steps
            .iter()
            .filter(|s| matches!(s.status, StepStatus::Softened { .. }))
            .map(|s| s.step)
            .collect()
    }

    /// The number of periods the plant ran.
    pub fn applied_steps(&self) -> usize {
        self.steps.iter().filter(|s| s.applied()).count()
    }
}

/// `v[j]`, NaN when absent.
fn component(v: &[f64], j: usize) -> f64 {
    v.get(j).copied().unwrap_or(f64::NAN)
}

const SECONDS_PER_HOUR: f64 = 3600.0;

/// Median, 95th percentile and maximum of a sample (nearest-rank), or `None` when empty.
pub fn distribution(values: &[f64]) -> Option<Distribution> {
    let mut v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let rank = |p: f64| -> f64 {
        // Nearest-rank percentile: the smallest value with at least p of the sample at or below.
        let n = v.len();
        let idx = ((p * n as f64).ceil() as usize).clamp(1, n) - 1;
        v.get(idx).copied().unwrap_or(f64::NAN)
    };
    Some(Distribution {
        median: rank(0.5),
        p95: rank(0.95),
        max: v.last().copied().unwrap_or(f64::NAN),
        total: v.iter().sum(),
        count: v.len(),
    })
}

/// Summary statistics of a set of durations or values.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Distribution {
    /// Median (nearest rank).
    pub median: f64,
    /// 95th percentile (nearest rank).
    pub p95: f64,
    /// Maximum.
    pub max: f64,
    /// Sum.
    pub total: f64,
    /// Number of values.
    pub count: usize,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nearest_rank() {
        let d = distribution(&[3.0, 1.0, 2.0, 4.0]).unwrap();
        assert_eq!(d.median, 2.0);
        assert_eq!(d.p95, 4.0);
        assert_eq!(d.max, 4.0);
        assert_eq!(d.total, 10.0);
        assert!(distribution(&[]).is_none());
    }
}
