#!/usr/bin/env python3
"""Straightforward Python baseline of the stlc warm-water closed loop (issue 6, "Performance").

numpy + scipy (solve_ivp Radau) + highspy, written the obvious way so that the Rust figures of
`stlc mpc` / `stlc sweep` can be reported as ratios against a baseline measured on the same
machine in the same run. It is a baseline, not a competitor: no reuse of models between steps,
no warm starts, one fresh HiGHS model per step.

What it does (paper Sections 4.1-4.3, Appendix A; docs/plant.md, docs/koopman.md):
- plant: the polynomial ODE read from plants/reconstructed.toml (schema `stlc.plant`), integrated
  with scipy's Radau (rtol 1e-8, atol 1e-10, analytic Jacobian) with u, w held for each 60 s period;
- EDMD: the paper's 16 observables, K = 10 000 one-step transitions (x0 uniform in [10, 40] degC,
  u uniform in [21.2, 26.5] kW or 0 with probability 0.2, w0 = 10 degC), pinv regression;
- MPC: at each of the 20 steps, the condensed prediction over Np = 10, phi1 = always[t_start, end]
  (y >= 40) on the predicted outputs and the measured one, phi2 = always[0, end]((0.001 < u < 0.01)
  || (21.2 <= u <= 26.5)) with one binary per input sample (big-M from the bounds of u, strict
  inequalities tightened by STRICT_TOL), and J = sum Q (y_{i+1} - 40)^2 + R u_i^2 solved by outer
  approximation (HiGHS cannot solve MIQP: highspy 1.16 reports "Cannot solve MIQP problems with
  HiGHS"): tangent cuts are added and the MILP is re-solved until the true J at the incumbent is
  within OA_REL_TOL of the epigraph objective.

Infeasible steps: `--policy soften` (default) minimises the largest violation of the predicted
output predicates, then J, and goes on; `--policy stop` ends the run. The measured sample cannot
be changed by the controller, so a violated measured sample marks the step infeasible but is not
part of the softened problem.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import highspy
import numpy as np
from scipy.integrate import solve_ivp

REPO = Path(__file__).resolve().parents[2]
DEFAULT_PLANT = REPO / "plants" / "reconstructed.toml"

# --- settings of the paper (Sections 4.1-4.2) ---------------------------------------------
PERIOD_S = 60.0  # controller sampling period h
HORIZON = 10  # Np
END_S = 1200.0  # end of the closed-loop run
Q, R = 1.0, 10.0  # cost weights
Y_REF = 40.0  # reference of J and threshold of phi1
U_MIN, U_MAX = 0.0, 26.5  # bounds of u (spec declaration), also the big-M source
OFF_LO, OFF_HI = 0.001, 0.01  # phi2 "off" band, strict on both sides
ON_LO, ON_HI = 21.2, 26.5  # phi2 "on" band, closed
W0 = 10.0  # ambient temperature
X0_DEFAULT = 15.0
T_START_DEFAULT = 420.0

# --- numerical tolerances ------------------------------------------------------------------
RTOL, ATOL = 1e-8, 1e-10  # plant integration (Radau)
STRICT_TOL = 1e-6  # u > a is encoded as u >= a + STRICT_TOL (kW)
OA_REL_TOL = 1e-6  # stop the cuts when J(u*) - epigraph <= OA_REL_TOL * max(1, J(u*))
OA_MAX_ROUNDS = 100
CUT_VIOLATION_TOL = 1e-9  # add a tangent only where the epigraph misses the square by more
MIP_REL_GAP = 1e-9  # HiGHS relative MIP gap (stlc's default)
DENSE_POINTS = 61  # points per period at which the dense output is sampled for min y

# The paper's 16 observables (eq. 9) as exponent vectors over x1..x6.
OBSERVABLES = np.array(
    [
        [1, 0, 0, 0, 0, 0],
        [0, 1, 0, 0, 0, 0],
        [0, 0, 1, 0, 0, 0],
        [0, 0, 0, 1, 0, 0],
        [0, 0, 0, 0, 1, 0],
        [0, 0, 0, 0, 0, 1],
        [0, 0, 2, 0, 0, 0],
        [0, 0, 0, 2, 0, 0],
        [0, 0, 0, 0, 2, 0],
        [0, 0, 2, 1, 0, 0],
        [0, 0, 1, 2, 0, 0],
        [0, 0, 0, 2, 1, 0],
        [0, 0, 0, 1, 2, 0],
        [0, 0, 3, 0, 0, 0],
        [0, 0, 0, 3, 0, 0],
        [0, 0, 0, 0, 3, 0],
    ]
)


# =============================================================================================
# Plant
# =============================================================================================
class Plant:
    """dx/dt = C_terms @ prod(v ** E), v = (x1..xn, u, w); y = c . x."""

    def __init__(self, path: Path):
        doc = tomllib.loads(path.read_text())
        self.name = doc["name"]
        self.states = [s["name"] for s in doc["state"]]
        n = len(self.states)
        self.n = n
        var_index = {s: i for i, s in enumerate(self.states)}
        var_index[doc["input"]["name"]] = n
        var_index[doc["disturbance"]["name"]] = n + 1
        exps, coefs = [], []
        for eq in doc["equation"]:
            row = var_index[eq["state"]]
            for term in eq["terms"]:
                e = np.zeros(n + 2, dtype=int)
                for var, p in term.get("powers", {}).items():
                    e[var_index[var]] = p
                exps.append(e)
                coefs.append((row, term["coefficient"]))
        self.E = np.array(exps)  # (T, n+2)
        self.C = np.zeros((n, len(exps)))
        for t, (row, c) in enumerate(coefs):
            self.C[row, t] = c
        self.c_out = np.zeros(n)
        for s, wgt in doc["output"]["coefficients"].items():
            self.c_out[var_index[s]] = wgt
        # Each term as a product of factor slots (variable indices, repeated for powers), padded
        # with the index n + 2 of a constant 1: evaluating is then len(slots) - 1 products,
        # much cheaper than float powers.
        slots = max(int(self.E.sum(axis=1).max()), 1)
        F = np.full((len(exps), slots), n + 2)
        for t, e in enumerate(self.E):
            f = [j for j, p in enumerate(e) for _ in range(p)]
            F[t, : len(f)] = f
        self.F = F
        # one-hot of the state each slot differentiates (the u, w and constant slots: none)
        self.P = np.zeros((slots, len(exps), n))
        for s_ in range(slots):
            for t in range(len(exps)):
                if F[t, s_] < n:
                    self.P[s_, t, F[t, s_]] = 1.0

    def _v(self, x: np.ndarray, u, w) -> np.ndarray:
        """(n+3, B) variable matrix (x, u, w, 1) for B states x of shape (n, B)."""
        b = x.shape[1]
        return np.vstack([x, np.broadcast_to(u, (b,)), np.broadcast_to(w, (b,)), np.ones(b)])

    def _mono(self, v: np.ndarray) -> np.ndarray:
        m = v[self.F[:, 0]]
        for s_ in range(1, self.F.shape[1]):
            m = m * v[self.F[:, s_]]
        return m  # (T, B)

    def f(self, x: np.ndarray, u, w) -> np.ndarray:
        return self.C @ self._mono(self._v(x, u, w))

    def jac(self, x: np.ndarray, u, w) -> np.ndarray:
        """(B, n, n) state Jacobians: product rule over the factor slots."""
        v = self._v(x, u, w)
        fac = v[self.F]  # (T, slots, B)
        J = 0.0
        for s_ in range(self.F.shape[1]):
            other = np.prod(np.delete(fac, s_, axis=1), axis=1)  # (T, B)
            J = J + np.einsum("it,tb,tj->bij", self.C, other, self.P[s_])
        return J

    def step(self, x0: np.ndarray, u: float, w: float, dt: float = PERIOD_S):
        """One zero-order-hold period: end state and min y over the period (dense output)."""
        sol = solve_ivp(
            lambda _t, x: self.f(x[:, None], u, w)[:, 0],
            (0.0, dt),
            x0,
            method="Radau",
            rtol=RTOL,
            atol=ATOL,
            jac=lambda _t, x: self.jac(x[:, None], u, w)[0],
            dense_output=True,
        )
        if not sol.success:
            raise RuntimeError(f"plant integration failed: {sol.message}")
        ys = self.c_out @ sol.sol(np.linspace(0.0, dt, DENSE_POINTS))
        return sol.y[:, -1], float(ys.min())

    def step_batch(self, x0: np.ndarray, u: np.ndarray, w: float, dt: float = PERIOD_S):
        """Many independent periods (x0: (B, n), u: (B,)) as one vectorized system.

        Training data only: one DOP853 solve over all B transitions at the same tolerances
        (the plant is only mildly stiff, about 7.6 1/s; scipy's error norm is an RMS over the
        components). One Radau solve per transition takes minutes for K = 10 000 here.
        """
        b, n = x0.shape

        def rhs(_t, z):
            return self.f(z.reshape(b, n).T, u, w).T.ravel()

        sol = solve_ivp(rhs, (0.0, dt), x0.ravel(), method="DOP853", rtol=RTOL, atol=ATOL)
        if not sol.success:
            raise RuntimeError(f"plant integration failed: {sol.message}")
        return sol.y[:, -1].reshape(b, n)


# =============================================================================================
# EDMD
# =============================================================================================
def lift(x: np.ndarray) -> np.ndarray:
    """psi(x) for x of shape (n,) or (n, B)."""
    x2 = x if x.ndim == 2 else x[:, None]
    z = np.prod(x2[None, :, :] ** OBSERVABLES[:, :, None], axis=1)
    return z if x.ndim == 2 else z[:, 0]


@dataclass
class Predictor:
    A: np.ndarray
    bu: np.ndarray
    bd: np.ndarray
    C: np.ndarray
    c_y: np.ndarray  # y = c_y . z


def fit_edmd(plant: Plant, samples: int, seed: int) -> Predictor:
    rng = np.random.default_rng(seed)
    X = rng.uniform(10.0, 40.0, size=(samples, plant.n))
    on = rng.uniform(size=samples) >= 0.2
    U = np.where(on, rng.uniform(ON_LO, ON_HI, size=samples), 0.0)
    X1 = plant.step_batch(X, U, W0)
    Xl, X1l = lift(X.T), lift(X1.T)
    reg = np.vstack([Xl, U[None, :], np.full((1, samples), W0)])
    abd = X1l @ np.linalg.pinv(reg)
    nz = Xl.shape[0]
    C = X.T @ np.linalg.pinv(Xl)
    return Predictor(abd[:, :nz], abd[:, nz], abd[:, nz + 1], C, C.T @ plant.c_out)


# =============================================================================================
# One MPC step: condensed prediction, MILP, outer approximation
# =============================================================================================
@dataclass
class StepResult:
    u0: float
    feasible: bool  # the MILP with the hard spec was feasible (and the measured sample holds)
    objective: float
    oa_rounds: int
    max_violation: float
    plan_y: np.ndarray = field(repr=False)


def condensed(p: Predictor, z0: np.ndarray, w: float, n: int):
    """y_{i+1} = g_i + G[i, :] @ u for i = 0..n-1."""
    ca = p.c_y.copy()
    rows = []  # c_y A^m
    for _ in range(n):
        rows.append(ca)
        ca = ca @ p.A
    cam = np.array(rows)  # cam[m] = c_y A^m
    g = np.empty(n)
    G = np.zeros((n, n))
    Az = z0.copy()
    for i in range(n):
        Az = p.A @ Az
        g[i] = p.c_y @ Az + w * sum(cam[i - j] @ p.bd for j in range(i + 1))
        for j in range(i + 1):
            G[i, j] = cam[i - j] @ p.bu
    return g, G


def solve_step(p: Predictor, z0, k: int, y_meas: float, t_start: float, margin: float,
               soften: bool) -> StepResult:
    n = HORIZON
    last = int(round(END_S / PERIOD_S))  # last sample of the run
    first_y = math.ceil(t_start / PERIOD_S - 1e-9)  # first sample constrained by phi1
    g, G = condensed(p, z0, W0, n)
    measured_ok = not (first_y <= k <= last) or y_meas >= Y_REF
    y_rows = [i for i in range(n) if first_y <= k + i + 1 <= last]  # phi1 on y_{k+i+1}
    u_rows = [j for j in range(n) if k + j <= last]  # phi2 on u_{k+j}

    def build(with_slack: bool):
        h = highspy.Highs()
        h.setOptionValue("output_flag", False)
        h.setOptionValue("mip_rel_gap", MIP_REL_GAP)
        inf = highspy.kHighsInf
        # columns: u (n), b (len u_rows), t (n), s (n), [v]
        cu = list(range(n))
        for _ in cu:
            h.addVar(U_MIN, U_MAX)
        cb = []
        for _ in u_rows:
            cb.append(h.getNumCol())
            h.addVar(0.0, 1.0)
            h.changeColIntegrality(cb[-1], highspy.HighsVarType.kInteger)
        ct = [h.getNumCol() + i for i in range(n)]
        for _ in ct:
            h.addVar(0.0, inf)
        cs = [h.getNumCol() + i for i in range(n)]
        for _ in cs:
            h.addVar(0.0, inf)
        cv = None
        if with_slack:
            cv = h.getNumCol()
            h.addVar(0.0, inf)
        # phi2: b = 1 -> on band, b = 0 -> off band (bounds of u give the big-M form exactly).
        lo_off, hi_off = OFF_LO + STRICT_TOL, OFF_HI - STRICT_TOL
        for j, b in zip(u_rows, cb):
            h.addRow(lo_off, inf, 2, np.array([cu[j], b], dtype=np.int32),
                     np.array([1.0, -(ON_LO - lo_off)]))
            h.addRow(-inf, hi_off, 2, np.array([cu[j], b], dtype=np.int32),
                     np.array([1.0, -(ON_HI - hi_off)]))
        # phi1 on the predicted outputs: g_i + G_i u (+ v) >= 40 + margin.
        for i in range(n):
            if i not in y_rows:
                continue
            idx = list(range(i + 1)) + ([cv] if with_slack else [])
            val = list(G[i, : i + 1]) + ([1.0] if with_slack else [])
            h.addRow(Y_REF + margin - g[i], inf, len(idx), np.array(idx, dtype=np.int32),
                     np.array(val))
        return h, cu, ct, cs, cv

    def add_cuts(h, cu, ct, cs, uval, first: bool) -> int:
        """Tangents of the squares at uval where the epigraph misses them; returns the count."""
        added = 0
        e = g + G @ uval - Y_REF
        sol = h.getSolution().col_value if not first else None
        for i in range(n):
            # t_i >= e^2:  t - 2 e0 G_i u >= 2 e0 (g_i - 40) - e0^2
            if first or e[i] ** 2 - sol[ct[i]] > CUT_VIOLATION_TOL * max(1.0, e[i] ** 2):
                e0 = e[i]
                idx = [ct[i]] + list(range(i + 1))
                val = [1.0] + list(-2.0 * e0 * G[i, : i + 1])
                h.addRow(2.0 * e0 * (g[i] - Y_REF) - e0 ** 2, highspy.kHighsInf, len(idx),
                         np.array(idx, dtype=np.int32), np.array(val))
                added += 1
            # s_i >= u^2:  s - 2 u0 u >= -u0^2
            if first or uval[i] ** 2 - sol[cs[i]] > CUT_VIOLATION_TOL * max(1.0, uval[i] ** 2):
                u0 = uval[i]
                h.addRow(-u0 ** 2, highspy.kHighsInf, 2, np.array([cs[i], cu[i]], dtype=np.int32),
                         np.array([1.0, -2.0 * u0]))
                added += 1
        return added

    def true_j(uval):
        e = g + G @ uval - Y_REF
        return float(Q * e @ e + R * uval @ uval)

    def run(h) -> bool:
        h.run()
        return h.getModelStatus() == highspy.HighsModelStatus.kOptimal

    def solve_oa(h, cu, ct, cs, extra_cost=None):
        for c in ct:
            h.changeColCost(c, Q)
        for c in cs:
            h.changeColCost(c, R)
        # initial tangents: u at 0 and at the ends of the on band, e at 0
        for u0 in (0.0, ON_LO, ON_HI):
            for c, ccu in zip(cs, cu):
                h.addRow(-u0 ** 2, highspy.kHighsInf, 2, np.array([c, ccu], dtype=np.int32),
                         np.array([1.0, -2.0 * u0]))
        rounds = 0
        while True:
            rounds += 1
            if not run(h):
                return None, rounds
            uval = np.array(h.getSolution().col_value)[cu]
            jt = true_j(uval)
            epi = h.getInfo().objective_function_value - (extra_cost or 0.0)
            if jt - epi <= OA_REL_TOL * max(1.0, jt) or rounds >= OA_MAX_ROUNDS:
                return uval, rounds
            add_cuts(h, cu, ct, cs, uval, first=False)

    h, cu, ct, cs, _ = build(with_slack=False)
    uval, rounds = solve_oa(h, cu, ct, cs)
    feasible = uval is not None and measured_ok
    viol = 0.0 if measured_ok else Y_REF - y_meas
    if uval is None:
        if not soften:
            return StepResult(float("nan"), False, float("nan"), rounds, float("nan"), g)
        # stage 1: minimise the largest violation v of the predicted output predicates
        h, cu, ct, cs, cv = build(with_slack=True)
        h.changeColCost(cv, 1.0)
        if not run(h):
            raise RuntimeError(f"step {k}: even the softened MILP is infeasible")
        vstar = h.getInfo().objective_function_value
        viol = max(viol, vstar)
        # stage 2: J with v fixed to its optimum (plus a relative tolerance)
        h.changeColCost(cv, 0.0)
        h.changeColBounds(cv, 0.0, vstar * (1 + 1e-6) + 1e-9)
        uval, r2 = solve_oa(h, cu, ct, cs)
        rounds += 1 + r2
        if uval is None:
            raise RuntimeError(f"step {k}: softened problem failed in stage 2")
    return StepResult(float(uval[0]), feasible, true_j(uval), rounds, viol, g + G @ uval)


# =============================================================================================
# Closed loop
# =============================================================================================
@dataclass
class LoopResult:
    y: list
    u: list
    y_min_between: list
    step_times: list
    oa_rounds: list
    feasible: list
    loop_time: float
    loop_cpu: float
    stopped_at: int | None


def closed_loop(plant: Plant, p: Predictor, x0: float, t_start: float, margin: float,
                soften: bool) -> LoopResult:
    steps = int(round(END_S / PERIOD_S))
    x = np.full(plant.n, x0)
    ys, us, ymins, times, rounds, feas = [float(plant.c_out @ x)], [], [], [], [], []
    stopped = None
    t0, c0 = time.perf_counter(), time.process_time()
    for k in range(steps):
        ts = time.perf_counter()
        r = solve_step(p, lift(x), k, ys[-1], t_start, margin, soften)
        times.append(time.perf_counter() - ts)
        rounds.append(r.oa_rounds)
        feas.append(r.feasible)
        if math.isnan(r.u0):
            stopped = k
            break
        x, ymin = plant.step(x, r.u0, W0)
        us.append(r.u0)
        ymins.append(ymin)
        ys.append(float(plant.c_out @ x))
    return LoopResult(ys, us, ymins, times, rounds, feas, time.perf_counter() - t0,
                      time.process_time() - c0, stopped)


def verify(res: LoopResult, t_start: float):
    """Plant-side phi1/phi2 on the sampled trace: (phi1 ok, rho1, phi2 ok, rho2)."""
    first_y = math.ceil(t_start / PERIOD_S - 1e-9)
    ys = np.array(res.y[first_y:])
    rho1 = float((ys - Y_REF).min()) if len(ys) else math.inf
    rho2 = math.inf
    for u in res.u:  # applied inputs u_0..u_19 (the trace repeats u_19 at the last sample)
        off = min(u - OFF_LO, OFF_HI - u)
        on = min(u - ON_LO, ON_HI - u)
        rho2 = min(rho2, max(off, on))
    ok2 = rho2 > 0 or all((OFF_LO < u < OFF_HI) or (ON_LO <= u <= ON_HI) for u in res.u)
    return rho1 >= 0, rho1, ok2, rho2


def print_loop(res: LoopResult, t_start: float):
    print(f"{'k':>3} {'t/s':>6} {'y_k/degC':>12} {'u_k/kW':>10} {'min y next':>11} "
          f"{'step/ms':>8} {'OA':>3} {'feas':>4}")
    for k in range(len(res.y)):
        u = f"{res.u[k]:10.6f}" if k < len(res.u) else f"{'':>10}"
        ym = f"{res.y_min_between[k]:11.6f}" if k < len(res.y_min_between) else f"{'':>11}"
        st = f"{res.step_times[k] * 1e3:8.2f}" if k < len(res.step_times) else f"{'':>8}"
        oa = f"{res.oa_rounds[k]:3d}" if k < len(res.oa_rounds) else "   "
        fe = f"{int(res.feasible[k]):4d}" if k < len(res.feasible) else "    "
        print(f"{k:3d} {k * PERIOD_S:6.0f} {res.y[k]:12.6f} {u} {ym} {st} {oa} {fe}")
    ok1, rho1, ok2, rho2 = verify(res, t_start)
    st = np.array(res.step_times) * 1e3
    print(f"per-step build+solve: median {np.median(st):.2f} ms, p95 {np.percentile(st, 95):.2f} ms,"
          f" max {st.max():.2f} ms, total {st.sum():.1f} ms (n = {len(st)})")
    print(f"OA rounds per step: total {sum(res.oa_rounds)}, max {max(res.oa_rounds)}")
    print(f"infeasible steps: {[k for k, f in enumerate(res.feasible) if not f]}"
          + (f" (stopped at step {res.stopped_at})" if res.stopped_at is not None else ""))
    print(f"plant: phi1 {'satisfied' if ok1 else 'VIOLATED'} (robustness {rho1:+.6f} degC), "
          f"phi2 {'satisfied' if ok2 else 'VIOLATED'} (robustness {rho2:+.6f} kW); "
          f"min y between samples from {t_start:.0f} s: "
          f"{min(res.y_min_between[math.ceil(t_start / PERIOD_S):] or [math.inf]):.6f} degC")
    print(f"energy: {sum(res.u) * PERIOD_S / 3600:.4f} kWh")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--plant", type=Path, default=DEFAULT_PLANT)
    ap.add_argument("--x0", type=float, default=X0_DEFAULT)
    ap.add_argument("--t-start", type=float, default=T_START_DEFAULT)
    ap.add_argument("--samples", type=int, default=10_000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--margin", type=float, default=0.0, help="tighten y >= 40 by this (degC)")
    ap.add_argument("--policy", choices=["soften", "stop"], default="soften")
    ap.add_argument("--sweep", action="store_true", help="also run the 42-cell grid (serially)")
    args = ap.parse_args(argv)
    soften = args.policy == "soften"

    import scipy
    print(f"python {sys.version.split()[0]}, numpy {np.__version__}, scipy {scipy.__version__}, "
          f"highspy (HiGHS {highspy.Highs().version()})")
    print("cost: exact J by outer approximation (HiGHS cannot solve MIQP)")
    plant = Plant(args.plant)
    t0, c0 = time.perf_counter(), time.process_time()
    pred = fit_edmd(plant, args.samples, args.seed)
    fit_s = time.perf_counter() - t0
    print(f"fit: EDMD, 16 observables, K = {args.samples}, seed {args.seed}: {fit_s:.3f} s wall, "
          f"{time.process_time() - c0:.3f} s CPU")

    res = closed_loop(plant, pred, args.x0, args.t_start, args.margin, soften)
    print(f"\nclosed loop: plant {plant.name}, x0 = {args.x0} degC, t_start = {args.t_start:.0f} s,"
          f" margin {args.margin}, policy {args.policy}")
    print_loop(res, args.t_start)
    print(f"closed loop (incl. plant, excl. fit): {res.loop_time:.3f} s wall, "
          f"{res.loop_cpu:.3f} s CPU")
    print(f"BASELINE closed_loop_s {res.loop_time:.6f}")
    print(f"BASELINE closed_loop_cpu_s {res.loop_cpu:.6f}")
    print(f"BASELINE fit_s {fit_s:.6f}")

    if args.sweep:
        x0s = [5.0, 10.0, 15.0, 20.0, 25.0, 30.0, 35.0]
        tss = [240.0, 300.0, 360.0, 420.0, 480.0, 540.0]
        table = {}
        t0, c0 = time.perf_counter(), time.process_time()
        for x0 in x0s:
            for ts in tss:
                r = closed_loop(plant, pred, x0, ts, args.margin, soften=True)
                ok1, _, ok2, _ = verify(r, ts)
                table[(x0, ts)] = (int(r.feasible[0]), int(all(r.feasible)), int(ok1 and ok2))
        sweep_s = time.perf_counter() - t0
        sweep_cpu = time.process_time() - c0
        paper = [[0, 0, 0, 0, 0, 1], [0, 0, 0, 0, 1, 1], [0, 0, 0, 1, 1, 1], [0, 0, 1, 1, 1, 1],
                 [0, 1, 1, 1, 1, 1], [1, 1, 1, 1, 1, 1], [1, 1, 1, 1, 1, 1]]
        for name, col in (("k0_feasible", 0), ("loop_feasible", 1), ("plant_satisfied", 2)):
            agree = sum(table[(x0, ts)][col] == paper[a][b]
                        for a, x0 in enumerate(x0s) for b, ts in enumerate(tss))
            print(f"\n{name} (paper's Table 2 right; agree in {agree}/42 cells)")
            print("  x0 \\ t_start " + " ".join(f"{ts:4.0f}" for ts in tss) + "   | paper")
            for a, x0 in enumerate(x0s):
                print(f"  {x0:12.0f} " + " ".join(f"{table[(x0, ts)][col]:4d}" for ts in tss)
                      + "   | " + " ".join(str(v) for v in paper[a]))
        print(f"\nsweep: 42 cells x 20 steps, serial, soften: {sweep_s:.3f} s wall, "
              f"{sweep_cpu:.3f} s CPU")
        print(f"BASELINE sweep_s {sweep_s:.6f}")
        print(f"BASELINE sweep_cpu_s {sweep_cpu:.6f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
