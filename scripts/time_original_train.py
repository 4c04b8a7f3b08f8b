# Times the original StyleGestures code's training step (the body of glow/trainer.py's loop:
# LSTM state reset, graph(x, cond), Glow.loss_generative, backward, clip_grad_value_(5),
# clip_grad_norm_(100), Adam step) at the size of `stylegestures-train bench` with no config:
# K 4, H 64, batch 80 x 95 frames, 45 pose channels, 27 mel bands, seqlen 5, look-ahead 20,
# the reference hparams (hparams/preferred/style_gestures.json) otherwise, random data, one
# thread. Run from a checkout of github.com/simonalexanderson/StyleGestures with torch:
#   python /path/to/time_original_train.py [steps]
# Prints the median and range of `steps` steps (default 5) after one warm-up step.
import json
import sys
import time

import numpy as np
import torch

sys.path.insert(0, ".")
from glow.config import JsonConfig
from glow.models import Glow

steps = int(sys.argv[1]) if len(sys.argv) > 1 else 5
torch.set_num_threads(1)
torch.manual_seed(1)
raw = json.load(open("hparams/preferred/style_gestures.json"))
raw["Glow"]["K"], raw["Glow"]["hidden_channels"] = 4, 64
raw["Device"]["glow"] = ["cpu"]
hp = JsonConfig(raw)
batch, frames, seqlen, look, n_pose, n_mel = 80, 95, 5, 20, 45, 27
cond_ch = seqlen * n_pose + (seqlen + 1 + look) * n_mel
graph = Glow(n_pose, cond_ch, hp)
opt = hp.Optim.args
optim = torch.optim.Adam(graph.parameters(), lr=opt.lr, betas=tuple(opt.betas), eps=opt.eps)
# The original's layout: channels first, [B, C, T].
x = torch.randn(batch, n_pose, frames)
cond = torch.randn(batch, cond_ch, frames)
graph.train()
# As the trainer's first step: one forward pass initialises ActNorm.
graph.init_lstm_hidden()
graph(x, cond)
times = []
for i in range(steps + 1):
    t0 = time.perf_counter()
    graph.init_lstm_hidden()
    z, nll = graph(x=x, cond=cond)
    loss = Glow.loss_generative(nll)
    graph.zero_grad()
    optim.zero_grad()
    loss.backward()
    torch.nn.utils.clip_grad_value_(graph.parameters(), 5)
    torch.nn.utils.clip_grad_norm_(graph.parameters(), 100)
    optim.step()
    if i > 0:
        times.append(time.perf_counter() - t0)
t = np.array(times)
print(
    f"torch train K 4 H 64 batch {batch} x {frames} median {np.median(t):.3f} s "
    f"min {t.min():.3f} max {t.max():.3f} ({steps} steps, torch {torch.__version__}, 1 thread)"
)
