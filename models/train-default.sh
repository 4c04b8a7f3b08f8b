#!/usr/bin/env bash
# Reproduces models/default.sgw: synthetic demo data, training, int8 export.
# About 50 minutes on 2 CPU cores. Needs espeak-ng (Debian package `espeak-ng`).
set -euo pipefail
cd "$(dirname "$0")/.."
STEPS=${STEPS:-1200}
cargo build --release
./target/release/stylegestures make-demo-data data/demo --files 96 --seed 1
./target/release/stylegestures train --data data/demo --out runs/default --config models/default.toml --steps "$STEPS"
./target/release/stylegestures export runs/default -o models/default.sgw --quant int8
