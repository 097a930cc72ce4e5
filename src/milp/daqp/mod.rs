//! DAQP's branch and bound: a [`MilpModel`] plus a sum of squares → DAQP's dense form (`H`,
//! `f`, the column bounds as its simple bounds, the rows as its general constraints, the
//! binaries by its sense flags) → the vendored C solver (`vendor/daqp/`, daqp 0.11.0) → a
//! [`DaqpSolution`] with a typed [`DaqpExit`].
//!
//! The only module that talks to DAQP and the only one with `unsafe`: a [`DaqpWorkspace`]
//! owns a DAQP workspace (`workspace.c`: set up as `daqp_quadprog` does, then updated in
//! place while a problem's `H` and sense flags stay those it was set up for), reading the
//! buffers built here and writing the point into buffers owned here.
//!
//! DAQP (Arnstrom, Bemporad and Axehill, IEEE TAC 2022) solves the relaxations by the dual
//! active-set method this crate's [`super::active_set`] follows, in C, and branches on its own
//! binary constraints, each node warm-started from its parent's working set. Its Hessian is
//! regularised proximally (`eps_prox`) as ours is, because a step's `H` is singular on the
//! binaries and the slack columns.

use std::os::raw::c_int;

use super::error::BackendError;
use super::miqp::Square;
use super::model::MilpModel;
use super::solver::SolveStatus;

mod ffi;
mod form;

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
    /// optimum of the regularised problem. DAQP bounds its distance from the true optimum by
    /// `n * eps / 2` (`daqp_bnb_prox`); `daqp_branch_and_bound_matches_brute_force` holds it
    /// to that, and measured it at up to 1.6e-8 relative.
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
/// with DAQP's branch and bound, set up from scratch. `Ok(None)` when DAQP does not take the
/// problem: a maximised objective, no columns, a general integer column (DAQP branches on
/// binaries only), or a model too large for a dense solve ([`super::dense_relax::fits`]).
pub fn solve(
    model: &MilpModel,
    squares: &[Square],
    opts: &DaqpOptions,
) -> Result<Option<DaqpSolution>, BackendError> {
    solve_in(&mut DaqpWorkspace::default(), model, squares, opts)
}

/// [`solve`] in `workspace`, which keeps DAQP's dense form and its set-up workspace from the
/// previous call: when this problem's `H`, sense flags and dimensions are that call's (a
/// receding-horizon step's usually are; `f` and the bounds move with the state, and
/// sometimes the rows' coefficients), DAQP's setup (the factor of `H`) is kept and only `f`,
/// the bounds and the rows that changed are updated (`daqp_update_ldp`); otherwise, and
/// whenever the update fails, it is set up afresh.
///
/// The update starts the search where a fresh setup does (iterate zero, no root working
/// set), so that both give the same answer; `the_kept_workspace_solves_as_a_fresh_setup`
/// tests that.
pub fn solve_in(
    workspace: &mut DaqpWorkspace,
    model: &MilpModel,
    squares: &[Square],
    opts: &DaqpOptions,
) -> Result<Option<DaqpSolution>, BackendError> {
    super::solver::validate(model)?;
    super::miqp::validate_squares(squares)?;
    let Some(hessian) = workspace.next.fill(model, squares, &workspace.live) else {
        return Ok(None);
    };
    Ok(Some(workspace.solve(opts, hessian)))
}

/// DAQP's dense form and its workspace, kept from one [`solve_in`] to the next.
///
/// Cloning gives an empty workspace (the next solve sets up afresh): what is kept is only a
/// saving, never part of an answer.
#[derive(Default)]
pub struct DaqpWorkspace {
    /// The problem `held` was set up for; its buffers are the ones DAQP's workspace reads, so
    /// they are neither moved nor resized while `held` is.
    live: form::Form,
    /// The problem being filled, compared with `live`.
    next: form::Form,
    /// DAQP's workspace, set up for `live` with these settings.
    held: Option<(Held, ffi::DaqpSettings)>,
    /// Solves that kept the setup, and solves set up afresh.
    kept: usize,
    fresh: usize,
}

impl Clone for DaqpWorkspace {
    fn clone(&self) -> DaqpWorkspace {
        DaqpWorkspace::default()
    }
}

impl std::fmt::Debug for DaqpWorkspace {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("DaqpWorkspace")
            .field("columns", &self.live.n)
            .field("held", &self.held.is_some())
            .field("kept", &self.kept)
            .field("fresh", &self.fresh)
            .finish()
    }
}

/// A `StlcDaqp` (`workspace.c`) owned here, freed on drop.
struct Held(std::ptr::NonNull<ffi::StlcDaqp>);

impl Drop for Held {
    fn drop(&mut self) {
        // SAFETY: the pointer came from `stlc_daqp_new` and is freed only here, once.
        unsafe { ffi::stlc_daqp_free(self.0.as_ptr()) };
    }
}

// SAFETY: a `Held` is the only owner of its DAQP workspace, which DAQP keeps no global or
// thread-local state about; it is reached only through `&mut DaqpWorkspace`, so a shared
// reference gives no access to it.
unsafe impl Send for Held {}
// SAFETY: as above; no method reads the workspace through `&self`.
unsafe impl Sync for Held {}

impl DaqpWorkspace {
    /// Solves that kept DAQP's setup from the previous one, and solves set up afresh.
    pub fn setups(&self) -> (usize, usize) {
        (self.kept, self.fresh)
    }

    /// Solves `next` (filled against `live`, its `H` from `hessian`), keeping DAQP's setup
    /// when `live` has its matrices.
    fn solve(&mut self, opts: &DaqpOptions, hessian: form::Hessian) -> DaqpSolution {
        let n = self.next.n;
        let m = self.next.upper.len();
        let max_diag = (0..n)
            .filter_map(|i| self.next.h.get(i * n + i))
            .fold(1.0_f64, |a, &b| a.max(b));
        let mut settings = ffi::default_settings();
        // Negative: DAQP's automatic mode, which regularises only when its factorisation
        // finds `H` singular (a step's is, on the binaries and the slack columns), with at
        // least this weight. The forced mode (a positive weight, as `scripts/peers.py` passes)
        // cycled on a random problem of `daqp_branch_and_bound_matches_brute_force` (exit -2)
        // where the automatic one meets brute force to 1e-8 over all 256 cases.
        settings.eps_prox = -PROX_WEIGHT * max_diag;
        settings.rel_subopt = 0.0;
        settings.abs_subopt = opts.gap;
        // DAQP presolves a mixed-integer problem at every setup and update, and a presolve
        // that tightens anything makes the update form every row's image `M` again, which
        // undoes what the kept workspace saves. Without it the two tanks' steps took 0.39-0.41
        // ms against 0.60-0.67 ms (median, best of five runs, three interleaved rounds each),
        // with the same plans to the last digit on both loops; docs/benchmarks.md, "Eighth
        // slice".
        settings.presolve = 0;
        // DAQP reads a time limit of 0 as none; a limit already reached is the smallest
        // positive one, which its first check stops at.
        settings.time_limit = opts.time_limit_s.map_or(0.0, |t| t.max(f64::MIN_POSITIVE));
        let (Ok(cn), Ok(cm)) = (c_int::try_from(n), c_int::try_from(m)) else {
            // INVARIANT: `Form::fill` admits only models that `dense_relax::fits`, far below
            // `c_int::MAX` columns and rows.
            return DaqpSolution::failed(DaqpExit::Unsupported);
        };
        // The kept setup (the factor of `H`) depends on `H`, the sense flags and the
        // settings but the per-solve ones (the gap and the clock).
        let same_setup = |held: &ffi::DaqpSettings| {
            ffi::DaqpSettings {
                abs_subopt: settings.abs_subopt,
                time_limit: settings.time_limit,
                ..*held
            } == settings
        };
        let keep = self.held.as_ref().is_some_and(|(_, held)| same_setup(held))
            && self.next.same_hessian(&self.live, hessian);
        // The rows' coefficients can move with the state (a big-M bound derived from the
        // predicted range does on the two tanks): their images are then formed again.
        let rows = keep && self.next.a != self.live.a;
        if keep {
            // Same lengths (same dimensions): copied into the buffers DAQP reads.
            if rows {
                self.live.a.copy_from_slice(&self.next.a);
            }
            self.live.f.copy_from_slice(&self.next.f);
            self.live.upper.copy_from_slice(&self.next.upper);
            self.live.lower.copy_from_slice(&self.next.lower);
            self.live.constant = self.next.constant;
        } else {
            // Before the buffers move: DAQP's workspace points into them.
            self.held = None;
            std::mem::swap(&mut self.live, &mut self.next);
        }
        let (first, updated) = self.solve_live(&settings, rows, cn, cm);
        let clock = matches!(first.exit, DaqpExit::Feasible | DaqpExit::TimeLimit);
        if !updated || clock || first.exit.status() == SolveStatus::Optimal {
            return first;
        }
        // A kept setup that did not end at an optimum (it can cycle where a fresh setup does
        // not: `the_kept_workspace_solves_as_a_fresh_setup` found one) is solved again from a
        // fresh setup, so that only an optimum comes from a kept one; a stop at the clock is
        // not, since a fresh setup has no more time.
        let (retry, _) = self.solve_live(&settings, false, cn, cm);
        DaqpSolution {
            nodes: retry.nodes + first.nodes,
            iterations: retry.iterations + first.iterations,
            setup_s: retry.setup_s + first.setup_s,
            solve_s: retry.solve_s + first.solve_s,
            ..retry
        }
    }

    /// Solves `self.live` (`cn` columns, `cm` bounds) with `settings`: by updating the held
    /// workspace when there is one (its rows too when `rows`), else (or when the update
    /// fails) set up afresh; and whether it was updated. Leaves nothing held when the solve
    /// ended without a point, or after an update whose solve did not end at an optimum.
    fn solve_live(
        &mut self,
        settings: &ffi::DaqpSettings,
        rows: bool,
        cn: c_int,
        cm: c_int,
    ) -> (DaqpSolution, bool) {
        let (n, m) = (self.live.n, self.live.upper.len());
        let live = &mut self.live;
        let mut x = vec![0.0; n];
        let mut lam = vec![0.0; m];
        let mut problem = ffi::DaqpProblem {
            n: cn,
            m: cm,
            ms: cn,
            h: live.h.as_mut_ptr(),
            f: live.f.as_mut_ptr(),
            a: live.a.as_mut_ptr(),
            bupper: live.upper.as_mut_ptr(),
            blower: live.lower.as_mut_ptr(),
            sense: live.sense.as_mut_ptr(),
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
        let mut setup_s = 0.0;
        // SAFETY (this block and the calls below): every pointer in `problem` and `result`
        // points into a live `Vec` of this function or of `self.live` with the length DAQP
        // reads through it: `h` n*n, `f` n, `a` (m - ms)*n, `bupper`, `blower` and `sense` m,
        // `x` n, `lam` m (ms = n, m = n + rows, built so by `Form::fill`). `break_points` is
        // null with `nh = 0` (no hierarchy), which DAQP checks before reading it. A held
        // workspace keeps pointers into `self.live`'s buffers (its `qp`), which stay where
        // they are while it is held: they are only written in place (same lengths) above,
        // and swapped away only after `self.held` is dropped. `x` and `lam` are read only
        // during `stlc_daqp_solve` (`daqp_extract_result`). The settings are copied into the
        // `StlcDaqp`. DAQP has no global state, so calls from several threads do not
        // interact.
        let flag = match self.held.as_mut() {
            Some((held, _)) => unsafe {
                ffi::stlc_daqp_update(
                    held.0.as_ptr(),
                    &raw mut problem,
                    settings,
                    c_int::from(rows),
                    &raw mut setup_s,
                )
            },
            None => -1,
        };
        let updated = flag >= 0;
        let flag = if updated {
            self.kept += 1;
            flag
        } else {
            // A failed update holds nothing any more: set up afresh, as a first solve.
            self.held = None;
            self.fresh += 1;
            // SAFETY: as above.
            let Some(held) = std::ptr::NonNull::new(unsafe { ffi::stlc_daqp_new() }) else {
                return (DaqpSolution::failed(DaqpExit::Unsupported), false);
            };
            let held = Held(held);
            // SAFETY: as above.
            let flag = unsafe {
                ffi::stlc_daqp_setup(
                    held.0.as_ptr(),
                    &raw mut problem,
                    settings,
                    &raw mut setup_s,
                )
            };
            self.held = Some((held, *settings));
            flag
        };
        if flag < 0 {
            // As `daqp_quadprog`: a failed setup is the exit (nothing is held).
            self.held = None;
            let failed = DaqpSolution {
                setup_s,
                ..DaqpSolution::failed(DaqpExit::from_flag(flag))
            };
            return (failed, false);
        }
        if let Some((held, _)) = self.held.as_mut() {
            // SAFETY: as above.
            unsafe { ffi::stlc_daqp_solve(held.0.as_ptr(), &raw mut result) };
        }
        let exit = DaqpExit::from_flag(result.exitflag);
        if !exit.has_point() || (updated && exit.status() != SolveStatus::Optimal) {
            // A search that ended without a point may leave its workspace mid-way (its
            // regularisation rescaled, say): the next solve sets up afresh.
            self.held = None;
        }
        let values = exit.has_point().then_some(x);
        let objective = values.as_deref().map(|x| self.live.objective(x));
        let solution = DaqpSolution {
            exit,
            objective,
            values,
            nodes: usize::try_from(result.nodes).unwrap_or(0),
            iterations: usize::try_from(result.iter).unwrap_or(0),
            setup_s,
            solve_s: result.solve_time,
        };
        (solution, updated)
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::milp::{LinExpr, Origin, SquareName, VarKind};

    /// DAQP's defaults come back through the binding as constants.h states them: the
    /// struct's layout matches the C one (a shifted field would read another's value).
    #[test]
    fn the_settings_layout_is_daqps() {
        let s = ffi::default_settings();
        assert_eq!(s.primal_tol, 1e-6);
        assert_eq!(s.dual_tol, 1e-12);
        assert_eq!(s.zero_tol, 1e-11);
        assert_eq!(s.pivot_tol, 1e-8);
        assert_eq!(s.progress_tol, 1e-14);
        assert_eq!(s.cycle_tol, 10);
        assert_eq!(s.iter_limit, 10_000);
        assert_eq!(s.fval_bound, form::DAQP_INF);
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
            name: SquareName::default(),
            tangent: None,
        }];
        let opts = DaqpOptions {
            gap: 1e-9,
            time_limit_s: None,
        };
        assert_eq!(solve(&m, &squares, &opts).unwrap(), None);
    }
}
