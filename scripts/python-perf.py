#!/usr/bin/env python3
"""Performance of the Python package, in one script (run with the venv of
scripts/python-tests.sh: `.venv/bin/python scripts/python-perf.py`). Development tool; the
test suite asserts no timings.

1. The monitor on a 1e6-sample numpy array against RTAMT's discrete-time offline monitor on
   the same data, in the same process. The signal and formula are those of
   scripts/bench-monitor.py: x(t) = sin(0.001 t) + 0.6 sin(0.37 t), h = 1 s,
   `always[0, 10] (x >= 0)`. stlc: `Spec.monitor` on the numpy array (conversion included);
   RTAMT: `evaluate` on Python lists (making the lists excluded). Median of --runs runs.
2. The Python overhead of `Mpc.plan`: the wall time of the Python call minus the time of the
   library's `Mpc::plan` inside it (`Decision.plan_s`, measured in Rust around the call), on
   the room controller of the crate's doc example, planning sample 0 after `reset()` each
   time (the same MILP every call). Median and p95 over --calls calls.

Both wall and CPU time are printed; the machine is shared, so compare ratios.
"""

import argparse
import importlib.metadata
import os
import platform
import statistics
import time

import numpy as np
import rtamt

import stlc

FORMULA_RTAMT = "always[0,10](x >= 0)"
FORMULA_STLC = "always[0 s, 10 s] (x >= 0)"

ROOM = """period 60 s;
input q : kW in [0, 5];
output t : degC in [0, 40];
disturbance t_out : degC;
spec comfort = always[0 s, 10 min] (t >= 20 degC);
"""


def timed(f):
    wall, cpu = time.perf_counter(), time.process_time()
    out = f()
    return out, time.perf_counter() - wall, time.process_time() - cpu


def monitor(n: int, runs: int) -> None:
    k = np.arange(n, dtype=np.float64)
    x = np.sin(0.001 * k) + 0.6 * np.sin(0.37 * k)
    spec = stlc.Spec.parse(f"period 1 s;\noutput x;\nspec phi = {FORMULA_STLC};\n")
    ours = [timed(lambda: spec.monitor({"x": x})) for _ in range(runs)]
    rho = ours[0][0]["phi"].robustness_per_sample
    xs, ts = x.tolist(), list(range(n))
    theirs = []
    for _ in range(runs):
        r = rtamt.StlDiscreteTimeSpecification()
        r.declare_var("x", "float")
        r.declare_var("out", "float")
        r.spec = f"out = {FORMULA_RTAMT}"
        r.parse()
        theirs.append(timed(lambda: r.evaluate({"time": ts, "x": xs})))
    expected = np.array([v for _, v in theirs[0][0]])
    assert np.array_equal(expected, rho), "stlc and RTAMT disagree"
    s_wall = statistics.median(t[1] for t in ours)
    s_cpu = statistics.median(t[2] for t in ours)
    r_wall = statistics.median(t[1] for t in theirs)
    r_cpu = statistics.median(t[2] for t in theirs)
    print(f"monitor, {n} samples, `{FORMULA_STLC}` (median of {runs}; results identical):")
    print(f"  stlc  Spec.monitor  wall {s_wall * 1e3:9.2f} ms   cpu {s_cpu * 1e3:9.2f} ms")
    print(f"  rtamt evaluate      wall {r_wall * 1e3:9.2f} ms   cpu {r_cpu * 1e3:9.2f} ms")
    print(f"  ratio rtamt / stlc  wall {r_wall / s_wall:9.0f} x    cpu {r_cpu / max(s_cpu, 1e-9):9.0f} x")


def plan_overhead(calls: int) -> None:
    spec = stlc.Spec.parse(ROOM)
    model = stlc.LinearModel([[0.9]], [[0.5]], E=[[0.1]], period=60.0,
                             states=[("t", "degC")], inputs=[("q", "kW")],
                             disturbances=[("t_out", "degC")])
    mpc = stlc.Mpc(spec, model, horizon=10,
                   cost={"outputs": {"t": (1.0, 21.0)}, "inputs": {"q": 0.1}})
    state = np.array([21.0])
    forecast = np.array([5.0])
    overhead, inner = [], []
    for i in range(calls + 50):
        mpc.reset()
        start = time.perf_counter()
        d = mpc.plan(0, state, forecast)
        wall = time.perf_counter() - start
        if i >= 50:  # warm-up
            overhead.append(wall - d.plan_s)
            inner.append(d.plan_s)
    overhead.sort()
    inner.sort()
    p95 = overhead[int(0.95 * len(overhead))]
    print(f"Mpc.plan on the room controller (horizon 10), {calls} calls:")
    print(f"  Rust Mpc::plan          median {statistics.median(inner) * 1e6:8.1f} us")
    print(f"  Python overhead (wall - plan_s)  median {statistics.median(overhead) * 1e6:6.1f} us"
          f"   p95 {p95 * 1e6:6.1f} us")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--samples", type=int, default=1_000_000)
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--calls", type=int, default=2000)
    args = ap.parse_args()
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
          f"load {os.getloadavg()[0]:.2f}; python {platform.python_version()}, "
          f"rtamt {importlib.metadata.version('rtamt')}")
    monitor(args.samples, args.runs)
    plan_overhead(args.calls)


if __name__ == "__main__":
    main()
