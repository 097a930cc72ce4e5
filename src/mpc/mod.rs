//! The closed-loop runner: a checked spec + a linear predictor + a plant → a closed-loop trace
//! ([`Controller::run`]), its plant-side verdicts, reports and figures, and the feasibility sweep.
//!
//! At each sample `k` the controller lifts the measured plant state, builds the MILP of the
//! spec over the dense prediction (history of applied inputs and measured outputs folded in,
//! predicted sample `i` at absolute sample `k + i`), adds the cost, solves it with HiGHS,
//! applies the first input with zero-order hold and records the step. The loop is an
//! argmin-style solver: [`Controller::run`] owns it, an [`Observer`] receives every
//! [`StepRecord`], and the run ends with a [`Termination`].

pub mod binding;
pub mod config;
mod controller;
pub mod cost;
mod error;
pub mod plot;
pub mod predict;
pub mod report;
pub mod setup;
mod step;
pub mod summary;
pub mod sweep;
pub mod table;
pub mod trace;
pub mod verify;

pub use config::{CostKind, ExperimentConfig, InfeasibilityPolicy, SolverBackend};
pub use controller::{
    Controller, Experiment, Infeasibility, MpcOutcome, Observer, PlannedStep, Termination,
};
pub use error::MpcError;
pub use trace::{ClosedLoopTrace, StepRecord, StepStatus};
