"""Studies: many simulated closed loops of one controller over scenarios, in-process (rayon
inside the library) or on any ``concurrent.futures``-style executor (a
``dask.distributed.Client``, a ``ProcessPoolExecutor``, Ray's ``RayExecutor``), and
falsification (the scenario that minimises the plant-side robustness). docs/studies.md.

- ``Settings(**kwargs)``: the controller's settings (the keyword arguments of ``stlc.Mpc``)
  as picklable data; ``Settings.paper()`` is the paper's warm-water loop.
- ``closed_loops(spec, model, plant, scenarios, settings, executor=None)``: one closed loop
  per scenario → a pandas DataFrame, one row per scenario (sorted by ``scenario``, its index
  in ``scenarios``), with each requirement's verdict and robustness on the plant, energy,
  softened / fallback / infeasible steps and plan times.
- ``falsify(...)``: random search, then CMA-ES (PyPI ``cma``) or Nelder-Mead (scipy).
- ``write_parquet`` / ``read_parquet``, ``write_csv`` / ``read_csv``: results with the hashes
  of spec, model, plant and settings in their metadata (``df.attrs["stlc"]``).

A scenario is a dict (keys below, all optional but ``disturbance`` on a plant with
disturbances): ``x0`` (a number for every state, or one value per plant state), ``params``
(``param`` overrides of the spec, by name), ``disturbance`` (what the plant feels: a number,
or one value per sample from sample 0, the last one held; a dict by disturbance name for
several), ``forecast_error`` (added to the disturbance for the controller's forecast, same
shapes; default 0: the forecast is exact), ``model`` (the name of another model in
``closed_loops(..., models={NAME: model})`` for the controller, against the same plant: model
error as a scenario; default the study's ``model``).
"""

from __future__ import annotations

import concurrent.futures as _cf
import dataclasses
import hashlib
import json
import math
import numbers
import time
from typing import Any, Callable, Iterable, Sequence

import numpy as np

from . import _stlc

__all__ = [
    "Falsification",
    "Settings",
    "closed_loops",
    "falsify",
    "metadata",
    "read_csv",
    "read_parquet",
    "write_csv",
    "write_parquet",
]

# The keyword arguments of `stlc.Mpc` (docs/python.md).
_MPC_KEYS = (
    "horizon", "cost", "end", "policy", "margin", "margin_growth", "input_limits",
    "rate_limits", "time_limit", "mip_gap", "backend", "monitor", "deadline",
    "relaxation_budget", "safe_input", "warm_start",
)
_SCENARIO_KEYS = ("x0", "params", "disturbance", "forecast_error", "model")
# Scenarios of the probe that sizes an executor's batches.
PROBE = 4
# Columns that measure time, not behaviour: they differ between two runs of one study.
TIMING_COLUMNS = ("plan_s_mean", "plan_s_max", "loop_s")


def _error(code: str, message: str) -> _stlc.StudyError:
    err = _stlc.StudyError(f"{message}\n  help: docs/studies.md describes scenarios and settings")
    err.code = code
    return err


def _plain(value: Any) -> Any:
    """`value` as JSON data: tuples as lists, numpy numbers as floats, dict keys as strings."""
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple, np.ndarray)):
        return [_plain(v) for v in value]
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, numbers.Integral):
        return int(value)
    if isinstance(value, numbers.Real):
        return float(value)
    return value


def _sha256(text: str | bytes) -> str:
    return hashlib.sha256(text.encode() if isinstance(text, str) else text).hexdigest()


class Settings:
    """The controller's settings: the keyword arguments of ``stlc.Mpc`` held as data, so that
    they pickle, compare and hash (``digest``). A study needs ``end`` (seconds)."""

    def __init__(self, **kwargs: Any) -> None:
        unknown = sorted(set(kwargs) - set(_MPC_KEYS))
        if unknown:
            raise _error("stlc::study::unknown_setting",
                         f"unknown setting `{unknown[0]}`; the settings are the keyword "
                         f"arguments of `stlc.Mpc`: {', '.join(_MPC_KEYS)}")
        self._kwargs = _plain(kwargs)

    @classmethod
    def paper(cls) -> "Settings":
        """The paper's warm-water controller (configs/paper.toml): Np = 10, 1200 s,
        J = sum (y - 40)^2 + 10 u^2, u in [0, 26.5] kW, policy soften."""
        return cls(horizon=10, end=1200.0,
                   cost={"outputs": {"y": (1.0, 40.0)}, "inputs": {"u": 10.0}, "kind": "exact"},
                   input_limits={"u": (0.0, 26.5)}, policy="soften")

    def to_dict(self) -> dict:
        """The keyword arguments (JSON data: pairs as lists)."""
        return json.loads(json.dumps(self._kwargs))

    def controller(self, spec: _stlc.Spec, model: Any) -> _stlc.Mpc:
        """``stlc.Mpc(spec, model, **settings)`` (pairs given back as tuples)."""
        kwargs = self.to_dict()
        if isinstance(kwargs.get("input_limits"), dict):
            kwargs["input_limits"] = {k: tuple(v) for k, v in kwargs["input_limits"].items()}
        cost = kwargs.get("cost")
        if isinstance(cost, dict) and isinstance(cost.get("outputs"), dict):
            cost["outputs"] = {k: tuple(v) for k, v in cost["outputs"].items()}
        return _stlc.Mpc(spec, model, **kwargs)

    def digest(self) -> str:
        """SHA-256 of the settings' canonical JSON."""
        return _sha256(json.dumps(self._kwargs, sort_keys=True))

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Settings) and self.digest() == other.digest()

    def __hash__(self) -> int:
        return hash(self.digest())

    def __repr__(self) -> str:
        return "Settings(" + ", ".join(f"{k}={v!r}" for k, v in sorted(self._kwargs.items())) + ")"


def _model_digest(model: Any) -> str:
    if isinstance(model, _stlc.Predictor):
        return _sha256(model.to_json())
    if isinstance(model, _stlc.LinearModel):
        h = hashlib.sha256()
        for m in (model.A, model.B, model.C, model.D, model.E, model.f, model.g):
            a = np.ascontiguousarray(m, dtype="<f8")
            h.update(repr(a.shape).encode())
            h.update(a.tobytes())
        h.update(json.dumps([model.period, model.states, model.inputs, model.outputs,
                             model.disturbances]).encode())
        return h.hexdigest()
    raise _error("stlc::study::model", "`model` must be a stlc.LinearModel or a stlc.Predictor")


def metadata(spec: _stlc.Spec, model: Any, plant: _stlc.Plant, settings: Settings,
             models: dict | None = None) -> dict:
    """What produced a result: the package version, the SHA-256 of the spec (source text and
    overrides), the model (predictor file / matrices), the plant file and the settings, and
    the settings themselves; with ``models`` (the named models scenarios may pick),
    ``models_sha256``: each one's SHA-256 by name, as JSON."""
    extra = ({"models_sha256": json.dumps({str(k): _model_digest(m) for k, m in
                                           sorted(models.items())}, sort_keys=True)}
             if models else {})
    return {
        "stlc_version": _stlc.__version__,
        "spec_name": spec.name,
        "spec_sha256": _sha256(json.dumps([spec.source, spec.params], sort_keys=True)),
        "model_sha256": _model_digest(model),
        "plant_sha256": _sha256(plant.source),
        "settings_sha256": settings.digest(),
        "settings": json.dumps(settings.to_dict(), sort_keys=True),
        **extra,
    }


# ---------------------------------------------------------------------------- scenarios

def _per_sample(name: str, value: Any, index: int) -> list[float]:
    """A number, or one value per sample, as a non-empty list of floats."""
    try:
        arr = np.atleast_1d(np.asarray(value, dtype=float))
    except (TypeError, ValueError):
        arr = np.empty((0, 0))
    if arr.ndim != 1 or arr.size == 0:
        raise _error("stlc::study::scenario",
                     f"scenario {index}: `{name}` must be a number or one value per sample")
    if not np.all(np.isfinite(arr)):
        raise _error("stlc::study::non_finite",
                     f"scenario {index}: `{name}` has a value that is not finite")
    return arr.tolist()


def _by_name(key: str, value: Any, names: Sequence[str], index: int,
             default: float | None) -> list[list[float]]:
    """A disturbance-shaped value (a number or series for one disturbance; a dict by name)."""
    if value is None:
        if default is None and names:
            raise _error("stlc::study::no_disturbance",
                         f"scenario {index} gives no `{key}`, and the plant has the "
                         f"disturbances {', '.join(f'`{n}`' for n in names)}")
        return [[default or 0.0] for _ in names]
    if isinstance(value, dict):
        missing = [n for n in names if n not in value]
        extra = [k for k in value if k not in names]
        if missing or extra:
            raise _error("stlc::study::scenario",
                         f"scenario {index}: `{key}` names {sorted(value)}; the plant's "
                         f"disturbances are {list(names)}")
        return [_per_sample(f"{key}[{n!r}]", value[n], index) for n in names]
    if len(names) != 1:
        raise _error("stlc::study::scenario",
                     f"scenario {index}: the plant has {len(names)} disturbances; give "
                     f"`{key}` as a dict by name")
    return [_per_sample(key, value, index)]


def _normalise(plant: _stlc.Plant, scenarios: Iterable[Any], base: dict | None,
               models: dict | None = None) -> list[tuple]:
    """Each scenario as `(index, params, x0, actual, forecast, model)`: what `_closed_loops`
    takes, plus the sorted `param` overrides and the model name (None: the study's model)
    that pick its controller."""
    states, names = plant.states, plant.disturbances
    out = []
    for i, s in enumerate(scenarios):
        s = {**(base or {}), **(dict(s) if s is not None else {})}
        unknown = sorted(set(s) - set(_SCENARIO_KEYS))
        if unknown:
            raise _error("stlc::study::scenario",
                         f"scenario {i}: unknown key `{unknown[0]}`; a scenario has "
                         f"{', '.join(_SCENARIO_KEYS)}")
        x0 = s.get("x0")
        if x0 is None:
            raise _error("stlc::study::scenario", f"scenario {i} gives no `x0`")
        try:
            x0 = np.asarray(x0, dtype=float)
        except (TypeError, ValueError):
            raise _error("stlc::study::scenario",
                         f"scenario {i}: `x0` is not a number or a list of numbers") from None
        x0 = np.full(len(states), float(x0)) if x0.ndim == 0 else x0.ravel()
        if not np.all(np.isfinite(x0)):
            raise _error("stlc::study::non_finite",
                         f"scenario {i}: `x0` has a value that is not finite")
        if x0.size != len(states):
            raise _error("stlc::study::scenario",
                         f"scenario {i}: `x0` has {x0.size} values; the plant has "
                         f"{len(states)} states ({', '.join(states)})")
        actual = _by_name("disturbance", s.get("disturbance"), names, i, None)
        error = _by_name("forecast_error", s.get("forecast_error"), names, i, 0.0)
        forecast = []
        for a, e in zip(actual, error):
            n = max(len(a), len(e))
            pad = lambda v: v + [v[-1]] * (n - len(v))  # noqa: E731
            forecast.append([x + y for x, y in zip(pad(a), pad(e))])
        params = tuple(sorted((str(k), float(v)) for k, v in (s.get("params") or {}).items()))
        name = s.get("model")
        if name is not None and name not in (models or {}):
            known = ", ".join(f"`{k}`" for k in sorted(models or {})) or "none"
            raise _error("stlc::study::unknown_model",
                         f"scenario {i}: `model` `{name}` is not one of the study's `models` "
                         f"(given: {known})")
        out.append((i, params, x0.tolist(), actual, forecast, name))
    return out


# ---------------------------------------------------------------------------- batches

def _run_batch(spec: _stlc.Spec, model: Any, plant: _stlc.Plant, settings: Settings,
               batch: list[tuple], threads: int | None = None, traces: bool = False,
               models: dict | None = None) -> list:
    """Runs a batch (on a worker or in-process): one controller per distinct set of `param`
    overrides and model name (`models`; None: `model`), then the library's parallel batch of
    closed loops. Module-level, so that an executor pickles it by reference."""
    groups: dict[tuple, list[tuple]] = {}
    for item in batch:
        groups.setdefault((item[1], item[5] if len(item) > 5 else None), []).append(item)
    results = []
    for (params, name), items in groups.items():
        s = spec if not params else _stlc.Spec.parse(
            spec.source, name=spec.name, params={**spec.params, **dict(params)})
        mpc = settings.controller(s, model if name is None else (models or {})[name])
        rows = _stlc._closed_loops(mpc, plant, [(it[0], it[2], it[3], it[4]) for it in items],
                                   threads=threads, traces=traces)
        for item, row in zip(items, rows):
            if isinstance(row, dict) and item[1]:
                row["params"] = dict(item[1])
            if isinstance(row, dict) and name is not None:
                row["model"] = name
            results.append(row)
    return results


def _gather(executor: Any, submit_args: tuple, batches: list[list[tuple]], retries: int,
            progress: Callable[[int, int], None] | None, stats: dict) -> list:
    """Submits every batch, then collects them; a batch whose future fails for any reason
    but a library error (a lost worker, a cancelled future after `client.restart`) is
    submitted again, up to `retries` times. A batch's rows are kept once."""
    def submit(b: int) -> Any:
        return executor.submit(_run_batch, *submit_args[:4], batches[b], *submit_args[4:])

    pending = [(submit(b), b) for b in range(len(batches))]
    attempts = [0] * len(batches)
    done: dict[int, list] = {}
    total = sum(len(b) for b in batches)
    finished = 0
    while pending:
        future, b = pending.pop(0)
        try:
            rows = future.result()
        except _stlc.StlcError:
            raise
        except Exception as e:  # a lost worker, a cancelled or broken future
            attempts[b] += 1
            stats["resubmitted"] += 1
            if attempts[b] > retries:
                raise _error("stlc::study::lost_batch",
                             f"a batch of {len(batches[b])} scenarios failed {attempts[b]} "
                             f"times; last: {type(e).__name__}: {e}") from e
            pending.append((submit(b), b))
            continue
        if b in done:
            continue
        done[b] = rows
        finished += len(batches[b])
        if progress is not None:
            progress(finished, total)
    return [row for b in sorted(done) for row in done[b]]


def _frame(rows: list, on_error: str):
    """The DataFrame of a study's rows, sorted by scenario index."""
    import pandas as pd

    records = []
    for row in rows:
        if not isinstance(row, dict):
            index, code, message = row
            if on_error == "raise":
                raise _error(code or "stlc::study::scenario", f"scenario {index}: {message}")
            records.append({"scenario": index, "error": code or "stlc::study::scenario"})
            continue
        r = {"scenario": row["scenario"], "termination": row["termination"],
             "termination_step": row["termination_step"]}
        for name in row["requirements"]:
            satisfied, robustness = row["verdicts"][name]
            r[f"{name}.satisfied"] = satisfied
            r[f"{name}.robustness"] = robustness
        robs = [row["verdicts"][n][1] for n in row["requirements"]]
        r["satisfied"] = all(row["verdicts"][n][0] for n in row["requirements"])
        r["robustness"] = min(robs) if robs else math.nan
        for key in ("energy", "softened_steps", "fallback_steps", "infeasible_steps",
                    *TIMING_COLUMNS):
            r[key] = row[key]
        for k, v in row.get("params", {}).items():
            r[f"param.{k}"] = v
        if "model" in row:
            r["model"] = row["model"]
        if on_error == "record":
            r["error"] = None
        records.append(r)
    df = pd.DataFrame.from_records(records)
    # The columns in one order whichever scenario comes first (an executor's batches come
    # back grouped): the overridden params and the model name after the measured columns.
    tail = sorted(c for c in df.columns if c.startswith("param.")) + \
        [c for c in ("model", "error") if c in df.columns]
    df = df[[c for c in df.columns if c not in tail] + tail]
    if len(df):
        df = df.sort_values("scenario", kind="stable").reset_index(drop=True)
        df["termination_step"] = df["termination_step"].astype("Int64")
    return df


def closed_loops(spec: _stlc.Spec, model: Any, plant: _stlc.Plant, scenarios: Iterable[Any],
                 settings: Settings, executor: Any = None, batch_seconds: float = 1.0, *,
                 base: dict | None = None, threads: int | None = None, on_error: str = "raise",
                 retries: int = 3, progress: Callable[[int, int], None] | None = None,
                 models: dict | None = None):
    """One simulated closed loop per scenario (from sample 0 to the settings' ``end``) → a
    pandas DataFrame, one row per scenario sorted by ``scenario`` (its position in
    ``scenarios``): ``termination`` and ``termination_step``; per requirement
    ``NAME.satisfied`` and ``NAME.robustness`` on the plant trace (the monitor);
    ``satisfied`` (all) and ``robustness`` (the smallest); ``energy`` (the spec's first input
    in its unit-hours, kWh for kW); ``softened_steps``, ``fallback_steps``,
    ``infeasible_steps``; ``plan_s_mean``, ``plan_s_max`` (the library's ``Mpc::plan``) and
    ``loop_s`` (the loop, plant included), seconds; ``param.NAME`` for overridden params.

    ``models`` names other models (``stlc.LinearModel`` or ``stlc.Predictor``) that a
    scenario's ``model`` key picks for its controller instead of ``model``, against the same
    plant (model error as a scenario); such rows have a ``model`` column with the name
    (missing, NaN, in the others).

    ``executor=None`` runs in this process on ``threads`` threads (None: one per core), the
    GIL released. Otherwise ``executor.submit`` gets batches sized so that a task takes about
    ``batch_seconds`` (measured on a probe of a few scenarios, run here first); a batch whose
    future fails (a worker lost, ``client.restart``) is resubmitted up to ``retries`` times,
    and each scenario's row is kept once. ``on_error="record"`` turns a scenario the library
    rejects into a row with its ``error`` code instead of raising ``StudyError``. ``base`` is
    merged under every scenario. ``progress(done, total)`` is called as batches finish.
    ``df.attrs["stlc"]`` is ``metadata(...)`` plus ``resubmitted`` batches."""
    if on_error not in ("raise", "record"):
        raise _error("stlc::study::bad_option", f"unknown `on_error` `{on_error}`; use "
                     "\"raise\" or \"record\"")
    if not isinstance(settings, Settings):
        raise _error("stlc::study::settings", "`settings` must be a stlc.study.Settings")
    if settings.to_dict().get("end") is None:
        raise _error("stlc::study::open_ended",
                     "a study's settings need an `end` (seconds): each closed loop runs from "
                     "sample 0 to it")
    if models is not None:
        if not isinstance(models, dict):
            raise _error("stlc::study::model", "`models` must be a dict of name to model")
        for name, m in models.items():
            if not isinstance(name, str):
                raise _error("stlc::study::model", "`models` names each model with a string")
            _model_digest(m)  # raises `stlc::study::model` for what is not a model
    items = _normalise(plant, scenarios, base, models)
    meta = metadata(spec, model, plant, settings, models)
    stats = {"resubmitted": 0, "batches": 0, "batch_size": len(items), "probe_s_per_scenario": None}
    if executor is None or not items:
        rows = _run_batch(spec, model, plant, settings, items, threads, models=models)
        stats["batches"] = 1 if items else 0
    else:
        # The probe runs here, one thread, as a worker would: a few scenarios spread over the
        # study (neighbours are often alike), whose rows are results too.
        picked = set(np.linspace(0, len(items) - 1, min(len(items), PROBE)).astype(int).tolist())
        probe = [items[i] for i in sorted(picked)]
        started = time.perf_counter()
        rows = _run_batch(spec, model, plant, settings, probe, 1, models=models)
        per = (time.perf_counter() - started) / len(probe)
        size = max(1, int(batch_seconds / per)) if per > 0 else len(items)
        # Scenarios with the same overrides share a batch where they can: one spec check and
        # one controller per batch and set of overrides.
        rest = sorted((it for i, it in enumerate(items) if i not in picked),
                      key=lambda it: (it[1], it[5] or ""))
        batches = [rest[i:i + size] for i in range(0, len(rest), size)]
        stats.update(batches=len(batches), batch_size=size, probe_s_per_scenario=per)
        rows += _gather(executor, (spec, model, plant, settings, 1, False, models), batches,
                        retries, progress, stats)
    seen = {}
    for row in rows:
        index = row["scenario"] if isinstance(row, dict) else row[0]
        seen.setdefault(index, row)
    missing = len(items) - len(seen)
    if missing:
        raise _error("stlc::study::incomplete", f"{missing} scenarios have no result")
    df = _frame(list(seen.values()), on_error)
    df.attrs["stlc"] = {**meta, **stats}
    return df


# ---------------------------------------------------------------------------- results

def _meta_of(df, meta: dict | None) -> dict:
    meta = meta if meta is not None else df.attrs.get("stlc", {})
    return {str(k): (v if isinstance(v, str) else json.dumps(v)) for k, v in meta.items()}


def write_parquet(df, path, meta: dict | None = None) -> None:
    """Writes ``df`` as Parquet (pyarrow) with ``meta`` (default ``df.attrs["stlc"]``) in the
    file's key-value metadata, each key prefixed ``stlc.``."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    table = pa.Table.from_pandas(df, preserve_index=False)
    extra = {f"stlc.{k}".encode(): v.encode() for k, v in _meta_of(df, meta).items()}
    table = table.replace_schema_metadata({**(table.schema.metadata or {}), **extra})
    pq.write_table(table, path)


def read_parquet(path):
    """A DataFrame written by ``write_parquet``, its metadata in ``df.attrs["stlc"]``."""
    import pyarrow.parquet as pq

    table = pq.read_table(path)
    df = table.to_pandas()
    df.attrs["stlc"] = {k.decode()[5:]: v.decode() for k, v in (table.schema.metadata or {}).items()
                        if k.startswith(b"stlc.")}
    return df


def write_csv(df, path, meta: dict | None = None) -> None:
    """Writes ``df`` as CSV after one ``# stlc.KEY: VALUE`` comment line per metadata entry
    (``read_csv`` reads them back; ``pandas.read_csv(path, comment="#")`` skips them)."""
    with open(path, "w", newline="") as f:
        for k, v in _meta_of(df, meta).items():
            f.write(f"# stlc.{k}: {v}\n")
        df.to_csv(f, index=False)


def read_csv(path):
    """A DataFrame written by ``write_csv``, its metadata in ``df.attrs["stlc"]``."""
    import pandas as pd

    meta = {}
    with open(path) as f:
        for line in f:
            if not line.startswith("# stlc."):
                break
            key, _, value = line[len("# stlc."):].rstrip("\n").partition(": ")
            meta[key] = value
    df = pd.read_csv(path, comment="#")
    df.attrs["stlc"] = meta
    return df


# ---------------------------------------------------------------------------- falsification

@dataclasses.dataclass
class Falsification:
    """The result of ``falsify``: the worst scenario found and how it was found."""

    point: dict
    """The worst point of the search space, by coordinate name."""
    scenario: dict
    """The scenario it maps to."""
    robustness: float
    """Its plant-side robustness (of ``requirement``, or the smallest over requirements)."""
    trace: Any
    """Its closed-loop trace (a DataFrame: ``t``, states, outputs, inputs, disturbances)."""
    evaluations: Any
    """Every point evaluated: coordinates, ``stage`` (``random``, ``cma``, ``nelder-mead``),
    ``robustness``, in order."""
    closed_loops: int
    """Closed loops run (the final trace's included)."""
    wall_s: float
    """Wall time of the whole search, seconds."""

    @property
    def falsified(self) -> bool:
        """True when the worst scenario violates the requirement (robustness < 0)."""
        return self.robustness < 0

    def figure_data(self) -> dict:
        """What a figure of the result shows: the worst trace's columns and the search's
        best-so-far robustness per closed loop."""
        best = np.minimum.accumulate(self.evaluations["robustness"].to_numpy())
        return {"trace": {c: self.trace[c].to_numpy() for c in self.trace.columns
                          if c != "status"},
                "best_so_far": best}

    def figure(self):
        """A matplotlib figure (the worst trace's outputs and inputs over time, and the
        best-so-far robustness), or None when matplotlib is not installed."""
        try:
            import matplotlib.pyplot as plt
        except ImportError:
            return None
        data = self.figure_data()
        fig, (top, mid, bottom) = plt.subplots(3, 1, figsize=(7, 7))
        t = data["trace"]["t"]
        for name in self._outputs:
            top.plot(t, data["trace"][name], label=name)
        top.legend()
        top.set_title(f"worst scenario: robustness {self.robustness:.4g}")
        for name in self._inputs:
            mid.step(t, data["trace"][name], where="post", label=name)
        mid.legend()
        mid.set_xlabel("t [s]")
        bottom.plot(data["best_so_far"])
        bottom.set_xlabel("closed loops")
        bottom.set_ylabel("best robustness")
        fig.tight_layout()
        return fig

    _outputs: tuple = ()
    _inputs: tuple = ()


def falsify(spec: _stlc.Spec, model: Any, plant: _stlc.Plant, settings: Settings,
            space: dict, scenario: Callable[[dict], dict], *, requirement: str | None = None,
            executor: Any = None, samples: int = 32, method: str = "cma",
            generations: int = 8, population: int = 8, seed: int = 0,
            batch_seconds: float = 1.0) -> Falsification:
    """Searches ``space`` (coordinate name → ``(lo, hi)``) for the scenario that minimises
    the plant-side robustness of ``requirement`` (default: the smallest over requirements):
    ``samples`` uniform random points, then ``method`` from the best of them: ``"cma"``
    (CMA-ES, PyPI ``cma``: ``generations`` populations of ``population`` points, each
    population one ``closed_loops`` call through ``executor``) or ``"nelder-mead"`` (scipy,
    at most ``generations * population`` closed loops, one at a time in-process). The
    coordinates are scaled to [0, 1] for the search. ``scenario(point)`` maps a point
    (a dict by coordinate name) to a scenario; it runs here, never on a worker."""
    import pandas as pd

    if method not in ("cma", "nelder-mead"):
        raise _error("stlc::study::bad_option",
                     f"unknown method `{method}`; use \"cma\" or \"nelder-mead\"")
    names = list(space)
    lo = np.array([float(space[n][0]) for n in names])
    hi = np.array([float(space[n][1]) for n in names])
    if not names or np.any(~(hi > lo)):
        raise _error("stlc::study::space", "`space` maps each coordinate to `(lo, hi)`, lo < hi")
    column = f"{requirement}.robustness" if requirement else "robustness"
    started = time.perf_counter()
    history: list[dict] = []

    def point(u: np.ndarray) -> dict:
        return dict(zip(names, (lo + np.clip(u, 0.0, 1.0) * (hi - lo)).tolist()))

    def evaluate(us: list[np.ndarray], stage: str, ex: Any) -> list[float]:
        points = [point(u) for u in us]
        df = closed_loops(spec, model, plant, [scenario(p) for p in points], settings, ex,
                          batch_seconds)
        if column not in df:
            raise _error("stlc::study::unknown_requirement",
                         f"`requirement` `{requirement}` is not a requirement of the spec")
        values = df[column].tolist()
        for p, v in zip(points, values):
            history.append({**p, "stage": stage, "robustness": v})
        return values

    rng = np.random.default_rng(seed)
    us = [rng.random(len(names)) for _ in range(samples)]
    values = evaluate(us, "random", executor)
    best = us[int(np.argmin(values))]
    if method == "cma":
        import warnings

        with warnings.catch_warnings():
            # cma warns that it cannot plot without matplotlib; the search needs no plots.
            warnings.simplefilter("ignore", UserWarning)
            import cma

        es = cma.CMAEvolutionStrategy(best.tolist(), 0.2, {
            "bounds": [0.0, 1.0], "popsize": population, "seed": seed + 1,
            "maxiter": generations, "verbose": -9})
        while not es.stop():
            xs = es.ask()
            es.tell(xs, evaluate([np.asarray(x) for x in xs], "cma", executor))
    else:
        from scipy.optimize import minimize

        minimize(lambda u: evaluate([np.asarray(u)], "nelder-mead", None)[0], best,
                 method="Nelder-Mead", bounds=[(0.0, 1.0)] * len(names),
                 options={"maxfev": generations * population, "xatol": 1e-3, "fatol": 1e-6})
    evaluations = pd.DataFrame.from_records(history)
    worst = int(evaluations["robustness"].idxmin())
    worst_point = {n: float(evaluations.at[worst, n]) for n in names}
    worst_scenario = scenario(worst_point)
    items = _normalise(plant, [worst_scenario], None)
    row = _run_batch(spec, model, plant, settings, items, 1, traces=True)[0]
    if not isinstance(row, dict):
        raise _error(row[1] or "stlc::study::scenario", row[2])
    trace = pd.DataFrame(row["trace"])
    robustness = (row["verdicts"][requirement][1] if requirement
                  else min(v[1] for v in row["verdicts"].values()))
    result = Falsification(point=worst_point, scenario=worst_scenario, robustness=robustness,
                           trace=trace, evaluations=evaluations,
                           closed_loops=len(history) + 1,
                           wall_s=time.perf_counter() - started)
    result._outputs = tuple(n for n in plant.outputs if n in trace)
    result._inputs = tuple(n for n in plant.inputs if n in trace)
    return result
