#!/usr/bin/env bash
# Reproduces a bundled style model: models/train-style.sh [height|velocity|radius] (default
# height) -> models/style-STYLE.sgw. Demo data first (height: the default model's data, see
# train-default.sh; velocity and radius: the same made with --style-variation, so that gesture
# speed and extent vary per phrase), then 1600 steps of models/style-STYLE.toml (the default
# recipe with that style control), int8 export. About 30 minutes on one core plus the demo
# data. Needs espeak-ng. (Trained before the LSTM cell's tanh change of 2026-12-16: a
# retrained model agrees statistically, not bit for bit; see train-default.sh.)
set -euo pipefail
cd "$(dirname "$0")/.."
style=${1:-height}
case "$style" in
    height) data=data/demo-480; vary=() ;;
    velocity | radius) data=data/demo-480-sv; vary=(--style-variation) ;;
    *) echo "usage: $0 [height|velocity|radius]" >&2; exit 2 ;;
esac
cargo build --release -p stylegestures-train
bin=./target/release/stylegestures-train
[ -f "$data/manifest.json" ] ||
    $bin make-demo-data "$data" --files 480 --seed 1 --pose-noise-deg 0.1 "${vary[@]}"
$bin train --data "$data" --out "runs/style-$style" --config "models/style-$style.toml"
$bin export "runs/style-$style" -o "models/style-$style.sgw" --quant int8
