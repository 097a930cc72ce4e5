#!/usr/bin/env bash
# The Python package's test suite (called by `make test` through `make pytest`): makes the venv
# `.venv/` on first use (maturin, pytest, numpy, scipy, pandas, rtamt, pytest-lsp, and for the
# studies of `stlc.study` dask, distributed, pyarrow and cma, from PyPI),
# builds the package into it with maturin (release profile: it shares target/ and the compiled
# dependencies with the Rust build), builds the `stlc` binary that the parity test compares
# against and the language-server tests start, and runs `pytest python/tests`. Extra
# arguments go to pytest.
#   scripts/python-tests.sh [-k monitor] [-x]
# STLC_VENV overrides the venv's location.
set -euo pipefail
cd "$(dirname "$0")/.."
venv="${STLC_VENV:-$PWD/.venv}"
python="${PYTHON:-python3}"
if [ ! -x "$venv/bin/python" ]; then
  "$python" -m venv "$venv"
fi
if ! "$venv/bin/python" -c "import pytest, numpy, scipy, pandas, rtamt, pytest_lsp, dask, distributed, pyarrow, cma" 2>/dev/null || [ ! -x "$venv/bin/maturin" ]; then
  "$venv/bin/pip" install --quiet --disable-pip-version-check maturin pytest numpy scipy pandas rtamt pytest-lsp \
    dask distributed pyarrow cma
fi
# maturin talks a lot even with --quiet: its output is shown only when the build fails.
log="$(mktemp)"
trap 'rm -f "$log"' EXIT
if ! (cd python && VIRTUAL_ENV="$venv" PATH="$venv/bin:$PATH" PYO3_PYTHON="$venv/bin/python" \
  "$venv/bin/maturin" develop --release) >"$log" 2>&1; then
  cat "$log" >&2
  exit 1
fi
cargo build --release --quiet --bin stlc
target="${CARGO_TARGET_DIR:-$PWD/target}"
# The language-server tests' async fixtures (pytest-lsp) each run in their own event loop.
STLC_BIN="$target/release/stlc" "$venv/bin/python" -m pytest python/tests -q \
  -o asyncio_default_fixture_loop_scope=function "$@"
