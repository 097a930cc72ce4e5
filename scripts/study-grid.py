#!/usr/bin/env python3
"""The paper's Table 2 as a fine grid (docs/studies.md): the warm-water closed loop over N
initial temperatures x0 in [5, 35] degC (every state; N - 1 a multiple of 6, so that the
paper's 5, 10, ..., 35 are grid points) by every admissible t_start (a multiple of the spec's
60 s period: 240, 300, ..., 540 s), w = 10 degC, for both controllers: K-MPC with the
paper's Koopman predictor (`stlc fit`) and L-MPC with the linearized model (`stlc fit
--linearize`: the Jacobian at the equilibrium where y = 40 degC, as `stlc sweep
--compare-linear` builds it). Runs in-process through `stlc.study.closed_loops`, one call
per controller and t_start, and writes per controller

    OUT/grid_kmpc.parquet, OUT/grid_kmpc.csv     (and _lmpc): the study's rows with its hashes

then draws one heat map per controller (x0 by t_start, colour = phi1's robustness on the
plant; a second panel: satisfied or violated, with `stlc sweep`'s 7 x 6 cells marked) as
FIGURES/study_grid_kmpc.png and _lmpc.png, and checks the grid's coarse points against
`stlc sweep specs/warm_water.stl --compare-linear` cell for cell.

    STLC_BIN=target/release/stlc nice -n 19 python scripts/study-grid.py [N] \
        [--out out/study-grid] [--figures docs/figures] [--plot-only]

N defaults to 1669 (1669 x 6 x 2 = 20 028 closed loops). `--plot-only` draws the figures and
runs the check from OUT's files without running the study again. Needs matplotlib for the
figures (they are skipped without it)."""

import argparse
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
T_START = (240.0, 300.0, 360.0, 420.0, 480.0, 540.0)  # s: multiples of the 60 s period
X0_LO, X0_HI = 5.0, 35.0  # degC
COARSE_X0 = (5.0, 10.0, 15.0, 20.0, 25.0, 30.0, 35.0)  # the paper's Table 2 rows
W = 10.0  # degC, the paper's outside temperature
CONTROLLERS = (("kmpc", "K-MPC", []), ("lmpc", "L-MPC", ["--linearize"]))


def x0_grid(n):
    """N values from 5 to 35 degC in even steps; with N - 1 a multiple of 6, the paper's
    values 5, 10, ..., 35 are exactly grid points (5 + 30 i / (N - 1) with i a multiple of
    (N - 1) / 6 is an integer multiple of 5, exact in floating point)."""
    if n < 7 or (n - 1) % 6:
        sys.exit(f"N = {n}: N - 1 must be a positive multiple of 6 (e.g. 1669, 169, 43)")
    return [X0_LO + (X0_HI - X0_LO) * i / (n - 1) for i in range(n)]


def load(stlc_bin, work):
    spec = stlc.Spec.load(os.path.join(ROOT, "specs", "warm_water.stl"))
    plant = stlc.Plant.load(os.path.join(ROOT, "plants", "reconstructed.toml"))
    models = {}
    for key, _, flags in CONTROLLERS:
        path = os.path.join(work, f"{key}.json")
        subprocess.run([stlc_bin, "fit", "--no-validate", *flags, "--out", path], check=True,
                       capture_output=True)
        models[key] = stlc.Predictor.load(path)
    return spec, plant, models, study.Settings.paper()


def uptime():
    with open("/proc/loadavg") as f:
        return " ".join(f.read().split()[:3])


def run(args, stlc_bin):
    spec, plant, models, settings = load(stlc_bin, tempfile.mkdtemp())
    xs = x0_grid(args.n)
    total = len(xs) * len(T_START) * len(CONTROLLERS)
    print(f"{len(xs)} x0 values x {len(T_START)} t_start x {len(CONTROLLERS)} controllers = "
          f"{total} closed loops; load average {uptime()}", flush=True)
    started_all = time.perf_counter()
    for key, name, _ in CONTROLLERS:
        frames, meta = [], None
        started = time.perf_counter()
        for t in T_START:
            scenarios = [{"x0": x, "params": {"t_start": t}, "disturbance": W} for x in xs]
            t0 = time.perf_counter()
            df = study.closed_loops(spec, models[key], plant, scenarios, settings)
            meta = df.attrs["stlc"]
            df.insert(1, "x0", xs)
            frames.append(df)
            print(f"  {name} t_start = {t:.0f} s: {len(df)} loops in "
                  f"{time.perf_counter() - t0:.1f} s; load average {uptime()}", flush=True)
        df = pd.concat(frames, ignore_index=True)
        df["scenario"] = np.arange(len(df))  # the index in the whole grid, t_start-major
        wall = time.perf_counter() - started
        df.attrs["stlc"] = {**meta, "batches": len(T_START), "batch_size": len(xs),
                            "controller": name, "grid": f"{len(xs)} x0 in [5, 35] degC x "
                            f"t_start {', '.join(f'{t:.0f}' for t in T_START)} s, w = 10 degC",
                            "wall_s": round(wall, 1)}
        study.write_parquet(df, os.path.join(args.out, f"grid_{key}.parquet"))
        study.write_csv(df, os.path.join(args.out, f"grid_{key}.csv"))
        print(f"{name}: {len(df)} closed loops in {wall:.1f} s "
              f"({len(df) / wall:.1f} per s); load average {uptime()}", flush=True)
    wall = time.perf_counter() - started_all
    print(f"all: {total} closed loops in {wall:.1f} s; load average {uptime()}", flush=True)


def sweep_tables(stlc_bin, work):
    """`stlc sweep --compare-linear`'s (c) plant_satisfied, by (x0, t_start), per controller."""
    out = os.path.join(work, "sweep")
    subprocess.run([stlc_bin, "sweep", os.path.join(ROOT, "specs", "warm_water.stl"),
                    "--compare-linear", "--quiet", "--out", out], check=True,
                   capture_output=True)
    tables = {}
    for key, suffix in (("kmpc", ""), ("lmpc", "_linear")):
        t = pd.read_csv(os.path.join(out, f"table2{suffix}.csv"))
        tables[key] = {(float(r.x0), float(r.t_start)): int(r.plant_satisfied)
                       for r in t.itertuples()}
    return tables


def check(frames, tables):
    """The grid's rows at the paper's 42 cells against `stlc sweep`'s, cell for cell."""
    ok = True
    for key, name, _ in CONTROLLERS:
        df = frames[key]
        cells = tables[key]
        agree = 0
        for (x0, t), want in sorted(cells.items()):
            row = df[(df["x0"] == x0) & (df["param.t_start"] == t)]
            if len(row) != 1:
                print(f"  {name}: no grid point at x0 = {x0}, t_start = {t}")
                ok = False
                continue
            got = int(bool(row["satisfied"].iloc[0]))
            agree += got == want
            if got != want:
                print(f"  {name}: x0 = {x0}, t_start = {t}: grid {got}, sweep {want}")
        print(f"{name}: the grid's coarse points agree with `stlc sweep` in {agree}/{len(cells)} "
              f"cells (plant_satisfied); the sweep has {sum(cells.values())} satisfied",
              flush=True)
        ok &= agree == len(cells)
    return ok


def boundary(df):
    """Per t_start, the smallest x0 from which every larger x0 satisfies phi1 (None if the
    last x0 violates it), and the number of sign changes of phi1 along x0."""
    out = {}
    for t, g in df.groupby("param.t_start"):
        g = g.sort_values("x0")
        sat = g["phi1.satisfied"].to_numpy()
        x = g["x0"].to_numpy()
        changes = int(np.count_nonzero(sat[1:] != sat[:-1]))
        if not sat[-1]:
            out[t] = (None, changes)
            continue
        last_bad = np.flatnonzero(~sat)
        out[t] = (float(x[last_bad[-1] + 1]) if len(last_bad) else float(x[0]), changes)
    return out


def summarise(frames):
    for key, name, _ in CONTROLLERS:
        df = frames[key]
        rob = df["phi1.robustness"]
        print(f"{name}: phi1 satisfied in {int(df['phi1.satisfied'].sum())}/{len(df)}, all "
              f"requirements in {int(df['satisfied'].sum())}/{len(df)}; phi1 robustness "
              f"{rob.min():+.4f} .. {rob.max():+.4f} (satisfied: {rob[rob >= 0].min():+.5f} .. "
              f"{rob[rob >= 0].max():+.5f})" if (rob >= 0).any() else
              f"{name}: phi1 satisfied in 0/{len(df)}; robustness {rob.min():+.4f} .. "
              f"{rob.max():+.4f}")
        print(f"  terminations {df['termination'].value_counts().to_dict()}; softened steps "
              f"{df['softened_steps'].min()}..{df['softened_steps'].max()} "
              f"(mean {df['softened_steps'].mean():.1f}); energy {df['energy'].min():.2f}.."
              f"{df['energy'].max():.2f} kWh; loop_s mean {df['loop_s'].mean() * 1e3:.0f} ms")
        for t, (x, changes) in sorted(boundary(df).items()):
            print(f"  t_start = {t:.0f} s: phi1 satisfied from x0 = "
                  f"{'-' if x is None else f'{x:.3f}'} degC on; {changes} sign changes along x0")


def figure(df, key, name, cells, path):
    """Two panels over x0 (horizontal) and t_start (vertical): phi1's plant robustness, and
    satisfied (phi1 and phi2) or violated, with `stlc sweep`'s cells marked."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import ListedColormap, SymLogNorm

    xs = np.sort(df["x0"].unique())
    ts = np.array(T_START)
    grid = df.pivot(index="param.t_start", columns="x0", values="phi1.robustness")
    sat = df.pivot(index="param.t_start", columns="x0", values="satisfied").astype(float)
    grid, sat = grid.loc[ts, xs].to_numpy(), sat.loc[ts, xs].to_numpy()
    dx = xs[1] - xs[0]
    x_edges = np.concatenate([xs - dx / 2, [xs[-1] + dx / 2]])
    t_edges = np.concatenate([ts - 30.0, [ts[-1] + 30.0]])
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(8, 6.2), sharex=True)
    # The satisfied loops ride the boundary (robustness of a few mK) while the violated ones
    # miss it by up to degrees: a symmetric log scale shows both, linear within 1 mK.
    lim = max(float(np.nanmax(np.abs(grid))), 1e-3)
    mesh = top.pcolormesh(x_edges, t_edges, grid, cmap="RdBu",
                          norm=SymLogNorm(linthresh=1e-3, vmin=-lim, vmax=lim), shading="flat")
    cb = fig.colorbar(mesh, ax=top)
    cb.set_label("phi1 robustness on the plant [K]")
    for t, (x, _) in boundary(df).items():
        if x is not None:
            top.plot([x - dx / 2] * 2, [t - 30, t + 30], color="k", lw=1.5)
    top.set_ylabel("t_start [s]")
    top.set_yticks(ts)
    top.set_title(f"{name}: {len(xs)} x0 x {len(ts)} t_start, w = 10 degC "
                  f"(black: phi1 satisfied from here on)")
    verdict = bottom.pcolormesh(x_edges, t_edges, sat,
                                cmap=ListedColormap(["#d6604d", "#4393c3"]), vmin=0, vmax=1,
                                shading="flat")
    cb = fig.colorbar(verdict, ax=bottom, ticks=[0.25, 0.75])
    cb.ax.set_yticklabels(["violated", "satisfied"])
    for (x0, t), v in cells.items():
        bottom.plot(x0, t, marker="o", ms=7, mfc="w" if v else "k", mec="k", clip_on=False)
    bottom.set_ylabel("t_start [s]")
    bottom.set_yticks(ts)
    bottom.set_xlabel("x0 [degC] (every state)")
    bottom.set_title("blue: the plant satisfies phi1 and phi2, red: violated; "
                     "circles: stlc sweep (white 1, black 0)", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    print(f"wrote {os.path.relpath(path, ROOT)}")


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("n", nargs="?", type=int, default=1669)
    p.add_argument("--out", default=os.path.join(ROOT, "out", "study-grid"))
    p.add_argument("--figures", default=os.path.join(ROOT, "docs", "figures"))
    p.add_argument("--plot-only", action="store_true")
    args = p.parse_args()
    stlc_bin = os.environ.get("STLC_BIN", os.path.join(ROOT, "target", "release", "stlc"))
    os.makedirs(args.out, exist_ok=True)
    if not args.plot_only:
        run(args, stlc_bin)
    frames = {key: study.read_parquet(os.path.join(args.out, f"grid_{key}.parquet"))
              for key, _, _ in CONTROLLERS}
    summarise(frames)
    started = time.perf_counter()
    tables = sweep_tables(stlc_bin, tempfile.mkdtemp())
    print(f"stlc sweep --compare-linear: {time.perf_counter() - started:.1f} s")
    ok = check(frames, tables)
    try:
        import matplotlib  # noqa: F401
    except ImportError:
        print("matplotlib is not installed: no figures")
    else:
        os.makedirs(args.figures, exist_ok=True)
        for key, name, _ in CONTROLLERS:
            figure(frames[key], key, name, tables[key],
                   os.path.join(args.figures, f"study_grid_{key}.png"))
    sys.exit(0 if ok else 1)


if __name__ == "__main__":
    main()
