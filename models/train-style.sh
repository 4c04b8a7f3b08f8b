#!/usr/bin/env bash
# Reproduces models/style-height.sgw: the default model's demo data (see train-default.sh),
# then 1600 steps of models/style-height.toml (the default recipe with style = "height"),
# int8 export. About 30 minutes on one core plus the demo data. Needs espeak-ng.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release -p stylegestures-train
bin=./target/release/stylegestures-train
data=data/demo-480
[ -f "$data/manifest.json" ] || $bin make-demo-data "$data" --files 480 --seed 1 --pose-noise-deg 0.1
$bin train --data "$data" --out runs/style-height --config models/style-height.toml
$bin export runs/style-height -o models/style-height.sgw --quant int8
