//! The MILP pass: IR [`Program`](crate::ir::Program) + [`TrajectorySource`] → solver-agnostic
//! [`MilpModel`] → HiGHS.
//!
//! - [`model`]: the MILP IR ([`MilpModel`], [`VarId`], [`RowId`], [`LinExpr`]).
//! - [`source`]: where signal values come from ([`TrajectorySource`], [`FreeColumns`],
//!   [`History`]); the dense linear prediction is [`crate::mpc::DensePredictor`].
//! - [`encode`](mod@encode): the boolean and robust STL encodings; [`big_m`]: bounds and big-M.
//! - [`print`](mod@print): listing, LP and MPS text; [`matrix`]: the same model as arrays
//!   (CSR rows, bounds, integrality) for array-based solvers.
//! - [`solve_with`]: the one solve boundary (statuses, solutions, budget, and the policy:
//!   branch and bound, the HiGHS fallback, Kelley's loop). Behind it, one file per backend:
//!   [`highs`], the only module that talks to HiGHS ([`solve`]); [`miqp`], branch and bound
//!   over Clarabel QP relaxations for a MILP plus a sum of squares ([`solve_miqp`]);
//!   [`daqp`](mod@daqp), DAQP's branch and bound (its vendored C sources) for the same; and
//!   [`kelley`], the squares by outer approximation on HiGHS.
//!
//! The MPC lowers a spec once, then per step builds a fresh [`MilpModel`] and a trajectory
//! source (new state, history and sample), calls [`encode()`], adds its own cost rows and
//! columns, and calls [`solve_with`].

pub mod active_set;
pub mod big_m;
mod compile;
pub mod daqp;
pub mod dense_relax;
pub mod encode;
pub mod error;
pub mod highs;
pub mod kelley;
pub mod matrix;
pub mod miqp;
pub mod model;
mod options;
pub mod print;
mod solver;
pub mod source;

pub use compile::{CompileError, CompileOptions, Compiled, MAX_COMPILE_SAMPLES, compile};
pub use daqp::DaqpWorkspace;
pub use encode::{
    BeyondHorizon, BigMRange, EncodeOptions, Encoded, Encoding, LargeBigM, RequirementStats,
    RobustGoal, STRICT_MARGIN, encode,
};
pub use error::{BackendError, EncodeError};
pub use highs::SolveOptions;
pub use matrix::MatrixForm;
pub use miqp::{
    Branching, DEFAULT_MAX_NODES, MiqpOptions, MiqpSolution, QpSolver, Square, SquareName,
    solve_miqp,
};
pub use model::{LinExpr, MilpModel, Origin, Row, RowId, Sense, Var, VarId, VarKind};
pub use solver::{
    Backend, Budget, Incumbent, Method, MilpSolution, MilpSolver, Outcome, SolveStatus, solve_in,
    solve_with,
};
pub(crate) use solver::{epigraph_column, expr_bounds};
pub use source::{FreeColumns, History, SampleValue, TrajectorySource};

/// Solves the current state of `model` with HiGHS.
pub fn solve(model: &MilpModel, opts: &SolveOptions) -> Result<MilpSolution, BackendError> {
    highs::Highs.solve(model, opts)
}
