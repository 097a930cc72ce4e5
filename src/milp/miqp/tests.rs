//! Branch and bound on small models whose optimum is known by hand.

use super::*;
use crate::milp::model::VarKind;
use crate::milp::{Origin, VarId};

fn var(m: &mut MilpModel, name: &str, kind: VarKind, lo: f64, hi: f64) -> VarId {
    m.add_var(name, kind, lo, hi, Origin::default())
}

/// `min (x - 2.6)^2` over `x = 3 b + y`, `b` binary, `y` in `[0, 0.5]`: the relaxation
/// puts `b` at 0.7; the optimum is `b = 1, y = 0`, objective 0.16.
#[test]
fn branches_to_the_integer_optimum() {
    let mut m = MilpModel::new();
    let x = var(&mut m, "x", VarKind::Continuous, -10.0, 10.0);
    let b = var(&mut m, "b", VarKind::Binary, 0.0, 1.0);
    let y = var(&mut m, "y", VarKind::Continuous, 0.0, 0.5);
    let mut row = LinExpr::term(x, 1.0);
    row.add_term(b, -3.0);
    row.add_term(y, -1.0);
    m.add_row("link", 0.0, row, 0.0, Origin::default());
    let mut e = LinExpr::term(x, 1.0);
    e.add_constant(-2.6);
    let squares = [Square {
        weight: 1.0,
        expr: e,
        name: SquareName::default(),
        tangent: None,
    }];
    let sol = solve_miqp(&m, &squares, &MiqpOptions::default()).unwrap();
    assert_eq!(sol.status, SolveStatus::Optimal);
    let v = sol.values.unwrap();
    assert!((v[b.index()] - 1.0).abs() < 1e-9, "{v:?}");
    assert!((sol.objective.unwrap() - 0.16).abs() < 1e-6);
    assert!(sol.nodes >= 2, "the root relaxation is fractional");
}

#[test]
fn non_finite_data_is_an_error_not_a_panic() {
    let mut m = MilpModel::new();
    let x = var(&mut m, "x", VarKind::Continuous, 0.0, 1.0);
    let squares = [Square {
        weight: 1.0,
        expr: LinExpr::term(x, f64::NAN),
        name: SquareName::default(),
        tangent: None,
    }];
    let err = solve_miqp(&m, &squares, &MiqpOptions::default()).unwrap_err();
    assert!(matches!(err, BackendError::NonFinite { .. }), "{err:?}");
    let b = var(&mut m, "n", VarKind::Integer, 0.0, f64::INFINITY);
    m.add_row("r", 0.0, LinExpr::term(b, 1.0), 3.0, Origin::default());
    let err = solve_miqp(&m, &[], &MiqpOptions::default()).unwrap_err();
    assert!(matches!(err, BackendError::QpSetup { .. }), "{err:?}");
}

#[test]
fn infeasible_when_every_leaf_is() {
    // b binary, b in [0.2, 0.8] through a row: the relaxation is feasible, no leaf is.
    let mut m = MilpModel::new();
    let b = var(&mut m, "b", VarKind::Binary, 0.0, 1.0);
    m.add_row("mid", 0.2, LinExpr::term(b, 1.0), 0.8, Origin::default());
    let squares = [Square {
        weight: 1.0,
        expr: LinExpr::term(b, 1.0),
        name: SquareName::default(),
        tangent: None,
    }];
    let sol = solve_miqp(&m, &squares, &MiqpOptions::default()).unwrap();
    assert_eq!(sol.status, SolveStatus::Infeasible);
    assert_eq!(sol.nodes, 3);
}

/// The clock and the relaxation budget stop the search with their own statuses.
#[test]
fn a_time_limit_is_a_time_limit() {
    let mut m = MilpModel::new();
    let x = var(&mut m, "x", VarKind::Continuous, -10.0, 10.0);
    let b = var(&mut m, "b", VarKind::Binary, 0.0, 1.0);
    let mut row = LinExpr::term(x, 1.0);
    row.add_term(b, -3.0);
    m.add_row("link", 0.0, row, 0.0, Origin::default());
    let mut e = LinExpr::term(x, 1.0);
    e.add_constant(-2.6);
    let squares = [Square {
        weight: 1.0,
        expr: e,
        name: SquareName::default(),
        tangent: None,
    }];
    // A limit of no time at all has passed before the root node.
    let clock = MiqpOptions {
        time_limit_s: Some(0.0),
        ..MiqpOptions::default()
    };
    let sol = solve_miqp(&m, &squares, &clock).unwrap();
    assert_eq!(sol.status, SolveStatus::TimeLimit);
    let budget = MiqpOptions {
        max_relaxations: Some(0),
        ..MiqpOptions::default()
    };
    let sol = solve_miqp(&m, &squares, &budget).unwrap();
    assert_eq!(sol.status, SolveStatus::IterationLimit);
}

/// `min (x - 2.6)^2` over `x = 3 b + y`, `y` in `[0, 0.5]`, with `b` fixed at `b_value` by
/// its bounds (a branched node's binary, or a step's binary the encoder already decided).
fn fixed_binary_problem(b_value: f64) -> (MilpModel, Vec<Square>, VarId, VarId) {
    let mut m = MilpModel::new();
    let x = var(&mut m, "x", VarKind::Continuous, -10.0, 10.0);
    let b = var(&mut m, "b", VarKind::Binary, b_value, b_value);
    let y = var(&mut m, "y", VarKind::Continuous, 0.0, 0.5);
    let mut row = LinExpr::term(x, 1.0);
    row.add_term(b, -3.0);
    row.add_term(y, -1.0);
    m.add_row("link", 0.0, row, 0.0, Origin::default());
    let mut e = LinExpr::term(x, 1.0);
    e.add_constant(-2.6);
    let squares = vec![Square {
        weight: 1.0,
        expr: e,
        name: SquareName::default(),
        tangent: None,
    }];
    (m, squares, b, y)
}

/// A node whose binaries are all fixed is solved once, polished, and is the answer: with
/// `b = 0` the bound `y <= 0.5` is active (objective 2.1^2), with `b = 1` the bound `y >= 0`
/// (objective 0.4^2); both in one relaxation, on either relaxation solver.
#[test]
fn a_fixed_binary_is_one_relaxation_with_its_bound_active() {
    for (b_value, y_at, objective) in [(0.0, 0.5, 2.1f64.powi(2)), (1.0, 0.0, 0.4f64.powi(2))] {
        let (m, squares, b, y) = fixed_binary_problem(b_value);
        for relaxations in [QpSolver::DualActiveSet, QpSolver::Clarabel] {
            let opts = MiqpOptions {
                relaxations,
                ..MiqpOptions::default()
            };
            let sol = solve_miqp(&m, &squares, &opts).unwrap();
            assert_eq!(sol.status, SolveStatus::Optimal, "{relaxations:?}");
            let v = sol.values.unwrap();
            assert!((v[b.index()] - b_value).abs() < 1e-9, "{v:?}");
            assert!((v[y.index()] - y_at).abs() < 1e-7, "{relaxations:?}: {v:?}");
            assert!(
                (sol.objective.unwrap() - objective).abs() < 1e-7,
                "{relaxations:?}: {:?} vs {objective}",
                sol.objective
            );
            assert_eq!(sol.nodes, 1);
            if relaxations == QpSolver::DualActiveSet {
                assert_eq!(sol.qp_solves, 1, "no second solve with the binaries fixed");
            }
        }
    }
}

/// A QP without integer columns (most of the two-zone day's steps) is one polished
/// relaxation: `min (x1 + x2 - 3)^2 + x1^2` over `x` in `[0, 1]^2` puts `x2` at its upper
/// bound and `x1` at 1 (objective 2).
#[test]
fn a_step_without_binaries_is_one_relaxation() {
    let mut m = MilpModel::new();
    let x1 = var(&mut m, "x1", VarKind::Continuous, 0.0, 1.0);
    let x2 = var(&mut m, "x2", VarKind::Continuous, 0.0, 1.0);
    let mut e = LinExpr::term(x1, 1.0);
    e.add_term(x2, 1.0);
    e.add_constant(-3.0);
    let squares = [
        Square {
            weight: 1.0,
            expr: e,
            name: SquareName::default(),
            tangent: None,
        },
        Square {
            weight: 1.0,
            expr: LinExpr::term(x1, 1.0),
            name: SquareName::default(),
            tangent: None,
        },
    ];
    let sol = solve_miqp(&m, &squares, &MiqpOptions::default()).unwrap();
    assert_eq!(sol.status, SolveStatus::Optimal);
    assert_eq!((sol.nodes, sol.qp_solves), (1, 1));
    let v = sol.values.unwrap();
    assert!((v[x1.index()] - 1.0).abs() < 1e-12 && (v[x2.index()] - 1.0).abs() < 1e-12);
    assert!((sol.objective.unwrap() - 2.0).abs() < 1e-12);
}
