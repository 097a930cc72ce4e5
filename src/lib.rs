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
//! | solver backend | [`milp::highs`] (HiGHS), [`milp::miqp`] (Clarabel) | MILP (+ squares) → solution |
//!
//! Beside the compiler: [`monitor`] (the reference semantics: satisfaction and robustness over
//! traces), [`plant`] (simulated nonlinear plants), [`koopman`] (EDMD linear predictors) and
//! [`mpc`] (the closed-loop runner). [`cli`] is the thin command-line front.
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
pub mod cli;
pub mod diag;
pub mod hir;
pub mod ir;
pub mod koopman;
pub mod milp;
pub mod monitor;
pub mod mpc;
pub mod plant;
pub mod span;
pub mod syntax;
