#!/bin/sh
# The step problems of the real-time cases (issue 25, docs/benchmarks.md) exported by
# `stlc mpc --emit-steps` and solved by DAQP and Gurobi (scripts/peers.py) in a venv of its
# own (.venv-peers: daqp, numpy, scipy, gurobipy with its size-limited licence), times as ratios.
# Extra arguments go to every stlc run (`--backend daqp`: the steps solved by the vendored
# DAQP, docs/benchmarks.md, "Sixth slice"); PEERS_VENV names another venv, PEERS_REPEATS the
# runs of each loop and solves of each step by each peer (default 5; the best counts).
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
zones_loop() {
  "$bin" mpc specs/two_zones.stl --plant plants/two-zones.toml --model models/two_zones.toml \
    --forecast data/outside_24h.csv --duration "24 h" --horizon 12 --x0 16,17 \
    --track t1=21 --track t2=21 --effort q1=0.01 --effort q2=0.01 --no-plots "$@" > /dev/null
}
tanks_loop() {
  "$bin" mpc specs/two_tanks.stl --plant plants/two-tanks.toml --model models/two_tanks.toml \
    --forecast data/two_tanks_inflow.csv --duration "10 min" --x0 10,8 --horizon 18 \
    --track h2=16 --effort q1=0.01 --effort v=1 --no-plots "$@" > /dev/null \
    || : # exit 1: reach_band is violated on the plant
}
# One run of each loop records its step problems (`--emit-steps`). Its step times are not
# used: it writes each step's dense problem just before the step's solve, and the solve then
# finds that copy in the caches instead of its own data (docs/benchmarks.md, "Twelfth
# slice"). The times are the `solve_ms` of PEERS_REPEATS runs that record nothing, and each
# peer solves a step as often: every time in the table is the best of that many
# (scripts/peers.py), so a ratio is the step problem's.
repeats=${PEERS_REPEATS:-5}
zones_loop --emit-steps --out "$out/two_zones" "$@"
tanks_loop --emit-steps --out "$out/two_tanks" "$@"
zones="$out/two_zones/steps.jsonl" tanks="$out/two_tanks/steps.jsonl"
# Each timing run is followed by a pass of DAQP over the same steps in a fresh process
# (`peers.py --one-pass`), so that a slow spell of the shared machine meets both sides alike.
one_pass() {
  "$venv/bin/python" scripts/peers.py --one-pass "$1" > "$2"
}
i=1
while [ "$i" -le "$repeats" ]; do
  zones_loop --out "$out/two_zones_$i" "$@"
  one_pass "$out/two_zones/steps.jsonl" "$out/two_zones_$i/daqp.json"
  tanks_loop --out "$out/two_tanks_$i" "$@"
  one_pass "$out/two_tanks/steps.jsonl" "$out/two_tanks_$i/daqp.json"
  zones="$zones,$out/two_zones_$i/signals.csv,$out/two_zones_$i/daqp.json"
  tanks="$tanks,$out/two_tanks_$i/signals.csv,$out/two_tanks_$i/daqp.json"
  i=$((i + 1))
done
"$venv/bin/python" scripts/peers.py --repeats "$repeats" "two-zone day=$zones" \
  "two tanks, horizon 18=$tanks"
rm -rf "$out"
