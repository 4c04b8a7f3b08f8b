#!/usr/bin/env bash
# The look-ahead table of docs/training.md ("Look-ahead against latency"): the bundled config
# (models/default.toml) with lookahead F = 20, 10, 5 and 0, 600 steps each, on
# make-demo-data --files 96 --seed 3; prints each run's held-out nll (every past pose
# visible) and latency. About 35 minutes on one core. Needs espeak-ng.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release -p stylegestures-train -p stylegestures
bin=target/release
data=data/demo-96
out=runs/lookahead-sweep
mkdir -p "$out"
[ -f "$data/manifest.json" ] || $bin/stylegestures-train make-demo-data "$data" --files 96 --seed 3 --pose-noise-deg 0.1
for f in 20 10 5 0; do
    sed "s/^lookahead = .*/lookahead = $f/; s/^steps = .*/steps = 600/" models/default.toml > "$out/f$f.toml"
    $bin/stylegestures-train train --data "$data" --out "$out/f$f" --config "$out/f$f.toml" --resume > "$out/f$f.log" 2>&1
    $bin/stylegestures-train export "$out/f$f" -o "$out/f$f.sgw" --quant int8 >> "$out/f$f.log" 2>&1
    nll=$($bin/stylegestures-train heldout-nll "$out/f$f" --data "$data" --pose-dropout 0)
    latency=$($bin/stylegestures inspect "$out/f$f.sgw" | grep algorithmic_latency_ms)
    echo "F $f: $nll; $latency"
done
