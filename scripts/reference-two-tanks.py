#!/usr/bin/env python3
"""Reference trajectory of plants/two-tanks.toml, computed independently of stlc.

The two-tank equations are written out by hand below (not read from the plant file's
expressions); only the constants' values are read from the file, so that the reference
follows the shipped plant. Integrated with SciPy's `solve_ivp` (Radau IIA, order 5,
rtol 1e-10, atol 1e-12, SciPy's own finite-difference Jacobian), period by period with the
inputs held (zero-order hold), over 600 s in 60 periods of 10 s.

Writes tests/fixtures/plant/two-tanks-reference.csv: `t,q1,v,qd,h1,h2`, one row per sampling
instant; a row's inputs are the ones held from its time on (the last row repeats them).
The Rust test `tests/plant_expr` compares `Plant::simulate_signals` against it.

Writes tests/fixtures/plant/two-tanks-pump-reference.csv the same way for the valve held
fully open (`v = 1`, the single-input variant tests/fixtures/plant/two-tanks-pump.toml), which
the test compares against `stlc simulate --inputs` on the command line.

Usage (from the repository root):
    python3 -m venv /tmp/venv-expr && /tmp/venv-expr/bin/pip install scipy numpy
    /tmp/venv-expr/bin/python scripts/reference-two-tanks.py
"""

import math
import pathlib
import sys
import tomllib

import numpy as np
import scipy
from scipy.integrate import solve_ivp

ROOT = pathlib.Path(__file__).resolve().parent.parent
PLANT = ROOT / "plants" / "two-tanks.toml"
OUT = ROOT / "tests" / "fixtures" / "plant" / "two-tanks-reference.csv"
OUT_PUMP = ROOT / "tests" / "fixtures" / "plant" / "two-tanks-pump-reference.csv"

PERIOD_S = 10.0
PERIODS = 60
H0 = (5.0, 2.0)  # cm
RTOL = 1e-10
ATOL = 1e-12


def constants():
    with open(PLANT, "rb") as f:
        plant = tomllib.load(f)
    c = plant["constants"]
    return {k: float(v["value"] if isinstance(v, dict) else v) for k, v in c.items()}


def schedule():
    """Inputs per period: pump flow q1 (cm^3/s), valve opening v (1), inflow qd (cm^3/s).

    Kept inside the declared ranges and with q1 >= 4 cm^3/s, so that both levels stay
    well above 0 (where Torricelli's law is smooth)."""
    rows = []
    for k in range(PERIODS):
        q1 = round(12.0 + 5.0 * math.sin(0.31 * k) + 1.5 * math.cos(1.7 * k), 4)
        v = round(0.75 + 0.2 * math.sin(0.23 * k + 1.0), 4)
        qd = round(1.0 + 1.0 * math.sin(0.47 * k + 2.0), 4)
        rows.append((q1, v, qd))
    return rows


def main():
    c = constants()
    A1, A2, a1, a2, g = c["A1"], c["A2"], c["a1"], c["a2"], c["g"]

    def f(_t, h, q1, v, qd):
        out1 = a1 * math.sqrt(2.0 * g * max(h[0], 0.0))
        out2 = v * a2 * math.sqrt(2.0 * g * max(h[1], 0.0))
        return [(q1 - out1) / A1, (out1 + qd - out2) / A2]

    for out, rows in [
        (OUT, schedule()),
        (OUT_PUMP, [(q1, 1.0, qd) for q1, _, qd in schedule()]),
    ]:
        h = np.array(H0, dtype=float)
        states = [h.copy()]
        for q1, v, qd in rows:
            sol = solve_ivp(
                f, (0.0, PERIOD_S), h, method="Radau", rtol=RTOL, atol=ATOL, args=(q1, v, qd)
            )
            if not sol.success:
                sys.exit(f"solve_ivp failed: {sol.message}")
            h = sol.y[:, -1].copy()
            states.append(h.copy())
        write(out, rows, states)


def write(path, rows, states):
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w") as out:
        out.write(f"# scripts/reference-two-tanks.py, SciPy {scipy.__version__}, Radau rtol {RTOL} atol {ATOL}\n")
        out.write("t,q1,v,qd,h1,h2\n")
        for k, x in enumerate(states):
            q1, v, qd = rows[min(k, PERIODS - 1)]
            h1, h2 = float(x[0]), float(x[1])
            out.write(f"{k * PERIOD_S!r},{q1!r},{v!r},{qd!r},{h1!r},{h2!r}\n")
    print(f"wrote {path.relative_to(ROOT)}: {len(states)} rows, h at 600 s = {states[-1]}")


if __name__ == "__main__":
    main()
