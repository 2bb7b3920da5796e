#!/usr/bin/env bash
# Round trips of the baked exports through the tools people load them into:
#   - every .glb through the Khronos glTF Validator (npm `gltf-validator`, scripts/validate-gltf.mjs),
#     failing on any error;
#   - every .ply through Python's `plyfile` and `trimesh` (scripts/check_ply.py): vertex counts,
#     and colours equal to the exposed radiosity and to the .glb's COLOR_0, within 1/255;
#   - the lightmapped Cornell box .glb through three.js's GLTFLoader in headless Chromium
#     (scripts/threejs-check), its picture compared with the project's own image of that view.
# The built-in scenes are solved once each (.radsol) and that solution exported to .glb and .ply,
# with and without --lightmap, so the .glb and the .ply of one bake match vertex for vertex.
#
# Usage: scripts/check-exports.sh [RADIOSITY_BINARY]
# Builds nothing itself: without an argument it runs `cargo run --profile test -p radiosity-cli --`.
# Needs node/npm and python3 with venv (and the npm and PyPI registries); where they are missing
# and cannot be installed (apt-get as root), it says so and exits 0 without checking.
set -euo pipefail
cd "$(dirname "$0")/.."

if [ $# -ge 1 ]; then
  radiosity=("$1")
else
  radiosity=(cargo run --quiet --profile test -p radiosity-cli --)
fi

have_tools() {
  command -v node >/dev/null 2>&1 && command -v npm >/dev/null 2>&1 && python3 -m venv --help >/dev/null 2>&1 &&
    python3 -c 'import ensurepip' >/dev/null 2>&1
}
if ! have_tools && [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
  echo "check-exports: installing node, npm and python3-venv with apt-get"
  apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq nodejs npm python3 python3-venv >/dev/null ||
    echo "check-exports: apt-get could not install them" >&2
fi
if ! have_tools; then
  echo "check-exports: SKIPPED: needs node, npm and python3 -m venv, which are missing here and could not be installed" >&2
  exit 0
fi

tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT

# The CLI, its report kept in a log that is shown only when it fails.
cli() {
  "${radiosity[@]}" "$@" >>"$tmp/cli.log" 2>&1 || {
    cat "$tmp/cli.log" >&2
    echo "check-exports: failed: radiosity $*" >&2
    exit 1
  }
}

echo "check-exports: exporting the built-in scenes into $tmp"
glbs=() plys=()
for scene in cornell-box mug-in-a-box cornell-specular; do
  cli solve "$scene" -o "$tmp/$scene.radsol" --element-size 0.1 --quiet
  for variant in plain lightmap; do
    flags=()
    [ "$variant" = lightmap ] && flags=(--lightmap --texels-per-metre 64)
    for ext in glb ply; do
      cli export "$tmp/$scene.radsol" -o "$tmp/$scene-$variant.$ext" "${flags[@]}" --quiet
      test -s "$tmp/$scene-$variant.$ext" || { echo "check-exports: no $scene-$variant.$ext written" >&2; exit 1; }
    done
    glbs+=("$tmp/$scene-$variant.glb")
    plys+=("$tmp/$scene-$variant.ply=$tmp/$scene-$variant.glb")
  done
  test -s "$tmp/$scene-lightmap.lightmap.exr" || { echo "check-exports: no $scene-lightmap.lightmap.exr" >&2; exit 1; }
done
# Also straight from a scene (solve and export in one run), as `radiosity export SCENE` does.
cli export cornell-box -o "$tmp/direct.glb" --element-size 0.1 --lightmap --quiet
cli export cornell-box -o "$tmp/direct.ply" --element-size 0.1 --quiet
glbs+=("$tmp/direct.glb")
# The lightmapped Cornell box of the three.js check below (a fixed exposure, EV 1.7).
cli export "$tmp/cornell-box.radsol" -o "$tmp/threejs.glb" --lightmap --texels-per-metre 128 --exposure 1.7 --quiet
glbs+=("$tmp/threejs.glb")
plys+=("$tmp/direct.ply")

echo "check-exports: installing gltf-validator (npm) and plyfile, trimesh, numpy (pip)"
npm install --silent --no-audit --no-fund --prefix "$tmp/npm" gltf-validator >/dev/null
python3 -m venv "$tmp/venv"
"$tmp/venv/bin/pip" install --quiet --disable-pip-version-check plyfile trimesh numpy

# Both checks run, so one run reports every broken file.
status=0
echo "check-exports: glTF Validator on ${#glbs[@]} .glb files"
GLTF_VALIDATOR_PREFIX="$tmp/npm" node scripts/validate-gltf.mjs "${glbs[@]}" || status=1
echo "check-exports: plyfile and trimesh on ${#plys[@]} .ply files"
PYTHONDONTWRITEBYTECODE=1 "$tmp/venv/bin/python" scripts/check_ply.py "${plys[@]}" || status=1

# three.js: the lightmap on uv1 of an unlit material, through the scene's front camera, against
# `radiosity render --render radiosity` of the same solution at the same exposure (EV 1.7 for
# both, so neither picks its own auto exposure). Chromium comes from apt-get when missing.
chromium=${CHROMIUM:-/usr/bin/chromium}
if [ ! -x "$chromium" ] && [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
  echo "check-exports: installing chromium with apt-get"
  { apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null; } ||
    echo "check-exports: apt-get could not install chromium" >&2
fi
if [ -x "$chromium" ]; then
  echo "check-exports: three.js GLTFLoader in headless Chromium on the lightmapped Cornell box"
  cli render --solution "$tmp/cornell-box.radsol" -o "$tmp/threejs-reference.png" --render radiosity \
    --exposure 1.7 --width 256 --height 256 --quiet
  python3 - "$tmp/threejs-camera.json" <<'PY'
import json, sys, tomllib
camera = tomllib.load(open("crates/radiosity/scenes/cornell-box.toml", "rb"))["camera"][0]
camera.setdefault("up", [0.0, 1.0, 0.0])
camera.update(width=256, height=256)
json.dump(camera, open(sys.argv[1], "w"))
PY
  npm ci --silent --no-audit --no-fund --prefix scripts/threejs-check >/dev/null
  CHROMIUM="$chromium" node scripts/threejs-check/check.mjs "$tmp/threejs.glb" "$tmp/threejs-reference.png" \
    "$tmp/threejs-camera.json" "$tmp/threejs.png" || status=1
else
  echo "check-exports: three.js check SKIPPED: no chromium at $chromium, and apt-get could not install it" >&2
fi
if [ "$status" != 0 ]; then
  echo "check-exports: FAILED" >&2
  exit 1
fi
echo "check-exports: all exports passed"
