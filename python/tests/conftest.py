"""Shared fixtures of the Python package's tests (run by scripts/python-tests.sh)."""

import importlib.util
import os
import pathlib

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]


@pytest.fixture(scope="session")
def root() -> pathlib.Path:
    return ROOT


@pytest.fixture(scope="session")
def stlc_bin() -> str:
    """The `stlc` binary (scripts/python-tests.sh builds it and sets STLC_BIN)."""
    path = os.environ.get("STLC_BIN", str(ROOT / "target" / "release" / "stlc"))
    if not os.path.exists(path):
        pytest.fail(f"no stlc binary at {path}: run `cargo build --release` or set STLC_BIN")
    return path


def load_crosscheck():
    """scripts/rtamt-crosscheck.py as a module: its random formula generator and its RTAMT
    evaluation are reused, not copied."""
    spec = importlib.util.spec_from_file_location(
        "rtamt_crosscheck", ROOT / "scripts" / "rtamt-crosscheck.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module
