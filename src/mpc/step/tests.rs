//! The exact cost against brute force: enumerate the binaries, solve each convex QP
//! subproblem exactly by active-set enumeration (every subset of at most `n` active
//! constraints, its KKT system, feasibility), take the best.

use nalgebra::{DMatrix, DVector};

use super::*;
use crate::milp::{Method, SolveOptions};

const N: usize = 3;
const OFF: (f64, f64) = (0.001, 0.01);
const ON: (f64, f64) = (21.2, 26.5);

struct Toy {
    g: [f64; N],
    c: [f64; N],
    y_min: [Option<f64>; N],
    q: f64,
    r: f64,
    reference: f64,
}

impl Toy {
    /// `y_{i+1} = c_i + sum_{j <= i} g_{i-j} u_j`: the rows of the map u -> y.
    fn gmat(&self) -> DMatrix<f64> {
        DMatrix::from_fn(N, N, |i, j| if j <= i { self.g[i - j] } else { 0.0 })
    }

    fn cost(&self, u: &DVector<f64>) -> f64 {
        let y = self.gmat() * u + DVector::from_column_slice(&self.c);
        y.iter()
            .map(|v| self.q * (v - self.reference).powi(2))
            .sum::<f64>()
            + u.iter().map(|v| self.r * v * v).sum::<f64>()
    }

    /// Constraints `A u <= b` for a binary assignment.
    fn constraints(&self, on: [bool; N]) -> (Vec<DVector<f64>>, Vec<f64>) {
        let mut a = Vec::new();
        let mut b = Vec::new();
        for (j, &is_on) in on.iter().enumerate() {
            let (lo, hi) = if is_on { ON } else { OFF };
            let mut e = DVector::zeros(N);
            e[j] = 1.0;
            a.push(e.clone());
            b.push(hi);
            a.push(-e);
            b.push(-lo);
        }
        let gm = self.gmat();
        for (i, ymin) in self.y_min.iter().enumerate() {
            if let Some(ymin) = ymin {
                // y_i >= ymin  <=>  -G_i u <= c_i - ymin
                a.push(-gm.row(i).transpose());
                b.push(self.c[i] - ymin);
            }
        }
        (a, b)
    }

    /// The Hessian of the cost in the inputs, `2 q G'G + 2 r I`.
    fn hessian(&self) -> DMatrix<f64> {
        let gm = self.gmat();
        (gm.transpose() * &gm) * (2.0 * self.q) + DMatrix::identity(N, N) * (2.0 * self.r)
    }

    fn brute_force(&self) -> Option<f64> {
        let gm = self.gmat();
        let h = self.hessian();
        let lin = gm.transpose()
            * (DVector::from_column_slice(&self.c).add_scalar(-self.reference))
            * (2.0 * self.q);
        let mut best: Option<f64> = None;
        for mask in 0..(1u32 << N) {
            let on = [mask & 1 != 0, mask & 2 != 0, mask & 4 != 0];
            let (a, b) = self.constraints(on);
            let m = a.len();
            for subset in 0u32..(1u32 << m) {
                let active: Vec<usize> = (0..m).filter(|i| subset & (1 << i) != 0).collect();
                if active.len() > N {
                    continue;
                }
                let k = active.len();
                let mut kkt = DMatrix::zeros(N + k, N + k);
                kkt.view_mut((0, 0), (N, N)).copy_from(&h);
                let mut rhs = DVector::zeros(N + k);
                rhs.rows_mut(0, N).copy_from(&(-&lin));
                for (r, &ci) in active.iter().enumerate() {
                    for j in 0..N {
                        kkt[(N + r, j)] = a[ci][j];
                        kkt[(j, N + r)] = a[ci][j];
                    }
                    rhs[N + r] = b[ci];
                }
                let Some(sol) = kkt.lu().solve(&rhs) else {
                    continue;
                };
                let u = sol.rows(0, N).into_owned();
                if a.iter().zip(&b).all(|(ai, bi)| ai.dot(&u) <= bi + 1e-9) {
                    let c = self.cost(&u);
                    best = Some(best.map_or(c, |b: f64| b.min(c)));
                }
            }
        }
        best
    }

    fn solve(&self, tolerance: f64, method: Method) -> Option<f64> {
        self.solve_with(tolerance, method, crate::milp::QpSolver::default())
    }

    fn solve_with(
        &self,
        tolerance: f64,
        method: Method,
        relaxations: crate::milp::QpSolver,
    ) -> Option<f64> {
        match self.plan(
            tolerance,
            method,
            relaxations,
            crate::milp::kelley::MAX_ROUNDS,
        ) {
            StepSolution::Solved(p) => Some(p.cost),
            StepSolution::Infeasible { .. } => None,
            StepSolution::Limit { .. } => panic!("limit"),
        }
    }

    /// The step's outcome, Kelley's loop limited to `max_cut_rounds`.
    fn plan(
        &self,
        tolerance: f64,
        method: Method,
        relaxations: crate::milp::QpSolver,
        max_cut_rounds: usize,
    ) -> StepSolution {
        let (mut model, cost) = self.problem();
        let mut warm = WarmPoints::default();
        let highs = SolveOptions {
            time_limit_s: Some(30.0),
            mip_rel_gap: Some(1e-9),
            ..SolveOptions::default()
        };
        let backend = Backend {
            method,
            highs,
            tolerance,
            mip_gap: 0.0,
            max_nodes: crate::milp::DEFAULT_MAX_NODES,
            relaxations,
            branching: crate::milp::Branching::default(),
            start: None,
            keep_incumbent: true,
            max_cut_rounds,
        };
        let budget = Budget::default();
        solve_plan(&mut model, cost, &backend, &budget, false, &mut warm, 0).unwrap()
    }

    /// The step's model and its cost.
    fn problem(&self) -> (MilpModel, Cost) {
        let mut model = MilpModel::new();
        let u: Vec<VarId> = (0..N)
            .map(|j| {
                model.add_var(
                    format!("u{j}"),
                    VarKind::Continuous,
                    0.0,
                    ON.1,
                    Origin::default(),
                )
            })
            .collect();
        for (j, &uj) in u.iter().enumerate() {
            let b = model.add_var(
                format!("b{j}"),
                VarKind::Binary,
                0.0,
                1.0,
                Origin::default(),
            );
            // u >= OFF.0 + (ON.0 - OFF.0) b and u <= OFF.1 + (ON.1 - OFF.1) b.
            let mut lo = LinExpr::term(uj, 1.0);
            lo.add_term(b, -(ON.0 - OFF.0));
            model.add_ge(format!("lo{j}"), lo, OFF.0, Origin::default());
            let mut hi = LinExpr::term(uj, 1.0);
            hi.add_term(b, -(ON.1 - OFF.1));
            model.add_le(format!("hi{j}"), hi, OFF.1, Origin::default());
        }
        let ys: Vec<LinExpr> = (0..N)
            .map(|i| {
                let mut e = LinExpr::constant(self.c[i]);
                for (j, &uj) in u.iter().enumerate().take(i + 1) {
                    e.add_term(uj, self.g[i - j]);
                }
                e
            })
            .collect();
        for (i, ymin) in self.y_min.iter().enumerate() {
            if let Some(ymin) = ymin {
                model.add_ge(format!("y{i}"), ys[i].clone(), *ymin, Origin::default());
            }
        }
        let spec = CostSpec {
            kind: CostKind::Exact,
            outputs: vec![(0, self.q, self.reference)],
            schedules: vec![None],
            inputs: vec![(0, self.r)],
            rates: Vec::new(),
            rate_limits: Vec::new(),
        };
        let cost = add_cost(&mut model, &spec, &[(None, ys)], &[u], &[], 0);
        (model, cost)
    }

    /// How far DAQP's optimum may be from brute force's `optimum`: 1e-8 (relative), plus,
    /// when DAQP flags its answer inexact, the bound DAQP gives for the suboptimality of its
    /// branch and bound over a singular Hessian (daqp_prox.c, `daqp_bnb_prox`): each column
    /// `j` without curvature is regularised by `eps / w_j^2 * x_j^2 / 2` (`w_j` the width of
    /// its bounds), which costs at most `n * eps / 2` when every box holds 0, with `eps =
    /// sqrt(zero_tol) * max_j H_jj w_j^2` (at least the binding's `PROX_WEIGHT * max(1, max_j
    /// H_jj)`). The saved case `d997531e` was inexact by 4.4e-6 (1.3e-8 relative); this bound
    /// was 1.7e-2 there.
    fn daqp_tolerance(&self, exit: crate::milp::daqp::DaqpExit, optimum: f64) -> f64 {
        /// DAQP's default `zero_tol` (constants.h).
        const DAQP_ZERO_TOL: f64 = 1e-11;
        let exact = 1e-8 * optimum.max(1.0);
        if exit != crate::milp::daqp::DaqpExit::OptimalInexact {
            return exact;
        }
        let max_diag = self.hessian().diagonal().max();
        // The inputs' columns span [0, ON.1]; the binaries' [0, 1] have no curvature.
        let eps = (DAQP_ZERO_TOL.sqrt() * max_diag * ON.1 * ON.1)
            .max(crate::milp::active_set::PROX_WEIGHT * max_diag.max(1.0));
        exact + (2 * N) as f64 * eps / 2.0
    }

    /// DAQP's branch and bound on the step's problem, called directly (not through
    /// [`Method::Daqp`], which hands what DAQP does not decide to the crate's own search).
    fn daqp(&self, gap: f64) -> crate::milp::daqp::DaqpSolution {
        let (model, mut cost) = self.problem();
        let squares = cost.take_squares(&WarmPoints::default());
        let opts = crate::milp::daqp::DaqpOptions {
            gap,
            time_limit_s: None,
        };
        crate::milp::daqp::solve(&model, &squares, &opts)
            .unwrap()
            .expect("DAQP takes the toy's binaries")
    }
}

fn toys() -> Vec<Toy> {
    let mut v = Vec::new();
    for (gi, g) in [[1.2, 0.8, 0.5], [0.3, 0.9, 0.4], [2.0, 0.1, 0.05]]
        .into_iter()
        .enumerate()
    {
        for (ci, c) in [[20.0, 22.0, 23.0], [38.0, 39.0, 41.0], [10.0, 12.0, 15.0]]
            .into_iter()
            .enumerate()
        {
            for r in [10.0, 0.1] {
                let y_min = match (gi + ci) % 3 {
                    0 => [None, None, Some(40.0)],
                    1 => [None, Some(40.0), Some(40.0)],
                    _ => [None, None, None],
                };
                v.push(Toy {
                    g,
                    c,
                    y_min,
                    q: 1.0,
                    r,
                    reference: 40.0,
                });
            }
        }
    }
    v
}

fn exact_cost_matches_brute_force(method: Method) {
    let tol = 1e-6;
    let mut feasible = 0;
    for (i, toy) in toys().iter().enumerate() {
        let brute = toy.brute_force();
        let oa = toy.solve(tol, method);
        match (brute, oa) {
            (Some(b), Some(o)) => {
                feasible += 1;
                // The plan's true J is within the tolerance of the optimum (plus HiGHS's
                // gap and feasibility slack).
                assert!(
                    o >= b - 1e-6 * b.max(1.0),
                    "toy {i}: oa {o} below optimum {b}"
                );
                assert!(
                    o <= b + 2.0 * tol * b.max(1.0),
                    "toy {i}: oa {o} vs brute {b}"
                );
            }
            (None, None) => {}
            other => panic!("toy {i}: feasibility differs: {other:?}"),
        }
    }
    assert!(feasible >= 10, "only {feasible} feasible toys");
}

impl Toy {
    /// The problem the property tests draw: output bounds of 40 where `constrained`,
    /// tracking 40 with weight 1.
    fn random(g: [f64; N], c: [f64; N], constrained: [bool; N], r: f64) -> Toy {
        Toy {
            g,
            c,
            y_min: constrained.map(|on| on.then_some(40.0)),
            q: 1.0,
            r,
            reference: 40.0,
        }
    }
}

/// How close Clarabel's branch and bound comes to the exact optimum (relative to `max(1, J)`).
/// Its relaxations stop at Clarabel's default tolerances (1e-8 for the gap and the residuals)
/// on the equilibrated QP without its constant (the references squared, up to thousands),
/// and a residual moves the cost by its multiplier times it (multipliers in the thousands
/// where a weak input must lift an output bound). Measured over 60 runs of 256 cases, the
/// distance was at most 3.3e-7 of J; two cases in about 80 000 reached 7.1e-7 (above the
/// optimum) and 1.06e-6 (below it), the second failing the 1e-6 this constant had then.
const CLARABEL_AGREEMENT: f64 = 1e-5;

proptest::proptest! {
    #![proptest_config(proptest::prelude::ProptestConfig::with_cases(256))]
    /// Random 3-step problems: branch and bound and brute force agree on feasibility
    /// and on the optimal J.
    #[test]
    fn branch_and_bound_matches_brute_force_on_random_problems(
        g in proptest::array::uniform3(0.05f64..2.0),
        c in proptest::array::uniform3(5.0f64..45.0),
        constrained in proptest::array::uniform3(proptest::bool::ANY),
        r in 0.05f64..20.0,
    ) {
        let toy = Toy::random(g, c, constrained, r);
        let tol = 1e-6;
        match (toy.brute_force(), toy.solve(tol, Method::BranchAndBound)) {
            (Some(b), Some(o)) => {
                proptest::prop_assert!(o >= b - 1e-6 * b.max(1.0), "bnb {} below optimum {}", o, b);
                proptest::prop_assert!(o <= b + 2.0 * tol * b.max(1.0), "bnb {} vs brute {}", o, b);
            }
            (None, None) => {}
            other => proptest::prop_assert!(false, "feasibility differs: {:?}", other),
        }
    }

    /// The same with the dense dual active-set relaxations, warm-started from the parent
    /// node, at a gap of 1e-10: the branch and bound's optimum is brute force's to issue
    /// 25's 1e-8 (relative), and the Clarabel relaxations' to Clarabel's own accuracy
    /// ([`CLARABEL_AGREEMENT`]).
    #[test]
    fn dual_active_set_branch_and_bound_matches_brute_force(
        g in proptest::array::uniform3(0.05f64..2.0),
        c in proptest::array::uniform3(5.0f64..45.0),
        constrained in proptest::array::uniform3(proptest::bool::ANY),
        r in 0.05f64..20.0,
    ) {
        let toy = Toy::random(g, c, constrained, r);
        let tol = 1e-10;
        let dense = toy.solve_with(tol, Method::BranchAndBound, crate::milp::QpSolver::DualActiveSet);
        let interior = toy.solve_with(tol, Method::BranchAndBound, crate::milp::QpSolver::Clarabel);
        match (toy.brute_force(), dense, interior) {
            (Some(b), Some(o), Some(i)) => {
                proptest::prop_assert!((o - b).abs() <= 1e-8 * b.max(1.0), "dense bnb {} vs brute {} (clarabel bnb {})", o, b, i);
                proptest::prop_assert!((o - i).abs() <= CLARABEL_AGREEMENT * b.max(1.0), "dense bnb {} vs clarabel bnb {} (brute {})", o, i, b);
            }
            (None, None, None) => {}
            other => proptest::prop_assert!(false, "feasibility differs: {:?}", other),
        }
    }
}

proptest::proptest! {
    #![proptest_config(proptest::prelude::ProptestConfig::with_cases(256))]
    /// DAQP's branch and bound (the vendored C sources) on the same random problems, at a
    /// gap of 1e-10: its optimum is brute force's, and the dense dual active set's, to 1e-8
    /// (relative; an answer DAQP flags inexact to its own bias, [`Toy::daqp_tolerance`]), and
    /// it reports infeasibility exactly where brute force finds none. Where
    /// it decides nothing on a feasible problem (its working set cycled: one run in about 50
    /// of 256 cases met one), the backend hands the step to the crate's own search, and
    /// `Method::Daqp`'s answer is still brute force's.
    #[test]
    fn daqp_branch_and_bound_matches_brute_force(
        g in proptest::array::uniform3(0.05f64..2.0),
        c in proptest::array::uniform3(5.0f64..45.0),
        constrained in proptest::array::uniform3(proptest::bool::ANY),
        r in 0.05f64..20.0,
    ) {
        let toy = Toy::random(g, c, constrained, r);
        let daqp = toy.daqp(1e-10);
        let dense = toy.solve_with(1e-10, Method::BranchAndBound, crate::milp::QpSolver::DualActiveSet);
        match (toy.brute_force(), daqp.objective, dense) {
            (Some(b), Some(o), Some(d)) => {
                let within = toy.daqp_tolerance(daqp.exit, b);
                proptest::prop_assert!((o - b).abs() <= within, "daqp {} ({:?}) vs brute {} (dense bnb {}, allowed {})", o, daqp.exit, b, d, within);
                proptest::prop_assert!((o - d).abs() <= within, "daqp {} ({:?}) vs dense bnb {} (brute {})", o, daqp.exit, d, b);
            }
            (None, None, None) => proptest::prop_assert_eq!(daqp.exit, crate::milp::daqp::DaqpExit::Infeasible),
            (Some(b), None, Some(_)) if daqp.exit != crate::milp::daqp::DaqpExit::Infeasible => {
                let backend = toy.solve_with(1e-10, Method::Daqp, crate::milp::QpSolver::DualActiveSet);
                let handed_on = backend.is_some_and(|o| (o - b).abs() <= 1e-8 * b.max(1.0));
                proptest::prop_assert!(handed_on, "daqp {:?} undecided, the backend gives {:?} against brute {}", daqp.exit, backend, b);
            }
            other => proptest::prop_assert!(false, "feasibility differs: {:?} ({:?})", other, daqp.exit),
        }
    }
}

proptest::proptest! {
    #![proptest_config(proptest::prelude::ProptestConfig::with_cases(128))]
    /// DAQP's workspace kept across a sequence of steps (`milp::DaqpWorkspace`) is right
    /// wherever it decides, and decides wherever a fresh setup does. The steps share `H` and
    /// the rows (the same `g`, `r` and constrained outputs) and differ in the free response
    /// `c`, which moves `f` and the rows' bounds, as a receding horizon's steps do; so every
    /// step after the first keeps the setup, unless an update failed and it was set up afresh.
    ///
    /// The reference is brute force, not a fresh setup: DAQP's working set can cycle (exit
    /// -2) on a feasible problem, and a kept setup, whose update leaves a slightly different
    /// factor, can then end at the optimum where the fresh one cycles (the saved case
    /// `531870d1`) as well as the other way round (a kept solve that does not end at an
    /// optimum is redone from a fresh setup, so that case must come out as the fresh one).
    #[test]
    fn the_kept_workspace_solves_as_a_fresh_setup(
        g in proptest::array::uniform3(0.05f64..2.0),
        cs in proptest::collection::vec(proptest::array::uniform3(5.0f64..45.0), 2..6),
        constrained in proptest::array::uniform3(proptest::bool::ANY),
        r in 0.05f64..20.0,
    ) {
        let opts = crate::milp::daqp::DaqpOptions { gap: 1e-10, time_limit_s: None };
        let mut workspace = crate::milp::DaqpWorkspace::default();
        for c in &cs {
            let toy = Toy::random(g, *c, constrained, r);
            let (model, mut cost) = toy.problem();
            let squares = cost.take_squares(&WarmPoints::default());
            let kept = crate::milp::daqp::solve_in(&mut workspace, &model, &squares, &opts).unwrap().unwrap();
            let fresh = crate::milp::daqp::solve(&model, &squares, &opts).unwrap().unwrap();
            let decided = |exit: crate::milp::daqp::DaqpExit| {
                exit.status() == SolveStatus::Optimal || exit == crate::milp::daqp::DaqpExit::Infeasible
            };
            match (toy.brute_force(), kept.objective) {
                (Some(b), Some(o)) => proptest::prop_assert!((o - b).abs() <= toy.daqp_tolerance(kept.exit, b), "kept {} ({:?}) vs brute {}", o, kept.exit, b),
                (None, None) => proptest::prop_assert_eq!(kept.exit, crate::milp::daqp::DaqpExit::Infeasible),
                (Some(b), None) => {
                    proptest::prop_assert_ne!(kept.exit, crate::milp::daqp::DaqpExit::Infeasible, "kept says infeasible, brute force finds {}", b);
                    proptest::prop_assert!(!decided(fresh.exit), "kept undecided ({:?}) where a fresh setup decides ({:?})", kept.exit, fresh.exit);
                }
                (None, Some(o)) => proptest::prop_assert!(false, "kept finds {} ({:?}) on an infeasible problem", o, kept.exit),
            }
        }
        let (kept, fresh) = workspace.setups();
        // At least one setup per step (a retry after a kept setup adds one).
        proptest::prop_assert!(kept + fresh >= cs.len());
        proptest::prop_assert!(fresh >= 1);
    }
}

/// On a sequence of steps that differ only in `f` and the bounds, the workspace sets up once
/// and keeps that setup for every later step.
#[test]
fn a_step_with_the_last_steps_matrices_keeps_daqps_setup() {
    let opts = crate::milp::daqp::DaqpOptions {
        gap: 1e-10,
        time_limit_s: None,
    };
    let mut workspace = crate::milp::DaqpWorkspace::default();
    for c in [[10.0, 30.0, 30.0], [12.0, 35.0, 31.0], [9.0, 25.0, 44.0]] {
        let (model, mut cost) =
            Toy::random([0.5, 0.3, 0.2], c, [false, true, false], 1.0).problem();
        let squares = cost.take_squares(&WarmPoints::default());
        let sol = crate::milp::daqp::solve_in(&mut workspace, &model, &squares, &opts)
            .unwrap()
            .unwrap();
        assert_eq!(sol.exit.status(), SolveStatus::Optimal, "{:?}", sol.exit);
    }
    assert_eq!(workspace.setups(), (2, 1));
    // Another `H` (another input weight): set up afresh.
    let (model, mut cost) = Toy::random(
        [0.5, 0.3, 0.2],
        [10.0, 20.0, 30.0],
        [false, true, false],
        2.0,
    )
    .problem();
    let squares = cost.take_squares(&WarmPoints::default());
    crate::milp::daqp::solve_in(&mut workspace, &model, &squares, &opts).unwrap();
    assert_eq!(workspace.setups(), (2, 2));
}

/// Kelley's loop stopped after one cut round: the step is not an error but a plan, the
/// last round's, marked unconverged with its gap; it meets the spec's rows (its cost is
/// at least brute force's optimum, which it would undercut if it broke one) and its gap
/// is a true bound (the optimum is at least `J (1 - gap)`).
#[test]
fn an_unconverged_cost_is_an_incumbent_with_its_gap() {
    let mut unconverged = 0;
    for (i, toy) in toys().iter().enumerate() {
        let Some(brute) = toy.brute_force() else {
            continue;
        };
        let outcome = toy.plan(1e-9, Method::Highs, crate::milp::QpSolver::default(), 1);
        let StepSolution::Solved(plan) = outcome else {
            panic!("toy {i}: {outcome:?}");
        };
        let Some(rounds) = plan.unconverged else {
            // One round sufficed (the seed tangents met the tolerance).
            assert_eq!(plan.gap, None, "toy {i}");
            continue;
        };
        unconverged += 1;
        assert_eq!(rounds, 1, "toy {i}");
        let gap = plan.gap.unwrap();
        assert!(gap > 1e-9, "toy {i}: gap {gap}");
        assert!(
            plan.cost >= brute - 1e-6 * brute.max(1.0),
            "toy {i}: {} below {brute}",
            plan.cost
        );
        assert!(
            brute >= plan.cost - gap * plan.cost.max(1.0) - 1e-6 * brute.max(1.0),
            "toy {i}: optimum {brute} below the bound of {} (gap {gap})",
            plan.cost
        );
    }
    assert!(unconverged >= 5, "only {unconverged} toys left unconverged");
}

#[test]
fn branch_and_bound_matches_brute_force() {
    exact_cost_matches_brute_force(Method::BranchAndBound);
}

#[test]
fn outer_approximation_matches_brute_force() {
    exact_cost_matches_brute_force(Method::Highs);
}

/// The saved case `e88dc440`: with the heat pump's first sample off (`b0 = 0`) the output
/// bound `y0 >= 40` needs `u0 >= 0.01068` against the off band's `u0 <= 0.01`, so every node
/// with `b0 = 0` is infeasible by 7e-4. The dense solver returned such a node "solved" with
/// `b0 = 1.2e-5`, and the plan cost 159.2 against the true optimum 643.4 (all three samples
/// on). Its nodes now go to Clarabel when the point leaves the node's integer bounds.
#[test]
fn an_infeasible_node_the_dense_solver_misjudges_is_not_a_plan() {
    let toy = Toy::random(
        [0.8681559226831482, 0.829799294295796, 0.05],
        [39.99072577643823, 15.087936344925334, 5.0],
        [true, false, false],
        0.13192846565516556,
    );
    let optimum = toy.brute_force().unwrap();
    for relaxations in [
        crate::milp::QpSolver::DualActiveSet,
        crate::milp::QpSolver::Clarabel,
    ] {
        let StepSolution::Solved(plan) = toy.plan(
            1e-10,
            Method::BranchAndBound,
            relaxations,
            crate::milp::kelley::MAX_ROUNDS,
        ) else {
            panic!("{relaxations:?}: no plan");
        };
        let within = CLARABEL_AGREEMENT * optimum.max(1.0);
        assert!(
            (plan.cost - optimum).abs() <= within,
            "{relaxations:?}: {} against brute force's {optimum}",
            plan.cost
        );
        let on = plan.values.get(3..6).unwrap();
        assert!(
            on.iter().all(|b| (b - 1.0).abs() < 1e-6),
            "{relaxations:?}: {on:?}"
        );
    }
}

/// The point a term gets by bisection over all the points: what [`PointWalk::point`] must
/// return for any order of lookups.
fn bisected(points: &[((TermKind, u32), f64)], kind: TermKind, sample: u32) -> Option<f64> {
    let end = points.partition_point(|&(k, _)| k <= (kind, sample));
    points
        .get(..end)
        .and_then(<[_]>::last)
        .filter(|&&((k, _), _)| k == kind)
        .map(|&(_, v)| v)
}

proptest::proptest! {
    /// The walk's points are the bisection's, for lookups in key order (a step's cost) and
    /// in any other order, over points with gaps in their samples and missing terms.
    #[test]
    fn the_walk_finds_each_terms_point_as_bisection_does(
        samples in proptest::collection::btree_set((0usize..3, 0usize..3, 0u32..12), 0..20),
        lookups in proptest::collection::vec((0usize..3, 0usize..3, 0u32..14), 0..30),
        sorted in proptest::bool::ANY,
    ) {
        let kind = |variant: usize, entry: usize| match variant {
            0 => TermKind::Output(entry),
            1 => TermKind::Input(entry),
            _ => TermKind::Rate(entry),
        };
        let mut points: Vec<((TermKind, u32), f64)> = samples
            .iter()
            .map(|&(v, e, s)| ((kind(v, e), s), f64::from(s) + 0.5))
            .collect();
        points.sort_by_key(|&(key, _)| key);
        let mut lookups: Vec<(TermKind, u32)> =
            lookups.iter().map(|&(v, e, s)| (kind(v, e), s)).collect();
        if sorted {
            lookups.sort();
        }
        let warm = WarmPoints { points: points.clone(), ..WarmPoints::default() };
        let mut walk = warm.walk();
        for (k, s) in lookups {
            proptest::prop_assert_eq!(walk.point(k, s), bisected(&points, k, s));
        }
    }
}
