# Times the original StyleGestures code's synthesis loop per frame (the body of
# glow/generator.py's generate_sample: prepare_cond, graph(z=None, cond, reverse=True), the
# pose fed back) at batch 1, one thread, random weights, at the sizes of
# `stylegestures bench --preset`: 45 pose channels, 27 mel bands, seqlen 5, look-ahead 20,
# the reference hparams (hparams/preferred/style_gestures.json) with K and H replaced.
# Run from a checkout of github.com/simonalexanderson/StyleGestures with torch installed:
#   python /path/to/time_original.py small|medium|genea [frames]
# Prints the median and p10/p90 ms per frame of `frames` frames after 20 warm-up frames.
import sys, time
import numpy as np
import torch
sys.path.insert(0, ".")
from glow.config import JsonConfig
from glow.models import Glow

PRESETS = {"small": (4, 64), "medium": (8, 128), "genea": (16, 512)}
preset = sys.argv[1]
frames = int(sys.argv[2]) if len(sys.argv) > 2 else 200
K, H = PRESETS[preset]
torch.set_num_threads(1)
torch.manual_seed(1)
import json
raw = json.load(open("hparams/preferred/style_gestures.json"))
raw["Glow"]["K"], raw["Glow"]["hidden_channels"] = K, H
raw["Device"]["glow"], raw["Train"]["batch_size"] = ["cpu"], 1
hp = JsonConfig(raw)
seqlen, look, n_pose, n_mel = 5, 20, 45, 27
cond_ch = seqlen * n_pose + (seqlen + 1 + look) * n_mel
graph = Glow(n_pose, cond_ch, hp)
graph.set_actnorm_init(True)
graph.eval()
graph.init_lstm_hidden()
control_all = np.random.randn(1, frames + 40 + seqlen + look, n_mel).astype(np.float32)
autoreg = np.zeros((1, seqlen, n_pose), dtype=np.float32)
times = []
for i in range(frames + 20):
    t0 = time.perf_counter()
    control = control_all[:, i:(i + seqlen + 1 + look), :]
    jt = autoreg.copy().reshape((1, seqlen * n_pose))
    ct = control.copy().reshape((1, (seqlen + 1 + look) * n_mel))
    cond = torch.from_numpy(np.expand_dims(np.concatenate((jt, ct), axis=1), axis=-1))
    sampled = graph(z=None, cond=cond, eps_std=1.0, reverse=True).cpu().numpy()[:, :, 0]
    autoreg = np.concatenate((autoreg[:, 1:, :].copy(), sampled[:, None, :]), axis=1)
    if i >= 20:
        times.append((time.perf_counter() - t0) * 1e3)
t = np.array(times)
print(f"torch {preset} K {K} H {H} median {np.median(t):.3f} ms p10 {np.percentile(t,10):.3f} p90 {np.percentile(t,90):.3f} ({frames} frames, torch {torch.__version__}, 1 thread)")
