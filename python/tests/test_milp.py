"""The MILP of `Spec.compile` as scipy arrays: solved by `scipy.optimize.milp` with every
signal column fixed to a random trace, it is feasible exactly when the monitor says the
trace satisfies the spec (random formulas of scripts/rtamt-crosscheck.py's generator)."""

import random

import numpy as np
import pytest
from scipy.optimize import Bounds, milp

import stlc

from conftest import load_crosscheck

CASES = 200
SEED = 12
# Traces and predicate constants are integers in [-4, 4] and [-3, 3], so a predicate is 0 or
# at least 1 away from it: far beyond the encoding's strict margin (1e-4) and HiGHS' tolerances.
RANGE = 8


def spec_text(formula: str) -> str:
    return (f"period 1 s;\noutput x in [-{RANGE}, {RANGE}];\noutput y in [-{RANGE}, {RANGE}];\n"
            f"// stlc: allow(strict_inequality)\nspec phi = {formula};\n")


def fixed(m: stlc.Milp, trace: dict) -> dict:
    kw = m.to_scipy()
    lb, ub = kw["bounds"].lb.copy(), kw["bounds"].ub.copy()
    for name, cols in m.signal_columns.items():
        for k, col in enumerate(cols):
            if col is not None:
                lb[col] = ub[col] = trace[name][k]
    kw["bounds"] = Bounds(lb, ub)
    return kw


# Random formulas over short traces: truncated windows are part of what is compared, so the
# monitor's warning that they are truncated (stlc::monitor::short_trace) is expected here
# (a filter string splits at colons: `.` matches them).
@pytest.mark.filterwarnings(r"ignore:stlc..monitor..short_trace")
def test_scipy_milp_is_feasible_exactly_when_the_monitor_says_satisfied():
    cc = load_crosscheck()
    rng = random.Random(SEED)
    gen = cc.Gen(rng)
    outcomes = {True: 0, False: 0}
    mismatches = []
    for case in range(CASES):
        _, formula = gen.formula(3)
        n = rng.randint(1, 8)
        trace = {"x": np.array([rng.randint(-4, 4) for _ in range(n)], float),
                 "y": np.array([rng.randint(-4, 4) for _ in range(n)], float)}
        spec = stlc.Spec.parse(spec_text(formula))
        satisfied = spec.monitor(trace)["phi"].satisfied
        m = spec.compile(n - 1, end=n - 1)
        res = milp(**fixed(m, trace))
        assert res.status in (0, 2), (case, res.message)
        feasible = res.status == 0
        outcomes[satisfied] += 1
        if feasible != satisfied:
            mismatches.append((case, formula, trace, satisfied, res.message))
    assert not mismatches, mismatches[:3]
    # Both outcomes occur often enough for the agreement to mean something.
    assert min(outcomes.values()) >= CASES // 10, outcomes


def test_robust_encoding_maximises_to_the_robustness():
    spec = stlc.Spec.parse(spec_text("always[0 s, 2 s] (x >= 1) && eventually[0 s, 3 s] (y <= 0)"))
    trace = {"x": np.array([3.0, 2.0, 4.0, 0.0]), "y": np.array([1.0, 2.0, -1.0, 3.0])}
    m = spec.compile(3, end=3, encoding="robust")
    assert m.maximize and m.rho_column is not None
    res = milp(**fixed(m, trace))
    assert res.status == 0
    robustness = -(res.fun + m.objective_offset)
    assert robustness == pytest.approx(spec.monitor(trace)["phi"].robustness, abs=1e-6)
    assert res.x[m.rho_column] == pytest.approx(1.0, abs=1e-6)


def test_text_forms_and_raw_arrays():
    spec = stlc.Spec.parse(spec_text("always[0 s, 1 s] (x >= 1)"))
    m = spec.compile(2)
    lp = m.to_lp()
    assert "Subject To" in lp and "phi" in lp
    assert "ROWS" in m.to_mps()
    raw = m.to_scipy(sparse=False)
    data, indices, indptr, shape = raw["A"]
    assert shape == (len(m.rows), len(m.columns))
    assert len(indptr) == shape[0] + 1 and len(data) == len(indices) == indptr[-1]
    assert list(raw["integrality"]) == [0] * len(m.columns)
