"""The monitor from Python against RTAMT (discrete-time offline) on random formulas and
traces: the generator and the RTAMT evaluation of scripts/rtamt-crosscheck.py, the stlc side
through `Spec.monitor` on numpy arrays."""

import math
import random

import numpy as np
import pytest

import stlc

from conftest import load_crosscheck

CASES = 300
SEED = 15


def same(a: float, b: float) -> bool:
    # The one documented deviation (docs/semantics.md): `<->` of two equal infinities is 0
    # in stlc, NaN in RTAMT.
    if math.isnan(a):
        return b == 0.0
    if math.isinf(a) or math.isinf(b):
        return a == b
    return abs(a - b) <= 1e-9


# Random formulas over short traces: truncated windows are part of what is compared, so the
# monitor's warning that they are truncated (stlc::monitor::short_trace) is expected here
# (a filter string splits at colons: `.` matches them).
@pytest.mark.filterwarnings(r"ignore:stlc..monitor..short_trace")
def test_monitor_agrees_with_rtamt_on_random_formulas():
    cc = load_crosscheck()
    rng = random.Random(SEED)
    gen = cc.Gen(rng)
    disagreements = []
    samples = 0
    for case in range(CASES):
        rt_text, stlc_text = gen.formula(3)
        # RTAMT cannot evaluate a one-sample trace (it needs a sampling interval).
        n = rng.randint(2, 12)
        xs = [rng.randint(-4, 4) for _ in range(n)]
        ys = [rng.randint(-4, 4) for _ in range(n)]
        expected = cc.rtamt_robustness(rt_text, xs, ys)
        spec = stlc.Spec.parse(f"period 1 s;\noutput x;\noutput y;\nspec phi = {stlc_text};\n")
        verdict = spec.monitor({"x": np.array(xs, float), "y": np.array(ys, float)})["phi"]
        got = verdict.robustness_per_sample
        assert isinstance(got, np.ndarray) and got.dtype == np.float64 and got.shape == (n,)
        assert verdict.robustness == got[0]
        samples += n
        if not all(same(a, b) for a, b in zip(expected, got)) or len(expected) != n:
            disagreements.append((case, stlc_text, xs, ys, expected, list(got)))
    assert samples > CASES * 2
    assert not disagreements, disagreements[:3]


def test_verdict_fields_and_satisfaction_per_sample():
    spec = stlc.Spec.parse("period 1 s;\noutput x;\nspec ok = always[0 s, 2 s] (x >= 1);\n"
                           "spec later = eventually[0 s, 1 s] (x <= 0);\n")
    v = spec.monitor({"x": np.array([3.0, 1.5, 2.0, 0.0])})
    assert list(v) == ["ok", "later"]
    assert v["ok"].satisfied and v["ok"].robustness == 0.5
    assert list(v["ok"].robustness_per_sample) == [0.5, -1.0, -1.0, -1.0]
    assert list(v["ok"].satisfied_per_sample) == [True, False, False, False]
    assert not v["later"].satisfied and v["later"].robustness == -1.5
    assert bool(v["ok"]) and not bool(v["later"])


def test_lists_integers_and_pandas_dataframes_are_traces():
    spec = stlc.Spec.parse("period 1 s;\noutput x;\nspec ok = always[0 s, 2 s] (x >= 1);\n")
    assert spec.monitor({"x": [3, 1, 2]})["ok"].robustness == 0.0
    pd = pytest.importorskip("pandas")
    df = pd.DataFrame({"time": [0, 1, 2], "x": [3.0, 1.5, 2.0]})
    assert spec.monitor(df)["ok"].robustness == 0.5
