#!/usr/bin/env python3
"""Scaling of `stlc.study.closed_loops` on this machine (docs/studies.md): the warm-water
closed loop of the paper over N scenarios (x0 over [5, 35] degC, t_start cycling over
240..540 s, w = 10 degC), in-process (1 thread, all cores) and on a Dask LocalCluster of 1
and 2 worker processes (one thread each), and Dask's per-task overhead. Above 2000
scenarios, only the runs on both cores (in-process, and 2 workers).

    STLC_BIN=target/release/stlc python scripts/study-scaling.py 1000 [10000 ...]

Prints one line per measurement and checks that every run gives the in-process frame."""

import os
import subprocess
import sys
import tempfile
import time

import numpy as np
import pandas as pd

import stlc
from stlc import study

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def setup():
    stlc_bin = os.environ.get("STLC_BIN", os.path.join(ROOT, "target", "release", "stlc"))
    predictor = os.path.join(tempfile.mkdtemp(), "predictor.json")
    subprocess.run([stlc_bin, "fit", "--no-validate", "--out", predictor], check=True,
                   capture_output=True)
    spec = stlc.Spec.load(os.path.join(ROOT, "specs", "warm_water.stl"))
    plant = stlc.Plant.load(os.path.join(ROOT, "plants", "reconstructed.toml"))
    return spec, stlc.Predictor.load(predictor), plant, study.Settings.paper()


def scenarios(n):
    t_starts = [240.0, 300.0, 360.0, 420.0, 480.0, 540.0]
    x0 = np.linspace(5.0, 35.0, n)
    return [{"x0": float(x), "params": {"t_start": t_starts[i % 6]}, "disturbance": 10.0}
            for i, x in enumerate(x0)]


def behaviour(df):
    return df.drop(columns=list(study.TIMING_COLUMNS))


def timed(label, n, fn):
    started = time.perf_counter()
    df = fn()
    wall = time.perf_counter() - started
    meta = df.attrs["stlc"]
    print(f"{label:28s} n={n:6d} wall={wall:8.2f} s  {n / wall:7.1f} scenarios/s  "
          f"batches={meta['batches']} batch_size={meta['batch_size']}", flush=True)
    return df


def main():
    sizes = [int(a) for a in sys.argv[1:]] or [1000]
    spec, model, plant, settings = setup()
    os.system("uptime")
    import distributed

    for n in sizes:
        sc = scenarios(n)
        ref = timed("in-process, all cores", n,
                    lambda: study.closed_loops(spec, model, plant, sc, settings))
        # Above 2000 scenarios only the two configurations that use both cores (the run
        # time on a shared machine).
        if n <= 2000:
            one = timed("in-process, 1 thread", n,
                        lambda: study.closed_loops(spec, model, plant, sc, settings, threads=1))
            pd.testing.assert_frame_equal(behaviour(one), behaviour(ref))
        for workers in (1, 2) if n <= 2000 else (2,):
            started = time.perf_counter()
            cluster = distributed.LocalCluster(n_workers=workers, processes=True,
                                               threads_per_worker=1, host="127.0.0.1",
                                               dashboard_address=None)
            client = distributed.Client(cluster)
            print(f"  cluster of {workers} up in {time.perf_counter() - started:.2f} s")
            df = timed(f"dask, {workers} worker(s)", n,
                       lambda: study.closed_loops(spec, model, plant, sc, settings, client))
            pd.testing.assert_frame_equal(behaviour(df), behaviour(ref))
            if workers == 2 and n == sizes[0]:
                # Per-task overhead: empty batches (arguments shipped and unpickled, nothing
                # run), and batches of one scenario against the in-process time per scenario.
                picked = list(range(0, n, max(1, n // 40)))[:40]
                items = study._normalise(plant, [sc[i] for i in picked], None)
                started = time.perf_counter()
                study._run_batch(spec, model, plant, settings, items, 1)
                alone = time.perf_counter() - started
                print(f"  the same {len(items)} scenarios in-process, 1 thread: {alone:.2f} s")
                for label, batches in (("empty", [[] for _ in range(40)]),
                                       ("one scenario", [[it] for it in items])):
                    started = time.perf_counter()
                    futures = [client.submit(study._run_batch, spec, model, plant, settings,
                                             b, 1, pure=False) for b in batches]
                    client.gather(futures)
                    wall = time.perf_counter() - started
                    print(f"  {len(batches)} tasks of {label}: {wall:.2f} s on 2 workers, "
                          f"{2 * wall / len(batches) * 1e3:.1f} ms per task and worker")
            client.close()
            cluster.close()
        per = ref["loop_s"].mean()
        print(f"  mean loop_s (in-process, all cores) {per * 1e3:.1f} ms", flush=True)
    os.system("uptime")


if __name__ == "__main__":
    main()
