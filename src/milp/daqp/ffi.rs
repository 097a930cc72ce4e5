//! The C types and functions of DAQP used by [`super`], as `types.h` and `api.h` declare
//! them, and DAQP's default settings read through them.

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
#[derive(Clone, Copy, Debug, PartialEq)]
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

/// `StlcDaqp` (`workspace.c`, stlc's own): a DAQP workspace and its settings, opaque here.
#[repr(C)]
pub(super) struct StlcDaqp {
    _private: [u8; 0],
}

unsafe extern "C" {
    /// Writes DAQP's default settings.
    pub(super) fn daqp_default_settings(settings: *mut DaqpSettings);
    /// A new, empty `StlcDaqp` (null when out of memory).
    pub(super) fn stlc_daqp_new() -> *mut StlcDaqp;
    /// Frees what `s` holds and `s` itself.
    pub(super) fn stlc_daqp_free(s: *mut StlcDaqp);
    /// Sets a workspace up for `qp` with a copy of `settings`, as `daqp_quadprog` does
    /// (freeing the one held): DAQP's setup flag, negative when nothing is held after it.
    pub(super) fn stlc_daqp_setup(
        s: *mut StlcDaqp,
        qp: *mut DaqpProblem,
        settings: *const DaqpSettings,
        setup_time: *mut c_double,
    ) -> c_int;
    /// Updates the held workspace to `qp` (`f` and the bounds may differ from the problem it
    /// was set up for, and the rows when `rows` is nonzero; `H`, the sense flags and the
    /// dimensions may not) with a copy of `settings`: DAQP's flag, negative when nothing is
    /// held after it.
    pub(super) fn stlc_daqp_update(
        s: *mut StlcDaqp,
        qp: *mut DaqpProblem,
        settings: *const DaqpSettings,
        rows: c_int,
        setup_time: *mut c_double,
    ) -> c_int;
    /// Solves the held workspace's problem (`daqp_solve`).
    pub(super) fn stlc_daqp_solve(s: *mut StlcDaqp, res: *mut DaqpResult);
}

/// DAQP's defaults (`daqp_default_settings`).
pub(super) fn default_settings() -> DaqpSettings {
    let mut settings = DaqpSettings {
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
    unsafe { daqp_default_settings(&raw mut settings) };
    settings
}
