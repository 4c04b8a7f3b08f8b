#!/usr/bin/env bash
# Our per-frame time against the original PyTorch code's, side by side in one run: for each
# size, ROUNDS rounds of scripts/time_original.py (control features given, 200 timed frames)
# and `stylegestures bench --preset P --quant int8` (PCM in, front end included), alternating,
# one thread each, then the medians of the rounds' medians and their ratio. Our bench times
# as many frames as fill the original's timed span (200 x its median, at our previous
# round's speed): a host whose speed changes within seconds is then sampled over about the
# same time by both, where 200 of our frames (a few ms) would catch one moment.
#   scripts/speed-vs-original.sh ORIGINAL_CHECKOUT [PYTHON] [ROUNDS] [PRESETS...]
# ORIGINAL_CHECKOUT: a checkout of github.com/simonalexanderson/StyleGestures; PYTHON: one
# with torch and numpy (default python3); ROUNDS default 3; PRESETS default small medium.
# Uses target/release/stylegestures (cargo build --release first).
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
orig=${1:?usage: $0 ORIGINAL_CHECKOUT [PYTHON] [ROUNDS] [PRESETS...]}
py=${2:-python3}
rounds=${3:-3}
shift $(($# < 3 ? $# : 3))
presets=("$@")
[ ${#presets[@]} -eq 0 ] && presets=(small medium)
bin=$here/target/release/stylegestures
[ -x "$bin" ] || { echo "no $bin: run cargo build --release first" >&2; exit 1; }
median() { sort -g | awk '{a[NR]=$1} END {print (NR%2) ? a[(NR+1)/2] : (a[NR/2]+a[NR/2+1])/2}'; }
for p in "${presets[@]}"; do
    ours=() theirs=()
    ours_ms() { OMP_NUM_THREADS=1 "$bin" bench --preset "$p" --quant int8 --frames "$1" | grep -o 'median [0-9.]* ms' | head -1 | awk '{print $2}'; }
    o=$(ours_ms 200)
    for r in $(seq "$rounds"); do
        t=$(cd "$orig" && OMP_NUM_THREADS=1 "$py" "$here/scripts/time_original.py" "$p" 200 | grep -o 'median [0-9.]* ms' | awk '{print $2}')
        frames=$(awk -v t="$t" -v o="$o" 'BEGIN {f = int(200 * t / o); print (f < 200) ? 200 : (f > 200000) ? 200000 : f}')
        o=$(ours_ms "$frames")
        echo "$p round $r: original $t ms, ours int8 $o ms ($frames frames), ratio $(awk -v a="$t" -v b="$o" 'BEGIN {printf "%.0f", a / b}')x"
        ours+=("$o") theirs+=("$t")
    done
    mo=$(printf '%s\n' "${ours[@]}" | median)
    mt=$(printf '%s\n' "${theirs[@]}" | median)
    echo "$p: ours $mo ms, original $mt ms, ratio $(awk -v a="$mt" -v b="$mo" 'BEGIN {printf "%.0f", a / b}')x"
done
