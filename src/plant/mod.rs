//! The `plant` pass: plant files (TOML) and presets → [`Plant`] (a polynomial ODE
//! `dx/dt = f(x, u, w)` over any number of inputs `u` and disturbances `w`, with names, units
//! and output maps; an LTI file `dx/dt = A x + B u + E w`, `y = C x + D u` is read into the
//! same form; an expression file, `form = "expr"`, gives right-hand sides as expressions with
//! `sqrt`, `exp`, `min` and the like, compiled to tapes) → zero-order-hold steps ([`Plant::step_signals`] →
//! [`PlantStep`]); disturbance time series from CSV ([`DisturbanceSeries`]) for the plant
//! and the controller's forecast.
//!
//! A plant is data: the warm-water supply model of the paper's Appendix A ships as three
//! embedded presets, `table-a` (Table A1 as printed), `reconstructed` (the default; see
//! [`Plant::rebalanced`]) and `calibrated` (fitted to the paper's closed loop; see
//! [`Plant::calibrated`]); docs/plant.md gives the evidence for both derivations.

mod derive;
mod equilibrium;
mod error;
mod expr;
mod file;
mod integrate;
mod lti;
mod model;
mod polynomial;
pub(crate) use polynomial::power;
mod series;

pub use derive::{
    CALIBRATED_TANK_FACTOR, HEAT_PUMP_AMBIENT_LABEL, HEAT_PUMP_STATE, RECONSTRUCTED_AMBIENT_SCALE,
    TANK_STATES,
};
pub use equilibrium::{EQUILIBRIUM_MAX_ITER, EQUILIBRIUM_TOL};
pub use error::{DomainFault, ExprError, IntegratorFailure, PlantError, SeriesError};
pub use expr::{MAX_NESTING, SCALE_TOLERANCE};
pub use file::{DEFAULT_PRESET, PRESETS, SCHEMA, SCHEMA_VERSION};
pub use integrate::{
    DEFAULT_ATOL, DEFAULT_RTOL, IntegratorOptions, MAX_STATES, Method, PlantStep, REFERENCE_RTOL,
    STIFFNESS_STEP_LIMIT, Trajectory,
};
pub use model::{Jacobian, MAX_POWER, Output, Plant, RANGE_TOLERANCE, Term, Variable};
pub use series::{DisturbanceSeries, Extrapolation};
