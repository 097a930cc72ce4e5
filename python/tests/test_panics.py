"""No panic reaches Python (issue 26). A Rust panic surfaces as `pyo3_runtime.PanicException`,
a `BaseException` that `except Exception` does not catch, and an allocation failure aborts
the interpreter. So: the binding's source never unwraps or indexes (a scan, beside the clippy
deny list in python/src/lib.rs), and every entry point, fed wrong shapes, lengths, dtypes,
NaN and out-of-range integers, raises a typed `stlc.StlcError` (or Python's `TypeError` for
an argument of the wrong Python type) and nothing else."""

import pathlib
import random
import re

import numpy as np
import pytest

import stlc

SRC = pathlib.Path(__file__).resolve().parents[1] / "src"

# What may panic on user data: unwrap/expect, the panicking macros, and indexing `x[i]`
# (an identifier, `)` or `]` directly followed by `[`, outside attributes and macros).
PANICKY = [
    (re.compile(r"\.unwrap\(\)"), "unwrap()"),
    (re.compile(r"\.expect\("), "expect()"),
    (re.compile(r"\b(panic|unreachable|unimplemented|todo)!"), "panicking macro"),
    (re.compile(r"[A-Za-z0-9_)\]]\["), "indexing"),
]


def code_only(text: str) -> str:
    """`text` without comments and string literals (their contents are not code)."""
    text = re.sub(r'r#"(.*?)"#', '""', text, flags=re.S)
    text = re.sub(r'"(\\.|[^"\\])*"', '""', text, flags=re.S)
    text = re.sub(r"'(\\.|[^'\\])'", "''", text)
    return re.sub(r"//[^\n]*", "", text)


def test_the_binding_source_neither_unwraps_nor_indexes():
    files = sorted(SRC.glob("*.rs"))
    assert len(files) >= 8
    found = []
    for path in files:
        for lineno, line in enumerate(code_only(path.read_text()).splitlines(), 1):
            for pattern, what in PANICKY:
                if pattern.search(line):
                    found.append(f"{path.name}:{lineno}: {what}: {line.strip()}")
    assert not found, "\n".join(found)
    lib = (SRC / "lib.rs").read_text()
    for lint in ["unwrap_used", "expect_used", "panic", "indexing_slicing", "unreachable"]:
        assert f"clippy::{lint}" in lib, lint


def test_the_scan_finds_what_it_looks_for():
    bad = 'fn f(a: &[f64], m: DMatrix<f64>) -> f64 { a[0] + m[(0, 1)] + x.unwrap() }'
    hits = [what for pattern, what in PANICKY if pattern.search(code_only(bad))]
    assert hits == ["unwrap()", "indexing"]
    ok = 'match a.shape() { &[r, c] => vec![0; r], _ => format!("a[{i}]") } // x[0]'
    assert not [w for p, w in PANICKY if p.search(code_only(ok))]


def outcome(call):
    """The exception `call()` raises (None if it returns); fails on anything that is not an
    `Exception`, which is what a Rust panic would be."""
    try:
        call()
    except Exception as e:  # noqa: BLE001 -- the point is what escapes this
        return e
    except BaseException as e:  # a PanicException
        pytest.fail(f"{type(e).__name__} escaped: {e}")
    return None


def assert_typed(call, label):
    e = outcome(call)
    assert e is not None, f"{label}: accepted"
    assert isinstance(e, (stlc.StlcError, TypeError)), f"{label}: {type(e).__name__}: {e}"
    if isinstance(e, stlc.StlcError):
        assert e.code and e.code.startswith("stlc::"), f"{label}: {e.code}"
    return e


# Values no array argument accepts (each position is also tried with wrong lengths below).
BAD_ARRAYS = {
    "nan": np.array([np.nan]),
    "inf": np.array([np.inf, 1.0]),
    "string": "abc",
    "strings": np.array(["a", "b"]),
    "ragged": [[1.0, 2.0], [3.0]],
    "complex": np.array([1 + 2j]),
    "3-d": np.zeros((2, 2, 2)),
    "empty 2-d": np.zeros((0, 0)),
    "object": np.array([None, 1.0], dtype=object),
    "dict": {"a": 1},
}
BAD_COUNTS = {"negative": -1, "huge": 10**30, "float": 2.5, "bool": True, "string": "3",
              "none-like nan": float("nan")}

ROOM = """period 60 s;
input q : kW in [0, 5];
output t : degC in [0, 40];
disturbance t_out : degC;
spec comfort = always[0 s, 5 min] (t >= 20 degC);
spec cap = q <= 4 kW;
"""


def room_model():
    return stlc.LinearModel([[0.9]], [[0.5]], E=[[0.1]], period=60.0,
                            states=[("t", "degC")], inputs=[("q", "kW")],
                            disturbances=[("t_out", "degC")])


@pytest.fixture(scope="module")
def room():
    return stlc.Spec.parse(ROOM, name="room.stl")


def test_monitor_rejects_every_bad_trace(room):
    for label, bad in BAD_ARRAYS.items():
        assert_typed(lambda: room.monitor({"t": bad, "q": [1.0]}), f"monitor t={label}")
    for label, bad in {"ndarray": np.ones((3, 2)), "list": [1.0, 2.0], "none": None,
                       "int": 3, "string": "t,q"}.items():
        assert_typed(lambda: room.monitor(bad), f"monitor {label}")
    assert_typed(lambda: room.monitor({"t": [1.0, 2.0], "q": [1.0]}), "lengths")
    assert_typed(lambda: room.monitor({"t": [], "q": []}), "empty")
    assert_typed(lambda: room.monitor({"t": [1.0], "q": [1.0]}, period=float("nan")), "period")
    assert_typed(lambda: room.monitor({"t": [1.0], "q": [1.0], "time": ["a"]}), "time")
    assert_typed(lambda: room.monitor([{"t": 1.0, "q": 1.0}, {"t": 1.0}]), "rows")


def test_compile_rejects_every_bad_count(room):
    for label, bad in BAD_COUNTS.items():
        assert_typed(lambda: room.compile(bad), f"compile horizon={label}")
        assert_typed(lambda: room.compile(3, end=bad), f"compile end={label}")
    e = assert_typed(lambda: room.compile(10**6), "compile 1e6")
    assert isinstance(e, stlc.CompileError) and e.code == "stlc::compile::too_long"


def test_linear_model_rejects_every_bad_matrix():
    good = dict(A=[[0.9]], B=[[0.5]], period=60.0)
    for key in ["A", "B", "C", "D", "E", "f", "g"]:
        for label, bad in BAD_ARRAYS.items():
            args = dict(good, **{key: bad})
            assert_typed(lambda: stlc.LinearModel(**args), f"LinearModel {key}={label}")
    for label, bad in {"nan": float("nan"), "negative": -1.0, "zero": 0.0,
                       "string": "60"}.items():
        assert_typed(lambda: stlc.LinearModel([[1.0]], [[1.0]], period=bad), f"period={label}")
    # Without `E` a list of disturbance names gives their number (E is zero); with it, the
    # list must match. Every other list must match its matrix.
    for key, extra in [("states", {}), ("inputs", {}), ("outputs", {}),
                       ("disturbances", {"E": [[1.0]]})]:
        for names in [["a", "b"], [], [3], [("a",)]]:
            assert_typed(lambda: stlc.LinearModel([[1.0]], [[1.0]], period=1.0,
                                                  **{key: names}, **extra),
                         f"{key}={names}")
    m = room_model()
    for label, bad in BAD_ARRAYS.items():
        assert_typed(lambda: m.step(bad, [1.0], [1.0]), f"step x={label}")
        assert_typed(lambda: m.step([1.0], bad, [1.0]), f"step u={label}")
        assert_typed(lambda: m.step([1.0], [1.0], bad), f"step w={label}")
    assert_typed(lambda: m.step([1.0, 2.0], [1.0], [1.0]), "step length")


def test_fit_rejects_every_bad_transition_array():
    rng = np.random.default_rng(0)
    k = 40
    good = [rng.uniform(15, 50, (k, 6)), rng.uniform(0, 26, k), np.full(k, 10.0),
            rng.uniform(15, 50, (k, 6))]
    for position in range(4):
        for label, bad in list(BAD_ARRAYS.items()) + [
                ("one row short", good[position][:-1]),
                ("one column short", np.atleast_2d(good[position].T).T[:, :-1]),
                ("one column more", np.column_stack([good[position], good[position]])),
                ("nan row", np.where(np.arange(len(good[position])).reshape(
                    (-1,) + (1,) * (good[position].ndim - 1)) == 3, np.nan, good[position]))]:
            args = list(good)
            args[position] = bad
            assert_typed(lambda: stlc.fit(*args), f"fit arg {position} {label}")
    assert_typed(lambda: stlc.fit(*good, period=0.0), "fit period")
    assert_typed(lambda: stlc.fit(*good, plant="no-such-plant"), "fit plant")
    assert_typed(lambda: stlc.fit(*good, observables="x9^2"), "fit observables")
    predictor = stlc.fit(*good)
    for label, bad in BAD_ARRAYS.items():
        assert_typed(lambda: predictor.lift(bad), f"lift {label}")
    assert_typed(lambda: predictor.lift(np.ones(5)), "lift length")


def test_mpc_rejects_every_bad_argument(room):
    m = room_model()
    for label, bad in BAD_COUNTS.items():
        assert_typed(lambda: stlc.Mpc(room, m, horizon=bad), f"horizon={label}")
        assert_typed(lambda: stlc.Mpc(room, m, relaxation_budget=bad), f"budget={label}")
    for kw in [dict(cost={"outputs": {"t": 16.0}}), dict(cost={"outputs": [1.0]}),
               dict(cost={"inputs": {"q": (1.0, 2.0)}}), dict(cost={"kind": 3}),
               dict(cost={"tolerance": "x"}), dict(cost={"output": {}}), dict(cost=[1.0]),
               dict(cost={"outputs": {"t": (float("nan"), 21.0)}}),
               dict(end=float("nan")), dict(end=-60.0), dict(margin=float("inf")),
               dict(input_limits={"q": (5.0, 0.0)}), dict(input_limits={"nope": (0.0, 1.0)}),
               dict(safe_input=[1.0, 2.0]), dict(safe_input=[float("nan")]),
               dict(deadline=-1.0), dict(time_limit=0.0), dict(mip_gap=float("nan")),
               dict(policy="never"), dict(backend="cplex")]:
        assert_typed(lambda: stlc.Mpc(room, m, **kw), f"Mpc {kw}")
    assert_typed(lambda: stlc.Mpc(room, "model"), "model type")


def test_times_beyond_the_clock_do_not_panic(room):
    # A deadline or solver time limit past what the clock can count (about 5.8e11 years) is
    # one that never comes: the step plans as without it.
    cost = {"outputs": {"t": (1.0, 21.0)}, "inputs": {"q": 0.1}}
    plain = stlc.Mpc(room, room_model(), horizon=5, end=600.0, cost=cost).plan(0, [21.0], [5.0])
    for kw in [dict(deadline=1e300), dict(time_limit=1e300), dict(deadline=2.0**64)]:
        d = stlc.Mpc(room, room_model(), horizon=5, end=600.0, cost=cost, **kw).plan(
            0, [21.0], [5.0])
        assert d.status == plain.status, kw
        assert np.array_equal(d.inputs, plain.inputs), kw


def test_plan_set_applied_and_finish_run_reject_every_bad_measurement(room):
    mpc = stlc.Mpc(room, room_model(), horizon=5, end=600.0,
                   cost={"outputs": {"t": (1.0, 21.0)}, "inputs": {"q": 0.1}})
    for label, bad in BAD_COUNTS.items():
        assert_typed(lambda: mpc.plan(bad, [21.0], [5.0]), f"plan k={label}")
        assert_typed(lambda: mpc.finish_run(bad, [21.0], [5.0]), f"finish_run k={label}")
    for label, bad in BAD_ARRAYS.items():
        assert_typed(lambda: mpc.plan(0, bad, [5.0]), f"plan state={label}")
        assert_typed(lambda: mpc.plan(0, [21.0], bad), f"plan forecast={label}")
        assert_typed(lambda: mpc.set_applied(bad), f"set_applied {label}")
    assert_typed(lambda: mpc.set_applied([1.0]), "set_applied before any plan")
    rng = random.Random(7)
    for _ in range(60):
        state = np.full(rng.randint(0, 3), 21.0)
        shape = [rng.randint(0, 7) for _ in range(rng.randint(1, 2))]
        forecast = np.full(shape, 5.0)
        e = outcome(lambda: mpc.plan(0, state, forecast))
        if e is None:
            mpc.reset()
        else:
            assert isinstance(e, stlc.StlcError), e
    # Nothing was planned by the failures above: the controller still plans from sample 0.
    assert mpc.next_sample == 0
    assert mpc.plan(0, [21.0], [5.0]).status == "optimal"
    assert_typed(lambda: mpc.finish_run(1, [21.0], []), "finish_run forecast")
    assert_typed(lambda: mpc.finish_run(1, [np.nan], [5.0]), "finish_run state")
    assert_typed(lambda: mpc.set_applied([1.0, 2.0]), "set_applied length")


def test_solve_and_check_reject_every_bad_argument(room):
    m = room_model()
    for label, bad in BAD_ARRAYS.items():
        assert_typed(lambda: stlc.solve(room, m, bad, horizon=6), f"solve x0={label}")
        assert_typed(lambda: stlc.solve(room, m, [20.0], horizon=6, disturbances=bad),
                     f"solve disturbances={label}")
    for label, bad in BAD_COUNTS.items():
        assert_typed(lambda: stlc.solve(room, m, [20.0], horizon=bad), f"solve horizon={label}")
    assert_typed(lambda: stlc.solve(room, m, [20.0], horizon=10**6), "solve horizon 1e6")
    assert_typed(lambda: stlc.solve(room, m, [20.0, 1.0], horizon=6), "solve x0 length")
    assert_typed(lambda: stlc.solve(room, m, [20.0], horizon=6, disturbances=[1.0, 2.0]),
                 "solve disturbances length")
    assert_typed(lambda: stlc.Spec.parse("period 1 s;\noutput x;\nspec s = x >= ;"), "parse")
    assert stlc.check("period 1 s;\noutput x;\nspec s = x >= ;")[0].severity == "error"


def test_online_update_rejects_every_bad_sample(room):
    online = room.online()
    for label, bad in list(BAD_ARRAYS.items()) + [("nan", float("nan")), ("none", None)]:
        assert_typed(lambda: online.update(0.0, {"t": bad, "q": 1.0}), f"update t={label}")
    for label, bad in {"string": "0", "nan": float("nan"), "inf": float("inf"), "list": [0.0],
                       "none": None}.items():
        assert_typed(lambda: online.update(bad, {"t": 21.0, "q": 1.0}), f"update time={label}")
    assert_typed(lambda: online.update(0.0, [21.0, 1.0]), "update values list")
    assert_typed(lambda: online.update(0.0, {"T": 21.0, "q": 1.0}), "update missing")
    assert_typed(lambda: online.finish(), "finish empty")
    assert online.samples == 0
