#!/usr/bin/env bash
# The pixel-filter experiment of 2026-12-22-pixel-filters.md: the built-in Cornell box at 128×128,
# each filter rendered by Mitsuba 3 (converged, 2048 spp) and by the project, compared with
# `radiosity compare`. Usage: docs/experiments/2026-12-22-pixel-filters.sh [RADIOSITY] [MITSUBA]
# (defaults: the test-profile CLI through cargo, and .venv-mitsuba/bin/mitsuba with the LLVM
# variant; set DRJIT_LIBLLVM_PATH, or MI_VARIANT=scalar_rgb).
set -euo pipefail
cd "$(dirname "$0")/../.."
if [ $# -ge 1 ]; then radiosity=("$1"); else radiosity=(cargo run --quiet --profile test -p radiosity-cli --); fi
mitsuba=${2:-.venv-mitsuba/bin/mitsuba}
variant=${MI_VARIANT:-llvm_ad_rgb}
size=128
out=${OUT:-$(mktemp -d)}
echo "images in $out"
for f in box tent gaussian mitchell; do
  "${radiosity[@]}" export cornell-box --format mitsuba -o "$out/mi-$f.xml" --width $size --height $size --spp 2048 --filter $f --quiet
  "$mitsuba" -m "$variant" "$out/mi-$f.xml" -o "$out/ref-$f.exr" >/dev/null
  for mode in radiosity indirect path; do
    "${radiosity[@]}" render cornell-box --render $mode --width $size --height $size --filter $f -o "$out/$mode-$f.exr" --quiet
  done
done
row() { # image reference mask
  "${radiosity[@]}" compare "$1" "$2" --mask "$3" --json |
    python3 -c 'import json,sys; d=json.load(sys.stdin); print("%.5f" % (sum(d["rmse"])/3))'
}
printf '%-10s %-9s %-13s %-13s %-13s\n' mode filter "vs same (all)" "vs same (int)" "vs gaussian"
for mode in radiosity indirect path; do
  for f in box tent gaussian mitchell; do
    printf '%-10s %-9s %-13s %-13s %-13s\n' $mode $f \
      "$(row "$out/$mode-$f.exr" "$out/ref-$f.exr" emitters)" \
      "$(row "$out/$mode-$f.exr" "$out/ref-$f.exr" both)" \
      "$(row "$out/$mode-$f.exr" "$out/ref-gaussian.exr" emitters)"
  done
done
