#!/usr/bin/env python3
"""Monitor performance of stlc against RTAMT (run through scripts/bench-monitor.sh).

Baseline: RTAMT's discrete-time offline monitor in-process (`evaluate` on Python lists; the
time excludes making the lists). stlc: the release binary as a whole process (start-up, spec
check, CSV reading, monitoring, output) on a CSV of the same samples. Peak memory is the
maximum resident set size from /usr/bin/time -v. Each figure is the median of --runs runs.
The machine is shared, so wall time moves with the load; CPU time (user + system) much less,
and the ratio to RTAMT is given for both.
The signal is the one of benches/monitor.rs: x(t) = sin(0.001 t) + 0.6 sin(0.37 t), h = 1 s.
"""

import argparse
import importlib.metadata
import math
import os
import platform
import re
import resource
import statistics
import subprocess
import sys
import tempfile
import time

import rtamt

FORMULA_RTAMT = "always[0,10](x >= 0)"
FORMULA_STLC = "always[0 s, 10 s] (x >= 0)"


def signal(k):
    return math.sin(k * 0.001) + 0.6 * math.sin(k * 0.37)


def write_trace(path, n):
    with open(path, "w") as f:
        f.write("time,x\n")
        chunk = []
        for k in range(n):
            chunk.append(f"{k},{signal(k)!r}\n")
            if len(chunk) == 100_000:
                f.write("".join(chunk))
                chunk.clear()
        f.write("".join(chunk))


def rtamt_seconds(n, runs):
    xs = [signal(k) for k in range(n)]
    ts = list(range(n))
    times = []
    for _ in range(runs):
        spec = rtamt.StlDiscreteTimeSpecification()
        spec.declare_var("x", "float")
        spec.declare_var("out", "float")
        spec.spec = f"out = {FORMULA_RTAMT}"
        spec.parse()
        start = time.perf_counter()
        cpu = time.process_time()
        out = spec.evaluate({"time": ts, "x": xs})
        times.append((time.perf_counter() - start, time.process_time() - cpu))
        first = out[0][1]
    peak_mib = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    return (statistics.median(t[0] for t in times), statistics.median(t[1] for t in times),
            first, peak_mib)


def timed(cmd, stdin_path=None):
    """(wall seconds, CPU seconds, peak RSS in MiB, stdout) of one run under time -v."""
    stdin = open(stdin_path, "rb") if stdin_path else subprocess.DEVNULL
    start = time.perf_counter()
    p = subprocess.run(["/usr/bin/time", "-v"] + cmd, stdin=stdin,
                       stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    wall = time.perf_counter() - start
    if stdin_path:
        stdin.close()
    if p.returncode not in (0, 1):
        raise RuntimeError(f"{cmd} failed ({p.returncode}): {p.stderr.decode()[-2000:]}")
    rss = int(re.search(rb"Maximum resident set size \(kbytes\): (\d+)", p.stderr).group(1))
    cpu = sum(float(re.search(rb"%s time \(seconds\): ([0-9.]+)" % k, p.stderr).group(1))
              for k in (b"User", b"System"))
    return wall, cpu, rss / 1024, p.stdout


def median_run(cmd, runs, stdin_path=None):
    results = [timed(cmd, stdin_path) for _ in range(runs)]
    return tuple(statistics.median(r[i] for r in results) for i in range(3)) + (results[0][3],)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--stlc", default="target/release/stlc")
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--rtamt-runs", type=int, default=3)
    ap.add_argument("--sizes", default="1000000,10000000")
    ap.add_argument("--rtamt-samples", type=int, default=1_000_000)
    ap.add_argument("--workdir", default=os.path.join(tempfile.gettempdir(), "stlc-bench-monitor"))
    args = ap.parse_args()
    sizes = [int(s) for s in args.sizes.split(",")]
    os.makedirs(args.workdir, exist_ok=True)
    spec = os.path.join(args.workdir, "bench.stl")
    with open(spec, "w") as f:
        f.write(f"period 1 s;\noutput x;\nspec phi = {FORMULA_STLC};\n")
    load = os.getloadavg()
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
          f"load average {load[0]:.1f} {load[1]:.1f} {load[2]:.1f}; rtamt "
          f"{importlib.metadata.version('rtamt')}, python {platform.python_version()}")
    traces = {}
    for n in sizes:
        path = os.path.join(args.workdir, f"trace_{n}.csv")
        if not os.path.exists(path):
            write_trace(path, n)
        traces[n] = path
        print(f"trace {n} samples: {os.path.getsize(path) / 2**20:.1f} MiB")

    n0 = args.rtamt_samples
    rt, rt_cpu, rt_first, rt_peak = rtamt_seconds(n0, args.rtamt_runs)
    print(f"\nRTAMT in-process, {FORMULA_RTAMT}, {n0} samples: {rt:.3f} s wall, {rt_cpu:.3f} s "
          f"CPU (robustness at 0: {rt_first}; python peak RSS {rt_peak:.0f} MiB)")

    print("\n| stlc run | samples | wall (s) | CPU (s) | peak RSS (MiB) | x RTAMT wall | x RTAMT CPU |")
    print("|---|---|---|---|---|---|---|")

    def row(label, n, wall, cpu, rss):
        ratios = (f"{rt / wall:.0f} | {rt_cpu / max(cpu, 0.005):.0f}" if n == n0 else " | ")
        print(f"| {label} | {n} | {wall:.3f} | {cpu:.2f} | {rss:.1f} | {ratios} |", flush=True)

    first = ""
    for n in sizes:
        wall, cpu, rss, out = median_run([args.stlc, "monitor", spec, "--trace", traces[n],
                                          "--format", "jsonl"], args.runs)
        row("offline `--trace`", n, wall, cpu, rss)
        if n == n0:
            first = out.decode().strip()
    for n in sizes:
        wall, cpu, rss, _ = median_run([args.stlc, "monitor", spec, "--follow", "--format",
                                        "jsonl"], max(1, args.runs // 2), stdin_path=traces[n])
        row("`--follow` (stdin, a line per sample)", n, wall, cpu, rss)
    print(f"\nstlc offline verdict at {n0} samples: {first}")


if __name__ == "__main__":
    sys.exit(main())
