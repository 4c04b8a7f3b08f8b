#!/usr/bin/env python3
"""Writes the committed seed corpora fuzz/seeds/<target>/ from the project's own fixtures and
examples (standard library only). Run from anywhere: python3 fuzz/make_seeds.py
(fuzz/seeds/weights_loader/ is written by tests/fuzz_seeds.rs: valid blobs need the exporter.)"""
import io, os, struct, wave, zipfile

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")
SEEDS = os.path.join(ROOT, "fuzz", "seeds")


def out(target, name, data):
    d = os.path.join(SEEDS, target)
    os.makedirs(d, exist_ok=True)
    with open(os.path.join(d, name), "wb") as f:
        f.write(data)


def speech_samples(n):
    with wave.open(os.path.join(ROOT, "examples", "speech.wav")) as w:
        w.readframes(8000)  # skip the lead-in silence
        raw = w.readframes(n)
    return list(struct.unpack("<%dh" % n, raw))


def wav_bytes(rate, channels, sampwidth, frames):
    b = io.BytesIO()
    with wave.open(b, "wb") as w:
        w.setnchannels(channels)
        w.setsampwidth(sampwidth)
        w.setframerate(rate)
        w.writeframes(frames)
    return b.getvalue()


def float_wav(rate, samples):
    data = struct.pack("<%df" % len(samples), *samples)
    fmt = struct.pack("<HHIIHH", 3, 1, rate, rate * 4, 4, 32)
    body = b"WAVE" + b"fmt " + struct.pack("<I", len(fmt)) + fmt + b"data" + struct.pack("<I", len(data)) + data
    return b"RIFF" + struct.pack("<I", len(body)) + body


s = speech_samples(1000)
out("wav_resample", "pcm16_mono_16k.wav", wav_bytes(16000, 1, 2, struct.pack("<800h", *s[:800])))
out("wav_resample", "pcm8_stereo_22k.wav",
    wav_bytes(22050, 2, 1, bytes(((v >> 8) + 128) & 0xFF for v in s[:400] for _ in (0, 1))))
out("wav_resample", "float32_mono_44k.wav", float_wav(44100, [v / 32768 for v in s[:300]]))
out("mel_frontend", "speech_f32.bin", b"\x00" + struct.pack("<1000f", *[v / 32768 for v in s[:1000]]))
out("mel_frontend", "reflect_chunks.bin", b"\x0b" + struct.pack("<500f", *[v / 32768 for v in s[:500]]))

for name in ["bvh_anim-0.4.0__test_simple.bvh", "bvhio-1.3.9__example.bvh"]:
    with open(os.path.join(ROOT, "tests", "fixtures", "bvh", name), "rb") as f:
        out("bvh_parser", name, f.read())

npz = os.path.join(ROOT, "tests", "fixtures", "stylegestures", "small_gru", "derived_invconv.npz")
with zipfile.ZipFile(npz) as z:
    members = sorted(z.infolist(), key=lambda i: i.file_size)[:3]
    for m in members:
        out("npy_reader", os.path.basename(m.filename), z.read(m))

pth = os.path.join(ROOT, "tests", "fixtures", "stylegestures", "small_gru", "state_dict.pth")
with zipfile.ZipFile(pth) as z:
    entries = [(i.filename, z.read(i)) for i in z.infolist()]
pkl = next(d for n, d in entries if n.endswith("data.pkl"))
out("torch_checkpoint", "small_gru_data.pkl", pkl)
# The archive with every storage cut to 64 bytes: zip, pickle and storage checks, small.
b = io.BytesIO()
with zipfile.ZipFile(b, "w", zipfile.ZIP_STORED) as z:
    for n, d in entries:
        z.writestr(n, d[:64] if "/data/" in n else d)
out("torch_checkpoint", "small_gru_cut_storages.pth", b.getvalue())

# The structured target reads its choices from the bytes: a few spreads of values.
out("blob_structured", "zeros", bytes(64))
out("blob_structured", "ramp", bytes(range(256)))
out("blob_structured", "mixed", bytes((i * 37 + 11) % 256 for i in range(2048)))

# The smallest training checkpoint (pose 2, control 1, one LSTM step of hidden 1, no
# optimiser state), in the layout of train/src/train/checkpoint.rs.
import json
tensors = [("0.actnorm_bias", 2), ("0.actnorm_logs", 2), ("0.log_s", 2), ("0.l", 4), ("0.u", 4)]
for i, w_ih in enumerate([20, 4]):
    tensors += [(f"0.rnn{i}.w_ih", w_ih), (f"0.rnn{i}.w_hh", 4), (f"0.rnn{i}.b_ih", 4), (f"0.rnn{i}.b_hh", 4)]
tensors += [("0.out_w", 2), ("0.out_b", 2)]
header = {
    "format": "stylegestures-train-checkpoint", "step": 3, "rng_state": 1, "rng_inc": 3,
    "config": {"k": 1, "hidden": 1, "seqlen": 1, "lookahead": 0},
    "pose_dim": 2, "control_dim": 1, "seqlen": 1, "lookahead": 0, "hidden": 1, "cell": "lstm",
    "student_df": 0.0,
    "steps": [{"perm": [1, 0], "sign_s": [1.0, -1.0], "initialised": True, "layers": 2}],
    "tensors": [list(t) for t in tensors], "optimizer_bytes": 0,
}
hj = json.dumps(header, separators=(",", ":")).encode()
values = [((i * 7) % 11 - 5) / 10 for i in range(sum(n for _, n in tensors))]
out("training_checkpoint", "minimal.sgtrain",
    b"SGTRAIN2" + struct.pack("<Q", len(hj)) + hj + struct.pack("<%df" % len(values), *values))
# fuzz/seeds/training_checkpoint/k1_h1_after_2_steps.sgtrain (with burn's optimiser record)
# is not written here: it is a real run's checkpoint, from `stylegestures-train make-demo-data
# demo --files 2 --seconds 9 --procedural` and `train --data demo --out run` with k 1,
# hidden 1, seqlen 1, lookahead 0, batch_size 2, steps 2.
