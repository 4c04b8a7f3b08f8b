#!/usr/bin/env bash
# Our per-frame time against the original PyTorch code's, side by side in one run: for each
# size, ROUNDS rounds of scripts/time_original.py (control features given, 200 timed frames)
# and `stylegestures bench --preset P --quant int8` (PCM in, front end included), alternating,
# one thread each, then the medians of the rounds' medians and their ratio. Our bench times
# frames for as long as the original's timed frames took (`--seconds`, 200 x its median): a
# host whose speed changes within seconds is then sampled over about the same span by both,
# where 200 of our frames (a few ms) would catch one moment.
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
    ours=() theirs=() ratios=()
    for r in $(seq "$rounds"); do
        t=$(cd "$orig" && OMP_NUM_THREADS=1 "$py" "$here/scripts/time_original.py" "$p" 200 | grep -o 'median [0-9.]* ms' | awk '{print $2}')
        span=$(awk -v t="$t" 'BEGIN {printf "%.3f", 200 * t / 1000}')
        line=$(OMP_NUM_THREADS=1 "$bin" bench --preset "$p" --quant int8 --seconds "$span" | grep 'median' | head -1)
        o=$(echo "$line" | grep -o 'median [0-9.]* ms' | awk '{print $2}')
        n=$(echo "$line" | grep -o '[0-9]* frames' | awk '{print $1}')
        ratio=$(awk -v a="$t" -v b="$o" 'BEGIN {printf "%.0f", a / b}')
        echo "$p round $r: original $t ms, ours int8 $o ms ($n frames, $span s), ratio ${ratio}x"
        ours+=("$o") theirs+=("$t") ratios+=("$ratio")
    done
    mo=$(printf '%s\n' "${ours[@]}" | median)
    mt=$(printf '%s\n' "${theirs[@]}" | median)
    spread=$(printf '%s\n' "${ratios[@]}" | sort -g | awk '{a[NR] = $1; if ($1 >= 100) k++} END {printf "rounds %s-%sx, %d of %d at 100x or more", a[1], a[NR], k, NR}')
    echo "$p: ours $mo ms, original $mt ms, ratio $(awk -v a="$mt" -v b="$mo" 'BEGIN {printf "%.0f", a / b}')x ($spread)"
done
