//! stlc: Signal Temporal Logic specifications for model predictive control.
//!
//! The passes, in order:
//!
//! | pass | module | input → output |
//! |------|--------|----------------|
//! | syntax | [`syntax`] | source text → AST with spans |
//! | check | [`check`] | AST → [`hir::Spec`] (resolved, typed, units, lints) |
//! | IR | [`ir`] | HIR → discrete-time negation normal form |
//! | MILP encoding | [`milp`] | IR + trajectory source → solver-agnostic MILP model |
//! | solve | [`milp::solve_with`]: [`milp::highs`] (HiGHS), [`milp::miqp`] (Clarabel), [`milp::kelley`] | MILP (+ squares) → solution |
//!
//! Beside the compiler: [`monitor`] (the reference semantics: satisfaction and robustness over
//! traces), [`model`] (linear models as data: [`LinearModel`]), [`koopman`] (EDMD linear
//! predictors: a linear model plus a lifting), [`mpc`] (the controller core: [`Mpc`], one
//! [`Mpc::plan`] per sample), [`plant`] (simulated nonlinear plants) and [`experiment`] (the
//! paper's closed loop, sweep and figures, a harness over the core). `plot` (feature `plots`)
//! draws the figures of `experiment` and `solve`; `cli` (feature `cli`) is the thin
//! command-line front.
//!
//! Under every pass: [`span`] (source positions), `units` (the one table of unit symbols,
//! dimensions and scales) and `text` (message helpers: "did you mean" suggestions, numbers
//! printed short). They depend on nothing else in the crate, so any pass, the plants, the
//! models and the fronts use them without depending on one another.
//!
//! The entry points are re-exported here. A controller, compiled once, planned per sample:
//!
//! ```
//! use stlc::{CheckOptions, LinearModel, Measurement, Mpc, MpcSettings};
//! use stlc::mpc::CostSettings;
//!
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let spec = stlc::check_str(
//!     "room.stl",
//!     "period 60 s;
//!      input q : kW in [0, 5];
//!      output t : degC in [0, 40];
//!      disturbance t_out : degC;
//!      spec comfort = always[0 s, 10 min] (t >= 20 degC);",
//!     &CheckOptions::default(),
//! )?;
//! // t+ = 0.9 t + 0.5 q + 0.1 t_out, sampled every 60 s.
//! let model = LinearModel::from_toml(
//!     r#"schema = "stlc.model"
//!        version = 1
//!        period_s = 60.0
//!        inputs = [{ name = "q", unit = "kW" }]
//!        states = [{ name = "t", unit = "degC" }]
//!        disturbances = [{ name = "t_out", unit = "degC" }]
//!        a = [[0.9]]
//!        b = [[0.5]]
//!        e = [[0.1]]"#,
//!     "room.toml",
//! )?;
//! let settings = MpcSettings {
//!     horizon: 10,
//!     cost: CostSettings::quadratic(&[("t", 1.0, 21.0)], &[("q", 0.1)]),
//!     ..MpcSettings::default()
//! };
//! let mut mpc = Mpc::new(&spec, &model, settings)?; // open-ended: the spec has no `end`
//! let mut t = 21.0;
//! for k in 0..5 {
//!     let decision = mpc.plan(k, &Measurement::constant(vec![t], &[5.0], 10))?;
//!     let q = decision.inputs().ok_or("no plan")?[0];
//!     t = 0.9 * t + 0.5 * q + 0.1 * 5.0; // the plant (here: the model itself)
//! }
//! assert!(t >= 20.0 - 1e-6);
//! # Ok(())
//! # }
//! ```
#![warn(missing_docs)]
#![cfg_attr(
    not(test),
    deny(
        clippy::unwrap_used,
        clippy::expect_used,
        clippy::panic,
        clippy::indexing_slicing,
        clippy::unreachable
    )
)]

pub mod check;
#[cfg(feature = "cli")]
pub mod cli;
pub mod diag;
pub mod experiment;
pub mod hir;
pub mod ir;
pub mod koopman;
#[cfg(feature = "cli")]
pub mod lsp;
pub mod milp;
pub mod model;
pub mod monitor;
pub mod mpc;
pub mod plant;
#[cfg(feature = "plots")]
pub mod plot;
pub mod serve;
pub mod solve;
pub mod span;
mod spec;
pub mod syntax;
pub(crate) mod text;
pub(crate) mod units;

pub use check::{CheckOptions, check_source};
pub use koopman::Predictor;
pub use milp::compile;
pub use model::LinearModel;
pub use monitor::{Trace, Verdict, evaluate, robustness};
pub use mpc::{Decision, Measurement, Mpc, MpcError, MpcSettings, PredictionModel};
pub use plant::Plant;
pub use spec::{LoadedSpec, ReadFailed, SpecError, check_file, check_str, load_spec, load_str};
