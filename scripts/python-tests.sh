#!/usr/bin/env bash
# The Python package's test suite (called by `make test` through `make pytest`): makes the venv
# `.venv/` on first use (maturin, pytest, numpy, scipy, pandas, rtamt, pytest-lsp, and for the
# studies of `stlc.study` dask, distributed, pyarrow and cma, from PyPI),
# builds the package into it with maturin (release profile: it shares target/ and the compiled
# dependencies with the Rust build), builds the `stlc` binary that the parity test compares
# against and the language-server tests start, installs Neovim for the editor test if it is
# missing (apt-get), and runs `pytest python/tests`. Extra arguments go to pytest.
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
# The editor test drives a headless Neovim (python/tests/test_lsp.py): installed here when it is
# missing and apt-get can run, so that a fresh machine runs the test instead of skipping it.
# Without it (no root, no sudo, no package) the test is skipped with its reason.
if ! command -v nvim >/dev/null 2>&1 && command -v apt-get >/dev/null 2>&1; then
  sudo=""
  [ "$(id -u)" -eq 0 ] || sudo="sudo -n"
  export DEBIAN_FRONTEND=noninteractive
  $sudo apt-get install -y -qq --no-install-recommends neovim >/dev/null 2>&1 ||
    { $sudo apt-get update -qq >/dev/null 2>&1 &&
      $sudo apt-get install -y -qq --no-install-recommends neovim >/dev/null 2>&1; } ||
    echo "python-tests: Neovim could not be installed; its editor test will be skipped" >&2
fi
target="${CARGO_TARGET_DIR:-$PWD/target}"
# The language-server tests' async fixtures (pytest-lsp) each run in their own event loop.
STLC_BIN="$target/release/stlc" "$venv/bin/python" -m pytest python/tests -q \
  -o asyncio_default_fixture_loop_scope=function "$@"
