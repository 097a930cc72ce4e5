//! Expression plants (`form = "expr"`): the shipped two-tank plant against an independent
//! SciPy reference, and the rendered diagnostics of bad expressions and domain errors.

mod cli;
#[path = "../common/mod.rs"]
mod common;
mod errors;
mod reference;
