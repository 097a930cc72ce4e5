//! The monitor: robustness semantics, CSV traces, `stlc monitor`, cross-checks.
//!
//! One integration-test crate per area, one module per former test file: each crate links
//! the library (and HiGHS) once.

mod monitor;
mod monitor_cli;
mod monitor_common;
mod monitor_csv;
mod monitor_prop;
mod monitor_stl;
