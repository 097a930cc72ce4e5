//! Each shipped stlpy scenario at a small horizon: solved to optimality, `rho` where it is
//! known, and the monitor (the reference semantics) confirms the trajectory with a robustness
//! of at least the MILP's `rho`.

use stlc::mpc::StepStatus;
use stlc::solve::RHO_AGREEMENT_TOL;

use crate::support::solve_scenario;

/// Solves, checks the status and the monitor's agreement, returns `rho`.
fn solved_and_confirmed(name: &str, x0: &[f64], horizon: usize) -> f64 {
    let s = solve_scenario(name, x0, horizon);
    assert_eq!(s.status, StepStatus::Optimal, "{name} at T = {horizon}");
    let rho = s.rho.expect("robustness objective has rho");
    assert!(rho >= 0.0, "rho {rho} below the required 0");
    assert!(s.verified(), "monitor rejects {name}: {:?}", s.verdicts);
    let monitor = s.monitor_robustness().unwrap();
    assert!(
        monitor >= rho - RHO_AGREEMENT_TOL,
        "monitor robustness {monitor} below rho {rho}"
    );
    let t = s.trajectory.as_ref().unwrap();
    assert_eq!(t.time_s.len(), horizon + 1);
    assert_eq!(
        t.signal("px").unwrap()[0],
        x0[0],
        "the trajectory starts at x0"
    );
    rho
}

#[test]
fn reach_avoid_reaches_the_goal_centre() {
    // stlpy's optimum: the goal box is 1 wide, so 0.5 is its centre.
    let rho = solved_and_confirmed("reach_avoid", &[1.0, 2.0, 0.0, 0.0], 10);
    assert!((rho - 0.5).abs() < 1e-6, "rho {rho}");
}

#[test]
fn narrow_passage_small_horizon() {
    // The passage between obstacles is 0.8 wide at its narrowest (stlpy's optimum 0.4).
    let rho = solved_and_confirmed("narrow_passage", &[3.0, 3.6, 0.0, 0.0], 12);
    assert!((rho - 0.4).abs() < 1e-6, "rho {rho}");
}

#[test]
fn either_or_small_horizon() {
    solved_and_confirmed("either_or", &[2.0, 2.0, 0.0, 0.0], 15);
}

#[test]
fn stepping_stones_small_horizon() {
    solved_and_confirmed("stepping_stones", &[2.0, 1.3, 0.0, 0.0], 10);
}

#[test]
#[ignore = "5-50 s on 2 cores: cargo test --release --test solve -- --ignored multitarget"]
fn multitarget_small_horizon() {
    solved_and_confirmed("multitarget", &[5.0, 2.0, 0.0, 0.0], 15);
}

#[test]
#[ignore = "10-60 s on 2 cores: cargo test --release --test solve -- --ignored door_puzzle"]
fn door_puzzle_small_horizon() {
    solved_and_confirmed("door_puzzle", &[6.0, 1.0, 0.0, 0.0], 20);
}

#[test]
fn infeasible_horizon_is_a_status_not_an_error() {
    // Three steps cannot reach a goal six units away with |a| <= 0.5.
    let s = solve_scenario("reach_avoid", &[1.0, 2.0, 0.0, 0.0], 3);
    assert_eq!(s.status, StepStatus::Infeasible);
    assert!(s.trajectory.is_none() && s.rho.is_none() && !s.verified());
}
