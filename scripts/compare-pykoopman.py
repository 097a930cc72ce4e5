#!/usr/bin/env python3
"""stlc's EDMD beside pykoopman's on the same data (issue 23; the table of docs/koopman.md).

    python3 scripts/compare-pykoopman.py [--samples 100000] [--repeats 3] [--json out.json]

Run with any Python 3.11: on first use it makes a venv in .venv-bench/ with pykoopman 1.2.1
from PyPI and the versions of numpy, scipy and scikit-learn it pins, then runs itself there.
(A development tool; the test suite never needs Python.) stlc is driven through its command
line (`stlc fit --data log.csv`), built with `cargo build --release --bin stlc`, and for the
same-process timing of (c) through its Python package, built into the venv with maturin.

pykoopman's `regression/__init__` imports its neural-network regressor, whose module imports
torch and lightning (several GB with the CUDA wheels PyPI serves); that regressor is not used
here, so the venv installs pykoopman without them and a stand-in for that one module is put in
`sys.modules` before the import. The EDMDc regressor and the polynomial, radial-basis and
time-delay observables compared are pykoopman's own, unmodified.

The data: the Van der Pol oscillator of plants/van-der-pol.toml (mu = 1), sampled every
0.5 s under forces held for 1.5 s, uniform in [-2, 2], from initial states uniform in
[-2, 2] x [-3, 3]; integrated here (classical Runge-Kutta, 100 steps a period, vectorised over
episodes) and written as an stlc log (columns time, episode, x1, x2, y, u). Both fits see the
same training episodes (stlc's split: every fifth episode held out) and the same held-out
ones, on which the multi-step error is computed alike for both (the same procedure as
stlc's `fit.validation`, which the script checks against the stlc file).

Parts:
  (a) EDMD with control, the same monomials (degree 3, pykoopman's order): A and B compared.
  (b) Radial basis functions (pykoopman given stlc's centres, in stlc's scaled coordinates, so
      the observables are the same functions) and time delays of the measured position only
      (`--measured y`, output-only): the multi-step prediction error of both.
  (c) Fit time at --samples transitions: stlc's whole command (process start, CSV parse, fit,
      file) and its fit phase alone (`stlc fit --timings`: the data in memory, as pykoopman's
      are), with k-means and, for the radial basis functions, on the centres pykoopman is
      given; against pykoopman's `Koopman.fit` on arrays already in memory. And, for the
      monomials, both in this one process: `stlc.fit` (the Python package, arrays in, the
      predictor out, the runs numbered by `episode=`, the plant loaded once) and
      `Koopman.fit` in turn, each warm, on the same arrays; and `stlc.fit` given the plant
      file's path, which it parses each call.
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
import types
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
VENV = ROOT / ".venv-bench"
# pykoopman 1.2.1 pins these (its metadata: numpy<=1.26, scipy<=1.11.2, scikit-learn 1.1.3,
# pydmd<=0.4.1); the rest are what its observables and regressors import.
REQUIREMENTS = [
    "numpy==1.26.0",
    "scipy==1.11.2",
    "scikit-learn==1.1.3",
    "pydmd==0.4.1",
    "optht~=0.2.0",
    "prettytable==3.9.0",
    "derivative~=0.6.0",
    "matplotlib>=3.6,<3.9",
]
PYKOOPMAN = "pykoopman==1.2.1"

PERIOD_S = 0.5
RK4_STEPS = 100  # per period: local error ~ (5e-3)^5, far below the fits' differences
HOLD = 3  # periods a force is held
HORIZON = 10  # validation depth, stlc's VALIDATION_HORIZON
HOLDOUT = 0.2  # stlc's DEFAULT_HOLDOUT
POLY = ["x1", "x2", "x1^2", "x1*x2", "x2^2", "x1^3", "x1^2*x2", "x1*x2^2", "x2^3"]


def ensure_venv() -> None:
    """Re-executes this script in .venv-bench/, making it first if needed."""
    if Path(sys.prefix).resolve() == VENV.resolve():
        return
    python = VENV / "bin" / "python"
    if not python.exists():
        subprocess.run([sys.executable, "-m", "venv", str(VENV)], check=True)
        pip = [str(python), "-m", "pip", "install", "--quiet", "--disable-pip-version-check"]
        subprocess.run(pip + REQUIREMENTS, check=True)
        subprocess.run(pip + ["--no-deps", PYKOOPMAN], check=True)
    os.execv(str(python), [str(python), __file__, *sys.argv[1:]])


def import_stlc_package():
    """stlc's Python package, built from python/ into this venv (release profile, sharing
    target/ with the Rust build: only what changed is compiled again)."""
    python = Path(sys.executable)
    maturin = python.parent / "maturin"
    if not maturin.exists():
        subprocess.run([str(python), "-m", "pip", "install", "--quiet",
                        "--disable-pip-version-check", "maturin"], check=True)
    env = dict(os.environ, VIRTUAL_ENV=str(VENV), PYO3_PYTHON=str(python),
               PATH=f"{python.parent}{os.pathsep}{os.environ.get('PATH', '')}")
    subprocess.run([str(maturin), "develop", "--release", "--quiet"], cwd=ROOT / "python",
                   env=env, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    # maturin installs the package as a path file, which Python reads at start-up only.
    import importlib
    import site

    for directory in site.getsitepackages():
        site.addsitedir(directory)
    importlib.invalidate_caches()
    import stlc as package

    return package


def import_pykoopman():
    # The neural-network regressor's module (torch, lightning) is not used: a stand-in class
    # keeps pykoopman's `isinstance(regressor, NNDMD)` checks false.
    stub = types.ModuleType("pykoopman.regression._nndmd")

    class NNDMD:  # noqa: D401 - a placeholder type
        pass

    stub.NNDMD = NNDMD
    sys.modules["pykoopman.regression._nndmd"] = stub
    import warnings

    warnings.filterwarnings("ignore")
    import pykoopman as pk

    return pk


# ---------------------------------------------------------------- data


def simulate(episodes: int, length: int, seed: int):
    """States (episodes, length+1, 2) and forces (episodes, length) of the oscillator."""
    import numpy as np

    rng = np.random.default_rng(seed)
    x = np.column_stack([rng.uniform(-2, 2, episodes), rng.uniform(-3, 3, episodes)])
    levels = rng.uniform(-2, 2, (episodes, (length + HOLD - 1) // HOLD))
    u = np.repeat(levels, HOLD, axis=1)[:, :length]

    def f(x, u):
        return np.column_stack([x[:, 1], (1 - x[:, 0] ** 2) * x[:, 1] - x[:, 0] + u])

    xs = np.empty((episodes, length + 1, 2))
    xs[:, 0] = x
    h = PERIOD_S / RK4_STEPS
    for k in range(length):
        uk = u[:, k]
        for _ in range(RK4_STEPS):
            a = f(x, uk)
            b = f(x + h / 2 * a, uk)
            c = f(x + h / 2 * b, uk)
            d = f(x + h * c, uk)
            x = x + h / 6 * (a + 2 * b + 2 * c + d)
        xs[:, k + 1] = x
    return xs, u


def write_log(path: Path, xs, u) -> None:
    """stlc's log format: row k is the state at t_k and the force held over [t_k, t_k+1)."""
    episodes, rows, _ = xs.shape
    with open(path, "w") as out:
        out.write("time,episode,x1,x2,y,u\n")
        for e in range(episodes):
            for k in range(rows):
                uk = u[e, k] if k < rows - 1 else 0.0
                x1, x2 = xs[e, k]
                out.write(f"{k * PERIOD_S!r},{e},{x1!r},{x2!r},{x1!r},{uk!r}\n")


def held_out(index: int) -> bool:
    """stlc's split (koopman::held_out): every fifth episode for a share of 0.2."""
    return int((index + 1) * HOLDOUT) > int(index * HOLDOUT)


# ---------------------------------------------------------------- stlc


def stlc_fit(stlc: Path, log: Path, out: Path, *extra: str) -> float:
    """Runs `stlc fit` on the log; returns the wall time (s)."""
    cmd = [
        str(stlc), "fit", "--plant", str(ROOT / "plants" / "van-der-pol.toml"),
        "--data", str(log), "--period", "0.5 s", "--out", str(out), *extra,
    ]
    start = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
    return time.perf_counter() - start


def stlc_fit_timed(stlc: Path, log: Path, out: Path, *extra: str) -> tuple[float, float]:
    """Runs `stlc fit --timings`; returns the wall time of the command and of its fit phase
    (the regression on the data in memory, after the log is read and before the file is
    written) (s)."""
    cmd = [
        str(stlc), "fit", "--plant", str(ROOT / "plants" / "van-der-pol.toml"),
        "--data", str(log), "--period", "0.5 s", "--out", str(out), "--timings", *extra,
    ]
    start = time.perf_counter()
    run = subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                         text=True)
    wall = time.perf_counter() - start
    fit = float(run.stderr.split(", fit ")[1].split(" s")[0])
    return wall, fit


class StlcModel:
    """An stlc predictor file, lifted here (monomials, radial basis functions, delays)."""

    def __init__(self, path: Path):
        import numpy as np

        d = json.loads(path.read_text())
        self.d = d
        self.a = np.array(d["a"])
        b = d.get("b_u", d.get("b"))
        self.b = np.array(b).reshape(len(self.a), -1)
        self.c = np.array(d["c"])
        self.exps = np.array(d["observables"])
        self.rbf = d.get("rbf")
        self.delays = d.get("delays")
        self.depth = self.delays["depth"] if self.delays else 0

    def lift(self, past_x, past_u):
        """past_x[j], past_u[j]: j periods back (j = 0 is now; past_u[0] unused)."""
        import numpy as np

        x = past_x[0]
        z = [np.prod(x ** e) for e in self.exps]
        if self.rbf:
            s = np.array(self.rbf["scale"])
            for c in self.rbf["centers"]:
                r2 = float(np.sum(((x - np.array(c)) / s) ** 2))
                if self.rbf["kind"] == "thin_plate":
                    z.append(0.5 * r2 * np.log(r2) if r2 > 0 else 0.0)
                else:
                    z.append(np.exp(-r2 / self.rbf["width"] ** 2))
        for j in range(1, self.depth + 1):
            z += [past_x[j][i] for i in self.delays["states"]]
            z += [past_u[j][i] for i in self.delays["inputs"]]
        return np.array(z)

    def predict(self, z, u):
        return self.a @ z + self.b @ u

    def measure(self, z):
        return self.c @ z


class PkModel:
    """A pykoopman fit: its A and B; the lifted states' first coordinates are x (scaled)."""

    def __init__(self, a, b, transform, depth=0, scale=None):
        self.a, self.b, self.transform, self.depth = a, b, transform, depth
        self.scale = scale

    def lift(self, past_x, past_u):
        import numpy as np

        window = np.array(past_x[: self.depth + 1][::-1])  # oldest first, as pykoopman's
        if self.scale is not None:
            window = window / self.scale
        return self.transform(window)[-1]

    def predict(self, z, u):
        return self.a @ z + self.b @ u

    def measure(self, z):
        n = len(self.scale) if self.scale is not None else 1
        x = z[:n]
        return x * self.scale if self.scale is not None else x


def multistep_rms(model, xs, u):
    """stlc's episode validation (`xs`: the measured signals only): from every sample with
    `depth` of past, the predictor run
    open loop with the recorded forces for up to HORIZON periods (not past the episode's
    end); the RMS error of the first measured signal per depth."""
    import numpy as np

    errors = [[] for _ in range(HORIZON)]
    for e in range(xs.shape[0]):
        if not held_out(e):
            continue
        length = u.shape[1]
        for k in range(model.depth, length):
            past_x = [xs[e, k - j] for j in range(model.depth + 1)]
            past_u = [u[e, k - j : k - j + 1] for j in range(model.depth + 1)]
            z = model.lift(past_x, past_u)
            for j in range(min(HORIZON, length - k)):
                z = model.predict(z, u[e, k + j : k + j + 1])
                errors[j].append(model.measure(z)[0] - xs[e, k + j + 1, 0])
    return [float(np.sqrt(np.mean(np.square(v)))) for v in errors]


# ---------------------------------------------------------------- pykoopman


def training(xs, u, measured):
    """Transitions of the training episodes: x (K, n), y (K, n), u (K, 1)."""
    import numpy as np

    keep = [e for e in range(xs.shape[0]) if not held_out(e)]
    x0 = np.concatenate([xs[e, :-1][:, measured] for e in keep])
    x1 = np.concatenate([xs[e, 1:][:, measured] for e in keep])
    uu = np.concatenate([u[e][:, None] for e in keep])
    return x0, x1, uu


def pk_poly(pk, xs, u, degree=3):
    x0, x1, uu = training(xs, u, [0, 1])
    model = pk.Koopman(
        observables=pk.observables.Polynomial(degree=degree, include_bias=False),
        regressor=pk.regression.EDMDc(),
    )
    model.fit(x0, y=x1, u=uu)
    return model


def pk_rbf(pk, xs, u, rbf):
    """pykoopman's RBF observables on the data in stlc's scaled coordinates with stlc's centres:
    `thinplate` r^2 log r and `gauss` exp(-kw^2 r^2) are then stlc's functions."""
    import numpy as np

    scale = np.array(rbf["scale"])
    x0, x1, uu = training(xs, u, [0, 1])
    kind = "thinplate" if rbf["kind"] == "thin_plate" else "gauss"
    obs = pk.observables.RadialBasisFunction(
        rbf_type=kind,
        n_centers=len(rbf["centers"]),
        centers=(np.array(rbf["centers"]) / scale).T,
        kernel_width=1.0 / rbf["width"],
        include_state=True,
    )
    model = pk.Koopman(observables=obs, regressor=pk.regression.EDMDc())
    model.fit(x0 / scale, y=x1 / scale, u=uu)
    return model, scale


def pk_delay(pk, xs, u, depth):
    """pykoopman's TimeDelay over the position, lifted per episode (its transform drops the
    first `depth` samples, as stlc's delayed rows do), then its EDMDc on the lifted pairs."""
    import numpy as np

    td = pk.observables.TimeDelay(delay=1, n_delays=depth)
    td.fit(xs[0, :, :1])
    z0, z1, uu = [], [], []
    for e in range(xs.shape[0]):
        if held_out(e):
            continue
        y = xs[e, :, :1]
        z0.append(td.transform(y[:-1]))
        z1.append(td.transform(y[1:]))
        uu.append(u[e, depth:][:, None])
    reg = pk.regression.EDMDc()
    reg.fit(np.concatenate(z0), y=np.concatenate(z1), u=np.concatenate(uu))
    return PkModel(reg.state_matrix_, reg.control_matrix_, td.transform, depth=depth)


def relative(a, b):
    import numpy as np

    return float(np.linalg.norm(a - b) / np.linalg.norm(b))


def fmt(v):
    return " / ".join(f"{x:.3e}" for x in v)


def main() -> None:
    ensure_venv()
    parser = argparse.ArgumentParser()
    parser.add_argument("--samples", type=int, default=100_000)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()

    import numpy as np

    pk = import_pykoopman()
    subprocess.run(
        ["cargo", "build", "--release", "--quiet", "--bin", "stlc"], cwd=ROOT, check=True
    )
    stlc = Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target")) / "release" / "stlc"
    tmp = Path(tempfile.mkdtemp(prefix="stlc-pykoopman-"))
    results: dict = {}

    # Small data: 100 episodes of 60 periods (80 fitted, 20 held out).
    xs, u = simulate(100, 60, seed=0)
    log = tmp / "vdp.csv"
    write_log(log, xs, u)
    poly = tmp / "poly3.txt"
    poly.write_text("\n".join(POLY) + "\n")

    # (a) polynomial EDMDc.
    stlc_fit(stlc, log, tmp / "poly.json", "--measured", "x1,x2", "--dictionary", str(poly))
    s = StlcModel(tmp / "poly.json")
    p = pk_poly(pk, xs, u)
    names = list(p.observables.get_feature_names(["x1", "x2"]))
    results["a"] = {
        "observables": names,
        "stlc_names": s.d["observable_names"],
        "A_relative": relative(s.a, p.A),
        "B_relative": relative(s.b, p.B),
        "A_max_abs": float(np.max(np.abs(s.a - p.A))),
        "B_max_abs": float(np.max(np.abs(s.b - p.B))),
    }
    print("(a) EDMDc, monomials up to degree 3 (9 observables), 80 x 60 transitions")
    print(f"    observables: stlc {s.d['observable_names']}, pykoopman {names}")
    print(
        f"    |A_stlc - A_pk| / |A_pk| = {results['a']['A_relative']:.2e} (max abs "
        f"{results['a']['A_max_abs']:.2e}); B: {results['a']['B_relative']:.2e} "
        f"(max abs {results['a']['B_max_abs']:.2e})"
    )

    # (b) multi-step prediction error on the held-out episodes.
    rows = []
    own = multistep_rms(s, xs, u)
    reported = s.d["fit"]["validation"]["outputs"][0]["rms"]
    rows.append(("monomials, degree 3", 9, own, multistep_rms(p_model_poly(p), xs, u), reported))
    for spec in ["tps:20", "gauss:20"]:
        out = tmp / f"{spec.replace(':', '')}.json"
        stlc_fit(stlc, log, out, "--measured", "x1,x2", "--dictionary", spec)
        s = StlcModel(out)
        model, scale = pk_rbf(pk, xs, u, s.d["rbf"])
        pkm = PkModel(model.A, model.B, model.observables.transform, scale=scale)
        rows.append((
            f"`{spec}` (states + 20 RBF)", s.a.shape[0], multistep_rms(s, xs, u),
            multistep_rms(pkm, xs, u), s.d["fit"]["validation"]["outputs"][0]["rms"],
        ))
    for depth in [2, 4]:
        spec = f"degree:1+delay:{depth}:y"
        out = tmp / f"delay{depth}.json"
        stlc_fit(stlc, log, out, "--measured", "y", "--dictionary", spec)
        s = StlcModel(out)
        pkm = pk_delay(pk, xs, u, depth)
        rows.append((
            f"`{spec}` (y only)", s.a.shape[0], multistep_rms(s, xs[:, :, :1], u),
            multistep_rms(pkm, xs[:, :, :1], u), s.d["fit"]["validation"]["outputs"][0]["rms"],
        ))
        results[f"delay{depth}_A_relative"] = relative(s.a, pkm.a)
    spec = "degree:1+delay:4"
    out = tmp / "delay4u.json"
    stlc_fit(stlc, log, out, "--measured", "y", "--dictionary", spec)
    s = StlcModel(out)
    rows.append((
        f"`{spec}` (y only, y and u delayed)", s.a.shape[0], multistep_rms(s, xs[:, :, :1], u),
        None,
        s.d["fit"]["validation"]["outputs"][0]["rms"],
    ))
    print("(b) RMS error of the position x1 = y on 20 held-out episodes, depth 1 / 5 / 10")
    results["b"] = []
    for name, n, own, theirs, reported in rows:
        # The script's own multi-step error of the stlc file is stlc's reported validation.
        agree = max(abs(a - b) / b for a, b in zip(own, reported))
        pick = lambda v: [v[0], v[4], v[9]] if v else None  # noqa: E731
        print(
            f"    {name:42} N={n:2}  stlc {fmt(pick(own))}  pykoopman "
            f"{fmt(pick(theirs)) if theirs else '(no input delays)'}  "
            f"(stlc's own validation agrees to {agree:.1e})"
        )
        results["b"].append(
            {"dictionary": name, "observables": n, "stlc": own, "pykoopman": theirs,
             "stlc_reported": reported}
        )

    # (c) fit time at --samples transitions.
    episodes = max(1, args.samples // 100)
    xb, ub = simulate(episodes, 100, seed=1)
    big = tmp / "big.csv"
    write_log(big, xb, ub)
    x0 = xb[:, :-1].reshape(-1, 2)
    x1 = xb[:, 1:].reshape(-1, 2)
    uu = ub.reshape(-1, 1)
    results["c"] = []
    print(f"(c) fit of {x0.shape[0]} transitions, median (and best) of {args.repeats} runs")
    for label, spec in [("monomials, degree 3", str(poly)), ("`tps:48`", "tps:48")]:
        out = tmp / "big.json"
        base = ["--measured", "x1,x2", "--dictionary", spec, "--no-validate"]
        runs = [stlc_fit_timed(stlc, big, out, *base) for _ in range(args.repeats)]
        t_stlc = statistics.median(w for w, _ in runs)
        t_stlc_fit = statistics.median(f for _, f in runs)
        best_stlc_fit = min(f for _, f in runs)
        d = json.loads(out.read_text())
        n = len(d["a"])
        t_stlc_given = None
        if d.get("rbf"):
            # The same fit on the centres k-means placed (pykoopman is given them too).
            centres = tmp / "centres.csv"
            centres.write_text(
                "x1,x2\n" + "".join(f"{c[0]!r},{c[1]!r}\n" for c in d["rbf"]["centers"])
            )
            given_runs = [
                stlc_fit_timed(stlc, big, out, *base, "--centres", str(centres))[1]
                for _ in range(args.repeats)
            ]
            t_stlc_given = statistics.median(given_runs)
            best_stlc_fit = min(given_runs)
            rbf = d["rbf"]
            scale = np.array(rbf["scale"])
            obs = lambda: pk.observables.RadialBasisFunction(  # noqa: E731
                rbf_type="thinplate", n_centers=len(rbf["centers"]),
                centers=(np.array(rbf["centers"]) / scale).T, include_state=True)
            data = (x0 / scale, x1 / scale)
        else:
            obs = lambda: pk.observables.Polynomial(degree=3, include_bias=False)  # noqa: E731
            data = (x0, x1)
        times = []
        for _ in range(args.repeats):
            model = pk.Koopman(observables=obs(), regressor=pk.regression.EDMDc())
            start = time.perf_counter()
            model.fit(data[0], y=data[1], u=uu)
            times.append(time.perf_counter() - start)
        t_pk = statistics.median(times)
        best_pk = min(times)
        # The same fit at this size (stlc's streamed routes; only the paper's takes the SVD).
        a_stlc = np.array(d["a"])
        if d.get("rbf"):  # pykoopman's lifted states are x / scale
            t = np.diag(np.concatenate([1 / scale, np.ones(n - 2)]))
            a_stlc = t @ a_stlc @ np.linalg.inv(t)
        agree = relative(a_stlc, model.A)
        like_for_like = t_stlc_given if t_stlc_given is not None else t_stlc_fit
        given = (
            f", {t_stlc_given:.4f} s on the given centres" if t_stlc_given is not None else ""
        )
        print(
            f"    {label:22} N={n:2}  stlc {t_stlc:.3f} s (whole command), fit "
            f"{t_stlc_fit:.4f} s{given}  pykoopman {t_pk:.4f} s (Koopman.fit)  "
            f"ratio {t_pk / like_for_like:.1f}x; best {best_stlc_fit:.4f} s against "
            f"{best_pk:.4f} s, {best_pk / best_stlc_fit:.1f}x  (A agrees to {agree:.1e})"
        )
        results["c"].append(
            {"dictionary": label, "observables": n, "samples": x0.shape[0],
             "stlc_command_s": t_stlc, "stlc_fit_s": t_stlc_fit,
             "stlc_fit_given_centres_s": t_stlc_given, "pykoopman_s": t_pk,
             "ratio": t_pk / like_for_like, "best_stlc_fit_s": best_stlc_fit,
             "best_pykoopman_s": best_pk, "best_ratio": best_pk / best_stlc_fit,
             "A_relative": agree}
        )
    # The same monomial fit in this process: stlc's Python package and pykoopman in turn,
    # each warm (the first call of each untimed), on the same arrays. stlc's plant (the
    # signals' names and units) is loaded once, as a loop of fits would; the same fit given
    # the plant file's path, parsed each call, is timed too.
    package = import_stlc_package()
    episode = np.repeat(np.arange(episodes), 100)
    plant_file = str(ROOT / "plants" / "van-der-pol.toml")
    plant = package.Plant.load(plant_file)

    def stlc_in_process(plant=plant):
        return package.fit(x0, uu, None, x1, plant=plant, observables=str(poly),
                           period=PERIOD_S, episode=episode)

    def stlc_by_path():
        return stlc_in_process(plant_file)

    def pk_in_process():
        model = pk.Koopman(observables=pk.observables.Polynomial(degree=3, include_bias=False),
                           regressor=pk.regression.EDMDc())
        model.fit(x0, y=x1, u=uu)
        return model

    ours, theirs = stlc_in_process(), pk_in_process()
    stlc_by_path()
    t_ours, t_theirs, t_path = [], [], []
    for _ in range(max(args.repeats, 7)):
        for fit, times in [(stlc_in_process, t_ours), (pk_in_process, t_theirs),
                           (stlc_by_path, t_path), (pk_in_process, None)]:
            start = time.perf_counter()
            fit()
            if times is not None:
                times.append(time.perf_counter() - start)
    best_ours, best_theirs, best_path = min(t_ours), min(t_theirs), min(t_path)
    t_ours, t_theirs = statistics.median(t_ours), statistics.median(t_theirs)
    t_path = statistics.median(t_path)
    agree = relative(np.asarray(ours.model.A), theirs.A)
    print(
        f"    in one process, monomials  stlc.fit {t_ours * 1e3:.2f} ms  Koopman.fit "
        f"{t_theirs * 1e3:.2f} ms  ratio {t_theirs / t_ours:.1f}x  (medians of "
        f"{max(args.repeats, 7)}); best {best_ours * 1e3:.2f} against {best_theirs * 1e3:.2f} "
        f"ms, {best_theirs / best_ours:.1f}x  (A agrees to {agree:.1e})\n"
        f"    the same, the plant file parsed each call  stlc.fit {t_path * 1e3:.2f} ms  ratio "
        f"{t_theirs / t_path:.1f}x; best {best_path * 1e3:.2f} ms, {best_theirs / best_path:.1f}x"
    )
    results["c_in_process"] = {
        "dictionary": "monomials, degree 3", "samples": x0.shape[0], "stlc_fit_s": t_ours,
        "pykoopman_s": t_theirs, "ratio": t_theirs / t_ours, "best_stlc_fit_s": best_ours,
        "best_pykoopman_s": best_theirs, "best_ratio": best_theirs / best_ours,
        "A_relative": agree, "stlc_fit_by_path_s": t_path, "best_stlc_fit_by_path_s": best_path,
    }
    if args.json:
        args.json.write_text(json.dumps(results, indent=1))


def p_model_poly(model):
    """pykoopman's polynomial fit as a predictor: the first two lifted coordinates are x."""
    import numpy as np

    return PkModel(model.A, model.B, model.observables.transform, scale=np.ones(2))


if __name__ == "__main__":
    main()
