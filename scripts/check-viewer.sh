#!/usr/bin/env bash
# The live viewer (`radiosity view`) in headless Chromium: crates/radiosity-viewer/web/check.mjs
# (playwright-core from that folder's package-lock.json) loads the page, watches the solve, pauses
# it, compares a named camera with the CLI's image, halves a light's slider and clicks a surface.
#
# Usage: scripts/check-viewer.sh [RADIOSITY_BINARY]
# Without an argument it builds the CLI with the test profile (as `cargo test` does). Needs node,
# npm and Debian's chromium (installed with apt-get when missing and running as root); where they
# cannot be had it says SKIPPED and exits 0.
set -euo pipefail
cd "$(dirname "$0")/.."

have_tools() {
  command -v node >/dev/null 2>&1 && command -v npm >/dev/null 2>&1 && [ -x "${CHROMIUM:-/usr/bin/chromium}" ]
}
if ! have_tools && [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
  echo "check-viewer: installing node, npm and chromium with apt-get"
  apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq nodejs npm chromium >/dev/null ||
    echo "check-viewer: apt-get could not install them" >&2
fi
if ! have_tools; then
  echo "check-viewer: SKIPPED: needs node, npm and chromium, which are missing here and could not be installed" >&2
  exit 0
fi

web=crates/radiosity-viewer/web
if [ ! -d "$web/node_modules/playwright-core" ]; then
  (cd "$web" && npm ci --no-audit --no-fund --loglevel=error)
fi
if [ $# -ge 1 ]; then
  radiosity=$1
else
  # After npm ci, so that the embedded page has three.js.
  cargo build --quiet --profile test -p radiosity-cli
  radiosity="${CARGO_TARGET_DIR:-target}/debug/radiosity"
fi
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
node "$web/check.mjs" "$radiosity" "$out"
