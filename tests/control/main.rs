//! Control: plants, Koopman fitting, the closed loop, reports and the Table 2 sweep.
//!
//! One integration-test crate per area, one module per former test file: each crate links
//! the library (and HiGHS) once.

mod case_two_zones;
#[path = "../common/mod.rs"]
mod common;
mod koopman;
mod koopman_cli;
mod koopman_mimo;
mod model_files;
mod mpc;
mod mpc_calibrated;
mod mpc_core;
mod mpc_deadline;
mod mpc_explain;
mod mpc_margin_auto;
mod mpc_monitor;
mod mpc_predict;
mod mpc_prop;
mod mpc_rates;
mod mpc_report;
mod out_dir;
mod plant;
mod plant_calibrated;
mod plant_cli;
mod plant_errors;
mod plant_mimo;
mod quadruple_tank;
mod simulate_inputs;
mod sweep;
mod user_system;
mod van_der_pol;
