//! Trajectory synthesis (`stlc solve`): the stlpy scenarios end to end, infeasible problems,
//! binding diagnostics, the CLI's files, and snapshots of generated constraints.

mod cli;
#[path = "../common/mod.rs"]
mod common;
mod constraints;
mod formulation;
mod scenarios;
mod start;
mod support;
