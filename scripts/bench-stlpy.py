"""stlc solve against stlpy's standard MICP encoding, in one script (docs/benchmarks.md).

For each scenario and horizon:
- stlpy + HiGHS: stlpy (0.3) builds the scenario's formula; its standard encoding
  (GurobiMICPSolver: one binary per predicate occurrence, M = 1000, rho >= 0, maximise rho,
  dynamics as equality rows, input and state bounds as rows) is rebuilt here for highspy,
  because stlpy speaks only Gurobi and Drake. The construction follows
  GurobiMICPSolver.AddDynamicsConstraints / AddSubformulaConstraints step by step.
- stlpy + Gurobi: stlpy's own GurobiMICPSolver, with the gurobipy wheel's size-limited licence
  (2000 variables and rows); larger instances are reported as over the limit.
- stlc: `stlc solve` on the shipped spec (specs/stlpy/*.stl), build and solve times from its
  solution.json.
- with --dense, stlc again with `--formulation dense` (the MPC's dense prediction instead of
  state columns and dynamics rows), in the same run.
- with --no-start, stlc again with `--start none` (no MIP start heuristic), in the same run.
stlc's time is build + start + solve: the start heuristic's seconds (solution.json `start`)
are counted, not hidden in the build.
All single-threaded, relative MIP gap 1e-4, the same time limit. Prints a Markdown table.

  scripts/bench-stlpy.sh [--only reach_avoid:20,door_puzzle:30] [--time-limit 600] [--dense]
                         [--no-start] [--seed N]
"""

import argparse
import json
import os
import platform
import subprocess
import tempfile
import time

import numpy as np
import highspy
from stlpy.benchmarks import (DoorPuzzle, EitherOr, NarrowPassage, RandomMultitarget,
                              ReachAvoid, SteppingStones)
from stlpy.STL import LinearPredicate
from stlpy.systems import DoubleIntegrator

MIP_GAP = 1e-4
BIG_M = 1000.0  # stlpy's default M

U_BOUNDS = (np.array([-0.5, -0.5]), np.array([0.5, 0.5]))
X_BOUNDS = (np.array([0.0, 0.0, -1.0, -1.0]), np.array([10.0, 10.0, 1.0, 1.0]))
X_BOUNDS_DOOR = (np.array([0.0, 0.0, -2.0, -2.0]), np.array([15.0, 10.0, 2.0, 2.0]))

# name -> (scenario factory of T, x0, state bounds, spec file, extra stlc args)
SCENARIOS = {
    "reach_avoid": (lambda T: ReachAvoid((7, 8, 8, 9), (3, 5, 4, 6), T),
                    [1.0, 2.0, 0, 0], X_BOUNDS),
    "either_or": (lambda T: EitherOr((7, 8, 8, 9), (1, 2, 6, 7), (7, 8, 4.5, 5.5),
                                     (3, 5, 4, 6), T, 5),
                  [2.0, 2.0, 0, 0], X_BOUNDS),
    "narrow_passage": (lambda T: NarrowPassage(T), [3.0, 3.6, 0, 0], X_BOUNDS),
    "door_puzzle": (lambda T: DoorPuzzle(T, 2), [6.0, 1.0, 0, 0], X_BOUNDS_DOOR),
    "multitarget": (lambda T: RandomMultitarget(1, 5, 2, T, seed=0), [5.0, 2.0, 0, 0],
                    X_BOUNDS),
    "stepping_stones": (lambda T: SteppingStones(15, T, seed=1), [2.0, 1.3, 0, 0], X_BOUNDS),
}

DEFAULT_RUNS = ["reach_avoid:10", "reach_avoid:20", "reach_avoid:30", "reach_avoid:50",
                "either_or:20", "narrow_passage:25", "door_puzzle:30", "multitarget:25",
                "stepping_stones:15"]


class HighsModel:
    """Columns and rows collected in Python, passed to HiGHS at once."""

    def __init__(self):
        self.lb, self.ub, self.integer = [], [], []
        self.rows = []  # (lo, {col: coef}, hi)

    def var(self, lb=-np.inf, ub=np.inf, integer=False):
        self.lb.append(lb)
        self.ub.append(ub)
        self.integer.append(integer)
        return len(self.lb) - 1

    def row(self, lo, coefs, hi):
        self.rows.append((lo, coefs, hi))

    def build(self, objective):
        h = highspy.Highs()
        h.setOptionValue("output_flag", False)
        n = len(self.lb)
        inf = highspy.kHighsInf
        clip = lambda v: max(min(v, inf), -inf)
        h.addVars(n, np.array([clip(v) for v in self.lb]), np.array([clip(v) for v in self.ub]))
        ints = [i for i, b in enumerate(self.integer) if b]
        if ints:
            h.changeColsIntegrality(len(ints), np.array(ints, dtype=np.int32),
                                    np.array([highspy.HighsVarType.kInteger] * len(ints)))
        lo, hi, starts, idx, val = [], [], [], [], []
        for (l, coefs, u) in self.rows:
            lo.append(clip(l))
            hi.append(clip(u))
            starts.append(len(idx))
            for c, v in coefs.items():
                idx.append(c)
                val.append(v)
        h.addRows(len(lo), np.array(lo), np.array(hi), len(idx), np.array(starts, dtype=np.int32),
                  np.array(idx, dtype=np.int32), np.array(val))
        cost = np.zeros(n)
        for c, v in objective.items():
            cost[c] = v
        h.changeColsCost(n, np.arange(n, dtype=np.int32), cost)
        return h


def stlpy_standard_highs(spec, sys, x0, T):
    """GurobiMICPSolver's problem, column by column, for HiGHS. Returns the model, rho's column
    and the binary count."""
    m = HighsModel()
    steps = T + 1  # stlpy's solver uses T+1 samples (STLSolver: self.T = T + 1)
    y = [[m.var() for _ in range(steps)] for _ in range(sys.p)]
    x = [[m.var() for _ in range(steps)] for _ in range(sys.n)]
    u = [[m.var() for _ in range(steps)] for _ in range(sys.m)]
    rho = m.var(lb=0.0)

    def eq(lhs, rhs_const=0.0):
        m.row(rhs_const, lhs, rhs_const)

    for i in range(sys.n):
        eq({x[i][0]: 1.0}, float(x0[i]))
    for t in range(steps):
        if t + 1 < steps:
            for i in range(sys.n):
                coefs = {x[i][t + 1]: 1.0}
                for j in range(sys.n):
                    if sys.A[i, j] != 0:
                        coefs[x[j][t]] = coefs.get(x[j][t], 0.0) - sys.A[i, j]
                for j in range(sys.m):
                    if sys.B[i, j] != 0:
                        coefs[u[j][t]] = coefs.get(u[j][t], 0.0) - sys.B[i, j]
                eq(coefs)
        for i in range(sys.p):
            coefs = {y[i][t]: 1.0}
            for j in range(sys.n):
                if sys.C[i, j] != 0:
                    coefs[x[j][t]] = -sys.C[i, j]
            for j in range(sys.m):
                if sys.D[i, j] != 0:
                    coefs[u[j][t]] = -sys.D[i, j]
            eq(coefs)

    binaries = 0

    def subformula(formula, z, t):
        nonlocal binaries
        if isinstance(formula, LinearPredicate):
            # a.y_t - b + (1 - z) M >= rho
            a = np.asarray(formula.a, dtype=float).ravel()  # stlpy keeps a as a (p, 1) column
            coefs = {y[i][t]: float(a[i]) for i in range(sys.p) if a[i] != 0}
            coefs[z] = coefs.get(z, 0.0) - BIG_M
            coefs[rho] = -1.0
            b = float(np.asarray(formula.b, dtype=float).ravel()[0])
            m.row(b - BIG_M, coefs, np.inf)
            m.ub[z], m.integer[z] = 1.0, True  # z == b, b binary: one column
            binaries += 1
            return
        if formula.combination_type == "and":
            for i, sub in enumerate(formula.subformula_list):
                z_sub = m.var(lb=0.0)
                subformula(sub, z_sub, t + formula.timesteps[i])
                m.row(-np.inf, {z: 1.0, z_sub: -1.0}, 0.0)  # z <= z_sub
        else:
            subs = []
            for i, sub in enumerate(formula.subformula_list):
                z_sub = m.var(lb=0.0)
                subs.append(z_sub)
                subformula(sub, z_sub, t + formula.timesteps[i])
            coefs = {z: 1.0}
            for s in subs:
                coefs[s] = coefs.get(s, 0.0) - 1.0
            m.row(-np.inf, coefs, 0.0)  # z <= sum z_sub

    z_spec = m.var(lb=0.0)
    subformula(spec, z_spec, 0)
    eq({z_spec: 1.0}, 1.0)
    # Input and state bounds as rows (AddControlBounds, AddStateBounds).
    (u_lo, u_hi), (x_lo, x_hi) = U_BOUNDS, BOUNDS_OF[id(spec)]
    for t in range(steps):
        for j in range(sys.m):
            m.row(u_lo[j], {u[j][t]: 1.0}, u_hi[j])
        for i in range(sys.n):
            m.row(x_lo[i], {x[i][t]: 1.0}, x_hi[i])
    return m, rho, binaries


BOUNDS_OF = {}


def run_highs(spec, sys, x0, T, time_limit):
    t0 = time.perf_counter()
    m, rho, binaries = stlpy_standard_highs(spec, sys, x0, T)
    h = m.build({rho: -1.0})
    h.setOptionValue("threads", 1)
    h.setOptionValue("mip_rel_gap", MIP_GAP)
    h.setOptionValue("time_limit", float(time_limit))
    build_s = time.perf_counter() - t0
    t1 = time.perf_counter()
    h.run()
    solve_s = time.perf_counter() - t1
    status = h.modelStatusToString(h.getModelStatus())
    value = -h.getInfo().objective_function_value if status == "Optimal" else None
    return dict(status=status, rho=value, binaries=binaries, rows=len(m.rows),
                build_s=build_s, solve_s=solve_s)


def run_gurobi(spec, sys, x0, T, time_limit):
    try:
        import gurobipy as gp
        from stlpy.solvers import GurobiMICPSolver
    except ImportError as e:
        return dict(status=f"no gurobipy ({e})")
    try:
        t0 = time.perf_counter()
        solver = GurobiMICPSolver(spec, sys, np.array(x0), T, M=BIG_M, robustness_cost=True,
                                  verbose=False)
        solver.AddControlBounds(*U_BOUNDS)
        solver.AddStateBounds(*BOUNDS_OF[id(spec)])
        solver.model.setParam("Threads", 1)
        solver.model.setParam("MIPGap", MIP_GAP)
        solver.model.setParam("TimeLimit", float(time_limit))
        solver.model.setObjective(solver.cost, gp.GRB.MINIMIZE)
        solver.model.update()
        build_s = time.perf_counter() - t0
        t1 = time.perf_counter()
        solver.model.optimize()
        solve_s = time.perf_counter() - t1
        ok = solver.model.status == gp.GRB.OPTIMAL
        binaries = solver.model.NumBinVars
        return dict(status="Optimal" if ok else f"status {solver.model.status}",
                    rho=float(solver.rho.X[0]) if ok else None, binaries=binaries,
                    rows=solver.model.NumConstrs, build_s=build_s, solve_s=solve_s,
                    runtime_s=solver.model.Runtime)
    except gp.GurobiError as e:
        return dict(status="over the licence's size limit" if "size-limited" in str(e)
                    else f"gurobi error: {e}")


def run_stlc(stlc, name, x0, T, time_limit, formulation="sparse", start="smooth", seed=None):
    with tempfile.TemporaryDirectory() as out:
        t0 = time.perf_counter()
        p = subprocess.run([stlc, "solve", f"specs/stlpy/{name}.stl", "--model",
                            "models/double_integrator.toml",
                            "--x0=" + ",".join(str(v) for v in x0), "--param", f"T={T}",
                            "--time-limit", str(time_limit), "--mip-gap", str(MIP_GAP),
                            "--formulation", formulation, "--start", start, "--out", out]
                           + ([] if seed is None else ["--seed", str(seed)]),
                           capture_output=True, text=True)
        wall_s = time.perf_counter() - t0
        path = os.path.join(out, "solution.json")
        if not os.path.exists(path):
            return dict(status=f"exit {p.returncode}: {p.stderr.strip()[:200]}")
        s = json.load(open(path))
    start = s.get("start") or {}
    return dict(status=s["status"], rho=s["rho"], binaries=s["binaries"], rows=s["rows"],
                build_s=s["build_s"], solve_s=s["solve_s"], wall_s=wall_s,
                start_s=start.get("seconds"), start_rho=start.get("rho"),
                verified=s["verified"], monitor=s["robustness"])


def fmt_rho(r):
    return "-" if r.get("rho") is None else f"{r['rho']:.4f}"


def total_s(r):
    """Solve seconds, the start heuristic's included (stlc)."""
    return r["solve_s"] + (r.get("start_s") or 0.0)


def fmt_time(r):
    if "solve_s" not in r:
        return r["status"]
    start = "" if r.get("start_s") is None else f" + {r['start_s']:.3f}"
    t = f"{r['build_s']:.3f}{start} + {r['solve_s']:.3f}"
    return t if r["status"] in ("Optimal", "optimal") else f"{t} ({r['status']})"


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--stlc", default="target/release/stlc")
    ap.add_argument("--only", default=",".join(DEFAULT_RUNS))
    ap.add_argument("--time-limit", type=float, default=600.0)
    ap.add_argument("--json", default=None, help="also write the raw results here")
    ap.add_argument("--dense", action="store_true",
                    help="also time stlc's dense formulation (--formulation dense)")
    ap.add_argument("--no-start", action="store_true",
                    help="also time stlc without its start heuristic (--start none)")
    ap.add_argument("--seed", type=int, default=None, help="HiGHS's random seed for stlc")
    args = ap.parse_args()
    print(f"machine: {platform.node()}, {os.cpu_count()} cores, load at start "
          f"{os.getloadavg()[0]:.2f}; HiGHS {highspy.Highs().version()}; MIP gap {MIP_GAP}; "
          "single thread; times are build + solve (stlc: build + start + solve), seconds")
    print()
    print("| scenario | T | stlpy+HiGHS bin / rows | rho | time | stlpy+Gurobi rho | time "
          "| stlc bin / rows | rho (monitor) | time | HiGHS / stlc | Gurobi / stlc |"
          + (" stlc dense rho | time |" if args.dense else "")
          + (" stlc --start none rho | time |" if args.no_start else "") + " load |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|" + ("---|---|" if args.dense else "")
          + ("---|---|" if args.no_start else "") + "---|")
    results = []
    for item in args.only.split(","):
        name, T = item.split(":")
        T = int(T)
        factory, x0, bounds = SCENARIOS[name]
        scenario = factory(T)
        spec = scenario.GetSpecification()
        spec.simplify()
        BOUNDS_OF[id(spec)] = bounds
        sys = DoubleIntegrator(2)
        load = os.getloadavg()[0]
        hi = run_highs(spec, sys, x0, T, args.time_limit)
        gu = run_gurobi(spec, sys, x0, T, args.time_limit)
        st = run_stlc(args.stlc, name, x0, T, args.time_limit, seed=args.seed)
        de = (run_stlc(args.stlc, name, x0, T, args.time_limit, "dense", seed=args.seed)
              if args.dense else None)
        ns = (run_stlc(args.stlc, name, x0, T, args.time_limit, start="none", seed=args.seed)
              if args.no_start else None)
        ratio = lambda r: (f"{r['solve_s'] / total_s(st):.2f}x"
                           if "solve_s" in r and "solve_s" in st and total_s(st) > 0
                           and r["status"] in ("Optimal", "optimal") else "-")
        mon = "-" if st.get("monitor") is None else f"{st['rho']:.4f} ({st['monitor']:.4f})"
        print(f"| {name} | {T} | {hi.get('binaries', '-')} / {hi.get('rows', '-')} | "
              f"{fmt_rho(hi)} | {fmt_time(hi)} | {fmt_rho(gu)} | {fmt_time(gu)} | "
              f"{st.get('binaries', '-')} / {st.get('rows', '-')} | {mon} | {fmt_time(st)} | "
              f"{ratio(hi)} | {ratio(gu)} |"
              + (f" {fmt_rho(de)} | {fmt_time(de)} |" if de is not None else "")
              + (f" {fmt_rho(ns)} | {fmt_time(ns)} |" if ns is not None else "")
              + f" {load:.1f} |", flush=True)
        results.append(dict(scenario=name, T=T, highs=hi, gurobi=gu, stlc=st, stlc_dense=de,
                            stlc_no_start=ns, load=load))
    if args.json:
        json.dump(results, open(args.json, "w"), indent=1)


if __name__ == "__main__":
    main()
