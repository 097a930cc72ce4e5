//! Why a synthesis problem could not be built or checked.

use miette::Diagnostic;
use thiserror::Error;

use crate::monitor::MonitorError;
use crate::mpc::MpcError;
use crate::span::Span;

/// Why [`super::solve`] failed. An infeasible problem is not an error: it is the status of
/// the [`super::Solution`].
#[derive(Debug, Error, Diagnostic)]
pub enum SolveError {
    /// Binding the spec to the model, a setting, the initial state, encoding or the solver
    /// (the controller core's errors, with their codes and spans).
    #[error(transparent)]
    #[diagnostic(transparent)]
    Core(#[from] MpcError),
    /// The monitor could not evaluate the solved trajectory.
    #[error(transparent)]
    #[diagnostic(transparent)]
    Monitor(#[from] MonitorError),
    /// A requirement reads samples past the trajectory.
    #[error(transparent)]
    #[diagnostic(transparent)]
    HorizonTooShort(#[from] HorizonTooShort),
    /// The requirements read no sample after the first, and no horizon was given.
    #[error(transparent)]
    #[diagnostic(transparent)]
    NoHorizon(#[from] NoHorizon),
    /// The horizon is above [`super::MAX_SOLVE_HORIZON`].
    #[error(transparent)]
    #[diagnostic(transparent)]
    HorizonTooLong(#[from] HorizonTooLong),
}

/// Why a solved problem is not a trajectory the spec holds on ([`super::Solution::check`]):
/// the outcomes that are not errors of [`super::solve`] but are failures to the CLI's exit
/// code and to Python's `strict=True`.
#[derive(Debug, Error, Diagnostic)]
pub enum SolveFailure {
    /// The problem is proven infeasible.
    #[error(transparent)]
    #[diagnostic(transparent)]
    Infeasible(#[from] Infeasible),
    /// The solver stopped at a limit without a proven optimum.
    #[error(transparent)]
    #[diagnostic(transparent)]
    SolverLimit(#[from] SolverLimit),
    /// The monitor does not confirm the solved trajectory.
    #[error(transparent)]
    #[diagnostic(transparent)]
    MonitorDisagrees(#[from] MonitorDisagrees),
}

/// A requirement whose window reaches past the trajectory: the MILP would take the missing
/// samples as satisfied and the monitor would judge a clipped window, so "satisfied" would
/// say nothing.
///
/// `spec dwell = always[0 s, 30 s] (h2 >= 15 cm);` at `period 5 s` with `--horizon 5`.
#[derive(Debug, Error, Diagnostic)]
#[error(
    "requirement `{requirement}` reads {needed} samples ahead, past the trajectory of {horizon} samples"
)]
#[diagnostic(
    code(stlc::solve::horizon_too_short),
    help(
        "give `--horizon {needed}` or more (`horizon=` in Python), or leave it out for the spec's own horizon"
    )
)]
pub struct HorizonTooShort {
    /// The requirement.
    pub requirement: String,
    /// The samples it reads after sample 0.
    pub needed: u64,
    /// The horizon given.
    pub horizon: usize,
    /// The requirement's declaration.
    #[label("reads up to sample {needed}")]
    pub at: Span,
}

/// No input sequence within the declared ranges satisfies the spec from `x0`.
///
/// `spec goal = eventually[0 s, 3 s] (px >= 9);` from `px = 0` with `|u| <= 0.5`.
#[derive(Debug, Error, Diagnostic)]
#[error("no trajectory of {horizon} steps from the initial state satisfies the spec")]
#[diagnostic(
    code(stlc::solve::infeasible),
    help(
        "the MILP is proven infeasible: try a longer horizon (`--horizon`), another initial state (`--x0`), wider input \
         or output ranges, or drop a requirement to find the conflict"
    )
)]
pub struct Infeasible {
    /// The horizon.
    pub horizon: usize,
    /// The requirements.
    #[label(collection, "required here")]
    pub requirements: Vec<Span>,
}

/// The solver stopped at a limit without a proven optimum.
#[derive(Debug, Error, Diagnostic)]
#[error("the solver stopped at {} without a proven optimum", self.which())]
#[diagnostic(
    code(stlc::solve::solver_limit),
    help("raise the time limit (`--time-limit`), or accept a larger gap (`--mip-gap`)")
)]
pub struct SolverLimit {
    /// The time limit.
    pub limit_s: f64,
    /// The limit it stopped at ([`crate::solve::Solution::limit`]); `None` when unknown.
    pub limit: Option<crate::milp::SolveStatus>,
}

impl SolverLimit {
    /// The limit in words: the time limit with its value, or the other limit by name.
    fn which(&self) -> String {
        use crate::milp::SolveStatus;
        match self.limit {
            Some(SolveStatus::TimeLimit) => format!("its time limit ({} s)", self.limit_s),
            Some(other) if other.is_limit() => format!("its {other}"),
            _ => format!("its limit ({} s)", self.limit_s),
        }
    }
}

/// The monitor does not confirm a solved trajectory: a defect of the encoding.
#[derive(Debug, Error, Diagnostic)]
#[error(
    "the monitor does not confirm the solved trajectory (requirement `{requirement}`, robustness {robustness}, MILP rho {rho})"
)]
#[diagnostic(
    code(stlc::solve::monitor_disagrees),
    help("this is a bug in stlc's encoding; please report it with the spec and the model")
)]
pub struct MonitorDisagrees {
    /// The requirement.
    pub requirement: String,
    /// The monitor's robustness.
    pub robustness: f64,
    /// The MILP's rho.
    pub rho: f64,
}

/// A spec whose requirements read no sample after the first, and no horizon given.
#[derive(Debug, Error, Diagnostic)]
#[error("the spec has no horizon to solve over")]
#[diagnostic(
    code(stlc::solve::no_horizon),
    help("give a horizon in samples (`--horizon T`, `horizon=` in Python)")
)]
pub struct NoHorizon;

/// A horizon above the limit of one synthesis problem.
///
/// `stlc solve spec.stl --horizon 5000`.
#[derive(Debug, Error, Diagnostic)]
#[error("`--horizon {horizon}` is above the limit of {max} samples")]
#[diagnostic(
    code(stlc::solve::horizon),
    help("give a smaller `--horizon` (`horizon=` in Python)")
)]
pub struct HorizonTooLong {
    /// The horizon given.
    pub horizon: usize,
    /// The limit, [`super::MAX_SOLVE_HORIZON`].
    pub max: usize,
}
