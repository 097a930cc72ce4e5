#!/bin/sh
# Per-step plan times of the real-time benchmarks (issue 25, docs/benchmarks.md) for one stlc
# binary: the two-zone day (docs/case-two-zones.md), the two tanks at horizon 18
# (models/two_tanks.toml, a linearization of plants/two-tanks.toml, with a quadratic cost:
# track h2 = 16 cm) and the paper's loop (`make demo`'s first run), each printing its per-step
# median, p95 and max. Extra arguments go to every run (`--relaxations dual-active-set`,
# `--branching earliest-sample`, `--warm-start`). The load average is printed first: on a
# shared machine compare only runs of one invocation.
#
#   scripts/step-times.sh target/release/stlc --relaxations dual-active-set
set -eu
bin=${1:-target/release/stlc}
shift || true
out=$(mktemp -d)
echo "load average: $(cut -d' ' -f1-3 /proc/loadavg)"
echo "== two-zone day ($*)"
"$bin" mpc specs/two_zones.stl --plant plants/two-zones.toml --model models/two_zones.toml \
  --forecast data/outside_24h.csv --duration "24 h" --horizon 12 --x0 16,17 \
  --track t1=21 --track t2=21 --effort q1=0.01 --effort q2=0.01 --no-plots \
  --out "$out/two_zones" "$@" | grep -E "plan time|warning|energy|softened|satisfied|VIOLATED"
echo "== two tanks, horizon 18 ($*)"
"$bin" mpc specs/two_tanks.stl --plant plants/two-tanks.toml --model models/two_tanks.toml \
  --forecast data/two_tanks_inflow.csv --duration "10 min" --x0 10,8 --horizon 18 \
  --track h2=16 --effort q1=0.01 --effort v=1 --no-plots \
  --out "$out/two_tanks" "$@" | grep -E "plan time|warning|softened|satisfied|VIOLATED"
echo "== paper loop ($*)"
"$bin" mpc specs/warm_water.stl --compare-linear --no-plots --out "$out/warm_water" "$@" \
  | grep -E "MPC|phi|energy|softened|per step|warning"
rm -rf "$out"
