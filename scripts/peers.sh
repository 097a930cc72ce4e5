#!/bin/sh
# The step problems of the real-time cases (issue 25, docs/benchmarks.md) exported by
# `stlc mpc --emit-steps` and solved by DAQP and Gurobi (scripts/peers.py) in a venv of its
# own (.venv-peers: daqp, numpy, scipy, gurobipy with its size-limited licence), times as ratios.
# Extra arguments go to both stlc runs (`--backend daqp`: the steps solved by the vendored
# DAQP, docs/benchmarks.md, "Sixth slice"); PEERS_VENV names another venv.
#
#   scripts/peers.sh target/release/stlc --backend daqp
set -eu
bin=${1:-target/release/stlc}
shift || true
venv=${PEERS_VENV:-.venv-peers}
if [ ! -x "$venv/bin/python" ]; then
  python3 -m venv "$venv"
  "$venv/bin/pip" install --quiet daqp numpy scipy gurobipy
fi
out=$(mktemp -d)
"$bin" mpc specs/two_zones.stl --plant plants/two-zones.toml --model models/two_zones.toml \
  --forecast data/outside_24h.csv --duration "24 h" --horizon 12 --x0 16,17 \
  --track t1=21 --track t2=21 --effort q1=0.01 --effort q2=0.01 --no-plots --emit-steps \
  --out "$out/two_zones" "$@" > /dev/null
"$bin" mpc specs/two_tanks.stl --plant plants/two-tanks.toml --model models/two_tanks.toml \
  --forecast data/two_tanks_inflow.csv --duration "10 min" --x0 10,8 --horizon 18 \
  --track h2=16 --effort q1=0.01 --effort v=1 --no-plots --emit-steps \
  --out "$out/two_tanks" "$@" > /dev/null || : # exit 1: reach_band is violated on the plant
"$venv/bin/python" scripts/peers.py "two-zone day=$out/two_zones/steps.jsonl" \
  "two tanks, horizon 18=$out/two_tanks/steps.jsonl"
rm -rf "$out"
