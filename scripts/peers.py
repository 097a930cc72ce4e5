#!/usr/bin/env python3
"""Solve the step problems of `stlc mpc --emit-steps` with DAQP and Gurobi, beside stlc.

Reads `steps.jsonl` (one step a line: stlc's objective and solve seconds, and the step's
mixed-integer QP in dense form, `min 1/2 x'Hx + f'x + constant` s.t. `lo <= A x <= hi`, the
columns in `integer` binary with their bound rows `bound_rows`; `null` for an infinite bound)
and solves each problem with:

- `daqp` (PyPI): its branch and bound over binary constraints (`sense` 16 on the binaries'
  bound rows, 5 on equalities), proximal weight `eps_prox` for the semidefinite Hessians;
- `gurobipy`, if it imports and its size-limited licence takes the problem: a MIQP.

Prints per case the worst relative difference of the optimal costs against stlc's and the
times: stlc's whole-step solve seconds against each peer's solve time (DAQP's own
`solve_time`; Gurobi's `Runtime`), median and max over the steps, and the ratio stlc / peer
(below 1: stlc is faster). stlc's time includes its setup (the dense form, the Cholesky
factor) and DAQP's `solve_time` does not (DAQP reports it as `setup_time`), so the ratio
against DAQP's setup plus solve is printed as well. The machine and its load average are
printed first. With Gurobi, DAQP also solves each step's QP with the binaries fixed at
Gurobi's assignment: a cost that differs there is DAQP's QP accuracy, one that differs only in
its branch and bound is its search.

Every time is the minimum over repeated solves of the same step problem, so that a ratio is
the problem's and not a preemption's (the 2-vCPU machine's worst steps were single samples
stretched by other work): stlc's over the runs given for a case (`NAME=a.jsonl,b.jsonl,...`:
the same loop run several times, which must give the same objective at every step; or
`NAME=a.jsonl,t1.csv,t2.csv,...`: the problems of one emitting run, timed by the `signals.csv`
of runs without `--emit-steps`, `load_runs`; `.json` files among them are DAQP's fresh-process
passes, below, run by the caller between stlc's runs), each peer's over `--repeats` solves. The steps with the largest ratios are listed with their times.
A peer's repeats of one problem in a row find its data and branches hot, where stlc's loop
meets each problem once between the others; so DAQP also solves the steps in the loop's order
(each once a pass, `--repeats` passes, the best pass a step), printed as the loop-order lines,
and once more with each pass in a fresh process (`--one-pass`), as each of stlc's runs is one:
there the first steps find DAQP's code and data as cold as stlc's first steps find stlc's.

Usage: python scripts/peers.py [--repeats R] NAME=out/two_tanks/steps.jsonl[,more.jsonl|,timing/signals.csv...] [NAME=...]
"""

import csv
import json
import math
import os
import platform
import statistics
import subprocess
import sys

import numpy as np
import daqp

try:
    import gurobipy as gp

    HAVE_GUROBI = True
except ImportError:
    HAVE_GUROBI = False

# DAQP's infinity and sense flags (types.h): an absent side, an equality (active and
# immutable), a binary constraint (`A x` in {lo, hi}).
DAQP_INF = 1e30
SENSE_EQUALITY = 1 | 4
SENSE_BINARY = 16
# The proximal weight for semidefinite Hessians, as stlc's (PROX_WEIGHT, relative).
EPS_PROX = 1e-6
# DAQP's branch and bound prunes at these suboptimalities (relative and absolute); stlc's
# default gap is 1e-9 (`solver.mip_gap`) and its exact-cost tolerance 1e-6, so DAQP gets
# the same 1e-9.
SUBOPT = 1e-9
# The gap stlc's DAQP binding passes as `abs_subopt`: the larger of the exact-cost tolerance
# (1e-6) and `mip_gap` (1e-9).
STLC_GAP = 1e-6
# Repeated runs of one loop are the same computation: their step objectives must agree to
# this (relative), or the runs are not repeats and their times cannot be pooled.
RUN_AGREEMENT = 1e-9


def bounds(values, sign):
    return np.array([sign * DAQP_INF if v is None or not math.isfinite(v) else v for v in values])


def solve_daqp(p, fixed=None):
    """DAQP's branch and bound on the step problem; with `fixed` (binary values by column),
    the QP with those binaries fixed instead (their bound rows as equalities)."""
    H = np.array(p["hessian"], dtype=float)
    f = np.array(p["linear"], dtype=float)
    A = np.array(p["rows"], dtype=float).reshape(-1, len(f))
    hi = bounds(p["hi"], 1.0)
    lo = bounds(p["lo"], -1.0)
    sense = np.zeros(len(hi), dtype=np.intc)
    sense[lo == hi] = SENSE_EQUALITY
    for j, r in zip(p["integer"], p["bound_rows"]):
        if fixed is None:
            sense[r] = SENSE_BINARY
        else:
            lo[r] = hi[r] = round(fixed[j])
            sense[r] = SENSE_EQUALITY
    eps = EPS_PROX * max(1.0, float(np.max(np.diag(H)))) if len(f) else 0.0
    x, fval, flag, info = daqp.solve(
        H, f, A, hi, lo, sense, eps_prox=eps, rel_subopt=SUBOPT, abs_subopt=SUBOPT
    )
    t = info.get("solve_time", float("nan"))
    setup = info.get("setup_time", float("nan"))
    if flag < 1:
        return None, flag, t, setup, info.get("nodes", 0)
    x = np.asarray(x)
    cost = 0.5 * x @ H @ x + f @ x + p["constant"]
    return cost, flag, t, setup, info.get("nodes", 0)


def solve_daqp_as_bound(p):
    """DAQP's branch and bound on the step problem in the form and with the settings stlc's
    binding (`src/milp/daqp.rs`, `backend = "daqp"`) gives it: the columns' bounds as DAQP's
    simple bounds (each one-coefficient row folded into its column's), the binaries by their
    simple bounds' sense, DAQP's automatic proximal mode (a negative `eps_prox`), and stlc's
    gap as the absolute suboptimality (`abs_subopt` = max(exact-cost tolerance 1e-6,
    `mip_gap` 1e-9), `rel_subopt` 0). Returns (cost, flag, solve time, setup time)."""
    H = np.array(p["hessian"], dtype=float)
    f = np.array(p["linear"], dtype=float)
    n = len(f)
    A = np.array(p["rows"], dtype=float).reshape(-1, n)
    hi = bounds(p["hi"], 1.0)
    lo = bounds(p["lo"], -1.0)
    ub = np.full(n, DAQP_INF)
    lb = np.full(n, -DAQP_INF)
    general = []
    for r in range(A.shape[0]):
        nz = np.flatnonzero(A[r])
        if len(nz) == 1:
            j, a = nz[0], A[r, nz[0]]
            u, l = (hi[r] / a, lo[r] / a) if a > 0 else (lo[r] / a, hi[r] / a)
            ub[j] = min(ub[j], u) if abs(u) < DAQP_INF else ub[j]
            lb[j] = max(lb[j], l) if abs(l) < DAQP_INF else lb[j]
        else:
            general.append(r)
    sense = np.zeros(n + len(general), dtype=np.intc)
    sense[:n][lb == ub] = SENSE_EQUALITY
    for j in p["integer"]:
        if lb[j] != ub[j]:
            sense[j] = SENSE_BINARY
    ghi, glo = hi[general], lo[general]
    sense[n:][glo == ghi] = SENSE_EQUALITY
    eps = -EPS_PROX * max(1.0, float(np.max(np.diag(H)))) if n else 0.0
    x, fval, flag, info = daqp.solve(
        H, f, np.ascontiguousarray(A[general]), np.concatenate([ub, ghi]),
        np.concatenate([lb, glo]), sense, eps_prox=eps, rel_subopt=0.0, abs_subopt=STLC_GAP
    )
    t = info.get("solve_time", float("nan"))
    setup = info.get("setup_time", float("nan"))
    if flag < 1:
        return None, flag, t, setup
    x = np.asarray(x)
    return 0.5 * x @ H @ x + f @ x + p["constant"], flag, t, setup


def solve_gurobi(p):
    n = len(p["linear"])
    env = gp.Env(empty=True)
    env.setParam("OutputFlag", 0)
    env.setParam("Threads", 1)
    env.start()
    m = gp.Model(env=env)
    x = m.addMVar(n, lb=-gp.GRB.INFINITY, ub=gp.GRB.INFINITY)
    integer = set(p["integer"])
    for j in integer:
        x[j].VType = gp.GRB.BINARY
    H = np.array(p["hessian"], dtype=float)
    f = np.array(p["linear"], dtype=float)
    m.setObjective(0.5 * x @ H @ x + f @ x + p["constant"])
    A = np.array(p["rows"], dtype=float).reshape(-1, n)
    for r in range(A.shape[0]):
        lo, hi = p["lo"][r], p["hi"][r]
        if lo is not None and hi is not None and lo == hi:
            m.addConstr(A[r] @ x == hi)
            continue
        if hi is not None and math.isfinite(hi):
            m.addConstr(A[r] @ x <= hi)
        if lo is not None and math.isfinite(lo):
            m.addConstr(A[r] @ x >= lo)
    m.setParam("MIPGap", 1e-9)
    try:
        m.optimize()
    except gp.GurobiError as e:
        return None, str(e), float("nan"), None
    if m.Status != gp.GRB.OPTIMAL:
        return None, m.Status, m.Runtime, None
    return m.ObjVal, m.Status, m.Runtime, x.X


def summary(times):
    times = [t for t in times if math.isfinite(t)]
    if not times:
        return "-"
    return f"{statistics.median(times) * 1e3:.3f} / {max(times) * 1e3:.3f} ms"


def load_runs(paths):
    """The steps of one case over several runs of its loop: the first run's steps, each with
    its `solve_s` replaced by the minimum over the runs (the same step index in each run,
    whose objective must be the first run's to `RUN_AGREEMENT`).

    A `.csv` path is a run without `--emit-steps`: its `signals.csv`, whose `solve_ms` column
    times step k in row k. When there are such runs, the times are theirs alone: an emitting
    run writes each step's dense problem just before the step's solve, and although that
    copy's own seconds are left out of `solve_s`, the memory it wrote is what the solve then
    finds in the caches. Each timing run's signals must be those of the first run's
    `signals.csv` (the same loop, step for step)."""
    timing = [p for p in paths if p.endswith(".csv")]
    paths = [p for p in paths if p.endswith(".jsonl")]
    runs = [[json.loads(line) for line in open(path)] for path in paths]
    if timing:
        times = timing_runs(os.path.join(os.path.dirname(paths[0]), "signals.csv"), timing)
        for s in runs[0]:
            if s["step"] not in times:
                sys.exit(f"step {s['step']} has no solve_ms in the timing runs")
            s["solve_s"] = times[s["step"]]
    first = runs[0]
    by_step = [{s["step"]: s for s in run} for run in runs[1:]]
    for s in first:
        for other in by_step:
            o = other.get(s["step"])
            if o is None:
                sys.exit(f"step {s['step']} is missing from a repeated run")
            if (s["objective"] is None) != (o["objective"] is None) or (
                s["objective"] is not None
                and abs(s["objective"] - o["objective"]) > RUN_AGREEMENT * max(1.0, abs(s["objective"]))
            ):
                sys.exit(f"step {s['step']}: the repeated runs differ ({s['objective']} vs {o['objective']})")
            if not timing:
                s["solve_s"] = min(s["solve_s"], o["solve_s"])
    return first


# The columns of `signals.csv` that are times, which differ from run to run of one loop.
TIME_COLUMNS = ("plan_ms", "solve_ms")


def timing_runs(reference, paths):
    """The smallest `solve_ms` over the `signals.csv` files `paths`, in seconds by step, each
    file's signals checked against those of `reference`."""
    def signals(rows):
        return [{k: v for k, v in r.items() if k not in TIME_COLUMNS} for r in rows]

    with open(reference, newline="") as f:
        expected = signals(csv.DictReader(f))
    best = {}
    for path in paths:
        with open(path, newline="") as f:
            rows = list(csv.DictReader(f))
        if signals(rows) != expected:
            sys.exit(f"{path}: its signals differ from {reference}'s: not a repeat of the run")
        for k, r in enumerate(rows):
            if r["solve_ms"]:
                best[k] = min(best.get(k, math.inf), float(r["solve_ms"]) / 1e3)
    return best


def best_of(repeats, solve):
    """`solve()` `repeats` times: its first answer with the smallest times (solve, and setup +
    solve) seen over the repeats."""
    first = solve()
    t, setup = first[2], first[3]
    total = t + setup
    for _ in range(repeats - 1):
        again = solve()
        t = min(t, again[2])
        total = min(total, again[2] + again[3])
    return first, t, total


def order_notes(name, ratios_by_step, what, where):
    """The note lines of one solve order: (ratio, step, stlc's seconds, DAQP's) a step."""
    if not ratios_by_step:
        return []
    ratios = [r for r, *_ in ratios_by_step]
    lines = [f"{name}: {what}: setup + solve {summary([t for *_, t in ratios_by_step])}, stlc / it "
             f"{statistics.median(ratios):.2f}x median, {max(ratios):.2f}x max"]
    for ratio, step, stlc_s, daqp_s in sorted(ratios_by_step, reverse=True)[:3]:
        lines.append(f"{name}: {where}, step {step}: stlc {stlc_s * 1e3:.3f} ms against DAQP's "
                     f"setup + solve {daqp_s * 1e3:.3f} ms: {ratio:.2f}x")
    return lines


def solved_steps(path):
    """The steps of one run that stlc solved to optimality, in the loop's order."""
    steps = [json.loads(line) for line in open(path)]
    return [s for s in steps if s["objective"] is not None and s["status"] == "optimal"]


def one_pass(path):
    """Solves each step of `path` once, in order, in this fresh process; prints DAQP's setup
    + solve seconds by step as JSON (the `--one-pass` mode of `main`)."""
    times = {}
    for s in solved_steps(path):
        _, _, t, setup, _ = solve_daqp(s["problem"])
        times[s["step"]] = t + setup
    print(json.dumps(times))


def main(argv):
    if argv[:1] == ["--one-pass"]:
        one_pass(argv[1])
        return
    repeats = 1
    args = []
    it = iter(argv)
    for a in it:
        if a == "--repeats":
            repeats = int(next(it))
        else:
            args.append(a)
    load = os.getloadavg()
    print(f"best of {repeats} solves a step (stlc: of the runs given); "
          f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cpus, "
          f"load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}; daqp {getattr(daqp, '__version__', '?')}, "
          f"gurobipy {gp.gurobi.version() if HAVE_GUROBI else 'not installed'}")
    print("| case | steps | stlc median / max | daqp median / max | stlc / daqp (median, max) | daqp setup + solve median / max | stlc / daqp setup + solve (median, max) | worst cost diff, daqp | gurobi median / max | stlc / gurobi (median, max) | worst cost diff, gurobi |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    notes = []
    for arg in args:
        name, paths = arg.split("=", 1)
        paths = paths.split(",")
        steps = load_runs(paths)
        steps = [s for s in steps if s["objective"] is not None and s["status"] == "optimal"]
        worst = []
        stlc_t, daqp_t, daqp_total_t, gurobi_t = [], [], [], []
        daqp_diff, gurobi_diff, fixed_diff = 0.0, 0.0, 0.0
        ratios_d, ratios_dt, ratios_g = [], [], []
        stlc_solves, daqp_nodes = [], []
        bound_t, bound_ratios, bound_diff = [], [], 0.0
        failures = []
        for s in steps:
            p = s["problem"]
            ref = s["objective"]
            stlc_t.append(s["solve_s"])
            (cost, flag, _, _, nodes), t, total = best_of(repeats, lambda: solve_daqp(p))
            stlc_solves.append(s.get("solves", 0))
            daqp_nodes.append(nodes)
            daqp_t.append(t)
            daqp_total_t.append(total)
            if cost is None:
                failures.append(f"daqp step {s['step']}: exit flag {flag}")
            else:
                daqp_diff = max(daqp_diff, abs(cost - ref) / max(1.0, abs(ref)))
                ratios_d.append(s["solve_s"] / t if t > 0 else float("nan"))
                ratios_dt.append(s["solve_s"] / total if total > 0 else float("nan"))
                if total > 0:
                    worst.append((s["solve_s"] / total, s["step"], s["solve_s"], total, s.get("solves", 0), nodes))
            (cost, flag, _, _), _, total = best_of(repeats, lambda: solve_daqp_as_bound(p))
            bound_t.append(total)
            if cost is None:
                failures.append(f"daqp (stlc's form) step {s['step']}: exit flag {flag}")
            else:
                bound_diff = max(bound_diff, abs(cost - ref) / max(1.0, abs(ref)))
                if total > 0:
                    bound_ratios.append(s["solve_s"] / total)
            if HAVE_GUROBI:
                cost, status, t, x = solve_gurobi(p)
                gurobi_t.append(t)
                if cost is None:
                    failures.append(f"gurobi step {s['step']}: {status}")
                else:
                    gurobi_diff = max(gurobi_diff, abs(cost - ref) / max(1.0, abs(ref)))
                    ratios_g.append(s["solve_s"] / t if t > 0 else float("nan"))
                    # Tells DAQP's QP accuracy from its search: its QP with the binaries
                    # fixed at Gurobi's, against Gurobi's optimum.
                    fixed_cost = solve_daqp(p, fixed=x)[0]
                    if fixed_cost is not None:
                        fixed_diff = max(fixed_diff, abs(fixed_cost - cost) / max(1.0, abs(cost)))
        # The same problems in the loop's order: each step once a pass, `repeats` passes, the
        # best pass a step. Both stlc's loop and this one meet a step's problem once between
        # the others' (cold), where `best_of` solves it `repeats` times in a row (its data and
        # DAQP's branches hot from the solve before).
        in_order = [math.inf] * len(steps)
        for _ in range(repeats):
            for i, s in enumerate(steps):
                _, _, t, setup, _ = solve_daqp(s["problem"])
                in_order[i] = min(in_order[i], t + setup)
        order_ratios = [(s["solve_s"] / t, s["step"], s["solve_s"], t)
                        for s, t in zip(steps, in_order) if 0 < t < math.inf]
        # And each pass in a process of its own, as each of stlc's runs is: the first
        # solves of a pass meet DAQP's code and data cold, as stlc's first steps meet its own.
        # Passes given as `.json` files (`--one-pass`'s output) were run by the caller, each
        # beside one of stlc's timing runs (scripts/peers.sh), so that a slow spell of the
        # shared machine meets both sides alike; without them, `repeats` passes run here.
        passes = [json.load(open(p)) for p in paths if p.endswith(".json")]
        if not passes:
            problems = next(p for p in paths if p.endswith(".jsonl"))
            passes = [json.loads(subprocess.run([sys.executable, __file__, "--one-pass", problems],
                                                capture_output=True, text=True, check=True).stdout)
                      for _ in range(repeats)]
        fresh = {}
        for times in passes:
            for step, t in times.items():
                fresh[int(step)] = min(fresh.get(int(step), math.inf), t)
        fresh_ratios = [(s["solve_s"] / fresh[s["step"]], s["step"], s["solve_s"], fresh[s["step"]])
                        for s in steps if 0 < fresh.get(s["step"], 0) < math.inf]
        rd = f"{statistics.median(ratios_d):.2f}x, {max(ratios_d):.2f}x" if ratios_d else "-"
        rdt = f"{statistics.median(ratios_dt):.2f}x, {max(ratios_dt):.2f}x" if ratios_dt else "-"
        rg = f"{statistics.median(ratios_g):.2f}x, {max(ratios_g):.2f}x" if ratios_g else "-"
        print(f"| {name} | {len(steps)} | {summary(stlc_t)} | {summary(daqp_t)} | {rd} | "
              f"{summary(daqp_total_t)} | {rdt} | {daqp_diff:.1e} | "
              f"{summary(gurobi_t) if HAVE_GUROBI else '-'} | {rg} | {gurobi_diff:.1e} |")
        if HAVE_GUROBI:
            notes.append(f"{name}: DAQP's QP with the binaries fixed at Gurobi's: worst cost "
                         f"diff {fixed_diff:.1e} against Gurobi's optimum")
        if bound_ratios:
            notes.append(f"{name}: DAQP in the form and settings of stlc's binding (simple bounds "
                         f"apart, automatic proximal weight, abs_subopt {STLC_GAP:g}): setup + solve "
                         f"{summary(bound_t)}, stlc / it {statistics.median(bound_ratios):.2f}x median, "
                         f"{max(bound_ratios):.2f}x max, worst cost diff {bound_diff:.1e}")
        for ratios_by_step, what, where in [
            (order_ratios, f"DAQP in the loop's order (each step once a pass, best of {repeats} "
                           "passes)", "in the loop's order"),
            (fresh_ratios, f"DAQP in the loop's order, each pass a fresh process (best of "
                           f"{repeats})", "a fresh process"),
        ]:
            notes.extend(order_notes(name, ratios_by_step, what, where))
        notes.append(f"{name}: stlc's QP relaxations per step (median / max) "
                     f"{statistics.median(stlc_solves):g} / {max(stlc_solves)}, "
                     f"DAQP's nodes {statistics.median(daqp_nodes):g} / {max(daqp_nodes)}")
        for ratio, step, stlc_s, daqp_s, solves, nodes in sorted(worst, reverse=True)[:3]:
            notes.append(f"{name}: step {step}: stlc {stlc_s * 1e3:.3f} ms ({solves} relaxations) "
                         f"against DAQP's setup + solve {daqp_s * 1e3:.3f} ms ({nodes} nodes): {ratio:.2f}x")
        notes.extend(f"{name}: {f}" for f in failures[:10])
        if len(failures) > 10:
            notes.append(f"{name}: ... {len(failures) - 10} more failures")
    for note in notes:
        print(note)


if __name__ == "__main__":
    main(sys.argv[1:])
