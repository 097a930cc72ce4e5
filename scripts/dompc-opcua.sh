#!/usr/bin/env bash
# do-mpc's OPC UA client loop (`do_mpc.opcua.RTBase`) beside `stlc serve` against the same
# two-zone test server (scripts/dompc-opcua.py; development tool, not part of the test suite:
# do-mpc brings casadi, a large download). Makes a venv with do-mpc and asyncua on first use;
# with `--stlc BIN` (a binary built with `--features opcua`) it also runs `stlc serve`.
#   scripts/dompc-opcua.sh [--periods 1000] [--stlc target/release/stlc] [--markdown]
# DOMPC_VENV overrides the venv's location.
set -euo pipefail
cd "$(dirname "$0")/.."
venv="${DOMPC_VENV:-${TMPDIR:-/tmp}/stlc-dompc-venv}"
if [ ! -x "$venv/bin/python" ]; then
  python3 -m venv "$venv"
fi
if ! "$venv/bin/python" -c "import do_mpc, asyncua" 2>/dev/null; then
  "$venv/bin/pip" install --quiet --disable-pip-version-check do-mpc asyncua
fi
exec "$venv/bin/python" scripts/dompc-opcua.py "$@"
