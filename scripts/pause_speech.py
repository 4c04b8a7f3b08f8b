#!/usr/bin/env python3
"""Speech with pauses, for `stylegestures evaluate --wav`: 1 s of noise, then four clips (the
inputs in turn) each followed by a noise pause of 1 s or 3 s alternately. The noise is white
at -60 dBFS RMS (seeded, so the file is the same every time). Inputs must share one sample
rate; 16-bit PCM, mono or stereo (downmixed). Pure Python (wave, random), no numpy.

usage: pause_speech.py OUT.wav IN.wav [IN2.wav ...]"""
import random
import struct
import sys
import wave


def read(path):
    with wave.open(path) as w:
        if w.getsampwidth() != 2:
            sys.exit(f"{path}: not 16-bit PCM")
        ch, rate = w.getnchannels(), w.getframerate()
        raw = w.readframes(w.getnframes())
    v = struct.unpack(f"<{len(raw) // 2}h", raw)
    mono = [sum(v[i:i + ch]) / ch / 32768.0 for i in range(0, len(v), ch)]
    return rate, mono


def main():
    if len(sys.argv) < 3:
        sys.exit(__doc__)
    out, inputs = sys.argv[1], sys.argv[2:]
    clips = [read(p) for p in inputs]
    rate = clips[0][0]
    if any(r != rate for r, _ in clips):
        sys.exit("all inputs must have the same sample rate")
    rng = random.Random(0)
    sigma = 10 ** (-60 / 20)

    def noise(seconds):
        return [rng.gauss(0.0, sigma) for _ in range(int(seconds * rate))]

    y = noise(1.0)
    for k in range(4):
        y += clips[k % len(clips)][1]
        y += noise(1.0 if k % 2 == 0 else 3.0)
    pcm = b"".join(struct.pack("<h", max(-32768, min(32767, int(round(s * 32768))))) for s in y)
    with wave.open(out, "wb") as w:
        w.setnchannels(1)
        w.setsampwidth(2)
        w.setframerate(rate)
        w.writeframes(pcm)
    print(f"{out}: {len(y) / rate:.1f} s at {rate} Hz")


if __name__ == "__main__":
    main()
