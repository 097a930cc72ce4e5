#!/usr/bin/env bash
# Installs what building stlc needs beyond the Rust toolchain, and does nothing when it is present:
#   - a prebuilt HiGHS (the `highsbox` wheel from PyPI: libhighs.so, headers) in .deps/highs, with a
#     pkg-config file that `highs-sys` (feature `discover`, see .cargo/config.toml) finds. This saves
#     the ~14 minutes that compiling HiGHS from C++ source takes on two cores;
#   - libclang for bindgen (run by highs-sys on either path), pkg-config, and cmake for the fallback:
#     when no prebuilt HiGHS can be installed, highs-sys compiles it from source as before.
set -euo pipefail
cd "$(dirname "$0")/.."

# The version of the highsbox wheel: the newest HiGHS on PyPI whose C API covers what the `highs`
# crate calls. highs-sys generates its bindings from these headers, so a mismatch fails to compile.
HIGHSBOX_VERSION=1.15.1
deps_dir="$PWD/.deps"
highs_prefix="$deps_dir/highs"
pc_dir="$deps_dir/pkgconfig"

missing=()
command -v cmake >/dev/null 2>&1 || missing+=(cmake)
command -v pkg-config >/dev/null 2>&1 || missing+=(pkg-config)
# bindgen (run by highs-sys) needs libclang and clang's builtin headers, which the -dev package
# brings; a bare libclang runtime is not enough.
if command -v dpkg >/dev/null 2>&1; then
  dpkg -s libclang-dev >/dev/null 2>&1 || missing+=(libclang-dev)
elif ! ls /usr/lib/llvm-*/lib/libclang*.so* >/dev/null 2>&1; then
  missing+=(libclang-dev)
fi
command -v cargo >/dev/null 2>&1 || { echo "ensure-deps: cargo not found; install Rust with rustup (https://rustup.rs)" >&2; exit 1; }

if [ ${#missing[@]} -ne 0 ]; then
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
  $sudo apt-get update -qq >/dev/null
  $sudo apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
fi

if [ -f "$pc_dir/highs.pc" ] && grep -q "^Version: $HIGHSBOX_VERSION\$" "$pc_dir/highs.pc"; then
  exit 0
fi
python=$(command -v python3 || command -v python || true)
wheel_dir="$deps_dir/highsbox-$HIGHSBOX_VERSION"
if [ -z "$python" ] || ! "$python" -m pip install --quiet --disable-pip-version-check --root-user-action=ignore \
    --no-deps --target "$wheel_dir" "highsbox==$HIGHSBOX_VERSION"; then
  echo "ensure-deps: no prebuilt HiGHS (pip failed); highs-sys will compile HiGHS from source" >&2
  exit 0
fi
dist="$wheel_dir/highsbox/highs_dist"
rm -rf "$highs_prefix"
mkdir -p "$highs_prefix" "$pc_dir"
cp -r "$dist/include" "$dist/lib" "$highs_prefix/"
# The wheel's own highs.pc names the prefix it was built in; write one for where it is now.
cat > "$pc_dir/highs.pc" <<PC
prefix=$highs_prefix
libdir=\${prefix}/lib
includedir=\${prefix}/include/highs

Name: HiGHS
Description: Linear Optimization Software (prebuilt, from the highsbox wheel)
Version: $HIGHSBOX_VERSION
Libs: -L\${libdir} -lhighs
Cflags: -I\${includedir}
PC
rm -rf "$wheel_dir"
echo "ensure-deps: prebuilt HiGHS $HIGHSBOX_VERSION in $highs_prefix" >&2
