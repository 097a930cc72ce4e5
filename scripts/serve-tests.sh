#!/usr/bin/env bash
# `stlc serve`'s end-to-end tests (`make serve-test`, not part of `make test`: the OPC UA
# client is the `opcua` feature, whose build is heavy, docs/deploy.md): makes the venv
# `.venv-serve/` on first use (asyncua, maturin and numpy from PyPI), builds the Python
# package `stlc` into it (the warm-water test plant steps the library's own plant through
# it, `stlc.Plant.step`), builds `stlc` with `--features opcua`, and runs tests/serve/e2e.py
# against the test plant of scripts/serve-plant.py on loopback.
# Arguments name cases (default: all but the 144-period day `day144` and `timing1000`).
#   scripts/serve-tests.sh [clean20 freeze warm_water20 ... day144]
# STLC_SERVE_VENV overrides the venv's location; the binary is
# `${CARGO_TARGET_DIR:-target}/release/stlc`.
set -euo pipefail
cd "$(dirname "$0")/.."
venv="${STLC_SERVE_VENV:-$PWD/.venv-serve}"
python="${PYTHON:-python3}"
if [ ! -x "$venv/bin/python" ]; then
  "$python" -m venv "$venv"
fi
if ! "$venv/bin/python" -c "import asyncua, numpy" 2>/dev/null || [ ! -x "$venv/bin/maturin" ]; then
  "$venv/bin/pip" install --quiet --disable-pip-version-check asyncua maturin numpy
fi
# maturin talks a lot even with --quiet: its output is shown only when the build fails.
log="$(mktemp)"
trap 'rm -f "$log"' EXIT
if ! (cd python && VIRTUAL_ENV="$venv" PATH="$venv/bin:$PATH" PYO3_PYTHON="$venv/bin/python" \
  "$venv/bin/maturin" develop --release) >"$log" 2>&1; then
  cat "$log" >&2
  exit 1
fi
cargo build --release --quiet --features opcua --bin stlc
target="${CARGO_TARGET_DIR:-$PWD/target}"
"$venv/bin/python" tests/serve/e2e.py "$target/release/stlc" "$@"
