//! The front end: parsing, checking, lints, diagnostics, `stlc check` and `stlc fmt`.
//!
//! One integration-test crate per area, one module per former test file: each crate links
//! the library (and HiGHS) once.

mod bad_inputs;
mod check;
mod check_diagnostics;
mod cli_check;
#[path = "../common/mod.rs"]
mod common;
mod fmt;
mod long_lines;
mod syntax_robust;
