//! Shared helpers: loading a shipped scenario, solving it, rendering diagnostics.

pub use crate::common::render;
use std::path::{Path, PathBuf};

use stlc::hir::Spec;
use stlc::solve::{self, Solution, SolveSettings};
use stlc::{CheckOptions, LinearModel};

/// The repository root (tests run there; paths stay relative so that snapshots do not
/// depend on the checkout's location).
pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// `specs/stlpy/<name>.stl`, relative to the repository root.
pub fn scenario(name: &str) -> PathBuf {
    Path::new("specs/stlpy").join(format!("{name}.stl"))
}

/// The double integrator.
pub fn double_integrator() -> LinearModel {
    LinearModel::load(root().join("models/double_integrator.toml")).unwrap()
}

/// Shipped scenario `name`, checked with its param `T = horizon`.
pub fn scenario_spec(name: &str, horizon: usize) -> Spec {
    let opts = CheckOptions {
        params: vec![("T".to_owned(), horizon as f64)],
        ..CheckOptions::default()
    };
    stlc::check_file(root().join(scenario(name)), &opts).unwrap()
}

/// Solves scenario `name` from `x0` with `T = horizon` (the param and the horizon).
pub fn solve_scenario(name: &str, x0: &[f64], horizon: usize) -> Solution {
    let spec = scenario_spec(name, horizon);
    let settings = SolveSettings {
        horizon,
        ..SolveSettings::default()
    };
    solve::solve(&spec, double_integrator(), x0, &settings).unwrap()
}

/// A fresh directory under cargo's temporary directory for integration tests.
pub fn temp_dir(name: &str) -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(format!("solve-{name}"));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}
