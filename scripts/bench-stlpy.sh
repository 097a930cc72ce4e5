#!/usr/bin/env bash
# stlc solve against stlpy's standard encoding solved by HiGHS (highspy) and Gurobi (the
# gurobipy wheel's size-limited licence), in one script; prints the table of
# docs/benchmarks.md. Makes a venv with stlpy, highspy, gurobipy, numpy and scipy on first use
# (development tool; the test suite never needs Python).
#   scripts/bench-stlpy.sh [--only reach_avoid:20,door_puzzle:30] [--time-limit 600] [--json F]
#                          [--dense: also stlc's dense formulation]
#                          [--no-start: also stlc without its start heuristic] [--seed N]
set -euo pipefail
cd "$(dirname "$0")/.."
venv="${STLPY_VENV:-${TMPDIR:-/tmp}/stlc-stlpy-venv}"
if [ ! -x "$venv/bin/python" ]; then
  python3 -m venv "$venv"
  "$venv/bin/pip" install --quiet stlpy highspy gurobipy numpy scipy
fi
cargo build --release --quiet --bin stlc
target="${CARGO_TARGET_DIR:-target}"
exec "$venv/bin/python" scripts/bench-stlpy.py --stlc "$target/release/stlc" "$@"
