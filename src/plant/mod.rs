//! The `plant` pass: plant files (TOML) and presets → [`Plant`] (a polynomial ODE
//! `dx/dt = f(x, u, w)` with names, units and an output map) → zero-order-hold steps
//! ([`Plant::step`] → [`PlantStep`]).
//!
//! A plant is data: the warm-water supply model of the paper's Appendix A ships as three
//! embedded presets, `table-a` (Table A1 as printed), `reconstructed` (the default; see
//! [`Plant::rebalanced`]) and `calibrated` (fitted to the paper's closed loop; see
//! [`Plant::calibrated`]); docs/plant.md gives the evidence for both derivations.

mod derive;
mod equilibrium;
mod error;
mod file;
mod integrate;
mod model;

pub use derive::{
    CALIBRATED_TANK_FACTOR, HEAT_PUMP_AMBIENT_LABEL, HEAT_PUMP_STATE, RECONSTRUCTED_AMBIENT_SCALE,
    TANK_STATES,
};
pub use equilibrium::{EQUILIBRIUM_MAX_ITER, EQUILIBRIUM_TOL};
pub use error::{IntegratorFailure, PlantError};
pub use file::{DEFAULT_PRESET, PRESETS, SCHEMA, SCHEMA_VERSION};
pub use integrate::{
    DEFAULT_ATOL, DEFAULT_RTOL, IntegratorOptions, MAX_STATES, Method, PlantStep, REFERENCE_RTOL,
    STIFFNESS_STEP_LIMIT, Trajectory,
};
pub use model::{Jacobian, MAX_POWER, Output, Plant, Term, Variable};
