//! The MILP pass: IR program + trajectory source → solver-agnostic [`MilpModel`] → HiGHS.
//!
//! - [`model`]: the MILP IR ([`MilpModel`], [`VarId`], [`RowId`], [`LinExpr`]).
//! - [`highs`]: the only module that talks to HiGHS ([`solve`]).

pub mod error;
pub mod highs;
pub mod model;

pub use error::{EncodeError, SolveError};
pub use highs::{MilpSolution, MilpSolver, SolveOptions, SolveStatus};
pub use model::{LinExpr, MilpModel, Origin, Row, RowId, Sense, Var, VarId, VarKind};

/// Solves the current state of `model` with HiGHS.
pub fn solve(model: &MilpModel, opts: &SolveOptions) -> Result<MilpSolution, SolveError> {
    highs::Highs.solve(model, opts)
}
