#!/usr/bin/env bash
# Trains the full-body model: `make-demo-data --body full` (96 files x 40 s, seed 7), then
# models/full-body.toml (K 4, H 64, 2000 steps, one thread), int8 export to
# runs/full-body.sgw. Needs espeak-ng. STEPS overrides the number of steps.
set -euo pipefail
cd "$(dirname "$0")/.."
STEPS=${STEPS:-2000}
cargo build --release -p stylegestures-train
bin=./target/release/stylegestures-train
data=data/demo-full-96
mkdir -p runs
$bin make-demo-data "$data" --files 96 --seed 7 --pose-noise-deg 0.1 --body full
$bin train --data "$data" --out runs/full-body --config models/full-body.toml --steps "$STEPS"
$bin export runs/full-body -o runs/full-body.sgw --quant int8
