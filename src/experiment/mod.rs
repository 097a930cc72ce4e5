//! The paper's experiment, above the controller core: configuration ([`ExperimentConfig`]),
//! its ingredients ([`setup`]: plant, predictor fits), the simulated closed loop
//! ([`Experiment::run`]: the user's loop with a simulator in it, calling only
//! [`crate::Mpc::plan`], with an [`Observer`]), plant-side verification ([`verify`]),
//! summaries and reports ([`summary`], [`report`]), figures ([`plot`]) and the Table 2 sweep
//! ([`sweep`], [`table`]).

mod closed_loop;
pub mod config;
mod error;
pub mod explain;
pub mod output;
pub mod plot;
pub mod report;
pub mod setup;
pub mod signals;
pub mod summary;
pub mod sweep;
pub mod table;
pub mod trace;
pub mod verify;

pub use crate::mpc::StepStatus;
pub use closed_loop::{Experiment, MpcOutcome, Observer, Termination};
pub use config::{CostKind, ExperimentConfig, InfeasibilityPolicy, SolverBackend};
pub use error::ExperimentError;
pub use trace::{ClosedLoopTrace, StepRecord};
