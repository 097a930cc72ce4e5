//! DAQP's branch and bound: a [`MilpModel`] plus a sum of squares → DAQP's dense form (`H`,
//! `f`, the column bounds as its simple bounds, the rows as its general constraints, the
//! binaries by its sense flags) → the vendored C solver (`vendor/daqp/`, daqp 0.11.0) → a
//! [`DaqpSolution`] with a typed [`DaqpExit`].
//!
//! The only module that talks to DAQP and the only one with `unsafe`: one call,
//! `daqp_quadprog`, which sets DAQP's workspace up, solves and frees it, reading the buffers
//! built here and writing the point into buffers owned here.
//!
//! DAQP (Arnstrom, Bemporad and Axehill, IEEE TAC 2022) solves the relaxations by the dual
//! active-set method this crate's [`super::active_set`] follows, in C, and branches on its own
//! binary constraints, each node warm-started from its parent's working set. Its Hessian is
//! regularised proximally (`eps_prox`) as ours is, because a step's `H` is singular on the
//! binaries and the slack columns.

use std::os::raw::c_int;

use nalgebra::DMatrix;

use super::dense_relax;
use super::error::BackendError;
use super::miqp::Square;
use super::model::{MilpModel, Sense, VarKind};
use super::solver::SolveStatus;

/// DAQP's infinity (`DAQP_INF`, constants.h): a bound at or beyond it is absent.
const DAQP_INF: f64 = 1e30;

/// Sense flags (constants.h): a constraint in the working set from the start that never
/// leaves it (`DAQP_ACTIVE | DAQP_IMMUTABLE`, an equality), and one whose value must be at
/// one of its two bounds (`DAQP_BINARY`).
const SENSE_EQUALITY: c_int = 1 | 4;
const SENSE_BINARY: c_int = 16;

/// The C types and functions of DAQP used here, as `types.h` and `api.h` declare them.
mod ffi {
    use std::os::raw::{c_double, c_int};

    /// `DAQPProblem`: `min 1/2 x'Hx + f'x` over `blower <= [x[..ms]; A x] <= bupper`.
    #[repr(C)]
    pub(super) struct DaqpProblem {
        pub n: c_int,
        pub m: c_int,
        pub ms: c_int,
        pub h: *mut c_double,
        pub f: *mut c_double,
        pub a: *mut c_double,
        pub bupper: *mut c_double,
        pub blower: *mut c_double,
        pub sense: *mut c_int,
        pub break_points: *mut c_int,
        pub nh: c_int,
        pub problem_type: c_int,
    }

    /// `DAQPSettings`, field for field.
    #[repr(C)]
    pub(super) struct DaqpSettings {
        pub primal_tol: c_double,
        pub dual_tol: c_double,
        pub zero_tol: c_double,
        pub pivot_tol: c_double,
        pub progress_tol: c_double,
        pub cycle_tol: c_int,
        pub iter_limit: c_int,
        pub fval_bound: c_double,
        pub eps_prox: c_double,
        pub eta_prox: c_double,
        pub rho_soft: c_double,
        pub rel_subopt: c_double,
        pub abs_subopt: c_double,
        pub sing_tol: c_double,
        pub refactor_tol: c_double,
        pub time_limit: c_double,
        pub w_soft: c_double,
        pub eq_reduction: c_int,
        pub presolve: c_int,
    }

    /// `DAQPResult`: the caller owns `x` (n entries) and `lam` (m entries).
    #[repr(C)]
    pub(super) struct DaqpResult {
        pub x: *mut c_double,
        pub lam: *mut c_double,
        pub fval: c_double,
        pub soft_slack: c_double,
        pub exitflag: c_int,
        pub iter: c_int,
        pub nodes: c_int,
        pub solve_time: c_double,
        pub setup_time: c_double,
    }

    unsafe extern "C" {
        /// Sets up a workspace for `qp` with `settings`, solves, frees the workspace.
        pub(super) fn daqp_quadprog(
            res: *mut DaqpResult,
            qp: *mut DaqpProblem,
            settings: *mut DaqpSettings,
        );
        /// Writes DAQP's default settings.
        pub(super) fn daqp_default_settings(settings: *mut DaqpSettings);
    }
}

/// How DAQP's solve ended: its exit flag (constants.h, `DAQP_EXIT_*`), typed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DaqpExit {
    /// Optimal: the branch and bound is complete to its suboptimality tolerances (1).
    Optimal,
    /// Optimal with soft constraints violated (2; none are soft here).
    SoftOptimal,
    /// A hierarchical problem stopped early (3; none is hierarchical here).
    ConstrainedPoint,
    /// Optimal, but either found with a noise-level tolerance or, in a branch and bound with
    /// a regularised Hessian, possibly suboptimal by more than the tolerances (4).
    OptimalInexact,
    /// An integer-feasible point whose optimality is not proven: the search ended at its
    /// time or iteration limit, or cycled (5).
    Feasible,
    /// Infeasible (-1).
    Infeasible,
    /// The working set cycled (-2).
    Cycle,
    /// Unbounded (-3).
    Unbounded,
    /// A relaxation hit DAQP's iteration limit (-4).
    IterationLimit,
    /// The problem is not convex (-5).
    Nonconvex,
    /// More binaries or equalities than columns (-6).
    OverdeterminedInitial,
    /// The wall-clock limit, without an integer-feasible point (-7).
    TimeLimit,
    /// A combination DAQP does not solve (-8).
    Unsupported,
    /// A flag this binding does not know.
    Unknown(i32),
}

impl DaqpExit {
    fn from_flag(flag: c_int) -> DaqpExit {
        match flag {
            1 => DaqpExit::Optimal,
            2 => DaqpExit::SoftOptimal,
            3 => DaqpExit::ConstrainedPoint,
            4 => DaqpExit::OptimalInexact,
            5 => DaqpExit::Feasible,
            -1 => DaqpExit::Infeasible,
            -2 => DaqpExit::Cycle,
            -3 => DaqpExit::Unbounded,
            -4 => DaqpExit::IterationLimit,
            -5 => DaqpExit::Nonconvex,
            -6 => DaqpExit::OverdeterminedInitial,
            -7 => DaqpExit::TimeLimit,
            -8 => DaqpExit::Unsupported,
            other => DaqpExit::Unknown(other),
        }
    }

    /// Whether DAQP returned a point (its positive flags).
    pub fn has_point(self) -> bool {
        matches!(
            self,
            DaqpExit::Optimal
                | DaqpExit::SoftOptimal
                | DaqpExit::ConstrainedPoint
                | DaqpExit::OptimalInexact
                | DaqpExit::Feasible
        )
    }

    /// The exit as one of the crate's statuses. An inexact optimum is
    /// [`SolveStatus::Optimal`]: DAQP flags its branch and bound over a regularised (singular)
    /// Hessian inexact whenever the regularisation of the binaries, `eps/2` per binary, exceeds
    /// its `abs_subopt`, which at a step's tolerances it nearly always does; the point is the
    /// optimum of the regularised problem, measured against brute force in
    /// `daqp_branch_and_bound_matches_brute_force` (1e-8 relative).
    pub fn status(self) -> SolveStatus {
        match self {
            DaqpExit::Optimal | DaqpExit::OptimalInexact => SolveStatus::Optimal,
            DaqpExit::Infeasible => SolveStatus::Infeasible,
            DaqpExit::Unbounded => SolveStatus::Unbounded,
            DaqpExit::Feasible | DaqpExit::TimeLimit => SolveStatus::TimeLimit,
            DaqpExit::IterationLimit => SolveStatus::IterationLimit,
            DaqpExit::SoftOptimal
            | DaqpExit::ConstrainedPoint
            | DaqpExit::Cycle
            | DaqpExit::Nonconvex
            | DaqpExit::OverdeterminedInitial
            | DaqpExit::Unsupported
            | DaqpExit::Unknown(_) => SolveStatus::Unknown,
        }
    }
}

/// Options of [`solve`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DaqpOptions {
    /// The branch and bound's tolerance: a node is pruned unless it can improve on the
    /// incumbent by more than this (DAQP's `abs_subopt`).
    ///
    /// Absolute, not relative: DAQP measures its relative tolerance (`rel_subopt`) on its own
    /// objective `1/2 x'Hx + f'x`, which leaves out the constant of the squares (the
    /// references squared, thousands on a tracking cost whose optimum is in the tens), so
    /// `rel_subopt = gap` would prune far more loosely than the relative `gap` of the crate's
    /// own search (`gap * max(1, |J|)`). The absolute `gap` is never looser than that.
    pub gap: f64,
    /// Wall-clock seconds for the search (DAQP's `time_limit`, which its branch and bound
    /// checks every 32 nodes and its relaxations every 32 iterations); `None` for none.
    pub time_limit_s: Option<f64>,
}

/// What [`solve`] gave.
#[derive(Clone, Debug, PartialEq)]
pub struct DaqpSolution {
    /// How DAQP ended.
    pub exit: DaqpExit,
    /// Column values, indexed by [`super::VarId`], when DAQP returned a point
    /// ([`DaqpExit::has_point`]).
    pub values: Option<Vec<f64>>,
    /// The objective of `values` (linear part plus squares, constant included).
    pub objective: Option<f64>,
    /// Branch-and-bound nodes DAQP explored (one relaxation each).
    pub nodes: usize,
    /// Active-set iterations over all nodes.
    pub iterations: usize,
    /// DAQP's setup seconds (its factor of `H` and the rows' images `M`).
    pub setup_s: f64,
    /// DAQP's solve seconds (the branch and bound).
    pub solve_s: f64,
}

/// The relative proximal weight DAQP gets, as the crate's own dual active set
/// ([`super::active_set::PROX_WEIGHT`]) and `scripts/peers.py`, so that the three solve the
/// same regularised relaxations: `eps_prox = PROX_WEIGHT * max(1, max_i H_ii)`.
const PROX_WEIGHT: f64 = super::active_set::PROX_WEIGHT;

/// Solves `min objective(model) + sum squares` over the rows, bounds and binaries of `model`
/// with DAQP's branch and bound. `Ok(None)` when DAQP does not take the problem: a maximised
/// objective, no columns, a general integer column (DAQP branches on binaries only), or a
/// model too large for a dense solve ([`dense_relax::fits`]).
pub fn solve(
    model: &MilpModel,
    squares: &[Square],
    opts: &DaqpOptions,
) -> Result<Option<DaqpSolution>, BackendError> {
    super::solver::validate(model)?;
    for s in squares {
        if s.expr.terms().any(|(_, c)| !c.is_finite()) || !s.expr.constant_term().is_finite() {
            return Err(BackendError::non_finite("a square", "coefficient"));
        }
    }
    let Some(mut form) = Form::new(model, squares) else {
        return Ok(None);
    };
    Ok(Some(form.solve(opts)))
}

/// A model in DAQP's form, in buffers that outlive the call into C.
struct Form {
    n: usize,
    /// `H`, row-major.
    h: Vec<f64>,
    f: Vec<f64>,
    constant: f64,
    /// The general rows, row-major (`rows x n`).
    a: Vec<f64>,
    /// The column bounds, then the rows' (their constants moved over).
    upper: Vec<f64>,
    lower: Vec<f64>,
    sense: Vec<c_int>,
}

/// The objective of `model` plus `squares` as DAQP reads it: `H` (row-major), `f` and the
/// constant of `1/2 x'Hx + f'x + constant`.
///
/// `H = 2 S' W S` for the squares' coefficient matrix `S` (a row per square) and their weights
/// `W`, formed as one matrix product rather than square by square: the per-square outer
/// products (`dense_relax`'s form, kept there so that the default backend stays the same to
/// the bit) took as long as DAQP's whole setup and solve in a profile of the two-zone day.
fn objective(model: &MilpModel, squares: &[Square]) -> (Vec<f64>, Vec<f64>, f64) {
    let n = model.num_vars();
    let mut f = vec![0.0; n];
    for (v, c) in model.objective().terms() {
        if let Some(slot) = f.get_mut(v.index()) {
            *slot += c;
        }
    }
    let mut constant = model.objective().constant_term();
    let mut s = DMatrix::zeros(squares.len(), n);
    let mut ws = DMatrix::zeros(squares.len(), n);
    for (k, sq) in squares.iter().enumerate() {
        let c0 = sq.expr.constant_term();
        constant += sq.weight * c0 * c0;
        for (v, a) in sq.expr.terms() {
            let j = v.index();
            if let Some(slot) = f.get_mut(j) {
                *slot += 2.0 * sq.weight * c0 * a;
            }
            if let Some(slot) = s.get_mut((k, j)) {
                *slot += a;
            }
            if let Some(slot) = ws.get_mut((k, j)) {
                *slot += 2.0 * sq.weight * a;
            }
        }
    }
    // `S' (2 W S)` is symmetric, so its column-major storage is also its row-major one.
    let h = s.tr_mul(&ws);
    (h.as_slice().to_vec(), f, constant)
}

/// A bound as DAQP reads it: infinite ones at its infinity.
fn clamp_bound(b: f64) -> f64 {
    b.clamp(-DAQP_INF, DAQP_INF)
}

impl Form {
    fn new(model: &MilpModel, squares: &[Square]) -> Option<Form> {
        let n = model.num_vars();
        let rows = model.num_rows();
        if n == 0 || model.sense() != Sense::Minimize || !dense_relax::fits(n, n + rows) {
            return None;
        }
        let mut upper = Vec::with_capacity(n + rows);
        let mut lower = Vec::with_capacity(n + rows);
        let mut sense = Vec::with_capacity(n + rows);
        for v in model.vars() {
            let s = if v.lo == v.hi {
                SENSE_EQUALITY
            } else if v.kind == VarKind::Continuous {
                0
            } else if v.lo.is_finite() && v.hi.is_finite() && v.hi - v.lo == 1.0 {
                // A binary constraint keeps the column at one of its two bounds: an integer
                // column with two values is exactly that.
                SENSE_BINARY
            } else {
                return None;
            };
            sense.push(s);
            lower.push(clamp_bound(v.lo));
            upper.push(clamp_bound(v.hi));
        }
        let mut a = vec![0.0; rows * n];
        for (r, row) in model.rows().iter().enumerate() {
            for (v, c) in row.expr.terms() {
                if let Some(slot) = a.get_mut(r * n + v.index()) {
                    *slot += c;
                }
            }
            // The row's constant moves to its bounds.
            let c = row.expr.constant_term();
            let (lo, hi) = (row.lo - c, row.hi - c);
            sense.push(if lo == hi { SENSE_EQUALITY } else { 0 });
            lower.push(clamp_bound(lo));
            upper.push(clamp_bound(hi));
        }
        let (h, f, constant) = objective(model, squares);
        Some(Form {
            n,
            h,
            f,
            constant,
            a,
            upper,
            lower,
            sense,
        })
    }

    /// `1/2 x'Hx + f'x + constant`.
    fn objective(&self, x: &[f64]) -> f64 {
        let quadratic: f64 = self
            .h
            .chunks_exact(self.n)
            .zip(x)
            .map(|(row, xi)| xi * row.iter().zip(x).map(|(h, xj)| h * xj).sum::<f64>())
            .sum();
        let linear: f64 = self.f.iter().zip(x).map(|(f, v)| f * v).sum();
        0.5 * quadratic + linear + self.constant
    }

    fn solve(&mut self, opts: &DaqpOptions) -> DaqpSolution {
        let n = self.n;
        let m = self.upper.len();
        let max_diag = (0..n)
            .filter_map(|i| self.h.get(i * n + i))
            .fold(1.0_f64, |a, &b| a.max(b));
        let mut settings = default_settings();
        // Negative: DAQP's automatic mode, which regularises only when its factorisation
        // finds `H` singular (a step's is, on the binaries and the slack columns), with at
        // least this weight. The forced mode (a positive weight, as `scripts/peers.py` passes) cycled on
        // a random problem of `daqp_branch_and_bound_matches_brute_force` (exit -2) where
        // the automatic one meets brute force to 1e-8 over all 256 cases.
        settings.eps_prox = -PROX_WEIGHT * max_diag;
        settings.rel_subopt = 0.0;
        settings.abs_subopt = opts.gap;
        // DAQP reads a time limit of 0 as none; a limit already reached is the smallest
        // positive one, which its first check stops at.
        settings.time_limit = opts.time_limit_s.map_or(0.0, |t| t.max(f64::MIN_POSITIVE));
        let mut x = vec![0.0; n];
        let mut lam = vec![0.0; m];
        let (Ok(cn), Ok(cm)) = (c_int::try_from(n), c_int::try_from(m)) else {
            // INVARIANT: `Form::new` admits only models that `dense_relax::fits`, far below
            // `c_int::MAX` columns and rows.
            return DaqpSolution::failed(DaqpExit::Unsupported);
        };
        let mut problem = ffi::DaqpProblem {
            n: cn,
            m: cm,
            ms: cn,
            h: self.h.as_mut_ptr(),
            f: self.f.as_mut_ptr(),
            a: self.a.as_mut_ptr(),
            bupper: self.upper.as_mut_ptr(),
            blower: self.lower.as_mut_ptr(),
            sense: self.sense.as_mut_ptr(),
            break_points: std::ptr::null_mut(),
            nh: 0,
            problem_type: 0,
        };
        let mut result = ffi::DaqpResult {
            x: x.as_mut_ptr(),
            lam: lam.as_mut_ptr(),
            fval: 0.0,
            soft_slack: 0.0,
            exitflag: 0,
            iter: 0,
            nodes: 0,
            solve_time: 0.0,
            setup_time: 0.0,
        };
        // SAFETY: every pointer in `problem` and `result` points into a live `Vec` of this
        // function or of `self` with the length DAQP reads through it: `h` n*n, `f` n, `a`
        // (m - ms)*n, `bupper`, `blower` and `sense` m, `x` n, `lam` m (ms = n, m = n + rows,
        // built so by `Form::new`). `break_points` is null with `nh = 0` (no hierarchy), which
        // DAQP checks before reading it. `daqp_quadprog` sets up its own workspace, solves,
        // and frees the workspace before it returns; it keeps no pointer into these buffers,
        // and the settings are ours (it does not free them). DAQP has no global state, so
        // calls from several threads do not interact.
        unsafe { ffi::daqp_quadprog(&raw mut result, &raw mut problem, &raw mut settings) };
        let exit = DaqpExit::from_flag(result.exitflag);
        let values = exit.has_point().then_some(x);
        let objective = values.as_deref().map(|x| self.objective(x));
        DaqpSolution {
            exit,
            objective,
            values,
            nodes: usize::try_from(result.nodes).unwrap_or(0),
            iterations: usize::try_from(result.iter).unwrap_or(0),
            setup_s: result.setup_time,
            solve_s: result.solve_time,
        }
    }
}

impl DaqpSolution {
    fn failed(exit: DaqpExit) -> DaqpSolution {
        DaqpSolution {
            exit,
            values: None,
            objective: None,
            nodes: 0,
            iterations: 0,
            setup_s: 0.0,
            solve_s: 0.0,
        }
    }
}

/// DAQP's defaults (`daqp_default_settings`).
fn default_settings() -> ffi::DaqpSettings {
    let mut settings = ffi::DaqpSettings {
        primal_tol: 0.0,
        dual_tol: 0.0,
        zero_tol: 0.0,
        pivot_tol: 0.0,
        progress_tol: 0.0,
        cycle_tol: 0,
        iter_limit: 0,
        fval_bound: 0.0,
        eps_prox: 0.0,
        eta_prox: 0.0,
        rho_soft: 0.0,
        rel_subopt: 0.0,
        abs_subopt: 0.0,
        sing_tol: 0.0,
        refactor_tol: 0.0,
        time_limit: 0.0,
        w_soft: 0.0,
        eq_reduction: 0,
        presolve: 0,
    };
    // SAFETY: `settings` is a live, writable `DAQPSettings` (the same fields in the same
    // order as types.h declares them); `daqp_default_settings` only writes its fields.
    unsafe { ffi::daqp_default_settings(&raw mut settings) };
    settings
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::milp::{LinExpr, Origin};

    /// DAQP's defaults come back through the binding as constants.h states them: the
    /// struct's layout matches the C one (a shifted field would read another's value).
    #[test]
    fn the_settings_layout_is_daqps() {
        let s = default_settings();
        assert_eq!(s.primal_tol, 1e-6);
        assert_eq!(s.dual_tol, 1e-12);
        assert_eq!(s.zero_tol, 1e-11);
        assert_eq!(s.pivot_tol, 1e-8);
        assert_eq!(s.progress_tol, 1e-14);
        assert_eq!(s.cycle_tol, 10);
        assert_eq!(s.iter_limit, 10_000);
        assert_eq!(s.fval_bound, DAQP_INF);
        assert_eq!(s.eps_prox, -1e-6);
        assert_eq!(s.eta_prox, -1.0);
        assert_eq!(s.rho_soft, 1e-6);
        assert_eq!((s.rel_subopt, s.abs_subopt), (0.0, 0.0));
        assert_eq!(s.sing_tol, 3.7e-11);
        assert_eq!(s.refactor_tol, 1e-9);
        assert_eq!((s.time_limit, s.w_soft), (0.0, 0.0));
        assert_eq!((s.eq_reduction, s.presolve), (0, 1));
    }

    /// The flat-gap problem of `solver.rs`'s tests: the root relaxation is fractional; the
    /// optimum is `b = 1, y = 0` (cost 0.16).
    #[test]
    fn a_binary_is_branched_on() {
        let (mut m, squares, [x, b, _]) = crate::milp::solver::tests::flat_gap_problem();
        let opts = DaqpOptions {
            gap: 1e-12,
            time_limit_s: None,
        };
        let sol = solve(&m, &squares, &opts).unwrap().unwrap();
        // Inexact by DAQP's own test: the regularisation of `b` (whose column has no
        // curvature) is above a gap of 1e-12.
        assert_eq!(sol.exit.status(), SolveStatus::Optimal, "{:?}", sol.exit);
        let v = sol.values.unwrap();
        assert!((v[b.index()] - 1.0).abs() < 1e-9, "{v:?}");
        assert!(
            (sol.objective.unwrap() - 0.16).abs() < 1e-9,
            "{:?}",
            sol.objective
        );
        // Infeasible once `x` cannot reach 3 b + y.
        m.set_bounds(x, 5.0, 10.0);
        let sol = solve(&m, &squares, &opts).unwrap().unwrap();
        assert_eq!(sol.exit, DaqpExit::Infeasible);
        assert_eq!(sol.values, None);
    }

    /// General integer columns are not DAQP's: the binding declines them.
    #[test]
    fn a_general_integer_is_declined() {
        let mut m = MilpModel::new();
        let k = m.add_var("k", VarKind::Integer, 0.0, 5.0, Origin::default());
        let mut e = LinExpr::term(k, 1.0);
        e.add_constant(-2.4);
        let squares = [Square {
            weight: 1.0,
            expr: e,
            name: String::new(),
            tangent: None,
        }];
        let opts = DaqpOptions {
            gap: 1e-9,
            time_limit_s: None,
        };
        assert_eq!(solve(&m, &squares, &opts).unwrap(), None);
    }
}
