"""The warm-water closed loop of the paper driven from Python: `stlc.Mpc.plan` at every
sample, the plant integrated in Python (scipy Radau, python/tests/plant.py), against the
trace CSV that `stlc mpc` writes for the same spec, predictor and settings."""

import csv
import pathlib
import subprocess

import numpy as np
import pytest

import stlc

from plant import Plant

# Stated tolerances of the step-by-step agreement. The two plants integrate the same ODE with
# different methods (Rust: DOP853 at 1e-9; Python: Radau at 1e-11); the controller is the
# same library code, so inputs differ only through the state, and only by solver round-off.
STATE_TOL = 1e-5  # degC (measured: 1.1e-6 after step 6)
INPUT_TOL = 1e-5  # kW (measured: 1.0e-6 at softened step 6, the QP solver tolerance)
OBJECTIVE_RTOL = 1e-6

W = 10.0  # degC, the paper's constant outside temperature (ExperimentConfig default)
X0 = 15.0  # degC in every component


@pytest.fixture(scope="module")
def reference(stlc_bin, root, tmp_path_factory):
    """`stlc fit` (the paper's default predictor) and `stlc mpc` with that predictor."""
    work = tmp_path_factory.mktemp("closed_loop")
    predictor = work / "predictor.json"
    subprocess.run([stlc_bin, "fit", "--no-validate", "--out", str(predictor)],
                   check=True, capture_output=True)
    out = work / "run"
    subprocess.run([stlc_bin, "mpc", str(root / "specs" / "warm_water.stl"), "--predictor",
                    str(predictor), "--out", str(out), "--no-plots"],
                   check=True, capture_output=True)
    with open(out / "trace.csv") as f:
        rows = list(csv.DictReader(f))
    return predictor, rows


def paper_controller(root: pathlib.Path, predictor: pathlib.Path) -> stlc.Mpc:
    """The controller of `stlc mpc` with the paper's settings (configs/paper.toml)."""
    return stlc.Mpc(
        stlc.Spec.load(root / "specs" / "warm_water.stl"),
        stlc.Predictor.load(predictor),
        horizon=10,
        end=1200.0,
        cost={"outputs": {"y": (1.0, 40.0)}, "inputs": {"u": 10.0}, "kind": "exact"},
        input_limits={"u": (0.0, 26.5)},
        policy="soften",
    )


def test_python_loop_equals_stlc_mpc_step_for_step(root, reference):
    predictor, rows = reference
    plant = Plant(root / "plants" / "reconstructed.toml")
    mpc = paper_controller(root, predictor)
    assert mpc.end_sample == 20 and len(rows) == 21
    h = 60.0
    x = np.full(6, X0)
    worst = {"x": 0.0, "u": 0.0}
    statuses = []
    for k, row in enumerate(rows):
        expected_x = np.array([float(row[f"x{i}"]) for i in range(1, 7)])
        worst["x"] = max(worst["x"], float(np.max(np.abs(x - expected_x))))
        assert np.allclose(x, expected_x, rtol=0, atol=STATE_TOL), (k, x, expected_x)
        assert plant.y(x) == pytest.approx(float(row["y"]), abs=STATE_TOL)
        if k == mpc.end_sample:
            break
        d = mpc.plan(k, x, [W])
        statuses.append(d.status)
        assert d.status == row["status"], k
        u = float(d.inputs[0])
        worst["u"] = max(worst["u"], abs(u - float(row["u"])))
        assert u == pytest.approx(float(row["u"]), abs=INPUT_TOL), k
        assert d.objective == pytest.approx(float(row["objective"]), rel=OBJECTIVE_RTOL)
        x = plant.step(x, u, W, h)
    # The run has the paper's softened steps: the comparison covers both statuses.
    assert "softened" in statuses and "optimal" in statuses
    print(f"closed loop: 20 steps, max |dx| = {worst['x']:.2e} degC, "
          f"max |du| = {worst['u']:.2e} kW")


def test_the_python_trace_satisfies_the_spec_as_stlc_mpc_reports(root, reference):
    """The Rust trace, monitored from Python: the verdicts `stlc mpc` printed."""
    _, rows = reference
    spec = stlc.Spec.load(root / "specs" / "warm_water.stl")
    trace = {"y": [float(r["y"]) for r in rows], "u": [float(r["u"]) for r in rows]}
    verdicts = spec.monitor(trace, period=60.0)
    assert verdicts["phi1"].satisfied and verdicts["phi2"].satisfied
