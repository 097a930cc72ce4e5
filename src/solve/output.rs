//! The files of `stlc solve --out DIR` as text: `trajectory.csv` ([`trajectory_csv`]) and
//! `solution.json` ([`SolutionReport`]).

use serde::Serialize;

use super::{Solution, StartMethod, Trajectory};

/// `time_s,<signal>,...` then one line per sample (values in full precision, so that
/// `stlc monitor SPEC --trace trajectory.csv` reproduces the verdicts).
pub fn trajectory_csv(t: &Trajectory) -> String {
    let mut out = String::from("time_s");
    for (name, ..) in &t.signals {
        out.push(',');
        out.push_str(name);
    }
    out.push('\n');
    for (i, time) in t.time_s.iter().enumerate() {
        out.push_str(&time.to_string());
        for (_, _, values) in &t.signals {
            out.push(',');
            out.push_str(&values.get(i).copied().unwrap_or(f64::NAN).to_string());
        }
        out.push('\n');
    }
    out
}

/// One requirement's verdict in `solution.json`.
#[derive(Clone, Debug, Serialize)]
pub struct RequirementReport {
    /// The requirement.
    pub name: String,
    /// The monitor's satisfaction at sample 0.
    pub satisfied: bool,
    /// The monitor's robustness at sample 0.
    pub robustness: f64,
}

/// `solution.json`: what was solved, how it ended, how large and how long.
#[derive(Clone, Debug, Serialize)]
pub struct SolutionReport {
    /// The spec file as given.
    pub spec: String,
    /// The model file as given.
    pub model: String,
    /// `robustness`, `quadratic` or `l1`.
    pub objective: String,
    /// Samples after the initial one.
    pub horizon: usize,
    /// `optimal`, `infeasible` or `solver_limit`.
    pub status: String,
    /// The objective value.
    pub objective_value: Option<f64>,
    /// The MILP's `rho` (robustness objective).
    pub rho: Option<f64>,
    /// The monitor's smallest robustness over the requirements.
    pub robustness: Option<f64>,
    /// Whether the monitor confirms every requirement.
    pub verified: bool,
    /// Per requirement.
    pub requirements: Vec<RequirementReport>,
    /// Binary columns.
    pub binaries: usize,
    /// Columns.
    pub columns: usize,
    /// Rows.
    pub rows: usize,
    /// Nonzero coefficients.
    pub nonzeros: usize,
    /// Binaries of the standard encoding (one per predicate and sample).
    pub standard_binaries: usize,
    /// Seconds to build the MILP.
    pub build_s: f64,
    /// Seconds in the solver.
    pub solve_s: f64,
    /// The start heuristic (`--start smooth|relaxation`): method, seconds (not in
    /// `solve_s`), the start's `rho`, or why none was found.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub start: Option<StartSummary>,
}

/// The start heuristic in `solution.json`.
#[derive(Clone, Debug, Serialize)]
pub struct StartSummary {
    /// The method (`smooth`).
    pub method: StartMethod,
    /// Seconds in the heuristic.
    pub seconds: f64,
    /// The start's `rho`.
    pub rho: Option<f64>,
    /// The candidate's robustness before completion.
    pub candidate: Option<f64>,
    /// Why no start was found.
    pub failure: Option<String>,
}

impl SolutionReport {
    /// The report of `solution` for the given files and objective label.
    pub fn new(
        solution: &Solution,
        spec: String,
        model: String,
        objective: String,
        horizon: usize,
    ) -> Self {
        let s = &solution.stats;
        SolutionReport {
            spec,
            model,
            objective,
            horizon,
            status: solution.status.label().to_owned(),
            objective_value: solution.objective,
            rho: solution.rho,
            robustness: solution.monitor_robustness(),
            verified: solution.verified(),
            requirements: solution
                .verdicts
                .iter()
                .map(|v| RequirementReport {
                    name: v.name.clone(),
                    satisfied: v.satisfied,
                    robustness: v.robustness,
                })
                .collect(),
            binaries: s.binaries,
            columns: s.columns,
            rows: s.rows,
            nonzeros: s.nonzeros,
            standard_binaries: s.predicate_samples,
            build_s: s.build_s,
            solve_s: s.solve_s,
            start: solution.start.as_ref().map(|r| StartSummary {
                method: r.method,
                seconds: r.seconds,
                rho: r.outcome.as_ref().ok().map(|f| f.rho),
                candidate: r.outcome.as_ref().ok().map(|f| f.candidate),
                failure: r.outcome.as_ref().err().map(ToString::to_string),
            }),
        }
    }
}
