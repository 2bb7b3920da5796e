#!/usr/bin/env bash
# Cross-check against Mitsuba 3: export the built-in Cornell box as a Mitsuba scene
# (`radiosity export --format mitsuba`), render it with Mitsuba's path integrator and with the
# project's path tracer (`radiosity render --render path`), each with independent seeds at the same
# size and pixel filter, and check that the mean radiances agree within their noise
# (scripts/check_mitsuba.py says how), with `radiosity compare` showing the per-pixel figures.
#
# Usage: scripts/check-mitsuba.sh [RADIOSITY_BINARY]
# Builds nothing itself: without an argument it runs `cargo run --profile test -p radiosity-cli --`.
# Mitsuba comes from PyPI (`pip install mitsuba`) into a venv (.venv-mitsuba, or $MITSUBA_VENV);
# the `llvm_ad_rgb` variant is used where Debian's libLLVM is found (DRJIT_LIBLLVM_PATH), else
# `scalar_rgb`, which needs no LLVM. Where pip cannot reach PyPI it says SKIPPED and exits 0.
set -euo pipefail
cd "$(dirname "$0")/.."

if [ $# -ge 1 ]; then
  radiosity=("$1")
else
  radiosity=(cargo run --quiet --profile test -p radiosity-cli --)
fi
size=${MITSUBA_CHECK_SIZE:-96}
spp=${MITSUBA_CHECK_SPP:-16}
seeds=${MITSUBA_CHECK_SEEDS:-8}
venv=${MITSUBA_VENV:-.venv-mitsuba}

if ! python3 -m venv --help >/dev/null 2>&1 || ! python3 -c 'import ensurepip' >/dev/null 2>&1; then
  if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
    echo "check-mitsuba: installing python3-venv with apt-get"
    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq python3 python3-venv >/dev/null ||
      echo "check-mitsuba: apt-get could not install python3-venv" >&2
  fi
fi
if ! python3 -m venv --help >/dev/null 2>&1; then
  echo "check-mitsuba: SKIPPED: python3 -m venv is missing here and could not be installed" >&2
  exit 0
fi
if [ ! -x "$venv/bin/python" ]; then
  python3 -m venv "$venv"
fi
if ! "$venv/bin/python" -c 'import mitsuba, numpy' >/dev/null 2>&1; then
  if ! "$venv/bin/pip" install --quiet --disable-pip-version-check 'mitsuba>=3.5,<4' numpy; then
    if ! "$venv/bin/pip" download --quiet --no-deps --dest "$(mktemp -d)" pip >/dev/null 2>&1; then
      echo "check-mitsuba: SKIPPED: pip cannot reach PyPI to install mitsuba" >&2
      exit 0
    fi
    echo "check-mitsuba: pip install mitsuba failed although PyPI is reachable" >&2
    exit 1
  fi
fi

# The LLVM variant where Dr.Jit can use a libLLVM (Debian's libllvm19, installed with apt-get where
# missing; older ones are tried too), else scalar. Each probe runs in a child of Python: a
# libLLVM that Dr.Jit cannot use aborts it, quietly.
if [ -z "${DRJIT_LIBLLVM_PATH:-}" ] && [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1 &&
  ! ls /usr/lib/*/libLLVM*19* >/dev/null 2>&1; then
  echo "check-mitsuba: installing libllvm19 with apt-get (Mitsuba's LLVM variant)"
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq libllvm19 >/dev/null 2>&1 ||
    { apt-get update -qq >/dev/null 2>&1 && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq libllvm19 >/dev/null 2>&1; } ||
    echo "check-mitsuba: apt-get could not install libllvm19; trying the scalar variant" >&2
fi
probe='import mitsuba as mi; mi.set_variant("llvm_ad_rgb"); mi.render(mi.load_dict(mi.cornell_box()), spp=1)'
works() {
  DRJIT_LIBLLVM_PATH="$1" "$venv/bin/python" -c \
    'import subprocess, sys; sys.exit(subprocess.run([sys.executable, "-c", sys.argv[1]], capture_output=True).returncode)' "$probe"
}
variant=scalar_rgb
if [ -n "${DRJIT_LIBLLVM_PATH:-}" ]; then
  candidates=("$DRJIT_LIBLLVM_PATH")
else
  # Newest first.
  mapfile -t candidates < <(ls -1 /usr/lib/*/libLLVM-*.so /usr/lib/*/libLLVM.so.* /usr/lib/llvm-*/lib/libLLVM.so 2>/dev/null | sort -rV)
fi
for lib in "${candidates[@]}"; do
  if [ -e "$lib" ] && works "$lib"; then
    export DRJIT_LIBLLVM_PATH="$lib"
    variant=llvm_ad_rgb
    break
  fi
done

tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
cli() {
  "${radiosity[@]}" "$@" >>"$tmp/cli.log" 2>&1 || {
    cat "$tmp/cli.log" >&2
    echo "check-mitsuba: failed: radiosity $*" >&2
    exit 1
  }
}

echo "check-mitsuba: Cornell box at ${size}x${size}, ${seeds} seeds x ${spp} spp each, Mitsuba variant $variant"
cli export cornell-box --format mitsuba -o "$tmp/cornell-box.xml" --width "$size" --height "$size" --spp "$spp" --quiet
ours=()
for seed in $(seq 1 "$seeds"); do
  cli render cornell-box --render path --width "$size" --height "$size" --spp "$spp" --seed "$seed" \
    -o "$tmp/ours-$seed.exr" --quiet
  ours+=("$tmp/ours-$seed.exr")
done
MI_VARIANT=$variant "$venv/bin/python" scripts/check_mitsuba.py "$tmp/cornell-box.xml" "$spp" "$seeds" "$tmp" "${ours[@]}"
# The per-pixel figures of one project render against the averaged Mitsuba render (for the log).
"${radiosity[@]}" compare "$tmp/ours-1.exr" "$tmp/mitsuba.exr" --mask both
