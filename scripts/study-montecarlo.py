#!/usr/bin/env python3
"""A Monte Carlo over outside-temperature forecasts (docs/studies.md): the paper's closed loop
(x0 = 15 degC, t_start = 420 s) with the plant at w = 10 degC and the controller's forecast
off by an error drawn per sample, N(0, sigma^2) independent or a random walk, DRAWS draws per
sigma; prints per case the share of loops whose plant satisfies phi1, phi1's smallest
robustness, the energy and the softened steps.

    STLC_BIN=target/release/stlc python scripts/study-montecarlo.py [DRAWS]"""

import os
import subprocess
import sys
import tempfile
import time

import numpy as np

import stlc
from stlc import study

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SAMPLES = 31  # the 20 samples of the run and the last horizon


def main():
    draws = int(sys.argv[1]) if len(sys.argv) > 1 else 100
    stlc_bin = os.environ.get("STLC_BIN", os.path.join(ROOT, "target", "release", "stlc"))
    predictor = os.path.join(tempfile.mkdtemp(), "predictor.json")
    subprocess.run([stlc_bin, "fit", "--no-validate", "--out", predictor], check=True,
                   capture_output=True)
    spec = stlc.Spec.load(os.path.join(ROOT, "specs", "warm_water.stl"))
    model = stlc.Predictor.load(predictor)
    plant = stlc.Plant.load(os.path.join(ROOT, "plants", "reconstructed.toml"))
    settings = study.Settings.paper()
    rng = np.random.default_rng(0)
    os.system("uptime")
    print("| forecast error | loops | phi1 satisfied | min phi1 robustness | energy (kWh) | "
          "softened steps (mean) | wall |")
    print("|---|---|---|---|---|---|---|")
    for kind in ("iid", "walk"):
        for sigma in (0.5, 2.0, 5.0):
            e = rng.normal(0.0, sigma, size=(draws, SAMPLES))
            if kind == "walk":
                e = np.cumsum(e, axis=1) / np.sqrt(SAMPLES)
            scenarios = [{"x0": 15.0, "disturbance": 10.0, "forecast_error": row} for row in e]
            started = time.perf_counter()
            df = study.closed_loops(spec, model, plant, scenarios, settings)
            wall = time.perf_counter() - started
            label = (f"N(0, {sigma}^2) per sample" if kind == "iid"
                     else f"random walk, step {sigma}/sqrt({SAMPLES})")
            print(f"| {label} | {len(df)} | {df['phi1.satisfied'].mean():.0%} | "
                  f"{df['phi1.robustness'].min():+.4f} | {df['energy'].min():.2f}-"
                  f"{df['energy'].max():.2f} | {df['softened_steps'].mean():.1f} | "
                  f"{wall:.1f} s |", flush=True)
    os.system("uptime")


if __name__ == "__main__":
    main()
