#!/usr/bin/env bash
# Checks that an installed stlc survives the clone: `make install` into a scratch PREFIX, then
# runs the installed binary with the checkout's .deps/ hidden under an empty private mount (the
# real directory is not touched). Needs root for the mount namespace; says so and skips otherwise.
set -euo pipefail
cd "$(dirname "$0")/.."
if [ "$(id -u)" -ne 0 ] || ! command -v unshare >/dev/null 2>&1; then
  echo "test-install: skipped (needs root and unshare for a private mount)"
  exit 0
fi
probe="$(mktemp -d)"
if ! unshare -m sh -c "mount -t tmpfs none '$probe'" 2>/dev/null; then
  rmdir "$probe"
  echo "test-install: skipped (this machine allows no private mount)"
  exit 0
fi
rmdir "$probe"
prefix="$(mktemp -d)"
trap 'rm -rf "$prefix"' EXIT
make --no-print-directory install PREFIX="$prefix" >/dev/null
if [ ! -d .deps ]; then
  echo "test-install: no .deps/ (HiGHS linked statically); the binary has nothing to lose"
fi
unshare -m bash -c "
  set -e
  if [ -d .deps ]; then mount -t tmpfs none '$PWD/.deps'; fi
  '$prefix/bin/stlc' --version >/dev/null
  '$prefix/bin/stlc' serve --help >/dev/null
  '$prefix/bin/stlc' check specs/warm_water.stl >/dev/null
  '$prefix/bin/stlc' solve specs/stlpy/reach_avoid.stl --model models/double_integrator.toml --x0 1,2,0,0 >/dev/null
"
echo "test-install: ok (the installed stlc runs with .deps/ hidden)"
