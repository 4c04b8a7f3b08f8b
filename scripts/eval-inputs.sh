#!/usr/bin/env bash
# Writes the speech-with-pauses files that docs/training.md's figures score with
# `stylegestures evaluate --wav`, into DIR (default runs/eval-inputs):
#   real.wav     - real recorded speech never used in training (examples/speech.wav, CMU ARCTIC)
#   espeak.wav   - espeak-ng, two voices (en-us; en-gb+f3 at 150 wpm)
#   festival-kal.wav, festival-slt.wav - festival's kal (diphone) and slt (HTS) voices
# Each is four clips with 1 s and 3 s noise pauses (scripts/pause_speech.py). espeak-ng and
# festival (Debian: espeak-ng festival festvox-kallpc16k festvox-us-slt-hts) are needed for
# their files; a missing one is skipped with a note.
set -euo pipefail
cd "$(dirname "$0")/.."
dir=${1:-runs/eval-inputs}
mkdir -p "$dir"
py=scripts/pause_speech.py
python3 $py "$dir/real.wav" examples/speech.wav
if command -v espeak-ng >/dev/null; then
    espeak-ng -v en-us -w "$dir/es1.wav" "The quick brown fox jumps over the lazy dog, and then it runs away into the forest."
    espeak-ng -v en-gb+f3 -s 150 -w "$dir/es2.wav" "Can you tell me where the nearest station is? I think I am lost."
    python3 $py "$dir/espeak.wav" "$dir/es1.wav" "$dir/es2.wav"
else
    echo "espeak-ng not installed: no espeak.wav"
fi
if command -v text2wave >/dev/null; then
    echo "The weather will be warm and sunny tomorrow, with a light breeze from the west." |
        text2wave -o "$dir/fk.wav"
    echo "Please remember to bring your ticket and a pen to the meeting on Friday." |
        text2wave -eval "(voice_cmu_us_slt_arctic_hts)" -o "$dir/fs.wav"
    python3 $py "$dir/festival-kal.wav" "$dir/fk.wav"
    python3 $py "$dir/festival-slt.wav" "$dir/fs.wav"
else
    echo "festival not installed: no festival-*.wav"
fi
