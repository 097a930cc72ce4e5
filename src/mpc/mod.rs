//! The controller core: a checked spec + a linear model ([`crate::LinearModel`], or a Koopman
//! predictor: a linear model behind a lifting) + [`MpcSettings`] → [`Mpc`], compiled once; then
//! per sample [`Mpc::plan`]: a [`Measurement`] (the model's state and a forecast of every
//! disturbance) → a [`Decision`] (the inputs to apply, status, predicted trajectory, solver
//! statistics).
//!
//! At each sample `k` the controller lifts the measured state (Koopman), builds the MILP of the
//! spec over the dense prediction (its history of applied inputs and measured signals folded
//! in, predicted sample `i` at absolute sample `k + i`), adds the cost, and solves it by branch
//! and bound over Clarabel relaxations or with HiGHS. Infeasibility is a status, softened or
//! not by the [`InfeasibilityPolicy`]. The simulated closed loop of the paper is a harness
//! above this core ([`crate::experiment`]), written against this API only.

mod binding;
mod controller;
pub mod cost;
mod decision;
mod error;
mod model;
pub mod predict;
pub mod settings;
mod sparse;
mod step;
mod warning;

pub(crate) use controller::mentions_end;
pub use controller::{
    MAX_END_SAMPLES, MAX_HORIZON, Mpc, OpenLoop, OpenLoopObjective, OpenLoopPlan,
};
pub use decision::{
    Decision, Infeasibility, InfeasibleStep, Measurement, PredictedSignal, SolveStats, StepStatus,
};
pub use error::MpcError;
pub use model::PredictionModel;
pub use predict::{DensePredictor, PredictorRow, SignalPlan, StepSource, add_input_columns};
pub use settings::{
    CostKind, CostSettings, DEFAULT_EXACT_TOLERANCE, Deadline, InfeasibilityPolicy, InputCost,
    InputLimit, MpcSettings, OutputCost, RateLimit, ReferenceSchedule, SolverBackend,
    SolverSettings, Tolerance,
};
pub use sparse::Formulation;
pub use warning::{
    CostNotConverged, JudgedAtStart, MpcWarning, ShortHorizon, StepOverrun, judged_at_start,
    short_horizons, step_overrun,
};
