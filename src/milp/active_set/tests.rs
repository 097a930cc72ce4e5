//! Property tests of the dense solver against Clarabel and exact KKT enumeration.

use super::*;

/// `min 1/2 (x1^2 + x2^2) - x1 - x2` s.t. `x1 + x2 <= 1`: the optimum is (0.5, 0.5).
#[test]
fn a_small_qp_meets_its_kkt_point() {
    let qp = DenseQp {
        hessian: DMatrix::identity(2, 2),
        linear: DVector::from_vec(vec![-1.0, -1.0]),
        constant: 0.0,
        rows: DMatrix::from_row_slice(1, 2, &[1.0, 1.0]),
        lo: vec![f64::NEG_INFINITY],
        hi: vec![1.0],
    };
    let solver = ActiveSet::new(qp).unwrap();
    let QpOutcome::Solved { x, objective, .. } = solver.solve(None).unwrap() else {
        panic!("infeasible");
    };
    assert!(
        (x[0] - 0.5).abs() < 1e-9 && (x[1] - 0.5).abs() < 1e-9,
        "{x}"
    );
    assert!((objective + 0.75).abs() < 1e-9);
}

/// A linear objective (no curvature at all) over a box: the proximal iterations find the
/// vertex; contradictory bounds are infeasible.
#[test]
fn a_linear_program_and_an_infeasible_one() {
    let qp = DenseQp {
        hessian: DMatrix::zeros(2, 2),
        linear: DVector::from_vec(vec![1.0, -2.0]),
        constant: 0.5,
        rows: DMatrix::from_row_slice(3, 2, &[1.0, 0.0, 0.0, 1.0, 1.0, 1.0]),
        lo: vec![0.0, 0.0, f64::NEG_INFINITY],
        hi: vec![1.0, 1.0, 1.5],
    };
    let mut solver = ActiveSet::new(qp).unwrap();
    let QpOutcome::Solved { x, objective, .. } = solver.solve(None).unwrap() else {
        panic!("infeasible");
    };
    assert!(x[0].abs() < 1e-8 && (x[1] - 1.0).abs() < 1e-8, "{x}");
    assert!((objective + 1.5).abs() < 1e-8);
    solver.set_row_bounds(2, 2.5, 3.0);
    assert!(matches!(
        solver.solve(None).unwrap(),
        QpOutcome::Infeasible { .. }
    ));
}

#[test]
fn bad_data_is_an_error_not_a_panic() {
    let qp = DenseQp {
        hessian: DMatrix::identity(2, 2) * -1.0,
        linear: DVector::zeros(2),
        constant: 0.0,
        rows: DMatrix::zeros(0, 2),
        lo: vec![],
        hi: vec![],
    };
    assert_eq!(ActiveSet::new(qp).unwrap_err(), ActiveSetError::NotConvex);
    let qp = DenseQp {
        hessian: DMatrix::identity(2, 2),
        linear: DVector::zeros(3),
        constant: 0.0,
        rows: DMatrix::zeros(0, 2),
        lo: vec![],
        hi: vec![],
    };
    assert!(matches!(
        ActiveSet::new(qp).unwrap_err(),
        ActiveSetError::Dimensions { .. }
    ));
}

/// Clarabel's optimum of `qp` at tight tolerances, `None` if it is not `Solved`.
fn clarabel(qp: &DenseQp) -> Option<f64> {
    use clarabel::algebra::CscMatrix;
    use clarabel::solver::SupportedConeT::{NonnegativeConeT, ZeroConeT};
    use clarabel::solver::{DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus};
    let n = qp.hessian.nrows();
    let (mut pi, mut pj, mut pv) = (vec![], vec![], vec![]);
    for j in 0..n {
        for i in 0..=j {
            pi.push(i);
            pj.push(j);
            pv.push(qp.hessian[(i, j)]);
        }
    }
    let p = CscMatrix::new_from_triplets(n, n, pi, pj, pv);
    let (mut ai, mut aj, mut av, mut b) = (vec![], vec![], vec![], vec![]);
    // Equalities in the zero cone: as two inequalities they leave no interior, and
    // Clarabel's accuracy drops with it.
    let mut n_eq = 0;
    for (r, row) in qp.rows.row_iter().enumerate() {
        if qp.lo[r] == qp.hi[r] {
            for (j, &a) in row.iter().enumerate() {
                ai.push(b.len());
                aj.push(j);
                av.push(a);
            }
            b.push(qp.hi[r]);
            n_eq += 1;
        }
    }
    for (r, row) in qp.rows.row_iter().enumerate() {
        if qp.lo[r] == qp.hi[r] {
            continue;
        }
        for (sign, bound) in [(1.0, qp.hi[r]), (-1.0, -qp.lo[r])] {
            if bound.is_finite() {
                for (j, &a) in row.iter().enumerate() {
                    ai.push(b.len());
                    aj.push(j);
                    av.push(sign * a);
                }
                b.push(bound);
            }
        }
    }
    let m = b.len();
    let a = CscMatrix::new_from_triplets(m, n, ai, aj, av);
    let settings = DefaultSettingsBuilder::default()
        .verbose(false)
        .tol_gap_abs(1e-12)
        .tol_gap_rel(1e-12)
        .tol_feas(1e-12)
        .build()
        .unwrap();
    let q: Vec<f64> = qp.linear.iter().copied().collect();
    let mut solver = DefaultSolver::new(
        &p,
        &q,
        &a,
        &b,
        &[ZeroConeT(n_eq), NonnegativeConeT(m - n_eq)],
        settings,
    )
    .unwrap();
    solver.solve();
    matches!(solver.solution.status, SolverStatus::Solved)
        .then(|| solver.solution.obj_val + qp.constant)
}

/// A random feasible QP: `H = B B'` of rank `rank` (semidefinite below `n`), rows around a
/// feasible point `x0`, a box on every column.
fn random_qp(
    n: usize,
    rank: usize,
    entries: &[f64],
    x0: &[f64],
    widths: &[f64],
    rows: usize,
) -> DenseQp {
    let b = DMatrix::from_fn(n, rank, |i, j| entries[(i * 7 + j * 3) % entries.len()]);
    let hessian = &b * b.transpose();
    let linear = DVector::from_fn(n, |i, _| entries[(i * 5 + 1) % entries.len()] * 3.0);
    let general = DMatrix::from_fn(rows, n, |i, j| {
        entries[(i * 11 + j * 13 + 2) % entries.len()]
    });
    let x0 = DVector::from_column_slice(&x0[..n]);
    let ax = &general * &x0;
    let mut a = DMatrix::zeros(rows + n, n);
    a.view_mut((0, 0), (rows, n)).copy_from(&general);
    for j in 0..n {
        a[(rows + j, j)] = 1.0;
    }
    let mut lo = Vec::new();
    let mut hi = Vec::new();
    for i in 0..rows {
        let w = widths[i % widths.len()];
        // Every third row one-sided, every fifth an equality.
        lo.push(if i % 5 == 4 { ax[i] } else { ax[i] - w });
        hi.push(if i % 5 == 4 {
            ax[i]
        } else if i % 3 == 0 {
            f64::INFINITY
        } else {
            ax[i] + 0.5 * w
        });
    }
    for j in 0..n {
        lo.push(x0[j] - 1.0 - widths[j % widths.len()]);
        hi.push(x0[j] + 1.0);
    }
    DenseQp {
        hessian,
        linear,
        constant: 1.5,
        rows: a,
        lo,
        hi,
    }
}

/// How close the dense optimum comes to Clarabel's at 1e-12 tolerances, relative to
/// `max(1, |J|)`: Clarabel's own accuracy on semidefinite problems (its iterates stop at a
/// duality gap, not on a vertex). Before the final KKT solve on the working set
/// (`polish.rs`) the dense solver was 1.2e-8 below Clarabel on the saved regressions.
const CLARABEL_AGREEMENT: f64 = 1e-9;

/// How close the dense optimum comes to the exact one (enumeration of the active sets) on
/// random strictly convex QPs, relative to `max(1, |J|)`: rounding of the final KKT solve.
const EXACT_AGREEMENT: f64 = 1e-11;

/// The exact optimum of a strictly convex `qp` by enumeration: every choice of a side (or
/// none) per inequality row, equalities always held, with at most `n` rows held; the least
/// objective among the KKT points of those faces that meet every row (to 1e-12). `None`
/// when no face's point is feasible.
fn enumerate(qp: &DenseQp) -> Option<f64> {
    let n = qp.hessian.nrows();
    let m = qp.lo.len();
    let mut best: Option<f64> = None;
    // Per row: 0 = free, 1 = at hi, 2 = at lo; equalities always at hi.
    let mut choice = vec![0usize; m];
    loop {
        let held: Vec<(usize, f64)> = (0..m)
            .filter_map(|r| {
                if qp.lo[r] == qp.hi[r] {
                    Some((r, qp.hi[r]))
                } else {
                    match choice[r] {
                        1 if qp.hi[r].is_finite() => Some((r, qp.hi[r])),
                        2 if qp.lo[r].is_finite() => Some((r, qp.lo[r])),
                        _ => None,
                    }
                }
            })
            .collect();
        let k = held.len();
        if k <= n {
            let mut kkt = DMatrix::zeros(n + k, n + k);
            kkt.view_mut((0, 0), (n, n)).copy_from(&qp.hessian);
            let mut rhs = DVector::zeros(n + k);
            rhs.rows_mut(0, n).copy_from(&(-&qp.linear));
            for (i, &(r, b)) in held.iter().enumerate() {
                for j in 0..n {
                    kkt[(n + i, j)] = qp.rows[(r, j)];
                    kkt[(j, n + i)] = qp.rows[(r, j)];
                }
                rhs[n + i] = b;
            }
            if let Some(sol) = kkt.lu().solve(&rhs) {
                let x = sol.rows(0, n).into_owned();
                let ax = &qp.rows * &x;
                let feasible = (0..m).all(|r| {
                    let t = 1e-12 * qp.rows.row(r).norm().max(1.0) * x.amax().max(1.0);
                    ax[r] <= qp.hi[r] + t && ax[r] >= qp.lo[r] - t
                });
                if feasible && x.iter().all(|v| v.is_finite()) {
                    let j = 0.5 * x.dot(&(&qp.hessian * &x)) + qp.linear.dot(&x) + qp.constant;
                    best = Some(best.map_or(j, |b: f64| b.min(j)));
                }
            }
        }
        // The next choice vector (base 3, equality rows skipped).
        let mut r = 0;
        loop {
            if r == m {
                return best;
            }
            if qp.lo[r] == qp.hi[r] {
                r += 1;
                continue;
            }
            choice[r] += 1;
            if choice[r] < 3 {
                break;
            }
            choice[r] = 0;
            r += 1;
        }
    }
}

proptest::proptest! {
    #![proptest_config(proptest::prelude::ProptestConfig::with_cases(200))]
    /// On random strictly convex QPs (`H = B B' + I / 10`), the dense optimum, cold and
    /// warm-started, is the exact one (enumeration of the faces) to [`EXACT_AGREEMENT`].
    #[test]
    fn the_optimum_is_exact_on_strictly_convex_qps(
        n in 1usize..5,
        entries in proptest::collection::vec(-2.0f64..2.0, 16),
        x0 in proptest::collection::vec(-3.0f64..3.0, 7),
        widths in proptest::collection::vec(0.0f64..2.0, 4),
        rows in 0usize..5,
    ) {
        let mut qp = random_qp(n, n, &entries, &x0, &widths, rows);
        qp.hessian += DMatrix::identity(n, n) * 0.1;
        let Some(exact) = enumerate(&qp) else { return Ok(()) };
        let mut solver = ActiveSet::new(qp.clone()).unwrap();
        let QpOutcome::Solved { objective, warm, .. } = solver.solve(None).unwrap() else {
            proptest::prop_assert!(false, "infeasible, exact {}", exact);
            unreachable!()
        };
        proptest::prop_assert!((objective - exact).abs() <= EXACT_AGREEMENT * exact.abs().max(1.0),
            "active set {} vs exact {}", objective, exact);
        let last = qp.rows.nrows() - 1;
        let mid = 0.5 * (qp.lo[last] + qp.hi[last]);
        solver.set_row_bounds(last, mid, qp.hi[last]);
        let mut child = qp.clone();
        child.lo[last] = mid;
        if let (Some(e), QpOutcome::Solved { objective, .. }) =
            (enumerate(&child), solver.solve(Some(&warm)).unwrap())
        {
            proptest::prop_assert!((objective - e).abs() <= EXACT_AGREEMENT * e.abs().max(1.0),
                "warm child {} vs exact {}", objective, e);
        }
    }
}

proptest::proptest! {
    #![proptest_config(proptest::prelude::ProptestConfig::with_cases(200))]
    /// On random small QPs (semidefinite Hessians included) the dual active-set optimum is
    /// Clarabel's (at 1e-12 tolerances), cold and warm-started from a neighbouring QP's
    /// working set, to [`CLARABEL_AGREEMENT`] relative to `max(1, |J|)`.
    #[test]
    fn the_optimum_is_clarabels(
        n in 1usize..7,
        rank in 0usize..7,
        entries in proptest::collection::vec(-2.0f64..2.0, 16),
        x0 in proptest::collection::vec(-3.0f64..3.0, 7),
        widths in proptest::collection::vec(0.0f64..2.0, 4),
        rows in 0usize..9,
    ) {
        let qp = random_qp(n, rank.min(n), &entries, &x0, &widths, rows);
        let Some(reference) = clarabel(&qp) else { return Ok(()) };
        let mut solver = ActiveSet::new(qp.clone()).unwrap();
        let QpOutcome::Solved { objective, warm, .. } = solver.solve(None).unwrap() else {
            proptest::prop_assert!(false, "infeasible, clarabel {}", reference);
            unreachable!()
        };
        let tol = CLARABEL_AGREEMENT * reference.abs().max(1.0);
        proptest::prop_assert!((objective - reference).abs() <= tol,
            "active set {} vs clarabel {}", objective, reference);
        // A child: the last column's box moved to its upper half.
        let last = qp.rows.nrows() - 1;
        let (lo, hi) = (qp.lo[last], qp.hi[last]);
        let mid = 0.5 * (lo + hi);
        solver.set_row_bounds(last, mid, hi);
        let mut child = qp.clone();
        child.lo[last] = mid;
        match (clarabel(&child), solver.solve(Some(&warm)).unwrap()) {
            (Some(r), QpOutcome::Solved { objective, .. }) => {
                proptest::prop_assert!((objective - r).abs() <= CLARABEL_AGREEMENT * r.abs().max(1.0),
                    "warm child {} vs clarabel {}", objective, r);
            }
            (None, _) => {}
            (Some(r), QpOutcome::Infeasible { .. }) => {
                proptest::prop_assert!(false, "warm child infeasible, clarabel {}", r);
            }
        }
    }
}

/// The lazily computed image of every row is the full substitution's `L^{-1} a_i` scaled to
/// unit norm, to the bit, for simple bounds (one coefficient, not necessarily one) and rows
/// that start late too: the substitution from the first nonzero column only skips the zero
/// multiples a full one adds above it. The row norms from the nonzeros are the dense rows'.
#[test]
fn a_row_image_is_the_full_substitutions_to_the_bit() {
    let entries = [0.7, -1.3, 0.4, 2.0, -0.2, 1.1, -0.9, 0.3];
    let mut qp = random_qp(5, 3, &entries, &[0.5, -1.0, 2.0, 0.0, 1.0], &[1.0, 0.5], 4);
    let extra = DMatrix::from_row_slice(
        3,
        5,
        &[
            0.0, 0.0, 2.5, 0.0, 0.0, // 2.5 x3 <= 1: a simple bound with a coefficient
            0.0, 0.0, 0.0, 1.0, -4.0, // a row that starts at the fourth column
            0.0, 0.0, 0.0, 0.0, 0.0, // an empty row
        ],
    );
    let rows = qp.rows.nrows();
    qp.rows = qp.rows.clone().insert_rows(rows, 3, 0.0);
    qp.rows.view_mut((rows, 0), (3, 5)).copy_from(&extra);
    qp.lo.extend([f64::NEG_INFINITY, -1.0, f64::NEG_INFINITY]);
    qp.hi.extend([1.0, 1.0, 1.0]);
    let solver = ActiveSet::new(qp.clone()).unwrap();
    let full = solver
        .chol
        .l()
        .solve_lower_triangular(&qp.rows.transpose())
        .unwrap();
    for (row, column) in full.column_iter().enumerate() {
        let nrm = column.norm();
        let (unit, norm) = if nrm > 0.0 {
            (column / nrm, nrm)
        } else {
            (column.into_owned(), 1.0)
        };
        let image = solver.image(row).unwrap();
        let row_norm = qp.rows.row(row).norm();
        assert_eq!(
            solver.norms[row],
            if row_norm > 0.0 { row_norm } else { 1.0 }
        );
        assert_eq!(image.unit, unit, "row {row}");
        assert_eq!(image.norm, norm, "row {row}");
        assert_eq!(image.sq, unit.norm_squared(), "row {row}");
    }
}

/// `min 1/2 |x - c|^2` over a box: the optimum is `c` clamped into the box, and the working
/// set it ends with holds exactly the bounds that clamp, on their sides.
#[test]
fn bounds_active_at_the_optimum_clamp_it() {
    let c = [2.0, -3.0, 0.25, 0.5];
    let qp = DenseQp {
        hessian: DMatrix::identity(4, 4),
        linear: DVector::from_iterator(4, c.iter().map(|v| -v)),
        constant: 0.0,
        rows: DMatrix::identity(4, 4),
        lo: vec![-1.0, -1.0, -1.0, 0.5],
        hi: vec![1.0, 1.0, 1.0, 2.0],
    };
    let solver = ActiveSet::new(qp).unwrap();
    let QpOutcome::Solved { x, warm, .. } = solver.solve(None).unwrap() else {
        panic!("infeasible");
    };
    let expected = [1.0, -1.0, 0.25, 0.5];
    for (xi, ei) in x.iter().zip(expected) {
        assert!((xi - ei).abs() < 1e-12, "{x} vs {expected:?}");
    }
    let mut active: Vec<(usize, bool)> = warm.active.iter().map(|&(r, u, _)| (r, u)).collect();
    active.sort_unstable();
    // Column 3 sits at its lower bound with a zero gradient: held or not, both are optimal.
    active.retain(|&(r, _)| r != 3);
    assert_eq!(active, [(0, true), (1, false)]);
    assert!(warm.active.iter().all(|&(_, _, lambda)| lambda >= 0.0));
}

/// A fixed binary (its bound row an equality) switches a big-M row `u - M b <= 0`: fixed at
/// 0 it holds `u` at 0, fixed at 1 it frees `u` to its unconstrained optimum; the same
/// solver, warm-started from one fixing to the other.
#[test]
fn a_fixed_binary_switches_its_big_m_row() {
    let big_m = 100.0;
    // Columns (u, b): min 1/2 (u - 3)^2 (b has no curvature: semidefinite).
    let qp = DenseQp {
        hessian: DMatrix::from_row_slice(2, 2, &[1.0, 0.0, 0.0, 0.0]),
        linear: DVector::from_vec(vec![-3.0, 0.0]),
        constant: 4.5,
        rows: DMatrix::from_row_slice(3, 2, &[1.0, -big_m, 1.0, 0.0, 0.0, 1.0]),
        lo: vec![f64::NEG_INFINITY, -10.0, 0.0],
        hi: vec![0.0, 10.0, 0.0],
    };
    let mut solver = ActiveSet::new(qp).unwrap();
    let QpOutcome::Solved {
        x, objective, warm, ..
    } = solver.solve(None).unwrap()
    else {
        panic!("infeasible");
    };
    assert!(x[0].abs() < 1e-10 && x[1].abs() < 1e-12, "{x}");
    assert!((objective - 4.5).abs() < 1e-9, "{objective}");
    solver.set_row_bounds(2, 1.0, 1.0);
    let QpOutcome::Solved { x, objective, .. } = solver.solve(Some(&warm)).unwrap() else {
        panic!("infeasible");
    };
    assert!(
        (x[0] - 3.0).abs() < 1e-9 && (x[1] - 1.0).abs() < 1e-12,
        "{x}"
    );
    assert!(objective.abs() < 1e-9, "{objective}");
}

/// Degenerate bounds: a column bound repeated as a general row, a simple bound with a
/// coefficient other than one on the same column, and an equality on a column that also has
/// a box. The duplicates are dependent on each other when both are active; the optimum is
/// still the exact one.
#[test]
fn duplicate_and_scaled_bounds_are_dependent_not_wrong() {
    // min 1/2 |x|^2 - 4 x1 - 4 x2 over x1 <= 1 (twice, and as 2 x1 <= 2), x2 = 0.5 in a box.
    let qp = DenseQp {
        hessian: DMatrix::identity(2, 2),
        linear: DVector::from_vec(vec![-4.0, -4.0]),
        constant: 0.0,
        rows: DMatrix::from_row_slice(5, 2, &[1.0, 0.0, 1.0, 0.0, 2.0, 0.0, 0.0, 1.0, 0.0, 1.0]),
        lo: vec![-5.0, f64::NEG_INFINITY, f64::NEG_INFINITY, 0.5, -1.0],
        hi: vec![1.0, 1.0, 2.0, 0.5, 1.0],
    };
    let exact = 0.5 * (1.0 + 0.25) - 4.0 - 2.0;
    let solver = ActiveSet::new(qp.clone()).unwrap();
    let QpOutcome::Solved {
        x, objective, warm, ..
    } = solver.solve(None).unwrap()
    else {
        panic!("infeasible");
    };
    assert!(
        (x[0] - 1.0).abs() < 1e-12 && (x[1] - 0.5).abs() < 1e-12,
        "{x}"
    );
    assert!((objective - exact).abs() < 1e-12, "{objective} vs {exact}");
    // One of the three copies of `x1 <= 1` holds it; the others are dependent on it.
    let copies = warm.active.iter().filter(|&&(r, _, _)| r < 3).count();
    assert_eq!(copies, 1, "{:?}", warm.active);
    // Warm-started again from its own working set: the same point.
    let QpOutcome::Solved { x: again, .. } = solver.solve(Some(&warm)).unwrap() else {
        panic!("infeasible");
    };
    assert!((&again - &x).amax() < 1e-12, "{again} vs {x}");
    // Contradictory bounds on one column (the box's lower side above the duplicate's upper
    // one) are infeasible, with a certificate.
    let mut infeasible = ActiveSet::new(qp).unwrap();
    infeasible.set_row_bounds(0, 1.5, 3.0);
    assert!(matches!(
        infeasible.solve(None).unwrap(),
        QpOutcome::Infeasible { .. }
    ));
}

/// The outcome says whether its point is the polished KKT point: only when the polish was
/// asked for, and then on a QP whose working set's KKT point is its optimum.
#[test]
fn the_outcome_says_whether_it_was_polished() {
    let qp = DenseQp {
        hessian: DMatrix::identity(2, 2),
        linear: DVector::from_vec(vec![-1.0, -1.0]),
        constant: 0.0,
        rows: DMatrix::from_row_slice(1, 2, &[1.0, 1.0]),
        lo: vec![f64::NEG_INFINITY],
        hi: vec![1.0],
    };
    let solver = ActiveSet::new(qp).unwrap();
    for (polish, expected) in [(true, true), (false, false)] {
        let QpOutcome::Solved { polished, .. } = solver.solve_with(None, polish).unwrap() else {
            panic!("infeasible");
        };
        assert_eq!(polished, expected, "polish {polish}");
    }
}
