"""What `Spec.monitor` accepts and what it says when a trace does not fit (issue 26): the
time grid of a `time` column or a DataFrame's time index is checked against the spec's
period; numpy structured arrays, dicts of arrays, row dicts and DataFrames are traces; a
missing column is named with its near miss; a NaN is named by signal and sample."""

import numpy as np
import pytest

import stlc

pd = pytest.importorskip("pandas")

SPEC = "period 5 s;\noutput h1;\nspec p = always[0 s, 10 s] (h1 >= 1);\n"


@pytest.fixture(scope="module")
def spec():
    return stlc.Spec.parse(SPEC, name="tank.stl")


def expect(code, call):
    with pytest.raises(stlc.MonitorError) as info:
        call()
    assert info.value.code == code, str(info.value)
    return str(info.value)


def test_a_log_sampled_every_10_s_is_not_judged_at_5_s(spec):
    df = pd.DataFrame({"time": [0.0, 10.0, 20.0], "h1": [2.0, 2.0, 0.0]})
    message = expect("stlc::monitor::period_mismatch", lambda: spec.monitor(df))
    assert "every 10 s" in message and "5 s" in message
    ok = pd.DataFrame({"time": [0.0, 5.0, 10.0], "h1": [2.0, 2.0, 2.0]})
    assert spec.monitor(ok)["p"].satisfied


def test_time_indexes_are_checked_too(spec):
    h1 = [2.0, 2.0, 0.5]
    ten = pd.DataFrame({"h1": h1}, index=pd.to_timedelta([0, 10, 20], unit="s"))
    expect("stlc::monitor::period_mismatch", lambda: spec.monitor(ten))
    five = pd.DataFrame({"h1": h1}, index=pd.to_timedelta([0, 5, 10], unit="s"))
    assert spec.monitor(five)["p"].robustness == -0.5
    dates = pd.DataFrame({"h1": h1}, index=pd.date_range("2026-01-01", periods=3, freq="10s"))
    expect("stlc::monitor::period_mismatch", lambda: spec.monitor(dates))
    dates5 = pd.DataFrame({"h1": h1}, index=pd.date_range("2026-01-01", periods=3, freq="5s"))
    assert spec.monitor(dates5)["p"].robustness == -0.5
    named = pd.DataFrame({"h1": h1}, index=pd.Index([100.0, 110.0, 120.0], name="time"))
    expect("stlc::monitor::period_mismatch", lambda: spec.monitor(named))
    # A default RangeIndex says nothing about time.
    assert spec.monitor(pd.DataFrame({"h1": h1}))["p"].robustness == -0.5


def test_a_missing_or_unsorted_sample_is_named(spec):
    gap = {"time": [0.0, 5.0, 15.0, 20.0], "h1": [2.0] * 4}
    message = expect("stlc::monitor::non_uniform_time", lambda: spec.monitor(gap))
    assert "sample 2" in message and "expected 10 s" in message
    back = {"time": [0.0, 5.0, 5.0], "h1": [2.0] * 3}
    expect("stlc::monitor::unsorted_time", lambda: spec.monitor(back))
    short = {"time": [0.0, 5.0], "h1": [2.0] * 3}
    expect("stlc::monitor::length_mismatch", lambda: spec.monitor(short))


def test_structured_arrays_dicts_and_rows_are_traces(spec):
    expected = spec.monitor({"h1": np.array([3.0, 1.5, 2.0, 0.0])})["p"]
    assert list(expected.robustness_per_sample) == [0.5, -1.0, -1.0, -1.0]
    rec = np.array([(0.0, 3.0), (5.0, 1.5), (10.0, 2.0), (15.0, 0.0)],
                   dtype=[("time", float), ("h1", float)])
    rows = [{"time": 5.0 * k, "h1": v} for k, v in enumerate([3.0, 1.5, 2.0, 0.0])]
    for trace in [rec, rows, pd.DataFrame(rows), {"h1": [3, 1.5, 2, 0]}]:
        got = spec.monitor(trace)["p"]
        assert list(got.robustness_per_sample) == list(expected.robustness_per_sample)
    rec10 = np.array([(0.0, 3.0), (10.0, 1.5)], dtype=[("time", float), ("h1", float)])
    expect("stlc::monitor::period_mismatch", lambda: spec.monitor(rec10))


def test_a_plain_array_is_not_a_trace(spec):
    message = expect("stlc::monitor::trace_type", lambda: spec.monitor(np.ones((3, 2))))
    assert "numpy.ndarray" in message and "(3, 2)" in message
    expect("stlc::monitor::trace_type", lambda: spec.monitor([1.0, 2.0]))


def test_missing_and_near_miss_columns_are_named(spec):
    message = expect("stlc::monitor::missing_signal",
                     lambda: spec.monitor(pd.DataFrame({"H1": [1.0, 2.0]})))
    assert "no column `h1`" in message and "found `H1`" in message
    assert "requirement `p`" in message
    message = expect("stlc::monitor::missing_signal", lambda: spec.monitor({"h_1": [1.0]}))
    assert "found `h_1`" in message
    message = expect("stlc::monitor::missing_signal", lambda: spec.monitor({"zzz": [1.0]}))
    assert "its columns are `zzz`" in message


def test_nan_is_named_by_signal_and_sample(spec):
    message = expect("stlc::monitor::non_finite_sample",
                     lambda: spec.monitor(pd.DataFrame({"h1": [1.0, 2.0, 3.0, np.nan]})))
    assert "signal `h1` is NaN at sample 3" in message and "#" not in message
    timed = pd.DataFrame({"time": [0.0, 5.0, 10.0], "h1": [1.0, np.inf, 3.0]})
    message = expect("stlc::monitor::non_finite_sample", lambda: spec.monitor(timed))
    assert "sample 1 (time 5 s)" in message


def test_values_that_are_not_numbers_are_a_monitor_error(spec):
    with pytest.raises(stlc.MonitorError) as info:
        spec.monitor({"h1": ["a", "b"]})
    assert info.value.code == "stlc::python::not_numeric"
    assert "`h1`" in str(info.value)
