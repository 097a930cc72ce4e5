//! The encoder's options and report: what to build ([`EncodeOptions`]) and what was built
//! ([`Encoded`]).

use super::model::VarId;

/// Margin by which the boolean encoding makes a strict predicate `e > 0` hold: `e >= 1e-4`.
/// It must exceed HiGHS' primal feasibility tolerance (1e-7) by far, so that `e = 0` is never
/// accepted as `e > 0`, and stay small against signal resolutions. Values of `e` in
/// `(0, STRICT_MARGIN)` are true for the monitor and false for the MILP.
pub const STRICT_MARGIN: f64 = 1e-4;

/// Which encoding to build.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Encoding {
    /// Satisfaction: the rows hold iff (up to [`STRICT_MARGIN`]) the requirements hold.
    Boolean,
    /// Robustness: a column `rho` with `rho <= robustness` of every requirement.
    Robust(RobustGoal),
}

/// What the robust encoding does with `rho`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum RobustGoal {
    /// Maximise `rho` (sets the objective).
    Maximize,
    /// Require `rho >= min` and leave the objective to the caller.
    AtLeast(f64),
}

/// What a predicate on a sample beyond the prediction horizon (but before `end`) is.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum BeyondHorizon {
    /// True (robustness `+inf`): unconstrained, as in BluSTL's clipping.
    #[default]
    Optimistic,
    /// False (robustness `-inf`).
    Strict,
}

/// Options of [`encode`](super::encode()).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EncodeOptions {
    /// Boolean or robust.
    pub encoding: Encoding,
    /// The beyond-horizon policy.
    pub beyond: BeyondHorizon,
    /// The sample every requirement is evaluated at: 0 for a run with an end (the whole run),
    /// the current sample for an open-ended controller (docs/model.md).
    pub root_sample: u32,
    /// Also require each requirement at the earlier samples whose window still reaches
    /// `root_sample` ([`Node::future`](crate::ir::Node::future) of its root): the pending instances an
    /// open-ended controller carries from step to step, so that an `eventually` is not
    /// postponed forever. An instance the measured past already decided is left out: a
    /// satisfied one needs nothing, a violated one is lost (the monitor reports it).
    pub carry_pending: bool,
}

impl Default for EncodeOptions {
    fn default() -> Self {
        EncodeOptions {
            encoding: Encoding::Boolean,
            beyond: BeyondHorizon::Optimistic,
            root_sample: 0,
            carry_pending: false,
        }
    }
}

/// Size of the part of the model one requirement added.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RequirementStats {
    /// The requirement.
    pub name: String,
    /// Rows added.
    pub rows: usize,
    /// Nonzero coefficients in those rows.
    pub nonzeros: usize,
    /// Binary columns added.
    pub binaries: usize,
    /// Continuous columns added.
    pub continuous: usize,
    /// The earlier samples at which it was also required
    /// ([`EncodeOptions::carry_pending`]), ascending; empty otherwise.
    pub pending: Vec<u32>,
    /// Earlier instances the measured past already violated, left out.
    pub lost: usize,
}

/// The big-M constants used, smallest and largest.
#[derive(Clone, Debug, PartialEq)]
pub struct BigMRange {
    /// Smallest constant.
    pub min: f64,
    /// Largest constant.
    pub max: f64,
    /// A row that uses the largest one.
    pub max_row: String,
}

/// A big-M constant above [`LARGE_BIG_M`](super::big_m::LARGE_BIG_M).
#[derive(Clone, Debug, PartialEq, thiserror::Error, miette::Diagnostic)]
#[error("big-M constant {value:.3e} in row `{row}` is large for the solver's tolerances")]
#[diagnostic(
    code(stlc::lower::large_big_m),
    severity(Warning),
    help("tighten the declared ranges of the signals in this predicate")
)]
pub struct LargeBigM {
    /// The constant.
    pub value: f64,
    /// The row.
    pub row: String,
    /// The predicate.
    #[label("big-M derived from the bounds of this predicate")]
    pub at: crate::span::Span,
}

/// What [`encode`](super::encode()) added.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Encoded {
    /// The robustness column, in the robust encoding.
    pub rho: Option<VarId>,
    /// Rows and columns per requirement (shared literals count for the first user).
    pub requirements: Vec<RequirementStats>,
    /// The big-M constants used, if any.
    pub big_m: Option<BigMRange>,
    /// Big-M constants above [`LARGE_BIG_M`](super::big_m::LARGE_BIG_M) (at most one per predicate node).
    pub warnings: Vec<LargeBigM>,
    /// Distinct (predicate, sample) pairs the requirements reach: the binary count of the
    /// standard encoding with one binary per predicate per sample.
    pub predicate_samples: usize,
}
