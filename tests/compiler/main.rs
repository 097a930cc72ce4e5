//! The compiler: IR, MILP encoding, listings and LP/MPS output, soundness against the monitor.
//!
//! One integration-test crate per area, one module per former test file: each crate links
//! the library (and HiGHS) once.

mod compile;
mod compile_cli;
mod compile_encode;
mod compile_support;
mod milp_readback;
mod soundness;
