#!/usr/bin/env python3
"""do-mpc's OPC UA client loop beside `stlc serve` on the same server (issue 29): the two-zone
building of scripts/serve-plant.py (models/two_zones.toml, the outside temperature of
data/outside_24h.csv), a 600 s sample in 0.2 s of wall time, for `--periods` periods each.
Reports, for both loops, the start of a cycle behind its grid time, the interval between two
cycle starts, the cycle (read, solve, write) and the share of cycles that ended within their
period, as p50, p99 and max, with the load average; `--markdown` prints the table of
docs/deploy.md.

do-mpc's loop is its own: `do_mpc.opcua.RTBase` (do-mpc 5.1.2) around a `do_mpc.controller.MPC`,
its client (`RTClient`, asyncua's sync client, one request per node) and its timer
(`async_step_start`: every cycle a `threading.Timer` of `t_step * timeunit` seconds started
when the previous timer fired, so a late timer shifts every cycle after it: there is no fixed
grid). The only addition is a clock around `make_step` (read, solve, write), by subclassing
`RTBase.make_step` with the same three calls. Its controller is the same linear MPC without
the spec's temporal requirements, which do-mpc cannot state: the model sampled by zero-order
hold, the cost (t1 - 21)^2 + (t2 - 21)^2 + 0.01 (q1^2 + q2^2) over 12 samples, 0 <= q <= 4 kW
and q1 + q2 <= 5 kW; the forecast of t_out is do-mpc's time-varying parameter, from the same
CSV (do-mpc's `make_step` takes only the state, so the forecast cannot come from the server
through `RTBase`). The server ends a cycle on the write of `q2`, the last of do-mpc's writes
(`--advance-on q2`), as it ends `stlc serve`'s on the write of `status`.

    scripts/dompc-opcua.sh [--periods 1000] [--stlc target/release/stlc] [--markdown]
"""

import argparse
import csv
import importlib.util
import os
import subprocess
import sys
import tempfile
import threading
import time
import warnings

# casadi 3.8 announces a change of its numpy mode on import, and do-mpc the optional features
# it was installed without (ONNX, PyTorch); the loop depends on neither.
warnings.filterwarnings("ignore", category=FutureWarning)
warnings.filterwarnings("ignore", message="The (ONNX|approximateMPC) feature")

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), ".."))
PLANT = os.path.join(ROOT, "scripts", "serve-plant.py")
MODEL = os.path.join(ROOT, "models", "two_zones.toml")
FORECAST = os.path.join(ROOT, "data", "outside_24h.csv")
SPEC = os.path.join(ROOT, "specs", "two_zones.stl")
CONFIG = os.path.join(ROOT, "tests", "serve", "two_zones.toml")
PERIOD_S = 0.2  # wall seconds per period
SAMPLE_S = 600.0  # plant seconds per period (the spec's and the model's)
HORIZON = 12
X0 = [16.0, 17.0]
REF, EFFORT = 21.0, 0.01
Q_MAX, SOURCE_KW = 4.0, 5.0


def serve_plant():
    """scripts/serve-plant.py as a module: its zero-order hold and its disturbance series."""
    spec = importlib.util.spec_from_file_location("serve_plant", PLANT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def start_plant(work, port, *extra):
    trace = os.path.join(work, "server.csv")
    cmd = [sys.executable, PLANT, "--model", MODEL, "--forecast", FORECAST,
           "--x0", ",".join(str(v) for v in X0), "--horizon", str(HORIZON), "--port", str(port),
           "--trace", trace, *extra]
    log = open(os.path.join(work, "server.log"), "w")
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=log, text=True)
    line = proc.stdout.readline()
    if line.strip() != "ready":
        raise SystemExit(f"the plant did not start: {line!r} (see {work}/server.log)")
    return proc, trace


def stop_plant(proc):
    proc.terminate()
    proc.wait(timeout=10)


def dompc_controller(sp):
    import numpy as np
    import do_mpc

    zoh = sp.Model(MODEL)
    series = sp.Series(FORECAST, zoh.disturbances)
    model = do_mpc.model.Model("discrete")
    x = [model.set_variable("_x", n) for n in zoh.states]
    u = [model.set_variable("_u", n) for n in zoh.inputs]
    w = [model.set_variable("_tvp", n) for n in zoh.disturbances]
    for i, name in enumerate(zoh.states):
        model.set_rhs(name, sum(a * v for a, v in zip(zoh.a[i], x))
                      + sum(b * v for b, v in zip(zoh.b[i], u))
                      + sum(e * v for e, v in zip(zoh.e[i], w)))
    model.setup()
    mpc = do_mpc.controller.MPC(model)
    mpc.settings.n_horizon = HORIZON
    mpc.settings.t_step = SAMPLE_S
    mpc.settings.store_full_solution = False
    mpc.settings.nlpsol_opts = {"ipopt.print_level": 0, "print_time": 0, "ipopt.sb": "yes"}
    track = sum((v - REF) ** 2 for v in x)
    mpc.set_objective(lterm=track + sum(EFFORT * v ** 2 for v in u), mterm=track)
    mpc.set_rterm(**{n: 0.0 for n in zoh.inputs})
    for n in zoh.inputs:
        mpc.bounds["lower", "_u", n] = 0.0
        mpc.bounds["upper", "_u", n] = Q_MAX
    mpc.set_nl_cons("shared_source", sum(u), ub=SOURCE_KW)
    template = mpc.get_tvp_template()

    def tvp(t_now):
        for k in range(HORIZON + 1):
            for j, n in enumerate(zoh.disturbances):
                template["_tvp", k, n] = series.at(float(np.asarray(t_now).ravel()[0]) + k * SAMPLE_S)[j]
        return template

    mpc.set_tvp_fun(tvp)
    mpc.setup()
    mpc.x0 = np.array(X0).reshape(-1, 1)
    mpc.set_initial_guess()
    return mpc


def run_dompc(work, port, periods):
    import do_mpc
    from do_mpc.opcua import ClientOpts, RTBase

    sp = serve_plant()
    mpc = dompc_controller(sp)
    proc, trace = start_plant(work, port, "--advance-on", "q2")
    done = threading.Event()

    class Timed(RTBase):
        """RTBase with a clock around its make_step (the same read, solve and write)."""

        cycles = []  # (start, after read, after solve, after write), monotonic seconds

        def make_step(self):
            if len(self.cycles) >= periods:
                return
            t0 = time.monotonic()
            x = self.read_from_tags()
            t1 = time.monotonic()
            u = self.do_mpc_object.make_step(x)
            t2 = time.monotonic()
            self.write_to_tags(u)
            self.cycles.append((t0, t1, t2, time.monotonic()))
            if len(self.cycles) >= periods:
                done.set()

    # `timeunit` converts do-mpc's t_step (plant seconds) into wall seconds: 600 s in 0.2 s.
    opts = ClientOpts(name="do-mpc", address=f"opc.tcp://127.0.0.1:{port}/stlc/", port=port,
                      timeunit=PERIOD_S / SAMPLE_S)
    rt = Timed(mpc, opts)
    rt.set_read_tags(["ns=2;s=t1", "ns=2;s=t2"])
    rt.set_write_tags(["ns=2;s=q1", "ns=2;s=q2"])
    load0 = os.getloadavg()
    started = time.monotonic()
    try:
        rt.connect()
        rt.async_step_start()
        done.wait(timeout=periods * PERIOD_S * 3 + 60)
        rt.async_step_stop()
        took = time.monotonic() - started
        time.sleep(2 * PERIOD_S)
        rt.disconnect()
    finally:
        stop_plant(proc)
    load1 = os.getloadavg()
    cycles = Timed.cycles[:periods]
    if len(cycles) < periods:
        raise SystemExit(f"do-mpc ran {len(cycles)} of {periods} cycles in {took:.1f} s")
    starts = [c[0] for c in cycles]
    ends = [c[3] for c in cycles]
    with open(trace) as f:
        server = list(csv.DictReader(f))
    return {
        "name": f"do-mpc {do_mpc.__version__} `RTBase`",
        "starts": starts,
        "ends": ends,
        "solve": [c[2] - c[1] for c in cycles],
        "took": took,
        "load": (load0, load1),
        "server_rows": len(server),
        "final": (float(server[-1]["t1"]), float(server[-1]["t2"])) if server else None,
    }


def run_stlc(work, port, periods, stlc):
    proc, trace = start_plant(work, port, *[a for r in ("shared_source", "warm_up",
                                                          "not_too_warm", "priority")
                                            for a in ("--verdict", r)])
    with open(CONFIG) as f:
        text = f.read().replace("127.0.0.1:48400", f"127.0.0.1:{port}")
    cfg = os.path.join(work, "plant.toml")
    with open(cfg, "w") as f:
        f.write(text + '\n[security]\nmode = "None"\npolicy = "None"\n')
    out = os.path.join(work, "serve.csv")
    load0 = os.getloadavg()
    started = time.monotonic()
    try:
        subprocess.run([stlc, "serve", SPEC, "--model", MODEL, "--config", cfg, "--horizon",
                        str(HORIZON), "--track", f"t1={REF}", "--track", f"t2={REF}",
                        "--effort", f"q1={EFFORT}", "--effort", f"q2={EFFORT}", "--periods",
                        str(periods), "--trace", out, "--insecure"],
                       check=True, capture_output=True, text=True)
    finally:
        took = time.monotonic() - started
        stop_plant(proc)
    load1 = os.getloadavg()
    with open(out) as f:
        rows = list(csv.DictReader(f))
    with open(trace) as f:
        server = list(csv.DictReader(f))
    # The trace's times are from the loop's grid time 0: start = wall_s, end = start + cycle.
    starts = [float(r["wall_s"]) for r in rows]
    return {
        "name": "`stlc serve`",
        "starts": starts,
        "ends": [s + float(r["cycle_ms"]) / 1e3 for s, r in zip(starts, rows)],
        "solve": [float(r["plan_ms"]) / 1e3 for r in rows],
        "took": took,
        "load": (load0, load1),
        "server_rows": len(server),
        "final": (float(server[-1]["t1"]), float(server[-1]["t2"])) if server else None,
    }


def quantile(values, q):
    """Nearest rank, as `stlc serve` reports it."""
    v = sorted(values)
    rank = max(1, min(len(v), -(-int(q * len(v) * 1000) // 1000)))
    return v[rank - 1]


def figures(run):
    starts, ends = run["starts"], run["ends"]
    t0 = starts[0]
    lag = [(s - (t0 + n * PERIOD_S)) * 1e3 for n, s in enumerate(starts)]
    interval = [(b - a) * 1e3 for a, b in zip(starts, starts[1:])]
    cycle = [(e - s) * 1e3 for s, e in zip(starts, ends)]
    solve = [s * 1e3 for s in run["solve"]]
    n = len(starts)
    on_grid = sum(e <= t0 + (k + 1) * PERIOD_S for k, e in enumerate(ends))
    own = sum(c <= PERIOD_S * 1e3 for c in cycle)
    return {
        "lag": lag, "interval": interval, "cycle": cycle, "solve": solve,
        "on_grid": (on_grid, n), "own": (own, n),
    }


def row(label, values, unit="ms"):
    return (f"| {label} | {quantile(values, 0.5):.3f} {unit} | {quantile(values, 0.99):.3f} {unit}"
            f" | {max(values):.3f} {unit} |")


def report(runs, markdown):
    for run in runs:
        f = figures(run)
        (l0, l1) = run["load"]
        head = (f"{run['name']}: {len(run['starts'])} periods of {PERIOD_S * 1e3:.0f} ms in "
                f"{run['took']:.1f} s, load average {l0[0]:.1f} before, {l1[0]:.1f} after; "
                f"plant at t1 {run['final'][0]:.2f}, t2 {run['final'][1]:.2f} degC after "
                f"{run['server_rows']} server rows")
        print(head)
        lines = ["| quantity | p50 | p99 | max |", "|---|---|---|---|",
                 row("start of a cycle behind its grid time (start + n x 200 ms)", f["lag"]),
                 row("interval between two cycle starts (nominal 200 ms)", f["interval"]),
                 row("solve (`Mpc::plan` / do-mpc's `make_step`)", f["solve"]),
                 row("whole cycle (read, solve, write)", f["cycle"])]
        print("\n".join(lines) if markdown else "\n".join("  " + x for x in lines[2:]))
        g, n = f["on_grid"]
        o, _ = f["own"]
        print(f"  cycles that ended before the next grid time: {g} of {n} ({100 * g / n:.1f} %); "
              f"within 200 ms of their own start: {o} of {n} ({100 * o / n:.1f} %)\n")


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--periods", type=int, default=1000)
    p.add_argument("--stlc", help="the `stlc` binary with --features opcua (omit: do-mpc only)")
    p.add_argument("--port", type=int, default=48470)
    p.add_argument("--markdown", action="store_true")
    args = p.parse_args()
    runs = []
    with tempfile.TemporaryDirectory(prefix="stlc-dompc-opcua-") as work:
        os.makedirs(os.path.join(work, "dompc"))
        runs.append(run_dompc(os.path.join(work, "dompc"), args.port, args.periods))
        if args.stlc:
            os.makedirs(os.path.join(work, "stlc"))
            runs.append(run_stlc(os.path.join(work, "stlc"), args.port + 1, args.periods,
                                 args.stlc))
    report(runs, args.markdown)


if __name__ == "__main__":
    main()
