//! Why the start heuristic found no start. Never an error of the solve: the problem is then
//! solved without a start.

use miette::Diagnostic;
use thiserror::Error;

use crate::milp::SolveStatus;

/// Why [`super::find`] gave no start.
#[derive(Clone, Debug, Error, Diagnostic, PartialEq)]
pub enum StartError {
    /// The smooth robustness would need more operations than the heuristic allows.
    #[error("the smooth robustness would exceed {limit} operations")]
    #[diagnostic(code(stlc::solve::start::too_large))]
    TapeTooLarge {
        /// The limit.
        limit: usize,
    },
    /// A signal's sample is not affine in the inputs alone.
    #[error("signal `{signal}` is not affine in the inputs")]
    #[diagnostic(code(stlc::solve::start::not_affine))]
    NotAffineInInputs {
        /// The signal.
        signal: String,
    },
    /// A signal has no value at a sample the spec reads.
    #[error("signal `{signal}` has no value at sample {sample}")]
    #[diagnostic(code(stlc::solve::start::missing_sample))]
    MissingSample {
        /// The signal.
        signal: String,
        /// The sample.
        sample: usize,
    },
    /// A formula read before its operands were built (the HIR arena's order is broken).
    #[error("formula #{id} is read before it is built")]
    #[diagnostic(code(stlc::solve::start::unordered_formula))]
    UnorderedFormula {
        /// The formula id.
        id: u32,
    },
    /// No start was asked for ([`super::StartMethod::None`]).
    #[error("no start was asked for")]
    #[diagnostic(code(stlc::solve::start::not_asked))]
    NotAsked,
    /// The model has no robustness column (not the robustness objective).
    #[error("the problem has no robustness column")]
    #[diagnostic(code(stlc::solve::start::no_robustness))]
    NoRobustness,
    /// No candidate input sequence completes to a solution of the MILP: every candidate
    /// violates the spec or a declared range.
    #[error("no candidate input sequence satisfies the spec (best robustness {robustness})")]
    #[diagnostic(code(stlc::solve::start::no_candidate))]
    NoCandidate {
        /// The candidate's robustness (the monitor's, declared ranges included).
        robustness: f64,
    },
    /// A heuristic solve stopped without a solution.
    #[error("a heuristic solve stopped without a solution")]
    #[diagnostic(code(stlc::solve::start::stopped))]
    Stopped {
        /// The status.
        status: SolveStatus,
    },
    /// The start has a non-finite value or the wrong length (HiGHS would reject it).
    #[error("the start has a non-finite value")]
    #[diagnostic(code(stlc::solve::start::unusable))]
    Unusable,
    /// HiGHS failed on a heuristic solve.
    #[error(transparent)]
    #[diagnostic(code(stlc::solve::start::solver))]
    Solver(#[from] crate::milp::BackendError),
}
