"""A Python-side plant: the polynomial ODE of a plant file (plants/*.toml, docs/plant.md)
`dx/dt = sum(coefficient * prod(var ** power))`, integrated over one held sample with scipy's
`solve_ivp` (Radau, an implicit method for stiff systems: the warm-water pipes are stiff)."""

import pathlib
import tomllib

import numpy as np
from scipy.integrate import solve_ivp

# Tighter than the Rust plant's own integrator (DOP853 at rtol = atol = 1e-9, src/plant): the
# difference between the two integrations is then the Rust integrator's error, ~1e-9 degC.
RTOL = 1e-11
ATOL = 1e-11


class Plant:
    def __init__(self, path: pathlib.Path):
        data = tomllib.loads(path.read_text())
        self.states = [s["name"] for s in data["state"]]
        self.input = data["input"]["name"]
        self.disturbance = data["disturbance"]["name"]
        index = {name: i for i, name in enumerate(self.states)}
        self.output = np.zeros(len(self.states))
        for name, c in data["output"]["coefficients"].items():
            self.output[index[name]] = c
        # Per equation: (row, coefficient, [(variable, power)]) with variables numbered
        # states 0..n-1, input n, disturbance n+1.
        var = dict(index, **{self.input: len(self.states), self.disturbance: len(self.states) + 1})
        self.terms = []
        for eq in data["equation"]:
            row = index[eq["state"]]
            for t in eq["terms"]:
                powers = [(var[v], int(p)) for v, p in t["powers"].items()]
                self.terms.append((row, float(t["coefficient"]), powers))

    def rhs(self, x, u: float, w: float) -> np.ndarray:
        values = list(x) + [u, w]
        dx = np.zeros(len(self.states))
        for row, c, powers in self.terms:
            term = c
            for v, p in powers:
                term *= values[v] ** p
            dx[row] += term
        return dx

    def step(self, x, u: float, w: float, h: float) -> np.ndarray:
        sol = solve_ivp(lambda _t, y: self.rhs(y, u, w), (0.0, h), np.asarray(x, float),
                        method="Radau", rtol=RTOL, atol=ATOL)
        assert sol.success, sol.message
        return sol.y[:, -1]

    def y(self, x) -> float:
        return float(self.output @ np.asarray(x, float))
