#!/usr/bin/env bash
# The Python package's tests, the second half of the README's test command (scripts/test.sh):
# a virtual environment (.venv, or $RADIOSITY_VENV), the README's install command
# (`pip install ./crates/radiosity-py`, here with its test and notebook extras), then pytest with
# every optional check required (RADIOSITY_TEST_ALL=1: a missing Ray, OpenEXR or Jupyter fails
# instead of skipping). The Python-vs-CLI checks run the CLI that `cargo test --workspace` built.
set -euo pipefail
cd "$(dirname "$0")/.."

have_venv() { python3 -m venv --help >/dev/null 2>&1 && python3 -c 'import ensurepip' >/dev/null 2>&1; }
if ! have_venv && [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
  echo "test-python: installing python3-venv with apt-get"
  apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq python3 python3-venv >/dev/null
fi
have_venv || { echo "test-python: needs python3 (3.10 or newer) with venv" >&2; exit 1; }

venv=${RADIOSITY_VENV:-.venv}
[ -x "$venv/bin/python" ] || python3 -m venv "$venv"
"$venv/bin/python" -m pip install --quiet --upgrade pip
echo "test-python: pip install ./crates/radiosity-py[test,notebook]"
"$venv/bin/python" -m pip install --quiet "./crates/radiosity-py[test,notebook]"
RADIOSITY_TEST_ALL=1 "$venv/bin/python" -m pytest -q crates/radiosity-py/tests "$@"
