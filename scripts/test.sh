#!/usr/bin/env bash
# The README's test command: the Rust workspace's tests, then the Python package's
# (scripts/test-python.sh, which uses the CLI the first half built).
set -euo pipefail
cd "$(dirname "$0")/.."
cargo test --workspace
scripts/test-python.sh
