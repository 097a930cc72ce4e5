//! Why a synthesis problem could not be built or checked.

use miette::Diagnostic;
use thiserror::Error;

use crate::monitor::MonitorError;
use crate::mpc::MpcError;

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
}
