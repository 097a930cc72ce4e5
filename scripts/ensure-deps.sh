#!/usr/bin/env bash
# Installs what building stlc needs beyond the Rust toolchain: cmake and libclang for the
# HiGHS solver, which `highs-sys` compiles from source. Does nothing when they are present.
set -euo pipefail

missing=()
command -v cmake >/dev/null 2>&1 || missing+=(cmake)
# bindgen (run by highs-sys) needs libclang and clang's builtin headers, which the -dev package
# brings; a bare libclang runtime is not enough.
if command -v dpkg >/dev/null 2>&1; then
  dpkg -s libclang-dev >/dev/null 2>&1 || missing+=(libclang-dev)
elif ! ls /usr/lib/llvm-*/lib/libclang*.so* >/dev/null 2>&1; then
  missing+=(libclang-dev)
fi
command -v cargo >/dev/null 2>&1 || { echo "ensure-deps: cargo not found; install Rust with rustup (https://rustup.rs)" >&2; exit 1; }

if [ ${#missing[@]} -eq 0 ]; then
  exit 0
fi

echo "ensure-deps: installing ${missing[*]}" >&2
if [ "$(id -u)" -eq 0 ]; then
  sudo=""
elif command -v sudo >/dev/null 2>&1; then
  sudo="sudo"
else
  echo "ensure-deps: need ${missing[*]} but not root and no sudo; run as root:" >&2
  echo "  apt-get update && apt-get install -y ${missing[*]}" >&2
  exit 1
fi
export DEBIAN_FRONTEND=noninteractive
$sudo apt-get update -q
$sudo apt-get install -y -q "${missing[@]}"
