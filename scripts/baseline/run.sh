#!/usr/bin/env bash
# scripts/baseline/run.sh: the Python baseline of the warm-water closed loop and, in the same
# run on the same machine, the Rust `stlc mpc` / `stlc sweep`, with the ratios.
#
#   scripts/baseline/run.sh            # closed loop only
#   scripts/baseline/run.sh --sweep    # also the 42-cell sweep (Python serial, some minutes)
#
# Environment:
#   STLC_BIN=path         use this stlc binary (else target/release/stlc, else cargo build --release)
#   BASELINE_NO_BUILD=1   never run cargo; without a binary the Rust half is skipped
#   CARGO_TARGET_DIR      honoured by the cargo build (the team's per-worktree target dirs)
# Extra arguments after --sweep are passed to warm_water_mpc.py (e.g. --samples 2000).
set -euo pipefail

HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
ROOT="$(cd "$HERE/../.." && pwd)"
VENV="$HERE/.venv"
SWEEP=0
PYARGS=()
for a in "$@"; do
  if [[ "$a" == "--sweep" ]]; then SWEEP=1; fi
  PYARGS+=("$a")
done
WORK="$(mktemp -d "${TMPDIR:-/tmp}/stlc-baseline.XXXXXX")"
trap 'rm -rf "$WORK"' EXIT

echo "== machine: $(nproc) cores, load average: $(cut -d' ' -f1-3 /proc/loadavg), $(date -u +%FT%TZ)"

# --- Python baseline --------------------------------------------------------------------
if [[ ! -x "$VENV/bin/python" ]]; then
  python3 -m venv "$VENV"
fi
"$VENV/bin/pip" install --quiet --disable-pip-version-check numpy scipy highspy
echo "== Python baseline: $VENV/bin/python $HERE/warm_water_mpc.py ${PYARGS[*]:-}"
"$VENV/bin/python" -u "$HERE/warm_water_mpc.py" "${PYARGS[@]}" | tee "$WORK/python.log"
PY_LOOP="$(awk '/^BASELINE closed_loop_s/ {print $3}' "$WORK/python.log")"
PY_SWEEP="$(awk '/^BASELINE sweep_s/ {print $3}' "$WORK/python.log")"
PY_LOOP_CPU="$(awk '/^BASELINE closed_loop_cpu_s/ {print $3}' "$WORK/python.log")"
PY_SWEEP_CPU="$(awk '/^BASELINE sweep_cpu_s/ {print $3}' "$WORK/python.log")"

# --- Rust stlc --------------------------------------------------------------------------
find_stlc() {
  if [[ -n "${STLC_BIN:-}" ]]; then echo "$STLC_BIN"; return; fi
  local t="${CARGO_TARGET_DIR:-$ROOT/target}"
  if [[ -x "$t/release/stlc" ]]; then echo "$t/release/stlc"; return; fi
  if [[ "${BASELINE_NO_BUILD:-0}" != 1 ]] && command -v cargo >/dev/null; then
    # The team's target dirs are seeded from /work/target/release (see the contract).
    if [[ ! -d "$t/release" && -e /work/target/release/.seeded ]]; then
      mkdir -p "$t" && cp -a /work/target/release "$t/"
    fi
    echo "== building stlc: cargo build --release (in $ROOT, target $t)" >&2
    if (cd "$ROOT" && CARGO_TARGET_DIR="$t" cargo build --release --quiet >&2); then
      echo "$t/release/stlc"; return
    fi
    echo "== cargo build --release failed" >&2
  fi
}

no_rust() {
  echo
  echo "== Rust side NOT measured: $1"
  echo "== Python baseline only: closed loop ${PY_LOOP:-?} s${PY_SWEEP:+, sweep $PY_SWEEP s}"
  exit 0
}

STLC="$(find_stlc || true)"
[[ -n "$STLC" && -x "$STLC" ]] || no_rust "no stlc binary (set STLC_BIN, or make cargo available)"
MPC_HELP="$("$STLC" mpc --help 2>&1 || true)"
grep -q -- "--timing" <<<"$MPC_HELP" \
  || no_rust "'$STLC mpc --help' has no --timing: stlc mpc is not on this checkout yet"

cd "$ROOT"
has() { grep -q -- "$1" <<<"$MPC_HELP"; }
RUN_FLAGS=()
# Fit once, outside the timed runs (the Python figures exclude the fit too).
if "$STLC" fit --help >/dev/null 2>&1 && has "--predictor"; then
  if "$STLC" fit --out "$WORK/predictor.json" >"$WORK/fit.log" 2>&1; then
    RUN_FLAGS+=(--predictor "$WORK/predictor.json")
  else
    echo "== stlc fit failed; stlc mpc will fit in-process:"
    cat "$WORK/fit.log"
  fi
fi
# The Python loop goes on through infeasible steps (soften); make the Rust loop do the same.
if has "--policy"; then RUN_FLAGS+=(--policy soften); fi
MPC_FLAGS=(--timing)
if has "--no-plots"; then MPC_FLAGS+=(--no-plots); fi

echo
echo "== Rust: $STLC mpc specs/warm_water.stl ${MPC_FLAGS[*]} ${RUN_FLAGS[*]} --out $WORK/mpc"
T0="$(date +%s.%N)"
"$STLC" mpc specs/warm_water.stl "${MPC_FLAGS[@]}" "${RUN_FLAGS[@]}" --out "$WORK/mpc" \
  | tee "$WORK/rust.log" || echo "== stlc mpc exited with status $?"
T1="$(date +%s.%N)"
RS_LOOP_MS="$(sed -n 's/.*closed loop (incl\. plant): *\([0-9.eE+-]*\) ms.*/\1/p' "$WORK/rust.log" | head -n1)"
RS_MPC_WALL="$(awk -v a="$T0" -v b="$T1" 'BEGIN {printf "%.3f", b - a}')"

RS_SWEEP=""
if [[ "$SWEEP" == 1 ]]; then
  SWEEP_HELP="$("$STLC" sweep --help 2>&1 || true)"
  if grep -q -- "--out" <<<"$SWEEP_HELP"; then
    SW_FLAGS=(--out "$WORK/sweep")
    if grep -q -- "--quiet" <<<"$SWEEP_HELP"; then SW_FLAGS+=(--quiet); fi
    if grep -q -- "--predictor" <<<"$SWEEP_HELP" && [[ -f "$WORK/predictor.json" ]]; then
      SW_FLAGS+=(--predictor "$WORK/predictor.json")
    fi
    echo
    echo "== Rust: $STLC sweep specs/warm_water.stl ${SW_FLAGS[*]}"
    T0="$(date +%s.%N)"
    if "$STLC" sweep specs/warm_water.stl "${SW_FLAGS[@]}"; then
      T1="$(date +%s.%N)"
      RS_SWEEP="$(awk -v a="$T0" -v b="$T1" 'BEGIN {printf "%.3f", b - a}')"
    else
      echo "== stlc sweep failed"
    fi
  else
    echo "== stlc sweep not available on this checkout: sweep ratio not measured"
  fi
fi

echo
echo "== summary (same machine, same run; $(nproc) cores, load $(cut -d' ' -f1-3 /proc/loadavg))"
echo "Python closed loop (excl. fit):      ${PY_LOOP} s wall (${PY_LOOP_CPU} s CPU)"
if [[ -n "$RS_LOOP_MS" ]]; then
  echo "Rust closed loop (--timing):         ${RS_LOOP_MS} ms   (stlc mpc wall, incl. startup: ${RS_MPC_WALL} s)"
  awk -v p="$PY_LOOP" -v r="$RS_LOOP_MS" \
    'BEGIN {printf "ratio closed loop Python / Rust:     %.1f x (wall / wall)\n", p / (r / 1000)}'
else
  echo "Rust closed loop: no 'closed loop (incl. plant)' line in the --timing output;"
  echo "  stlc mpc wall time ${RS_MPC_WALL} s (includes startup and writing outputs)"
  awk -v p="$PY_LOOP" -v r="$RS_MPC_WALL" \
    'BEGIN {printf "ratio Python loop / Rust wall:       %.1f x (upper-bound Rust time)\n", p / r}'
fi
if [[ -n "$PY_SWEEP" ]]; then
  echo "Python sweep (42 cells, serial):     ${PY_SWEEP} s wall (${PY_SWEEP_CPU} s CPU)"
  if [[ -n "$RS_SWEEP" ]]; then
    echo "Rust sweep (stlc sweep wall):        ${RS_SWEEP} s"
    awk -v p="$PY_SWEEP" -v r="$RS_SWEEP" \
      'BEGIN {printf "ratio sweep Python / Rust:          %.1f x (wall / wall; Rust may use both cores)\n", p / r}'
  fi
fi
