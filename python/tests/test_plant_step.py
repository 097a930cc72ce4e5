"""`Plant.step` and `Plant.outputs_of` (issue 29): the library's plant stepped from Python, as
`stlc mpc` steps it between two samples, so that a plant simulated elsewhere (the OPC UA test
server of scripts/serve-plant.py) is `stlc mpc`'s plant and not a re-implementation."""

import csv
import subprocess

import numpy as np
import pytest

import stlc

W = 10.0  # degC, the paper's outside temperature


def test_stepping_the_inputs_of_stlc_mpc_gives_its_states(root, stlc_bin, tmp_path):
    predictor = tmp_path / "predictor.json"
    subprocess.run([stlc_bin, "fit", "--no-validate", "--out", str(predictor)],
                   check=True, capture_output=True)
    out = tmp_path / "run"
    subprocess.run([stlc_bin, "mpc", str(root / "specs" / "warm_water.stl"), "--predictor",
                    str(predictor), "--out", str(out), "--no-plots"],
                   check=False, capture_output=True)
    with open(out / "trace.csv") as f:
        rows = list(csv.DictReader(f))
    plant = stlc.Plant.load("reconstructed")
    states = [f"x:{n}" if f"x:{n}" in rows[0] else n for n in plant.states]
    x = np.array([float(rows[0][c]) for c in states])
    assert len(rows) == 21
    for k, (now, after) in enumerate(zip(rows, rows[1:])):
        u = [float(now["u"])]
        y = plant.outputs_of(x, u)
        assert y[0] == pytest.approx(float(now["y"]), abs=1e-12)
        x = plant.step(x, u, [W], dt=60.0)
        expected = np.array([float(after[c]) for c in states])
        # The same integrator on the same numbers: equal up to the CSV's 17 digits.
        np.testing.assert_allclose(x, expected, rtol=1e-14, atol=1e-12, err_msg=f"sample {k + 1}")


def test_bad_arguments_are_plant_errors():
    plant = stlc.Plant.load("reconstructed")
    x = np.full(6, 15.0)
    for args, kwargs, code in (
        ((x[:5], [1.0], [W]), {"dt": 60.0}, "stlc::plant::state_length"),
        ((x, [1.0, 2.0], [W]), {"dt": 60.0}, "stlc::plant::signal_length"),
        ((x, [1.0], []), {"dt": 60.0}, "stlc::plant::signal_length"),
        ((x, [float("nan")], [W]), {"dt": 60.0}, "stlc::plant::non_finite_input"),
        ((x, [1.0], [W]), {"dt": 0.0}, "stlc::plant::bad_step"),
    ):
        with pytest.raises(stlc.PlantError) as e:
            plant.step(*args, **kwargs)
        assert e.value.code == code, (args, kwargs)
    with pytest.raises(TypeError):
        plant.step(x, [1.0], [W])  # `dt` is required: a plant has no period of its own
