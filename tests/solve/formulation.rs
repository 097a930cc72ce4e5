//! The open-loop problem's two statements of the dynamics: state columns with banded rows
//! (`Formulation::Sparse`, the default) and the dense prediction (`Formulation::Dense`, the
//! MPC's) describe the same trajectories, so they have the same optimum.

use stlc::mpc::{Formulation, StepStatus};
use stlc::solve::{self, SolveSettings};
use stlc::{CheckOptions, LinearModel};

use crate::support::{double_integrator, scenario_spec};

/// Two solutions agree on `rho` to within this (both solved to HiGHS' default tolerances on
/// a problem whose optimum is a box's half width).
const RHO_EQUAL_TOL: f64 = 1e-6;

fn solve_with(
    spec: &stlc::hir::Spec,
    model: &LinearModel,
    x0: &[f64],
    horizon: usize,
    formulation: Formulation,
) -> f64 {
    let settings = SolveSettings {
        horizon,
        formulation,
        ..SolveSettings::default()
    };
    let s = solve::solve(spec, model.clone(), x0, &settings).unwrap();
    assert_eq!(s.status, StepStatus::Optimal, "{formulation:?}");
    assert!(s.verified(), "{formulation:?}: {:?}", s.verdicts);
    s.rho.unwrap()
}

fn same_optimum(name: &str, x0: &[f64], horizon: usize) {
    let spec = scenario_spec(name, horizon);
    let model = double_integrator();
    let sparse = solve_with(&spec, &model, x0, horizon, Formulation::Sparse);
    let dense = solve_with(&spec, &model, x0, horizon, Formulation::Dense);
    assert!(
        (sparse - dense).abs() < RHO_EQUAL_TOL,
        "{name}: sparse {sparse}, dense {dense}"
    );
}

#[test]
fn sparse_and_dense_have_the_same_optimum() {
    same_optimum("reach_avoid", &[1.0, 2.0, 0.0, 0.0], 10);
    same_optimum("stepping_stones", &[2.0, 1.3, 0.0, 0.0], 10);
}

/// Velocities not declared in the spec: their state columns are bounded by the box the
/// inputs can reach, so that every big-M stays finite, and the optimum is the dense one's.
#[test]
fn undeclared_states_are_bounded_by_the_reachable_box() {
    let spec = stlc::check_str(
        "reach.stl",
        "period 1 s;
         input ax in [-0.5, 0.5];
         input ay in [-0.5, 0.5];
         state px;
         state py;
         spec reach = eventually[0 s, 8 s] (px >= 3 && px <= 4 && py >= 2 && py <= 3);",
        &CheckOptions::default(),
    )
    .unwrap();
    let model = double_integrator();
    let x0 = [1.0, 2.0, 0.0, 0.0];
    let settings = SolveSettings {
        horizon: 8,
        ..SolveSettings::default()
    };
    let problem = solve::compile(&spec, model.clone(), &x0, &settings).unwrap();
    let vx = |name: &str| {
        problem
            .open_loop()
            .model()
            .vars()
            .iter()
            .find(|v| v.name == name)
            .map(|v| (v.lo, v.hi))
    };
    // v_3 = v_0 + a_0 + a_1 + a_2 with |a| <= 0.5.
    assert_eq!(vx("x.vx_3"), Some((-1.5, 1.5)));
    assert_eq!(vx("x.vx_1"), Some((-0.5, 0.5)));
    let sparse = solve_with(&spec, &model, &x0, 8, Formulation::Sparse);
    let dense = solve_with(&spec, &model, &x0, 8, Formulation::Dense);
    assert!((sparse - 0.5).abs() < RHO_EQUAL_TOL, "sparse {sparse}");
    assert!(
        (sparse - dense).abs() < RHO_EQUAL_TOL,
        "sparse {sparse}, dense {dense}"
    );
}
