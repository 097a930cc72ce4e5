"""stlc: Signal Temporal Logic specifications for Koopman model predictive control.

A thin Python layer over the Rust library `stlc` (see docs/python.md):

- ``stlc.check(path_or_text)`` lists diagnostics; ``stlc.Spec.load(path)`` /
  ``stlc.Spec.parse(text)`` check a spec or raise ``stlc.SpecError``.
- ``spec.monitor(trace)`` evaluates every requirement over a trace (a dict of arrays, a pandas
  DataFrame, a numpy structured array or a list of row dicts; a ``time`` column or time index
  is checked against the spec's period) and returns a ``Verdict`` per requirement.
- ``spec.online()`` monitors sample by sample: ``update(t, {"y": value})`` returns the
  verdicts decided so far, ``finish()`` the rest (RTAMT's online interface).
- ``spec.compile(horizon)`` builds the MILP: ``.to_lp()``, ``.to_mps()``, ``.to_scipy()``.
- ``stlc.LinearModel``, ``stlc.Predictor``, ``stlc.fit`` (EDMD), ``stlc.Mpc`` (``.plan``,
  ``.set_applied``, ``.finish_run``; ``monitor=True`` hosts a streaming monitor:
  ``Decision.verdicts``, ``Mpc.finish_monitor()``).
- ``stlc.solve(spec, model, x0)`` synthesises a trajectory (``stlc solve``): a ``Solution``.
- ``stlc.Plant.load(path_or_preset)`` and ``stlc.study``: closed loops over many scenarios,
  in-process or on a Dask / process-pool executor, falsification (docs/studies.md). Specs,
  models, predictors, plants and ``study.Settings`` pickle.

Every error is a ``stlc.StlcError`` (a ``ValueError``) whose ``code`` is the library's stable
``stlc::`` code and whose message is the rendered report.
"""

import os as _os

from . import _stlc
from ._stlc import (
    CompileError,
    Decided,
    Decision,
    Diagnostic,
    FitError,
    LinearModel,
    Milp,
    ModelError,
    MonitorError,
    Mpc,
    MpcError,
    OnlineMonitor,
    Plant,
    PlantError,
    Predictor,
    Solution,
    Spec,
    SpecError,
    StlcError,
    StudyError,
    Verdict,
    __version__,
)
from ._stlc import _fit as fit
from ._stlc import _solve as solve
from . import study

__all__ = [
    "CompileError",
    "Decided",
    "Decision",
    "Diagnostic",
    "FitError",
    "LinearModel",
    "Milp",
    "ModelError",
    "MonitorError",
    "Mpc",
    "MpcError",
    "OnlineMonitor",
    "Plant",
    "PlantError",
    "Predictor",
    "Solution",
    "Spec",
    "SpecError",
    "StlcError",
    "StudyError",
    "Verdict",
    "__version__",
    "check",
    "fit",
    "solve",
    "study",
]


def _is_path(path_or_text: "str | _os.PathLike[str]") -> bool:
    """A ``PathLike`` is a path; a string is a path when it is one line naming a file."""
    if isinstance(path_or_text, _os.PathLike):
        return True
    return "\n" not in path_or_text and _os.path.isfile(path_or_text)


def check(path_or_text: "str | _os.PathLike[str]", *, name: str = "<text>",
          params: "dict[str, float] | None" = None) -> "list[Diagnostic]":
    """Checks a spec file (a path, or a one-line string naming an existing file) or spec
    text; returns every diagnostic, errors and warnings, sorted by position. A bad spec does
    not raise (``Spec.load`` does); an unreadable file raises ``SpecError``
    (``stlc::io::read_failed``). ``params`` overrides ``param`` values."""
    p = {str(k): float(v) for k, v in params.items()} if params else None
    if _is_path(path_or_text):
        return _stlc._check(path=_os.fspath(path_or_text), params=p)
    return _stlc._check(text=str(path_or_text), name=name, params=p)
