#!/usr/bin/env bash
# Cross-checks `stlc monitor` against RTAMT on a few hundred random cases (development tool;
# the test suite never needs Python). Makes a venv with rtamt on first use.
#   scripts/rtamt-crosscheck.sh [--cases 300] [--seed 1] [--online]
# (--online also compares `stlc monitor --follow`, the streaming monitor, sample by sample.)
set -euo pipefail
cd "$(dirname "$0")/.."
venv="${RTAMT_VENV:-${TMPDIR:-/tmp}/stlc-rtamt-venv}"
if [ ! -x "$venv/bin/python" ]; then
  python3 -m venv "$venv"
  "$venv/bin/pip" install --quiet rtamt
fi
cargo build --quiet --bin stlc
target="${CARGO_TARGET_DIR:-target}"
exec "$venv/bin/python" scripts/rtamt-crosscheck.py --stlc "$target/debug/stlc" "$@"
