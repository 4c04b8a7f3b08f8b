#!/usr/bin/env bash
# Reproduces models/default.sgw: synthetic demo data, training, int8 export (the blob's notes
# name the data folder; default temperature 0.7). The committed blob was trained with this
# recipe (2026-12-21, espeak-ng 1.51, gemm's AVX-512 kernels, on a 2-vCPU AMD EPYC, 5000
# steps in 63 minutes at 1.32 steps/s, beside another run; the speech is fed from step 1000,
# `control_from_step` in the config): a model retrained on a CPU without AVX-512 agrees with
# it statistically, bit for bit only with the same matrix kernels.
# About 60-65 minutes on 2 CPU cores with ABLATION=1 (the two runs side by side, one core
# each), plus the demo data (~2-5 min).
# Needs espeak-ng (Debian package `espeak-ng`). STEPS
# overrides the number of steps (more than 1000, the step the speech is fed from);
# ABLATION=1 also trains the same model with the speech zeroed (runs/default-zero-control),
# for the comparison in the README.
set -euo pipefail
cd "$(dirname "$0")/.."
STEPS=${STEPS:-5000}
cargo build --release -p stylegestures-train
bin=./target/release/stylegestures-train
data=data/demo-480
mkdir -p runs
$bin make-demo-data "$data" --files 480 --seed 1 --pose-noise-deg 0.1
if [ "${ABLATION:-0}" = 1 ]; then
    $bin train --data "$data" --out runs/default-zero-control --config models/default.toml \
        --steps "$STEPS" --zero-control > runs/default-zero-control.log 2>&1 &
    ablation=$!
fi
$bin train --data "$data" --out runs/default --config models/default.toml --steps "$STEPS"
$bin export runs/default -o models/default.sgw --quant int8 --temperature 0.7
if [ "${ABLATION:-0}" = 1 ]; then
    wait "$ablation"
fi
