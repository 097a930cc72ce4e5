//! Expression plants (`form = "expr"`): the shipped two-tank plant against an independent
//! SciPy reference, and the rendered diagnostics of bad expressions and domain errors.

mod cli;
mod errors;
mod reference;
