#!/usr/bin/env python3
"""Falsification of the paper's warm-water closed loop (docs/studies.md): the outside
temperature w in [0, 20] degC (constant over the run) and the initial temperature x0 in
[10, 30] degC (every state), minimising phi1's robustness on the plant. `stlc.study.falsify`
(random search, then CMA-ES) beside PSY-TaLiRo (PyPI `psy-taliro`, dual annealing) with the
same budget of closed loops, each closed loop run by stlc; prints the worst robustness found,
the closed loops and the wall time of each.

Run it in a venv with psy-taliro and cma (not the test venv):
    STLC_BIN=target/release/stlc python scripts/study-falsify.py [BUDGET]"""

import os
import subprocess
import sys
import tempfile
import time
from importlib.metadata import version

import cma  # noqa: F401  (imported before the clock starts: it takes seconds)

import stlc
from stlc import study

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SPACE = {"x0": (10.0, 30.0), "w": (0.0, 20.0)}


def main():
    budget = int(sys.argv[1]) if len(sys.argv) > 1 else 100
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

    import staliro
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
