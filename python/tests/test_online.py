"""`Spec.online()`, the streaming monitor (issue 26): `update(t, {name: value})` per sample
returns the verdicts decided so far and `finish()` the rest; they equal the offline monitor at
every sample, arrive as soon as the formula's windows allow, and equal RTAMT's online monitor
(`pastify()` + `update`) sample by sample on random formulas and traces."""

import math
import random
import re

import numpy as np
import pytest

import stlc

from conftest import load_crosscheck

CASES = 300


def same(a: float, b: float) -> bool:
    # docs/semantics.md: `<->` of two equal infinities is 0 in stlc, NaN in RTAMT.
    if math.isnan(b):
        return a == 0.0
    if math.isinf(a) or math.isinf(b):
        return a == b
    return abs(a - b) <= 1e-9


def stream(spec, xs, ys, t0=0.0):
    """Every verdict by (requirement, sample): (update at which it came, satisfied, robustness);
    `None` for those `finish` decided."""
    online = spec.online()
    got = {}
    for k, (x, y) in enumerate(zip(xs, ys)):
        for d in online.update(t0 + k * spec.period, {"x": x, "y": y, "unused": 0.0}):
            assert (d.requirement, d.sample) not in got
            got[(d.requirement, d.sample)] = (k, d.satisfied, d.robustness)
    for d in online.finish():
        assert (d.requirement, d.sample) not in got
        got[(d.requirement, d.sample)] = (None, d.satisfied, d.robustness)
    return online, got


# Random formulas over short traces: truncated windows are part of what is compared, so the
# monitor's warning that they are truncated (stlc::monitor::short_trace) is expected here
# (a filter string splits at colons: `.` matches them).
@pytest.mark.filterwarnings(r"ignore:stlc..monitor..short_trace")
def test_online_equals_offline_at_every_sample_and_decides_promptly():
    cc = load_crosscheck()
    rng = random.Random(26)
    gen = cc.Gen(rng)
    checked = 0
    for case in range(CASES):
        _, text = gen.formula(3)
        _, text2 = gen.formula(2)
        spec = stlc.Spec.parse(f"period 1 s;\noutput x;\noutput y;\nspec phi = {text};\n"
                               f"spec psi = {text2};\n")
        n = rng.randint(1, 14)
        xs = [rng.randint(-4, 4) for _ in range(n)]
        ys = [rng.randint(-4, 4) for _ in range(n)]
        online, got = stream(spec, xs, ys, t0=rng.choice([0.0, 10.0, 0.25]))
        offline = spec.monitor({"x": np.array(xs, float), "y": np.array(ys, float)})
        assert online.requirements == list(offline) == ["phi", "psi"]
        for name, verdict in offline.items():
            delay = online.delay(name)
            for i in range(n):
                when, sat, rob = got.pop((name, i))
                assert sat == verdict.satisfied_per_sample[i], (case, name, i)
                assert rob == verdict.robustness_per_sample[i] or (
                    math.isnan(rob) and math.isnan(verdict.robustness_per_sample[i])), \
                    (case, text, name, i)
                # Decided as soon as the windows allow: at sample i + delay, else at finish.
                if delay is not None and i + delay < n:
                    assert when == i + delay, (case, name, i, when, delay)
                else:
                    assert when is None, (case, name, i, when, delay)
                checked += 1
        assert not got
    assert checked > CASES * 4


def rtamt_online(cc, rt_text, xs, ys):
    """RTAMT's online monitor: the pastified formula's value after each update."""
    rtamt = cc.rtamt
    spec = rtamt.StlDiscreteTimeSpecification()
    spec.declare_var("x", "float")
    spec.declare_var("y", "float")
    spec.declare_var("out", "float")
    spec.spec = f"out = {rt_text}"
    spec.parse()
    spec.pastify()
    return [spec.update(k, [("x", float(x)), ("y", float(y))]) for k, (x, y) in
            enumerate(zip(xs, ys))]


# RTAMT's online monitor needs bounded future operators (it pastifies them).
UNBOUNDED_FUTURE = re.compile(r"(always|eventually)\[0 s, end\]|until\[0 s, end\]")


def test_online_equals_rtamts_online_monitor_sample_by_sample():
    """Sample by sample against RTAMT's online monitor, where RTAMT's online monitor agrees
    with RTAMT's own offline one. Where it does not (measured: 34 of these 300 cases, all
    with a binary operator over operands of different horizons, which RTAMT's pastification
    delays unevenly: `(eventually[2,4] p) or q` comes out 8 samples late, for one), stlc's
    online values equal RTAMT's offline ones instead."""
    cc = load_crosscheck()
    rng = random.Random(2026)
    gen = cc.Gen(rng)
    cases = compared = inconsistent = 0
    disagreements = []
    while cases < CASES:
        rt_text, text = gen.formula(3)
        if UNBOUNDED_FUTURE.search(text):
            continue
        cases += 1
        n = rng.randint(2, 14)
        xs = [rng.randint(-4, 4) for _ in range(n)]
        ys = [rng.randint(-4, 4) for _ in range(n)]
        spec = stlc.Spec.parse(f"period 1 s;\noutput x;\noutput y;\nspec phi = {text};\n")
        online, got = stream(spec, xs, ys)
        delay = online.delay("phi")
        assert delay is not None
        theirs = rtamt_online(cc, rt_text, xs, ys)
        offline = cc.rtamt_robustness(rt_text, xs, ys)
        # RTAMT's value at update k is the formula's at sample k - delay; the first `delay`
        # updates are its warm-up, and it never reports the last `delay` samples.
        steps = range(delay, n)
        consistent = all(same(offline[k - delay], theirs[k]) for k in steps)
        inconsistent += not consistent
        reference = theirs if consistent else [None] * delay + offline[:n - delay]
        for k in steps:
            when, _, rob = got[("phi", k - delay)]
            assert when == k
            compared += 1
            if not same(rob, reference[k]):
                disagreements.append((text, xs, ys, k, rob, reference[k], consistent))
    assert not disagreements, disagreements[:3]
    assert compared > CASES * 5
    # The comparison with RTAMT's online monitor itself covers most cases.
    assert inconsistent <= CASES // 6, inconsistent


def test_rtamts_online_monitor_is_late_on_uneven_horizons():
    """The RTAMT behaviour the test above works around, pinned: RTAMT's online monitor
    reports `(eventually[2,4] p) or q` 8 samples late (and +inf before), stlc 4."""
    cc = load_crosscheck()
    xs, ys = [3, -2, 4, -1, 3, -2, 0, 1], [-2, 0, 4, 2, 2, -2, 0, 0]
    theirs = rtamt_online(cc, "(eventually[2,4]((x - y >= 3))) or ((x - y <= 2))", xs, ys)
    spec = stlc.Spec.parse("period 1 s;\noutput x;\noutput y;\n"
                           "spec phi = eventually[2 s, 4 s] (x - y >= 3) || x - y <= 2;\n")
    online, got = stream(spec, xs, ys)
    offline = list(spec.monitor({"x": xs, "y": ys})["phi"].robustness_per_sample)
    assert online.delay("phi") == 4
    assert [got[("phi", k)][2] for k in range(4)] == offline[:4] == [-2.0, 4.0, 2.0, 5.0]
    assert theirs[4:] == [math.inf] * 4


def test_update_checks_time_signals_and_values():
    spec = stlc.Spec.parse("period 5 s;\noutput y;\nspec s = historically[0 s, 5 s] (y >= 1);\n")
    online = spec.online()
    assert online.signals == ["y"] and online.delay("s") == 0
    assert [d.robustness for d in online.update(100.0, {"y": 3.0})] == [2.0]
    with pytest.raises(stlc.MonitorError) as info:
        online.update(107.0, {"y": 3.0})
    assert info.value.code == "stlc::monitor::non_uniform_time"
    assert "sample 1 is at 105 s" in str(info.value)
    with pytest.raises(stlc.MonitorError) as info:
        online.update(100.0, {"y": 3.0})
    assert info.value.code == "stlc::monitor::unsorted_time"
    with pytest.raises(stlc.MonitorError) as info:
        online.update(105.0, {"Y": 3.0})
    assert info.value.code == "stlc::monitor::missing_signal"
    assert "found `Y`" in str(info.value)
    with pytest.raises(stlc.MonitorError) as info:
        online.update(105.0, {"y": float("nan")})
    assert info.value.code == "stlc::monitor::non_finite_sample"
    assert "signal `y` is NaN at sample 1 (time 105 s)" in str(info.value)
    # The refused samples changed nothing.
    assert online.samples == 1
    assert [d.robustness for d in online.update(105.0, {"y": 0.5})] == [-0.5]
    assert online.finish() == []
    # A new trace starts after finish, at any time.
    assert [d.sample for d in online.update(0.0, {"y": 1.0})] == [0]
    with pytest.raises(stlc.MonitorError) as info:
        online.delay("nope")
    assert info.value.code == "stlc::monitor::unknown_requirement"
    assert "OnlineMonitor(" in repr(online)
