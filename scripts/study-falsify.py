#!/usr/bin/env python3
"""Falsification of the paper's warm-water closed loop (docs/studies.md): the outside
temperature w in [0, 20] degC (constant over the run) and the initial temperature x0 in
[10, 30] degC (every state), minimising phi1's robustness on the plant. `stlc.study.falsify`
(random search, then CMA-ES) beside PSY-TaLiRo (PyPI `psy-taliro`, dual annealing) with the
same budget of closed loops, each closed loop run by stlc; prints the worst robustness found,
the closed loops and the wall time of each.

With matplotlib installed it draws the worst scenario that `stlc.study.falsify` found
(FIGURE, default docs/figures/study_falsify.png): y against phi1's 40 degC line from t_start,
u, and the search's best robustness so far. Without psy-taliro only stlc's search runs.

Run it in a venv with cma (and psy-taliro, matplotlib), not the test venv:
    STLC_BIN=target/release/stlc python scripts/study-falsify.py [BUDGET] [FIGURE]"""

import os
import subprocess
import sys
import tempfile
import time
from importlib.metadata import version

import numpy as np

import cma  # noqa: F401  (imported before the clock starts: it takes seconds)

import stlc
from stlc import study

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SPACE = {"x0": (10.0, 30.0), "w": (0.0, 20.0)}
Y_MIN = 40.0  # degC, phi1's bound
T_START = 420.0  # s, the spec's `param t_start` (not overridden here)


def draw(r, t_start, path):
    """The worst scenario's closed loop from `r.figure_data()`: y with phi1's bound from
    t_start (the part phi1 judges shaded), u, and the best robustness per closed loop."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    data = r.figure_data()
    tr = data["trace"]
    t = tr["t"]
    fig, (top, zoom, mid, bottom) = plt.subplots(4, 1, figsize=(7.5, 9.5))
    judged = t >= t_start
    k = int(np.argmin(np.where(judged, tr["y"], np.inf)))
    for ax in (top, zoom):
        ax.axvspan(t_start, t[-1], color="0.92", zorder=0)
        ax.plot(t, tr["y"], color="C0", marker="." if ax is zoom else None, label="y (plant)")
        ax.plot([t_start, t[-1]], [Y_MIN, Y_MIN], color="k", ls="--",
                label=f"phi1: y >= {Y_MIN:.0f} degC from t_start = {t_start:.0f} s")
        ax.plot(t[k], tr["y"][k], "o", color="C3",
                label=f"min y from t_start: {tr['y'][k]:.4f} degC (t = {t[k]:.0f} s)")
        ax.set_ylabel("y [degC]")
    top.legend(loc="lower right", fontsize=8)
    top.set_title(f"worst scenario: x0 = {r.point['x0']:.2f} degC, w = {r.point['w']:.2f} degC; "
                  f"phi1 robustness {r.robustness:+.4f}", fontsize=10)
    # The same from t_start, to the millikelvin: the miss is invisible at the full scale.
    ys = tr["y"][judged]
    pad = max(float(np.ptp(np.append(ys, Y_MIN))) * 0.15, 1e-4)
    zoom.set_xlim(t_start - 30.0, t[-1] + 30.0)
    zoom.set_ylim(min(float(ys.min()), Y_MIN) - pad, max(float(ys.max()), Y_MIN) + pad)
    zoom.ticklabel_format(axis="y", useOffset=False)
    zoom.set_title("from t_start", fontsize=9)
    # Each input is held over its period; the last row's (at the end) acts after the run.
    mid.stairs(tr["u"][:-1], t, color="C1", baseline=None)
    mid.set_ylabel("u [kW]")
    mid.set_xlabel("t [s]")
    bottom.plot(np.arange(1, len(data["best_so_far"]) + 1), data["best_so_far"], color="C2")
    bottom.axhline(0.0, color="k", lw=0.8)
    bottom.set_xlabel("closed loops (random search, then CMA-ES)")
    bottom.set_ylabel("best phi1 robustness")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    print(f"wrote {os.path.relpath(path, ROOT)}")


def main():
    budget = int(sys.argv[1]) if len(sys.argv) > 1 else 100
    figure = (sys.argv[2] if len(sys.argv) > 2
              else os.path.join(ROOT, "docs", "figures", "study_falsify.png"))
    stlc_bin = os.environ.get("STLC_BIN", os.path.join(ROOT, "target", "release", "stlc"))
    predictor = os.path.join(tempfile.mkdtemp(), "predictor.json")
    subprocess.run([stlc_bin, "fit", "--no-validate", "--out", predictor], check=True,
                   capture_output=True)
    spec = stlc.Spec.load(os.path.join(ROOT, "specs", "warm_water.stl"))
    model = stlc.Predictor.load(predictor)
    plant = stlc.Plant.load(os.path.join(ROOT, "plants", "reconstructed.toml"))
    settings = study.Settings.paper()
    os.system("uptime")

    def scenario(p):
        return {"x0": p["x0"], "disturbance": p["w"]}

    population = 8
    samples = budget - 8 * population if budget > 8 * population else budget // 2
    generations = (budget - samples) // population
    r = study.falsify(spec, model, plant, settings, SPACE, scenario, requirement="phi1",
                      samples=samples, generations=generations, population=population, seed=0)
    print(f"stlc.study.falsify (random {samples} + CMA-ES {generations} x {population}): "
          f"worst phi1 robustness {r.robustness:+.4f} at x0 = {r.point['x0']:.3f} degC, "
          f"w = {r.point['w']:.3f} degC; {r.closed_loops} closed loops, {r.wall_s:.2f} s")
    try:
        import matplotlib  # noqa: F401
    except ImportError:
        print("matplotlib is not installed: no figure")
    else:
        draw(r, spec.params.get("t_start", T_START), figure)

    try:
        import staliro
    except ImportError:
        print("psy-taliro is not installed: PSY-TaLiRo skipped")
        os.system("uptime")
        return
    from staliro.optimizers import DualAnnealing

    loops = [0]

    @staliro.costfunc
    def cost(inputs):
        loops[0] += 1
        p = {"x0": inputs.static["x0"], "w": inputs.static["w"]}
        df = study.closed_loops(spec, model, plant, [scenario(p)], settings, threads=1)
        return float(df["phi1.robustness"].iloc[0])

    options = staliro.TestOptions(runs=1, iterations=budget, static_inputs=SPACE)
    started = time.perf_counter()
    runs = staliro.staliro(cost, DualAnnealing(), options)
    wall = time.perf_counter() - started
    best = min(runs[0].evaluations, key=lambda e: e.cost)
    print(f"PSY-TaLiRo {version('psy-taliro')} (dual annealing, {budget} iterations): "
          f"worst phi1 robustness {best.cost:+.4f} at x0 = {best.inputs.static['x0']:.3f} degC, "
          f"w = {best.inputs.static['w']:.3f} degC; {loops[0]} closed loops, {wall:.2f} s")
    os.system("uptime")


if __name__ == "__main__":
    main()
