//! The closed-loop record: one [`StepRecord`] per sample, assembled into a [`ClosedLoopTrace`].
//!
//! Sample `k` is time `k h`. At samples `0..K` (K = end / h) the controller solves a MILP and the
//! plant runs for one period with the input held; sample `K` is the last measurement. The input
//! at sample `K` is the one the last MILP planned for it (the spec constrains it, the plant never
//! feels it inside the run): it is marked `planned` in the trace.

use serde::Serialize;

pub use crate::mpc::StepStatus;

/// One sample of the closed loop.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct StepRecord {
    /// Sample index `k`.
    pub step: usize,
    /// Time `k h`, seconds.
    pub t_s: f64,
    /// Measured plant state at `t`.
    pub x: Vec<f64>,
    /// Measured output at `t`.
    pub y: f64,
    /// Input applied on `[t, t + h)` (at the final sample: the last plan's input).
    pub u: f64,
    /// Disturbance on `[t, t + h)`.
    pub w: f64,
    /// Outcome of this step's MILP.
    pub status: StepStatus,
    /// The cost of the applied plan (the true J, not its outer approximation), if solved.
    pub objective: Option<f64>,
    /// Time spent building the MILP (lift, encode, cost), seconds.
    pub build_s: f64,
    /// Time spent in HiGHS (all cut rounds), seconds.
    pub solve_s: f64,
    /// Rows of the final MILP of this step.
    pub rows: usize,
    /// Binary columns of the MILP.
    pub binaries: usize,
    /// Solver calls of this step: QP/LP relaxations (branch and bound) or MILP solves (HiGHS;
    /// cut rounds of the exact cost, 1 for l1).
    pub solves: usize,
    /// Minimum of the output over `[t, t + h]` from the integrator (`None` at the final sample).
    pub y_min_between: Option<f64>,
    /// The spec's robustness on the applied plan's predicted trajectory (the monitor's, see
    /// [`crate::Decision::predicted_robustness`]).
    pub predicted_robustness: Option<f64>,
    /// What could not be met, at an infeasible or softened step (not in `trace.csv`).
    #[serde(skip)]
    pub infeasibility: Option<crate::mpc::Infeasibility>,
}

/// A complete closed-loop run.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ClosedLoopTrace {
    /// Sampling period h, seconds.
    pub period_s: f64,
    /// Plant state names, in order (`x1..x6`).
    pub state_names: Vec<String>,
    /// The samples, in order, starting at 0.
    pub steps: Vec<StepRecord>,
}

impl ClosedLoopTrace {
    /// Output samples.
    pub fn outputs(&self) -> Vec<f64> {
        self.steps.iter().map(|s| s.y).collect()
    }

    /// Input samples.
    pub fn inputs(&self) -> Vec<f64> {
        self.steps.iter().map(|s| s.u).collect()
    }

    /// Times, seconds.
    pub fn times(&self) -> Vec<f64> {
        self.steps.iter().map(|s| s.t_s).collect()
    }

    /// Energy drawn by the heat pump over the applied steps, in input-unit hours
    /// (kWh for an input in kW): `sum u_k h / 3600` over the steps the plant felt.
    pub fn energy(&self) -> f64 {
        self.steps
            .iter()
            .filter(|s| s.status != StepStatus::Planned && s.u.is_finite())
            .map(|s| s.u * self.period_s / SECONDS_PER_HOUR)
            .sum()
    }

    /// Smallest output between samples over the whole run.
    pub fn y_min_between(&self) -> Option<f64> {
        self.steps
            .iter()
            .filter_map(|s| s.y_min_between)
            .reduce(f64::min)
    }

    /// The per-step wall times (build + solve) of the steps that solved a MILP, seconds.
    pub fn step_times(&self) -> Vec<f64> {
        self.steps
            .iter()
            .filter(|s| s.status != StepStatus::Planned)
            .map(|s| s.build_s + s.solve_s)
            .collect()
    }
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
