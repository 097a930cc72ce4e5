//! The experiment harness, above the controller core: configuration ([`ExperimentConfig`]),
//! its ingredients ([`setup`]: plant, predictor fits), the one simulated closed loop
//! ([`run_closed_loop`]: the user's loop with a simulator in it, calling only
//! [`crate::Mpc::plan`], with an [`Observer`], over named signals and a disturbance series;
//! [`Experiment`] is a whole experiment around it, the paper's or a user's own system), plant-side verification ([`verify()`]),
//! summaries and reports ([`summary`], [`report`]), the paper's figures (`figures`, drawn with
//! `crate::plot`; the `plots` feature) and the Table 2 sweep ([`sweep`], [`table`]).

mod closed_loop;
pub mod config;
mod error;
pub mod explain;
#[cfg(feature = "plots")]
pub mod figures;
pub mod output;
pub mod report;
mod run;
pub mod setup;
pub mod signal_report;
pub mod signals;
mod simulated;
pub mod summary;
pub mod sweep;
pub mod table;
pub mod trace;
pub mod verify;

pub use crate::mpc::StepStatus;
pub use closed_loop::{MpcOutcome, Observer, Termination, run_closed_loop};
pub use config::{CostKind, ExperimentConfig, InfeasibilityPolicy, SolverBackend};
pub use error::ExperimentError;
pub use run::Experiment;
pub use signals::{SignalOptions, Simulated};
pub use simulated::SimulatedPlant;
pub use trace::{ClosedLoopTrace, StepRecord};
pub use verify::{SampleVerdict, verify};
