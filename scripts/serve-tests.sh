#!/usr/bin/env bash
# `stlc serve`'s end-to-end tests (`make serve-test`, not part of `make test`: the OPC UA
# client is the `opcua` feature, whose build is heavy, docs/deploy.md): makes the venv
# `.venv-serve/` on first use (asyncua from PyPI), builds `stlc` with `--features opcua`, and
# runs tests/serve/e2e.py against the test plant of scripts/serve-plant.py on loopback.
# Arguments name cases (default: all but the 144-period day, `day144`).
#   scripts/serve-tests.sh [clean20 freeze ... day144]
# STLC_SERVE_VENV overrides the venv's location.
set -euo pipefail
cd "$(dirname "$0")/.."
venv="${STLC_SERVE_VENV:-$PWD/.venv-serve}"
python="${PYTHON:-python3}"
if [ ! -x "$venv/bin/python" ]; then
  "$python" -m venv "$venv"
fi
if ! "$venv/bin/python" -c "import asyncua" 2>/dev/null; then
  "$venv/bin/pip" install --quiet --disable-pip-version-check asyncua
fi
cargo build --release --quiet --features opcua --bin stlc
target="${CARGO_TARGET_DIR:-$PWD/target}"
"$venv/bin/python" tests/serve/e2e.py "$target/release/stlc" "$@"
