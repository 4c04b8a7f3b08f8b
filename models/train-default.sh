#!/usr/bin/env bash
# Reproduces models/default.sgw: synthetic demo data, training, int8 export (the same weights
# given espeak-ng 1.51; the blob's notes name the data folder, which was data/demo for the
# committed file).
# About an hour on 2 CPU cores (3000 steps at ~1.2 s). Needs espeak-ng (Debian package
# `espeak-ng`). STEPS overrides the number of steps; ABLATION=1 also trains the same model
# with the speech zeroed (runs/default-zero-control), for the comparison in the README.
set -euo pipefail
cd "$(dirname "$0")/.."
STEPS=${STEPS:-3000}
cargo build --release
bin=./target/release/stylegestures
data=data/demo-480
$bin make-demo-data "$data" --files 480 --seed 1
$bin train --data "$data" --out runs/default --config models/default.toml --steps "$STEPS"
$bin export runs/default -o models/default.sgw --quant int8
if [ "${ABLATION:-0}" = 1 ]; then
    $bin train --data "$data" --out runs/default-zero-control --config models/default.toml \
        --steps "$STEPS" --zero-control
fi
