#!/usr/bin/env bash
# Monitor performance against RTAMT, in one script: RTAMT in-process on 10^6 samples as the
# baseline, the stlc binary as a whole process on the same CSV (offline and --follow), peak
# memory from /usr/bin/time -v, and --follow at 10^6 and 10^7 samples to show that the
# streaming monitor's memory does not grow with the trace. Makes a venv with rtamt on first
# use (development tool; the test suite never needs Python).
#   scripts/bench-monitor.sh [--runs 5] [--sizes 1000000,10000000] [--rtamt-samples 1000000]
set -euo pipefail
cd "$(dirname "$0")/.."
venv="${RTAMT_VENV:-${TMPDIR:-/tmp}/stlc-rtamt-venv}"
if [ ! -x "$venv/bin/python" ]; then
  python3 -m venv "$venv"
  "$venv/bin/pip" install --quiet rtamt
fi
cargo build --release --quiet --bin stlc
target="${CARGO_TARGET_DIR:-target}"
exec "$venv/bin/python" scripts/bench-monitor.py --stlc "$target/release/stlc" "$@"
