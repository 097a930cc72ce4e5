#!/usr/bin/env bash
# Cross-checks `stlc.Mpc`'s rate term against do-mpc's `rterm` on the same linear MPC without
# STL constraints (scripts/dompc-crosscheck.py; development tool, not part of the test suite:
# do-mpc brings casadi, a large download). Makes a venv with do-mpc on first use, and uses the
# venv of scripts/python-tests.sh for stlc (run that first).
#   scripts/dompc-crosscheck.sh [--steps 15] [--rate 20]
set -euo pipefail
cd "$(dirname "$0")/.."
venv="${DOMPC_VENV:-${TMPDIR:-/tmp}/stlc-dompc-venv}"
if [ ! -x "$venv/bin/python" ]; then
  python3 -m venv "$venv"
  "$venv/bin/pip" install --quiet --disable-pip-version-check do-mpc
fi
stlc_venv="${STLC_VENV:-$PWD/.venv}"
if [ ! -x "$stlc_venv/bin/python" ]; then
  echo "no $stlc_venv: run scripts/python-tests.sh first (it builds stlc into it)" >&2
  exit 2
fi
exec "$stlc_venv/bin/python" scripts/dompc-crosscheck.py --dompc-python "$venv/bin/python" "$@"
