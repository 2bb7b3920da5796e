#!/usr/bin/env bash
# Fuzzes the scene parsers and the mesh importers with cargo-fuzz (libFuzzer), each target for a
# bounded time. Not part of the test command: it needs a nightly toolchain and takes minutes.
#
#   scripts/fuzz.sh [SECONDS_PER_TARGET] [TARGET...]
#
# Seeds come from the repository's scenes and from small files written here; crashes land in
# fuzz/artifacts/TARGET/ (reproduce with `cargo +nightly fuzz run TARGET fuzz/artifacts/TARGET/FILE`).
set -euo pipefail

cd "$(dirname "$0")/.."
seconds="${1:-60}"
shift || true
targets=("$@")
if [ ${#targets[@]} -eq 0 ]; then
    targets=(scene_toml scene_json import_obj import_gltf radsol cli_args ies)
fi

if ! rustup toolchain list | grep -q '^nightly'; then
    echo "installing the nightly toolchain (cargo-fuzz needs it)"
    rustup toolchain install nightly --profile minimal || {
        echo "error: no nightly toolchain and it cannot be installed here; cargo-fuzz needs one" >&2
        exit 1
    }
fi
if ! cargo +nightly fuzz --version >/dev/null 2>&1; then
    echo "installing cargo-fuzz"
    cargo install cargo-fuzz --locked
fi

# Seed corpora (kept out of git: fuzz/corpus is ignored).
seed() {
    mkdir -p "fuzz/corpus/$1"
    printf '%s' "$3" > "fuzz/corpus/$1/$2"
}
mkdir -p fuzz/corpus/scene_toml
cp crates/radiosity/scenes/*.toml fuzz/corpus/scene_toml/
seed scene_json minimal.json '{"material":[{"name":"w","reflectance":[0.5,0.5,0.5],"emission":[1,1,1]}],"object":[{"material":"w","shape":{"type":"box","min":[0,0,0],"max":[1,1,1],"inside":true}}]}'
seed import_obj quad.obj $'v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvn 0 0 1\no quad\nf 1//1 2//1 3//1 4//1\ng l\nf -4 -3 -2 -1\nf 1 2 3 4 1\n'
seed import_gltf triangle.gltf '{"asset":{"version":"2.0"},"scene":0,"scenes":[{"nodes":[0]}],"nodes":[{"mesh":0,"translation":[1,2,3]}],"meshes":[{"primitives":[{"attributes":{"POSITION":0},"mode":4}]}],"buffers":[{"byteLength":36,"uri":"data:application/octet-stream;base64,AAAAAAAAAAAAAAAAAACAPwAAAAAAAAAAAAAAAAAAgD8AAAAA"}],"bufferViews":[{"buffer":0,"byteLength":36}],"accessors":[{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3","min":[0,0,0],"max":[1,1,0]}]}'
mkdir -p fuzz/corpus/radsol
if [ ! -e fuzz/corpus/radsol/cornell.radsol ]; then
    cargo run -q -p radiosity-cli -- solve cornell-box --element-size 0.3 --quiet -o fuzz/corpus/radsol/cornell.radsol >/dev/null
fi
seed ies isotropic.ies $'IESNA:LM-63-2002\n[TEST] seed\nTILT=INCLUDE\n1\n2\n0 90\n1 0.5\n1 -1 1 3 2 1 2 0.1 0.2 0\n1 1 50\n0 45 90\n0 90\n100 80 0\n100 70 0\n'
# Command lines: arguments separated by NUL bytes (written with `tr`, as shell strings hold none).
seed_argv() {
    mkdir -p fuzz/corpus/cli_args
    printf '%s' "$2" | tr '|' '\0' > "fuzz/corpus/cli_args/$1"
}
seed_argv render 'render|cornell-box|--width|64|-o|x.png'
seed_argv grid 'grid|office|--plane|y=0.8|--region|0,0,4,3|--spacing|0.5'
seed_argv solve 'solve|cornell-box|--solver|jacobi|--checkpoint-every|1|-o|x.radsol'

status=0
for target in "${targets[@]}"; do
    echo "=== $target: ${seconds} s"
    log="fuzz/$target.log"
    if cargo +nightly fuzz run "$target" "fuzz/corpus/$target" -- \
        -max_total_time="$seconds" -rss_limit_mb=4096 -timeout=20 -print_final_stats=1 >"$log" 2>&1; then
        runs=$(grep -o 'stat::number_of_executed_units: *[0-9]*' "$log" | grep -o '[0-9]*$' || echo '?')
        echo "$target: $runs inputs, no crash"
    else
        echo "$target: FAILED (see $log and fuzz/artifacts/$target/)"
        tail -n 40 "$log"
        status=1
    fi
done
exit "$status"
