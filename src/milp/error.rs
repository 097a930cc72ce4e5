//! The errors of the MILP pass: [`EncodeError`] (encoding, codes `stlc::lower::*`) and
//! [`BackendError`] (the solver backends, codes `stlc::milp::*`).

use miette::Diagnostic;
use thiserror::Error;

use crate::span::Span;

/// Why a spec could not be encoded for a given trajectory source.
#[derive(Debug, Error, Diagnostic, Clone, PartialEq)]
pub enum EncodeError {
    /// A big-M constant needs a finite bound that does not exist.
    #[error(transparent)]
    #[diagnostic(transparent)]
    UnboundedSignal(#[from] UnboundedSignal),
    /// The robustness of a requirement has no finite upper bound.
    #[error(transparent)]
    #[diagnostic(transparent)]
    UnboundedRobustness(#[from] UnboundedRobustness),
    /// The trajectory source has no value for a sample the spec needs.
    #[error(transparent)]
    #[diagnostic(transparent)]
    MissingSample(#[from] MissingSample),
}

/// `spec p = eventually[0 s, 60 s] (speed < 3);` with `output speed;` (no range): the
/// disjunction needs a big-M from the range of `speed`.
#[derive(Debug, Error, Diagnostic, Clone, PartialEq)]
#[error("signal `{signal}` has no declared range, so `{column}` has no finite bound")]
#[diagnostic(
    code(stlc::lower::unbounded_signal),
    help("declare one, e.g. `{role} {signal} in [lo, hi];`; big-M constants are derived from it")
)]
pub struct UnboundedSignal {
    /// The signal without a range.
    pub signal: String,
    /// Its role keyword (`input`, `output`, ...), for the help text.
    pub role: &'static str,
    /// The unbounded column (`speed_3`).
    pub column: String,
    /// The predicate whose big-M needs the bound.
    #[label(primary, "this predicate needs a finite bound on `{signal}`")]
    pub at: Span,
    /// The signal's declaration.
    #[label("declared here without `in [lo, hi]`")]
    pub decl: Span,
}

/// `spec p = eventually[0 s, 60 s] (speed < 3);` under `--encoding robust` with no range
/// on `speed`: the robustness variable needs a finite upper bound for its big-M rows.
#[derive(Debug, Error, Diagnostic, Clone, PartialEq)]
#[error("the robustness of `{requirement}` has no finite upper bound")]
#[diagnostic(
    code(stlc::lower::unbounded_robustness),
    help("declare ranges `in [lo, hi]` for the signals this requirement uses")
)]
pub struct UnboundedRobustness {
    /// The requirement.
    pub requirement: String,
    /// Its declaration.
    #[label(primary, "robustness unbounded above")]
    pub at: Span,
}

/// `spec p = once[0 s, 120 s] (y > 3);` at sample 5 with history only for samples 0..3.
#[derive(Debug, Error, Diagnostic, Clone, PartialEq)]
#[error("no value of `{signal}` at sample {sample}")]
#[diagnostic(
    code(stlc::lower::missing_sample),
    help("supply the measured history of `{signal}` for every sample before the horizon")
)]
pub struct MissingSample {
    /// The signal.
    pub signal: String,
    /// The absolute sample.
    pub sample: u32,
    /// The predicate that needs the value.
    #[label(primary, "needed here")]
    pub at: Span,
}

/// What the backend was doing when HiGHS returned an error status.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SolverStage {
    /// Passing the model.
    PassModel,
    /// Setting the named option.
    SetOption(&'static str),
    /// Passing the MIP start.
    SetStart,
    /// Running the solver.
    Run,
    /// Reading a model file.
    ReadFile,
}

impl std::fmt::Display for SolverStage {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            SolverStage::PassModel => f.write_str("passing the model"),
            SolverStage::SetOption(name) => write!(f, "setting option `{name}`"),
            SolverStage::SetStart => f.write_str("passing the MIP start"),
            SolverStage::Run => f.write_str("running the solver"),
            SolverStage::ReadFile => f.write_str("reading the model file"),
        }
    }
}

/// A solve that failed (as opposed to one that ended infeasible or at a limit, which is a
/// [`crate::milp::SolveStatus`]).
#[derive(Debug, Error, Diagnostic, Clone, PartialEq)]
pub enum BackendError {
    /// HiGHS returned an error status.
    #[error("highs returned an error while {stage}")]
    #[diagnostic(
        code(stlc::milp::rejected),
        help("run with `--emit lp` and inspect the model")
    )]
    Rejected {
        /// What was being done.
        stage: SolverStage,
    },
    /// HiGHS ended in an error model status.
    #[error("highs failed with model status `{status}`")]
    #[diagnostic(code(stlc::milp::failed))]
    Failed {
        /// The HiGHS model status.
        status: &'static str,
    },
    /// A bound or coefficient is NaN or a coefficient is infinite.
    #[error("{what} of `{name}` is not a finite number")]
    #[diagnostic(code(stlc::milp::non_finite))]
    NonFinite {
        /// Column or row name.
        name: String,
        /// `bound` or `coefficient`.
        what: &'static str,
    },
    /// A row refers to a column of another model.
    #[error("row `{row}` refers to a column that is not in the model")]
    #[diagnostic(code(stlc::milp::foreign_column))]
    ForeignColumn {
        /// The row.
        row: String,
    },
    /// The MIP start has the wrong number of values.
    #[error("the mip start has {found} values, the model has {expected} columns")]
    #[diagnostic(code(stlc::milp::start_length))]
    StartLength {
        /// Number of columns.
        expected: usize,
        /// Number of values given.
        found: usize,
    },
    /// The QP backend (Clarabel, for the mixed-integer QP) refused the problem.
    #[error("the qp solver refused the problem: {reason}")]
    #[diagnostic(code(stlc::milp::qp_setup))]
    QpSetup {
        /// What it said.
        reason: String,
    },
}

impl BackendError {
    /// HiGHS refused the call made at `stage`.
    pub(crate) fn rejected(stage: SolverStage) -> Self {
        BackendError::Rejected { stage }
    }

    /// The `what` (bound, coefficient) of column or row `name` is not finite.
    pub(crate) fn non_finite(name: &str, what: &'static str) -> Self {
        BackendError::NonFinite {
            name: name.to_owned(),
            what,
        }
    }
}
